//! The exact plant step against independent references, on the sampled closed loop.

use pneubench_sim::{Config, Experiment, Outcome};

fn simulate(text: &str) -> Outcome {
    let config = Config::from_toml_str(text, "<test>").expect("config parses");
    Experiment::from_config(&config, "<test>")
        .expect("config is valid")
        .simulate()
}

fn with_integrator(base: &str, integrator: &str) -> String {
    format!("{base}\n[run]\ncontrol = \"sampled\"\n{integrator}\n")
}

/// Compares a run against its reference: counts on every row, positions, time_to_band_s.
fn compare(name: &str, base: &str, reference: &str) -> (usize, f64, f64) {
    let exact = simulate(&with_integrator(base, "plant_integrator = \"exact\""));
    let reference = simulate(&with_integrator(base, reference));
    let mut count_diffs = 0;
    let mut max_dx: f64 = 0.0;
    for (a, b) in exact.trace.rows.iter().zip(&reference.trace.rows) {
        if a.encoder_counts != b.encoder_counts {
            count_diffs += 1;
        }
        max_dx = max_dx.max((a.x_m - b.x_m).abs());
    }
    let dt = match (exact.metrics.time_to_band_s, reference.metrics.time_to_band_s) {
        (Some(a), Some(b)) => (a - b).abs(),
        (None, None) => 0.0,
        _ => f64::INFINITY,
    };
    eprintln!(
        "{name}: {count_diffs} rows differ, max dx {max_dx:e} m, dt {dt:e} s, {} vs {}",
        exact.metrics.plant_integrator, reference.metrics.plant_integrator
    );
    (count_diffs, max_dx, dt)
}

#[test]
fn scratch() {
    for scheme in ["smc1", "smc2", "smc3"] {
        let base = format!("[plant]\nvalve = \"fopdt\"\n[controller]\nscheme = \"{scheme}\"\n[trajectory]\ntarget_mm = 38.1");
        compare(scheme, &base, "plant_integrator = \"fixed_step\"\nintegrator_substeps = 1000");
        compare(scheme, &base, "plant_integrator = \"adaptive\"\nintegrator_tolerance = 1e-13");
    }
}
