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

    /// The position the trajectory ends at (the step's target, the last point, the sine at
    /// `t_end_s`).
    pub fn final_position_m(&self, t_end_s: f64) -> f64 {
        self.sample(t_end_s).position_m
    }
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
