//! Velocity from encoder edge times: the M/T method with a capture timer.
//!
//! A servo board's quadrature decoder can latch, besides the count, the value of a free-running
//! timer at every count edge (input capture; on an STM32 the timer's encoder mode with the
//! index of a second timer, or one timer in encoder mode and a capture channel on the same
//! pins). Each control period the board then reads, with the count `c_k` at the read time
//! `t_k = k T`, an [`EdgeCapture`]: how many edges there were since the previous read, the
//! direction of the latest, and its age `a_k` (timer value at the read less the latched one),
//! a whole number of timer periods `delta = 1 / f_timer`.
//!
//! # The estimate
//!
//! The position at an edge is not a count but a count boundary, known exactly: an edge up
//! into count `c` happened at `x = c q`, one down into count `c` at `x = (c + 1) q`, with `q`
//! the count. [`EdgeTimer`] keeps the latest edge `(b_0, t_0)` and, at each read with an edge,
//! the latest one `(b_k, t_e = t_k - a_k)`; the velocity is the mean over the window between
//! them (S. Ohmae, T. Matsuda, K. Kamiyama, M. Tachikawa, "A microprocessor-controlled
//! high-accuracy wide-range speed regulator for motor drives", IEEE Trans. Industrial
//! Electronics IE-29(3), 1982, pp. 207-211: "M/T", M counts over the time T between edges,
//! here with the edge instants from the latched timer, as R. Petrella, M. Tursini, L. Peretti,
//! M. Zigliotto, "Speed measurement algorithms for low-resolution incremental encoder
//! equipped drives: a comparative analysis", IEEE ACEMP 2007, describe it):
//!
//! ```text
//! v_k = (b_k - b_0) / (t_e - t_0),   then (b_0, t_0) = (b_k, t_e)
//! ```
//!
//! A reversal at one boundary gives `b_k = b_0`, a velocity of zero, not a count's worth. The
//! first edge after a rest gives the mean since the edge before it, small; the second gives
//! the motion's own (after a start the estimate reads the speed from the second edge on).
//! Between edges nothing is measured but a bound: since the latest edge the piston has stayed
//! within one count, so its mean speed since then is below `q / (t_k - t_0)`; the estimate
//! keeps its value clamped to that bound, and is zero once `t_k - t_0` exceeds the timeout
//! `tau`. **Below `v_min = q / tau` it reads zero** (one count per timeout is the slowest motion
//! it sees; 0.254 mm/s with the 12.7 um count and the default 50 ms).
//!
//! The position estimate is the latest boundary moved on at the velocity estimate,
//! `x_k = b_0 + v_k (t_k - t_0)`, kept within the count read (`[c_k q, (c_k + 1) q]`): the
//! predicting schemes start their prediction from it (as from Levant's differentiator).
//!
//! # Accuracy
//!
//! The boundary positions are exact and each edge time is known to within one timer period
//! below the truth (the latched timer value is the edge time rounded down), so the window's
//! length is known within `delta`: on a motion of constant velocity `v`,
//! **`|v_k - v| <= |v| delta / (Δt - delta)`**, `Δt` the window. Above one count per period
//! (`|v| > q / T`) there is an edge at every read and the window is longer than
//! `max(q / |v|, T - q / |v|) >= T / 2`; below, it holds at least one count, `Δt >= q / |v|`:
//!
//! ```text
//! |v_k - v| <= |v| delta / (T/2 - delta)        for |v| > q / T
//! |v_k - v| <= v^2 delta / (q - |v| delta)      for |v| <= q / T
//! ```
//!
//! For the chapter 5 rig (`q` = 12.7 um, `T` = 1 ms) and a 1 MHz timer that is 0.4 um/s at 1
//! mm/s, 0.1 mm/s at 50 mm/s, where the one-period difference is off by up to one count per
//! period, 12.7 mm/s. The price is delay: the mean over the window is the velocity at its
//! middle, so under an acceleration `A` the estimate lags by `A (a_k + Δt / 2)`, at most
//! `A (T + 3 q / (2 |v|))` above one count per period, and up to `A tau` near the timeout.
//!
//! Without a capture (a board or rig without the timer: [`EdgeCapture`] `None`) the estimate
//! is the one-period backward difference.

use crate::control::MeasuredState;

/// The encoder capture timer's default frequency, Hz: 1 MHz, a board's timer prescaled to
/// microseconds (a 32-bit timer then wraps after 71 minutes).
pub const DEFAULT_EDGE_TIMER_HZ: f64 = 1.0e6;

/// Default timeout of the edge-timing estimate, s: no edge for this long reads as rest.
pub const DEFAULT_EDGE_TIMEOUT_S: f64 = 0.05;

/// What the encoder's capture timer latched over one control period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EdgeCapture {
    /// Count edges since the previous read (saturating).
    pub edges: u32,
    /// From the latest edge to this read, s: the timer value at the read less the one latched
    /// at the edge, in seconds (a whole number of timer periods). Meaningless without edges.
    pub latest_age_s: f64,
    /// Whether the latest edge counted up.
    pub latest_up: bool,
}

/// The edge-timing (M/T) velocity estimator of the module documentation, with its state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeTimer {
    /// Control period T, s.
    pub period_s: f64,
    /// No edge for this long reads as rest, s.
    pub timeout_s: f64,
    /// Reads since the start.
    pub reads: u64,
    /// The latest edge: its boundary (m) and time (s, from the start).
    pub reference: Option<(f64, f64)>,
    /// The velocity estimate, m/s.
    pub velocity_mps: f64,
    /// The previous position, m (for the difference without a capture).
    pub previous_m: Option<f64>,
}

impl EdgeTimer {
    /// An estimator at a period with a timeout.
    pub fn new(period_s: f64, timeout_s: f64) -> Self {
        Self {
            period_s,
            timeout_s,
            reads: 0,
            reference: None,
            velocity_mps: 0.0,
            previous_m: None,
        }
    }

    /// Takes this period's position (the count's, m), the size of a count (m) and the capture;
    /// returns the estimate (module documentation). Non-finite inputs leave the state as it
    /// was (the read still counts).
    pub fn update(
        &mut self,
        position_m: f64,
        count_m: f64,
        capture: Option<EdgeCapture>,
    ) -> MeasuredState {
        let t = self.reads as f64 * self.period_s;
        self.reads += 1;
        if !(position_m.is_finite() && count_m.is_finite()) {
            return MeasuredState {
                position_m,
                velocity_mps: self.velocity_mps,
            };
        }
        let Some(capture) = capture else {
            self.velocity_mps = self
                .previous_m
                .map_or(0.0, |p| (position_m - p) / self.period_s);
            self.previous_m = Some(position_m);
            self.reference = None;
            return MeasuredState {
                position_m,
                velocity_mps: self.velocity_mps,
            };
        };
        self.previous_m = Some(position_m);
        if capture.edges > 0 && capture.latest_age_s.is_finite() && capture.latest_age_s >= 0.0 {
            let boundary = if capture.latest_up {
                position_m
            } else {
                position_m + count_m
            };
            let t_edge = t - capture.latest_age_s;
            match self.reference {
                Some((b0, t0)) if t_edge > t0 => {
                    self.velocity_mps = (boundary - b0) / (t_edge - t0);
                    self.reference = Some((boundary, t_edge));
                }
                // The same timer count as the reference: nothing to divide by yet.
                Some(_) => {}
                None => self.reference = Some((boundary, t_edge)),
            }
        } else if let Some((_, t0)) = self.reference {
            let since = t - t0;
            if since >= self.timeout_s {
                self.velocity_mps = 0.0;
            } else if since > 0.0 {
                let bound = count_m / since;
                self.velocity_mps = self.velocity_mps.clamp(-bound, bound);
            }
        }
        let position = match self.reference {
            Some((b0, t0)) => (b0 + self.velocity_mps * (t - t0)).clamp(
                position_m.min(position_m + count_m),
                position_m.max(position_m + count_m),
            ),
            None => position_m,
        };
        MeasuredState {
            position_m: position,
            velocity_mps: self.velocity_mps,
        }
    }

    /// The slowest speed it reads as motion, `q / tau`, m/s, for a count of `count_m`.
    pub fn slowest_mps(&self, count_m: f64) -> f64 {
        count_m / self.timeout_s
    }

    /// Forgets the state.
    pub fn reset(&mut self) {
        *self = Self::new(self.period_s, self.timeout_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const Q: f64 = 0.0254 / 2000.0;
    const T: f64 = 1e-3;

    /// Read k of a motion `x(t)` with its crossing times solved by bisection: the count, and
    /// the capture of a timer of `hz` (edge times rounded down to its periods; the read falls
    /// on a timer period).
    fn read(x: &impl Fn(f64) -> f64, hz: f64, k: usize) -> (i64, EdgeCapture) {
        let count = |t: f64| libm::floor(x(t) / Q) as i64;
        let (t0, t1) = ((k as f64 - 1.0) * T, k as f64 * T);
        let mut capture = EdgeCapture::default();
        if k > 0 {
            let n = 2000;
            let mut previous = count(t0);
            for i in 1..=n {
                let a = t0 + (i - 1) as f64 * T / n as f64;
                // The last point is the read's own time (the count the read reports).
                let b = if i == n {
                    t1
                } else {
                    t0 + i as f64 * T / n as f64
                };
                let c = count(b);
                if c != previous {
                    let (mut lo, mut hi) = (a, b);
                    for _ in 0..60 {
                        let mid = 0.5 * (lo + hi);
                        if count(mid) == previous {
                            lo = mid
                        } else {
                            hi = mid
                        }
                    }
                    capture.edges += (c - previous).unsigned_abs() as u32;
                    capture.latest_up = c > previous;
                    capture.latest_age_s = t1 - libm::floor(hi * hz) / hz;
                    previous = c;
                }
            }
        }
        (count(t1), capture)
    }

    /// Runs the estimator over `periods` reads of `x(t)`; calls `each(k, estimate)`.
    fn run(
        x: impl Fn(f64) -> f64,
        hz: f64,
        periods: usize,
        mut each: impl FnMut(usize, MeasuredState),
    ) {
        let mut e = EdgeTimer::new(T, DEFAULT_EDGE_TIMEOUT_S);
        for k in 0..periods {
            let (c, capture) = read(&x, hz, k);
            each(k, e.update(c as f64 * Q, Q, Some(capture)));
        }
    }

    /// On ramps of 1, 10, 50 and 300 mm/s the estimate is within the module's timer bound
    /// once two edges have been seen; under a twentieth of the one-period difference's 12.7
    /// mm/s.
    #[test]
    fn constant_velocity_is_read_within_the_timer_bound() {
        let hz = 1e6;
        let delta = 1.0 / hz;
        for v in [0.001, 0.01, 0.05, 0.3] {
            let bound = if v > Q / T {
                v * delta / (T / 2.0 - delta)
            } else {
                v * v * delta / (Q - v * delta)
            };
            let first = (2.0 * Q / v / T).ceil() as usize + 2;
            let mut worst = 0.0f64;
            run(
                |t| 0.0101 + v * (t + 1.0),
                hz,
                400,
                |k, e| {
                    if k >= first {
                        worst = worst.max((e.velocity_mps - v).abs());
                    }
                },
            );
            assert!(
                worst <= bound * (1.0 + 1e-9) && worst > 0.0,
                "{v} m/s: {worst} against {bound}"
            );
            assert!(worst < 0.05 * Q / T, "{v} m/s: {worst}");
        }
    }

    /// The position estimate of a ramp stays within the timer's error of the truth, inside the
    /// count read.
    #[test]
    fn position_is_interpolated_within_the_count() {
        let v = 0.02;
        let x = |t: f64| 0.0101 + v * (t + 1.0);
        run(x, 1e6, 200, |k, e| {
            let truth = x(k as f64 * T);
            if k >= 10 {
                assert!(
                    (e.position_m - truth).abs() < 2e-3 * Q,
                    "at {k}: {}",
                    e.position_m - truth
                );
            }
        });
    }

    /// A reversal that stays about one boundary reads as zero, and rest reads zero after the
    /// timeout with the estimate below `q / (t - t_0)` meanwhile.
    #[test]
    fn reversal_and_rest() {
        let b = 800.0 * Q;
        run(
            |t| b + 0.3 * Q * libm::sin(2.0 * core::f64::consts::PI * 40.0 * t),
            1e6,
            200,
            |_, e| assert!(e.velocity_mps.abs() < 1e-12, "{}", e.velocity_mps),
        );
        // A move of 20 mm/s to a stop at 0.1 s.
        let x = |t: f64| 0.0101 + 0.02 * t.clamp(0.0, 0.1);
        run(x, 1e6, 300, |k, e| {
            let since = k as f64 * T - 0.1;
            if k == 90 {
                assert!((e.velocity_mps - 0.02).abs() < 1e-3, "{}", e.velocity_mps);
            }
            if k >= 102 {
                assert!(e.velocity_mps.abs() <= Q / (since - 2.0 * T), "at {k}");
            }
            if since > DEFAULT_EDGE_TIMEOUT_S + 2e-3 {
                assert_eq!(e.velocity_mps, 0.0, "at {k}");
            }
        });
    }

    /// Against the one-period difference and Levant's differentiator (`L` = 100 and 1000
    /// m/s^3) on the estimator module's signals (ramps of 1 and 50 mm/s, a sine of 2 Hz and 10
    /// mm), quantized to 2000 counts/in at 1 kHz, worst velocity error from 1 s to 5 s, edge
    /// timing with a 1 MHz timer: on the ramps under a twentieth of either, on the sine between
    /// the differentiator at `L` = 100 and at 1000 (its lag at the turns), and below the
    /// difference on all. (Printed with `--features std -- --nocapture`.)
    #[test]
    fn edge_timing_beats_the_difference_and_the_differentiator() {
        use crate::estimator::VelocityEstimator;
        use core::f64::consts::PI;
        type Signal = (&'static str, fn(f64) -> f64, fn(f64) -> f64);
        let signals: [Signal; 3] = [
            ("ramp 1 mm/s", |t| 0.01 + 0.001 * t, |_| 0.001),
            ("ramp 50 mm/s", |t| 0.01 + 0.05 * t, |_| 0.05),
            (
                "sine 2 Hz, 10 mm",
                |t| 0.05 + 0.01 * libm::sin(4.0 * PI * t),
                |t| 0.04 * PI * libm::cos(4.0 * PI * t),
            ),
        ];
        for (name, x, v) in signals {
            let mut estimators = [
                VelocityEstimator::difference(T),
                VelocityEstimator::levant(T, 100.0),
                VelocityEstimator::levant(T, 1000.0),
            ];
            let mut edge = EdgeTimer::new(T, DEFAULT_EDGE_TIMEOUT_S);
            let mut worst = [0.0f64; 4];
            for k in 0..5000 {
                let (c, capture) = read(&x, 1e6, k);
                let position = c as f64 * Q;
                let truth = v(k as f64 * T);
                let mut estimates = [0.0; 4];
                for (e, out) in estimators.iter_mut().zip(&mut estimates) {
                    *out = e.update(position);
                }
                estimates[3] = edge.update(position, Q, Some(capture)).velocity_mps;
                if k >= 1000 {
                    for (w, e) in worst.iter_mut().zip(estimates) {
                        *w = w.max((e - truth).abs());
                    }
                }
            }
            #[cfg(feature = "std")]
            std::eprintln!(
                "{name}: worst |v^ - v|, mm/s: difference {:.3}, levant 100 {:.3}, \
                 levant 1000 {:.3}, edge timing {:.4}",
                worst[0] * 1e3,
                worst[1] * 1e3,
                worst[2] * 1e3,
                worst[3] * 1e3
            );
            assert!(worst[3] < 0.6 * worst[0], "{name}: {worst:?}");
            if name.starts_with("ramp") {
                assert!(
                    worst[3] < 0.05 * worst[1].min(worst[2]),
                    "{name}: {worst:?}"
                );
            } else {
                // The window's lag near the sine's turns, where the speed is low and the
                // window long: more than the differentiator at L = 100, less than at 1000.
                assert!(
                    worst[3] < worst[2] && worst[3] > worst[1],
                    "{name}: {worst:?}"
                );
            }
        }
    }

    /// Without a capture it is the backward difference; non-finite reads change nothing.
    #[test]
    fn without_a_capture_it_is_the_difference() {
        let mut e = EdgeTimer::new(T, 0.05);
        assert_eq!(e.update(0.0, Q, None).velocity_mps, 0.0);
        assert!((e.update(Q, Q, None).velocity_mps - Q / T).abs() < 1e-12);
        let before = e;
        e.update(f64::NAN, Q, None);
        assert_eq!(e.velocity_mps, before.velocity_mps);
        e.reset();
        assert_eq!(e.reads, 0);
        assert!((e.slowest_mps(Q) - 0.000254).abs() < 1e-12);
    }
}
