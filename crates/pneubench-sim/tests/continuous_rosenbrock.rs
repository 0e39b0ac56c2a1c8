//! Continuous mode's Rosenbrock integrator against a tight-tolerance reference and the former
//! fixed step at many sub-steps: the whole trajectory, `time_to_band_s`, the boundary layer
//! without chatter, and determinism.

use pneubench_sim::{Config, Experiment, Outcome};

fn experiment(text: &str) -> Experiment {
    let config = Config::from_toml_str(text, "<test>").expect("config parses");
    Experiment::from_config(&config, "<test>").expect("config is valid")
}

fn nominal(scheme: &str, target_mm: f64, static_n: f64, run: &str) -> String {
    format!(
        "[plant]\nvalve = \"ideal\"\nencoder_counts_per_inch = 0\nstatic_friction_n = {static_n}\n\
         adc_bits = 0\n[controller]\nscheme = \"{scheme}\"\n[trajectory]\ntarget_mm = {target_mm}\n\
         [run]\ncontrol = \"continuous\"\nduration_s = 2.0\n{run}\n"
    )
}

fn max_position_gap(a: &Outcome, b: &Outcome) -> f64 {
    assert_eq!(a.trace.rows.len(), b.trace.rows.len());
    a.trace.max_position_gap(&b.trace)
}

/// The chapter 4 cases of the closed-loop tests: each scheme, short, nominal and long steps.
const CASES: [(f64, f64); 3] = [(6.35, 0.9), (38.1, 0.8), (69.85, 0.9)];

/// At the default tolerance (1e-6) the whole trajectory is within 5e-8 m of the Rosenbrock
/// solution at 1e-10 and `time_to_band_s` within 0.1 ms of it (measured on the nominal
/// 38.1 mm scheme 2 case: 7.4e-9 m and 2.1 us, `pneubench-bench continuous-accuracy`); the
/// 1e-10 solution itself agrees with the former explicit fixed step at 2000 sub-steps per
/// period within 1e-7 m (the fixed step's own first-order error) and to 0.1 ms.
#[test]
fn whole_trajectory_agrees_with_tight_references() {
    for scheme in ["smc1", "smc2", "smc3"] {
        for (target, static_n) in CASES {
            let reference = experiment(&nominal(
                scheme,
                target,
                static_n,
                "continuous_tolerance = 1e-10",
            ))
            .simulate();
            let ours = experiment(&nominal(scheme, target, static_n, "")).simulate();
            assert_eq!(ours.metrics.plant_integrator, "rosenbrock");
            let gap = max_position_gap(&ours, &reference);
            assert!(gap < 5e-8, "{scheme} {target}: position gap {gap:e} m");
            let ttb = |o: &Outcome| o.metrics.time_to_band_s.expect("reaches the band");
            let dt = (ttb(&ours) - ttb(&reference)).abs();
            assert!(
                dt < 1e-4,
                "{scheme} {target}: time_to_band differs by {dt} s"
            );
            if target == 38.1 {
                let fixed = experiment(&nominal(
                    scheme,
                    target,
                    static_n,
                    "continuous_integrator = \"fixed_step\"\nintegrator_substeps = 2000",
                ))
                .simulate();
                assert_eq!(fixed.metrics.plant_integrator, "fixed_step_continuous");
                let gap = max_position_gap(&fixed, &reference);
                assert!(gap < 1e-7, "{scheme} {target}: fixed step gap {gap:e} m");
                let dt = (ttb(&fixed) - ttb(&reference)).abs();
                assert!(
                    dt < 1e-4,
                    "{scheme} {target}: fixed step time_to_band {dt} s"
                );
            }
        }
    }
}

/// Inside the boundary layer the stiff reaching law (`s' = -(k/d)|s|^a s` for scheme 2) is
/// resolved: once the loop enters the layer, `s` changes sign at most twice on the trace
/// rows (an explicit step too long for the layer's rate would flip it every step).
/// Sign changes of `s` on the trace rows inside the boundary layer after it is first
/// entered, ignoring those where `|s|` stays under `floor` (round-off once `s` has converged).
fn flips_in_layer(text: &str, floor: f64) -> usize {
    let e = experiment(text);
    let d = e.law.gains.boundary;
    let rows = e.simulate().trace.rows;
    let entry = rows
        .iter()
        .position(|r| r.s.abs() < d)
        .expect("enters the boundary layer");
    let inside: Vec<f64> = rows[entry..]
        .iter()
        .map(|r| r.s)
        .filter(|s| s.abs() < d)
        .collect();
    inside
        .windows(2)
        .filter(|w| w[0] * w[1] < 0.0 && w[0].abs().max(w[1].abs()) > floor)
        .count()
}

/// Inside the boundary layer the stiff reaching law (`s' = -(k/d)|s|^a s` for scheme 2) is
/// resolved: once the loop enters the layer, `s` changes sign at most twice on the trace rows
/// with `|s|` above the integrator's own velocity scale, `tolerance * 0.1 m/s` (the floor of
/// its velocity error weight): 1e-7 m/s at the default 1e-6, where the rows are its dense
/// output between steps of several periods and `s`, converging by a factor of about 1e-3 per
/// period, is noise at 1e-9 m/s (measured); 1e-11 m/s at 1e-10, down to round-off. An
/// explicit step too long for the layer's rate would flip it every step, at the layer's scale.
#[test]
fn boundary_layer_is_resolved_without_chatter() {
    for (run, floor) in [("", 1e-7), ("continuous_tolerance = 1e-10", 1e-11)] {
        for scheme in ["smc1", "smc2", "smc3"] {
            for (target, static_n) in CASES {
                let flips = flips_in_layer(&nominal(scheme, target, static_n, run), floor);
                assert!(
                    flips <= 2,
                    "{scheme} {target} {run}: s changed sign {flips} times"
                );
            }
        }
    }
}

#[test]
fn same_config_gives_the_same_run_bit_for_bit() {
    let text = nominal("smc2", 38.1, 0.9, "");
    assert_eq!(experiment(&text).simulate(), experiment(&text).simulate());
}

/// The fopdt valve, without dead time or with one of at least a hundredth of the period, and
/// the second-order valve take the Rosenbrock path (their lags in the state,
/// `tests/continuous_valve_lag.rs`), as do the second-order valve without its second lag
/// (`valve_dead_time_s = 0`, the default: the first-order lag of its first) and the fopdt
/// valve with neither lag nor dead time (the ideal valve); the vent-dead-time valve and the
/// fopdt valve with a dead time but no lag, or with a shorter dead time, the fixed step.
#[test]
fn valves_outside_the_rosenbrock_path_keep_the_fixed_step() {
    let valve = |v: &str| nominal("smc2", 38.1, 0.9, "").replace("\"ideal\"", v);
    for (kind, integrator) in [
        ("\"fopdt\"", "rosenbrock"),
        ("\"fopdt\"\nvalve_dead_time_s = 0.005", "rosenbrock"),
        ("\"fopdt\"\nvalve_dead_time_s = 0.00001", "rosenbrock"),
        (
            "\"fopdt\"\nvalve_dead_time_s = 0.000009",
            "fixed_step_continuous",
        ),
        ("\"fopdt\"\nvalve_time_constant_s = 0", "rosenbrock"),
        (
            "\"fopdt\"\nvalve_time_constant_s = 0\nvalve_dead_time_s = 0.005",
            "fixed_step_continuous",
        ),
        ("\"second_order\"", "rosenbrock"),
        ("\"second_order\"\nvalve_dead_time_s = 0.03", "rosenbrock"),
        ("\"vent_dead_time\"", "rosenbrock"),
        (
            "\"vent_dead_time\"\nvalve_line_delay_s = 0.005",
            "rosenbrock",
        ),
        (
            "\"vent_dead_time\"\nvalve_line_delay_s = 0.000009",
            "fixed_step_continuous",
        ),
        (
            "\"vent_dead_time\"\nvalve_exhaust_time_constant_s = 0",
            "fixed_step_continuous",
        ),
    ] {
        let o = experiment(&valve(kind)).simulate();
        assert_eq!(o.metrics.plant_integrator, integrator, "{kind}");
    }
}

#[test]
fn continuous_tolerance_is_validated() {
    for bad in ["1e-12", "0.1", "-1e-6", "nan"] {
        let text = nominal("smc2", 38.1, 0.9, &format!("continuous_tolerance = {bad}"));
        let err = Config::from_toml_str(&text, "<test>")
            .map_err(|e| e.to_string())
            .and_then(|c| Experiment::from_config(&c, "<test>").map_err(|e| e.to_string()))
            .expect_err("rejected");
        assert!(err.contains("continuous_tolerance"), "{bad}: {err}");
    }
}

/// The chapter 4 sine (20 s, each scheme): its velocity reverses where the law's force is
/// within the friction, the case where a move-off followed by a stop 1e-12 s later had
/// stalled the integrator (a million steps per period). The run ends, and its trajectory is
/// within 1e-7 m of the 1e-10 solution.
#[test]
fn sine_reversals_do_not_stall() {
    for scheme in ["smc1", "smc2", "smc3"] {
        let text = |run: &str| {
            nominal(scheme, 38.1, 0.8, run)
                .replace("target_mm = 38.1", "kind = \"sine\"")
                .replace("duration_s = 2.0", "duration_s = 20.0")
        };
        let ours = experiment(&text("")).simulate();
        let reference = experiment(&text("continuous_tolerance = 1e-10")).simulate();
        assert_eq!(ours.trace.rows.len(), 20_001);
        let gap = max_position_gap(&ours, &reference);
        assert!(gap < 1e-7, "{scheme}: sine position gap {gap:e} m");
    }
}
