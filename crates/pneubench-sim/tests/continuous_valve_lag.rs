//! Continuous mode's Rosenbrock integrator with the valves' states in its own (`valve =
//! "fopdt"`: without dead time, the realistic rig's valve, and with one; `valve =
//! "second_order"`; `valve = "vent_dead_time"`, the calibrated twin's): against itself at a
//! tight tolerance, against the fixed step converging toward it as its sub-steps grow, and the
//! lags (and the dead times) against their closed form.

use pneubench_sim::{Config, Experiment, Outcome};

fn experiment(text: &str) -> Experiment {
    let config = Config::from_toml_str(text, "<test>").expect("config parses");
    Experiment::from_config(&config, "<test>").expect("config is valid")
}

/// The realistic rig's valve (20 ms lag, no dead time) without quantisation, in continuous
/// mode, 2 s.
fn realistic(scheme: &str, target_mm: f64, static_n: f64, run: &str) -> String {
    with_dead_time(scheme, target_mm, static_n, 0.0, run)
}

/// [`realistic`] with the valve's dead time `dead_s`.
fn with_dead_time(scheme: &str, target_mm: f64, static_n: f64, dead_s: f64, run: &str) -> String {
    with_valve("fopdt", scheme, target_mm, static_n, dead_s, run)
}

/// [`realistic`] with the valve `valve` and its `valve_dead_time_s` (the fopdt valve's dead
/// time, the second-order valve's second time constant).
fn with_valve(
    valve: &str,
    scheme: &str,
    target_mm: f64,
    static_n: f64,
    dead_s: f64,
    run: &str,
) -> String {
    format!(
        "[plant]\nvalve = \"{valve}\"\nvalve_time_constant_s = 0.02\nvalve_dead_time_s = {dead_s}\n\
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
    a.trace.max_position_gap(&b.trace)
}

/// The fixed step at each of `substeps` (increasing) against `tight`: each run on the fixed
/// step, each gap at least `shrink` times smaller than the one before; the last gap, m.
fn fixed_step_converges(
    text: &dyn Fn(&str) -> String,
    tight: &Outcome,
    substeps: &[u32],
    shrink: f64,
    what: &str,
) -> f64 {
    let mut previous = f64::INFINITY;
    for &n in substeps {
        let run = experiment(&text(&fixed(n))).simulate();
        assert_eq!(
            run.metrics.plant_integrator, "fixed_step_continuous",
            "{what}"
        );
        let gap = max_position_gap(&run, tight);
        assert!(
            gap < previous / shrink,
            "{what} {n} sub-steps: gap {gap:e} m after {previous:e} m"
        );
        previous = gap;
    }
    previous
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
/// reference the law's command is constant, so each chamber follows eq. 3.9 in closed form
/// from vented: `p(t) = u (1 - exp(-(t - t0) / tau))` after the dead time `t0`, 0 before
/// it, to 1e-9 relative (of `u`) on every row at the tight tolerance and to 1e-6 at the
/// default one (measured, forward and backward, without and with a dead time of 10.5 ms, not
/// a whole number of periods: at most 5.9e-11 and 5.3e-7).
#[test]
fn chamber_pressure_follows_the_lag_in_closed_form() {
    for (run, bound, dead) in [
        ("continuous_tolerance = 1e-10", 1e-9, 0.0),
        ("", 1e-6, 0.0),
        ("continuous_tolerance = 1e-10", 1e-9, 0.0105),
        ("", 1e-6, 0.0105),
    ] {
        for target in [80.0, 20.0] {
            let text = with_dead_time("smc2", target, 200.0, dead, run)
                .replace("duration_s = 2.0", "duration_s = 0.2")
                .replace("[trajectory]", "[trajectory]\ninitial_position_mm = 50");
            let worst = held_chamber_error(&experiment(&text).simulate(), lag_from(dead));
            assert!(
                worst <= bound,
                "{run} {target} {dead}: relative error {worst:e}"
            );
        }
    }
}

/// The 20 ms lag's response to a unit step at `start_s` from vented, `1 - exp(-(t - start_s)
/// / 0.02 s)` after it, 0 before.
fn lag_from(start_s: f64) -> impl Fn(f64) -> f64 {
    move |t| {
        if t < start_s {
            0.0
        } else {
            1.0 - (-(t - start_s) / 0.02).exp()
        }
    }
}

/// A held piston's run on the Rosenbrock path under a constant command `u` (its first
/// row's): the largest gap, relative to the larger command, of either chamber's pressure from
/// its closed form `u response(t)`.
fn held_chamber_error(o: &Outcome, response: impl Fn(f64) -> f64) -> f64 {
    assert_eq!(o.metrics.plant_integrator, "rosenbrock");
    let rows = &o.trace.rows;
    let command = [rows[0].p1_cmd_pa, rows[0].p2_cmd_pa];
    let scale = command[0].max(command[1]);
    assert!(scale > 1e5, "{command:?}");
    let mut worst = 0.0f64;
    for row in rows {
        assert!(row.stuck, "t = {}: moved", row.t_s);
        let fraction = response(row.t_s);
        for (i, p) in [row.p1_pa, row.p2_pa].into_iter().enumerate() {
            worst = worst.max((p - command[i] * fraction).abs() / scale);
        }
    }
    worst
}

/// The default tolerance against 1e-10 and the fixed step at 20, 200, 2000 sub-steps against
/// 1e-10, with a dead time `dead_s`: the largest position gaps allowed (default, fixed step
/// at 2000), and whether `time_to_band_s` is compared (within 0.1 ms).
fn dead_time_case(dead_s: f64, bounds: (f64, f64), band: bool) {
    valve_case("fopdt", dead_s, bounds, band);
}

/// [`dead_time_case`] for the valve `valve`.
fn valve_case(valve: &str, dead_s: f64, bounds: (f64, f64), band: bool) {
    for scheme in ["smc1", "smc2", "smc3"] {
        let text = |run: &str| with_valve(valve, scheme, 38.1, 0.9, dead_s, run);
        let tight = experiment(&text("continuous_tolerance = 1e-10")).simulate();
        let ours = experiment(&text("")).simulate();
        assert_eq!(ours.metrics.plant_integrator, "rosenbrock");
        let gap = max_position_gap(&ours, &tight);
        assert!(gap < bounds.0, "{dead_s} {scheme}: position gap {gap:e} m");
        if band {
            let dt = (ttb(&ours) - ttb(&tight)).abs();
            assert!(dt < 1e-4, "{dead_s} {scheme}: time_to_band by {dt} s");
        }
        let what = format!("{dead_s} {scheme}");
        let previous = fixed_step_converges(&text, &tight, &[20, 200, 2000], 5.0, &what);
        assert!(
            previous < bounds.1,
            "{dead_s} {scheme}: fixed step gap {previous:e} m"
        );
        if band {
            let run = experiment(&text(&fixed(2000))).simulate();
            let dt = (ttb(&run) - ttb(&tight)).abs();
            assert!(
                dt < 1e-4,
                "{dead_s} {scheme}: fixed step time_to_band by {dt} s"
            );
        }
    }
}

/// A 1 ms dead time (the loop still settles into the band): the default tolerance within
/// 1e-7 m of 1e-10 over the whole run (measured 9.8e-9 to 2.7e-8 m, `time_to_band_s` within
/// 0.7 us); the fixed step converging at first order (measured at 20, 200, 2000 sub-steps:
/// about 1e-4, 1e-5, 1e-6 m), at 2000 within 2e-6 m and 0.1 ms (measured up to 1.2e-6 m and
/// 30 us).
#[test]
fn dead_time_of_one_period_agrees_with_tight_and_converging_references() {
    dead_time_case(0.001, (1e-7, 2e-6), true);
}

/// The thesis's measured 30 ms dead time, with which every scheme keeps oscillating (no
/// `time_to_band_s`): the whole run's positions, the default tolerance within 5e-6 m of 1e-10
/// (measured 7.3e-8 to 1.2e-6 m, the gap growing with the oscillation), the fixed step
/// converging at first order (measured about 1e-3, 1e-4, 1e-5 m), at 2000 sub-steps within
/// 5e-5 m (measured up to 1.4e-5 m).
#[test]
fn thesis_dead_time_agrees_with_tight_and_converging_references() {
    dead_time_case(0.03, (5e-6, 5e-5), false);
}

/// The second-order valve (eqs. 3.10 to 3.12, two lags in cascade, 20 ms and `t0`) with
/// `t0 = 1 ms` (the loop settles into the band): the default tolerance within 1e-7 m and 0.1
/// ms of 1e-10 (measured 8.7e-9 to 2.1e-8 m, `time_to_band_s` within 1.1 us); the fixed step
/// converging at first order (measured about 1e-4, 1e-5, 1e-6 m at 20, 200, 2000 sub-steps),
/// at 2000 within 2e-6 m and 0.1 ms (measured up to 1.2e-6 m and 29 us).
#[test]
fn second_order_valve_agrees_with_tight_and_converging_references() {
    valve_case("second_order", 0.001, (1e-7, 2e-6), true);
}

/// The second-order valve with the thesis's 30 ms as its second lag (every scheme keeps
/// oscillating): the default tolerance within 1e-6 m of 1e-10 over the whole run (measured
/// 1.0e-7 to 2.3e-7 m), the fixed step converging at first order (measured about 8e-4,
/// 8e-5, 8e-6 m), at 2000 sub-steps within 2e-5 m (measured up to 9.3e-6 m).
#[test]
fn second_order_valve_of_the_thesis_agrees_with_tight_and_converging_references() {
    valve_case("second_order", 0.03, (1e-6, 2e-5), false);
}

/// A held piston under a constant command (as in
/// [`chamber_pressure_follows_the_lag_in_closed_form`]) behind the second-order valve: from
/// vented, `p(t) = u + C exp(-t / tau) - (u + C) exp(-t / t0)` with `C = -u tau / (tau -
/// t0)` (the exact plant step's form; `p / u` is written below with `k = C / u`), to 1e-9
/// relative on every row at 1e-10 and 1e-6 at
/// the default tolerance (measured, forward and backward: at most 6.2e-11 and 5.8e-7).
#[test]
fn second_order_chamber_pressure_follows_its_closed_form() {
    let (tau, t0) = (0.02, 0.03);
    for (run, bound) in [("continuous_tolerance = 1e-10", 1e-9), ("", 1e-6)] {
        for target in [80.0, 20.0] {
            let text = with_valve("second_order", "smc2", target, 200.0, t0, run)
                .replace("duration_s = 2.0", "duration_s = 0.3")
                .replace("[trajectory]", "[trajectory]\ninitial_position_mm = 50");
            let k = -tau / (tau - t0);
            let worst = held_chamber_error(&experiment(&text).simulate(), |t| {
                1.0 + k * (-t / tau).exp() - (1.0 + k) * (-t / t0).exp()
            });
            assert!(worst <= bound, "{run} {target}: relative error {worst:e}");
        }
    }
}

#[test]
fn same_config_gives_the_same_run_bit_for_bit() {
    for dead in [0.0, 0.03] {
        let text = with_dead_time("smc2", 38.1, 0.9, dead, "");
        assert_eq!(experiment(&text).simulate(), experiment(&text).simulate());
    }
    let text = with_valve("second_order", "smc2", 38.1, 0.9, 0.03, "");
    assert_eq!(experiment(&text).simulate(), experiment(&text).simulate());
}

/// The chapter 4 sine (20 s) behind the realistic rig's valve and behind the second-order
/// valve (20 + 30 ms): velocity reversals inside the friction band, with the pressures
/// lagging. At each reversal the law's `mu_c sign(v)` makes its force jump, across `u = 0`:
/// that event, crossed by interpolation first, must still end in a stop (before that was
/// handled, the 1e-10 run slid through the 5 s reversal with the friction's direction wrong,
/// 8.5e-5 m off every other run). The runs end, every row within 1e-7 m of the 1e-10
/// solution with the fopdt valve (measured, each scheme: 3.9e-9 to 2.6e-8 m) and 5e-6 m with
/// the second-order one (1.2e-6 to 2.2e-6 m, the gap growing with the oscillation and
/// shrinking tenfold per tenfold tighter tolerance).
#[test]
fn sine_reversals_behind_the_valves_agree_with_the_tight_tolerance() {
    for (valve, t0, bound) in [("fopdt", 0.0, 1e-7), ("second_order", 0.03, 5e-6)] {
        for scheme in ["smc1", "smc2", "smc3"] {
            let text = |run: &str| {
                with_valve(valve, scheme, 38.1, 0.8, t0, run)
                    .replace("target_mm = 38.1", "kind = \"sine\"")
                    .replace("duration_s = 2.0", "duration_s = 20.0")
            };
            let ours = experiment(&text("")).simulate();
            let tight = experiment(&text("continuous_tolerance = 1e-10")).simulate();
            assert_eq!(ours.trace.rows.len(), 20_001);
            let gap = max_position_gap(&ours, &tight);
            assert!(gap < bound, "{valve} {scheme}: sine position gap {gap:e} m");
        }
    }
}

/// A lag valve with its time constants `tau` and `t0` (`valve_time_constant_s`,
/// `valve_dead_time_s`) on the realistic rig, scheme 2, 38.1 mm, 1 s.
fn lag_valve(valve: &str, tau: f64, t0: f64, run: &str) -> String {
    format!(
        "[plant]\nvalve = \"{valve}\"\nvalve_time_constant_s = {tau}\nvalve_dead_time_s = {t0}\n\
         encoder_counts_per_inch = 0\nstatic_friction_n = 0.9\nadc_bits = 0\n\
         [controller]\nscheme = \"smc2\"\n[trajectory]\ntarget_mm = 38.1\n\
         [run]\ncontrol = \"continuous\"\nduration_s = 1.0\n{run}\n"
    )
}

/// A second-order valve with one time constant zero is the first-order lag of the other (its
/// zero stage follows at once), and a lag valve with no time constant at all delivers its
/// target at once: continuous mode integrates them on the Rosenbrock paths of those limits
/// (the same run, bit for bit, as the fopdt valve without dead time and as the ideal valve;
/// they took the fixed step before), and the fixed step of the plant's own valve model
/// converges to them (at 2000 sub-steps within 2e-6 m over the whole run; measured 1.7e-7 m
/// for both second-order valves).
#[test]
fn degenerate_lag_valves_take_the_rosenbrock_paths_of_their_limits() {
    let ideal = "[plant]\nvalve = \"ideal\"\nencoder_counts_per_inch = 0\n\
                 static_friction_n = 0.9\nadc_bits = 0\n[controller]\nscheme = \"smc2\"\n\
                 [trajectory]\ntarget_mm = 38.1\n[run]\ncontrol = \"continuous\"\n\
                 duration_s = 1.0\n";
    let limits = [
        (
            lag_valve("second_order", 0.02, 0.0, ""),
            lag_valve("fopdt", 0.02, 0.0, ""),
        ),
        (
            lag_valve("second_order", 0.0, 0.02, ""),
            lag_valve("fopdt", 0.02, 0.0, ""),
        ),
        (lag_valve("second_order", 0.0, 0.0, ""), ideal.to_string()),
        (lag_valve("fopdt", 0.0, 0.0, ""), ideal.to_string()),
    ];
    for (degenerate, limit) in &limits {
        let ours = experiment(degenerate).simulate();
        let theirs = experiment(limit).simulate();
        assert_eq!(ours.metrics.plant_integrator, "rosenbrock", "{degenerate}");
        assert_eq!(max_position_gap(&ours, &theirs), 0.0, "{degenerate}");
        assert_eq!(ours.trace.rows, theirs.trace.rows, "{degenerate}");
        assert!(ours.trace.rows.last().is_some_and(|r| r.x_m > 0.03));
    }
    for (tau, t0) in [(0.02, 0.0), (0.0, 0.02)] {
        let tight = experiment(&lag_valve(
            "second_order",
            tau,
            t0,
            "continuous_tolerance = 1e-10",
        ))
        .simulate();
        let fixed = experiment(&lag_valve("second_order", tau, t0, &fixed(2000))).simulate();
        assert_eq!(fixed.metrics.plant_integrator, "fixed_step_continuous");
        let gap = max_position_gap(&fixed, &tight);
        assert!(
            gap < 2e-6,
            "second order {tau} {t0}: fixed step gap {gap:e} m"
        );
    }
}

/// The calibrated twin's valve (`thesis_chapter_5_vent_dead_time`: 30 ms from vent, 20 ms
/// filling, 5.04 ms exhausting, vented below 500 Pa) with the line delay `line_s`, without
/// quantisation, in continuous mode, 2 s, the 38.1 mm step.
fn vent(scheme: &str, line_s: f64, run: &str) -> String {
    format!(
        "[plant]\nrig = \"thesis_chapter_5_vent_dead_time\"\nvalve_line_delay_s = {line_s}\n\
         encoder_counts_per_inch = 0\nadc_bits = 0\n[controller]\nscheme = \"{scheme}\"\n\
         [trajectory]\ntarget_mm = 38.1\n[run]\ncontrol = \"continuous\"\nduration_s = 2.0\n\
         {run}\n"
    )
}

/// The vent-dead-time valve on the Rosenbrock path (its chambers vented or regulating, the
/// reopening `t_d` after a demand began a breakpoint, the demand edges events, or with a line
/// delay breakpoints `t_L` after they happened): the default tolerance within 1e-7 m of 1e-10
/// over the whole run and `time_to_band_s` within 0.1 ms (measured 3.5e-9 to 2.7e-8 m, within
/// 3.4 us; scheme 2 with the 5 ms line delay never settles, at either tolerance); the fixed
/// step, which counts both delays in whole sub-steps, converging toward it at first order
/// (measured at 20, 200, 2000 sub-steps: 6.3e-6 to 8.9e-6, 5.9e-7 to 8.6e-7, 5.7e-8 to
/// 8.6e-8 m without a line delay; 5.7e-5 to 2.4e-4, 5.8e-6 to 1.6e-5, 5.6e-7 to 2.6e-6 m with
/// 5 ms), so each tenfold refinement shrinks its gap at least fourfold, and at 2000 within
/// 5e-6 m.
#[test]
fn vent_valve_agrees_with_tight_and_converging_references() {
    for line_s in [0.0, 0.005] {
        for scheme in ["smc1", "smc2", "smc3"] {
            let text = |run: &str| vent(scheme, line_s, run);
            let tight = experiment(&text("continuous_tolerance = 1e-10")).simulate();
            let ours = experiment(&text("")).simulate();
            assert_eq!(ours.metrics.plant_integrator, "rosenbrock");
            let gap = max_position_gap(&ours, &tight);
            assert!(gap < 1e-7, "{line_s} {scheme}: position gap {gap:e} m");
            match (ours.metrics.time_to_band_s, tight.metrics.time_to_band_s) {
                (Some(a), Some(b)) => {
                    assert!(
                        (a - b).abs() < 1e-4,
                        "{line_s} {scheme}: {a} s against {b} s"
                    )
                }
                (a, b) => assert_eq!(a, b, "{line_s} {scheme}: time_to_band_s"),
            }
            let what = format!("{line_s} {scheme}");
            let previous = fixed_step_converges(&text, &tight, &[20, 200, 2000], 4.0, &what);
            assert!(
                previous < 5e-6,
                "{line_s} {scheme}: fixed step gap {previous:e} m"
            );
        }
    }
}

/// With `valve_vent_pressure_pa = 0` every target above 0 is a demand, so a demand begins
/// where the law's force passes from one chamber to the other and the target leaves 0; behind
/// a 5 ms line delay that edge is found on the accepted steps, where a sign test of `u_i -
/// P_v` alone does not see it (0 to positive) and the run went 23 mm from the fixed step's
/// limit. The default tolerance within 5e-7 m of 1e-10 (measured 2.1e-7 and 7.7e-8 m, schemes
/// 1 and 3), the fixed step converging toward it at first order (measured 1.2e-3, 1.3e-4,
/// 1.3e-5 m at 20, 200, 2000 sub-steps), within 5e-5 m at 2000.
#[test]
fn vent_valve_without_a_threshold_agrees_with_tight_and_converging_references() {
    for scheme in ["smc1", "smc3"] {
        let text = |run: &str| {
            vent(scheme, 0.005, run)
                .replace("adc_bits = 0", "adc_bits = 0\nvalve_vent_pressure_pa = 0")
        };
        let tight = experiment(&text("continuous_tolerance = 1e-10")).simulate();
        let ours = experiment(&text("")).simulate();
        assert_eq!(ours.metrics.plant_integrator, "rosenbrock");
        let gap = max_position_gap(&ours, &tight);
        assert!(gap < 5e-7, "{scheme}: position gap {gap:e} m");
        let previous = fixed_step_converges(&text, &tight, &[20, 200, 2000], 4.0, scheme);
        assert!(previous < 5e-5, "{scheme}: fixed step gap {previous:e} m");
    }
}

/// A held piston (static friction above the largest pressure force) under a step's constant
/// command behind the vent-dead-time valve: the driven chamber stays vented at 0 Pa for the
/// line delay and the delay from vent, `t_L + t_d`, then fills as `p(t) = u (1 - exp(-(t -
/// t_L - t_d) / tau_f))`; the other, commanded 0, stays at 0. To 1e-9 relative (of `u`) on
/// every row at 1e-10 and 1e-6 at the default tolerance, forward and backward, with a delay
/// from vent that is not a whole number of periods (30.5 ms), without and with a line delay
/// of 2.5 ms (measured: at most 5.9e-11 and 5.3e-7).
#[test]
fn vent_chamber_pressure_follows_its_closed_form() {
    for (run, bound) in [("continuous_tolerance = 1e-10", 1e-9), ("", 1e-6)] {
        for line_s in [0.0, 0.0025] {
            for target in [80.0, 20.0] {
                let text = vent("smc2", line_s, run)
                    .replace(
                        "adc_bits = 0",
                        "adc_bits = 0\nstatic_friction_n = 200\nvalve_dead_time_s = 0.0305",
                    )
                    .replace("duration_s = 2.0", "duration_s = 0.2")
                    .replace(
                        "target_mm = 38.1",
                        &format!("target_mm = {target}\ninitial_position_mm = 50"),
                    );
                let worst =
                    held_chamber_error(&experiment(&text).simulate(), lag_from(line_s + 0.0305));
                assert!(
                    worst <= bound,
                    "{run} {line_s} {target}: relative error {worst:e}"
                );
            }
        }
    }
}

/// A trapped idle chamber (`idle_chamber = "trapped"`) behind the realistic rig's fopdt valve
/// or the calibrated twin's vent valve, without quantisation, continuous mode, 2 s, the 38.1
/// mm step, with the polytropic index `n`.
fn trapped(valve_rig: &str, scheme: &str, n: f64, run: &str) -> String {
    format!(
        "[plant]\nrig = \"{valve_rig}\"\nidle_chamber = \"trapped\"\npolytropic_index = {n}\n\
         encoder_counts_per_inch = 0\nadc_bits = 0\n[controller]\nscheme = \"{scheme}\"\n\
         [trajectory]\ntarget_mm = 38.1\n[run]\ncontrol = \"continuous\"\nduration_s = 2.0\n\
         {run}\n"
    )
}

/// The trapped idle chamber on the Rosenbrock path (a shut valve's chamber `p' = -n (p +
/// P_atm) V' / V`): the default tolerance within 1e-7 m of 1e-10 over the whole run (measured
/// 5.8e-9 to 2.7e-8 m; none of these runs settles in the band: the trapped air springs the
/// piston back), and the fixed step, which holds a trapped pressure over each sub-step, closer
/// at 2000 sub-steps than at 20 and within 1e-6 m of it (measured 7.5e-6 to 7.2e-5 m at 20,
/// 1.6e-7 to 5.9e-7 m at 2000).
#[test]
fn trapped_chamber_agrees_with_tight_and_converging_references() {
    for rig in ["thesis_chapter_5", "thesis_chapter_5_vent_dead_time"] {
        for scheme in ["smc1", "smc2", "smc3"] {
            let text = |run: &str| trapped(rig, scheme, 1.0, run);
            let tight = experiment(&text("continuous_tolerance = 1e-10")).simulate();
            let ours = experiment(&text("")).simulate();
            assert_eq!(ours.metrics.plant_integrator, "rosenbrock");
            let gap = max_position_gap(&ours, &tight);
            assert!(gap < 1e-7, "{rig} {scheme}: position gap {gap:e} m");
            let coarse = experiment(&text(&fixed(20))).simulate();
            let fine = experiment(&text(&fixed(2000))).simulate();
            let (coarse, fine) = (
                max_position_gap(&coarse, &tight),
                max_position_gap(&fine, &tight),
            );
            assert!(
                fine < coarse && fine < 1e-6,
                "{rig} {scheme}: fixed step gaps {coarse:e} m at 20, {fine:e} m at 2000"
            );
        }
    }
}

/// While a chamber's valve is shut its air keeps `(p + P_atm) V^n` (the trapped model's
/// invariant): between consecutive rows whose command both shut the chamber (at or below
/// `valve_vent_pressure_pa`: the pressure moved with the volume alone), the invariant of each
/// chamber holds to 1e-9 relative at the tight tolerance and 1e-6 at the default one,
/// isothermal and adiabatic, on both valves, forward (the rod side shut) and backward (the
/// bore side shut) (measured at most 3.7e-12 and 4.0e-8).
#[test]
fn a_trapped_chamber_keeps_its_air() {
    for (run, bound) in [("continuous_tolerance = 1e-10", 1e-9), ("", 1e-6)] {
        for rig in ["thesis_chapter_5", "thesis_chapter_5_vent_dead_time"] {
            let mut shut_rows = [0usize; 2];
            for (n, backward) in [(1.0, false), (1.0, true), (1.4, false), (1.4, true)] {
                let mut text = trapped(rig, "smc1", n, run);
                if backward {
                    text = text.replace(
                        "target_mm = 38.1",
                        "target_mm = 20\ninitial_position_mm = 60",
                    );
                }
                let e = experiment(&text);
                let o = e.simulate();
                let rig_parameters = &e.plant.rig;
                let (a1, a2) = (
                    rig_parameters.bore_area_m2(),
                    rig_parameters.rod_side_area_m2(),
                );
                let (v0, stroke) = (e.plant.chambers.dead_volume_m3, rig_parameters.stroke_m);
                let volume = |i: usize, x: f64| {
                    if i == 0 {
                        v0 + a1 * x
                    } else {
                        v0 + a2 * (stroke - x)
                    }
                };
                let vent_pa = e.plant.valve.vent_pressure_pa;
                let invariant = |p: f64, volume: f64| (p + 101_325.0) * volume.powf(n);
                let mut worst = 0.0f64;
                for pair in o.trace.rows.windows(2) {
                    let (a, b) = (&pair[0], &pair[1]);
                    let commands = [(a.p1_cmd_pa, b.p1_cmd_pa), (a.p2_cmd_pa, b.p2_cmd_pa)];
                    let pressures = [(a.p1_pa, b.p1_pa), (a.p2_pa, b.p2_pa)];
                    for i in 0..2 {
                        if commands[i].0 > vent_pa || commands[i].1 > vent_pa {
                            continue;
                        }
                        shut_rows[i] += 1;
                        let before = invariant(pressures[i].0, volume(i, a.x_m));
                        let after = invariant(pressures[i].1, volume(i, b.x_m));
                        worst = worst.max((after - before).abs() / before);
                    }
                }
                assert!(
                    worst <= bound,
                    "{run} {rig} {n} {backward}: invariant off by {worst:e}"
                );
            }
            assert!(
                shut_rows[0] > 50 && shut_rows[1] > 50,
                "{rig}: shut rows {shut_rows:?}"
            );
        }
    }
}

/// Orifice chambers (`chamber_model = "orifice"`, the example's areas and dead volume) on the
/// realistic rig without quantisation, continuous mode, 2 s, the 38.1 mm step, with extra
/// `[plant]` keys.
fn orifice(scheme: &str, plant: &str, run: &str) -> String {
    format!(
        "[plant]\nrig = \"thesis_chapter_5\"\nchamber_model = \"orifice\"\n\
         orifice_fill_area_m2 = 2e-7\nchamber_dead_volume_m3 = 2e-6\n{plant}\n\
         encoder_counts_per_inch = 0\nadc_bits = 0\n[controller]\nscheme = \"{scheme}\"\n\
         [trajectory]\ntarget_mm = 38.1\n[run]\ncontrol = \"continuous\"\nduration_s = 2.0\n\
         {run}\n"
    )
}

/// Orifice chambers on the Rosenbrock path (6 states: each valve's output the regulator's
/// pilot, each chamber's pressure by the orifice flows and its volume, Richer and Hurmuzlu's
/// eq. 13, the analytic Jacobian of the flows): the default tolerance within 1e-6 m of 1e-10
/// over the whole run (measured 2.5e-8 to 5.6e-7 m; scheme 1 creeps into the band at 2 s and
/// is the loosest) and `time_to_band_s` within 0.1 ms where it settles; the fixed step (the
/// pilots held at their mean over each sub-step) converging toward it at first order
/// (measured at 20 and 200 sub-steps: 5.7e-5 to 7.2e-4 and 5.4e-6 to 1.3e-4 m; scheme 2
/// behind the fopdt valve 6.9e-7 m at 2000), each tenfold refinement shrinking its gap at
/// least threefold, within 2e-4 m at 200 and 2e-6 m at 2000. Behind the fopdt valve for each
/// scheme, and scheme 2 behind the vent valve and with a trapped idle chamber.
#[test]
fn orifice_chambers_agree_with_tight_and_converging_references() {
    for (scheme, plant) in [
        ("smc1", ""),
        ("smc2", ""),
        ("smc3", ""),
        ("smc2", "valve = \"vent_dead_time\""),
        ("smc2", "idle_chamber = \"trapped\""),
    ] {
        let text = |run: &str| orifice(scheme, plant, run);
        let tight = experiment(&text("continuous_tolerance = 1e-10")).simulate();
        let ours = experiment(&text("")).simulate();
        assert_eq!(ours.metrics.plant_integrator, "rosenbrock");
        let gap = max_position_gap(&ours, &tight);
        assert!(gap < 1e-6, "{scheme} {plant}: position gap {gap:e} m");
        if let (Some(a), Some(b)) = (ours.metrics.time_to_band_s, tight.metrics.time_to_band_s) {
            assert!(
                (a - b).abs() < 1e-4,
                "{scheme} {plant}: {a} s against {b} s"
            );
        }
        // The fixed step's orifice chambers are adaptive within each sub-step: 2000 sub-steps
        // cost seconds a run, so only the fopdt valve's scheme 2 goes that far.
        let finest = if scheme == "smc2" && plant.is_empty() {
            2000
        } else {
            200
        };
        let counts: Vec<u32> = [20, 200, 2000]
            .into_iter()
            .filter(|&n| n <= finest)
            .collect();
        let what = format!("{scheme} {plant}");
        let previous = fixed_step_converges(&text, &tight, &counts, 3.0, &what);
        let bound = if finest == 2000 { 2e-6 } else { 2e-4 };
        assert!(
            previous < bound,
            "{scheme} {plant}: fixed step gap {previous:e} m at {finest} sub-steps"
        );
    }
}

/// A held piston (fixed chamber volumes) behind a valve of 0.1 ms lag, commanded full
/// pressure: once the pilot is up (after 5 ms) the supply orifice is fully open and the flow
/// choked while the chamber is below the critical ratio of the supply (`P < 0.528 P_s`,
/// absolute), so the pressure rises at the constant rate `R T alpha_in A_fill C1 P_s /
/// (sqrt(T) V)` (eq. 13 with the choked flow, no volume change); the idle chamber, its pilot
/// and its pressure at atmosphere, has no flow and stays at 0 Pa gauge. The rise between rows
/// to 1e-9 relative of that rate at both tolerances (measured at most 2.3e-14: the rate is
/// constant, which the method integrates exactly), forward and backward.
#[test]
fn a_held_chamber_fills_at_the_choked_rate() {
    use pneubench_plant::orifice::{GAS_CONSTANT, TEMPERATURE_K, c1, critical_ratio};
    const ATM: f64 = 101_325.0;
    for run in ["continuous_tolerance = 1e-10", ""] {
        for (target, chamber) in [(80.0, 0usize), (20.0, 1)] {
            let text = orifice(
                "smc2",
                "static_friction_n = 200\nvalve_time_constant_s = 0.0001",
                run,
            )
            .replace("duration_s = 2.0", "duration_s = 0.06")
            .replace(
                "target_mm = 38.1",
                &format!("target_mm = {target}\ninitial_position_mm = 50"),
            );
            let e = experiment(&text);
            let o = e.simulate();
            assert_eq!(o.metrics.plant_integrator, "rosenbrock");
            let rig = &e.plant.rig;
            let x = 0.05;
            let volume = e.plant.chambers.dead_volume_m3
                + if chamber == 0 {
                    rig.bore_area_m2() * x
                } else {
                    rig.rod_side_area_m2() * (rig.stroke_m - x)
                };
            let o_params = e.plant.chambers.orifice.expect("orifice chambers");
            let supply = ATM + o_params.supply_pa;
            let rate = GAS_CONSTANT
                * TEMPERATURE_K
                * o_params.alpha_in
                * o_params.fill_area_m2
                * c1()
                * supply
                / (TEMPERATURE_K.sqrt() * volume);
            let pressure = |row: &pneubench_sim::TraceRow| {
                if chamber == 0 {
                    (row.p1_pa, row.p2_pa)
                } else {
                    (row.p2_pa, row.p1_pa)
                }
            };
            let mut worst = 0.0f64;
            let mut checked = 0;
            for pair in o.trace.rows.windows(2) {
                let (a, b) = (&pair[0], &pair[1]);
                assert!(a.stuck, "t = {}: moved", a.t_s);
                let ((pa, idle), (pb, _)) = (pressure(a), pressure(b));
                assert!(
                    idle.abs() < 1e-6,
                    "t = {}: idle chamber at {idle} Pa",
                    a.t_s
                );
                if a.t_s < 0.005 || pb + ATM > 0.95 * critical_ratio() * supply {
                    continue;
                }
                checked += 1;
                let slope = (pb - pa) / (b.t_s - a.t_s);
                worst = worst.max((slope - rate).abs() / rate);
            }
            assert!(checked >= 10, "{run} {target}: {checked} rows checked");
            assert!(worst <= 1e-9, "{run} {target}: rate off by {worst:e}");
        }
    }
}

/// Trapped air compressed past the valve's limit (the bore side's larger area pushing the rod
/// side's shut chamber above a 350 kPa `max_pressure_pa`) is clipped to the limit where the
/// valve reopens, as the plant's valve clips its output (without the clip the run stayed 1.2e-3
/// m from the fixed step's limit at every sub-step count): a hold at 105 mm, then a point at
/// 50 mm. The default tolerance within 1e-7 m of 1e-10 (measured 1.6e-8 m), the fixed step
/// converging toward it at first order (measured 6.4e-6, 6.4e-7, 6.3e-8 m at 20, 200, 2000
/// sub-steps), within 5e-7 m at 2000.
#[test]
fn a_trapped_chamber_reopens_within_the_valves_range() {
    let text = |run: &str| {
        format!(
            "[plant]\nrig = \"thesis_chapter_5\"\nencoder_counts_per_inch = 0\nadc_bits = 0\n\
             idle_chamber = \"trapped\"\npolytropic_index = 1.4\nmax_pressure_pa = 350000\n\
             [controller]\nscheme = \"smc2\"\n[trajectory]\nkind = \"points\"\n\
             [[trajectory.points]]\nt_s = 0.0\nposition_mm = 105\n\
             [[trajectory.points]]\nt_s = 0.35\nposition_mm = 105\n\
             [[trajectory.points]]\nt_s = 0.36\nposition_mm = 50\n\
             [run]\ncontrol = \"continuous\"\nduration_s = 0.7\n{run}\n"
        )
    };
    let tight = experiment(&text("continuous_tolerance = 1e-10")).simulate();
    let ours = experiment(&text("")).simulate();
    assert_eq!(ours.metrics.plant_integrator, "rosenbrock");
    assert!(
        tight.trace.rows.iter().any(|r| r.p2_pa > 350_000.0),
        "the trapped air is not compressed past the limit"
    );
    let gap = max_position_gap(&ours, &tight);
    assert!(gap < 1e-7, "position gap {gap:e} m");
    let previous = fixed_step_converges(&text, &tight, &[20, 200, 2000], 4.0, "reopening");
    assert!(previous < 5e-7, "fixed step gap {previous:e} m");
}
