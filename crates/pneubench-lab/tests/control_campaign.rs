//! The built-in `control` campaign: every law (the thesis's three schemes, psmc, dsmc, pid,
//! pva) in every case (steps and loads known and unknown with and without the 30 ms dead time,
//! the unknown loads on the twin's candidate plants, with and without a bias pressure, ramps,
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
    assert_eq!(campaign.runs.len(), 9 * 84 + 2 * 21 + 2 * 7);
    let mut laws: BTreeMap<&str, BTreeSet<String>> = BTreeMap::new();
    for run in &campaign.runs {
        laws.entry(run.case_name.as_str())
            .or_default()
            .insert(pneubench_sim::config::name_of(&run.scheme()));
    }
    assert_eq!(laws.len(), 13);
    for (case, set) in &laws {
        let expected: BTreeSet<String> = ["smc1", "smc2", "smc3", "psmc", "pid", "pva", "dsmc"]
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
