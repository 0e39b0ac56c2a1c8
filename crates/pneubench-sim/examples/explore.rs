//! Prints chapter 4 rise times for a plant and controller variant (exploration aid).
use pneubench_sim::{Config, Experiment};
fn main() {
    let plant = std::env::args()
        .nth(1)
        .unwrap_or_default()
        .replace("\\n", "\n");
    let controller = std::env::args()
        .nth(2)
        .unwrap_or_default()
        .replace("\\n", "\n");
    let run = std::env::args()
        .nth(3)
        .unwrap_or("control=\"continuous\"\nvalve_placeholder=0".into())
        .replace("\\n", "\n");
    for target in [6.35, 38.1, 69.85] {
        let mut line = format!("{target:6.2} mm:");
        for scheme in ["smc1", "smc2", "smc3"] {
            let text = format!(
                "[plant]\n{plant}\n[controller]\nscheme=\"{scheme}\"\n{controller}\n[trajectory]\ntarget_mm={target}\n[run]\n{run}\n"
            );
            let text = text.replace("valve_placeholder=0", "");
            let config = Config::from_toml_str(&text, "x").unwrap();
            let e = Experiment::from_config(&config, "x").unwrap();
            let m = e.simulate().metrics;
            line += &format!(
                "  {scheme} ttb={:?} os={:.4} sse={:.4}",
                m.time_to_band_s.map(|t| (t * 1000.0).round() / 1000.0),
                m.overshoot_mm.unwrap(),
                m.sse_mm.unwrap()
            );
        }
        println!("{line}");
    }
}
