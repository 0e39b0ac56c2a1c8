//! Tracking functions (thesis section 4.6.1) with analytic derivatives.
//!
//! - Step: `x_d(t) = target` for `t >= start_s`, the initial position before; `x_d' = x_d'' = 0`.
//!   The thesis's steps are 0.25, 1.5 and 2.75 in from rest at 0.
//! - Sine: `x_d(t) = A sin(2 pi f t) + offset`, `x_d' = 2 pi f A cos(2 pi f t)`,
//!   `x_d'' = -(2 pi f)^2 A sin(2 pi f t)`. The thesis's sine is `25.4 sin(0.1 pi t) + 29.21` mm,
//!   started from rest at 0, so with a 29.21 mm initial error.
//! - Point list: piecewise linear through `(t_s, position_m)` points given in increasing time;
//!   the velocity is each segment's slope, the acceleration zero; the first point is held before
//!   it and the last after it. The list is borrowed, so the core needs no heap.
//!
//! **The previewed mean** ([`Trajectory::sample_mean`], the predicting schemes' reference
//! preview, [`crate::predictor::Predictor::preview_s`]): the mean of the reference over the
//! window `[t - h, t + h]` and its exact derivatives,
//!
//! ```text
//! x_m(t)   = (1 / 2h) integral_{t-h}^{t+h} x_d
//! x_m'(t)  = (x_d(t + h) - x_d(t - h)) / 2h
//! x_m''(t) = (x_d'(t + h) - x_d'(t - h)) / 2h
//! ```
//!
//! A point list's corner, where the velocity jumps by `V` and the acceleration is an impulse a
//! sampled law never sees, becomes a parabolic blend over `2h` with the finite acceleration
//! `V / 2h`; the mean leaves the reference by at most `V h / 4` (at the corner) and equals it
//! wherever the reference is straight over the whole window. A sine's mean is the sine times
//! `sin(w h) / (w h)` (`1 - 7e-6` at the thesis's 0.05 Hz with `h = 20 ms`). A step is a
//! set-point, not a path: it is returned as it is ([`Trajectory::sample`]), so a step's move
//! never starts before its time.

/// Desired state at one instant: position, velocity, acceleration (m, m/s, m/s²).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReferenceState {
    /// Desired position x_d, m.
    pub position_m: f64,
    /// Desired velocity x_d', m/s.
    pub velocity_mps: f64,
    /// Desired acceleration x_d'', m/s².
    pub acceleration_mps2: f64,
}

/// One point of a point-list trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryPoint {
    /// Time, s.
    pub t_s: f64,
    /// Desired position, m.
    pub position_m: f64,
}

/// A tracking function.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trajectory<'a> {
    /// A step from `initial_m` to `target_m` at `start_s`.
    Step {
        /// Position before the step, m.
        initial_m: f64,
        /// Position after the step, m.
        target_m: f64,
        /// Time of the step, s.
        start_s: f64,
    },
    /// `amplitude_m sin(2 pi frequency_hz t) + offset_m`.
    Sine {
        /// Amplitude A, m.
        amplitude_m: f64,
        /// Frequency f, Hz.
        frequency_hz: f64,
        /// Offset, m.
        offset_m: f64,
    },
    /// Piecewise linear through the points, which must be in increasing time.
    Points(&'a [TrajectoryPoint]),
}

impl Trajectory<'_> {
    /// The desired state at time `t_s`.
    #[inline]
    pub fn sample(&self, t_s: f64) -> ReferenceState {
        match *self {
            Trajectory::Step {
                initial_m,
                target_m,
                start_s,
            } => ReferenceState {
                position_m: if t_s >= start_s { target_m } else { initial_m },
                velocity_mps: 0.0,
                acceleration_mps2: 0.0,
            },
            Trajectory::Sine {
                amplitude_m,
                frequency_hz,
                offset_m,
            } => {
                let omega = 2.0 * core::f64::consts::PI * frequency_hz;
                let (sin, cos) = (libm::sin(omega * t_s), libm::cos(omega * t_s));
                ReferenceState {
                    position_m: amplitude_m * sin + offset_m,
                    velocity_mps: amplitude_m * omega * cos,
                    acceleration_mps2: -amplitude_m * omega * omega * sin,
                }
            }
            Trajectory::Points(points) => sample_points(points, t_s),
        }
    }

    /// The mean of the reference over `[t_s - half_width_s, t_s + half_width_s]` with its exact
    /// velocity and acceleration (the module documentation). A step, and a half-width that is
    /// not above 0 (or not finite), give [`Trajectory::sample`] at `t_s` bit for bit.
    pub fn sample_mean(&self, t_s: f64, half_width_s: f64) -> ReferenceState {
        if !(half_width_s > 0.0 && half_width_s.is_finite()) {
            return self.sample(t_s);
        }
        let h = half_width_s;
        let (lo, hi) = (self.sample(t_s - h), self.sample(t_s + h));
        let position_m = match *self {
            Trajectory::Step { .. } => return self.sample(t_s),
            Trajectory::Sine {
                amplitude_m,
                frequency_hz,
                offset_m,
            } => {
                let wh = 2.0 * core::f64::consts::PI * frequency_hz * h;
                let gain = if wh != 0.0 { libm::sin(wh) / wh } else { 1.0 };
                let omega_t = 2.0 * core::f64::consts::PI * frequency_hz * t_s;
                amplitude_m * libm::sin(omega_t) * gain + offset_m
            }
            Trajectory::Points(points) => points_integral(points, t_s - h, t_s + h) / (2.0 * h),
        };
        ReferenceState {
            position_m,
            velocity_mps: (hi.position_m - lo.position_m) / (2.0 * h),
            acceleration_mps2: (hi.velocity_mps - lo.velocity_mps) / (2.0 * h),
        }
    }

    /// The position the trajectory ends at (the step's target, the last point, the sine at
    /// `t_end_s`).
    pub fn final_position_m(&self, t_end_s: f64) -> f64 {
        self.sample(t_end_s).position_m
    }
}

/// The integral of a point list's position over `[a, b]` (`a < b`), m s: exact (trapezoids
/// between the points inside the window, the holds outside the list).
fn points_integral(points: &[TrajectoryPoint], a: f64, b: f64) -> f64 {
    let mut total = 0.0;
    let (mut t, mut x) = (a, sample_points(points, a).position_m);
    let first = points.partition_point(|p| p.t_s <= a);
    for p in points.iter().skip(first) {
        if p.t_s >= b {
            break;
        }
        total += 0.5 * (x + p.position_m) * (p.t_s - t);
        (t, x) = (p.t_s, p.position_m);
    }
    total + 0.5 * (x + sample_points(points, b).position_m) * (b - t)
}

fn sample_points(points: &[TrajectoryPoint], t_s: f64) -> ReferenceState {
    let hold = |position_m| ReferenceState {
        position_m,
        ..ReferenceState::default()
    };
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return ReferenceState::default();
    };
    if t_s <= first.t_s {
        return hold(first.position_m);
    }
    if t_s >= last.t_s {
        return hold(last.position_m);
    }
    // First index whose time is beyond t: the segment is [i-1, i].
    let i = points.partition_point(|p| p.t_s <= t_s);
    let (a, b) = (points[i - 1], points[i]);
    let span_s = b.t_s - a.t_s;
    if span_s <= 0.0 {
        return hold(b.position_m);
    }
    let slope = (b.position_m - a.position_m) / span_s;
    ReferenceState {
        position_m: a.position_m + slope * (t_s - a.t_s),
        velocity_mps: slope,
        acceleration_mps2: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_derivatives_match_finite_differences() {
        let sine = Trajectory::Sine {
            amplitude_m: 0.0254,
            frequency_hz: 0.05,
            offset_m: 0.02921,
        };
        let h = 1e-5;
        for &t in &[0.0, 1.3, 5.0, 12.7] {
            let (lo, mid, hi) = (sine.sample(t - h), sine.sample(t), sine.sample(t + h));
            let velocity = (hi.position_m - lo.position_m) / (2.0 * h);
            let acceleration = (hi.velocity_mps - lo.velocity_mps) / (2.0 * h);
            assert!((velocity - mid.velocity_mps).abs() < 1e-9);
            assert!((acceleration - mid.acceleration_mps2).abs() < 1e-9);
        }
        assert!((sine.sample(0.0).position_m - 0.02921).abs() < 1e-15);
    }

    /// The mean of a ramp's corner is the parabolic blend of the module documentation: `V h /
    /// 4` above the reference at the corner, the reference itself a half-width away, its
    /// velocity and acceleration the derivatives of its position (finite differences).
    #[test]
    fn the_mean_blends_a_corner_and_is_differentiable() {
        let points = [
            TrajectoryPoint {
                t_s: 0.5,
                position_m: 0.01,
            },
            TrajectoryPoint {
                t_s: 1.3,
                position_m: 0.05,
            },
        ];
        let ramp = Trajectory::Points(&points);
        let (v, h) = (0.05, 0.02);
        let corner = ramp.sample_mean(0.5, h);
        assert!((corner.position_m - (0.01 + v * h / 4.0)).abs() < 1e-15);
        assert!((corner.velocity_mps - v / 2.0).abs() < 1e-12);
        assert!((corner.acceleration_mps2 - v / (2.0 * h)).abs() < 1e-9);
        for t in [0.4, 0.9, 1.4] {
            let (mean, exact) = (ramp.sample_mean(t, h), ramp.sample(t));
            assert!((mean.position_m - exact.position_m).abs() < 1e-15, "{t}");
            assert_eq!(mean.acceleration_mps2, 0.0);
        }
        let d = 1e-6;
        for t in [0.485, 0.49, 0.5, 0.51, 1.29, 1.31] {
            let (lo, mid, hi) = (
                ramp.sample_mean(t - d, h),
                ramp.sample_mean(t, h),
                ramp.sample_mean(t + d, h),
            );
            let velocity = (hi.position_m - lo.position_m) / (2.0 * d);
            let acceleration = (hi.velocity_mps - lo.velocity_mps) / (2.0 * d);
            assert!(
                (velocity - mid.velocity_mps).abs() < 1e-7,
                "{t}: {velocity}"
            );
            assert!((acceleration - mid.acceleration_mps2).abs() < 1e-4, "{t}");
        }
        // A sine's mean is the sine scaled by sin(wh)/(wh); a step, and h = 0, as sampled.
        let sine = Trajectory::Sine {
            amplitude_m: 0.0254,
            frequency_hz: 0.05,
            offset_m: 0.02921,
        };
        let wh = 2.0 * core::f64::consts::PI * 0.05 * h;
        let (mean, exact) = (sine.sample_mean(3.0, h), sine.sample(3.0));
        let scaled = (exact.position_m - 0.02921) * libm::sin(wh) / wh + 0.02921;
        assert!((mean.position_m - scaled).abs() < 1e-15);
        assert!((mean.velocity_mps - exact.velocity_mps * libm::sin(wh) / wh).abs() < 1e-12);
        let step = Trajectory::Step {
            initial_m: 0.0,
            target_m: 0.0381,
            start_s: 0.5,
        };
        assert_eq!(step.sample_mean(0.49, h), step.sample(0.49));
        assert_eq!(ramp.sample_mean(0.5, 0.0), ramp.sample(0.5));
    }

    #[test]
    fn step_holds_target_after_start() {
        let step = Trajectory::Step {
            initial_m: 0.0,
            target_m: 0.0381,
            start_s: 0.5,
        };
        assert_eq!(step.sample(0.49).position_m, 0.0);
        assert_eq!(step.sample(0.5).position_m, 0.0381);
        assert_eq!(step.sample(3.0).velocity_mps, 0.0);
    }

    #[test]
    fn points_interpolate_and_hold() {
        let points = [
            TrajectoryPoint {
                t_s: 0.0,
                position_m: 0.0,
            },
            TrajectoryPoint {
                t_s: 1.0,
                position_m: 0.01,
            },
            TrajectoryPoint {
                t_s: 2.0,
                position_m: 0.01,
            },
        ];
        let trajectory = Trajectory::Points(&points);
        let mid = trajectory.sample(0.25);
        assert!((mid.position_m - 0.0025).abs() < 1e-15);
        assert!((mid.velocity_mps - 0.01).abs() < 1e-15);
        assert_eq!(trajectory.sample(-1.0).position_m, 0.0);
        assert_eq!(trajectory.sample(1.5).velocity_mps, 0.0);
        assert_eq!(trajectory.sample(9.0).position_m, 0.01);
        assert_eq!(
            Trajectory::Points(&[]).sample(1.0),
            ReferenceState::default()
        );
    }
}
