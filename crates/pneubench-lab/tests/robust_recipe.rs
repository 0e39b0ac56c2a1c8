//! The robust recipe of `examples/dead_time_recipe.toml` on drawn rigs (fewer draws than the
//! example's 100): with the law's model held at the nominal chapter 5 rig, friction up to 40 %
//! from it, dead times of 20 to 40 ms and payloads of 0 to 1 kg the law is not told of, on
//! the always-on dead-time rig and the twin's three candidate plants, the step ends in the
//! 0.1 mm band, without a fault and no more than one count past, in nearly every draw of the
//! 38.1 and 69.85 mm steps and in most of the 6.35 mm step's; and without the recipe's landing
//! and estimates (the fast recipe) it does not.

use pneubench_lab::Campaign;
use std::collections::BTreeMap;

const DRAWS: usize = 20;

fn example(fast: bool) -> Campaign {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/dead_time_recipe.toml"
    );
    let mut text = std::fs::read_to_string(path)
        .unwrap()
        .replace("draws = 100", &format!("draws = {DRAWS}"));
    if fast {
        text = text
            .replace(
                ", friction_estimate = true, dead_time_estimate = true, move_landing_speed_mps = 0.02, move_landing_m = 0.003, move_hold_s = 0.05",
                "",
            )
            .replace("move_acceleration_mps2 = 10.0", "move_acceleration_mps2 = 20.0");
        assert!(!text.contains("friction_estimate"));
    }
    Campaign::from_toml_str(&text, path).unwrap()
}

/// The yield of each case and step: in the band at the end, no fault, at most one count
/// (0.0127 mm) past.
fn yields(campaign: &Campaign) -> BTreeMap<String, f64> {
    let mut counts: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    for run in &campaign.runs {
        let m = run.experiment.simulate().metrics;
        let good = m.fault == "none"
            && m.final_abs_error_mm <= 0.1
            && m.overshoot_mm.expect("a step") <= 0.0127 + 1e-9;
        let target = run.config.trajectory.target_mm;
        let entry = counts
            .entry(format!("{} {target} mm", run.case_name))
            .or_default();
        entry.0 += usize::from(good);
        entry.1 += 1;
    }
    counts
        .into_iter()
        .map(|(k, (good, all))| {
            assert_eq!(all, DRAWS, "{k}");
            (k, good as f64 / all as f64)
        })
        .collect()
}

#[test]
fn the_robust_recipe_holds_on_drawn_rigs_and_the_fast_one_does_not() {
    let robust = yields(&example(false));
    assert_eq!(robust.len(), 21);
    let worst = robust.values().copied().fold(1.0, f64::min);
    let mean = robust.values().sum::<f64>() / robust.len() as f64;
    // Measured: 60 to 100 %, mean 97.1 % (the short step on 5 m lines the worst; 71 % over
    // the example's 100 draws).
    assert!(worst >= 0.55 && mean >= 0.95, "{robust:?}");
    // The short step is the hard one (little travel to learn from before the landing); the
    // longer steps hold on nearly every draw.
    for (case, y) in &robust {
        assert!(case.contains("6.35") || *y >= 0.95, "{case}: {y}");
    }
    let fast = yields(&example(true));
    assert!(fast["friction 38.1 mm"] < 0.2, "{fast:?}");
    assert!(fast["all 69.85 mm"] < 0.5, "{fast:?}");
}
