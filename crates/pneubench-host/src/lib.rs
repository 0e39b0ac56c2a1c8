//! # pneubench-host
//!
//! The PC side of the test system (thesis sections 2.4.2 and 5.1): a Bowler [`Client`] that
//! makes synchronous calls with a timeout and retries (one request in flight, replies matched
//! as the next synchronous upstream frame, asynchronous frames set aside), and [`run`], which
//! configures a board from an experiment, sends the trajectory, runs it, receives the stream,
//! and returns the same trace and metrics as `simulate`, with counts of lost, duplicated and
//! reordered samples.
//!
//! A board knows only what it measures: in the host's trace `x_m` is the encoder position,
//! `v_mps` the board's velocity estimate, `p1_pa`/`p2_pa` the pressure sensors, `p1_cmd_pa`/
//! `p2_cmd_pa` the pressures the valve voltages command, and `stuck` is false.

use pneubench_core::TrajectoryPoint;
use pneubench_core::bowler::{
    BROADCAST, Frame, FrameError, Framing, MAX_FRAME_LEN, Method, Parser,
};
use pneubench_core::control::Scheme;
use pneubench_core::estimator::VelocityEstimator;
use pneubench_core::firmware::{POINTS_PER_FRAME, WireSample, from_micro, round_i32, to_micro};
use pneubench_link::{Link, is_timeout};
use pneubench_sim::experiment::OwnedTrajectory;
use pneubench_sim::{Experiment, Metrics, Trace, TraceRow};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// What went wrong talking to a board.
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    /// The link failed.
    #[error("link error: {0}")]
    Io(#[from] std::io::Error),
    /// No reply within the timeout, after every retry.
    #[error(
        "no reply to `{rpc}` from the board after {attempts} attempts of {timeout_ms} ms (is a board connected, with the same framing?)"
    )]
    NoReply {
        /// RPC.
        rpc: String,
        /// Attempts made.
        attempts: u32,
        /// Timeout per attempt, ms.
        timeout_ms: u128,
    },
    /// The board answered with `_err`.
    #[error("the board refused `{rpc}`: _err(zone {zone:#04x}, section {section:#04x}){meaning}")]
    Refused {
        /// RPC.
        rpc: String,
        /// Error zone.
        zone: u8,
        /// Error section.
        section: u8,
        /// What the code means, if known.
        meaning: String,
    },
    /// The board answered something that does not parse.
    #[error("garbled reply to `{rpc}`: {why}")]
    Garbled {
        /// RPC.
        rpc: String,
        /// What is wrong.
        why: String,
    },
    /// The board lacks what the run needs.
    #[error("{0}")]
    Unsupported(String),
}

fn rpc_name(rpc: &[u8; 4]) -> String {
    String::from_utf8_lossy(rpc).into_owned()
}

fn meaning(zone: u8, section: u8) -> &'static str {
    match (zone, section) {
        (0, 0x00) => ": RPC undefined on the board for this method",
        (0, 0x7f) => ": invalid method",
        (0x50, 1) => ": arguments of the wrong length",
        (0x50, 2) => ": a value out of range",
        (0x50, 3) => ": not while running",
        (0x50, 4) => ": a fault is latched",
        (0x50, 5) => ": trajectory buffer index out of range",
        _ => "",
    }
}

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
    asynchronous: VecDeque<Frame>,
    garbage_frames: u64,
}

impl<L: Link> Client<L> {
    /// A client with a 500 ms timeout and 3 attempts.
    pub fn new(link: L, framing: Framing) -> Self {
        Self {
            link,
            parser: Parser::new(framing),
            framing,
            mac: BROADCAST,
            timeout: Duration::from_millis(500),
            attempts: 3,
            asynchronous: VecDeque::new(),
            garbage_frames: 0,
        }
    }

    /// Parser statistics (bad headers and checksums seen on the link).
    pub fn parser_stats(&self) -> pneubench_core::bowler::ParserStats {
        self.parser.stats()
    }

    fn send(&mut self, frame: &Frame) -> Result<(), HostError> {
        let mut bytes = [0u8; MAX_FRAME_LEN];
        let n = frame
            .encode(self.framing, &mut bytes)
            .map_err(|e| HostError::Garbled {
                rpc: rpc_name(&frame.rpc),
                why: format!("{e:?}"),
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
                        self.asynchronous.push_back(frame);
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

    /// One synchronous call with retries; `_err` replies become [`HostError::Refused`].
    pub fn call(&mut self, method: Method, rpc: &[u8; 4], args: &[u8]) -> Result<Frame, HostError> {
        let mut request = Frame::new(self.mac, method, *rpc);
        request
            .set_args(args)
            .map_err(|e: FrameError| HostError::Garbled {
                rpc: rpc_name(rpc),
                why: format!("{e:?}"),
            })?;
        for _ in 0..self.attempts.max(1) {
            self.send(&request)?;
            let deadline = Instant::now() + self.timeout;
            let reply =
                self.receive_until(deadline, false, |f| f.rpc == *rpc || &f.rpc == b"_err")?;
            if let Some(reply) = reply {
                if &reply.rpc == b"_err" {
                    let (zone, section) = (
                        reply.args().first().copied().unwrap_or(0),
                        reply.args().get(1).copied().unwrap_or(0),
                    );
                    return Err(HostError::Refused {
                        rpc: rpc_name(rpc),
                        zone,
                        section,
                        meaning: meaning(zone, section).to_string(),
                    });
                }
                return Ok(reply);
            }
        }
        Err(HostError::NoReply {
            rpc: rpc_name(rpc),
            attempts: self.attempts.max(1),
            timeout_ms: self.timeout.as_millis(),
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

    /// Drops the asynchronous frames received and not yet taken.
    pub fn clear_async(&mut self) {
        self.asynchronous.clear();
    }

    /// Pings the board.
    pub fn ping(&mut self) -> Result<Frame, HostError> {
        self.call(Method::Get, b"_png", &[])
    }

    /// The board's namespaces, by `_nms`.
    pub fn namespaces(&mut self) -> Result<Vec<String>, HostError> {
        let count = self.call(Method::Get, b"_nms", &[])?;
        let n = *count.args().first().ok_or_else(|| HostError::Garbled {
            rpc: "_nms".into(),
            why: "empty count".into(),
        })?;
        (0..n)
            .map(|i| {
                let reply = self.call(Method::Get, b"_nms", &[i])?;
                let name = reply.args().split(|b| *b == 0).next().unwrap_or_default();
                Ok(String::from_utf8_lossy(name).into_owned())
            })
            .collect()
    }

    /// `info`: control rate, encoder resolution, maximum pressure, trajectory buffer.
    pub fn info(&mut self) -> Result<BoardInfo, HostError> {
        let reply = self.call(Method::Get, b"info", &[])?;
        let mut r = reply.reader();
        let garbled = |why: &str| HostError::Garbled {
            rpc: "info".into(),
            why: why.into(),
        };
        let info = BoardInfo {
            rate_mhz: r.i32().ok_or_else(|| garbled("short"))?,
            pm_per_count: r.i32().ok_or_else(|| garbled("short"))?,
            max_pressure_pa: r.i32().ok_or_else(|| garbled("short"))?,
        };
        if info.pm_per_count <= 0 {
            return Err(garbled("encoder resolution not positive"));
        }
        Ok(info)
    }

    /// `stat`: state, tick, fault code, lateness p50/p99/max (us), overruns, samples sent.
    pub fn status(&mut self) -> Result<BoardStatus, HostError> {
        let reply = self.call(Method::Get, b"stat", &[])?;
        let mut r = reply.reader();
        let garbled = || HostError::Garbled {
            rpc: "stat".into(),
            why: "too short".into(),
        };
        let state = r.u8().ok_or_else(garbled)?;
        let mut next = || r.i32().ok_or_else(garbled);
        Ok(BoardStatus {
            state,
            tick: next()?,
            fault_code: next()?,
            lateness_p50_us: next()?,
            lateness_p99_us: next()?,
            lateness_max_us: next()?,
            overruns: next()?,
            samples_sent: next()?,
        })
    }
}

/// A board's `info` reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardInfo {
    /// Control rate, mHz.
    pub rate_mhz: i32,
    /// Encoder resolution, picometres per count (> 0).
    pub pm_per_count: i32,
    /// Maximum chamber pressure, Pa.
    pub max_pressure_pa: i32,
}

impl BoardInfo {
    /// Encoder counts per metre.
    pub fn counts_per_m(&self) -> f64 {
        1e12 / f64::from(self.pm_per_count)
    }
}

/// A board's `stat` reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardStatus {
    /// 0 idle, 1 running, 2 fault.
    pub state: u8,
    /// Ticks since the start.
    pub tick: i32,
    /// Latched fault code (0 none).
    pub fault_code: i32,
    /// Median wake-up lateness, us.
    pub lateness_p50_us: i32,
    /// 99th percentile, us.
    pub lateness_p99_us: i32,
    /// Worst, us.
    pub lateness_max_us: i32,
    /// Ticks started after the next was due.
    pub overruns: i32,
    /// Asynchronous samples sent.
    pub samples_sent: i32,
}

/// How the run's samples come back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Streaming {
    /// The host asks for each sample (`smpl` GET).
    Synchronous,
    /// The board sends every `decimation`-th tick's sample by itself.
    Asynchronous {
        /// Ticks per sample.
        decimation: u16,
    },
}

/// A finished run on a board.
#[derive(Debug, Clone, PartialEq)]
pub struct HostRun {
    /// The trace, one row per received sample.
    pub trace: Trace,
    /// Its metrics.
    pub metrics: Metrics,
    /// Samples expected but never received.
    pub lost: u64,
    /// Samples received twice.
    pub duplicated: u64,
    /// Samples that arrived after a later one.
    pub reordered: u64,
}

/// Big-endian I32 arguments.
pub fn arg_i32s(values: &[i32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_be_bytes()).collect()
}

/// The trajectory as the board will hold it (wire-rounded), for the host's own reference.
pub fn wire_trajectory(trajectory: &OwnedTrajectory) -> OwnedTrajectory {
    let um = |m: f64| from_micro(to_micro(m));
    match trajectory {
        OwnedTrajectory::Step {
            initial_m,
            target_m,
            start_s,
        } => OwnedTrajectory::Step {
            initial_m: um(*initial_m),
            target_m: um(*target_m),
            start_s: um(*start_s),
        },
        OwnedTrajectory::Sine {
            amplitude_m,
            frequency_hz,
            offset_m,
        } => OwnedTrajectory::Sine {
            amplitude_m: um(*amplitude_m),
            frequency_hz: um(*frequency_hz),
            offset_m: um(*offset_m),
        },
        OwnedTrajectory::Points(points) => OwnedTrajectory::Points(
            points
                .iter()
                .map(|p| TrajectoryPoint {
                    t_s: um(p.t_s),
                    position_m: um(p.position_m),
                })
                .collect(),
        ),
    }
}

/// Configures the board from `experiment`, runs it for the experiment's duration and collects
/// the samples.
pub fn run<L: Link>(
    client: &mut Client<L>,
    experiment: &Experiment,
    streaming: Streaming,
) -> Result<HostRun, HostError> {
    client.ping()?;
    let namespaces = client.namespaces()?;
    if !namespaces.iter().any(|n| n.starts_with("pnb.bench.")) {
        return Err(HostError::Unsupported(format!(
            "the board has no pnb.bench namespace (it has: {})",
            namespaces.join(", ")
        )));
    }
    let info = client.info()?;
    let (counts_per_m, max_pressure_pa) = (info.counts_per_m(), f64::from(info.max_pressure_pa));
    let rate_mhz = round_i32(1e3 / experiment.period_s);
    client.call(Method::Post, b"stop", &[])?;
    client.call(Method::Post, b"rate", &arg_i32s(&[rate_mhz]))?;
    let period_s = 1e3 / f64::from(rate_mhz);

    let law = &experiment.law;
    let scheme = match law.scheme {
        Scheme::Smc1 => 1,
        Scheme::Smc2 => 2,
        Scheme::Smc3 => 3,
    };
    client.call(Method::Post, b"schm", &[scheme])?;
    let g = &law.gains;
    client.call(
        Method::Post,
        b"gain",
        &arg_i32s(&[g.lambda, g.k, g.boundary, g.exponent, g.zeta].map(to_micro)),
    )?;
    let m = &law.model;
    client.call(
        Method::Post,
        b"modl",
        &arg_i32s(&[m.mass_kg, m.viscous_friction_ns_per_m, m.coulomb_friction_n].map(to_micro)),
    )?;
    let mut vest = vec![];
    match experiment.estimator {
        VelocityEstimator::Difference { .. } => {
            vest.push(1);
            vest.extend(0i32.to_be_bytes());
        }
        VelocityEstimator::Filtered {
            period_s, alpha, ..
        } => {
            let cutoff_hz = -(1.0 - alpha).ln() / (2.0 * std::f64::consts::PI * period_s);
            vest.push(2);
            vest.extend(round_i32(cutoff_hz * 1e3).to_be_bytes());
        }
    }
    client.call(Method::Post, b"vest", &vest)?;

    let trajectory = wire_trajectory(&experiment.trajectory);
    let mut traj = vec![];
    match &trajectory {
        OwnedTrajectory::Step {
            initial_m,
            target_m,
            start_s,
        } => {
            traj.push(1);
            traj.extend(arg_i32s(&[
                to_micro(*initial_m),
                to_micro(*target_m),
                to_micro(*start_s),
            ]));
        }
        OwnedTrajectory::Sine {
            amplitude_m,
            frequency_hz,
            offset_m,
        } => {
            traj.push(2);
            traj.extend(arg_i32s(&[
                to_micro(*amplitude_m),
                to_micro(*frequency_hz),
                to_micro(*offset_m),
            ]));
        }
        OwnedTrajectory::Points(points) => {
            if points.len() > pneubench_core::firmware::MAX_POINTS {
                return Err(HostError::Unsupported(format!(
                    "the trajectory has {} points; the board holds {}",
                    points.len(),
                    pneubench_core::firmware::MAX_POINTS
                )));
            }
            for (chunk_index, chunk) in points.chunks(POINTS_PER_FRAME).enumerate() {
                let mut args = ((chunk_index * POINTS_PER_FRAME) as u16)
                    .to_be_bytes()
                    .to_vec();
                args.push(chunk.len() as u8);
                for p in chunk {
                    args.extend(arg_i32s(&[to_micro(p.t_s), to_micro(p.position_m)]));
                }
                client.call(Method::Post, b"tpts", &args)?;
            }
            traj.push(3);
            traj.extend(arg_i32s(&[points.len() as i32, 0, 0]));
        }
    }
    client.call(Method::Post, b"traj", &traj)?;

    let last_tick = experiment.periods;
    let (mode, decimation) = match streaming {
        Streaming::Synchronous => (1u8, 1u16),
        Streaming::Asynchronous { decimation } => (2u8, decimation.max(1)),
    };
    let mut strm = vec![mode];
    strm.extend(decimation.to_be_bytes());
    client.call(Method::Post, b"strm", &strm)?;

    let mut samples: Vec<WireSample> = Vec::with_capacity(last_tick as usize + 1);
    client.call(Method::Post, b"strt", &[])?;
    let mut newest: Option<u32> = None;
    let (mut duplicated, mut reordered) = (0u64, 0u64);
    let mut seen = vec![false; last_tick as usize + 1];
    let stall = Duration::from_secs(2).max(client.timeout * 4);
    while newest.is_none_or(|t| u64::from(t) + u64::from(decimation) <= last_tick) {
        let frame = match streaming {
            Streaming::Synchronous => Some(client.call(Method::Get, b"smpl", &[])?),
            Streaming::Asynchronous { .. } => client.next_async(stall)?,
        };
        let Some(frame) = frame else {
            return Err(HostError::NoReply {
                rpc: "smpl (stream)".into(),
                attempts: 1,
                timeout_ms: stall.as_millis(),
            });
        };
        if &frame.rpc != b"smpl" {
            continue;
        }
        let sample = WireSample::read(&frame).ok_or_else(|| HostError::Garbled {
            rpc: "smpl".into(),
            why: "too short".into(),
        })?;
        let faulted = sample.fault != 0;
        if sample.status & pneubench_core::board::status::RUNNING == 0 && !faulted {
            continue; // a sample from before the start
        }
        let tick = sample.tick;
        if u64::from(tick) > last_tick {
            break;
        }
        if seen[tick as usize] {
            duplicated += 1;
            continue;
        }
        seen[tick as usize] = true;
        if newest.is_some_and(|n| tick < n) {
            reordered += 1;
        } else {
            newest = Some(tick);
        }
        samples.push(sample);
        if faulted {
            break; // the board is in its safe state: the run ends here, the fault in the trace
        }
    }
    client.call(Method::Post, b"stop", &[])?;
    client.call(Method::Post, b"strm", &[0, 0, 1])?;
    samples.sort_by_key(|s| s.tick);
    let expected = (0..=last_tick).step_by(usize::from(decimation)).count() as u64;
    let lost = expected.saturating_sub(samples.len() as u64);

    let core_trajectory = trajectory.as_core();
    let rows = samples
        .iter()
        .map(|s| {
            let t_s = f64::from(s.tick) * period_s;
            let reference = core_trajectory.sample(t_s);
            let x = f64::from(s.encoder_counts) / counts_per_m;
            let force_n = from_micro(s.force_micro);
            let chain_pa = |v: i32| f64::from(v);
            // The pressure a valve voltage commands: 2 V (4 mA) is 0, 10 V (20 mA) the maximum.
            let commanded = |uv: i32| {
                ((f64::from(uv) * 1e-6 * 2.0 - 4.0) / 16.0).clamp(0.0, 1.0) * max_pressure_pa
            };
            TraceRow {
                t_s,
                x_ref_m: reference.position_m,
                v_ref_mps: reference.velocity_mps,
                x_m: x,
                x_encoder_m: x,
                encoder_counts: i64::from(s.encoder_counts),
                v_mps: from_micro(s.velocity_micro),
                v_est_mps: from_micro(s.velocity_micro),
                error_m: reference.position_m - x,
                s: from_micro(s.s_micro),
                u_n: force_n,
                p1_cmd_pa: commanded(s.valve_uv[0]),
                p2_cmd_pa: commanded(s.valve_uv[1]),
                p1_pa: chain_pa(s.pressures_pa[0]),
                p2_pa: chain_pa(s.pressures_pa[1]),
                p1_sensor_pa: chain_pa(s.pressures_pa[0]),
                p2_sensor_pa: chain_pa(s.pressures_pa[1]),
                load_cell_n: f64::from(s.load_cell_mn) * 1e-3,
                valve1_v: f64::from(s.valve_uv[0]) * 1e-6,
                valve2_v: f64::from(s.valve_uv[1]) * 1e-6,
                stuck: false,
                saturated: s.status & pneubench_core::board::status::SATURATED != 0,
                lock_engaged: s.status & pneubench_core::board::status::LOCKED != 0,
                fault_code: s.fault,
            }
        })
        .collect();
    let trace = Trace { rows };
    let metrics = pneubench_sim::metrics::compute(
        &trace.rows,
        &trajectory,
        experiment.initial_position_m,
        &experiment.metrics,
    );
    Ok(HostRun {
        trace,
        metrics,
        lost,
        duplicated,
        reordered,
    })
}
