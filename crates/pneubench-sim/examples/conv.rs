//! Integrator convergence exploration.
use pneubench_sim::{Config, Experiment};
fn main() {
    let plant = std::env::args()
        .nth(1)
        .unwrap_or_default()
        .replace("\\n", "\n");
    let extra = std::env::args()
        .nth(2)
        .unwrap_or_default()
        .replace("\\n", "\n");
    for scheme in ["smc1", "smc2", "smc3"] {
        for target in [6.35, 38.1, 69.85] {
            let mut line = format!("{scheme} {target}:");
            for sub in [5, 10, 20, 40, 80, 160] {
                let text = format!(
                    "{plant}[controller]\nscheme=\"{scheme}\"\n[trajectory]\ntarget_mm={target}\n[run]\nintegrator_substeps={sub}\n{extra}"
                );
                let e = Experiment::from_config(&Config::from_toml_str(&text, "x").unwrap(), "x")
                    .unwrap();
                let m = e.simulate().metrics;
                line += &format!(" {:.4}", m.time_to_band_s.unwrap_or(f64::NAN));
            }
            println!("{line}");
        }
    }
}
