//! The exact per-tick plant step against analytic solutions: coast-down, breakaway behind the
//! fopdt and second-order valves (with a dead time of a fraction of a tick), the lock's delay,
//! and a bounce in the end-stop cushion.

use pneubench_core::RigParameters;
use pneubench_plant::{FrictionParameters, LockParameters, Plant, PlantParameters, ValveKind};

const T: f64 = 1e-3;
const TOL: f64 = 1e-10;

fn plant(configure: impl FnOnce(&mut PlantParameters), x0: f64) -> Plant {
    let mut parameters = PlantParameters::thesis();
    configure(&mut parameters);
    Plant::new(parameters, T, x0)
}

/// Ticks until the first breakaway (or stop) is recorded; returns its time.
fn first_event(plant: &mut Plant, command: [f64; 2], stop: bool, ticks: usize) -> f64 {
    for _ in 0..ticks {
        plant.advance_exact(command, T, TOL, true);
        let (s, b) = plant.last_events_s();
        if let Some(t) = if stop { s } else { b } {
            return t;
        }
    }
    panic!("no event in {ticks} ticks");
}

/// m v' = -c v - F_c from v0: v(t) = (v0 + F_c/c) exp(-c t/m) - F_c/c, stopping at
/// t* = (m/c) ln(1 + c v0 / F_c); then at rest for good. Stop time to 1e-9 s, positions and
/// velocities at every tick to 1e-12.
#[test]
fn coast_down_stops_at_the_analytic_time() {
    let (m, c, fc, v0, x0) = (0.268, 22.8, 0.8, 0.2, 0.05);
    let mut p = plant(|_| {}, x0);
    p.set_velocity_mps(v0);
    let tau = m / c;
    let t_stop = tau * (1.0 + c * v0 / fc).ln();
    let x_at = |t: f64| x0 + tau * (v0 + fc / c) * (1.0 - (-t / tau).exp()) - fc / c * t;
    let mut stop = None;
    for n in 1..=100 {
        p.advance_exact([0.0; 2], T, TOL, true);
        let t = n as f64 * T;
        let s = p.state();
        if t < t_stop {
            let v = (v0 + fc / c) * (-t / tau).exp() - fc / c;
            assert!((s.velocity_mps - v).abs() < 1e-12, "t = {t}");
            assert!((s.position_m - x_at(t)).abs() < 1e-12, "t = {t}");
        } else {
            stop = stop.or(p.last_events_s().0);
            assert!(s.stuck && s.velocity_mps == 0.0);
            assert!((s.position_m - x_at(t_stop)).abs() < 1e-12, "t = {t}");
        }
    }
    let stop = stop.expect("stopped");
    assert!((stop - t_stop).abs() < 1e-9, "{stop} vs {t_stop}");
}

/// Behind a fopdt valve (tau 20 ms, dead time 2.5 ms: two and a half ticks), a step of the
/// bore pressure r at t = 0 drives A1 r (1 - exp(-(t - t0)/tau)) from t0 on: breakaway at
/// t0 - tau ln(1 - mu_s / (A1 r)), to 1e-9 s.
#[test]
fn breakaway_behind_a_fopdt_valve_with_a_fractional_dead_time() {
    let (tau, dead) = (0.02, 0.0025);
    let mut p = plant(
        |p| {
            p.valve.kind = ValveKind::Fopdt;
            p.valve.time_constant_s = tau;
            p.valve.dead_time_s = dead;
        },
        0.05,
    );
    let area = RigParameters::THESIS.bore_area_m2();
    let r = 2.0 / area; // 2 N at full pressure
    let expected = dead - tau * (1.0 - 0.9 / (area * r)).ln();
    let t = first_event(&mut p, [r, 0.0], false, 100);
    assert!((t - expected).abs() < 1e-9, "{t} vs {expected}");
}

/// Behind the second-order valve (lags tau and t0), the pressure after a step is
/// r (1 - (tau exp(-t/tau) - t0 exp(-t/t0)) / (tau - t0)); breakaway where A1 p = mu_s, found
/// here by bisection, to 1e-9 s.
#[test]
fn breakaway_behind_a_second_order_valve() {
    let (tau, t0) = (0.02, 0.005);
    let mut p = plant(
        |p| {
            p.valve.kind = ValveKind::SecondOrder;
            p.valve.time_constant_s = tau;
            p.valve.dead_time_s = t0;
        },
        0.05,
    );
    let area = RigParameters::THESIS.bore_area_m2();
    let r = 1.5 / area;
    let force =
        |t: f64| area * r * (1.0 - (tau * (-t / tau).exp() - t0 * (-t / t0).exp()) / (tau - t0));
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if force(mid) < 0.9 { lo = mid } else { hi = mid }
    }
    let t = first_event(&mut p, [r, 0.0], false, 200);
    assert!((t - hi).abs() < 1e-9, "{t} vs {hi}");
}

/// The lock holds 30 N; released at t = 0 with a 2.5 ms delay against a 5 N push, the piston
/// breaks away exactly 2.5 ms later.
#[test]
fn lock_release_delay_is_exact() {
    let mut p = plant(
        |p| {
            p.lock = Some(LockParameters {
                holding_force_n: 30.0,
                engage_delay_s: 0.0,
                release_delay_s: 0.0025,
            })
        },
        0.05,
    );
    p.set_lock_command(true);
    p.advance_exact([0.0; 2], T, TOL, true);
    assert!(p.state().lock_engaged);
    p.set_external_force_n(5.0);
    for _ in 0..10 {
        p.advance_exact([0.0; 2], T, TOL, true);
        assert!(p.state().stuck);
    }
    p.set_lock_command(false);
    let t = first_event(&mut p, [0.0; 2], false, 10);
    let expected = 0.011 + 0.0025;
    assert!((t - expected).abs() < 1e-9, "{t} vs {expected}");
}

/// Into the far cushion at v0 with no pressure: while compressing, y = x - stroke follows
/// m y'' + (c + c_s) y' + k y = -F_c (underdamped), so the velocity first vanishes at
/// t1 = atan2(v0, sigma B + w_d A) / w_d with A = F_c/k, B = (v0 + sigma A)/w_d. Stop time to
/// 1e-9 s; the cushion (k y1 above static friction) then throws the piston back.
#[test]
fn bounce_in_the_cushion_stops_at_the_analytic_time() {
    let v0 = 0.1;
    let stroke = RigParameters::THESIS.stroke_m;
    let mut p = plant(|_| {}, stroke);
    p.set_velocity_mps(v0);
    let pp = *p.parameters();
    let (m, c, k) = (
        pp.total_mass_kg(),
        pp.friction.viscous_forward_ns_per_m + pp.end_stop_damping_ns_per_m,
        pp.end_stop_stiffness_n_per_m,
    );
    let fc = pp.friction.coulomb_forward_n;
    let wn = (k / m).sqrt();
    let zeta = c / (2.0 * (k * m).sqrt());
    let (sigma, wd) = (zeta * wn, wn * (1.0 - zeta * zeta).sqrt());
    let a = fc / k;
    let b = (v0 + sigma * a) / wd;
    let t1 = v0.atan2(sigma * b + wd * a) / wd;
    let t = first_event(&mut p, [0.0; 2], true, 20);
    assert!((t - t1).abs() < 1e-9, "{t} vs {t1}");
    for _ in 0..100 {
        p.advance_exact([0.0; 2], T, TOL, true);
    }
    let s = p.state();
    assert!(s.position_m < stroke && s.stuck, "{s:?}");
    assert!(p.adaptive_segments() > 0);
}

/// A force just below static friction never moves the piston, at any valve.
#[test]
fn no_creep_below_static_friction() {
    for kind in [ValveKind::Ideal, ValveKind::Fopdt, ValveKind::SecondOrder] {
        let mut p = plant(
            |p| {
                p.valve.kind = kind;
                p.valve.dead_time_s = 0.01;
                p.friction = FrictionParameters::THESIS;
            },
            0.05,
        );
        let below = 0.9 * 0.999 / RigParameters::THESIS.bore_area_m2();
        for _ in 0..5000 {
            p.advance_exact([below, 0.0], T, TOL, true);
            assert_eq!(p.state().position_m, 0.05);
        }
    }
}

/// Full pressure holds the piston in the far cushion, at rest, within 1 mm.
#[test]
fn end_stops_hold_under_full_pressure() {
    let mut p = plant(|_| {}, 0.05);
    for _ in 0..1000 {
        p.advance_exact([689_476.0, 0.0], T, TOL, true);
    }
    let s = p.state();
    let penetration = s.position_m - 0.114;
    assert!(penetration > 0.0 && penetration < 1e-3, "{penetration}");
    assert!(s.velocity_mps.abs() < 1e-6);
}
