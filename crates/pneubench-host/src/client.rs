//! The typed client: one method per request, values in SI or the core's types, the wire
//! encoding left to `pneubench-protocol`.

use crate::{HostError, rpc_name};
use pneubench_core::control::{LawModel, Scheme, SlidingModeGains};
use pneubench_core::estimator::VelocityEstimator;
use pneubench_core::program::OpenLoopProgram;
use pneubench_core::supervisor::FaultCode;
use pneubench_core::trajectory::TrajectoryPoint;
use pneubench_link::{Link, is_timeout};
use pneubench_protocol::wire::{MAX_POINTS, POINTS_PER_FRAME};
use pneubench_protocol::{
    BROADCAST, BoardInfo, BoardStatus, Frame, Framing, MAX_FRAME_LEN, Method, Parser, ParserStats,
    PointChunk, Reply, Request, StreamMode, WireEstimator, WireGains, WireModel, WirePoint,
    WireProgram, WireSample, WireTrajectory,
};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Asynchronous frames held at most before new ones are dropped (and counted): 4 s of a 1 kHz
/// stream.
pub const DEFAULT_ASYNC_CAPACITY: usize = 4096;

/// A synchronous Bowler client over a link.
pub struct Client<L: Link> {
    link: L,
    parser: Parser,
    framing: Framing,
    /// Destination address (broadcast by default).
    pub mac: [u8; 6],
    /// How long to wait for each reply.
    pub timeout: Duration,
    /// Attempts per call.
    pub attempts: u32,
    /// Asynchronous frames held at most; more are dropped and counted ([`Client::dropped_async`]).
    pub async_capacity: usize,
    asynchronous: VecDeque<Frame>,
    dropped_async: u64,
    garbage_frames: u64,
}

impl<L: Link> Client<L> {
    /// A client with a 500 ms timeout, 3 attempts and a queue of
    /// [`DEFAULT_ASYNC_CAPACITY`] asynchronous frames.
    pub fn new(link: L, framing: Framing) -> Self {
        Self {
            link,
            parser: Parser::new(framing),
            framing,
            mac: BROADCAST,
            timeout: Duration::from_millis(500),
            attempts: 3,
            async_capacity: DEFAULT_ASYNC_CAPACITY,
            asynchronous: VecDeque::new(),
            dropped_async: 0,
            garbage_frames: 0,
        }
    }

    /// Parser statistics (bad headers and checksums seen on the link).
    pub fn parser_stats(&self) -> ParserStats {
        self.parser.stats()
    }

    /// Asynchronous frames dropped because the queue was full.
    pub fn dropped_async(&self) -> u64 {
        self.dropped_async
    }

    /// Frames received that were neither an expected reply nor asynchronous.
    pub fn garbage_frames(&self) -> u64 {
        self.garbage_frames
    }

    fn send(&mut self, frame: &Frame) -> Result<(), HostError> {
        let mut bytes = [0u8; MAX_FRAME_LEN];
        let n = frame
            .encode(self.framing, &mut bytes)
            .map_err(|e| HostError::Garbled {
                rpc: rpc_name(&frame.rpc),
                why: e.to_string(),
            })?;
        self.link.write_all(&bytes[..n])?;
        Ok(())
    }

    /// Reads frames until `deadline`; returns the first one `accept` takes, queueing ASYNC ones.
    /// With `until_async`, returns as soon as an ASYNC frame is queued.
    fn receive_until(
        &mut self,
        deadline: Instant,
        until_async: bool,
        mut accept: impl FnMut(&Frame) -> bool,
    ) -> Result<Option<Frame>, HostError> {
        let mut buf = [0u8; 512];
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            self.link.set_read_timeout(deadline - now)?;
            let n = match self.link.read(&mut buf) {
                Ok(0) => return Err(std::io::Error::from(std::io::ErrorKind::UnexpectedEof).into()),
                Ok(n) => n,
                Err(e) if is_timeout(&e) || e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e.into()),
            };
            let mut found = None;
            for &byte in &buf[..n] {
                if let Some(frame) = self.parser.push(byte) {
                    if !frame.upstream {
                        self.garbage_frames += 1;
                    } else if frame.method == Method::Async {
                        if self.asynchronous.len() < self.async_capacity {
                            self.asynchronous.push_back(frame);
                        } else {
                            self.dropped_async += 1;
                        }
                    } else if found.is_none() && accept(&frame) {
                        found = Some(frame);
                    } else {
                        self.garbage_frames += 1;
                    }
                }
            }
            if found.is_some() || (until_async && !self.asynchronous.is_empty()) {
                return Ok(found);
            }
        }
    }

    /// One raw synchronous call with retries, for diagnostics and tests (the typed methods
    /// below are the interface); `_err` replies become [`HostError::Refused`].
    pub fn call(&mut self, method: Method, rpc: &[u8; 4], args: &[u8]) -> Result<Frame, HostError> {
        let mut request = Frame::new(self.mac, method, *rpc);
        request.set_args(args).map_err(|e| HostError::Garbled {
            rpc: rpc_name(rpc),
            why: e.to_string(),
        })?;
        self.exchange(&request)
    }

    fn exchange(&mut self, request: &Frame) -> Result<Frame, HostError> {
        let rpc = request.rpc;
        for _ in 0..self.attempts.max(1) {
            self.send(request)?;
            let deadline = Instant::now() + self.timeout;
            let reply =
                self.receive_until(deadline, false, |f| f.rpc == rpc || &f.rpc == b"_err")?;
            if let Some(reply) = reply {
                if &reply.rpc == b"_err" {
                    let (zone, section) = (
                        reply.args().first().copied().unwrap_or(0),
                        reply.args().get(1).copied().unwrap_or(0),
                    );
                    return Err(HostError::Refused {
                        rpc: rpc_name(&rpc),
                        zone,
                        section,
                        error: pneubench_protocol::WireError::from_code(zone, section),
                    });
                }
                return Ok(reply);
            }
        }
        Err(HostError::NoReply {
            rpc: rpc_name(&rpc),
            attempts: self.attempts.max(1),
            timeout_ms: self.timeout.as_millis(),
        })
    }

    /// One typed request and its reply (retried; a refusal is [`HostError::Refused`]).
    pub fn request(&mut self, request: &Request) -> Result<Reply, HostError> {
        let name = rpc_name(&request.rpc().name);
        let frame = request.encode(self.mac).map_err(|e| HostError::Garbled {
            rpc: name.clone(),
            why: e.to_string(),
        })?;
        let reply = self.exchange(&frame)?;
        Reply::decode(&reply, request).map_err(|e| HostError::Garbled {
            rpc: name,
            why: e.to_string(),
        })
    }

    /// A request whose reply must be one shape; anything else is [`HostError::Garbled`].
    fn expect<T>(
        &mut self,
        request: Request,
        pick: impl FnOnce(Reply) -> Option<T>,
    ) -> Result<T, HostError> {
        let reply = self.request(&request)?;
        pick(reply).ok_or_else(|| HostError::Garbled {
            rpc: rpc_name(&request.rpc().name),
            why: "a reply of another shape".into(),
        })
    }

    /// The next asynchronous frame, waiting at most `wait`.
    pub fn next_async(&mut self, wait: Duration) -> Result<Option<Frame>, HostError> {
        if let Some(frame) = self.asynchronous.pop_front() {
            return Ok(Some(frame));
        }
        let deadline = Instant::now() + wait;
        self.receive_until(deadline, true, |_| false)?;
        Ok(self.asynchronous.pop_front())
    }

    /// The next streamed sample, waiting at most `wait` (`None`: nothing came). Asynchronous
    /// frames of other RPCs are skipped; a garbled sample is an error.
    pub fn next_sample(&mut self, wait: Duration) -> Result<Option<WireSample>, HostError> {
        let deadline = Instant::now() + wait;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let Some(frame) = self.next_async(left)? else {
                return Ok(None);
            };
            if &frame.rpc != b"smpl" {
                continue;
            }
            return WireSample::decode(&frame)
                .map(Some)
                .map_err(|e| HostError::Garbled {
                    rpc: "smpl".into(),
                    why: e.to_string(),
                });
        }
    }

    /// Drops the asynchronous frames received and not yet taken.
    pub fn clear_async(&mut self) {
        self.asynchronous.clear();
    }

    /// Pings the board; returns the reply frame (it carries the board's MAC).
    pub fn ping(&mut self) -> Result<Frame, HostError> {
        let frame = Request::Ping
            .encode(self.mac)
            .map_err(|e| HostError::Garbled {
                rpc: "_png".into(),
                why: e.to_string(),
            })?;
        self.exchange(&frame)
    }

    /// The board's namespaces, by `_nms`.
    pub fn namespaces(&mut self) -> Result<Vec<String>, HostError> {
        let count = self.expect(Request::NamespaceCount, |r| match r {
            Reply::NamespaceCount { count } => Some(count),
            _ => None,
        })?;
        (0..count)
            .map(|index| {
                self.expect(Request::NamespaceName { index }, |r| match r {
                    Reply::NamespaceName { name, .. } => {
                        Some(String::from_utf8_lossy(name.as_slice()).into_owned())
                    }
                    _ => None,
                })
            })
            .collect()
    }

    /// `info`: what the board and an axis are (the encoder resolution checked positive).
    pub fn info(&mut self, axis: u8) -> Result<BoardInfo, HostError> {
        let info = self.expect(Request::Info { axis }, |r| match r {
            Reply::Info(info) => Some(info),
            _ => None,
        })?;
        if info.counts_per_m().is_none() || info.period_s().is_none() {
            return Err(HostError::Garbled {
                rpc: "info".into(),
                why: "encoder resolution or rate not positive".into(),
            });
        }
        Ok(info)
    }

    /// `stat`: an axis's state, latched fault and its tick, and the loop's timing.
    pub fn status(&mut self, axis: u8) -> Result<BoardStatus, HostError> {
        self.expect(Request::Status { axis }, |r| match r {
            Reply::Status(status) => Some(status),
            _ => None,
        })
    }

    /// `rate`: the control rate, Hz (sent in mHz); returns the period the board now runs, s.
    pub fn set_rate_hz(&mut self, rate_hz: f64) -> Result<f64, HostError> {
        let rate_mhz = pneubench_protocol::units::to_milli(rate_hz);
        self.expect(Request::SetRate { rate_mhz }, |r| match r {
            Reply::Rate { rate_mhz } if rate_mhz > 0 => Some(1e3 / f64::from(rate_mhz)),
            _ => None,
        })
    }

    /// `strm`: how samples are streamed (decimation >= 1).
    pub fn set_stream(&mut self, mode: StreamMode, decimation: u16) -> Result<(), HostError> {
        self.expect(Request::SetStream { mode, decimation }, |r| {
            matches!(r, Reply::Stream { .. }).then_some(())
        })
    }

    /// `schm`: the scheme.
    pub fn set_scheme(&mut self, axis: u8, scheme: Scheme) -> Result<(), HostError> {
        self.expect(Request::SetScheme { axis, scheme }, |r| {
            matches!(r, Reply::Scheme { .. }).then_some(())
        })
    }

    /// `gain`: the gains (in micro-units on the wire).
    pub fn set_gains(&mut self, axis: u8, gains: &SlidingModeGains) -> Result<(), HostError> {
        let gains = WireGains::from_gains(gains);
        self.expect(Request::SetGains { axis, gains }, |r| {
            matches!(r, Reply::Gains { .. }).then_some(())
        })
    }

    /// `modl`: the law's model.
    pub fn set_model(&mut self, axis: u8, model: &LawModel) -> Result<(), HostError> {
        let model = WireModel::from_model(model);
        self.expect(Request::SetModel { axis, model }, |r| {
            matches!(r, Reply::Model { .. }).then_some(())
        })
    }

    /// `dmdl`: the law's default model, as the board was built.
    pub fn default_model(&mut self, axis: u8) -> Result<LawModel, HostError> {
        self.expect(Request::DefaultModel { axis }, |r| match r {
            Reply::DefaultModel { model, .. } => Some(model.to_model()),
            _ => None,
        })
    }

    /// `bias`: the bias-pressure mapping of the law's force (`None`: off, one chamber driven
    /// and the other vented). The pressures travel rounded to the pascal.
    pub fn set_bias(
        &mut self,
        axis: u8,
        bias: Option<&pneubench_core::bias::BiasPressure>,
    ) -> Result<(), HostError> {
        let (bias_pa, min_pa) = bias.map_or((0, 0), |b| {
            (
                pneubench_protocol::units::round_i32(b.bias_pa),
                pneubench_protocol::units::round_i32(b.min_pa),
            )
        });
        self.expect(
            Request::SetBias {
                axis,
                bias_pa,
                min_pa,
            },
            |r| matches!(r, Reply::Bias { .. }).then_some(()),
        )
    }

    /// `prlp`: the cascaded pressure loop under the law's chamber commands (`None`: off). The
    /// gain and the integral rate travel rounded to the thousandth.
    pub fn set_pressure_loop(
        &mut self,
        axis: u8,
        pressure_loop: Option<&pneubench_core::pressure_loop::PressureLoop>,
    ) -> Result<(), HostError> {
        let (gain_milli, integral_milli_per_s) = pressure_loop.map_or((0, 0), |l| {
            (
                pneubench_protocol::units::to_milli(l.gain),
                pneubench_protocol::units::to_milli(l.integral_per_s),
            )
        });
        self.expect(
            Request::SetPressureLoop {
                axis,
                gain_milli,
                integral_milli_per_s,
            },
            |r| matches!(r, Reply::PressureLoop { .. }).then_some(()),
        )
    }

    /// `vest`: the velocity estimator (a filtered one by its cut-off, the differentiator by
    /// its Lipschitz constant, the observer by its bandwidth).
    pub fn set_estimator(
        &mut self,
        axis: u8,
        estimator: &VelocityEstimator,
    ) -> Result<(), HostError> {
        let estimator = WireEstimator::from_estimator(estimator);
        self.expect(Request::SetEstimator { axis, estimator }, |r| {
            matches!(r, Reply::Estimator { .. }).then_some(())
        })
    }

    /// `pred`: the predictor of the predicting schemes (valve lag and dead time to the
    /// microsecond, observer bandwidth to the mrad/s, static friction to the mN, and whether
    /// the observer is extended).
    pub fn set_predictor(
        &mut self,
        axis: u8,
        predictor: &pneubench_core::predictor::Predictor,
    ) -> Result<(), HostError> {
        let predictor = pneubench_protocol::WirePredictor::from_predictor(predictor);
        self.expect(Request::SetPredictor { axis, predictor }, |r| {
            matches!(r, Reply::Predictor { .. }).then_some(())
        })
    }

    /// `prvw`: the reference preview of the predicting schemes, to the microsecond. Sent after
    /// `pred`, which puts the default back.
    pub fn set_preview(&mut self, axis: u8, preview_s: f64) -> Result<(), HostError> {
        let preview_us = pneubench_protocol::units::round_i32(preview_s * 1e6);
        self.expect(Request::SetPreview { axis, preview_us }, |r| {
            matches!(r, Reply::Preview { .. }).then_some(())
        })
    }

    /// `mvpf`: the move profile (acceleration to the mm/s^2, speed to the um/s, approach margin
    /// to the nanometre) and the mass-estimate switch of the predictor. Sent after `pred`,
    /// which puts the defaults back.
    pub fn set_move_profile(
        &mut self,
        axis: u8,
        predictor: &pneubench_core::predictor::Predictor,
    ) -> Result<(), HostError> {
        let profile = pneubench_protocol::wire::WireMoveProfile::from_predictor(predictor);
        self.expect(Request::SetMoveProfile { axis, profile }, |r| {
            matches!(r, Reply::MoveProfile { .. }).then_some(())
        })
    }

    /// `mvld`: the landing at the end of the predictor's move profile (speed to the um/s,
    /// distance to the nanometre). Sent after `mvpf`, whose move speed bounds the landing
    /// speed.
    pub fn set_landing(
        &mut self,
        axis: u8,
        predictor: &pneubench_core::predictor::Predictor,
    ) -> Result<(), HostError> {
        let landing = pneubench_protocol::wire::WireLanding::from_predictor(predictor);
        self.expect(Request::SetLanding { axis, landing }, |r| {
            matches!(r, Reply::Landing { .. }).then_some(())
        })
    }

    /// `estm`: the predictor's friction-estimate switch and the dead-time estimate, its range
    /// as its periods of `period_s` (the period it was built at) to the microsecond, its
    /// memory to the microsecond. Sent after `rate` (the board rounds the range to its periods)
    /// and `mvpf` (the friction estimate needs the mass estimate).
    pub fn set_estimates(
        &mut self,
        axis: u8,
        predictor: &pneubench_core::predictor::Predictor,
        dead_time: &pneubench_core::dead_time_estimate::DeadTimeEstimate,
        period_s: f64,
    ) -> Result<(), HostError> {
        let estimates =
            pneubench_protocol::wire::WireEstimates::from_settings(predictor, dead_time, period_s);
        self.expect(Request::SetEstimates { axis, estimates }, |r| {
            matches!(r, Reply::Estimates { .. }).then_some(())
        })
    }

    /// `lgan`: the linear baselines' gains (to a thousandth of their units; the integral
    /// zone to the micrometre). Sent after `schm`, which puts the scheme's defaults back.
    pub fn set_linear_gains(
        &mut self,
        axis: u8,
        gains: &pneubench_core::linear::LinearGains,
    ) -> Result<(), HostError> {
        let gains = pneubench_protocol::WireLinearGains::from_gains(gains);
        self.expect(Request::SetLinearGains { axis, gains }, |r| {
            matches!(r, Reply::LinearGains { .. }).then_some(())
        })
    }

    /// `tpts` in chunks, then `traj`: a point list (at most [`MAX_POINTS`] points).
    pub fn load_point_list(
        &mut self,
        axis: u8,
        points: &[TrajectoryPoint],
    ) -> Result<(), HostError> {
        if points.is_empty() || points.len() > MAX_POINTS {
            return Err(HostError::Unsupported(format!(
                "the trajectory has {} points; the board holds 1 to {MAX_POINTS}",
                points.len()
            )));
        }
        for (index, chunk) in points.chunks(POINTS_PER_FRAME).enumerate() {
            let wire: Vec<WirePoint> = chunk.iter().map(WirePoint::from_point).collect();
            let points = PointChunk::new(&wire).expect("chunks of POINTS_PER_FRAME");
            let first = (index * POINTS_PER_FRAME) as u16;
            self.expect(
                Request::LoadPoints {
                    axis,
                    first,
                    points,
                },
                |r| matches!(r, Reply::PointsLoaded { .. }).then_some(()),
            )?;
        }
        self.set_trajectory(
            axis,
            WireTrajectory::Points {
                count: points.len() as u16,
            },
        )
    }

    /// `traj`: the trajectory.
    pub fn set_trajectory(
        &mut self,
        axis: u8,
        trajectory: WireTrajectory,
    ) -> Result<(), HostError> {
        self.expect(Request::SetTrajectory { axis, trajectory }, |r| {
            matches!(r, Reply::Trajectory { .. }).then_some(())
        })
    }

    /// `strt`: start the law.
    pub fn start(&mut self, axis: u8) -> Result<(), HostError> {
        self.expect(Request::Start { axis }, |r| {
            matches!(r, Reply::Started { .. }).then_some(())
        })
    }

    /// `stop`: stop the law or program; the valves vent.
    pub fn stop(&mut self, axis: u8) -> Result<(), HostError> {
        self.expect(Request::Stop { axis }, |r| {
            matches!(r, Reply::Stopped { .. }).then_some(())
        })
    }

    /// `abrt`: abort every axis (fault 1 latched).
    pub fn abort(&mut self) -> Result<(), HostError> {
        self.expect(Request::Abort, |r| {
            matches!(r, Reply::Aborted).then_some(())
        })
    }

    /// `clrf`: clear a latched fault.
    pub fn clear_fault(&mut self, axis: u8) -> Result<(), HostError> {
        self.expect(Request::ClearFault { axis }, |r| {
            matches!(r, Reply::FaultCleared { .. }).then_some(())
        })
    }

    /// Clears the latched fault if there is one; returns it.
    pub fn clear_latched_fault(&mut self, axis: u8) -> Result<Option<FaultCode>, HostError> {
        let fault = self.status(axis)?.fault;
        if fault == FaultCode::None {
            return Ok(None);
        }
        self.clear_fault(axis)?;
        Ok(Some(fault))
    }

    /// `rset`: stop, clear the run state, and have the rig put back to its initial state
    /// (homing on a real board). Refused while a fault is latched.
    pub fn reset(&mut self, axis: u8) -> Result<(), HostError> {
        self.expect(Request::Reset { axis }, |r| {
            matches!(r, Reply::Reset { .. }).then_some(())
        })
    }

    /// `lock`: engage or release the rod lock.
    pub fn set_lock(&mut self, axis: u8, engaged: bool) -> Result<(), HostError> {
        self.expect(Request::SetLock { axis, engaged }, |r| {
            matches!(r, Reply::Lock { .. }).then_some(())
        })
    }

    /// `smpl` GET: the latest tick's sample (in lockstep with synchronous streaming, it runs
    /// the tick).
    pub fn sample(&mut self, axis: u8) -> Result<WireSample, HostError> {
        self.expect(Request::Sample { axis }, |r| match r {
            Reply::Sample(sample) => Some(sample),
            _ => None,
        })
    }

    /// `olrn`: starts an open-loop pressure program (pressures rounded to Pa, times to us on
    /// the wire). Samples stream as while running ([`Client::set_stream`],
    /// [`Client::next_sample`]); the program ends by itself after its duration.
    pub fn open_loop(&mut self, axis: u8, program: &OpenLoopProgram) -> Result<(), HostError> {
        let program = WireProgram::from_program(program);
        self.expect(Request::OpenLoop { axis, program }, |r| {
            matches!(r, Reply::OpenLoop { .. }).then_some(())
        })
    }
}
