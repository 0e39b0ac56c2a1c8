//! The tracking function of an experiment, owning its points (the core's [`Trajectory`] borrows
//! them).

use pneubench_core::{Trajectory, TrajectoryPoint};

/// A tracking function that owns its points.
#[derive(Debug, Clone, PartialEq)]
pub enum OwnedTrajectory {
    /// A step.
    Step {
        /// Start position, m.
        initial_m: f64,
        /// Target, m.
        target_m: f64,
        /// Step time, s.
        start_s: f64,
    },
    /// A sine.
    Sine {
        /// Amplitude, m.
        amplitude_m: f64,
        /// Frequency, Hz.
        frequency_hz: f64,
        /// Offset, m.
        offset_m: f64,
    },
    /// A point list.
    Points(Vec<TrajectoryPoint>),
}

impl OwnedTrajectory {
    /// The core's borrowed view.
    pub fn as_core(&self) -> Trajectory<'_> {
        match *self {
            OwnedTrajectory::Step {
                initial_m,
                target_m,
                start_s,
            } => Trajectory::Step {
                initial_m,
                target_m,
                start_s,
            },
            OwnedTrajectory::Sine {
                amplitude_m,
                frequency_hz,
                offset_m,
            } => Trajectory::Sine {
                amplitude_m,
                frequency_hz,
                offset_m,
            },
            OwnedTrajectory::Points(ref points) => Trajectory::Points(points),
        }
    }

    /// `step`, `sine` or `points`.
    pub fn kind_name(&self) -> &'static str {
        match self {
            OwnedTrajectory::Step { .. } => "step",
            OwnedTrajectory::Sine { .. } => "sine",
            OwnedTrajectory::Points(_) => "points",
        }
    }

    /// Whether it is a set-point move (step or point list), for which overshoot, steady state
    /// and the step-response metrics are defined.
    pub fn is_set_point(&self) -> bool {
        !matches!(self, OwnedTrajectory::Sine { .. })
    }
}
