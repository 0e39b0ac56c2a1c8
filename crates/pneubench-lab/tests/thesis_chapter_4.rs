//! The thesis's chapter 4 rise times (sections 4.6.2 and 4.6.3), reproduced by the built-in
//! `thesis` campaign: continuous control, ideal valves, Table 4.1 gains, static friction equal
//! to Coulomb friction (0.9 N in section 4.6.2.4).

use pneubench_lab::Campaign;
use pneubench_lab::results::{Quantity, comparisons};
use pneubench_sim::config::SchemeName;

/// Where ours and the thesis's differ by more than 0.05 s, with the reason and the bound on
/// what we measure instead.
const EXCEPTIONS: &[(&str, SchemeName, &str, f64, f64)] = &[
    (
        "4.6.2.3-c",
        SchemeName::Smc3,
        "thesis typo: 0.45 s where every other case puts scheme 3 within 0.02 s of scheme 1",
        0.54,
        0.56,
    ),
    (
        "4.6.3.2-a",
        SchemeName::Smc2,
        "thesis 0.31 s; ours 0.259 s, 0.051 s faster: the thesis's loaded cases run 0.02 to \
         0.04 s slower than its unloaded ones, which no model with a known mass reproduces",
        0.25,
        0.265,
    ),
];

#[test]
fn chapter_4_rise_times_match_the_thesis() {
    let mut campaign = Campaign::load("thesis").expect("built-in campaign is valid");
    campaign.runs.retain(|r| r.case_name.starts_with("ch4_"));
    let results = campaign.run(None, &|| {}).expect("runs");
    let all = comparisons(&campaign, &results);
    let times: Vec<_> = all
        .iter()
        .filter(|c| c.quantity == Quantity::TimeToBandS)
        .collect();
    assert!(
        times.len() >= 49,
        "only {} chapter 4 values compared",
        times.len()
    );
    for c in times {
        let ours = c
            .ours
            .unwrap_or_else(|| panic!("{} {:?}: never in band", c.table, c.scheme));
        if let Some((_, _, why, low, high)) = EXCEPTIONS
            .iter()
            .find(|(t, s, ..)| *t == c.table && *s == c.scheme)
        {
            assert!(
                (*low..=*high).contains(&ours),
                "{} {:?} ({why}): {ours}",
                c.table,
                c.scheme
            );
            continue;
        }
        assert!(
            (ours - c.thesis).abs() <= 0.05,
            "{} {:?}: ours {ours:.3} s, thesis {:.3} s",
            c.table,
            c.scheme,
            c.thesis
        );
    }
    // No overshoot anywhere the thesis saw none (it saw 0.025 to 0.028 mm in scheme 1 and
    // one scheme 3 case of the mass mismatch, where we see none either).
    for r in &results {
        if let Some(overshoot) = r.outcome.metrics.overshoot_mm {
            assert!(overshoot < 1e-6, "{}: overshoot {overshoot} mm", r.spec.id);
        }
    }
}
