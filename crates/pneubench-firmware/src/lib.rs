//! # pneubench-firmware
//!
//! The servo board's firmware, `#![no_std]`, no heap, no `unsafe`: the board loop of the core
//! ([`BoardLoop`]) with its trajectory buffer and open-loop programs, and a dispatcher that
//! answers decoded [`Request`]s of `pneubench-protocol` with [`Reply`]s.
//!
//! Entry points, for any environment (the emulator of `pneubench-board`, a microcontroller):
//!
//! - [`Firmware::new`]: around a board loop;
//! - [`Firmware::feed`]: one received byte in (through the link's [`Parser`]), the reply frame
//!   to send out when it completed a request; [`Firmware::handle`] is the same for a whole
//!   frame (`None` when the frame is for another board), [`Firmware::dispatch`] for a decoded
//!   request;
//! - [`Firmware::tick`]: one control period; returns the ASYNC sample frame to send, if due;
//! - [`Firmware::take_reset_request`]: whether the host asked for a reset (`rset`) since the
//!   last call. The environment then puts the rig back to its initial state before the next
//!   tick: the emulator restores its simulated rig; a real board runs its homing step (drives
//!   the piston to a stop at low pressure, waits for it to rest, and zeroes the encoder there).
//!
//! Replies carry the board's MAC and byte 8 = 0x80 | the handler's namespace index; requests to
//! another MAC are ignored, broadcast is answered. A board has one axis (0) unless
//! [`Firmware::set_axis`] made this firmware axis `k` of `n` on a board of several axes (the
//! emulator of `pneubench-board` runs one `Firmware` per axis in one tick and routes each
//! request by its axis index): it then answers the requests for its own axis, reports `n` axes
//! in `info`, and streams its samples under its index.

#![no_std]
#![forbid(unsafe_code)]

use pneubench_core::board::{BoardLoop, Devices, Sample, status};
use pneubench_core::control::{LawModel, SlidingModeLaw};
use pneubench_core::program::OpenLoopProgram;
use pneubench_core::supervisor::FaultCode;
use pneubench_core::trajectory::{Trajectory, TrajectoryPoint};
use pneubench_protocol::namespace::{NAMESPACES, lookup};
use pneubench_protocol::reply::{MAX_NAME_LEN, MAX_TYPES_LEN};
use pneubench_protocol::units::round_i32;
use pneubench_protocol::wire::{Bytes, MAX_POINTS, WireEstimates};
use pneubench_protocol::{
    AxisState, BROADCAST, BoardInfo, BoardStatus, Frame, Parser, Reply, Request, WireError,
    WireModel, WireSample, WireTrajectory,
};

pub use pneubench_protocol::StreamMode;

/// Axes on a board of one axis (see [`Firmware::set_axis`]).
pub const AXES: u8 = 1;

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
    default_model: LawModel,
    trajectory: WireTrajectory,
    points: [TrajectoryPoint; MAX_POINTS],
    loaded_points: u16,
    stream: StreamMode,
    decimation: u16,
    last: Sample,
    samples_sent: u32,
    program: Option<OpenLoopProgram>,
    fault_tick: Option<u32>,
    reset_requested: bool,
    axis: u8,
    axes: u8,
}

impl Firmware {
    /// Firmware around a loop, with the encoder resolution it reports. The loop's law model is
    /// the default model (`dmdl`).
    pub fn new(mac: [u8; 6], board: BoardLoop, pm_per_count: i32) -> Self {
        Self {
            mac,
            default_model: board.law.model,
            board,
            pm_per_count,
            timing: TimingReport::default(),
            trajectory: WireTrajectory::Step {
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
            fault_tick: None,
            reset_requested: false,
            axis: 0,
            axes: AXES,
        }
    }

    /// Makes this firmware axis `axis` (0-based) of a board of `axes` axes: it answers the
    /// requests for that axis index (any other: [`WireError::NoSuchAxis`]), `info` reports
    /// `axes`, and its ASYNC samples carry `axis`. Default: axis 0 of 1.
    pub fn set_axis(&mut self, axis: u8, axes: u8) {
        self.axis = axis;
        self.axes = axes.max(axis + 1);
    }

    /// This firmware's axis index and the board's axis count ([`Firmware::set_axis`]).
    pub fn axis(&self) -> (u8, u8) {
        (self.axis, self.axes)
    }

    /// The error reply frame `handle` would send for `request` refused with `error` (under
    /// the request's namespace index), for an environment that refuses a request for the
    /// whole board (a `rate` while another axis runs).
    pub fn error_frame(&self, request: &Frame, error: WireError) -> Option<Frame> {
        let namespace = lookup(&request.rpc, request.method).map_or(0, |(ns, _)| ns);
        let mut frame = Reply::Error(error).encode(self.mac).ok()?;
        frame.id = namespace;
        Some(frame)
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
        self.trajectory.to_core(&self.points)
    }

    /// The running open-loop program, if any.
    pub fn program(&self) -> Option<&OpenLoopProgram> {
        self.program.as_ref()
    }

    /// The law's default model (what the board was built with).
    pub fn default_model(&self) -> LawModel {
        self.default_model
    }

    /// Whether a reset (`rset`) is pending, without taking it.
    pub fn reset_requested(&self) -> bool {
        self.reset_requested
    }

    /// Takes the pending reset request: `true` once per `rset`. The environment then puts the
    /// rig back to its initial state (emulator: its rig as built; real board: homing).
    pub fn take_reset_request(&mut self) -> bool {
        core::mem::take(&mut self.reset_requested)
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
        let trajectory = self.trajectory.to_core(&self.points);
        self.last = self.board.tick(&trajectory, devices);
        if self.last.fault != FaultCode::None && self.fault_tick.is_none() {
            self.fault_tick = Some(self.last.tick.min(u64::from(u32::MAX)) as u32);
        }
        let due = self.last.tick % u64::from(self.decimation.max(1)) == 0;
        // While running, and in the safe state after a fault (so that the fault is streamed).
        let streaming = self.last.status & (status::RUNNING | status::FAULT) != 0;
        if self.stream == StreamMode::Asynchronous && due && streaming {
            let frame = WireSample::from_sample(self.axis, &self.last)
                .async_frame(self.mac)
                .ok()?;
            self.samples_sent = self.samples_sent.wrapping_add(1);
            return Some(frame);
        }
        None
    }

    /// Feeds one received byte to the link's parser; when it completes a request frame for
    /// this board, returns the reply frame to send.
    pub fn feed(&mut self, parser: &mut Parser, byte: u8) -> Option<Frame> {
        let frame = parser.push(byte)?;
        self.handle(&frame)
    }

    /// Answers a request frame; `None` when it is not for this board. Every request addressed
    /// to the board feeds the supervisor's watchdog.
    pub fn handle(&mut self, request: &Frame) -> Option<Frame> {
        if request.mac != self.mac && request.mac != BROADCAST {
            return None;
        }
        self.board.supervisor.heartbeat();
        let namespace = lookup(&request.rpc, request.method).map_or(0, |(ns, _)| ns);
        let reply = Request::decode(request)
            .and_then(|r| self.dispatch(&r))
            .unwrap_or_else(Reply::Error);
        let mut frame = reply
            .encode(self.mac)
            .or_else(|_| Reply::Error(WireError::BadArguments).encode(self.mac))
            .ok()?;
        if let Reply::Error(_) = reply {
            frame.id = namespace;
        }
        Some(frame)
    }

    /// Answers a decoded request.
    pub fn dispatch(&mut self, request: &Request) -> Result<Reply, WireError> {
        if let Some(axis) = request.axis() {
            let every =
                axis == pneubench_protocol::EVERY_AXIS && matches!(request, Request::Start { .. });
            if axis != self.axis && !every {
                return Err(WireError::NoSuchAxis);
            }
        }
        match *request {
            Request::Ping => Ok(Reply::Pong),
            Request::NamespaceCount => Ok(Reply::NamespaceCount {
                count: NAMESPACES.len() as u8,
            }),
            Request::NamespaceName { index } => {
                let namespace = NAMESPACES
                    .get(usize::from(index))
                    .ok_or(WireError::NoSuchNamespace)?;
                Ok(Reply::NamespaceName {
                    name: Bytes::<MAX_NAME_LEN>::new(namespace.name.as_bytes())
                        .ok_or(WireError::NoSuchNamespace)?,
                    count: NAMESPACES.len() as u8,
                })
            }
            Request::RpcName { namespace, index } | Request::RpcArgs { namespace, index } => {
                Self::introspect(request, namespace, index)
            }
            _ => self.bench(request),
        }
    }

    fn introspect(request: &Request, namespace: u8, index: u8) -> Result<Reply, WireError> {
        let ns = NAMESPACES
            .get(usize::from(namespace))
            .ok_or(WireError::RpcNamespace)?;
        let info = ns.rpcs.get(usize::from(index)).ok_or(WireError::RpcIndex)?;
        Ok(match request {
            Request::RpcName { .. } => Reply::RpcName {
                namespace,
                index,
                count: ns.rpcs.len() as u8,
                name: info.name,
            },
            _ => Reply::RpcArgs {
                namespace,
                index,
                down: info.down,
                down_types: Bytes::<MAX_TYPES_LEN>::new(info.down_types)
                    .ok_or(WireError::RpcIndex)?,
                up: info.up,
                up_types: Bytes::<MAX_TYPES_LEN>::new(info.up_types).ok_or(WireError::RpcIndex)?,
            },
        })
    }

    fn idle(&self) -> Result<(), WireError> {
        if self.board.is_running() {
            Err(WireError::Busy)
        } else {
            Ok(())
        }
    }

    fn no_fault(&self) -> Result<(), WireError> {
        if self.board.has_fault() {
            Err(WireError::FaultLatched)
        } else {
            Ok(())
        }
    }

    /// A law the board may run: the core's own validation, as the config's.
    fn checked(law: SlidingModeLaw) -> Result<SlidingModeLaw, WireError> {
        law.validate()
            .map(|()| law)
            .map_err(|_| WireError::BadValue)
    }

    /// The `pnb.bench` requests (axis already checked).
    fn bench(&mut self, request: &Request) -> Result<Reply, WireError> {
        let echo = |axis: u8| -> Reply {
            // Every setter echoes its request's values.
            echo_of(request, axis)
        };
        match *request {
            Request::Info { axis } => Ok(Reply::Info(BoardInfo {
                axis,
                axes: self.axes,
                rate_mhz: round_i32(1e3 / self.board.period_s),
                pm_per_count: self.pm_per_count,
                max_pressure_pa: round_i32(self.board.chain.max_pressure_pa()),
                buffer_points: MAX_POINTS as u16,
            })),
            Request::SetRate { rate_mhz } => {
                self.idle()?;
                if rate_mhz <= 0 {
                    return Err(WireError::BadValue);
                }
                self.board.period_s = 1e3 / f64::from(rate_mhz);
                Ok(Reply::Rate { rate_mhz })
            }
            Request::SetStream { mode, decimation } => {
                if decimation == 0 {
                    return Err(WireError::BadValue);
                }
                (self.stream, self.decimation) = (mode, decimation);
                Ok(Reply::Stream { mode, decimation })
            }
            Request::SetScheme { axis, scheme } => {
                self.idle()?;
                self.board.law.scheme = scheme;
                // Each scheme starts from its linear defaults
                // (pneubench_core::linear::LinearGains::default_for); `lgan` sets others.
                self.board.linear = pneubench_core::linear::LinearController::new(
                    pneubench_core::linear::LinearGains::default_for(scheme),
                    self.board.period_s,
                );
                Ok(echo(axis))
            }
            Request::SetGains { axis, gains } => {
                self.idle()?;
                let law = Self::checked(SlidingModeLaw {
                    gains: gains.to_gains(),
                    ..self.board.law
                })?;
                self.board.law = law;
                Ok(echo(axis))
            }
            Request::SetModel { axis, model } => {
                self.idle()?;
                let law = Self::checked(SlidingModeLaw {
                    model: model.to_model(),
                    ..self.board.law
                })?;
                self.board.law = law;
                Ok(echo(axis))
            }
            Request::DefaultModel { axis } => Ok(Reply::DefaultModel {
                axis,
                model: WireModel::from_model(&self.default_model),
            }),
            Request::SetEstimator { axis, estimator } => {
                self.idle()?;
                let period_s = self.board.period_s;
                self.board.estimator = estimator
                    .to_estimator(period_s)
                    .ok_or(WireError::BadValue)?;
                Ok(echo(axis))
            }
            Request::SetPredictor { axis, predictor } => {
                self.idle()?;
                let period_s = self.board.period_s;
                let mut p = predictor
                    .to_predictor(period_s)
                    .ok_or(WireError::BadValue)?;
                // A fresh predictor has the default move profile (`mvpf`, `mvld`); the
                // friction and dead-time estimates go back to theirs too (`estm`).
                WireEstimates::default()
                    .apply(&mut p, &mut self.board.dead_time, period_s)
                    .ok_or(WireError::BadValue)?;
                self.board.predictor = p;
                Ok(echo(axis))
            }
            Request::SetPreview { axis, preview_us } => {
                self.idle()?;
                if !(0..=pneubench_protocol::wire::MAX_PREVIEW_US).contains(&preview_us) {
                    return Err(WireError::BadValue);
                }
                self.board.predictor.preview_s = f64::from(preview_us) / 1e6;
                Ok(echo(axis))
            }
            Request::SetLinearGains { axis, gains } => {
                self.idle()?;
                let gains = gains.to_gains().ok_or(WireError::BadValue)?;
                self.board.linear =
                    pneubench_core::linear::LinearController::new(gains, self.board.period_s);
                Ok(echo(axis))
            }
            Request::SetMoveProfile { axis, profile } => {
                self.idle()?;
                profile
                    .apply(&mut self.board.predictor)
                    .ok_or(WireError::BadValue)?;
                Ok(echo(axis))
            }
            Request::SetLanding { axis, landing } => {
                self.idle()?;
                landing
                    .apply(&mut self.board.predictor)
                    .ok_or(WireError::BadValue)?;
                Ok(echo(axis))
            }
            Request::SetEstimates { axis, estimates } => {
                self.idle()?;
                let period_s = self.board.period_s;
                let board = &mut self.board;
                estimates
                    .apply(&mut board.predictor, &mut board.dead_time, period_s)
                    .ok_or(WireError::BadValue)?;
                Ok(echo(axis))
            }
            Request::SetBias {
                axis,
                bias_pa,
                min_pa,
            } => {
                self.idle()?;
                self.board.bias = match (bias_pa, min_pa) {
                    (0, 0) => None,
                    _ => {
                        let bias = pneubench_core::bias::BiasPressure {
                            bias_pa: f64::from(bias_pa),
                            min_pa: f64::from(min_pa),
                        };
                        if !bias.is_valid(self.board.chain.max_pressure_pa()) {
                            return Err(WireError::BadValue);
                        }
                        Some(bias)
                    }
                };
                Ok(echo(axis))
            }
            Request::SetPressureLoop {
                axis,
                gain_milli,
                integral_milli_per_s,
            } => {
                self.idle()?;
                self.board.pressure_loop = match (gain_milli, integral_milli_per_s) {
                    (0, 0) => None,
                    _ => {
                        let l = pneubench_core::pressure_loop::PressureLoop::new(
                            pneubench_protocol::units::from_milli(gain_milli),
                            pneubench_protocol::units::from_milli(integral_milli_per_s),
                        );
                        if !l.is_valid() {
                            return Err(WireError::BadValue);
                        }
                        Some(l)
                    }
                };
                Ok(echo(axis))
            }
            Request::LoadPoints {
                axis,
                first,
                points,
            } => {
                self.idle()?;
                let (first, chunk) = (usize::from(first), points.as_slice());
                if first + chunk.len() > MAX_POINTS || first > usize::from(self.loaded_points) {
                    return Err(WireError::Buffer);
                }
                for (slot, p) in self.points[first..].iter_mut().zip(chunk) {
                    *slot = p.to_point();
                }
                self.loaded_points = (first + chunk.len()) as u16;
                Ok(Reply::PointsLoaded {
                    axis,
                    loaded: self.loaded_points,
                })
            }
            Request::SetTrajectory { axis, trajectory } => {
                self.idle()?;
                if let WireTrajectory::Points { count } = trajectory {
                    if count == 0 || count > self.loaded_points {
                        return Err(WireError::Buffer);
                    }
                }
                self.trajectory = trajectory;
                Ok(echo(axis))
            }
            _ => self.run_control(request),
        }
    }

    /// Start, stop, abort, lock, status, faults, programs and reset.
    fn run_control(&mut self, request: &Request) -> Result<Reply, WireError> {
        match *request {
            Request::Start { axis } => {
                self.no_fault()?;
                self.idle()?;
                Self::checked(self.board.law)?;
                self.board.start();
                Ok(Reply::Started { axis })
            }
            Request::Stop { axis } => {
                self.board.stop();
                self.program = None;
                Ok(Reply::Stopped { axis })
            }
            Request::Abort => {
                self.board.latch_fault(FaultCode::Aborted);
                self.program = None;
                Ok(Reply::Aborted)
            }
            Request::Sample { axis } => {
                Ok(Reply::Sample(WireSample::from_sample(axis, &self.last)))
            }
            Request::SetLock { axis, engaged } => {
                self.board.set_lock(engaged);
                Ok(Reply::Lock { axis, engaged })
            }
            Request::Status { axis } => Ok(Reply::Status(self.status(axis))),
            Request::ClearFault { axis } => {
                self.board.clear_fault();
                self.fault_tick = None;
                Ok(Reply::FaultCleared { axis })
            }
            Request::OpenLoop { axis, program } => {
                self.idle()?;
                self.no_fault()?;
                if program.from_pa < 0
                    || program.to_pa < 0
                    || program.change_us < 0
                    || program.duration_us <= 0
                {
                    return Err(WireError::BadValue);
                }
                let core_program = program.to_program();
                self.board.start_open_loop(core_program.pressures_at(0.0));
                self.program = Some(core_program);
                Ok(Reply::OpenLoop { axis, program })
            }
            Request::Reset { axis } => {
                self.no_fault()?;
                self.board.reset();
                self.program = None;
                self.last = Sample::default();
                self.reset_requested = true;
                Ok(Reply::Reset { axis })
            }
            _ => Err(WireError::NoSuchRpc),
        }
    }

    fn status(&self, axis: u8) -> BoardStatus {
        let state = if self.board.has_fault() {
            AxisState::Fault
        } else if self.board.is_running() {
            AxisState::Running
        } else {
            AxisState::Idle
        };
        let t = self.timing;
        BoardStatus {
            axis,
            state,
            tick: self.board.ticks().min(u64::from(u32::MAX)) as u32,
            fault: self.board.supervisor.fault(),
            fault_tick: self.fault_tick.filter(|_| self.board.has_fault()),
            lateness_p50_us: t.lateness_p50_us,
            lateness_p99_us: t.lateness_p99_us,
            lateness_max_us: t.lateness_max_us,
            overruns: t.overruns,
            samples_sent: self.samples_sent,
        }
    }
}

/// The echo reply of a setter.
fn echo_of(request: &Request, axis: u8) -> Reply {
    match *request {
        Request::SetScheme { scheme, .. } => Reply::Scheme { axis, scheme },
        Request::SetGains { gains, .. } => Reply::Gains { axis, gains },
        Request::SetModel { model, .. } => Reply::Model { axis, model },
        Request::SetEstimator { estimator, .. } => Reply::Estimator { axis, estimator },
        Request::SetPredictor { predictor, .. } => Reply::Predictor { axis, predictor },
        Request::SetLinearGains { gains, .. } => Reply::LinearGains { axis, gains },
        Request::SetPreview { preview_us, .. } => Reply::Preview { axis, preview_us },
        Request::SetMoveProfile { profile, .. } => Reply::MoveProfile { axis, profile },
        Request::SetLanding { landing, .. } => Reply::Landing { axis, landing },
        Request::SetEstimates { estimates, .. } => Reply::Estimates { axis, estimates },
        Request::SetBias {
            bias_pa, min_pa, ..
        } => Reply::Bias {
            axis,
            bias_pa,
            min_pa,
        },
        Request::SetPressureLoop {
            gain_milli,
            integral_milli_per_s,
            ..
        } => Reply::PressureLoop {
            axis,
            gain_milli,
            integral_milli_per_s,
        },
        Request::SetTrajectory { trajectory, .. } => Reply::Trajectory { axis, trajectory },
        _ => Reply::Error(WireError::NoSuchRpc),
    }
}

#[cfg(test)]
mod tests;
