//! The always-on dead-time rig of the control issue's "Must show" (the realistic chapter 5 rig
//! with a 30 ms dead time always in the loop: 20 ms lag, static friction 0.9 N, 2000 counts
//! per inch, 1 kHz, supervisor on): the predictor scheme with its default gains over the three
//! steps and loads 0, 0.1, 0.5 and 1 kg, known to the law (its model mass is the plant's) and
//! unknown (it believes the bare 0.268 kg). Every case ends within 0.1 mm and stays there, with
//! no overshoot beyond one encoder count.

use pneubench_sim::{Config, Experiment, Metrics};

const TARGETS_MM: [f64; 3] = [6.35, 38.1, 69.85];
const LOADS_KG: [f64; 4] = [0.0, 0.1, 0.5, 1.0];
/// One encoder count, mm.
const COUNT_MM: f64 = 25.4 / 2000.0;

fn run(scheme: &str, target_mm: f64, load_kg: f64, known: bool) -> Metrics {
    let model = if known { "" } else { "model_mass_kg = 0.268\n" };
    let text = format!(
        "[plant]\nrig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.03\nadded_mass_kg = {load_kg}\n\
         [controller]\nscheme = \"{scheme}\"\n{model}\n\
         [trajectory]\nkind = \"step\"\ntarget_mm = {target_mm}\n[run]\nduration_s = 4.0\n"
    );
    let config = Config::from_toml_str(&text, "<inline>").unwrap();
    Experiment::from_config(&config, "<inline>")
        .unwrap()
        .simulate()
        .metrics
}

#[test]
fn predictor_scheme_settles_every_step_load_and_model() {
    let mut failures = Vec::new();
    for known in [true, false] {
        for load in LOADS_KG {
            for target in TARGETS_MM {
                let m = run("psmc", target, load, known);
                let overshoot = m.overshoot_mm.unwrap_or(f64::INFINITY);
                let sse = m.sse_mm.unwrap_or(f64::INFINITY);
                let settled = m.time_to_band_s.is_some_and(|t| t < 3.5);
                if !(settled
                    && overshoot <= COUNT_MM + 1e-9
                    && sse <= 0.1
                    && m.final_abs_error_mm <= 0.1)
                {
                    failures.push(format!(
                        "known {known}, {load} kg, {target} mm: time to band {:?}, overshoot \
                         {overshoot} mm, sse {sse} mm",
                        m.time_to_band_s
                    ));
                }
                let bound = m.time_optimal_bound_s.unwrap();
                assert!(m.time_to_band_s.unwrap_or(f64::INFINITY) > bound);
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The thesis's laws on the same rig do not settle (SPEC-NOTES section 3: a 30 ms dead time
/// makes them oscillate by 10 to 25 mm); the supervisor ends such runs in the safe state.
#[test]
fn thesis_schemes_do_not_settle_with_the_dead_time() {
    for scheme in ["smc1", "smc2", "smc3"] {
        let m = run(scheme, 38.1, 0.0, true);
        assert!(
            m.time_to_band_s.is_none(),
            "{scheme}: {:?}",
            m.time_to_band_s
        );
    }
}

fn run_with(scheme: &str, extra: &str, target_mm: f64, load_kg: f64, known: bool) -> Metrics {
    let model = if known { "" } else { "model_mass_kg = 0.268\n" };
    let text = format!(
        "[plant]\nrig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.03\nadded_mass_kg = {load_kg}\n\
         [controller]\nscheme = \"{scheme}\"\n{model}{extra}\n\
         [trajectory]\nkind = \"step\"\ntarget_mm = {target_mm}\n[run]\nduration_s = 4.0\n"
    );
    let config = Config::from_toml_str(&text, "<inline>").unwrap();
    Experiment::from_config(&config, "<inline>")
        .unwrap()
        .simulate()
        .metrics
}

/// Every step and load of `known` (or both) for the discrete-time scheme with `extra` gains:
/// each ends within 0.1 mm with no overshoot beyond one count and its time to band below
/// `ratio` times the time-optimal bound; the failures, described.
fn discrete_failures(extra: &str, knowns: &[bool], ratio: f64) -> Vec<String> {
    let mut failures = Vec::new();
    for &known in knowns {
        for load in LOADS_KG {
            for target in TARGETS_MM {
                let m = run_with("dsmc", extra, target, load, known);
                let overshoot = m.overshoot_mm.unwrap_or(f64::INFINITY);
                let bound = m.time_optimal_bound_s.unwrap();
                let r = m.time_to_band_s.map_or(f64::INFINITY, |t| t / bound);
                if !(r < ratio
                    && overshoot <= COUNT_MM + 1e-9
                    && m.sse_mm.unwrap_or(f64::INFINITY) <= 0.1
                    && m.final_abs_error_mm <= 0.1)
                {
                    failures.push(format!(
                        "known {known}, {load} kg, {target} mm: ratio {r}, overshoot \
                         {overshoot} mm, sse {:?}",
                        m.sse_mm
                    ));
                }
            }
        }
    }
    failures
}

/// The discrete-time scheme with its default gains (a surface damped for a load it does not
/// know, damping ratio 2.8): every step and load, known and unknown, settles within 0.1 mm
/// with no overshoot beyond one count, its worst ratio to the bound below 15 (the predictor
/// scheme's worst is 36.8, on the unknown loads).
#[test]
fn discrete_scheme_settles_every_step_load_and_model() {
    let failures = discrete_failures("", &[true, false], 15.0);
    assert!(failures.is_empty(), "{failures:#?}");
}

/// With the load known, a critically damped surface (`exponent = 1`) settles every step and
/// load within 6 times the bound (the predictor scheme's known-load worst is 12.9).
#[test]
fn discrete_scheme_with_a_known_load_is_near_the_bound() {
    let failures = discrete_failures("exponent = 1.0\nk = 40.0\n", &[true], 6.0);
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The ramps of 1 and 10 mm/s and the sine of Table 5.14 under the discrete-time scheme on
/// the dead-time rig: RMS tracking error during the motion (the sine from 2 s) within 0.1 mm.
#[test]
fn discrete_scheme_tracks_slow_ramps_and_the_sine() {
    for speed in [1.0, 10.0] {
        let text = format!(
            "[plant]\nrig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.03\n\
             [controller]\nscheme = \"dsmc\"\n\
             [trajectory]\nkind = \"ramp\"\ninitial_position_mm = 10.0\ntarget_mm = 50.0\n\
             step_time_s = 0.5\nramp_velocity_mm_per_s = {speed}\n[run]\nduration_s = {}\n",
            0.5 + 40.0 / speed + 1.0
        );
        let config = Config::from_toml_str(&text, "<inline>").unwrap();
        let m = Experiment::from_config(&config, "<inline>")
            .unwrap()
            .simulate()
            .metrics;
        let rms = m.tracking_rms_mm.unwrap();
        assert!(rms <= 0.1, "{speed} mm/s: tracking RMS {rms} mm");
    }
    let text = "[plant]\nrig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.03\n\
                [controller]\nscheme = \"dsmc\"\n[trajectory]\nkind = \"sine\"\n\
                [run]\nduration_s = 20.0\n[metrics]\nrms_window_start_s = 2.0\n";
    let config = Config::from_toml_str(text, "<inline>").unwrap();
    let m = Experiment::from_config(&config, "<inline>")
        .unwrap()
        .simulate()
        .metrics;
    assert!(m.rms_error_mm <= 0.1, "sine RMS {} mm", m.rms_error_mm);
}

/// The twin's candidate plants (the calibrated vent dead-time rig, where the 30 ms applies only
/// on reopening from vent; the always-on rig with 5 m lines): the discrete-time scheme with its
/// default gains settles every step and load, unknown to the law, within 0.1 mm with no
/// overshoot beyond one count, within 21 times the bound. (With a trapped idle chamber it
/// settles none: the compressed idle chamber holds the piston short of the target.)
#[test]
fn discrete_scheme_settles_on_the_candidate_plants() {
    let mut failures = Vec::new();
    for plant in [
        "rig = \"thesis_chapter_5_vent_dead_time\"\n",
        "rig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.03\nline_length_m = 5.0\n",
    ] {
        for load in LOADS_KG {
            for target in TARGETS_MM {
                let text = format!(
                    "[plant]\n{plant}added_mass_kg = {load}\n[controller]\nscheme = \"dsmc\"\n\
                     model_mass_kg = 0.268\n[trajectory]\nkind = \"step\"\n\
                     target_mm = {target}\n[run]\nduration_s = 4.0\n"
                );
                let config = Config::from_toml_str(&text, "<inline>").unwrap();
                let m = Experiment::from_config(&config, "<inline>")
                    .unwrap()
                    .simulate()
                    .metrics;
                let overshoot = m.overshoot_mm.unwrap_or(f64::INFINITY);
                let bound = m.time_optimal_bound_s.unwrap();
                let r = m.time_to_band_s.map_or(f64::INFINITY, |t| t / bound);
                if !(r < 21.0 && overshoot <= COUNT_MM + 1e-9 && m.final_abs_error_mm <= 0.1) {
                    failures.push(format!(
                        "{plant:?} {load} kg {target} mm: ratio {r} overshoot {overshoot}"
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
