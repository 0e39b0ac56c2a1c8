//! The adaptive, event-aware integrator for the sliding segments that are not linear with
//! distinct rates (see [`crate::exact`] for which): the Dormand-Prince 5(4) pair with
//! step-size control, on the state `(x, v)`, the chamber pressures entering as the exact
//! functions of time the valve models give.
//!
//! Error control: each step's embedded error estimate must satisfy
//! `|e_x| <= tol (1e-3 m + |x|)` and `|e_v| <= tol (1e-2 m/s + |v|)`, with `tol` the relative
//! tolerance ([`DEFAULT_TOLERANCE`] unless configured); a step that fails is retried smaller.
//! There is no fixed step that could silently be too coarse.
//!
//! Events: the caller gives event functions of `(t, x, v)`; an event happens where one changes
//! sign against its sign at the segment's start (or, if it starts at 0, against its sign after
//! the first step). Inside the step in which it changes sign, the event time is found by
//! bisection on the step length, each trial a fresh Dormand-Prince step from the step's start
//! (accurate to the tolerance, since shorter), to 1e-15 s.

/// Relative tolerance of the adaptive segments unless configured.
pub const DEFAULT_TOLERANCE: f64 = 1e-10;

/// Most event functions per segment.
pub const MAX_EVENTS: usize = 4;

/// Where a segment ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentEnd {
    /// Time, s.
    pub t_s: f64,
    /// Position, m.
    pub x_m: f64,
    /// Velocity, m/s.
    pub v_mps: f64,
    /// The event that ended it (its index), or `None` at the end time.
    pub event: Option<usize>,
}

/// Dormand-Prince 5(4): the stage times.
pub(crate) const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
/// Dormand-Prince 5(4): the stage weights (the last row: the fifth-order solution).
pub(crate) const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// Fifth-order weights (the last stage row) minus the fourth-order ones.
pub(crate) const E: [f64; 7] = [
    35.0 / 384.0 - 5179.0 / 57600.0,
    0.0,
    500.0 / 1113.0 - 7571.0 / 16695.0,
    125.0 / 192.0 - 393.0 / 640.0,
    -2187.0 / 6784.0 + 92097.0 / 339200.0,
    11.0 / 84.0 - 187.0 / 2100.0,
    -1.0 / 40.0,
];

/// One Dormand-Prince step of length `h` from `(t, x, v)`: the fifth-order state and the
/// error estimate, both `(x, v)`.
fn dp_step(
    accel: &impl Fn(f64, f64, f64) -> f64,
    t: f64,
    y: [f64; 2],
    h: f64,
) -> ([f64; 2], [f64; 2]) {
    let mut k = [[0.0; 2]; 7];
    for stage in 0..7 {
        let mut ys = y;
        for (j, kj) in k.iter().enumerate().take(stage) {
            ys[0] += h * A[stage][j] * kj[0];
            ys[1] += h * A[stage][j] * kj[1];
        }
        if stage == 6 {
            // The last stage is evaluated at the fifth-order solution (FSAL).
            k[6] = [ys[1], accel(t + h, ys[0], ys[1])];
            let mut err = [0.0; 2];
            for (e, kj) in E.iter().zip(&k) {
                err[0] += h * e * kj[0];
                err[1] += h * e * kj[1];
            }
            return (ys, err);
        }
        k[stage] = [ys[1], accel(t + C[stage] * h, ys[0], ys[1])];
    }
    unreachable!()
}

fn error_norm(y: [f64; 2], err: [f64; 2], tol: f64) -> f64 {
    let ex = err[0].abs() / (tol * (1e-3 + y[0].abs()));
    let ev = err[1].abs() / (tol * (1e-2 + y[1].abs()));
    ex.max(ev)
}

fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Integrates `x' = v, v' = accel(t, x, v)` from `(t0, x0, v0)` to `t_end` or the first event
/// of `events(t, x, v)` (`n_events` of them used), at relative tolerance `tol`.
pub fn integrate(
    accel: impl Fn(f64, f64, f64) -> f64,
    events: impl Fn(f64, f64, f64) -> [f64; MAX_EVENTS],
    n_events: usize,
    (t0, x0, v0): (f64, f64, f64),
    t_end: f64,
    tol: f64,
) -> SegmentEnd {
    let mut t = t0;
    let mut y = [x0, v0];
    let mut orientation = events(t, y[0], y[1]).map(sign);
    let mut h = (t_end - t0).min(1e-5);
    let mut steps = 0u32;
    while t < t_end {
        h = h.min(t_end - t);
        let (y1, err) = dp_step(&accel, t, y, h);
        let norm = error_norm(y1, err, tol);
        steps += 1;
        let rejected = norm.is_nan() || norm > 1.0;
        if rejected && h > 1e-14 && steps < 1_000_000 {
            let factor = if norm.is_finite() {
                (0.9 * norm.powf(-0.2)).clamp(0.1, 0.9)
            } else {
                0.1
            };
            h *= factor;
            continue;
        }
        let t1 = if h == t_end - t { t_end } else { t + h };
        let g1 = events(t1, y1[0], y1[1]);
        if (0..n_events).any(|i| orientation[i] * g1[i] < 0.0) {
            return locate(&accel, &events, n_events, &orientation, (t, y), h);
        }
        for i in 0..n_events {
            if orientation[i] == 0.0 {
                orientation[i] = sign(g1[i]);
            }
        }
        t = t1;
        y = y1;
        let grow = if norm > 0.0 {
            (0.9 * norm.powf(-0.2)).clamp(0.2, 5.0)
        } else {
            5.0
        };
        h *= grow;
    }
    SegmentEnd {
        t_s: t_end,
        x_m: y[0],
        v_mps: y[1],
        event: None,
    }
}

/// The first event inside the step of length `h` from `(t, y)`: bisection on the step length.
fn locate(
    accel: &impl Fn(f64, f64, f64) -> f64,
    events: &impl Fn(f64, f64, f64) -> [f64; MAX_EVENTS],
    n_events: usize,
    orientation: &[f64; MAX_EVENTS],
    (t, y): (f64, [f64; 2]),
    h: f64,
) -> SegmentEnd {
    let fired_at = |hh: f64| {
        let (yy, _) = dp_step(accel, t, y, hh);
        let g = events(t + hh, yy[0], yy[1]);
        ((0..n_events).find(|&i| orientation[i] * g[i] < 0.0), yy)
    };
    let (mut lo, mut hi) = (0.0, h);
    let (mut event, mut y_hi) = fired_at(h);
    while hi - lo > 1e-15 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let (e, yy) = fired_at(mid);
        if e.is_some() {
            hi = mid;
            event = e;
            y_hi = yy;
        } else {
            lo = mid;
        }
    }
    SegmentEnd {
        t_s: t + hi,
        x_m: y_hi[0],
        v_mps: y_hi[1],
        event,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Viscous plus Coulomb coast-down: the stop time (m/c) ln(1 + c v0 / F_c) to 1e-12 s
    /// and the stop position to 1e-12 m at tolerance 1e-12.
    #[test]
    fn coast_down_stop_is_located() {
        let (m, c, fc, v0) = (0.268, 22.8, 0.8, 0.2);
        let end = integrate(
            |_, _, v| (-c * v - fc) / m,
            |_, _, v| [v, 1.0, 1.0, 1.0],
            1,
            (0.0, 0.05, v0),
            1.0,
            1e-12,
        );
        let tau = m / c;
        let t_stop = tau * (1.0 + c * v0 / fc).ln();
        let x_stop = 0.05 + tau * (v0 + fc / c) * (1.0 - (-t_stop / tau).exp()) - fc / c * t_stop;
        assert_eq!(end.event, Some(0));
        assert!((end.t_s - t_stop).abs() < 1e-12, "{} vs {t_stop}", end.t_s);
        assert!((end.x_m - x_stop).abs() < 1e-12);
    }

    /// A harmonic oscillator over ten periods stays on its circle to the tolerance.
    #[test]
    fn oscillator_is_accurate() {
        let w: f64 = 611.0;
        let end = integrate(
            |_, x, _| -w * w * x,
            |_, _, _| [1.0; MAX_EVENTS],
            0,
            (0.0, 1e-3, 0.0),
            0.1,
            1e-12,
        );
        let expected = 1e-3 * (w * 0.1).cos();
        assert!(
            (end.x_m - expected).abs() < 1e-11,
            "{} vs {expected}",
            end.x_m
        );
    }
}
