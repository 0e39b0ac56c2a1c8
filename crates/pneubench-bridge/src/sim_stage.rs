//! Simulated boards in this process: one emulated board ([`pneubench_board::Emulator`]: the
//! firmware over the simulated rig of the axis's experiment) per axis, all advanced by one
//! loop, one control period for every board in the same step, as one stage controller with
//! several axes would run them in its 1 kHz tick. The bridge speaks Bowler to each through a
//! [`SimLink`] (the same host client and the same frames as for a board on TCP: each request
//! is answered by that board's firmware when it is written).
//!
//! The stage's own supervisor runs in that step: when any board has latched a fault, every
//! other board's law is stopped (valves vented) and its lock engaged in the same period; the
//! bridge then reports which axis faulted (and, for boards on links, does the same from its
//! poll).
//!
//! The loop runs either in real time ([`SimStage::spawn_realtime`]: absolute deadlines `start +
//! k T`, as the board's emulator) or stepped by the caller ([`SimStage::tick`], for tests that
//! want the run to be the same at every try).

use crate::stage::StageError;
use pneubench_board::{Emulator, Pace};
use pneubench_core::supervisor::FaultCode;
use pneubench_link::Link;
use pneubench_protocol::{Framing, MAX_FRAME_LEN, Parser};
use pneubench_sim::Experiment;
use std::io::{self, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

/// The framing the simulated boards speak.
pub const SIM_FRAMING: Framing = Framing::WithDataChecksum;

struct Boards {
    boards: Vec<Emulator>,
    ticks: u64,
}

/// Where a stage axis is simulated: (board index, axis of that board).
pub type AxisPlace = (usize, u8);

/// Several simulated boards advanced together.
#[derive(Clone)]
pub struct SimStage {
    shared: Arc<Mutex<Boards>>,
    period_s: f64,
}

/// Why the simulated boards cannot run together.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "simulated axes must share one control period: axis 1 runs at {first_s} s, axis {axis} at {other_s} s ([run] rate_hz)"
)]
pub struct PeriodMismatch {
    /// Axis 1's period, s.
    pub first_s: f64,
    /// The first axis (1-based) that differs.
    pub axis: usize,
    /// Its period, s.
    pub other_s: f64,
}

fn lock(shared: &Mutex<Boards>) -> MutexGuard<'_, Boards> {
    // A panic elsewhere leaves the boards as they were after their last whole step.
    shared.lock().unwrap_or_else(PoisonError::into_inner)
}

impl SimStage {
    /// One simulated board per experiment, axis 1 first.
    pub fn new(experiments: &[&Experiment]) -> Result<Self, PeriodMismatch> {
        let boards: Vec<Emulator> = experiments
            .iter()
            .map(|e| Emulator::new(e, SIM_FRAMING, Pace::Lockstep))
            .collect();
        Self::from_boards(boards)
    }

    /// The simulated boards of a stage config, and where each stage axis is: `(board, axis of
    /// that board)` for a simulated axis, `None` for one on a link. Each `board = "sim"` axis
    /// without `board_axis` is a board of its own, in axis order; those with `board_axis` are
    /// the axes of one simulated board of several axes (last), in `board_axis` order.
    pub fn for_config(
        config: &crate::BridgeConfig,
    ) -> Result<(Self, Vec<Option<AxisPlace>>), StageError> {
        let simulated = |a: &&crate::AxisConfig| a.board == Some(crate::BoardSpec::Simulated);
        let mut boards = Vec::new();
        let mut places = Vec::with_capacity(config.axes.len());
        for axis in &config.axes {
            if simulated(&axis) && axis.board_axis.is_none() {
                boards.push(Emulator::new(&axis.experiment, SIM_FRAMING, Pace::Lockstep));
                places.push(Some((boards.len() - 1, 0)));
            } else {
                places.push(None);
            }
        }
        let mut shared: Vec<(u8, &Experiment)> = config
            .axes
            .iter()
            .filter(simulated)
            .filter_map(|a| a.board_axis.map(|k| (k, &a.experiment)))
            .collect();
        if !shared.is_empty() {
            shared.sort_by_key(|(k, _)| *k);
            let experiments: Vec<&Experiment> = shared.iter().map(|(_, e)| *e).collect();
            let board = Emulator::with_axes(&experiments, SIM_FRAMING, Pace::Lockstep)
                .map_err(|e| StageError(format!("the simulated board of several axes: {e}")))?;
            boards.push(board);
            for (place, axis) in places.iter_mut().zip(&config.axes) {
                if let (Some(k), true) = (axis.board_axis, simulated(&axis)) {
                    *place = Some((boards.len() - 1, k));
                }
            }
        }
        let stage = Self::from_boards(boards).map_err(|e| StageError(e.to_string()))?;
        Ok((stage, places))
    }

    fn from_boards(boards: Vec<Emulator>) -> Result<Self, PeriodMismatch> {
        let first_s = boards.first().map_or(1e-3, |b| b.firmware.board.period_s);
        if let Some((i, b)) = boards
            .iter()
            .enumerate()
            .find(|(_, b)| b.firmware.board.period_s != first_s)
        {
            return Err(PeriodMismatch {
                first_s,
                axis: i + 1,
                other_s: b.firmware.board.period_s,
            });
        }
        Ok(Self {
            shared: Arc::new(Mutex::new(Boards { boards, ticks: 0 })),
            period_s: first_s,
        })
    }

    /// The link to board `axis` (0-based: one board per axis, as [`SimStage::new`] makes
    /// them; [`SimStage::for_config`] says which board each axis is on).
    pub fn link(&self, axis: usize) -> SimLink {
        SimLink {
            shared: Arc::clone(&self.shared),
            axis,
            parser: Parser::new(SIM_FRAMING),
            out: Vec::new(),
        }
    }

    /// The control period, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Periods run so far.
    pub fn ticks(&self) -> u64 {
        lock(&self.shared).ticks
    }

    /// One control period of every board, then the stage's supervisor: a fault on any axis of
    /// any board stops every other axis's law and engages its lock.
    pub fn tick(&self) {
        let mut boards = lock(&self.shared);
        for board in &mut boards.boards {
            // The emulator's own period (a rig that gives up latches `plant_failure`).
            board.step();
        }
        let faulted = boards
            .boards
            .iter()
            .any(|b| b.stage_fault() != FaultCode::None);
        if faulted {
            for board in &mut boards.boards {
                for axis in 0..board.axis_count() {
                    if let Some((firmware, _)) = board.axis_mut(axis)
                        && firmware.board.is_running()
                    {
                        firmware.board.stop();
                        firmware.board.set_lock(true);
                    }
                }
            }
        }
        boards.ticks += 1;
    }

    /// Runs `f` on axis `axis`'s board (to look at its rig, or to act on it in a test).
    pub fn with_board<R>(&self, axis: usize, f: impl FnOnce(&mut Emulator) -> R) -> R {
        f(&mut lock(&self.shared).boards[axis])
    }

    /// Runs the boards in real time on a thread of their own until the returned handle is
    /// dropped.
    pub fn spawn_realtime(&self) -> RealtimeLoop {
        let stop = Arc::new(AtomicBool::new(false));
        let stage = self.clone();
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let period = Duration::from_secs_f64(stage.period_s);
            let mut deadline = Instant::now() + period;
            while !flag.load(Ordering::Relaxed) {
                let now = Instant::now();
                if now < deadline {
                    std::thread::sleep(deadline - now);
                }
                stage.tick();
                deadline += period;
            }
        });
        RealtimeLoop {
            stop,
            thread: Some(thread),
        }
    }
}

/// The real-time loop of a [`SimStage`]; dropping it stops the loop.
pub struct RealtimeLoop {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for RealtimeLoop {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// A Bowler link to one simulated board: what is written is parsed, each complete request is
/// answered by the board's firmware at once, and the replies wait to be read.
pub struct SimLink {
    shared: Arc<Mutex<Boards>>,
    axis: usize,
    parser: Parser,
    out: Vec<u8>,
}

impl Write for SimLink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        for &byte in buf {
            let Some(request) = self.parser.push(byte) else {
                continue;
            };
            let mut boards = lock(&self.shared);
            let board = &mut boards.boards[self.axis];
            // Routed by axis on a board of several axes; a reset runs the emulator's homing
            // step, as `pneubench board` does it.
            if let Some(reply) = board.handle_request(&request) {
                let mut bytes = [0u8; MAX_FRAME_LEN];
                if let Ok(n) = reply.encode(SIM_FRAMING, &mut bytes) {
                    self.out.extend_from_slice(&bytes[..n]);
                }
            }
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Read for SimLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.out.is_empty() {
            return Err(io::ErrorKind::WouldBlock.into());
        }
        let n = buf.len().min(self.out.len());
        buf[..n].copy_from_slice(&self.out[..n]);
        self.out.drain(..n);
        Ok(n)
    }
}

impl Link for SimLink {
    fn set_read_timeout(&mut self, _timeout: Duration) -> io::Result<()> {
        Ok(())
    }

    fn set_nonblocking(&mut self) -> io::Result<()> {
        Ok(())
    }
}
