//! The stage over the typed Bowler host client (`pneubench-host`): every board call the bridge
//! makes is in this file. A move is `stop`, the plan's points and a point-list trajectory
//! (`tpts`, `traj`), `strt`; the pose is a `smpl` GET, which also keeps the board's watchdog
//! fed. Each board drives one axis (its axis 0); a stage of several axes has one board, and
//! one `HostStage`, per axis. A coordinated move loads every axis first and then starts them
//! one after the other (`load_move`, `start_loaded`): the start of the last axis trails the
//! first by the `strt` round trips of the others.

use crate::stage::{MOVE_POINTS, MovePlan, Stage, StageError, StageSample};
use pneubench_host::{Client, HostError};
use pneubench_link::Link;
use pneubench_protocol::StreamMode;

/// The stage's axis on the board.
const AXIS: u8 = 0;

/// A board driven through the host client.
pub struct HostStage<L: Link> {
    client: Client<L>,
    counts_per_m: f64,
    period_s: f64,
}

fn stage_error(e: HostError) -> StageError {
    StageError(e.to_string())
}

impl<L: Link> HostStage<L> {
    /// Checks the board (ping, the `pnb.bench` namespace, `info`), stops its law and its
    /// sample stream.
    pub fn connect(mut client: Client<L>) -> Result<Self, StageError> {
        client.ping().map_err(stage_error)?;
        let namespaces = client.namespaces().map_err(stage_error)?;
        if !namespaces.iter().any(|n| n.starts_with("pnb.bench.")) {
            return Err(StageError(format!(
                "the board has no pnb.bench namespace (it has: {})",
                namespaces.join(", ")
            )));
        }
        let info = client.info(AXIS).map_err(stage_error)?;
        let counts_per_m = info.counts_per_m().ok_or_else(|| {
            StageError("the board reports no encoder resolution (counts per metre)".into())
        })?;
        client.stop(AXIS).map_err(stage_error)?;
        client.set_stream(StreamMode::Off, 1).map_err(stage_error)?;
        let period_s = info
            .period_s()
            .ok_or_else(|| StageError("the board reports no control rate".into()))?;
        Ok(Self {
            client,
            counts_per_m,
            period_s,
        })
    }
}

impl<L: Link> HostStage<L> {
    /// The board's encoder resolution, counts per metre (`info`).
    pub fn counts_per_m(&self) -> f64 {
        self.counts_per_m
    }
}

impl<L: Link> Stage for HostStage<L> {
    fn poll(&mut self) -> Result<StageSample, StageError> {
        let s = self.client.sample(AXIS).map_err(stage_error)?;
        Ok(StageSample {
            position_m: f64::from(s.encoder_counts) / self.counts_per_m,
            move_time_s: f64::from(s.tick) * self.period_s,
            running: s.is_running(),
            locked: s.status & pneubench_core::board::status::LOCKED != 0,
            fault: s.fault,
        })
    }

    fn start_move(&mut self, plan: &MovePlan) -> Result<(), StageError> {
        self.load_move(plan)?;
        self.start_loaded(plan)
    }

    fn load_move(&mut self, plan: &MovePlan) -> Result<(), StageError> {
        let points = &plan.points[..plan.points.len().min(MOVE_POINTS)];
        self.client.stop(AXIS).map_err(stage_error)?;
        self.client
            .load_point_list(AXIS, points)
            .map_err(stage_error)
    }

    fn start_loaded(&mut self, _plan: &MovePlan) -> Result<(), StageError> {
        self.client.start(AXIS).map_err(stage_error)
    }

    fn stop(&mut self) -> Result<(), StageError> {
        self.client.stop(AXIS).map_err(stage_error)
    }

    fn set_lock(&mut self, engaged: bool) -> Result<(), StageError> {
        if engaged {
            self.client.stop(AXIS).map_err(stage_error)?;
        }
        self.client.set_lock(AXIS, engaged).map_err(stage_error)
    }

    fn clear_fault(&mut self) -> Result<(), StageError> {
        self.client.clear_fault(AXIS).map_err(stage_error)
    }
}
