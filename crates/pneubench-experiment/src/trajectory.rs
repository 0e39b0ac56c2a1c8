//! The tracking function of an experiment, owning its points.
//!
//! The core's [`Trajectory`] is the one definition of the tracking functions (their equations,
//! sampling and derivatives); it borrows a point list because the core has no heap (the
//! firmware keeps its points in a fixed array and lends a slice). An experiment read from a
//! config must own its points, so this type holds the same parameters with a `Vec`, is built
//! directly from `[trajectory]`, and has one conversion, [`OwnedTrajectory::as_core`], a
//! borrow that copies nothing but the scalars: every use samples through the core's type.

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
