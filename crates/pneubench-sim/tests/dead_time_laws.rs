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

/// The discrete-time scheme with its default gains on the same rig, the load known to the law:
/// every step and load ends within 0.1 mm with no overshoot beyond one count, and faster than
/// the predictor scheme's worst ratio to the time-optimal bound (12.9 there): below 6 here.
#[test]
fn discrete_scheme_settles_every_known_load_near_the_bound() {
    let mut failures = Vec::new();
    for load in LOADS_KG {
        for target in TARGETS_MM {
            let m = run("dsmc", target, load, true);
            let overshoot = m.overshoot_mm.unwrap_or(f64::INFINITY);
            let bound = m.time_optimal_bound_s.unwrap();
            let ratio = m.time_to_band_s.map_or(f64::INFINITY, |t| t / bound);
            if !(ratio < 6.0
                && overshoot <= COUNT_MM + 1e-9
                && m.sse_mm.unwrap_or(f64::INFINITY) <= 0.1
                && m.final_abs_error_mm <= 0.1)
            {
                failures.push(format!(
                    "{load} kg, {target} mm: ratio {ratio}, overshoot {overshoot} mm, sse {:?}",
                    m.sse_mm
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
