//! The servo board's firmware: the board loop, the trajectory buffer and the Bowler RPC server.
//!
//! Namespaces, in index order (as the reference C stack registers them):
//!
//! 0. `bcs.core.*;0.3;;`: `_png` (ping), `_nms` (namespace count and names);
//! 1. `bcs.rpc.*;0.3;;`: `_rpc` (RPC names), `args` (RPC argument types);
//! 2. `pnb.bench.*;0.1;;`: the test system's own RPCs, documented in `docs/PROTOCOL.md`.
//!
//! Replies carry the board's MAC and byte 8 = 0x80 | the handler's namespace index; requests to
//! another MAC are ignored, broadcast is answered. Errors are `_err` STATUS replies with
//! (zone, section): the core codes of the reference stack (zone 0), and zone 0x50 for this
//! namespace ([`app_error`]).
//!
//! Reals cross the wire as I32 in fixed units named in the table: micro-SI (value x 1e6) for
//! gains and the law's model, micrometres, microseconds, micro-hertz, pascals, millinewtons,
//! microvolts.

use crate::board::{BoardLoop, Devices, Sample, status};
use crate::bowler::{BROADCAST, Frame, FrameError, Method, types};
use crate::control::Scheme;
use crate::estimator::VelocityEstimator;
use crate::trajectory::{Trajectory, TrajectoryPoint};

/// Points the trajectory buffer holds.
pub const MAX_POINTS: usize = 256;
/// Points in one `tpts` frame: (251 - 3) / 8.
pub const POINTS_PER_FRAME: usize = 31;

/// How samples reach the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamMode {
    /// Not at all.
    Off,
    /// When the host asks (`smpl` GET), each period.
    Synchronous,
    /// By the board on its own, ASYNC `smpl` frames every `decimation` ticks.
    Asynchronous,
}

/// Error sections of zone 0x50 (this namespace).
pub mod app_error {
    /// The zone of this namespace's errors.
    pub const ZONE: u8 = 0x50;
    /// Arguments of the wrong length.
    pub const BAD_ARGUMENTS: u8 = 1;
    /// A value out of range.
    pub const BAD_VALUE: u8 = 2;
    /// Not while the loop runs.
    pub const BUSY: u8 = 3;
    /// A fault is latched; clear it first.
    pub const FAULT_LATCHED: u8 = 4;
    /// Trajectory buffer index out of range.
    pub const BUFFER: u8 = 5;
}

/// Loop timing as the pacing layer measures it (reported by `stat`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TimingReport {
    /// Median wake-up lateness, us.
    pub lateness_p50_us: u32,
    /// 99th percentile lateness, us.
    pub lateness_p99_us: u32,
    /// Worst lateness, us.
    pub lateness_max_us: u32,
    /// Periods that started after the next one was due.
    pub overruns: u32,
}

/// One RPC: name, request method and argument types, reply method and types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RpcInfo {
    /// Name.
    pub name: [u8; 4],
    /// Request method.
    pub down: Method,
    /// Request argument types.
    pub down_types: &'static [u8],
    /// Reply method.
    pub up: Method,
    /// Reply argument types.
    pub up_types: &'static [u8],
}

/// A namespace: its name string and RPCs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Namespace {
    /// `name.*;version;;`.
    pub name: &'static str,
    /// RPCs.
    pub rpcs: &'static [RpcInfo],
}

use types::{ASCII, I08, I16, I32, STR};

const fn rpc(
    name: &[u8; 4],
    down: Method,
    down_types: &'static [u8],
    up: Method,
    up_types: &'static [u8],
) -> RpcInfo {
    RpcInfo {
        name: *name,
        down,
        down_types,
        up,
        up_types,
    }
}

const SAMPLE_TYPES: &[u8] = &[
    I32, I32, I32, I32, I32, I32, I32, I32, I32, I32, I32, I08, I08,
];

/// The board's namespaces.
pub const NAMESPACES: [Namespace; 3] = [
    Namespace {
        name: "bcs.core.*;0.3;;",
        rpcs: &[
            rpc(b"_png", Method::Get, &[], Method::Post, &[]),
            rpc(b"_nms", Method::Get, &[I08], Method::Post, &[ASCII, I08]),
        ],
    },
    Namespace {
        name: "bcs.rpc.*;0.3;;",
        rpcs: &[
            rpc(
                b"_rpc",
                Method::Get,
                &[I08, I08],
                Method::Post,
                &[I08, I08, I08, ASCII],
            ),
            rpc(
                b"args",
                Method::Get,
                &[I08, I08],
                Method::Post,
                &[I08, I08, I08, STR, I08, STR],
            ),
        ],
    },
    Namespace {
        name: "pnb.bench.*;0.1;;",
        rpcs: &[
            rpc(
                b"info",
                Method::Get,
                &[],
                Method::Post,
                &[I32, I32, I32, I16],
            ),
            rpc(b"rate", Method::Post, &[I32], Method::Post, &[I32]),
            rpc(
                b"strm",
                Method::Post,
                &[I08, I16],
                Method::Post,
                &[I08, I16],
            ),
            rpc(b"schm", Method::Post, &[I08], Method::Post, &[I08]),
            rpc(
                b"gain",
                Method::Post,
                &[I32, I32, I32, I32, I32],
                Method::Post,
                &[I32, I32, I32, I32, I32],
            ),
            rpc(
                b"modl",
                Method::Post,
                &[I32, I32, I32],
                Method::Post,
                &[I32, I32, I32],
            ),
            rpc(
                b"vest",
                Method::Post,
                &[I08, I32],
                Method::Post,
                &[I08, I32],
            ),
            rpc(
                b"traj",
                Method::Post,
                &[I08, I32, I32, I32],
                Method::Post,
                &[I08, I32, I32, I32],
            ),
            rpc(
                b"tpts",
                Method::Post,
                &[I16, I08, STR],
                Method::Post,
                &[I16],
            ),
            rpc(b"strt", Method::Post, &[], Method::Post, &[]),
            rpc(b"stop", Method::Post, &[], Method::Post, &[]),
            rpc(b"abrt", Method::Critical, &[], Method::Post, &[]),
            rpc(b"smpl", Method::Get, &[], Method::Post, SAMPLE_TYPES),
            rpc(b"lock", Method::Post, &[I08], Method::Post, &[I08]),
            rpc(
                b"stat",
                Method::Get,
                &[],
                Method::Post,
                &[I08, I32, I32, I32, I32, I32, I32, I32],
            ),
            rpc(b"clrf", Method::Post, &[], Method::Post, &[]),
            rpc(
                b"olrn",
                Method::Post,
                &[I08, I08, I32, I32, I32, I32],
                Method::Post,
                &[I08, I08, I32, I32, I32, I32],
            ),
        ],
    },
];

/// An open-loop pressure program (`olrn`) for identification experiments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenLoopProgram {
    /// Chamber driven (1 or 2); the other is vented.
    pub chamber: u8,
    /// 1: step from `from_pa` to `to_pa` at `change_s`; 2: ramp from `from_pa` to `to_pa` over
    /// the duration; 3: pseudo-random binary sequence between `from_pa` and `to_pa`, one bit
    /// every `change_s` (PRBS-9, x^9 + x^5 + 1, from state 0x1ff).
    pub kind: u8,
    /// Pressure at the start, Pa.
    pub from_pa: f64,
    /// Pressure after the step, or at the end of the ramp, Pa.
    pub to_pa: f64,
    /// Step time, s.
    pub change_s: f64,
    /// Length of the program, s.
    pub duration_s: f64,
}

impl OpenLoopProgram {
    /// The chamber pressures at `t_s`.
    pub fn pressures_at(&self, t_s: f64) -> [f64; 2] {
        let p = match self.kind {
            3 => {
                let bits = if self.change_s > 0.0 {
                    libm::floor(t_s / self.change_s) as u32
                } else {
                    0
                };
                if prbs9_bit(bits) {
                    self.to_pa
                } else {
                    self.from_pa
                }
            }
            1 => {
                if t_s >= self.change_s {
                    self.to_pa
                } else {
                    self.from_pa
                }
            }
            _ => {
                let fraction = if self.duration_s > 0.0 {
                    (t_s / self.duration_s).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                self.from_pa + (self.to_pa - self.from_pa) * fraction
            }
        };
        if self.chamber == 1 {
            [p, 0.0]
        } else {
            [0.0, p]
        }
    }
}

/// Bit `n` of the PRBS-9 sequence (x^9 + x^5 + 1) from state 0x1ff; period 511.
pub fn prbs9_bit(n: u32) -> bool {
    let mut state: u16 = 0x1ff;
    for _ in 0..n % 511 {
        let feedback = ((state >> 8) ^ (state >> 4)) & 1;
        state = ((state << 1) | feedback) & 0x1ff;
    }
    state & 0x100 != 0
}

/// The trajectory as loaded (the points live in the firmware's buffer).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrajectorySpec {
    /// Step: initial and target position, um; step time, us.
    Step {
        /// Position before the step, um.
        initial_um: i32,
        /// Target, um.
        target_um: i32,
        /// Step time, us.
        start_us: i32,
    },
    /// Sine: amplitude, um; frequency, uHz; offset, um.
    Sine {
        /// Amplitude, um.
        amplitude_um: i32,
        /// Frequency, uHz.
        frequency_uhz: i32,
        /// Offset, um.
        offset_um: i32,
    },
    /// The first `count` points of the buffer.
    Points {
        /// Points used.
        count: u16,
    },
}

/// A value in micro-units to SI.
pub fn from_micro(value: i32) -> f64 {
    f64::from(value) * 1e-6
}

/// An SI value to micro-units (rounded, saturating).
pub fn to_micro(value: f64) -> i32 {
    round_i32(value * 1e6)
}

/// Rounds to the nearest i32, saturating; NaN gives 0.
pub fn round_i32(value: f64) -> i32 {
    if value.is_nan() {
        0
    } else {
        libm::round(value).clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
    }
}

/// The core's view of a loaded trajectory.
pub fn trajectory_of<'a>(spec: &TrajectorySpec, points: &'a [TrajectoryPoint]) -> Trajectory<'a> {
    match *spec {
        TrajectorySpec::Step {
            initial_um,
            target_um,
            start_us,
        } => Trajectory::Step {
            initial_m: from_micro(initial_um),
            target_m: from_micro(target_um),
            start_s: from_micro(start_us),
        },
        TrajectorySpec::Sine {
            amplitude_um,
            frequency_uhz,
            offset_um,
        } => Trajectory::Sine {
            amplitude_m: from_micro(amplitude_um),
            frequency_hz: from_micro(frequency_uhz),
            offset_m: from_micro(offset_um),
        },
        TrajectorySpec::Points { count } => {
            Trajectory::Points(&points[..usize::from(count).min(points.len())])
        }
    }
}

/// Writes a sample as `smpl` arguments (46 bytes).
pub fn write_sample(frame: &mut Frame, sample: &Sample) -> Result<(), FrameError> {
    let mut w = frame.writer();
    w.i32(sample.tick as i32)?
        .i32(round_i32(sample.t_s * 1e6))?
        .i32(
            sample
                .encoder_counts
                .clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
        )?
        .i32(round_i32(sample.pressures_pa[0]))?
        .i32(round_i32(sample.pressures_pa[1]))?
        .i32(round_i32(sample.load_cell_n * 1e3))?
        .i32(round_i32(sample.valve_volts[0] * 1e6))?
        .i32(round_i32(sample.valve_volts[1] * 1e6))?
        .i32(to_micro(sample.law.sliding_variable))?
        .i32(to_micro(sample.law.force_n))?
        .i32(to_micro(sample.velocity_mps))?
        .u8(sample.status)?
        .u8(sample.fault as u8)?;
    Ok(())
}

/// A sample as it crosses the wire, in wire units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WireSample {
    /// Tick number (the sequence number).
    pub tick: u32,
    /// Time, us.
    pub t_us: i32,
    /// Encoder count.
    pub encoder_counts: i32,
    /// Chamber pressures, Pa.
    pub pressures_pa: [i32; 2],
    /// Load cell, mN.
    pub load_cell_mn: i32,
    /// Valve outputs, uV.
    pub valve_uv: [i32; 2],
    /// Sliding variable, um/s.
    pub s_micro: i32,
    /// Force, uN.
    pub force_micro: i32,
    /// Velocity estimate, um/s.
    pub velocity_micro: i32,
    /// Status bits.
    pub status: u8,
    /// Latched fault code ([`crate::supervisor::FaultCode`]).
    pub fault: u8,
}

impl WireSample {
    /// Reads `smpl` arguments; `None` if too short.
    pub fn read(frame: &Frame) -> Option<Self> {
        let mut r = frame.reader();
        Some(Self {
            tick: r.i32()? as u32,
            t_us: r.i32()?,
            encoder_counts: r.i32()?,
            pressures_pa: [r.i32()?, r.i32()?],
            load_cell_mn: r.i32()?,
            valve_uv: [r.i32()?, r.i32()?],
            s_micro: r.i32()?,
            force_micro: r.i32()?,
            velocity_micro: r.i32()?,
            status: r.u8()?,
            fault: r.u8()?,
        })
    }
}

/// The firmware's state.
#[derive(Debug, Clone)]
pub struct Firmware {
    /// The board's address.
    pub mac: [u8; 6],
    /// The control loop.
    pub board: BoardLoop,
    /// Encoder resolution, picometres per count (`info`).
    pub pm_per_count: i32,
    /// Loop timing, filled in by the pacing layer.
    pub timing: TimingReport,
    trajectory: TrajectorySpec,
    points: [TrajectoryPoint; MAX_POINTS],
    loaded_points: u16,
    stream: StreamMode,
    decimation: u16,
    last: Sample,
    samples_sent: u32,
    program: Option<OpenLoopProgram>,
}

fn error_reply(reply: &mut Frame, zone: u8, section: u8) {
    reply.method = Method::Status;
    reply.rpc = *b"_err";
    let _ = reply.set_args(&[zone, section]);
}

impl Firmware {
    /// Firmware around a loop, with the encoder resolution it reports.
    pub fn new(mac: [u8; 6], board: BoardLoop, pm_per_count: i32) -> Self {
        Self {
            mac,
            board,
            pm_per_count,
            timing: TimingReport::default(),
            trajectory: TrajectorySpec::Step {
                initial_um: 0,
                target_um: 0,
                start_us: 0,
            },
            points: [TrajectoryPoint {
                t_s: 0.0,
                position_m: 0.0,
            }; MAX_POINTS],
            loaded_points: 0,
            stream: StreamMode::Off,
            decimation: 1,
            last: Sample::default(),
            samples_sent: 0,
            program: None,
        }
    }

    /// How samples are streamed.
    pub fn stream_mode(&self) -> (StreamMode, u16) {
        (self.stream, self.decimation)
    }

    /// The latest tick's sample.
    pub fn last_sample(&self) -> &Sample {
        &self.last
    }

    /// The loaded trajectory.
    pub fn trajectory(&self) -> Trajectory<'_> {
        trajectory_of(&self.trajectory, &self.points)
    }

    /// One control period. Returns the ASYNC `smpl` frame to send, when streaming
    /// asynchronously and this tick is due.
    pub fn tick<D: Devices>(&mut self, devices: &mut D) -> Option<Frame> {
        if let Some(program) = self.program {
            let t_s = self.board.ticks() as f64 * self.board.period_s;
            if t_s > program.duration_s + 1e-9 || !self.board.is_running() {
                self.board.stop();
                self.program = None;
            } else {
                self.board.set_open_loop_pa(program.pressures_at(t_s));
            }
        }
        let trajectory = trajectory_of(&self.trajectory, &self.points);
        self.last = self.board.tick(&trajectory, devices);
        let due = self.last.tick % u64::from(self.decimation.max(1)) == 0;
        // While running, and in the safe state after a fault (so that the fault is streamed).
        let streaming = self.last.status & (status::RUNNING | status::FAULT) != 0;
        if self.stream == StreamMode::Asynchronous && due && streaming {
            let mut frame = Frame::new(self.mac, Method::Async, *b"smpl");
            frame.upstream = true;
            frame.id = 2;
            write_sample(&mut frame, &self.last).ok()?;
            self.samples_sent = self.samples_sent.wrapping_add(1);
            return Some(frame);
        }
        None
    }

    /// Answers a request; `None` when it is not for this board.
    pub fn handle(&mut self, request: &Frame) -> Option<Frame> {
        if request.mac != self.mac && request.mac != BROADCAST {
            return None;
        }
        self.board.supervisor.heartbeat();
        let mut reply = Frame::new(self.mac, Method::Post, request.rpc);
        reply.upstream = true;
        match request.method {
            Method::Get | Method::Post | Method::Critical => {}
            Method::Status | Method::Async | Method::Other(_) => {
                let section = if request.method == Method::Status {
                    0x00
                } else {
                    0x7f
                };
                error_reply(&mut reply, 0, section);
                return Some(reply);
            }
        }
        let found = NAMESPACES.iter().enumerate().find_map(|(ns, namespace)| {
            namespace
                .rpcs
                .iter()
                .position(|r| r.name == request.rpc && r.down == request.method)
                .map(|i| (ns, i))
        });
        let Some((ns, _)) = found else {
            error_reply(&mut reply, 0, 0x00);
            return Some(reply);
        };
        reply.id = ns as u8;
        let result = match ns {
            0 => self.core_rpc(request, &mut reply),
            1 => Self::rpc_introspection(request, &mut reply),
            _ => self.bench_rpc(request, &mut reply),
        };
        if let Err((zone, section)) = result {
            error_reply(&mut reply, zone, section);
        }
        Some(reply)
    }

    fn core_rpc(&mut self, request: &Frame, reply: &mut Frame) -> Result<(), (u8, u8)> {
        if &request.rpc == b"_png" {
            return Ok(());
        }
        // _nms
        let args = request.args();
        match args.len() {
            0 => {
                let _ = reply.writer().u8(NAMESPACES.len() as u8);
                Ok(())
            }
            1 => {
                let index = usize::from(args[0]);
                let namespace = NAMESPACES.get(index).ok_or((0, 0x05))?;
                let _ = reply
                    .writer()
                    .bytes(namespace.name.as_bytes())
                    .and_then(|w| w.u8(0))
                    .and_then(|w| w.u8(NAMESPACES.len() as u8));
                Ok(())
            }
            _ => Err((0, 0x04)),
        }
    }

    fn rpc_introspection(request: &Frame, reply: &mut Frame) -> Result<(), (u8, u8)> {
        let mut r = request.reader();
        let (ns, index) = (r.u8().ok_or((0, 0x09))?, r.u8().ok_or((0, 0x0a))?);
        let namespace = NAMESPACES.get(usize::from(ns)).ok_or((0, 0x09))?;
        let info = namespace.rpcs.get(usize::from(index)).ok_or((0, 0x0a))?;
        let mut w = reply.writer();
        let written = if &request.rpc == b"_rpc" {
            w.u8(ns)
                .and_then(|w| w.u8(index))
                .and_then(|w| w.u8(namespace.rpcs.len() as u8))
                .and_then(|w| w.bytes(&info.name))
        } else {
            w.u8(ns)
                .and_then(|w| w.u8(index))
                .and_then(|w| w.u8(info.down.to_byte()))
                .and_then(|w| w.str(info.down_types))
                .and_then(|w| w.u8(info.up.to_byte()))
                .and_then(|w| w.str(info.up_types))
        };
        written.map(|_| ()).map_err(|_| (0, 0x0a))
    }

    fn bench_rpc(&mut self, request: &Frame, reply: &mut Frame) -> Result<(), (u8, u8)> {
        use app_error::{BAD_ARGUMENTS, BAD_VALUE, BUFFER, BUSY, FAULT_LATCHED, ZONE};
        let bad_args = (ZONE, BAD_ARGUMENTS);
        let bad_value = (ZONE, BAD_VALUE);
        let mut r = request.reader();
        let idle = !self.board.is_running();
        let expect_idle = |idle: bool| if idle { Ok(()) } else { Err((ZONE, BUSY)) };
        let echo = |reply: &mut Frame| reply.set_args(request.args()).map_err(|_| bad_args);
        let positive = |v: f64| v.is_finite() && v > 0.0;
        match &request.rpc {
            b"info" => {
                let rate_mhz = round_i32(1e3 / self.board.period_s);
                let max_pa = round_i32(self.board.chain.max_pressure_pa());
                let _ = reply
                    .writer()
                    .i32(rate_mhz)
                    .and_then(|w| w.i32(self.pm_per_count))
                    .and_then(|w| w.i32(max_pa))
                    .and_then(|w| w.u16(MAX_POINTS as u16));
            }
            b"rate" => {
                expect_idle(idle)?;
                let rate_mhz = r.i32().ok_or(bad_args)?;
                if rate_mhz <= 0 {
                    return Err(bad_value);
                }
                self.board.period_s = 1e3 / f64::from(rate_mhz);
                echo(reply)?;
            }
            b"strm" => {
                let (mode, decimation) = (r.u8().ok_or(bad_args)?, r.u16().ok_or(bad_args)?);
                self.stream = match mode {
                    0 => StreamMode::Off,
                    1 => StreamMode::Synchronous,
                    2 => StreamMode::Asynchronous,
                    _ => return Err(bad_value),
                };
                if decimation == 0 {
                    return Err(bad_value);
                }
                self.decimation = decimation;
                echo(reply)?;
            }
            b"schm" => {
                expect_idle(idle)?;
                self.board.law.scheme = match r.u8().ok_or(bad_args)? {
                    1 => Scheme::Smc1,
                    2 => Scheme::Smc2,
                    3 => Scheme::Smc3,
                    _ => return Err(bad_value),
                };
                echo(reply)?;
            }
            b"gain" => {
                expect_idle(idle)?;
                let mut next = || r.i32().map(from_micro).ok_or(bad_args);
                let (lambda, k, boundary, exponent, zeta) =
                    (next()?, next()?, next()?, next()?, next()?);
                if ![lambda, k, boundary, exponent, zeta]
                    .into_iter()
                    .all(positive)
                {
                    return Err(bad_value);
                }
                let g = &mut self.board.law.gains;
                (g.lambda, g.k, g.boundary, g.exponent, g.zeta) =
                    (lambda, k, boundary, exponent, zeta);
                echo(reply)?;
            }
            b"modl" => {
                expect_idle(idle)?;
                let mut next = || r.i32().map(from_micro).ok_or(bad_args);
                let (mass, viscous, coulomb) = (next()?, next()?, next()?);
                if !positive(mass) || viscous < 0.0 || coulomb < 0.0 {
                    return Err(bad_value);
                }
                let m = &mut self.board.law.model;
                (m.mass_kg, m.viscous_friction_ns_per_m, m.coulomb_friction_n) =
                    (mass, viscous, coulomb);
                echo(reply)?;
            }
            b"vest" => {
                expect_idle(idle)?;
                let (kind, cutoff_mhz) = (r.u8().ok_or(bad_args)?, r.i32().ok_or(bad_args)?);
                self.board.estimator = match kind {
                    1 => VelocityEstimator::difference(self.board.period_s),
                    2 if cutoff_mhz > 0 => VelocityEstimator::filtered(
                        self.board.period_s,
                        f64::from(cutoff_mhz) * 1e-3,
                    ),
                    _ => return Err(bad_value),
                };
                echo(reply)?;
            }
            b"traj" => {
                expect_idle(idle)?;
                let kind = r.u8().ok_or(bad_args)?;
                let (a, b, c) = (
                    r.i32().ok_or(bad_args)?,
                    r.i32().ok_or(bad_args)?,
                    r.i32().ok_or(bad_args)?,
                );
                self.trajectory = match kind {
                    1 => TrajectorySpec::Step {
                        initial_um: a,
                        target_um: b,
                        start_us: c,
                    },
                    2 => TrajectorySpec::Sine {
                        amplitude_um: a,
                        frequency_uhz: b,
                        offset_um: c,
                    },
                    3 => {
                        let count = u16::try_from(a).map_err(|_| bad_value)?;
                        if count == 0 || count > self.loaded_points {
                            return Err((ZONE, BUFFER));
                        }
                        TrajectorySpec::Points { count }
                    }
                    _ => return Err(bad_value),
                };
                echo(reply)?;
            }
            b"tpts" => {
                expect_idle(idle)?;
                let (first, count) = (
                    usize::from(r.u16().ok_or(bad_args)?),
                    usize::from(r.u8().ok_or(bad_args)?),
                );
                if r.remaining() != 8 * count {
                    return Err(bad_args);
                }
                if first + count > MAX_POINTS || first > usize::from(self.loaded_points) {
                    return Err((ZONE, BUFFER));
                }
                for slot in &mut self.points[first..first + count] {
                    let (t_us, position_um) = (r.i32().ok_or(bad_args)?, r.i32().ok_or(bad_args)?);
                    *slot = TrajectoryPoint {
                        t_s: from_micro(t_us),
                        position_m: from_micro(position_um),
                    };
                }
                self.loaded_points = (first + count) as u16;
                let _ = reply.writer().u16(self.loaded_points);
            }
            b"strt" => {
                if self.board.has_fault() {
                    return Err((ZONE, FAULT_LATCHED));
                }
                self.board.start();
            }
            b"stop" => {
                self.board.stop();
                self.program = None;
            }
            b"abrt" => {
                self.board
                    .latch_fault(crate::supervisor::FaultCode::Aborted);
            }
            b"smpl" => write_sample(reply, &self.last).map_err(|_| bad_args)?,
            b"lock" => {
                self.board.set_lock(r.u8().ok_or(bad_args)? != 0);
                echo(reply)?;
            }
            b"stat" => {
                let state = if self.board.has_fault() {
                    2
                } else {
                    u8::from(self.board.is_running())
                };
                let t = self.timing;
                let as_i32 = |v: u32| i32::try_from(v).unwrap_or(i32::MAX);
                let _ = reply
                    .writer()
                    .u8(state)
                    .and_then(|w| w.i32(self.board.ticks() as i32))
                    .and_then(|w| w.i32(i32::from(self.board.supervisor.fault() as u8)))
                    .and_then(|w| w.i32(as_i32(t.lateness_p50_us)))
                    .and_then(|w| w.i32(as_i32(t.lateness_p99_us)))
                    .and_then(|w| w.i32(as_i32(t.lateness_max_us)))
                    .and_then(|w| w.i32(as_i32(t.overruns)))
                    .and_then(|w| w.i32(as_i32(self.samples_sent)));
            }
            b"clrf" => self.board.clear_fault(),
            b"olrn" => {
                expect_idle(idle)?;
                if self.board.has_fault() {
                    return Err((ZONE, FAULT_LATCHED));
                }
                let (chamber, kind) = (r.u8().ok_or(bad_args)?, r.u8().ok_or(bad_args)?);
                let mut next = || r.i32().ok_or(bad_args);
                let (from_pa, to_pa, change_us, duration_us) = (next()?, next()?, next()?, next()?);
                if !matches!(chamber, 1 | 2)
                    || !matches!(kind, 1..=3)
                    || from_pa < 0
                    || to_pa < 0
                    || change_us < 0
                    || duration_us <= 0
                {
                    return Err(bad_value);
                }
                let program = OpenLoopProgram {
                    chamber,
                    kind,
                    from_pa: f64::from(from_pa),
                    to_pa: f64::from(to_pa),
                    change_s: from_micro(change_us),
                    duration_s: from_micro(duration_us),
                };
                self.board.start_open_loop(program.pressures_at(0.0));
                self.program = Some(program);
                echo(reply)?;
            }
            _ => return Err((0, 0x00)),
        }
        Ok(())
    }
}
