//! What moves the piston, on the wire: trajectories, point lists, open-loop programs.

use super::{Args, POINTS_PER_FRAME, TrajectoryKind};
use crate::error::WireError;
use crate::frame::{ArgWriter, FrameError};
use crate::units::{from_micro, round_i32, to_micro};
use pneubench_core::program::{Chamber, OpenLoopProgram, ProgramKind};
use pneubench_core::trajectory::{Trajectory, TrajectoryPoint};

/// A trajectory (`traj`): I08 kind, I32 a, b, c.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WireTrajectory {
    /// Step: a initial position (um), b target (um), c step time (us).
    Step {
        /// Position before the step, um.
        initial_um: i32,
        /// Target, um.
        target_um: i32,
        /// Step time, us.
        start_us: i32,
    },
    /// Sine: a amplitude (um), b frequency (uHz), c offset (um).
    Sine {
        /// Amplitude, um.
        amplitude_um: i32,
        /// Frequency, uHz.
        frequency_uhz: i32,
        /// Offset, um.
        offset_um: i32,
    },
    /// The first `count` points of the buffer (a; b and c must be 0).
    Points {
        /// Points used.
        count: u16,
    },
}

impl WireTrajectory {
    /// The core's view, over the points of the buffer.
    pub fn to_core<'a>(&self, points: &'a [TrajectoryPoint]) -> Trajectory<'a> {
        match *self {
            WireTrajectory::Step {
                initial_um,
                target_um,
                start_us,
            } => Trajectory::Step {
                initial_m: from_micro(initial_um),
                target_m: from_micro(target_um),
                start_s: from_micro(start_us),
            },
            WireTrajectory::Sine {
                amplitude_um,
                frequency_uhz,
                offset_um,
            } => Trajectory::Sine {
                amplitude_m: from_micro(amplitude_um),
                frequency_hz: from_micro(frequency_uhz),
                offset_m: from_micro(offset_um),
            },
            WireTrajectory::Points { count } => {
                Trajectory::Points(&points[..usize::from(count).min(points.len())])
            }
        }
    }

    /// A step or sine of the core in wire units; `None` for a point list (sent by `tpts`).
    pub fn from_core(trajectory: &Trajectory<'_>) -> Option<Self> {
        match *trajectory {
            Trajectory::Step {
                initial_m,
                target_m,
                start_s,
            } => Some(WireTrajectory::Step {
                initial_um: to_micro(initial_m),
                target_um: to_micro(target_m),
                start_us: to_micro(start_s),
            }),
            Trajectory::Sine {
                amplitude_m,
                frequency_hz,
                offset_m,
            } => Some(WireTrajectory::Sine {
                amplitude_um: to_micro(amplitude_m),
                frequency_uhz: to_micro(frequency_hz),
                offset_um: to_micro(offset_m),
            }),
            Trajectory::Points(_) => None,
        }
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        let (kind, a, b, c) = match *self {
            WireTrajectory::Step {
                initial_um,
                target_um,
                start_us,
            } => (TrajectoryKind::Step, initial_um, target_um, start_us),
            WireTrajectory::Sine {
                amplitude_um,
                frequency_uhz,
                offset_um,
            } => (TrajectoryKind::Sine, amplitude_um, frequency_uhz, offset_um),
            WireTrajectory::Points { count } => (TrajectoryKind::Points, i32::from(count), 0, 0),
        };
        w.u8(kind.code())?.i32(a)?.i32(b)?.i32(c)?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        let kind: TrajectoryKind = r.code()?;
        let (a, b, c) = (r.i32()?, r.i32()?, r.i32()?);
        Ok(match kind {
            TrajectoryKind::Step => WireTrajectory::Step {
                initial_um: a,
                target_um: b,
                start_us: c,
            },
            TrajectoryKind::Sine => WireTrajectory::Sine {
                amplitude_um: a,
                frequency_uhz: b,
                offset_um: c,
            },
            TrajectoryKind::Points if b != 0 || c != 0 => return Err(WireError::BadValue),
            TrajectoryKind::Points => WireTrajectory::Points {
                count: u16::try_from(a).map_err(|_| WireError::BadValue)?,
            },
        })
    }
}

/// One point of a point list: time (us), position (um).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct WirePoint {
    /// Time, us.
    pub t_us: i32,
    /// Position, um.
    pub position_um: i32,
}

impl WirePoint {
    /// A core point in wire units.
    pub fn from_point(p: &TrajectoryPoint) -> Self {
        Self {
            t_us: to_micro(p.t_s),
            position_um: to_micro(p.position_m),
        }
    }

    /// The core point.
    pub fn to_point(self) -> TrajectoryPoint {
        TrajectoryPoint {
            t_s: from_micro(self.t_us),
            position_m: from_micro(self.position_um),
        }
    }
}

/// Up to [`POINTS_PER_FRAME`] points of one `tpts` frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PointChunk {
    points: [WirePoint; POINTS_PER_FRAME],
    len: u8,
}

impl PointChunk {
    /// The points, or `None` when more than [`POINTS_PER_FRAME`].
    pub fn new(points: &[WirePoint]) -> Option<Self> {
        if points.len() > POINTS_PER_FRAME {
            return None;
        }
        let mut out = [WirePoint::default(); POINTS_PER_FRAME];
        out[..points.len()].copy_from_slice(points);
        Some(Self {
            points: out,
            len: points.len() as u8,
        })
    }

    /// The points held.
    pub fn as_slice(&self) -> &[WirePoint] {
        &self.points[..usize::from(self.len)]
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        w.u8(self.len)?;
        for p in self.as_slice() {
            w.i32(p.t_us)?.i32(p.position_um)?;
        }
        Ok(())
    }

    /// A count byte, then exactly that many points (the rest of the arguments).
    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        let count = usize::from(r.u8()?);
        if r.0.remaining() != 8 * count {
            return Err(WireError::BadArguments);
        }
        if count > POINTS_PER_FRAME {
            return Err(WireError::BadValue);
        }
        let mut out = [WirePoint::default(); POINTS_PER_FRAME];
        for slot in &mut out[..count] {
            *slot = WirePoint {
                t_us: r.i32()?,
                position_um: r.i32()?,
            };
        }
        Ok(Self {
            points: out,
            len: count as u8,
        })
    }
}

/// An open-loop program (`olrn`): I08 chamber, I08 kind, I32 from (Pa), to (Pa), step time
/// (us), duration (us).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct WireProgram {
    /// Chamber driven.
    pub chamber: Chamber,
    /// Shape.
    pub kind: ProgramKind,
    /// Pressure at the start, Pa.
    pub from_pa: i32,
    /// Pressure after the step / at the end of the ramp, Pa.
    pub to_pa: i32,
    /// Step (bit) time, us.
    pub change_us: i32,
    /// Duration, us.
    pub duration_us: i32,
}

impl WireProgram {
    /// The core's program in wire units (pressures rounded to Pa, times to us).
    pub fn from_program(p: &OpenLoopProgram) -> Self {
        Self {
            chamber: p.chamber,
            kind: p.kind,
            from_pa: round_i32(p.from_pa),
            to_pa: round_i32(p.to_pa),
            change_us: to_micro(p.change_s),
            duration_us: to_micro(p.duration_s),
        }
    }

    /// The core's program.
    pub fn to_program(self) -> OpenLoopProgram {
        OpenLoopProgram {
            chamber: self.chamber,
            kind: self.kind,
            from_pa: f64::from(self.from_pa),
            to_pa: f64::from(self.to_pa),
            change_s: from_micro(self.change_us),
            duration_s: from_micro(self.duration_us),
        }
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        w.u8(self.chamber.code())?
            .u8(self.kind.code())?
            .i32(self.from_pa)?
            .i32(self.to_pa)?
            .i32(self.change_us)?
            .i32(self.duration_us)?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        Ok(Self {
            chamber: r.code()?,
            kind: r.code()?,
            from_pa: r.i32()?,
            to_pa: r.i32()?,
            change_us: r.i32()?,
            duration_us: r.i32()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::law::{WireEstimator, WireModel};
    use pneubench_core::control::LawModel;
    use pneubench_core::estimator::VelocityEstimator;

    #[test]
    fn estimator_cutoff_survives_the_wire() {
        let filtered = VelocityEstimator::filtered(1e-3, 50.0);
        assert_eq!(
            WireEstimator::from_estimator(&filtered),
            WireEstimator::Filtered { cutoff_mhz: 50_000 }
        );
        assert_eq!(
            WireEstimator::from_estimator(&VelocityEstimator::difference(1e-3)),
            WireEstimator::Difference
        );
    }

    /// The differentiator's `L` and the observer's bandwidth survive the wire, and come back
    /// as the same estimator bit for bit; a parameter that is not positive is refused.
    #[test]
    fn new_estimators_survive_the_wire() {
        for estimator in [
            VelocityEstimator::levant(1e-3, 1000.0),
            VelocityEstimator::observer(1e-3, 120.0),
            VelocityEstimator::edge_timing(1e-3, 0.05),
        ] {
            let wire = WireEstimator::from_estimator(&estimator);
            assert_eq!(wire.to_estimator(1e-3), Some(estimator));
        }
        assert_eq!(
            WireEstimator::from_estimator(&VelocityEstimator::levant(1e-3, 2.5)),
            WireEstimator::Levant {
                lipschitz_mm_per_s3: 2500
            }
        );
        for wire in [
            WireEstimator::Levant {
                lipschitz_mm_per_s3: 0,
            },
            WireEstimator::Observer {
                bandwidth_mrad_s: -1,
            },
            WireEstimator::Filtered { cutoff_mhz: 0 },
            WireEstimator::EdgeTiming { timeout_us: 0 },
        ] {
            assert_eq!(wire.to_estimator(1e-3), None);
        }
    }

    #[test]
    fn program_and_model_conversions() {
        let program = OpenLoopProgram {
            chamber: Chamber::Two,
            kind: ProgramKind::Prbs,
            from_pa: 1e5,
            to_pa: 2.5e5,
            change_s: 0.02,
            duration_s: 3.0,
        };
        assert_eq!(WireProgram::from_program(&program).to_program(), program);
        let model = LawModel::THESIS;
        let back = WireModel::from_model(&model).to_model();
        assert!(
            (back.mass_kg - 0.268).abs() < 1e-12 && (back.coulomb_friction_n - 0.8).abs() < 1e-12
        );
    }
}
