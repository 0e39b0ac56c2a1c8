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
//!   request runs one tick and returns its sample; with asynchronous streaming the loop runs
//!   free while started (or in the safe state after a fault), sending each due sample. Idle,
//!   the rig does not advance.
//!
//! Between ticks the board reads whatever bytes have arrived and answers every complete frame.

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

/// Why serving a link ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// The peer closed the link.
    Disconnected,
    /// The stop flag was raised (SIGINT, SIGTERM).
    Stopped,
}

/// The emulated board.
#[derive(Debug)]
pub struct Emulator {
    /// The firmware.
    pub firmware: Firmware,
    /// The simulated rig under it.
    pub rig: SimulatedRig,
    /// The rig as built, restored on a reset (`rset`).
    initial_rig: SimulatedRig,
    framing: Framing,
    pace: Pace,
    lateness: Lateness,
}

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
            initial_rig: rig.clone(),
            rig,
            framing,
            pace,
            lateness: Lateness::default(),
        }
    }

    /// The lateness measured so far.
    pub fn lateness(&self) -> &Lateness {
        &self.lateness
    }

    fn send<L: Link + ?Sized>(&self, link: &mut L, frame: &Frame) -> io::Result<()> {
        let mut bytes = [0u8; MAX_FRAME_LEN];
        let n = frame
            .encode(self.framing, &mut bytes)
            .map_err(|e| io::Error::other(format!("{e:?}")))?;
        link.write_all(&bytes[..n])
    }

    fn tick<L: Link + ?Sized>(&mut self, link: &mut L) -> io::Result<()> {
        let frame = self.firmware.tick(&mut self.rig);
        self.rig.advance();
        if let Some(frame) = frame {
            self.send(link, &frame)?;
        }
        Ok(())
    }

    /// Answers one request; in lockstep with synchronous streaming a running `smpl` first
    /// runs its tick.
    fn answer<L: Link + ?Sized>(&mut self, link: &mut L, request: &Frame) -> io::Result<()> {
        let sync = self.firmware.stream_mode().0 == StreamMode::Synchronous;
        if self.pace == Pace::Lockstep
            && sync
            && &request.rpc == b"smpl"
            && request.method == Method::Get
            && self.firmware.board.is_running()
        {
            self.tick(link)?;
        }
        if &request.rpc == b"stat" {
            self.firmware.timing = self.lateness.report();
        }
        if let Some(reply) = self.firmware.handle(request) {
            self.send(link, &reply)?;
        }
        if self.firmware.take_reset_request() {
            // The emulator's homing step: the rig as built, at rest at its initial position.
            self.rig = self.initial_rig.clone();
        }
        Ok(())
    }

    /// Answers every complete frame that has arrived, without waiting. `Ok(None)`: the peer
    /// closed the link; `Ok(Some(n))`: `n` bytes were read.
    fn poll<L: Link + ?Sized>(
        &mut self,
        link: &mut L,
        parser: &mut Parser,
    ) -> io::Result<Option<usize>> {
        link.set_nonblocking()?;
        let mut buf = [0u8; 512];
        let mut total = 0;
        loop {
            match link.read(&mut buf) {
                Ok(0) => return Ok(None),
                Ok(n) => {
                    total += n;
                    for &byte in &buf[..n] {
                        if let Some(frame) = parser.push(byte) {
                            self.answer(link, &frame)?;
                        }
                    }
                }
                Err(e) if is_timeout(&e) || e.kind() == io::ErrorKind::Interrupted => {
                    return Ok(Some(total));
                }
                // A pseudo-terminal whose other end closed reads as EIO.
                Err(e) if e.raw_os_error() == Some(5) => return Ok(None),
                Err(e) => return Err(e),
            }
        }
    }

    /// Serves one link until the peer closes it or `stop` is raised.
    pub fn serve<L: Link + ?Sized>(
        &mut self,
        link: &mut L,
        stop: &AtomicBool,
    ) -> io::Result<Ended> {
        let mut parser = Parser::new(self.framing);
        match self.pace {
            Pace::Realtime => {
                let period = Duration::from_secs_f64(self.firmware.board.period_s);
                let mut deadline = Instant::now() + period;
                loop {
                    if stop.load(Ordering::Relaxed) {
                        return Ok(Ended::Stopped);
                    }
                    loop {
                        let Some(read) = self.poll(link, &mut parser)? else {
                            return Ok(Ended::Disconnected);
                        };
                        let now = Instant::now();
                        if now >= deadline {
                            break;
                        }
                        if read == 0 {
                            std::thread::sleep((deadline - now).min(POLL_INTERVAL));
                        }
                    }
                    self.lateness.record(Instant::now() - deadline, period);
                    self.tick(link)?;
                    deadline += Duration::from_secs_f64(self.firmware.board.period_s);
                }
            }
            Pace::Lockstep => loop {
                if stop.load(Ordering::Relaxed) {
                    return Ok(Ended::Stopped);
                }
                // Free-running while started, and in the safe state after a fault (the rig keeps
                // moving until the lock and friction stop it).
                let free_running = self.firmware.stream_mode().0 == StreamMode::Asynchronous
                    && (self.firmware.board.is_running() || self.firmware.board.has_fault());
                let Some(read) = self.poll(link, &mut parser)? else {
                    return Ok(Ended::Disconnected);
                };
                if free_running {
                    self.tick(link)?;
                } else if read == 0 {
                    std::thread::sleep(POLL_INTERVAL);
                }
            },
        }
    }
}
