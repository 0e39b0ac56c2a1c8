//! The move profile's in-position hold (`move_hold_s`, `move_hold_band_m`;
//! `pneubench_core::move_profile`, "The hold"): the robust recipe on the second-order valve
//! (20 and 30 ms lags) with the 30 ms dead-time profile of the control campaign, a 38.1 mm step
//! of the bare piston, the load known to the law (the campaign's
//! `second_order_dead_time_known_robust`, with the seed one of its runs drew in a campaign of
//! seed 1215). Without the hold the piston lands within two counts, rests there on static
//! friction while the law's command wanders, and 2.8 s after the band breaks free and ends two
//! counts past. With it the board holds the measured force once the count has stood still for
//! 50 ms, and the piston stays where it landed.

use pneubench_sim::{Config, Experiment};

/// One encoder count, m.
const COUNT_M: f64 = 0.0254 / 2000.0;

fn run(hold_s: f64) -> pneubench_sim::Outcome {
    let text = format!(
        "[plant]\nrig = \"thesis_chapter_5\"\nvalve = \"second_order\"\nvalve_dead_time_s = 0.03\n\
         [controller]\nscheme = \"dsmc\"\nmove_acceleration_mps2 = 10.0\nmove_speed_mps = 0.3\n\
         mass_estimate = true\nfriction_estimate = true\ndead_time_estimate = true\n\
         move_landing_speed_mps = 0.02\nmove_landing_m = 0.003\nmove_hold_s = {hold_s}\n\
         measured_force = true\nlambda = 60.0\nexponent = 1.4\nbias_pressure_pa = 100000.0\n\
         [trajectory]\nkind = \"step\"\ntarget_mm = 38.1\n\
         [run]\nduration_s = 4.0\nseed = 6057916132176093758\n"
    );
    let config = Config::from_toml_str(&text, "<inline>").unwrap();
    Experiment::from_config(&config, "<inline>")
        .unwrap()
        .simulate()
}

#[test]
fn the_hold_keeps_a_landed_piston_where_it_landed() {
    let free = run(0.0);
    let overshoot_m = free.metrics.overshoot_mm.unwrap() * 1e-3;
    assert!(
        overshoot_m > 1.5 * COUNT_M,
        "without the hold: {overshoot_m} m past"
    );
    let held = run(0.05);
    let m = &held.metrics;
    assert!(m.overshoot_mm.unwrap() * 1e-3 <= COUNT_M + 1e-9, "{m:?}");
    assert!(m.final_abs_error_mm <= 0.1, "{m:?}");
    // Landed, nothing moves: from the band's time on the count changes by at most one.
    let settled = m.time_to_band_s.unwrap();
    let counts: Vec<i64> = held
        .trace
        .rows
        .iter()
        .filter(|r| r.t_s >= settled + 0.2)
        .map(|r| r.encoder_counts)
        .collect();
    let (lo, hi) = (counts.iter().min().unwrap(), counts.iter().max().unwrap());
    assert!(hi - lo <= 1, "{lo} to {hi}");
}
