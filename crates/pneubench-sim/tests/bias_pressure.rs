//! The bias-pressure mapping (`[controller] bias_pressure_pa`, `pneubench_core::bias`) on the
//! always-on 30 ms dead-time rig of the control issue (20 ms lag, static friction 0.9 N, 2000
//! counts per inch, 1 kHz), with the discrete-time scheme `dsmc` and its default gains, over
//! the three steps and loads 0, 0.1, 0.5 and 1 kg, known and unknown to the law:
//!
//! - with a trapped idle chamber (`idle_chamber = "trapped"`) no case settles without a bias
//!   (the compressed idle chamber holds the piston short) and every case settles with one;
//! - with the valve whose dead time applies from vent (`valve = "vent_dead_time"`) every case
//!   settles with a bias as without;
//! - the commanded pressures stay within `[P_min, P_max]` while the law drives, their force is
//!   the law's where not saturated, and the air used rises with the bias.

use pneubench_sim::{Config, Experiment, Metrics, Outcome};

const TARGETS_MM: [f64; 3] = [6.35, 38.1, 69.85];
const LOADS_KG: [f64; 4] = [0.0, 0.1, 0.5, 1.0];
/// One encoder count, mm.
const COUNT_MM: f64 = 25.4 / 2000.0;

fn simulate(plant: &str, controller: &str, target_mm: f64, load_kg: f64, known: bool) -> Outcome {
    let model = if known { "" } else { "model_mass_kg = 0.268\n" };
    let text = format!(
        "[plant]\nrig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.03\nadded_mass_kg = {load_kg}\n\
         {plant}\n[controller]\nscheme = \"dsmc\"\n{model}{controller}\n\
         [trajectory]\nkind = \"step\"\ntarget_mm = {target_mm}\n[run]\nduration_s = 4.0\n"
    );
    let config = Config::from_toml_str(&text, "<inline>").unwrap();
    Experiment::from_config(&config, "<inline>")
        .unwrap()
        .simulate()
}

fn settled(m: &Metrics, ratio: f64) -> bool {
    let bound = m.time_optimal_bound_s.unwrap();
    m.time_to_band_s.is_some_and(|t| t / bound < ratio)
        && m.overshoot_mm.unwrap_or(f64::INFINITY) <= COUNT_MM + 1e-9
        && m.sse_mm.unwrap_or(f64::INFINITY) <= 0.1
        && m.final_abs_error_mm <= 0.1
}

/// Every case on `plant` with `controller`: (cases that settle below `ratio` times the bound,
/// the failures described).
fn cases(plant: &str, controller: &str, ratio: f64) -> (usize, Vec<String>) {
    let (mut ok, mut failures) = (0, Vec::new());
    for known in [true, false] {
        for load in LOADS_KG {
            for target in TARGETS_MM {
                let m = simulate(plant, controller, target, load, known).metrics;
                if settled(&m, ratio) {
                    ok += 1;
                } else {
                    failures.push(format!(
                        "known {known}, {load} kg, {target} mm: time to band {:?}, overshoot \
                         {:?} mm, sse {:?} mm, bound {:?}",
                        m.time_to_band_s, m.overshoot_mm, m.sse_mm, m.time_optimal_bound_s
                    ));
                }
            }
        }
    }
    (ok, failures)
}

const TRAPPED: &str = "idle_chamber = \"trapped\"\n";
const VENT: &str = "valve = \"vent_dead_time\"\n";
const BIAS: &str = "bias_pressure_pa = 100000.0\n";

#[test]
fn on_a_trapped_idle_chamber_only_the_bias_settles() {
    let (ok, _) = cases(TRAPPED, "", f64::INFINITY);
    assert_eq!(
        ok, 0,
        "without a bias the trapped chamber holds the piston short"
    );
    let (ok, failures) = cases(TRAPPED, BIAS, 15.0);
    assert!(failures.is_empty(), "{failures:#?}");
    assert_eq!(ok, 24);
}

#[test]
fn on_the_vent_dead_time_valve_the_bias_settles_every_case() {
    let (_, failures) = cases(VENT, BIAS, 15.0);
    assert!(failures.is_empty(), "{failures:#?}");
    let (_, failures) = cases(&format!("{VENT}{TRAPPED}"), BIAS, 15.0);
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn commanded_pressures_stay_in_range_and_give_the_law_force() {
    let (min_pa, max_pa) = (20_000.0, 689_476.0);
    let (a1, a2) = {
        let rig = pneubench_core::rig::RigParameters::default();
        (rig.bore_area_m2(), rig.rod_side_area_m2())
    };
    for plant in [VENT, TRAPPED] {
        for target in TARGETS_MM {
            let out = simulate(plant, BIAS, target, 0.5, false);
            let mut unsaturated = 0;
            for r in &out.trace.rows {
                for p in [r.p1_cmd_pa, r.p2_cmd_pa] {
                    assert!(p >= min_pa && p <= max_pa, "{plant} {target}: {p} Pa");
                }
                let f_max = max_pa * a1 - min_pa * a2;
                let f_min = min_pa * a1 - max_pa * a2;
                if r.u_n < f_max && r.u_n > f_min {
                    unsaturated += 1;
                    let given = r.p1_cmd_pa * a1 - r.p2_cmd_pa * a2;
                    assert!((given - r.u_n).abs() < 1e-9, "{given} N for {} N", r.u_n);
                }
            }
            assert!(unsaturated > out.trace.rows.len() / 2);
        }
    }
}

#[test]
fn air_used_rises_with_the_bias() {
    let air = |controller: &str| {
        simulate(VENT, controller, 38.1, 0.0, true)
            .metrics
            .air_used_l
            .unwrap()
    };
    let none = air("");
    let low = air(BIAS);
    let high = air("bias_pressure_pa = 300000.0\n");
    assert!(none < low && low < high, "{none} {low} {high} l");
}

#[test]
fn bad_bias_keys_are_refused_with_the_key_named() {
    for (controller, key) in [
        ("bias_pressure_pa = 1.0e7\n", "bias_pressure_pa"),
        ("bias_pressure_pa = 10000.0\n", "bias_pressure_pa"),
        ("bias_pressure_pa = nan\n", "bias_pressure_pa"),
        (
            "bias_pressure_pa = 100000.0\nbias_min_pressure_pa = 1000.0\n",
            "bias_min_pressure_pa",
        ),
        ("bias_min_pressure_pa = 30000.0\n", "bias_min_pressure_pa"),
    ] {
        let text = format!(
            "[plant]\nvalve = \"vent_dead_time\"\n[controller]\nscheme = \"dsmc\"\n{controller}"
        );
        let config = Config::from_toml_str(&text, "bias.toml").unwrap();
        let err = Experiment::from_config(&config, "bias.toml")
            .err()
            .unwrap_or_else(|| panic!("{controller} accepted"))
            .to_string();
        let named = format!("[controller] {key} = ");
        assert!(
            err.contains(&named) && err.contains("bias.toml"),
            "{controller}: {err}"
        );
    }
}

#[test]
fn the_effective_config_writes_the_least_pressure_and_gives_the_same_run() {
    let text = format!(
        "[plant]\nrig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.03\n{TRAPPED}\
         [controller]\nscheme = \"dsmc\"\n{BIAS}[trajectory]\nkind = \"step\"\ntarget_mm = 38.1\n\
         [run]\nduration_s = 2.0\n"
    );
    let config = Config::from_toml_str(&text, "<inline>").unwrap();
    let effective = config.effective();
    assert_eq!(
        effective.controller.bias_min_pressure_pa,
        Some(pneubench_core::bias::DEFAULT_MIN_PRESSURE_PA)
    );
    let run = |c: &Config| {
        Experiment::from_config(c, "<inline>")
            .unwrap()
            .simulate()
            .metrics
    };
    assert_eq!(run(&config), run(&effective));
}
