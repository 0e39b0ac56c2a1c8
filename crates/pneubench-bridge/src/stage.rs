//! The stage as the bridge drives it, and the moves it plans.
//!
//! A move is a minimum-jerk profile from the current position `x0` to the target `x1`,
//! `x(t) = x0 + (x1 - x0) (10 s^3 - 15 s^4 + 6 s^5)`, `s = t / T`, sampled at
//! [`MOVE_POINTS`] points for the board's piecewise-linear point trajectory (its peak speed is
//! `1.875 |x1 - x0| / T`; `T` is chosen for the configured top speed, at least
//! [`MIN_MOVE_S`]). Before a plan is sent it is checked against the board's own stroke-limit
//! rule (the supervisor's [`stopping_distance_m`] with a lock fitted, [`reaction_and_coast_m`]
//! without, as `pneubench_core::braking` says): at every point moving faster than
//! `braking_min_speed_mps` toward an end, with the speed raised by [`SPEED_MARGIN`] for tracking
//! lag, the position plus the stopping distance must stay inside the braking margins. A plan
//! that fails is slowed (halved, up to [`SLOWDOWNS`] times) and refused if it still fails: the
//! bridge never sends a move the supervisor would stop.

use pneubench_core::braking::{BrakingStart, reaction_and_coast_m, stopping_distance_m};
use pneubench_core::supervisor::{FaultCode, SupervisorConfig};
use pneubench_core::trajectory::TrajectoryPoint;

/// Points of a planned move (one `tpts` frame holds 31).
pub const MOVE_POINTS: usize = 31;
/// Shortest move, s.
pub const MIN_MOVE_S: f64 = 0.3;
/// Factor on the planned speed in the stroke-limit check.
pub const SPEED_MARGIN: f64 = 1.25;
/// Times a plan is slowed before it is refused.
pub const SLOWDOWNS: u32 = 6;

/// What the stage reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageSample {
    /// Axis 1 position, m.
    pub position_m: f64,
    /// Time since the current move started, s.
    pub move_time_s: f64,
    /// The law is running.
    pub running: bool,
    /// The lock is engaged.
    pub locked: bool,
    /// The latched fault.
    pub fault: FaultCode,
}

/// A stage error (the link or the board), as text for the log and STATUS.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct StageError(pub String);

/// One axis of a stage, as the bridge drives it (a board). Every call blocks until the board
/// answered.
pub trait Stage {
    /// The latest sample.
    fn poll(&mut self) -> Result<StageSample, StageError>;
    /// Starts `plan` (the law stopped, the points loaded, the law started).
    fn start_move(&mut self, plan: &MovePlan) -> Result<(), StageError>;
    /// Loads `plan` without starting it (the law stopped, the points loaded), so that the
    /// axes of a coordinated move start as close together as the links allow. Default:
    /// nothing, and [`Stage::start_loaded`] does all of [`Stage::start_move`].
    fn load_move(&mut self, plan: &MovePlan) -> Result<(), StageError> {
        let _ = plan;
        Ok(())
    }
    /// Starts the plan that [`Stage::load_move`] loaded. Default: [`Stage::start_move`].
    fn start_loaded(&mut self, plan: &MovePlan) -> Result<(), StageError> {
        self.start_move(plan)
    }
    /// Stops the law (valves vented).
    fn stop(&mut self) -> Result<(), StageError>;
    /// Stops the law and engages the lock (`true`), or releases it (`false`).
    fn set_lock(&mut self, engaged: bool) -> Result<(), StageError>;
    /// Clears a latched fault.
    fn clear_fault(&mut self) -> Result<(), StageError>;
}

/// A planned move of one axis.
#[derive(Debug, Clone, PartialEq)]
pub struct MovePlan {
    /// The points, from t = 0 at the start position to the target at `duration_s`.
    pub points: Vec<TrajectoryPoint>,
    /// Target, m.
    pub target_m: f64,
    /// Duration, s.
    pub duration_s: f64,
}

/// Why a move was not planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "the board would stop this move at the stroke limit: at {position_mm:.2} mm and {speed_mm_s:.1} mm/s the stopping distance reaches the braking margin, even at 1/{slowdown} of the top speed"
)]
pub struct PlanError {
    /// Where the check failed, mm.
    pub position_mm: f64,
    /// At what planned speed, mm/s.
    pub speed_mm_s: f64,
    /// The slowest plan tried, as a divisor of the top speed.
    pub slowdown: u32,
}

fn min_jerk(from_m: f64, to_m: f64, duration_s: f64) -> Vec<TrajectoryPoint> {
    (0..MOVE_POINTS)
        .map(|i| {
            let s = i as f64 / (MOVE_POINTS - 1) as f64;
            let blend = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
            TrajectoryPoint {
                t_s: s * duration_s,
                position_m: from_m + (to_m - from_m) * blend,
            }
        })
        .collect()
}

/// The supervisor's stopping distance at `speed_mps` toward the end `room_m` away, with the
/// chambers pushing at most `force_n` during the valves' dead time: with a lock fitted the
/// larger of the estimate and the bound, without the estimate alone with no external force
/// (the rule of `pneubench_core::braking`).
fn supervisor_stop_m(c: &SupervisorConfig, speed_mps: f64, force_n: f64, room_m: f64) -> f64 {
    let mut free = *c;
    if !c.lock_present {
        free.external_force_n = 0.0;
    }
    let estimate = reaction_and_coast_m(&free, speed_mps);
    if !c.lock_present {
        return estimate;
    }
    let start = BrakingStart {
        speed_mps,
        dead_time_force_n: force_n,
    };
    estimate.max(stopping_distance_m(c, &start, room_m.max(0.0)))
}

/// The first point of `points` where the stroke-limit rule would fire: (position, speed). The
/// chambers' force during the dead time is taken as what the plan needs there (the model mass
/// times the plan's largest acceleration, plus the model's friction at that speed), raised by
/// [`SPEED_MARGIN`] like the speed.
fn stroke_violation(points: &[TrajectoryPoint], c: &SupervisorConfig) -> Option<(f64, f64)> {
    let speeds: Vec<f64> = points
        .windows(2)
        .map(|w| (w[1].position_m - w[0].position_m) / (w[1].t_s - w[0].t_s))
        .collect();
    let largest_accel = speeds
        .windows(2)
        .zip(points.windows(3))
        .map(|(v, p)| ((v[1] - v[0]) / (0.5 * (p[2].t_s - p[0].t_s))).abs())
        .fold(0.0, f64::max);
    points.windows(2).zip(&speeds).find_map(|(w, &plan_v)| {
        let v = plan_v * SPEED_MARGIN;
        if v.abs() <= c.braking_min_speed_mps {
            return None;
        }
        let force = SPEED_MARGIN
            * (c.model_mass_kg * largest_accel
                + c.model_coulomb_n
                + c.model_viscous_ns_per_m * v.abs());
        [w[0].position_m, w[1].position_m]
            .into_iter()
            .find_map(|x| {
                let room = if v > 0.0 {
                    c.stroke_m - c.braking_margin_m - x
                } else {
                    x - c.braking_margin_m
                };
                let stop = supervisor_stop_m(c, v.abs(), force, room);
                let ahead = x + v.signum() * stop;
                let outside = (v > 0.0 && ahead > c.stroke_m - c.braking_margin_m)
                    || (v < 0.0 && ahead < c.braking_margin_m);
                outside.then_some((x, v))
            })
    })
}

/// Plans a move from `from_m` to `to_m` at up to `max_speed_mps`, checked as the module says.
pub fn plan_move(
    from_m: f64,
    to_m: f64,
    max_speed_mps: f64,
    supervisor: &SupervisorConfig,
) -> Result<MovePlan, PlanError> {
    let mut speed = max_speed_mps;
    let mut last = (from_m, 0.0);
    for slowdown in 0..=SLOWDOWNS {
        let duration_s = (1.875 * (to_m - from_m).abs() / speed).max(MIN_MOVE_S);
        let points = min_jerk(from_m, to_m, duration_s);
        match stroke_violation(&points, supervisor) {
            None => {
                return Ok(MovePlan {
                    points,
                    target_m: to_m,
                    duration_s,
                });
            }
            Some(found) => last = found,
        }
        if slowdown < SLOWDOWNS {
            speed *= 0.5;
        }
    }
    Err(PlanError {
        position_mm: last.0 * 1e3,
        speed_mm_s: last.1 * 1e3,
        slowdown: 1 << SLOWDOWNS,
    })
}

/// Plans a coordinated move of every axis from `from_m` to `to_m` (axis positions, m), axis
/// `i` at up to `limits[i].0` m/s under the supervisor `limits[i].1`: each axis is first
/// planned alone ([`plan_move`], slowed until its own stroke-limit rule holds), the longest of
/// those durations becomes the move's, and every axis is planned again on it with the same
/// normalised time `s = t / T`. All axes then start together, arrive together, and their
/// planned point stays on the straight line between the start and the target (the map from
/// axis positions to the stage frame is linear). Each re-planned axis is only slower than it
/// was alone, and is checked again all the same. An error names the axis (0-based).
pub fn plan_coordinated(
    from_m: &[f64],
    to_m: &[f64],
    limits: &[(f64, &SupervisorConfig)],
) -> Result<Vec<MovePlan>, (usize, PlanError)> {
    let mut duration_s: f64 = 0.0;
    for (i, ((&from, &to), (speed, supervisor))) in from_m.iter().zip(to_m).zip(limits).enumerate()
    {
        let alone = plan_move(from, to, *speed, supervisor).map_err(|e| (i, e))?;
        duration_s = duration_s.max(alone.duration_s);
    }
    let mut plans = Vec::with_capacity(from_m.len());
    for (i, ((&from, &to), (_, supervisor))) in from_m.iter().zip(to_m).zip(limits).enumerate() {
        let points = min_jerk(from, to, duration_s);
        if let Some((x, v)) = stroke_violation(&points, supervisor) {
            return Err((
                i,
                PlanError {
                    position_mm: x * 1e3,
                    speed_mm_s: v * 1e3,
                    slowdown: 1,
                },
            ));
        }
        plans.push(MovePlan {
            points,
            target_m: to,
            duration_s,
        });
    }
    Ok(plans)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pneubench_sim::Experiment;

    fn supervisor() -> SupervisorConfig {
        Experiment::from_config(&Default::default(), "t")
            .unwrap()
            .supervisor
    }

    #[test]
    fn a_plan_starts_and_ends_at_rest_and_keeps_to_the_speed() {
        let plan = plan_move(0.0, 0.05, 0.04, &supervisor()).unwrap();
        let (first, last) = (plan.points[0], plan.points[MOVE_POINTS - 1]);
        assert_eq!((first.t_s, first.position_m), (0.0, 0.0));
        assert!(
            (last.position_m - 0.05).abs() < 1e-15 && (last.t_s - plan.duration_s).abs() < 1e-12
        );
        let top = plan
            .points
            .windows(2)
            .map(|w| (w[1].position_m - w[0].position_m) / (w[1].t_s - w[0].t_s))
            .fold(0.0f64, f64::max);
        assert!(top <= 0.04 + 1e-9 && top > 0.035, "top speed {top}");
        assert!(
            plan.points
                .windows(2)
                .all(|w| w[1].position_m >= w[0].position_m)
        );
    }

    #[test]
    fn plans_toward_an_end_respect_the_stopping_distance() {
        let c = supervisor();
        // A fast approach to the top of the workspace is slowed until the rule holds.
        let plan = plan_move(0.01, 0.112, 0.5, &c).unwrap();
        assert!(stroke_violation(&plan.points, &c).is_none());
        assert!(plan.duration_s > 1.875 * 0.102 / 0.5);
        // A target inside the margin cannot be approached at any speed that moves.
        let mut tight = c;
        tight.braking_min_speed_mps = 0.0;
        let error = plan_move(0.01, 0.1139, 0.04, &tight).unwrap_err();
        assert!(error.to_string().contains("stroke limit"), "{error}");
    }

    #[test]
    fn a_coordinated_plan_shares_its_duration_and_keeps_to_the_line() {
        let c = supervisor();
        let (from, to) = ([0.02, 0.05, 0.03], [0.06, 0.05, 0.01]);
        let slow = 0.01;
        let plans = plan_coordinated(&from, &to, &[(0.04, &c), (0.04, &c), (slow, &c)]).unwrap();
        // The slowest axis (20 mm at 10 mm/s) sets the duration for all.
        let expected = 1.875 * 0.02 / slow;
        for plan in &plans {
            assert!(
                (plan.duration_s - expected).abs() < 1e-12,
                "{}",
                plan.duration_s
            );
        }
        // Every point lies on the segment at the same fraction of each axis's way.
        for k in 0..MOVE_POINTS {
            let f0 = (plans[0].points[k].position_m - from[0]) / (to[0] - from[0]);
            let f2 = (plans[2].points[k].position_m - from[2]) / (to[2] - from[2]);
            assert!((f0 - f2).abs() < 1e-12, "point {k}: {f0} vs {f2}");
            assert_eq!(plans[1].points[k].position_m, 0.05);
            assert_eq!(plans[0].points[k].t_s, plans[2].points[k].t_s);
        }
        // One axis that cannot move refuses the whole move, naming it.
        let mut tight = c;
        tight.braking_min_speed_mps = 0.0;
        let (axis, _) = plan_coordinated(
            &[0.01, 0.01],
            &[0.05, 0.1139],
            &[(0.04, &c), (0.04, &tight)],
        )
        .unwrap_err();
        assert_eq!(axis, 1);
    }
}
