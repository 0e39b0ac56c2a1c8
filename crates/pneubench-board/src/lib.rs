//! # pneubench-board
//!
//! The emulated servo board: the [`Firmware`] (board loop, trajectory buffer, Bowler
//! RPC server) ticking on the [`SimulatedRig`], served over any [`Link`].
//!
//! The plant advances in control ticks, never in wall time. Pacing decides only when a tick
//! runs:
//! - [`Pace::Realtime`]: a tick at every absolute deadline `start + k T`; wake-up lateness is
//!   recorded (p50, p99, max, overruns: ticks that started after the next was due, which then
//!   run back to back) and reported by `stat` and at exit. A late wake-up delays when frames
//!   leave, never what the physics or the samples are.
//! - [`Pace::Lockstep`]: as fast as the host drives it: with synchronous streaming each `smpl`
//!   request runs one tick and returns its sample (after a fault the board waits for that
//!   host: the faulted sample stays the latest, so the run ends on the same tick at every
//!   try, and the rig settles once the host streams otherwise or goes); with asynchronous
//!   streaming the loop runs free while started (or in the safe state after a fault), sending
//!   each due sample. Idle, the rig does not advance.
//!
//! Between ticks the board answers the frames that have arrived, at most [`REQUEST_BUDGET`] per
//! control period: the rest wait, unread, in the link (the sender's buffer fills and it
//! waits), so no flood of requests can starve the loop.
//!
//! The loop runs with or without a host. [`Emulator::run`] takes its links from a
//! [`LinkSource`] and serves one controlling client at a time; another that connects meanwhile
//! gets [`BUSY_MESSAGE`] and is closed. When the client goes away the loop goes on: in real
//! time at every deadline, in lockstep free-running while the law runs or until the rig has
//! come to rest after a fault, so that the watchdog (silence for `watchdog_s`) fires and the
//! safe state is reached with no host at all. A frame the link cannot take now (a host that
//! stopped reading a pseudo-terminal) is dropped and counted, never waited for; a link that
//! fails on write counts as closed.
//!
//! The physics follows the board's control period: a `rate` request (while idle) rebuilds the
//! simulated rig's integrator for the new period ([`SimulatedRig::set_period_s`]) and converts
//! the supervisor's durations ([`BoardLoop::sync_period`]). [`Emulator::reset_rig`] puts the
//! rig back in its config's initial state, for runs that repeat.
//!
//! A board may have up to four axes ([`Emulator::with_axes`], the [`axes`] module): one loop
//! ticks them all, requests are routed by their axis index, and a fault on any axis stops and
//! locks every axis in the same period.
//!
//! [`BoardLoop::sync_period`]: pneubench_core::board::BoardLoop::sync_period

pub mod axes;
pub mod config;
pub use axes::{AxesError, Axis, MAX_AXES};

use pneubench_core::supervisor::{FaultCode, Supervisor};
use pneubench_firmware::{Firmware, StreamMode, TimingReport};
use pneubench_link::{Link, is_timeout};
use pneubench_plant::SimulatedRig;
use pneubench_protocol::{Frame, Framing, MAX_FRAME_LEN, Method, Parser};
use pneubench_sim::Experiment;
use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The emulator's default MAC (the reference stack's default address).
pub const DEFAULT_MAC: [u8; 6] = [0x74, 0xf7, 0x26, 0x01, 0x01, 0x01];

/// Requests answered per control period at most.
pub const REQUEST_BUDGET: usize = 8;

/// What a second client gets before it is closed.
pub const BUSY_MESSAGE: &str =
    "pneubench board: busy: another host controls this board; connect again when it is done\n";

/// Longest sleep between looks at the link.
const POLL_INTERVAL: Duration = Duration::from_micros(200);

/// When ticks run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pace {
    /// At wall-clock deadlines of the control period.
    Realtime,
    /// As fast as the host drives it.
    Lockstep,
}

/// Wake-up lateness of the realtime loop.
#[derive(Debug, Clone, Default)]
pub struct Lateness {
    samples_us: Vec<u32>,
    next: usize,
    overruns: u32,
    max_us: u32,
    count: u64,
}

/// Lateness values kept for the percentiles (the latest ten minutes at 1 kHz).
const LATENESS_WINDOW: usize = 600_000;

impl Lateness {
    fn record(&mut self, late: Duration, period: Duration) {
        let us = u32::try_from(late.as_micros()).unwrap_or(u32::MAX);
        if self.samples_us.len() < LATENESS_WINDOW {
            self.samples_us.push(us);
        } else {
            self.samples_us[self.next] = us;
            self.next = (self.next + 1) % LATENESS_WINDOW;
        }
        self.max_us = self.max_us.max(us);
        self.count += 1;
        if late > period {
            self.overruns += 1;
        }
    }

    /// p50, p99, max and overruns.
    pub fn report(&self) -> TimingReport {
        let mut sorted = self.samples_us.clone();
        sorted.sort_unstable();
        let at = |q: f64| {
            sorted
                .get(((sorted.len() as f64 - 1.0) * q).round() as usize)
                .copied()
                .unwrap_or(0)
        };
        TimingReport {
            lateness_p50_us: at(0.5),
            lateness_p99_us: at(0.99),
            lateness_max_us: self.max_us,
            overruns: self.overruns,
        }
    }

    /// Ticks measured.
    pub fn count(&self) -> u64 {
        self.count
    }
}

/// Why serving ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// The peer closed the link ([`Emulator::serve`] only).
    Disconnected,
    /// The stop flag was raised (SIGINT, SIGTERM).
    Stopped,
}

/// Where the board's links come from ([`Emulator::run`]).
pub trait LinkSource<'l> {
    /// A new client's link if one is waiting; never blocks.
    fn accept(&mut self) -> io::Result<Option<Box<dyn Link + 'l>>>;

    /// The client of `link` went away: the link to go on listening on (a pseudo-terminal
    /// stays up between hosts), or `None` to wait for the next [`LinkSource::accept`].
    fn closed(&mut self, link: Box<dyn Link + 'l>) -> Option<Box<dyn Link + 'l>> {
        drop(link);
        None
    }
}

/// The one link [`Emulator::serve`] serves.
struct OneLink<'l>(Option<Box<dyn Link + 'l>>);

impl<'l> LinkSource<'l> for OneLink<'l> {
    fn accept(&mut self) -> io::Result<Option<Box<dyn Link + 'l>>> {
        Ok(self.0.take())
    }
}

/// What the board saw, counted in control periods run since the emulator started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Events {
    /// Control periods run.
    pub ticks: u64,
    /// Requests answered.
    pub requests: u64,
    /// The period of the latest request (the watchdog counts from it).
    pub last_request_tick: Option<u64>,
    /// The fault latched now and the period it latched in.
    pub fault: Option<(FaultCode, u64)>,
    /// Most requests answered within one period.
    pub max_requests_per_tick: usize,
    /// Clients that went away.
    pub links_lost: u32,
    /// Clients refused while another was served.
    pub refused: u32,
    /// Frames dropped because the link could not take them.
    pub dropped_frames: u64,
    /// The first axis whose simulated rig's integration gave up, and the period that latched
    /// [`FaultCode::PlantFailure`] (the next after the one that failed; the failure itself:
    /// [`pneubench_plant::Plant::integration_failure`] of that axis's rig).
    pub plant_failure: Option<(usize, u64)>,
}

/// Why [`Emulator::reset_rig`] refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ResetError {
    /// The law (or an open-loop program) is running.
    #[error("cannot reset the rig while running: stop first")]
    Running,
    /// The position is not within the stroke.
    #[error("initial position {0} m is not within the stroke (0 to {1} m)")]
    Position(f64, f64),
}

/// Bytes read from the link and not yet parsed.
struct Inbox {
    parser: Parser,
    buf: [u8; 512],
    start: usize,
    end: usize,
}

impl Inbox {
    fn new(framing: Framing) -> Self {
        Self {
            parser: Parser::new(framing),
            buf: [0; 512],
            start: 0,
            end: 0,
        }
    }
}

/// What a look at the link found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Polled {
    /// Nothing waiting.
    Idle,
    /// Frames answered (or the budget spent): look again soon.
    Busy,
    /// The peer went away.
    Closed,
}

/// The emulated board.
#[derive(Debug)]
pub struct Emulator {
    /// The firmware.
    pub firmware: Firmware,
    /// The simulated rig under it.
    pub rig: SimulatedRig,
    framing: Framing,
    pace: Pace,
    lateness: Lateness,
    events: Events,
    served_this_tick: usize,
    /// Axes 1 to 3 of a board of several axes ([`axes`]); empty for one axis.
    extra: Vec<Axis>,
}

/// Longest a faulted rig is left to come to rest with no host driving the loop, s.
const SETTLE_S: f64 = 2.0;

impl Emulator {
    /// A board over the rig of `experiment`, its law, gains and trajectory as the defaults the
    /// host may change.
    pub fn new(experiment: &Experiment, framing: Framing, pace: Pace) -> Self {
        let rig = experiment.rig();
        let counts_per_m = rig.counts_per_m();
        let board = experiment.board_loop(counts_per_m);
        let pm_per_count = (1e12 / counts_per_m).round() as i32;
        Self {
            firmware: Firmware::new(DEFAULT_MAC, board, pm_per_count),
            rig,
            framing,
            pace,
            lateness: Lateness::default(),
            events: Events::default(),
            served_this_tick: 0,
            extra: Vec::new(),
        }
    }

    /// The lateness measured so far.
    pub fn lateness(&self) -> &Lateness {
        &self.lateness
    }

    /// What the board saw so far.
    pub fn events(&self) -> &Events {
        &self.events
    }

    /// Puts the simulated rig back in its config's initial state, as a homing step of a real
    /// board would: at rest at `initial_position_m` (`None`: the config's), chambers and
    /// valves vented, the lock released, the sensor noise restarted from the config's seed,
    /// the fault schedule from t = 0, at the present control period. The supervisor restarts
    /// (its valve model vented, its encoder memory at the new position, the lock open) with a
    /// latched fault kept: only a clear releases it. The law, gains, trajectory and streaming
    /// stay as the host set them. Refused while running.
    pub fn reset_rig(&mut self, initial_position_m: Option<f64>) -> Result<(), ResetError> {
        reset_rig_of(&mut self.firmware, &mut self.rig, initial_position_m)
    }

    fn send(&mut self, link: &mut dyn Link, frame: &Frame) -> bool {
        let mut bytes = [0u8; MAX_FRAME_LEN];
        let Ok(n) = frame.encode(self.framing, &mut bytes) else {
            return true;
        };
        match link.write_all(&bytes[..n]) {
            Ok(()) => true,
            Err(e) if is_timeout(&e) => {
                // The peer is not reading: drop the frame (and what is queued), never wait.
                self.events.dropped_frames += 1;
                let _ = link.discard_output();
                true
            }
            Err(_) => false,
        }
    }

    /// One control period; `false` when the link failed on the way out.
    fn tick(&mut self, link: Option<&mut dyn Link>) -> bool {
        if self.rig.period_s() != self.firmware.board.period_s {
            self.rig.set_period_s(self.firmware.board.period_s);
        }
        self.firmware.board.sync_period();
        latch_plant_failure(&mut self.firmware, &self.rig, &mut self.events, 0);
        let frame = self.firmware.tick(&mut self.rig);
        self.rig.advance();
        let others = self.tick_extra_axes();
        let fault = self.stage_fault();
        self.events.fault = match (fault, self.events.fault) {
            (FaultCode::None, _) => None,
            (_, Some(seen)) => Some(seen),
            (code, None) => Some((code, self.events.ticks)),
        };
        self.events.ticks += 1;
        self.served_this_tick = 0;
        let Some(link) = link else {
            return true;
        };
        core::iter::once(frame)
            .chain(others)
            .flatten()
            .all(|frame| self.send(&mut *link, &frame))
    }

    /// Answers one request; in lockstep with synchronous streaming a running `smpl` first
    /// runs its tick. `false` when the link failed.
    fn answer(&mut self, link: &mut dyn Link, request: &Frame) -> bool {
        let sync = self.firmware.stream_mode().0 == StreamMode::Synchronous;
        if self.pace == Pace::Lockstep
            && sync
            && &request.rpc == b"smpl"
            && request.method == Method::Get
            && (self.firmware.board.is_running() || self.any_running())
            && (self.extra.is_empty() || request.args().first().is_none_or(|&axis| axis == 0))
            && !self.tick(Some(&mut *link))
        {
            return false;
        }
        if &request.rpc == b"stat" {
            self.firmware.timing = self.lateness.report();
        }
        self.events.requests += 1;
        self.events.last_request_tick = Some(self.events.ticks);
        self.served_this_tick += 1;
        self.events.max_requests_per_tick =
            self.events.max_requests_per_tick.max(self.served_this_tick);
        let reply = if self.extra.is_empty() {
            self.firmware.handle(request)
        } else {
            self.handle_stage(request)
        };
        let sent = match reply {
            Some(reply) => self.send(link, &reply),
            None => true,
        };
        if self.firmware.take_reset_request() {
            // The emulator's homing step: the rig back in its config's initial state. The
            // firmware has stopped the run and refuses a reset while a fault is latched, so
            // the rig cannot be running here.
            let _ = self.reset_rig(None);
        }
        sent
    }

    /// Answers the frames waiting, at most `budget` of them, without waiting.
    fn serve_requests(
        &mut self,
        link: &mut dyn Link,
        inbox: &mut Inbox,
        budget: &mut usize,
    ) -> Polled {
        if link.set_nonblocking().is_err() {
            return Polled::Closed;
        }
        let mut busy = false;
        loop {
            while inbox.start < inbox.end {
                if *budget == 0 {
                    return Polled::Busy;
                }
                let byte = inbox.buf[inbox.start];
                inbox.start += 1;
                if let Some(frame) = inbox.parser.push(byte) {
                    *budget -= 1;
                    busy = true;
                    if !self.answer(link, &frame) {
                        return Polled::Closed;
                    }
                }
            }
            if *budget == 0 {
                return Polled::Busy;
            }
            match link.read(&mut inbox.buf) {
                Ok(0) => return Polled::Closed,
                Ok(n) => (inbox.start, inbox.end, busy) = (0, n, true),
                Err(e) if is_timeout(&e) || e.kind() == io::ErrorKind::Interrupted => {
                    return if busy { Polled::Busy } else { Polled::Idle };
                }
                // Anything else (a pseudo-terminal whose other end closed reads as EIO).
                Err(_) => return Polled::Closed,
            }
        }
    }

    /// Whether a lockstep loop runs a tick without being asked: while streaming
    /// asynchronously and running or faulted, while running with no client, and while a
    /// faulted rig is still coming to rest (moving, chambers not vented, a fitted lock not
    /// yet holding), for at most [`SETTLE_S`] after the fault.
    fn free_running(&self, connected: bool) -> bool {
        let board = &self.firmware.board;
        let asynchronous = self.firmware.stream_mode().0 == StreamMode::Asynchronous;
        let settling = self.events.fault.is_some_and(|(_, at)| {
            let moving = rig_moving(&self.rig) || self.extra_rig_moving();
            moving && ((self.events.ticks - at) as f64) * board.period_s < SETTLE_S
        });
        let running = board.is_running() || self.any_running();
        let faulted = board.has_fault() || self.stage_fault() != FaultCode::None;
        // A board polled synchronously by a connected host settles when the host lets it
        // (streams otherwise, or goes): the sample of the period that latched a fault (every
        // axis's, on a board of several) stays the latest, whenever the host asks, so the
        // host's run ends on the same tick at every try (see `axes`).
        let held = connected && self.firmware.stream_mode().0 == StreamMode::Synchronous;
        (settling && !held) || (asynchronous && (running || faulted)) || (!connected && running)
    }

    /// Serves one link until the peer closes it or `stop` is raised.
    pub fn serve<L: Link>(&mut self, link: &mut L, stop: &AtomicBool) -> io::Result<Ended> {
        let mut source = OneLink(Some(Box::new(link)));
        self.drive(&mut source, stop, true)
    }

    /// Runs the board until `stop` is raised, serving one client at a time from `source`;
    /// the loop goes on with no client (see the crate's documentation).
    pub fn run<'l>(
        &mut self,
        source: &mut dyn LinkSource<'l>,
        stop: &AtomicBool,
    ) -> io::Result<()> {
        self.drive(source, stop, false).map(|_| ())
    }

    fn drive<'l>(
        &mut self,
        source: &mut dyn LinkSource<'l>,
        stop: &AtomicBool,
        end_on_close: bool,
    ) -> io::Result<Ended> {
        let mut link: Option<Box<dyn Link + 'l>> = None;
        let mut inbox = Inbox::new(self.framing);
        let period = |e: &Self| Duration::from_secs_f64(e.firmware.board.period_s);
        let mut deadline = Instant::now() + period(self);
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(Ended::Stopped);
            }
            let mut budget = REQUEST_BUDGET;
            // Looks at the link until the deadline (real time) or once (lockstep).
            loop {
                if let Some(mut new) = source.accept()? {
                    // A client that just left must not make the next one look like a second.
                    let closed = link.as_mut().is_some_and(|l| {
                        self.serve_requests(&mut **l, &mut inbox, &mut budget) == Polled::Closed
                    });
                    if closed {
                        self.events.links_lost += 1;
                        link = link.take().and_then(|l| source.closed(l));
                        inbox = Inbox::new(self.framing);
                    }
                    if link.is_none() {
                        link = Some(new);
                        inbox = Inbox::new(self.framing);
                    } else {
                        let _ = (*new).set_nonblocking();
                        let _ = new.write_all(BUSY_MESSAGE.as_bytes());
                        self.events.refused += 1;
                    }
                }
                let polled = match link.as_mut() {
                    Some(l) => self.serve_requests(&mut **l, &mut inbox, &mut budget),
                    None => Polled::Idle,
                };
                if polled == Polled::Closed {
                    self.events.links_lost += 1;
                    if end_on_close {
                        return Ok(Ended::Disconnected);
                    }
                    link = link.take().and_then(|l| source.closed(l));
                    inbox = Inbox::new(self.framing);
                }
                let now = Instant::now();
                match self.pace {
                    Pace::Lockstep => {
                        if !self.free_running(link.is_some()) && polled != Polled::Busy {
                            std::thread::sleep(POLL_INTERVAL);
                        }
                        break;
                    }
                    Pace::Realtime if now >= deadline => break,
                    Pace::Realtime => {
                        if polled != Polled::Busy || budget == 0 {
                            std::thread::sleep((deadline - now).min(POLL_INTERVAL));
                        }
                    }
                }
            }
            let run_tick = match self.pace {
                Pace::Lockstep => self.free_running(link.is_some()),
                Pace::Realtime => {
                    self.lateness
                        .record(Instant::now() - deadline, period(self));
                    deadline += period(self);
                    true
                }
            };
            if run_tick && !self.tick(link.as_mut().map(|l| &mut **l as &mut dyn Link)) {
                self.events.links_lost += 1;
                if end_on_close {
                    return Ok(Ended::Disconnected);
                }
                link = link.take().and_then(|l| source.closed(l));
                inbox = Inbox::new(self.framing);
            }
        }
    }
}

/// Latches [`FaultCode::PlantFailure`] on `firmware` when its rig's integration gave up in the
/// period before (the rig holds its state from then on: carrying on would run the law on a
/// frozen rig as if nothing happened), before the firmware's tick, so that this period's sample
/// carries the fault; the first axis to latch it is recorded in `events`.
fn latch_plant_failure(
    firmware: &mut Firmware,
    rig: &SimulatedRig,
    events: &mut Events,
    axis: usize,
) {
    let failed = rig.plant().integration_failure().is_some();
    if failed && !firmware.board.has_fault() {
        firmware.board.latch_fault(FaultCode::PlantFailure);
        events.plant_failure.get_or_insert((axis, events.ticks));
    }
}

/// Whether a rig is still coming to rest: moving, chambers not vented, or a fitted lock not
/// yet holding.
fn rig_moving(rig: &SimulatedRig) -> bool {
    let plant = rig.plant();
    let state = plant.state();
    state.velocity_mps != 0.0
        || state.chamber1_pa > 1.0
        || state.chamber2_pa > 1.0
        || (plant.parameters().lock.is_some() && !state.lock_engaged)
}

/// [`Emulator::reset_rig`] for one axis's firmware and rig.
fn reset_rig_of(
    firmware: &mut Firmware,
    rig: &mut SimulatedRig,
    initial_position_m: Option<f64>,
) -> Result<(), ResetError> {
    let board = &mut firmware.board;
    if board.is_running() {
        return Err(ResetError::Running);
    }
    let stroke = rig.plant().parameters().rig.stroke_m;
    if let Some(x) = initial_position_m
        && !(x.is_finite() && (0.0..=stroke).contains(&x))
    {
        return Err(ResetError::Position(x, stroke));
    }
    rig.reset(initial_position_m);
    board.sync_period();
    let fault = board.supervisor.fault();
    board.supervisor = Supervisor::new(board.supervisor.config);
    board.supervisor.latch(fault);
    board.set_lock(false);
    Ok(())
}
