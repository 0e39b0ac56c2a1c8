//! The stage over the typed Bowler host client (`pneubench-host`): every board call the bridge
//! makes is in this file. A move is `stop`, the plan's points and a point-list trajectory
//! (`tpts`, `traj`), `strt`; the pose is a `smpl` GET, which also keeps the board's watchdog
//! fed. A `HostStage` drives one axis of a board: axis 0 of a board of its own
//! ([`HostStage::connect`]), or one of several axes of one board, the `HostStage`s of that board
//! sharing its link ([`HostStage::connect_axes`], `board_axis` in `[[axes]]`). A coordinated
//! move loads every axis first and then starts them one after the other (`load_move`,
//! `start_loaded`): the start of the last axis trails the first by the `strt` round trips of
//! the others.

use crate::stage::{MOVE_POINTS, MovePlan, Stage, StageError, StageSample};
use pneubench_host::{Client, HostError};
use pneubench_link::Link;
use pneubench_protocol::StreamMode;
use std::cell::RefCell;
use std::rc::Rc;

/// One axis of a board driven through the host client.
pub struct HostStage<L: Link> {
    client: Rc<RefCell<Client<L>>>,
    axis: u8,
    counts_per_m: f64,
    period_s: f64,
}

fn stage_error(e: HostError) -> StageError {
    StageError(e.to_string())
}

impl<L: Link> HostStage<L> {
    /// Checks the board (ping, the `pnb.bench` namespace, `info`), stops its law and its
    /// sample stream.
    pub fn connect(client: Client<L>) -> Result<Self, StageError> {
        let mut axes = Self::connect_axes(client, &[0])?;
        Ok(axes.remove(0))
    }

    /// [`HostStage::connect`] for axes `axes` of one board, sharing its link: each axis is
    /// checked (`info`: the board has it) and stopped. An axis the board lacks is an error
    /// naming it and the board's axis count.
    pub fn connect_axes(mut client: Client<L>, axes: &[u8]) -> Result<Vec<Self>, StageError> {
        client.ping().map_err(stage_error)?;
        let namespaces = client.namespaces().map_err(stage_error)?;
        if !namespaces.iter().any(|n| n.starts_with("pnb.bench.")) {
            return Err(StageError(format!(
                "the board has no pnb.bench namespace (it has: {})",
                namespaces.join(", ")
            )));
        }
        let mut found = Vec::with_capacity(axes.len());
        for &axis in axes {
            let info = client.info(axis).map_err(|e| {
                StageError(format!(
                    "board_axis {axis}: {e} (a board of one axis has axis 0 only)"
                ))
            })?;
            let counts_per_m = info.counts_per_m().ok_or_else(|| {
                StageError("the board reports no encoder resolution (counts per metre)".into())
            })?;
            client.stop(axis).map_err(stage_error)?;
            let period_s = info
                .period_s()
                .ok_or_else(|| StageError("the board reports no control rate".into()))?;
            found.push((axis, counts_per_m, period_s));
        }
        client.set_stream(StreamMode::Off, 1).map_err(stage_error)?;
        let client = Rc::new(RefCell::new(client));
        Ok(found
            .into_iter()
            .map(|(axis, counts_per_m, period_s)| Self {
                client: Rc::clone(&client),
                axis,
                counts_per_m,
                period_s,
            })
            .collect())
    }

    /// The axis of the board this stage drives.
    pub fn board_axis(&self) -> u8 {
        self.axis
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
        let s = self
            .client
            .borrow_mut()
            .sample(self.axis)
            .map_err(stage_error)?;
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
        self.client
            .borrow_mut()
            .stop(self.axis)
            .map_err(stage_error)?;
        self.client
            .borrow_mut()
            .load_point_list(self.axis, points)
            .map_err(stage_error)
    }

    fn start_loaded(&mut self, _plan: &MovePlan) -> Result<(), StageError> {
        self.client
            .borrow_mut()
            .start(self.axis)
            .map_err(stage_error)
    }

    fn stop(&mut self) -> Result<(), StageError> {
        self.client
            .borrow_mut()
            .stop(self.axis)
            .map_err(stage_error)
    }

    fn set_lock(&mut self, engaged: bool) -> Result<(), StageError> {
        if engaged {
            self.client
                .borrow_mut()
                .stop(self.axis)
                .map_err(stage_error)?;
        }
        self.client
            .borrow_mut()
            .set_lock(self.axis, engaged)
            .map_err(stage_error)
    }

    fn clear_fault(&mut self) -> Result<(), StageError> {
        self.client
            .borrow_mut()
            .clear_fault(self.axis)
            .map_err(stage_error)
    }
}
