//! The encoder's count edges within a control period, and the capture timer that latches them.
//!
//! The count is `floor(x / q)`; an edge is each change of it. The plant is known at the ends
//! of each of its steps (the control period for the exact and adaptive integrators, each
//! sub-step for the fixed step): position and velocity there. Between them the motion is taken
//! as the cubic Hermite interpolant of those two positions and velocities,
//!
//! ```text
//! p(s) = h00(s) x0 + h10(s) h v0 + h01(s) x1 + h11(s) h v1,   s = tau / h in [0, 1]
//! ```
//!
//! which is exact for motion of constant jerk (any cubic: rest, constant velocity, constant
//! acceleration) and otherwise off by at most `h^4 / 384 max |x''''|` (the Hermite remainder;
//! C. de Boor, "A Practical Guide to Splines", 2001, ch. IV) while the motion is smooth over
//! the step. An edge's time is off by that over the speed, `|dt| <= h^4 max |x''''| / (384
//! |v|)`: with `h` = 1 ms, 3 ns for 1 mm/s and `|x''''|` of 10^6 m/s^4 (a 20 ms valve lag
//! bringing 10 m/s^2 on in 3 ms), below a 1 MHz timer's 1 us; near a reversal (`v -> 0`) the
//! bound grows, and a stick or a reversal inside a step (the friction's switch) breaks the
//! smoothness it assumes. The exact plant's own closed forms are not used: its segments
//! between events are exponentials in the chamber pressures, not in the position.
//!
//! On each monotone piece of `p` (split at the roots of `p'` in the step) the edges are the
//! whole counts passed; the latest edge's time is found by bisection on its piece to 2^-40 of
//! the step. The capture timer of `f` Hz latches the edge time rounded down to its periods;
//! the board's read falls on a timer period (the timer paces the loop), so the capture's age
//! at the read is `ceil((t_read - t_edge) f) / f`.

use pneubench_core::board::EdgeCapture;

/// Edges of one step: how many, and the latest (time from the step's start, s; direction).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepEdges {
    /// Count edges.
    pub edges: u32,
    /// The latest edge: time from the start of the step, s, and whether it counted up.
    pub latest: Option<(f64, bool)>,
}

/// The cubic Hermite interpolant over a step `h`, in counts less `offset`.
struct Hermite {
    c: [f64; 4],
}

impl Hermite {
    fn new(x0: f64, v0: f64, x1: f64, v1: f64, h: f64, counts_per_m: f64, offset: f64) -> Self {
        let (a, b) = (x0 * counts_per_m - offset, h * v0 * counts_per_m);
        let (e, d) = (x1 * counts_per_m - offset, h * v1 * counts_per_m);
        Self {
            c: [a, b, 3.0 * (e - a) - 2.0 * b - d, 2.0 * (a - e) + b + d],
        }
    }

    fn at(&self, s: f64) -> f64 {
        let [a, b, c, d] = self.c;
        a + s * (b + s * (c + s * d))
    }

    /// The roots of `p'` strictly inside (0, 1), sorted.
    fn turns(&self) -> ([f64; 2], usize) {
        let [_, b, c, d] = self.c;
        // p' = b + 2c s + 3d s^2
        let (qa, qb, qc) = (3.0 * d, 2.0 * c, b);
        let mut roots = [0.0; 2];
        let mut n = 0;
        let mut add = |r: f64| {
            if r > 0.0 && r < 1.0 {
                roots[n] = r;
                n += 1;
            }
        };
        if qa.abs() <= 1e-12 * (qb.abs() + qc.abs()) {
            if qb != 0.0 {
                add(-qc / qb);
            }
        } else {
            let disc = qb * qb - 4.0 * qa * qc;
            if disc > 0.0 {
                let sq = disc.sqrt();
                // The stable pair of roots.
                let q = -0.5 * (qb + qb.signum() * sq);
                let (r1, r2) = if q != 0.0 {
                    (q / qa, qc / q)
                } else {
                    ((-qb + sq) / (2.0 * qa), (-qb - sq) / (2.0 * qa))
                };
                add(r1.min(r2));
                add(r1.max(r2));
            }
        }
        (roots, n)
    }
}

/// The edges of one step of length `h_s` from `(x0, v0)` to `(x1, v1)` (m, m/s) for an
/// encoder of `counts_per_m`, on the Hermite interpolant (module documentation).
pub fn step_edges(x0: f64, v0: f64, x1: f64, v1: f64, h_s: f64, counts_per_m: f64) -> StepEdges {
    let all_finite = [x0, v0, x1, v1, h_s, counts_per_m]
        .iter()
        .all(|v| v.is_finite());
    if !all_finite || h_s <= 0.0 || counts_per_m <= 0.0 {
        return StepEdges::default();
    }
    let offset = (x0 * counts_per_m).floor();
    let p = Hermite::new(x0, v0, x1, v1, h_s, counts_per_m, offset);
    let (turns, n) = p.turns();
    let mut knots = [0.0; 4];
    knots[1..=n].copy_from_slice(&turns[..n]);
    knots[n + 1] = 1.0;
    let mut out = StepEdges::default();
    // The ends in counts exactly as the sensors floor them.
    let ends = [x0 * counts_per_m - offset, x1 * counts_per_m - offset];
    let value = |s: f64| {
        if s == 0.0 {
            ends[0]
        } else if s == 1.0 {
            ends[1]
        } else {
            p.at(s)
        }
    };
    for piece in knots[..n + 2].windows(2) {
        let (sa, sb) = (piece[0], piece[1]);
        let (ua, ub) = (value(sa), value(sb));
        let (fa, fb) = (ua.floor(), ub.floor());
        if fa == fb {
            continue;
        }
        out.edges = out
            .edges
            .saturating_add((fb - fa).abs().min(f64::from(u32::MAX)) as u32);
        let up = fb > fa;
        // The last boundary passed: up into fb, down out of fb + 1.
        let boundary = if up { fb } else { fb + 1.0 };
        let (mut lo, mut hi) = (sa, sb);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            let past = if up {
                p.at(mid) >= boundary
            } else {
                p.at(mid) < boundary
            };
            if past {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        out.latest = Some((hi * h_s, up));
    }
    out
}

/// The capture a timer of `timer_hz` latches of a period's `edges`, the latest read `age_s`
/// after it, `up` or not (module documentation: the age rounded up to whole timer periods).
pub fn capture(edges: u32, latest: Option<(f64, bool)>, timer_hz: f64) -> EdgeCapture {
    match latest {
        Some((age_s, up)) if edges > 0 => EdgeCapture {
            edges,
            // The read is on a timer period: a product within rounding of a whole number of
            // periods is that number.
            latest_age_s: ((age_s.max(0.0) * timer_hz - 1e-9).ceil().max(0.0)) / timer_hz,
            latest_up: up,
        },
        _ => EdgeCapture::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CPM: f64 = 2000.0 / 0.0254;

    /// Constant velocity: the edges and the latest crossing are the analytic ones.
    #[test]
    fn constant_velocity_crossings_are_exact() {
        let (x0, v, h) = (0.0381 + 0.3 / CPM, 0.05, 1e-3);
        let e = step_edges(x0, v, x0 + v * h, v, h, CPM);
        let n = ((x0 + v * h) * CPM).floor() - (x0 * CPM).floor();
        assert_eq!(e.edges, n as u32);
        let (t, up) = e.latest.unwrap();
        let analytic = (((x0 + v * h) * CPM).floor() / CPM - x0) / v;
        assert!(up);
        assert!((t - analytic).abs() < 1e-12 * h, "{t} against {analytic}");
        // Backwards.
        let e = step_edges(x0, -v, x0 - v * h, -v, h, CPM);
        let (t, up) = e.latest.unwrap();
        let analytic = (x0 - (((x0 - v * h) * CPM).floor() + 1.0) / CPM) / v;
        assert!(!up);
        assert!((t - analytic).abs() < 1e-12 * h, "{t} against {analytic}");
    }

    /// A reversal within the step (constant deceleration through zero): edges both ways, the
    /// latest down through the boundary crossed up before, at its analytic time.
    #[test]
    fn a_reversal_counts_both_ways() {
        let q = 1.0 / CPM;
        let h = 1e-3;
        // x = x0 + v0 t - a t^2 / 2, peak 1.5 counts above x0 = 100.2 q.
        let (x0, a) = (100.2 * q, 8.0 * 1.5 * q / (h * h));
        let v0 = a * h / 2.0;
        let x = |t: f64| x0 + v0 * t - 0.5 * a * t * t;
        let e = step_edges(x0, v0, x(h), v0 - a * h, h, CPM);
        // Up through 101 q, down through 101 q; ends at 100.2 q.
        assert_eq!(e.edges, 2);
        let (t, up) = e.latest.unwrap();
        assert!(!up);
        // x(t) = 101 q on the way down.
        let disc = (v0 * v0 - 2.0 * a * (101.0 * q - x0)).sqrt();
        let analytic = (v0 + disc) / a;
        assert!((t - analytic).abs() < 1e-9 * h, "{t} against {analytic}");
        assert_eq!(step_edges(x0, 0.0, x0, 0.0, h, CPM), StepEdges::default());
    }

    /// The age is whole timer periods, rounded up (the latched value is rounded down).
    #[test]
    fn capture_rounds_the_age_up_to_the_timer() {
        let c = capture(3, Some((2.5e-6, true)), 1e6);
        assert_eq!(c.edges, 3);
        assert!((c.latest_age_s - 3e-6).abs() < 1e-15);
        let c = capture(1, Some((1e-3, false)), 1e6);
        assert!((c.latest_age_s - 1e-3).abs() < 1e-15);
        assert_eq!(capture(0, None, 1e6), EdgeCapture::default());
    }
}
