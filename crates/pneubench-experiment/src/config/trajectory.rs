//! `[trajectory]`: the tracking function. Every key is checked whichever kind is chosen: the
//! keys of the chosen kind against the stroke (and a sine's frequency against the control
//! rate), the others for finiteness and sign.

use super::ConfigError;
use super::check::Check;
use crate::trajectory::OwnedTrajectory;
use pneubench_core::TrajectoryPoint;
use serde::{Deserialize, Serialize};

/// Most points of a point list.
pub const MAX_POINTS: usize = 100_000;

/// Fewest control periods per sine period: a sine faster than `control_rate_hz /
/// MIN_PERIODS_PER_CYCLE` is sampled too coarsely to be tracked (and at half the rate or more
/// it aliases to a slower one).
pub const MIN_PERIODS_PER_CYCLE: f64 = 10.0;

/// Trajectory kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryKind {
    /// A step to `target_mm`.
    Step,
    /// `amplitude_mm sin(2 pi frequency_hz t) + offset_mm`.
    Sine,
    /// Piecewise linear through `[[trajectory.points]]`.
    Points,
    /// A constant-velocity move (an insertion, thesis section 2.3.1) from
    /// `initial_position_mm` to `target_mm` at `ramp_velocity_mm_per_s`, starting at
    /// `step_time_s`; run as the two-point list `(step_time_s, initial)`, `(step_time_s +
    /// |target - initial| / velocity, target)`.
    Ramp,
}

/// One point of a point-list trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointConfig {
    /// Time, s.
    pub t_s: f64,
    /// Position, mm.
    pub position_mm: f64,
}

/// `[trajectory]`: the tracking function.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryConfig {
    /// Kind.
    pub kind: TrajectoryKind,
    /// Step or ramp target, mm.
    pub target_mm: f64,
    /// Step time, or the time the ramp starts, s.
    pub step_time_s: f64,
    /// Ramp speed, mm/s (> 0; the thesis's insertion speeds are 1 to 50 mm/s).
    pub ramp_velocity_mm_per_s: f64,
    /// Sine amplitude, mm.
    pub amplitude_mm: f64,
    /// Sine frequency, Hz.
    pub frequency_hz: f64,
    /// Sine offset, mm.
    pub offset_mm: f64,
    /// Where the piston starts, at rest, mm.
    pub initial_position_mm: f64,
    /// Points of a point list, in increasing time.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<PointConfig>,
}

impl Default for TrajectoryConfig {
    fn default() -> Self {
        Self {
            kind: TrajectoryKind::Step,
            target_mm: 38.1,
            step_time_s: 0.0,
            ramp_velocity_mm_per_s: 10.0,
            amplitude_mm: 25.4,
            frequency_hz: 0.05,
            offset_mm: 29.21,
            initial_position_mm: 0.0,
            points: Vec::new(),
        }
    }
}

const TRAJECTORY: &str = "trajectory";
/// Largest length of a key the chosen kind does not use, mm.
const LENGTH_MM: f64 = 1.0e4;
/// Latest time, s.
const TIME_S: f64 = 1.0e6;
/// Fastest ramp, mm/s (the rig's cylinder moves at most about 1 m/s).
pub const MAX_RAMP_VELOCITY_MM_PER_S: f64 = 1000.0;

impl TrajectoryConfig {
    /// Checks every key for a rig of `stroke_m` run at `control_rate_hz`.
    pub fn validate(
        &self,
        check: &Check<'_>,
        stroke_m: f64,
        control_rate_hz: f64,
    ) -> Result<(), ConfigError> {
        check.in_stroke(
            TRAJECTORY,
            "initial_position_mm",
            self.initial_position_mm,
            stroke_m,
        )?;
        check.non_negative(TRAJECTORY, "step_time_s", self.step_time_s, TIME_S)?;
        check.non_negative(TRAJECTORY, "amplitude_mm", self.amplitude_mm, LENGTH_MM)?;
        check.non_negative(TRAJECTORY, "frequency_hz", self.frequency_hz, 1.0e6)?;
        check.finite(TRAJECTORY, "offset_mm", self.offset_mm, LENGTH_MM)?;
        let velocity = self.ramp_velocity_mm_per_s;
        if !(velocity.is_finite() && velocity > 0.0 && velocity <= MAX_RAMP_VELOCITY_MM_PER_S) {
            return Err(check.fail(
                TRAJECTORY,
                "ramp_velocity_mm_per_s",
                velocity,
                &format!("a finite speed > 0 and at most {MAX_RAMP_VELOCITY_MM_PER_S} mm/s"),
            ));
        }
        match self.kind {
            TrajectoryKind::Step | TrajectoryKind::Ramp => {
                check.in_stroke(TRAJECTORY, "target_mm", self.target_mm, stroke_m)?;
            }
            TrajectoryKind::Sine => {
                check.non_negative(TRAJECTORY, "target_mm", self.target_mm, LENGTH_MM)?;
                self.validate_sine(check, stroke_m, control_rate_hz)?;
            }
            TrajectoryKind::Points => {
                check.non_negative(TRAJECTORY, "target_mm", self.target_mm, LENGTH_MM)?;
                if self.points.is_empty() {
                    return Err(check.fail(
                        TRAJECTORY,
                        "points",
                        "[]",
                        "at least one [[trajectory.points]] entry with t_s and position_mm",
                    ));
                }
            }
        }
        self.validate_points(check, stroke_m)
    }

    fn validate_sine(
        &self,
        check: &Check<'_>,
        stroke_m: f64,
        control_rate_hz: f64,
    ) -> Result<(), ConfigError> {
        let (amplitude, offset) = (self.amplitude_mm, self.offset_mm);
        let stroke_mm = stroke_m * 1000.0;
        if offset - amplitude < 0.0 || offset + amplitude > stroke_mm {
            return Err(check.fail(
                TRAJECTORY,
                "offset_mm",
                offset,
                &format!(
                    "offset_mm +- amplitude_mm ({amplitude}) within the stroke, 0 to {stroke_mm} mm"
                ),
            ));
        }
        let highest = control_rate_hz / MIN_PERIODS_PER_CYCLE;
        if self.frequency_hz > highest {
            return Err(check.fail(
                TRAJECTORY,
                "frequency_hz",
                self.frequency_hz,
                &format!(
                    "at most {highest} Hz: at least {MIN_PERIODS_PER_CYCLE} control periods per \
                     cycle at [run] control_rate_hz = {control_rate_hz} (a faster sine is \
                     sampled too coarsely, and from half the rate on it aliases)"
                ),
            ));
        }
        Ok(())
    }

    fn validate_points(&self, check: &Check<'_>, stroke_m: f64) -> Result<(), ConfigError> {
        if self.points.len() > MAX_POINTS {
            return Err(check.fail(
                TRAJECTORY,
                "points",
                format!("{} entries", self.points.len()),
                &format!("at most {MAX_POINTS} points"),
            ));
        }
        let mut last_t = f64::NEG_INFINITY;
        for (i, point) in self.points.iter().enumerate() {
            if !(point.t_s.is_finite()
                && point.t_s >= 0.0
                && point.t_s <= TIME_S
                && point.t_s > last_t)
            {
                return Err(check.fail(
                    TRAJECTORY,
                    &format!("points[{i}].t_s"),
                    point.t_s,
                    &format!("a finite time from 0 to {TIME_S} s, later than the point before"),
                ));
            }
            last_t = point.t_s;
            check.in_stroke(
                TRAJECTORY,
                &format!("points[{i}].position_mm"),
                point.position_mm,
                stroke_m,
            )?;
        }
        Ok(())
    }

    /// The tracking function (of a validated config).
    pub fn trajectory(&self) -> OwnedTrajectory {
        match self.kind {
            TrajectoryKind::Step => OwnedTrajectory::Step {
                initial_m: self.initial_position_mm / 1000.0,
                target_m: self.target_mm / 1000.0,
                start_s: self.step_time_s,
            },
            TrajectoryKind::Sine => OwnedTrajectory::Sine {
                amplitude_m: self.amplitude_mm / 1000.0,
                frequency_hz: self.frequency_hz,
                offset_m: self.offset_mm / 1000.0,
            },
            TrajectoryKind::Ramp => {
                let (from, to) = (self.initial_position_mm / 1000.0, self.target_mm / 1000.0);
                let duration_s = (to - from).abs() / (self.ramp_velocity_mm_per_s / 1000.0);
                OwnedTrajectory::Points(vec![
                    TrajectoryPoint {
                        t_s: self.step_time_s,
                        position_m: from,
                    },
                    TrajectoryPoint {
                        t_s: self.step_time_s + duration_s,
                        position_m: to,
                    },
                ])
            }
            TrajectoryKind::Points => OwnedTrajectory::Points(
                self.points
                    .iter()
                    .map(|p| TrajectoryPoint {
                        t_s: p.t_s,
                        position_m: p.position_mm / 1000.0,
                    })
                    .collect(),
            ),
        }
    }
}
