//! The stage over the Bowler host client (`pneubench-host`): every board call the bridge makes
//! is in this file. A move is `stop`, `tpts` (the plan's points, one frame), `traj` (point list),
//! `strt`; the pose is a `smpl` GET, which also keeps the board's watchdog fed.

use crate::stage::{MOVE_POINTS, MovePlan, Stage, StageError, StageSample};
use pneubench_core::board::status;
use pneubench_core::bowler::Method;
use pneubench_core::firmware::{WireSample, to_micro};
use pneubench_core::supervisor::FaultCode;
use pneubench_host::{Client, HostError, arg_i32s};
use pneubench_link::Link;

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
        let info = client.info().map_err(stage_error)?;
        client
            .call(Method::Post, b"stop", &[])
            .map_err(stage_error)?;
        client
            .call(Method::Post, b"strm", &[0, 0, 1])
            .map_err(stage_error)?;
        Ok(Self {
            client,
            counts_per_m: info.counts_per_m(),
            period_s: 1e3 / f64::from(info.rate_mhz.max(1)),
        })
    }

    fn post(&mut self, rpc: &[u8; 4], args: &[u8]) -> Result<(), StageError> {
        self.client
            .call(Method::Post, rpc, args)
            .map(|_| ())
            .map_err(stage_error)
    }
}

impl<L: Link> Stage for HostStage<L> {
    fn poll(&mut self) -> Result<StageSample, StageError> {
        let frame = self
            .client
            .call(Method::Get, b"smpl", &[])
            .map_err(stage_error)?;
        let s = WireSample::read(&frame)
            .ok_or_else(|| StageError("a short smpl reply from the board".into()))?;
        Ok(StageSample {
            position_m: f64::from(s.encoder_counts) / self.counts_per_m,
            move_time_s: f64::from(s.tick) * self.period_s,
            running: s.status & status::RUNNING != 0,
            locked: s.status & status::LOCKED != 0,
            fault: FaultCode::from_u8(s.fault),
        })
    }

    fn start_move(&mut self, plan: &MovePlan) -> Result<(), StageError> {
        let points = &plan.points[..plan.points.len().min(MOVE_POINTS)];
        self.post(b"stop", &[])?;
        let mut args = vec![0, 0, points.len() as u8];
        for p in points {
            args.extend(arg_i32s(&[to_micro(p.t_s), to_micro(p.position_m)]));
        }
        self.post(b"tpts", &args)?;
        let mut traj = vec![3];
        traj.extend(arg_i32s(&[points.len() as i32, 0, 0]));
        self.post(b"traj", &traj)?;
        self.post(b"strt", &[])
    }

    fn stop(&mut self) -> Result<(), StageError> {
        self.post(b"stop", &[])
    }

    fn set_lock(&mut self, engaged: bool) -> Result<(), StageError> {
        if engaged {
            self.post(b"stop", &[])?;
        }
        self.post(b"lock", &[u8::from(engaged)])
    }

    fn clear_fault(&mut self) -> Result<(), StageError> {
        self.post(b"clrf", &[])
    }
}
