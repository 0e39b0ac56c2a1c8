//! `pneubench pil`: the firmware (firmware/mcu, built here for thumbv7em-none-eabihf) in
//! `qemu-system-arm`, the plant on the PC, in lockstep, against `simulate --control sampled`
//! of the same config. QEMU is required: without it these tests fail, they do not skip.

mod common;
use common::{
    PRESSURE_LOOP, ROBUST_RECIPE, assert_the_pressure_loop_matters,
    assert_the_recipes_new_keys_matter, pneubench, scratch, simulated_counts,
};

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// Builds the firmware (a no-op when it is up to date) and returns its ELF.
fn firmware() -> &'static Path {
    static ELF: OnceLock<PathBuf> = OnceLock::new();
    ELF.get_or_init(|| {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        // From its own directory: that is where cargo finds its .cargo/config.toml (target).
        let status = Command::new(env!("CARGO"))
            .args(["build", "--release"])
            .current_dir(root.join("firmware/mcu"))
            .env_remove("CARGO_TARGET_DIR")
            .env_remove("RUSTFLAGS")
            .env_remove("CARGO_ENCODED_RUSTFLAGS")
            .status()
            .expect("cargo runs");
        assert!(status.success(), "the firmware does not build");
        root.join("firmware/mcu/target/thumbv7em-none-eabihf/release/pneubench-mcu")
    })
}

type Rows = Vec<std::collections::HashMap<String, String>>;

fn rows(path: &Path) -> Rows {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let headers = reader.headers().unwrap().clone();
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            headers
                .iter()
                .zip(r.iter())
                .map(|(h, v)| (h.to_string(), v.to_string()))
                .collect()
        })
        .collect()
}

fn num(row: &std::collections::HashMap<String, String>, key: &str) -> f64 {
    row[key].parse().unwrap()
}

/// Runs CONFIG through `pil` and `simulate`; returns both traces.
fn pil_and_simulate(dir: &Path, config: &str) -> (Rows, Rows, serde_json::Value) {
    let path = dir.join("config.toml");
    std::fs::write(&path, config).unwrap();
    let path = path.to_str().unwrap();
    let pil_out = dir.join("pil");
    let output = pneubench(&[
        "pil",
        path,
        "--out",
        pil_out.to_str().unwrap(),
        "--firmware",
        firmware().to_str().unwrap(),
    ]);
    assert!(
        output.status.success(),
        "pil: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let sim_out = dir.join("sim");
    let output = pneubench(&["simulate", path, "--out", sim_out.to_str().unwrap()]);
    assert!(output.status.success());
    let figures: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(pil_out.join("firmware.json")).unwrap())
            .unwrap();
    (
        rows(&pil_out.join("trace.csv")),
        rows(&sim_out.join("trace.csv")),
        figures,
    )
}

/// The same tick on the firmware and in `simulate`: the same count and fault, and the same
/// valve voltages and pressure readings to the wire's resolution (1 uV, 1 Pa). (The lock
/// columns differ in meaning: the host's is the lock commanded, `simulate`'s the rig's lock,
/// which engages after its delay.)
fn assert_same_tick(
    pil: &std::collections::HashMap<String, String>,
    sim: &std::collections::HashMap<String, String>,
) {
    let tick = &sim["t_s"];
    assert_eq!(pil["t_s"], sim["t_s"]);
    assert_eq!(
        pil["encoder_counts"], sim["encoder_counts"],
        "count at {tick} s"
    );
    assert_eq!(pil["fault_code"], sim["fault_code"], "fault at {tick} s");
    for key in ["valve1_v", "valve2_v"] {
        let d = (num(pil, key) - num(sim, key)).abs();
        assert!(d <= 0.5e-6 + 1e-12, "{key} differs by {d} V at {tick} s");
    }
    for (p, s) in [("p1_pa", "p1_sensor_pa"), ("p2_pa", "p2_sensor_pa")] {
        let d = (num(pil, p) - num(sim, s)).abs();
        assert!(d <= 0.5, "{s} differs by {d} Pa at {tick} s");
    }
}

/// The 38.1 mm step, scheme 2 with Table 4.1's gains, on the realistic rig (fopdt valve,
/// 0.9 N static friction, 2000 counts/in, sensor noise on), count for count.
#[test]
fn pil_step_equals_simulate_sampled_count_for_count() {
    let dir = scratch("pil-step");
    let config = "[plant]\nvalve = \"fopdt\"\nstatic_friction_n = 0.9\n\
                  pressure_sensor_noise_pa = 400.0\nload_cell_noise_n = 0.05\n\
                  [controller]\nscheme = \"smc2\"\n[trajectory]\ntarget_mm = 38.1\n\
                  [run]\ncontrol = \"sampled\"\nduration_s = 2.0\nseed = 7\n";
    let (pil, sim, figures) = pil_and_simulate(&dir, config);
    assert_eq!(pil.len(), 2001, "a sample lost");
    assert_eq!(pil.len(), sim.len());
    for (p, s) in pil.iter().zip(&sim) {
        assert_same_tick(p, s);
    }
    let moved = num(&sim[2000], "encoder_counts");
    assert!(moved > 1400.0, "the step moved {moved} counts");
    // The firmware measured itself: a tick costs instructions, and fits the stack it has.
    let per_tick = figures["instructions_per_tick_mean"].as_f64().unwrap();
    assert!(per_tick > 1000.0, "{figures}");
    let stack = figures["stack_used_bytes"].as_u64().unwrap();
    assert!(stack > 0 && stack < figures["stack_reserved_bytes"].as_u64().unwrap());
}

/// The new velocity estimators (`vest` 3, 4 and 5) and the bias pressure (`bias`) on the
/// firmware: scheme 2 (the estimator's velocity in the law) with Levant's differentiator, with
/// the observer and with edge timing (the capture timer's latch carried in the sensor frame),
/// with both chambers biased, count for count. The observer runs in the
/// firmware's predictor, which assumes the thesis's 20 ms lag and 30 ms dead time: the config
/// tells the simulation's the same (`model_valve_dead_time_s`; the plant has none).
#[test]
fn pil_new_estimators_and_bias_equal_simulate() {
    for estimator in [
        "velocity_estimator = \"levant\"\n",
        "velocity_estimator = \"observer\"\n",
        "velocity_estimator = \"edge_timing\"\n",
    ] {
        let dir = scratch("pil-estimators");
        let config = format!(
            "[plant]\nvalve = \"fopdt\"\nstatic_friction_n = 0.9\n\
             [controller]\nscheme = \"smc2\"\nbias_pressure_pa = 100000.0\n\
             model_valve_dead_time_s = 0.03\n{estimator}\
             [trajectory]\ntarget_mm = 38.1\n[run]\ncontrol = \"sampled\"\nduration_s = 1.0\n"
        );
        let (pil, sim, _) = pil_and_simulate(&dir, &config);
        assert_eq!(pil.len(), 1001, "{estimator}: a sample lost");
        assert_eq!(pil.len(), sim.len());
        for (p, s) in pil.iter().zip(&sim) {
            assert_same_tick(p, s);
        }
        let moved = num(&sim[1000], "encoder_counts");
        assert!(moved > 1400.0, "{estimator}: the step moved {moved} counts");
    }
}

/// Every law beyond the thesis's three on the firmware, count for count: the predictor and
/// discrete-time schemes on a 30 ms dead-time valve (the firmware predictor's own 20 ms lag
/// and 30 ms dead time), the linear baselines with their default gains on the valve without
/// one (with it, their default gains run into the stroke limit). The firmware had refused a
/// board config with any of them (no ConfigAck). psmc and dsmc again along the sine of Table
/// 5.14 with a reference preview other than the default (35 ms, over `prvw`). And psmc under
/// edge timing (`vest` 5): the predictor started from the edge-timing state, the capture
/// carried in the sensor frame. And dsmc with the move profile and the mass estimate (over
/// `mvpf`), and with the robust recipe: the landing (over `mvld`), the friction and dead-time
/// estimates (over `estm`), the model's dead time 20 ms on the 30 ms valve; and pid over the
/// cascaded pressure loop (over `prlp`); each of those keys changes the run (the simulation
/// without it is another).
#[test]
fn pil_runs_every_law_as_simulate_does() {
    let step = "[trajectory]\ntarget_mm = 38.1\n";
    let sine = "reference_preview_s = 0.035\n[trajectory]\nkind = \"sine\"\n";
    let moves = "move_acceleration_mps2 = 20.0\nmove_speed_mps = 0.3\nmass_estimate = true\n\
                 measured_force = true\nbias_pressure_pa = 100000.0\n\
                 model_mass_kg = 0.268\n[trajectory]\ntarget_mm = 38.1\n";
    let robust = format!("{ROBUST_RECIPE}[trajectory]\ntarget_mm = 38.1\n");
    let cascade = format!("{PRESSURE_LOOP}{step}");
    for (scheme, dead_time, estimator, tail) in [
        ("psmc", 0.03, "difference", step),
        ("dsmc", 0.03, "difference", step),
        ("pid", 0.0, "difference", step),
        ("pva", 0.0, "difference", step),
        ("psmc", 0.03, "difference", sine),
        ("dsmc", 0.03, "difference", sine),
        ("psmc", 0.03, "edge_timing", step),
        ("dsmc", 0.03, "difference", moves),
        ("dsmc", 0.03, "difference", robust.as_str()),
        ("pid", 0.0, "difference", cascade.as_str()),
    ] {
        let dir = scratch(&format!("pil-{scheme}-{estimator}-{}", tail.len()));
        let config = format!(
            "[plant]\nvalve = \"fopdt\"\nvalve_time_constant_s = 0.02\n\
             valve_dead_time_s = {dead_time}\nstatic_friction_n = 0.9\n\
             [controller]\nscheme = \"{scheme}\"\nvelocity_estimator = \"{estimator}\"\n{tail}\
             [run]\ncontrol = \"sampled\"\nduration_s = 0.6\n"
        );
        let (pil, sim, _) = pil_and_simulate(&dir, &config);
        let scheme = format!("{scheme} {estimator}");
        assert_eq!(pil.len(), 601, "{scheme}: a sample lost");
        assert_eq!(pil.len(), sim.len());
        for (p, s) in pil.iter().zip(&sim) {
            let tick = &s["t_s"];
            assert_eq!(
                p["encoder_counts"], s["encoder_counts"],
                "{scheme} at {tick} s"
            );
            assert_eq!(p["fault_code"], s["fault_code"], "{scheme} at {tick} s");
            // The law's settings reach the board rounded to the wire's units; the predictor's
            // observer carries that difference (the emulated board over Bowler shows the
            // same 0.70 uV on psmc), so the outputs agree within 1 uV, not the wire's 0.5,
            // on the steps (the sine's moving reference carries it further: 1.4 uV on psmc).
            if tail != step && tail != cascade {
                continue;
            }
            for key in ["valve1_v", "valve2_v"] {
                let d = (num(p, key) - num(s, key)).abs();
                assert!(d <= 1e-6, "{scheme}: {key} differs by {d} V at {tick} s");
            }
        }
        let moved = num(&sim[600], "encoder_counts");
        assert!(moved > 100.0, "{scheme}: the run moved {moved} counts");
        if tail == robust || tail == cascade {
            let with = simulated_counts(&config);
            let sampled: Vec<i64> = sim
                .iter()
                .map(|r| r["encoder_counts"].parse().unwrap())
                .collect();
            assert_eq!(with, sampled, "{scheme}: simulate in-process");
            if tail == robust {
                assert_the_recipes_new_keys_matter(&config, &with, &scheme);
            } else {
                assert_the_pressure_loop_matters(&config, &with, &scheme);
            }
        }
    }
}

/// Faults injected into the plant: the firmware detects each at the tick the emulator's loop
/// does, and ends in the same safe state (fault latched, valves vented, lock engaged).
#[test]
fn pil_faults_end_in_the_safe_state_as_in_simulate() {
    let defaults = "[plant]\nvalve = \"fopdt\"\nstatic_friction_n = 0.9\n\
                    pressure_sensor_noise_pa = 300\n[controller]\nscheme = \"smc2\"\n\
                    [trajectory]\ntarget_mm = 38.1\n[run]\ncontrol = \"sampled\"\n\
                    duration_s = 0.6\nseed = 5\n[lock]\npresent = true\n\
                    engage_on_settle = false\n[supervisor]\nwatchdog_s = 0.1\n\
                    overshoot_guard_mm = 0.2\n";
    // (name, the supervisor's fault code, the fault)
    let faults = [
        (
            "encoder_jump",
            "5",
            "kind = \"encoder_jump\"\nstart_s = 0.1\ncounts = 500\n",
        ),
        (
            "pressure_sensor",
            "7",
            "kind = \"pressure_sensor_disconnected\"\nstart_s = 0.1\nchamber = 1\n",
        ),
        (
            "stuck_valve",
            "10",
            "kind = \"stuck_valve\"\nstart_s = 0.05\nchamber = 1\n",
        ),
        (
            "supply_loss",
            "9",
            "kind = \"supply_loss\"\nstart_s = 0.05\nsupply_pa = 0.0\n",
        ),
        (
            "encoder_lost",
            "6",
            "kind = \"encoder_lost\"\nstart_s = 0.05\n",
        ),
        (
            "load_cell",
            "8",
            "kind = \"load_cell_saturated\"\nstart_s = 0.1\n",
        ),
        (
            "overshoot_guard",
            "3",
            "kind = \"external_force\"\nstart_s = 0.45\nforce_n = 15.0\n",
        ),
    ];
    for (name, code, fault) in faults {
        let dir = scratch(&format!("pil-fault-{name}"));
        let config = format!("{defaults}[[faults]]\n{fault}");
        let (pil, sim, _) = pil_and_simulate(&dir, &config);
        let detected = sim
            .iter()
            .position(|r| r["fault_code"] != "0")
            .unwrap_or_else(|| panic!("{name}: simulate never detects it"));
        assert_eq!(
            sim[detected]["fault_code"], code,
            "{name}: simulate's fault"
        );
        assert_eq!(
            pil.len(),
            detected + 1,
            "{name}: the host stops at the fault"
        );
        for (p, s) in pil.iter().zip(&sim) {
            assert_same_tick(p, s);
        }
        let last = &pil[detected];
        assert_eq!(last["lock_engaged"], "1", "{name}: lock not commanded");
        let engaged = sim[detected..].iter().any(|r| r["lock_engaged"] == "1");
        assert!(engaged, "{name}: the rig's lock never engages in simulate");
        for key in ["valve1_v", "valve2_v"] {
            assert!(
                (num(last, key) - 2.0).abs() < 1e-6,
                "{name}: {key} not vented"
            );
        }
    }
}

/// `--bench`: on the M4F the law in f32 (FPU) costs a fraction of f64 (soft-float), and both
/// give the core's force to f32's precision.
#[test]
fn pil_bench_times_the_law_in_f64_and_f32() {
    let dir = scratch("pil-bench");
    let config = dir.join("c.toml");
    std::fs::write(&config, "[run]\ncontrol = \"sampled\"\nduration_s = 0.01\n").unwrap();
    let out = dir.join("o");
    let output = pneubench(&[
        "pil",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--firmware",
        firmware().to_str().unwrap(),
        "--bench",
        "20",
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let figures: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("firmware.json")).unwrap()).unwrap();
    let bench = &figures["bench_per_evaluation"];
    // One timer count is 5 instructions at -icount shift=3: a 2-instruction loop reads as 2.
    let calibration = bench["calibration_instructions_per_two_instruction_loop"]
        .as_f64()
        .unwrap();
    assert!((calibration - 2.0).abs() < 0.01, "{bench}");
    let rows = bench["law_and_chain"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    for row in rows {
        let cost = |k: &str| row[format!("{k}_instructions")].as_f64().unwrap();
        let force = |k: &str| row[format!("{k}_last_force_n")].as_f64().unwrap();
        assert!(cost("generic_f32") > 0.0, "{row}");
        assert!(cost("generic_f32") * 5.0 < cost("core_f64"), "{row}");
        assert_eq!(force("generic_f64"), force("core_f64"), "{row}");
        let relative = (force("generic_f32") - force("core_f64")).abs() / force("core_f64").abs();
        assert!(relative < 1e-5, "{row}");
    }
}

#[test]
fn pil_without_the_firmware_fails_clearly() {
    let dir = scratch("pil-missing");
    let config = dir.join("c.toml");
    std::fs::write(&config, "[run]\ncontrol = \"sampled\"\n").unwrap();
    let output = pneubench(&[
        "pil",
        config.to_str().unwrap(),
        "--out",
        dir.join("o").to_str().unwrap(),
        "--firmware",
        dir.join("nothing.elf").to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("no firmware at"));
}
