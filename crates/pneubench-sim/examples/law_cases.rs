//! The step and load cases of the always-on dead-time rig for one law, one line each:
//! `cargo run --release -p pneubench-sim --example law_cases -- SCHEME [KEY=VALUE ...]`, where
//! each `KEY=VALUE` is a `[controller]` key (for example `lambda=25`) or `plant.KEY=VALUE`.
//! Prints time to band, overshoot, steady-state error and the ratio to the bound per case, then
//! the worst ratio; the ramps and the sine with `ramps` / `sine` as the first extra argument.

use pneubench_sim::{Config, Experiment, Metrics};

fn run(text: &str) -> Metrics {
    let config = Config::from_toml_str(text, "<inline>").unwrap_or_else(|e| panic!("{e}"));
    Experiment::from_config(&config, "<inline>")
        .unwrap_or_else(|e| panic!("{e}"))
        .simulate()
        .metrics
}

fn main() {
    let mut args = std::env::args().skip(1);
    let scheme = args.next().unwrap_or_else(|| "dsmc".into());
    let mut controller = String::new();
    let mut plant = String::from("rig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.03\n");
    let mut mode = "steps".to_string();
    for a in args {
        if a == "ramps" || a == "sine" || a.starts_with("trace:") {
            mode = a;
            continue;
        }
        let (k, v) = a.split_once('=').expect("KEY=VALUE");
        if let Some(k) = k.strip_prefix("plant.") {
            if k == "valve_dead_time_s" || k == "rig" {
                plant = plant.replace("valve_dead_time_s = 0.03\n", "");
            }
            if k == "rig" {
                plant = plant.replace("rig = \"thesis_chapter_5\"\n", "");
            }
            plant.push_str(&format!("{k} = {v}\n"));
        } else {
            controller.push_str(&format!("{k} = {v}\n"));
        }
    }
    if mode == "ramps" {
        for speed in [1.0, 10.0, 50.0] {
            let text = format!(
                "[plant]\n{plant}[controller]\nscheme = \"{scheme}\"\n{controller}\n[trajectory]\nkind = \"ramp\"\ninitial_position_mm = 10.0\ntarget_mm = 50.0\nstep_time_s = 0.5\nramp_velocity_mm_per_s = {speed}\n[run]\nduration_s = {}\n",
                if speed < 5.0 { 42.0 } else { 6.0 }
            );
            let m = run(&text);
            println!(
                "ramp {speed} mm/s: tracking rms {:?} max {:?} fault {}",
                m.tracking_rms_mm, m.tracking_max_mm, m.fault
            );
        }
        return;
    }
    if mode == "sine" {
        let text = format!(
            "[plant]\n{plant}[controller]\nscheme = \"{scheme}\"\ngains = \"table_5_13\"\n{controller}\n[trajectory]\nkind = \"sine\"\n[run]\nduration_s = 20.0\n[metrics]\nrms_window_start_s = 2.0\n"
        );
        let m = run(&text);
        println!("sine rms {} mm fault {}", m.rms_error_mm, m.fault);
        return;
    }
    if let Some(case) = mode.strip_prefix("trace:") {
        // trace:LOAD:TARGET:KNOWN every 10 ms
        let parts: Vec<&str> = case.split(':').collect();
        let model = if parts[2] == "1" {
            ""
        } else {
            "model_mass_kg = 0.268\n"
        };
        let text = if parts[0] == "ramp" {
            format!(
                "[plant]\n{plant}[controller]\nscheme = \"{scheme}\"\n{controller}\n[trajectory]\nkind = \"ramp\"\ninitial_position_mm = 10.0\ntarget_mm = 50.0\nstep_time_s = 0.5\nramp_velocity_mm_per_s = {}\n[run]\nduration_s = {}\n",
                parts[1], parts[2]
            )
        } else {
            format!(
                "[plant]\n{plant}added_mass_kg = {}\n[controller]\nscheme = \"{scheme}\"\n{model}{controller}\n[trajectory]\nkind = \"step\"\ntarget_mm = {}\n[run]\nduration_s = 1.5\n",
                parts[0], parts[1]
            )
        };
        let config = Config::from_toml_str(&text, "<inline>").unwrap();
        let out = Experiment::from_config(&config, "<inline>")
            .unwrap()
            .simulate();
        for r in out.trace.rows.iter().step_by(5) {
            println!(
                "{:6.0} {:8.3} {:8.3} {:8.1} {:8.4} {:7.2} {:6.1} {:6.1}",
                r.t_s * 1000.0,
                r.x_m * 1000.0,
                r.error_m * 1000.0,
                r.v_mps * 1000.0,
                r.s,
                r.u_n,
                r.p1_pa / 1000.0,
                r.p2_pa / 1000.0
            );
        }
        return;
    }
    let mut worst: f64 = 0.0;
    let mut failures = 0;
    for known in [true, false] {
        for load in [0.0, 0.1, 0.5, 1.0] {
            for target in [6.35, 38.1, 69.85] {
                let model = if known { "" } else { "model_mass_kg = 0.268\n" };
                let text = format!(
                    "[plant]\n{plant}added_mass_kg = {load}\n[controller]\nscheme = \"{scheme}\"\n{model}{controller}\n[trajectory]\nkind = \"step\"\ntarget_mm = {target}\n[run]\nduration_s = 4.0\n"
                );
                let m = run(&text);
                let bound = m.time_optimal_bound_s.unwrap_or(f64::NAN);
                let ratio = m.time_to_band_s.map_or(f64::INFINITY, |t| t / bound);
                let over = m.overshoot_mm.unwrap_or(f64::INFINITY);
                let ok = m.time_to_band_s.is_some()
                    && over <= 0.0127 + 1e-9
                    && m.final_abs_error_mm <= 0.1;
                if !ok {
                    failures += 1;
                }
                worst = worst.max(ratio);
                println!(
                    "{} {load:>4} kg {target:>6} mm: band {:>8?} s  over {:>8.4} mm  sse {:>8.4?}  ratio {ratio:>6.2}  air {:?} {}{}",
                    if known { "known  " } else { "unknown" },
                    m.time_to_band_s.map(|t| (t * 1000.0).round() / 1000.0),
                    over,
                    m.sse_mm,
                    m.air_used_l,
                    if ok { "" } else { "FAIL " },
                    m.fault
                );
            }
        }
    }
    println!("failures {failures}, worst ratio {worst:.2}");
}
