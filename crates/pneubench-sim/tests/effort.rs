//! The time-optimal bound and the air used, written beside every simulated result.

use pneubench_sim::{Config, Experiment};

fn outcome(extra: &str) -> pneubench_sim::Outcome {
    let text = format!(
        "[plant]\nrig = \"thesis_chapter_5\"\nvalve_time_constant_s = 0.02\n\
         valve_dead_time_s = 0.03\n{extra}\n[run]\nduration_s = 0.5\n\
         [supervisor]\nenabled = false\n"
    );
    let config = Config::from_toml_str(&text, "<inline>").unwrap();
    Experiment::from_config(&config, "<inline>")
        .unwrap()
        .simulate()
}

/// SPEC-NOTES section 4: 87 ms for the 1.5 in step with a 20 ms lag and a 30 ms dead time;
/// a run that moves lets air in, and a heavier carriage has a longer bound.
#[test]
fn a_step_has_its_bound_and_its_air() {
    let light = outcome("").metrics;
    let bound = light.time_optimal_bound_s.unwrap();
    assert!((bound - 0.0872).abs() < 5e-4, "{bound}");
    let air = light.air_used_l.unwrap();
    assert!(air > 0.0 && air.is_finite(), "{air}");
    let heavy = outcome("added_mass_kg = 1.0").metrics;
    assert!(heavy.time_optimal_bound_s.unwrap() > bound);
}
