//! Continuous mode's Rosenbrock integrator with the first-order valve in its state (`valve =
//! "fopdt"`, no dead time, the realistic rig's valve): against itself at a tight tolerance,
//! against the fixed step converging toward it as its sub-steps grow, and the lag against
//! its closed form.

use pneubench_sim::{Config, Experiment, Outcome};

fn experiment(text: &str) -> Experiment {
    let config = Config::from_toml_str(text, "<test>").expect("config parses");
    Experiment::from_config(&config, "<test>").expect("config is valid")
}

/// The realistic rig's valve (20 ms lag, no dead time) without quantisation, in continuous
/// mode, 2 s.
fn realistic(scheme: &str, target_mm: f64, static_n: f64, run: &str) -> String {
    format!(
        "[plant]\nvalve = \"fopdt\"\nvalve_time_constant_s = 0.02\nvalve_dead_time_s = 0\n\
         encoder_counts_per_inch = 0\nstatic_friction_n = {static_n}\nadc_bits = 0\n\
         [controller]\nscheme = \"{scheme}\"\n[trajectory]\ntarget_mm = {target_mm}\n\
         [run]\ncontrol = \"continuous\"\nduration_s = 2.0\n{run}\n"
    )
}

fn fixed(substeps: u32) -> String {
    format!("continuous_integrator = \"fixed_step\"\nintegrator_substeps = {substeps}")
}

fn max_position_gap(a: &Outcome, b: &Outcome) -> f64 {
    assert_eq!(a.trace.rows.len(), b.trace.rows.len());
    a.trace
        .rows
        .iter()
        .zip(&b.trace.rows)
        .map(|(p, q)| (p.x_m - q.x_m).abs())
        .fold(0.0, f64::max)
}

fn ttb(o: &Outcome) -> f64 {
    o.metrics.time_to_band_s.expect("reaches the band")
}

/// At the default tolerance (1e-6) the whole trajectory is within 5e-8 m of the 1e-10
/// solution and `time_to_band_s` within 0.1 ms of it (measured on the 38.1 mm step: 3.8e-9
/// to 8.0e-9 m, under 3 us); the fixed step converges to the 1e-10 solution at first order
/// (measured 38.1 mm gaps at 20, 200, 2000 sub-steps: 1.3e-5, 1.3e-6, 1.3e-7 m for each
/// scheme), so each tenfold refinement shrinks its gap at least fivefold, and at 2000
/// sub-steps it is within 5e-7 m and 0.1 ms.
#[test]
fn whole_trajectory_agrees_with_tight_and_converging_references() {
    for scheme in ["smc1", "smc2", "smc3"] {
        for (target, static_n) in [(6.35, 0.9), (38.1, 0.9), (69.85, 0.8)] {
            let tight = experiment(&realistic(
                scheme,
                target,
                static_n,
                "continuous_tolerance = 1e-10",
            ))
            .simulate();
            let ours = experiment(&realistic(scheme, target, static_n, "")).simulate();
            assert_eq!(ours.metrics.plant_integrator, "rosenbrock");
            let gap = max_position_gap(&ours, &tight);
            assert!(gap < 5e-8, "{scheme} {target}: position gap {gap:e} m");
            let dt = (ttb(&ours) - ttb(&tight)).abs();
            assert!(dt < 1e-4, "{scheme} {target}: time_to_band by {dt} s");
            if target != 38.1 {
                continue;
            }
            let mut previous = f64::INFINITY;
            for substeps in [20, 200, 2000] {
                let run =
                    experiment(&realistic(scheme, target, static_n, &fixed(substeps))).simulate();
                assert_eq!(run.metrics.plant_integrator, "fixed_step_continuous");
                let gap = max_position_gap(&run, &tight);
                assert!(
                    gap < previous / 5.0,
                    "{scheme} {substeps} sub-steps: gap {gap:e} m after {previous:e} m"
                );
                previous = gap;
                if substeps == 2000 {
                    assert!(gap < 5e-7, "{scheme}: fixed step gap {gap:e} m");
                    let dt = (ttb(&run) - ttb(&tight)).abs();
                    assert!(dt < 1e-4, "{scheme}: fixed step time_to_band by {dt} s");
                }
            }
        }
    }
}

/// With the piston held (a static friction above the largest pressure force) and a step
/// reference the law's command is constant, so each chamber follows eq. 3.9's lag in closed
/// form from vented: `p(t) = u (1 - exp(-t / tau))`, to 1e-9 relative (of `u`) on every row
/// at the tight tolerance and to 1e-6 at the default one (measured, forward and backward:
/// 5.9e-11 and 5.3e-7).
#[test]
fn chamber_pressure_follows_the_lag_in_closed_form() {
    for (run, bound) in [("continuous_tolerance = 1e-10", 1e-9), ("", 1e-6)] {
        for target in [80.0, 20.0] {
            let text = realistic("smc2", target, 200.0, run)
                .replace("duration_s = 2.0", "duration_s = 0.2")
                .replace("[trajectory]", "[trajectory]\ninitial_position_mm = 50");
            let o = experiment(&text).simulate();
            assert_eq!(o.metrics.plant_integrator, "rosenbrock");
            let rows = &o.trace.rows;
            let command = [rows[0].p1_cmd_pa, rows[0].p2_cmd_pa];
            assert!(command[0].max(command[1]) > 1e5, "{command:?}");
            let scale = command[0].max(command[1]);
            let mut worst = 0.0f64;
            for row in rows {
                assert!(row.stuck, "t = {}: moved", row.t_s);
                let lag = 1.0 - (-row.t_s / 0.02).exp();
                for (i, p) in [row.p1_pa, row.p2_pa].into_iter().enumerate() {
                    worst = worst.max((p - command[i] * lag).abs() / scale);
                }
            }
            assert!(worst <= bound, "{run} {target}: relative error {worst:e}");
        }
    }
}

#[test]
fn same_config_gives_the_same_run_bit_for_bit() {
    let text = realistic("smc2", 38.1, 0.9, "");
    assert_eq!(experiment(&text).simulate(), experiment(&text).simulate());
}
