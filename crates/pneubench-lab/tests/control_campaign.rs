//! The built-in `control` campaign: every law (the thesis's three schemes, psmc, dsmc, pid,
//! pva) in every case (steps and loads known and unknown with and without the 30 ms dead time,
//! and on the twin's candidate plants, with and without a bias pressure, ramps,
//! the sine), and the sine goal of the control issue met by the predictor scheme on the
//! dead-time rig (RMS error at or below 0.1 mm from 2 s to the end).

use pneubench_lab::campaign::{Campaign, builtin};
use std::collections::{BTreeMap, BTreeSet};

fn control() -> Campaign {
    Campaign::from_toml_str(builtin("control").expect("built in"), "control").unwrap()
}

#[test]
fn every_law_runs_in_every_case() {
    let campaign = control();
    // Twenty-four step cases of 12 runs a law, seven ramp cases of 3, seven sines of 1, and
    // the ramps and the sine again for psmc and dsmc without the reference preview; the step
    // cases, the dead-time ramps and sine again for dsmc with the move profile, and once more
    // with the robust recipe; the step cases for pid and pva over the cascaded pressure loop;
    // the back cap's two with the robust recipe's shorter landing.
    let steps = STEP_CASES.len() + ROBUST_ONLY_CASES.len();
    assert_eq!(steps, 24);
    assert_eq!(
        campaign.runs.len(),
        steps * 84 + 7 * 21 + 7 * 7 + 2 * 3 + 2 + 2 * (steps * 12 + 3 + 1) + steps * 24 + 2 * 12
    );
    let mut laws: BTreeMap<&str, BTreeSet<String>> = BTreeMap::new();
    for run in &campaign.runs {
        laws.entry(run.case_name.as_str())
            .or_default()
            .insert(pneubench_sim::config::name_of(&run.scheme()));
    }
    assert_eq!(laws.len(), 118);
    for (case, set) in &laws {
        let expected: BTreeSet<String> = if case.ends_with("_no_preview") {
            vec!["psmc", "dsmc"]
        } else if case.ends_with("_move")
            || case.ends_with("_robust")
            || case.ends_with("_short_landing")
        {
            vec!["dsmc"]
        } else if case.ends_with("_cascade") {
            vec!["pid", "pva"]
        } else {
            vec!["smc1", "smc2", "smc3", "psmc", "pid", "pva", "dsmc"]
        }
        .into_iter()
        .map(String::from)
        .collect();
        assert_eq!(set, &expected, "{case}");
    }
}

#[test]
fn predictor_scheme_tracks_the_sine_through_the_dead_time() {
    let campaign = control();
    let run = campaign
        .runs
        .iter()
        .find(|r| r.case_name == "sine_dead_time" && r.id.ends_with("psmc"))
        .expect("the psmc sine run");
    let m = run.experiment.simulate().metrics;
    assert_eq!(m.fault, "none");
    assert_eq!(m.rms_window_s[0], 2.0);
    assert!(m.rms_error_mm <= 0.1, "RMS from 2 s {} mm", m.rms_error_mm);
}

/// With both chambers biased (`bias_pressure_pa`), dsmc settles every unknown-load step on the
/// trapped idle chamber rig, where without the bias none settles.
#[test]
fn the_bias_lets_dsmc_settle_on_the_trapped_idle_chamber() {
    let campaign = control();
    let settled = |case: &str| {
        campaign
            .runs
            .iter()
            .filter(|r| r.case_name == case && r.id.ends_with("dsmc"))
            .map(|r| {
                let m = r.experiment.simulate().metrics;
                m.time_to_band_s.is_some() && m.final_abs_error_mm <= 0.1
            })
            .fold((0, 0), |(ok, n), s| (ok + usize::from(s), n + 1))
    };
    assert_eq!(settled("trapped_dead_time_unknown"), (0, 12));
    assert_eq!(settled("trapped_dead_time_unknown_bias"), (12, 12));
}

/// The ramps' goal of the control issue (RMS tracking error while the reference moves at or
/// below 0.1 mm at 1, 10 and 50 mm/s) met by dsmc with its reference preview on the always-on
/// dead-time rig, on the rig without the dead time, and on the twin's candidates it holds on
/// (5 m lines, the vent dead-time rig, the trapped idle chamber under the bias); on the
/// dead-time rig without the preview the 50 mm/s ramp's start leaves it above 0.1 mm.
#[test]
fn dsmc_tracks_the_ramps_within_a_tenth_of_a_millimetre() {
    let campaign = control();
    let worst = |case: &str| {
        let runs: Vec<_> = campaign
            .runs
            .iter()
            .filter(|r| r.case_name == case && r.id.ends_with("dsmc"))
            .collect();
        assert_eq!(runs.len(), 3, "{case}");
        runs.iter()
            .map(|r| {
                let m = r.experiment.simulate().metrics;
                assert_eq!(m.fault, "none", "{}", r.id);
                m.tracking_rms_mm.expect("the ramp moves")
            })
            .fold(0.0f64, f64::max)
    };
    for case in [
        "ramp_dead_time",
        "ramp_lag",
        "ramp_line",
        "ramp_vent",
        "ramp_trapped_bias",
    ] {
        let rms = worst(case);
        assert!(rms <= 0.1, "{case}: worst tracking RMS {rms} mm");
    }
    let bare = worst("ramp_dead_time_no_preview");
    assert!(bare > 0.1, "without the preview: {bare} mm");
}

/// The step goal of the control issue met by dsmc with the move profile, the mass estimate, the
/// force state from the pressure sensors and both chambers biased to 100 kPa (`*_move` cases:
/// 20 m/s^2, 0.3 m/s, lambda 60, zeta_s 1.4) on every rig of the campaign but the orifice
/// chambers: the always-on 30 ms dead-time rig with the load known and unknown (0 to 1 kg), the
/// rig without the dead time, and the twin's candidates (the vent dead-time rig, the trapped idle
/// chamber, 5 m lines; loads known and unknown). Every step of 6.35, 38.1 and 69.85 mm settles in the 0.1 mm band with no overshoot
/// beyond one count (12.7 um), within 5 times the time-optimal bound, and on every rig where the
/// thesis's three schemes settle every step, faster against the bound than the best of them
/// (on the others they settle none or not all). Its ramps and the sine on the dead-time rig stay
/// within 0.1 mm RMS.
#[test]
fn dsmc_with_the_move_profile_settles_every_step_below_the_thesis_laws() {
    let campaign = control();
    let worst_ratio = |case: &str, scheme: &str| worst_ratio(&campaign, case, scheme);
    for case in STEP_CASES {
        let moves = format!("{case}_move");
        settles_within_a_count(&campaign, &moves, 5.0);
        let ours = worst_ratio(&moves, "dsmc").expect("every step settles");
        let thesis = ["smc1", "smc2", "smc3"]
            .iter()
            .filter_map(|s| worst_ratio(case, s))
            .fold(f64::INFINITY, f64::min);
        assert!(
            ours < thesis,
            "{case}: {ours} bounds against the thesis's best {thesis}"
        );
    }
    tracks_within_a_tenth(&campaign, "_move");
}

/// The robust recipe (the `*_robust` cases: a gentler move profile with a landing and the
/// in-position hold, the friction (along the stroke) and dead-time estimates beside the fast
/// recipe's) settles every step of the 24 step cases, the orifice chambers', the second-order
/// valve's and the back cap's included, in the
/// band with no more than one count past, under 14 times the bound (the landing's 0.3 s is the
/// price of its robustness, `examples/dead_time_recipe.toml`), and tracks the dead-time ramps
/// and the sine within 0.1 mm RMS. On the orifice chambers no thesis scheme settles any step.
#[test]
fn the_robust_recipe_settles_every_step_of_the_campaign() {
    let campaign = control();
    for case in STEP_CASES.iter().chain(&ROBUST_ONLY_CASES) {
        settles_within_a_count(&campaign, &format!("{case}_robust"), 14.0);
    }
    for case in ROBUST_ONLY_CASES
        .iter()
        .filter(|c| c.starts_with("orifice"))
    {
        for scheme in ["smc1", "smc2", "smc3"] {
            assert_eq!(
                worst_ratio(&campaign, case, scheme),
                None,
                "{case} {scheme}"
            );
        }
    }
    tracks_within_a_tenth(&campaign, "_robust");
}

/// The back cap's zone (0.9 N more friction over the first 10 mm) is the one rig where the
/// thesis's three schemes settle every step and only the robust recipe holds; there it is 10.3
/// and 10.5 times the bound at the campaign's seed (up to 10.6 and 10.7 over the seeds 1212 to
/// 1219), above smc2's 10.07 with the load unknown. The landing is what it spends: with it
/// shortened to 2.5 mm from 22 mm/s (`back_cap_*_short_landing`) every step still settles
/// within a count, and the worst ratio is below the thesis's best with the load known and
/// unknown (measured 8.57 and 8.54 against 14.18 and 10.07; the robust cases with this landing
/// gave 8.4 to 8.8 over 30 other seeds, 1212 to 1219 and 2000 to 2019, none failing).
#[test]
fn a_shorter_landing_puts_the_back_cap_zone_below_the_thesis_laws() {
    let campaign = control();
    for case in ["back_cap_known", "back_cap_unknown"] {
        let landed = format!("{case}_short_landing");
        settles_within_a_count(&campaign, &landed, 14.0);
        let ours = worst_ratio(&campaign, &landed, "dsmc").expect("every step settles");
        let thesis = ["smc1", "smc2", "smc3"]
            .iter()
            .filter_map(|s| worst_ratio(&campaign, case, s))
            .fold(f64::INFINITY, f64::min);
        assert!(
            ours < thesis,
            "{case}: {ours} bounds against the thesis's best {thesis}"
        );
    }
}

/// The cascaded pressure loop under pid (gain 1, integral 50 1/s, the `*_cascade` cases): on
/// the lag rig it shortens pid's worst time against the bound (the chamber follows faster than
/// the valve's lag); on the always-on 30 ms dead-time rig neither baseline settles a step with
/// it or without it (the inner loop cannot see past the dead time either).
#[test]
fn the_pressure_loop_is_a_baseline_for_the_lag_rig() {
    let campaign = control();
    for case in ["lag_known", "lag_unknown"] {
        let plain = worst_ratio(&campaign, case, "pid").expect("pid settles the lag rig");
        let cascade = worst_ratio(&campaign, &format!("{case}_cascade"), "pid")
            .expect("pid over the pressure loop settles the lag rig");
        assert!(cascade < plain, "{case}: {cascade} against {plain}");
    }
    for scheme in ["pid", "pva"] {
        for case in ["dead_time_known", "dead_time_known_cascade"] {
            assert_eq!(
                worst_ratio(&campaign, case, scheme),
                None,
                "{case} {scheme}"
            );
        }
    }
}

/// The step cases of 12 steps and loads where the fast recipe holds.
const STEP_CASES: [&str; 14] = [
    "dead_time_known",
    "dead_time_unknown",
    "lag_known",
    "lag_unknown",
    "vent_dead_time_unknown",
    "trapped_dead_time_unknown",
    "trapped_dead_time_unknown_bias",
    "vent_dead_time_unknown_bias",
    "line_dead_time_unknown",
    "vent_dead_time_known",
    "trapped_dead_time_known",
    "line_dead_time_known",
    "vent_trapped_known",
    "vent_trapped_unknown",
];

/// The step cases where only the robust recipe holds: the orifice chambers (where no thesis
/// scheme settles any step and the fast recipe overshoots by up to 1.1 mm), the second-order
/// valve (the fast recipe settles 2 of 12) and the back cap's 0.9 N over the first 10 mm (the
/// fast recipe stops 0.8 mm short on 4 of 12).
const ROBUST_ONLY_CASES: [&str; 10] = [
    "orifice_dead_time_known",
    "orifice_dead_time_unknown",
    "orifice_vent_known",
    "orifice_vent_unknown",
    "orifice_lag_known",
    "orifice_lag_unknown",
    "second_order_dead_time_known",
    "second_order_dead_time_unknown",
    "back_cap_known",
    "back_cap_unknown",
];

/// The worst ratio of time to band to the bound of a scheme's twelve runs in a case, `None`
/// where one does not end in the band.
fn worst_ratio(campaign: &Campaign, case: &str, scheme: &str) -> Option<f64> {
    let runs: Vec<_> = campaign
        .runs
        .iter()
        .filter(|r| r.case_name == case && r.id.ends_with(scheme))
        .collect();
    assert_eq!(runs.len(), 12, "{case} {scheme}");
    let mut worst: f64 = 0.0;
    for run in runs {
        let m = run.experiment.simulate().metrics;
        let t = m.time_to_band_s.filter(|_| m.final_abs_error_mm <= 0.1)?;
        worst = worst.max(t / m.time_optimal_bound_s.expect("a step has a bound"));
    }
    Some(worst)
}

/// Every run of a case settles in the band, no more than one count past, in less than
/// `bounds` times its time-optimal bound.
fn settles_within_a_count(campaign: &Campaign, case: &str, bounds: f64) {
    let runs: Vec<_> = campaign
        .runs
        .iter()
        .filter(|r| r.case_name == case)
        .collect();
    assert_eq!(runs.len(), 12, "{case}");
    for run in runs {
        let m = run.experiment.simulate().metrics;
        let t = m
            .time_to_band_s
            .unwrap_or_else(|| panic!("{} does not settle", run.id));
        assert!(m.final_abs_error_mm <= 0.1, "{}", run.id);
        let overshoot = m.overshoot_mm.expect("a step has an overshoot");
        assert!(
            overshoot <= 0.0127 + 1e-9,
            "{}: overshoot {overshoot} mm",
            run.id
        );
        let bound = m.time_optimal_bound_s.expect("a step has a bound");
        assert!(
            t / bound < bounds,
            "{}: {t} s is {} bounds",
            run.id,
            t / bound
        );
    }
}

/// The dead-time ramps and sine of the cases ending in `suffix` run without a fault and track
/// within 0.1 mm RMS (the ramps while they move, the sine from 2 s).
fn tracks_within_a_tenth(campaign: &Campaign, suffix: &str) {
    let names = [
        format!("ramp_dead_time{suffix}"),
        format!("sine_dead_time{suffix}"),
    ];
    let runs: Vec<_> = campaign
        .runs
        .iter()
        .filter(|r| names.contains(&r.case_name))
        .collect();
    assert_eq!(runs.len(), 4, "{suffix}");
    for run in runs {
        let m = run.experiment.simulate().metrics;
        assert_eq!(m.fault, "none", "{}", run.id);
        let rms = if run.case_name.starts_with("ramp") {
            m.tracking_rms_mm.expect("the ramp moves")
        } else {
            m.rms_error_mm
        };
        assert!(rms <= 0.1, "{}: {rms} mm", run.id);
    }
}
