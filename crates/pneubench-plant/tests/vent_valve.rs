//! The valve whose dead time applies only on reopening from vent (`ValveKind::VentDeadTime`)
//! against its analytic responses, on both integrators: the exact per-tick step (dead time and
//! line delay fractions of a tick, located exactly) and the fixed-step valve (whole steps).
//!
//! Model (crate::valve): a vented chamber fills only after the target has stayed above the
//! vent threshold `P_v` for the dead time `t_d`, then `P = u (1 - exp(-(t - t_d) / tau_f))`;
//! a pressurised chamber follows a new target at once, filling with `tau_f` and exhausting
//! with `tau_e`; a vent command (`u <= P_v`) exhausts toward 0 with `tau_e`, and once below
//! `P_v` the chamber is vented again.

use pneubench_plant::{Plant, PlantParameters, Valve, ValveKind, ValveParameters};

const T: f64 = 1e-3;
const TOL: f64 = 1e-10;
const TAU_F: f64 = 0.02;
const TAU_E: f64 = 0.035;
const VENT: f64 = 2000.0;

fn valve_parameters(dead: f64, line: f64) -> ValveParameters {
    ValveParameters {
        kind: ValveKind::VentDeadTime,
        gain: 1.0,
        time_constant_s: TAU_F,
        dead_time_s: dead,
        max_pressure_pa: 689_476.0,
        exhaust_time_constant_s: TAU_E,
        vent_pressure_pa: VENT,
        line_delay_s: line,
    }
}

/// A plant held by a large static friction (the pressures do not depend on the motion).
fn plant(dead: f64, line: f64) -> Plant {
    let mut p = PlantParameters::thesis();
    p.valve = valve_parameters(dead, line);
    p.friction.static_forward_n = 1.0e3;
    p.friction.static_backward_n = 1.0e3;
    Plant::new(p, T, 0.05)
}

/// Runs `ticks` exact ticks with chamber 1 commanded `command(t)` (t at the tick's start),
/// chamber 2 vented; returns chamber 1's pressure at each tick's end.
fn run(plant: &mut Plant, ticks: usize, command: impl Fn(f64) -> f64) -> Vec<f64> {
    (0..ticks)
        .map(|n| {
            plant.advance_exact([command(n as f64 * T), 0.0], T, TOL, true);
            plant.state().chamber1_pa
        })
        .collect()
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() <= 1e-9 * 7e5, "{what}: {a} vs {b}");
}

/// A step from vent: flat (0 Pa) for the dead time, then `u (1 - exp(-(t - t_d) / tau_f))`,
/// with a dead time of 30.4 ms (a fraction of a tick, located exactly).
#[test]
fn step_from_vent_is_flat_for_the_dead_time_then_first_order() {
    let (dead, u) = (0.0304, 3.0e5);
    let mut p = plant(dead, 0.0);
    assert!(p.valve_mut(0).is_vented());
    for (n, pa) in run(&mut p, 200, |_| u).into_iter().enumerate() {
        let t = (n + 1) as f64 * T;
        let expected = if t <= dead {
            0.0
        } else {
            u * (1.0 - (-(t - dead) / TAU_F).exp())
        };
        close(pa, expected, &format!("t = {t}"));
    }
    assert!(!p.valve_mut(0).is_vented());
}

/// From a pressurised chamber: a higher target is followed at once with the fill lag, a lower
/// one with the exhaust lag; no dead time either way.
#[test]
fn pressurised_chamber_follows_without_dead_time() {
    let (dead, p1, p2, p3) = (0.03, 2.0e5, 4.0e5, 1.0e5);
    let mut p = plant(dead, 0.0);
    run(&mut p, 400, |_| p1);
    let start = p.state().chamber1_pa;
    assert!((start - p1).abs() < 1.0, "settled: {start}");
    for (n, pa) in run(&mut p, 100, |_| p2).into_iter().enumerate() {
        let t = (n + 1) as f64 * T;
        close(pa, p2 + (start - p2) * (-t / TAU_F).exp(), "fill");
    }
    let start = p.state().chamber1_pa;
    for (n, pa) in run(&mut p, 100, |_| p3).into_iter().enumerate() {
        let t = (n + 1) as f64 * T;
        close(pa, p3 + (start - p3) * (-t / TAU_E).exp(), "exhaust");
    }
}

/// A vent command exhausts with its own constant, `P0 exp(-t / tau_e)`; once the pressure is
/// below `P_v` the chamber is vented, and the next fill waits the dead time again. Told to
/// fill again before it got there, it fills at once.
#[test]
fn exhaust_and_the_vent_threshold() {
    let (dead, p0) = (0.03, 3.0e5);
    let mut p = plant(dead, 0.0);
    run(&mut p, 400, |_| p0);
    let start = p.state().chamber1_pa;
    // Vent for 20 ms (still above 2 kPa), then fill again: no dead time.
    let trace = run(&mut p, 20, |_| 0.0);
    for (n, pa) in trace.iter().enumerate() {
        close(*pa, start * (-((n + 1) as f64 * T) / TAU_E).exp(), "vent");
    }
    let before = p.state().chamber1_pa;
    assert!(before > VENT && !p.valve_mut(0).is_vented());
    let after = run(&mut p, 1, |_| p0)[0];
    close(
        after,
        p0 + (before - p0) * (-T / TAU_F).exp(),
        "refill at once",
    );
    // Vent until below the threshold: at t = tau_e ln(P/P_v) it is vented.
    run(&mut p, 400, |_| p0);
    let start = p.state().chamber1_pa;
    let crossing = TAU_E * (start / VENT).ln();
    let ticks = (crossing / T).ceil() as usize;
    run(&mut p, ticks - 1, |_| 0.0);
    assert!(!p.valve_mut(0).is_vented(), "above P_v at {} s", ticks - 1);
    run(&mut p, 1, |_| 0.0);
    assert!(p.valve_mut(0).is_vented(), "below P_v after {crossing} s");
    // Now the dead time again: the chamber keeps venting for 30 ms, then fills.
    let from = p.state().chamber1_pa;
    for (n, pa) in run(&mut p, 60, |_| p0).into_iter().enumerate() {
        let t = (n + 1) as f64 * T;
        let expected = if t <= dead {
            from * (-t / TAU_E).exp()
        } else {
            let at_open = from * (-dead / TAU_E).exp();
            p0 + (at_open - p0) * (-(t - dead) / TAU_F).exp()
        };
        close(pa, expected, &format!("refill from vent, t = {t}"));
    }
}

/// A target at or below the threshold never opens a vented valve; above it, it does after the
/// dead time; an interruption of the demand restarts the count.
#[test]
fn vent_threshold_and_interrupted_demand() {
    let dead = 0.03;
    let mut p = plant(dead, 0.0);
    assert!(run(&mut p, 500, |_| VENT).iter().all(|&pa| pa == 0.0));
    assert!(p.valve_mut(0).is_vented());
    // 20 ms of demand, one tick of vent, then demand again: fills 30 ms after the second start.
    let mut p = plant(dead, 0.0);
    let command = |t: f64| {
        if (0.02 - 1e-9..0.021 - 1e-9).contains(&t) {
            0.0
        } else {
            1.0e5
        }
    };
    let trace = run(&mut p, 100, command);
    let opens = 0.021 + dead;
    for (n, pa) in trace.into_iter().enumerate() {
        let t = (n + 1) as f64 * T;
        let expected = if t <= opens + 1e-12 {
            0.0
        } else {
            1.0e5 * (1.0 - (-(t - opens) / TAU_F).exp())
        };
        close(pa, expected, &format!("t = {t}"));
    }
}

/// The line delay is always in the loop: with 2.5 ms of line and 30 ms from vent, a step from
/// vent starts 32.5 ms later; a step of a pressurised chamber 2.5 ms later.
#[test]
fn line_delay_adds_to_both() {
    let (dead, line, u) = (0.03, 0.0025, 2.0e5);
    let mut p = plant(dead, line);
    let trace = run(&mut p, 300, |_| u);
    for (n, pa) in trace.iter().enumerate().take(100) {
        let t = (n + 1) as f64 * T;
        let expected = if t <= dead + line {
            0.0
        } else {
            u * (1.0 - (-(t - dead - line) / TAU_F).exp())
        };
        close(*pa, expected, &format!("from vent, t = {t}"));
    }
    let start = p.state().chamber1_pa;
    for (n, pa) in run(&mut p, 50, |_| 3.0e5).into_iter().enumerate() {
        let t = (n + 1) as f64 * T;
        let expected = if t <= line {
            u + (start - u) * (-t / TAU_F).exp()
        } else {
            let at = u + (start - u) * (-line / TAU_F).exp();
            3.0e5 + (at - 3.0e5) * (-(t - line) / TAU_F).exp()
        };
        close(pa, expected, &format!("pressurised, t = {t}"));
    }
}

/// The fixed-step valve (dead time and line in whole steps) gives the same pressures as the
/// exact step where both are multiples of the step, and its mean over a step is the integral
/// of the analytic response.
#[test]
fn fixed_step_valve_agrees_with_the_exact_step() {
    let (dead, line, dt) = (0.03, 0.002, 1e-4);
    let mut valve = Valve::new(&valve_parameters(dead, line), dt);
    let mut exact = plant(dead, line);
    let command = |t: f64| match t {
        t if t < 0.1 => 3.0e5,
        t if t < 0.13 => 1.0e5,
        t if t < 0.3 => 0.0,
        _ => 2.0e5,
    };
    for n in 0..400 {
        let t0 = n as f64 * T;
        exact.advance_exact([command(t0), 0.0], T, TOL, true);
        let mut end = 0.0;
        for _ in 0..10 {
            end = valve.step(command(t0));
        }
        close(end, exact.state().chamber1_pa, &format!("t = {}", t0 + T));
    }
    // The mean over a step while filling from vent: integral of u (1 - exp(-(t - t0)/tau)).
    let mut valve = Valve::new(&valve_parameters(0.001, 0.0), dt);
    for n in 0..200 {
        let step = valve.step_with_mean(1.0e5);
        let (a, b) = (n as f64 * dt - 0.001, (n + 1) as f64 * dt - 0.001);
        let integral = if b <= 1e-12 {
            0.0
        } else {
            1.0e5 * (dt + TAU_F * ((-b / TAU_F).exp() - (-a / TAU_F).exp()))
        };
        assert!(
            (step.mean_pa * dt - integral).abs() < 1e-9 * 1.0e5 * dt,
            "step {n}"
        );
    }
}
