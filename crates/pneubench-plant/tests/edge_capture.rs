//! The simulated rig's encoder capture against analytic motion: the count edges and the latest
//! edge's time of a coast-down (vented chambers, viscous and Coulomb friction: a closed-form
//! trajectory) within the Hermite bound of `pneubench_plant::edges`, and the edge-timing
//! estimate of constant-velocity motion within the timer bound of
//! `pneubench_core::edge_timing`.

use pneubench_core::board::Encoder;
use pneubench_core::edge_timing::EdgeTimer;
use pneubench_plant::{FrictionParameters, PlantIntegrator, PlantParameters, SimulatedRig};

const T: f64 = 1e-3;
const CPM: f64 = 2000.0 / 0.0254;

fn rig(friction: FrictionParameters, timer_hz: f64, x0: f64, v0: f64) -> SimulatedRig {
    let mut p = PlantParameters::thesis();
    p.friction = friction;
    p.sensors.encoder_edge_timer_hz = timer_hz;
    let mut rig = SimulatedRig::new(p, T, 1, x0, 1);
    rig.plant_mut().set_velocity_mps(v0);
    rig
}

/// The latest time in `(a, b]` at which `floor(x(t) CPM)` changes, by bisection on a fine grid.
fn latest_crossing(x: &impl Fn(f64) -> f64, a: f64, b: f64) -> Option<f64> {
    let count = |t: f64| (x(t) * CPM).floor();
    let n = 4000;
    let grid = |i: usize| a + (b - a) * i as f64 / n as f64;
    (1..=n).rev().find_map(|i| {
        let (mut lo, mut hi) = (grid(i - 1), grid(i));
        if count(lo) == count(hi) {
            return None;
        }
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if count(mid) == count(hi) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    })
}

/// The coast-down `m v' = -c v - F_c` from 0.2 m/s (c = 5 N s/m, F_c = 0.2 N: 0.1 s): `x(t) = x0 + tau (v0 + F_c / c) (1 -
/// exp(-t / tau)) - F_c t / c`, `tau = m / c`, until it stops. Each tick's edges are the count
/// change (the motion is monotone) and the latest edge's time is the analytic one within the
/// Hermite bound `T^4 max|x''''| / (384 |v|)` on the exact integrator (a 1 THz timer, so
/// the capture's rounding is negligible).
#[test]
fn coast_down_edges_are_the_analytic_crossings() {
    let (m, c, fc, v0, x0): (f64, f64, f64, f64, f64) = (0.268, 5.0, 0.2, 0.2, 0.05);
    let tau = m / c;
    let t_stop = tau * (1.0 + c * v0 / fc).ln();
    let x_at = |t: f64| {
        let t = t.min(t_stop);
        x0 + tau * (v0 + fc / c) * (1.0 - (-t / tau).exp()) - fc / c * t
    };
    let v_at = |t: f64| (v0 + fc / c) * (-t / tau).exp() - fc / c;
    let fourth = |t: f64| (v0 + fc / c) / tau.powi(3) * (-t / tau).exp();
    let friction = FrictionParameters::symmetric(c, fc, fc);
    let mut rig = rig(friction, 1e12, x0, v0);
    let mut checked = 0;
    let mut worst_ns = 0.0f64;
    for k in 0..((t_stop / T) as usize - 2) {
        let counts = rig.read_counts();
        let capture = rig.read_edge_capture().expect("a timer");
        let t = k as f64 * T;
        assert_eq!(counts, (x_at(t) * CPM).floor() as i64, "count at tick {k}");
        if k > 0 {
            let moved = (x_at(t) * CPM).floor() - (x_at(t - T) * CPM).floor();
            assert_eq!(capture.edges, moved as u32, "edges at tick {k}");
            if let Some(analytic) = latest_crossing(&x_at, t - T, t) {
                assert!(capture.latest_up);
                let t_edge = t - capture.latest_age_s;
                let bound = T.powi(4) * fourth(t - T) / (384.0 * v_at(t)) + 2e-12;
                let error = (t_edge - analytic).abs();
                assert!(error <= bound, "tick {k}: {error} s over {bound} s");
                worst_ns = worst_ns.max(error * 1e9);
                checked += 1;
            }
        }
        rig.advance();
    }
    assert!(checked > 50, "{checked} edges checked");
    eprintln!("{checked} edges, worst time error {worst_ns:.4} ns");
}

/// The fixed-step integrator's captures are solved on each sub-step: the edges of a tick are
/// the count's change on a monotone coast, and the latest edge lies within the period.
#[test]
fn fixed_step_edges_follow_the_count() {
    let friction = FrictionParameters::symmetric(5.0, 0.2, 0.2);
    // (A new integrator rebuilds the plant at rest: the velocity after it.)
    let mut rig =
        rig(friction, 1e6, 0.05, 0.0).with_integrator(PlantIntegrator::FixedStep { substeps: 10 });
    rig.plant_mut().set_velocity_mps(0.2);
    let mut previous = None;
    let mut seen = 0;
    for _ in 0..80 {
        let counts = rig.read_counts();
        let capture = rig.read_edge_capture().expect("a timer");
        if let Some(p) = previous {
            assert_eq!(i64::from(capture.edges), counts - p);
            if capture.edges > 0 {
                assert!(capture.latest_up);
                assert!((0.0..=T).contains(&capture.latest_age_s));
                seen += 1;
            }
        }
        previous = Some(counts);
        rig.advance();
    }
    assert!(seen > 50, "{seen}");
}

/// Without friction and with the chambers vented the piston coasts at constant velocity; the
/// edge-timing estimate of the rig's captures, with a 1 MHz timer, is within the module's
/// bound (`|v| delta / (T/2 - delta)` above one count per period, `v^2 delta / (q - |v|
/// delta)` below), both ways, after its first two edges.
#[test]
fn constant_velocity_is_read_within_the_timer_bound_on_the_rig() {
    let q = 1.0 / CPM;
    let delta = 1e-6;
    let none = FrictionParameters::symmetric(0.0, 0.0, 0.0);
    for v in [0.002, 0.01, 0.05, -0.05, 0.2] {
        let mut rig = rig(none, 1e6, 0.05 + 0.37 * q, v);
        let mut estimator = EdgeTimer::new(T, 0.05);
        let bound = if v.abs() > q / T {
            v.abs() * delta / (T / 2.0 - delta)
        } else {
            v * v * delta / (q - v.abs() * delta)
        };
        let first = (2.0 * q / v.abs() / T).ceil() as usize + 2;
        let mut worst = 0.0f64;
        for k in 0..200 {
            let counts = rig.read_counts();
            let capture = rig.read_edge_capture();
            let e = estimator.update(counts as f64 * q, q, capture);
            if k >= first {
                worst = worst.max((e.velocity_mps - v).abs());
            }
            rig.advance();
        }
        assert!(
            worst <= bound * (1.0 + 1e-6) + 1e-12,
            "{v} m/s: {worst} over {bound}"
        );
        // The one-period difference is off by up to a count per period.
        assert!(worst < 0.05 * q / T, "{v} m/s: {worst}");
    }
}

/// No timer, or a perfect encoder: no capture.
#[test]
fn no_timer_no_capture() {
    let none = FrictionParameters::symmetric(0.0, 0.0, 0.0);
    let mut r = rig(none, 0.0, 0.05, 0.01);
    r.read_counts();
    assert_eq!(r.read_edge_capture(), None);
    let mut p = PlantParameters::thesis();
    p.sensors.encoder_counts_per_m = 0.0;
    let mut r = SimulatedRig::new(p, T, 1, 0.05, 1);
    r.read_counts();
    assert_eq!(r.read_edge_capture(), None);
}
