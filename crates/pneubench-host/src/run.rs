//! A closed-loop run on a board: configure from an experiment, start, receive the stream,
//! and log it as `simulate` does.

use crate::{Client, HostError};
use pneubench_core::board::status;
use pneubench_core::control::LawModel;
use pneubench_core::supervisor::FaultCode;
use pneubench_core::{RigParameters, SignalChain, TrajectoryPoint};
use pneubench_experiment::{Metrics, OwnedTrajectory, Resolved, Trace, TraceRow};
use pneubench_link::Link;
use pneubench_protocol::units::{from_micro, micro_rounded};
use pneubench_protocol::{StreamMode, WireSample};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The axis the run drives (today's board has one).
const AXIS: u8 = 0;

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

/// Where the law's model comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModelSource {
    /// The experiment's (its config's `model_*` keys, or its plant's values).
    Experiment,
    /// The board's default model (`dmdl`): what the board's rig is built with.
    Board,
}

/// How to run.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// Streaming.
    pub streaming: Streaming,
    /// The law's model.
    pub model: ModelSource,
    /// Reset the axis first (`rset`: the rig back to its initial state, so that runs repeat).
    pub reset: bool,
    /// Set from anywhere (a signal handler) to end the run early: checked before every
    /// sample, it makes the run tell the board to stop (every axis it started) and turn its
    /// stream off, then return [`HostError::Cancelled`].
    pub cancel: Option<&'static AtomicBool>,
}

impl RunOptions {
    /// The experiment's model, a reset first, and the given streaming.
    pub fn new(streaming: Streaming) -> Self {
        Self {
            streaming,
            model: ModelSource::Experiment,
            reset: true,
            cancel: None,
        }
    }

    /// Whether [`Self::cancel`] was set.
    pub fn cancelled(&self) -> bool {
        self.cancel.is_some_and(|c| c.load(Ordering::SeqCst))
    }
}

/// After a cancelled run: stop `axes` and the stream, best effort (the board's own watchdog is
/// the backstop when the link is gone), and say so.
pub(crate) fn stop_cancelled<L: Link>(client: &mut Client<L>, axes: u8) -> HostError {
    for axis in 0..axes {
        let _ = client.stop(axis);
    }
    let _ = client.set_stream(StreamMode::Off, 1);
    HostError::Cancelled
}

/// A run's counters so far, as [`Observer::sample`] sees them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Progress {
    /// Samples received and kept.
    pub received: u64,
    /// Samples expected up to the newest received but not (yet) received.
    pub lost: u64,
    /// Samples received twice.
    pub duplicated: u64,
    /// Samples that arrived after a later one.
    pub reordered: u64,
}

/// Watches a run while it streams (`pneubench host run --view`, the Python client's chunks).
/// Called on the run's own thread, between two samples: an observer must be quick and must
/// not block (hand the data on, don't wait for anyone). It sees the data; it cannot change the
/// run, so a run's trace and metrics are the same with or without one.
pub trait Observer {
    /// The board is configured and started: the experiment and the control period it runs.
    fn started(&mut self, _experiment: &Resolved, _period_s: f64) {}
    /// One sample kept, in arrival order, with its trace row and the counters so far.
    fn sample(&mut self, _sample: &WireSample, _row: &TraceRow, _progress: &Progress) {}
}

/// Watches nothing.
impl Observer for () {}

/// A fault that ended a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultEvent {
    /// The fault.
    pub code: FaultCode,
    /// The tick of the first sample that carried it.
    pub tick: u32,
}

/// A finished run on a board.
#[derive(Debug, Clone, PartialEq)]
pub struct HostRun {
    /// The trace, one row per received sample.
    pub trace: Trace,
    /// Its metrics.
    pub metrics: Metrics,
    /// Samples expected (up to the fault, if one ended the run) but never received.
    pub lost: u64,
    /// Samples received twice.
    pub duplicated: u64,
    /// Samples that arrived after a later one.
    pub reordered: u64,
    /// Asynchronous frames the host's queue dropped (it was full).
    pub dropped: u64,
    /// The fault that ended the run, if any.
    pub fault: Option<FaultEvent>,
    /// The control period the board ran, s.
    pub period_s: f64,
    /// The law's model the board ran.
    pub model: LawModel,
}

impl HostRun {
    /// When the fault that ended the run happened, s.
    pub fn fault_time_s(&self) -> Option<f64> {
        self.fault.map(|f| f64::from(f.tick) * self.period_s)
    }
}

/// The trajectory as the board will hold it (wire-rounded), for the host's own reference.
pub fn wire_trajectory(trajectory: &OwnedTrajectory) -> OwnedTrajectory {
    let um = micro_rounded;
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

/// [`run_with`] the experiment's model, a reset first.
pub fn run<L: Link>(
    client: &mut Client<L>,
    experiment: &Resolved,
    streaming: Streaming,
) -> Result<HostRun, HostError> {
    run_with(client, experiment, &RunOptions::new(streaming))
}

/// Checks the board speaks this protocol and is in a state to run; returns its `info`.
fn check_board<L: Link>(
    client: &mut Client<L>,
) -> Result<pneubench_protocol::BoardInfo, HostError> {
    client.ping()?;
    let namespaces = client.namespaces()?;
    let ours = pneubench_protocol::namespace::NAMESPACES[2].name;
    if !namespaces.iter().any(|n| n == ours) {
        return Err(HostError::Unsupported(format!(
            "the board has no {ours} namespace (it has: {}); board and host must be of the same protocol version",
            namespaces.join(", ")
        )));
    }
    let info = client.info(AXIS)?;
    client.stop(AXIS)?;
    let status = client.status(AXIS)?;
    if status.fault != FaultCode::None {
        return Err(HostError::Unsupported(format!(
            "a fault is latched on the board: {}; clear it first (`pneubench host ... clear`)",
            pneubench_protocol::fault::Described(status.fault)
        )));
    }
    Ok(info)
}

/// Configures the board from `experiment` (a resolved config: the law, estimator, trajectory
/// and run settings; the rig is the board's own), runs it for the experiment's duration and
/// collects the samples. A fault ends the run at the first sample that carries it.
pub fn run_with<L: Link>(
    client: &mut Client<L>,
    experiment: &Resolved,
    options: &RunOptions,
) -> Result<HostRun, HostError> {
    run_observed(client, experiment, options, &mut ())
}

/// [`run_with`], telling `observer` each sample as it is kept.
pub fn run_observed<L: Link>(
    client: &mut Client<L>,
    experiment: &Resolved,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<HostRun, HostError> {
    let info = check_board(client)?;
    let counts_per_m = info.counts_per_m().unwrap_or(1e6);
    if options.reset {
        client.reset(AXIS)?;
    }
    let period_s = client.set_rate_hz(1.0 / experiment.period_s)?;
    let (trajectory, model) = crate::stage_run::configure(client, AXIS, experiment, options.model)?;
    let (mode, decimation) = match options.streaming {
        Streaming::Synchronous => (StreamMode::Synchronous, 1u16),
        Streaming::Asynchronous { decimation } => (StreamMode::Asynchronous, decimation.max(1)),
    };
    client.set_stream(mode, decimation)?;
    client.clear_async();
    let dropped_before = client.dropped_async();
    let rig = RigParameters {
        max_pressure_pa: f64::from(info.max_pressure_pa),
        ..RigParameters::THESIS
    };
    let chain = SignalChain::new(&rig);
    let core_trajectory = trajectory.as_core();
    client.start(AXIS)?;
    observer.started(experiment, period_s);
    let mut watch = |sample: &WireSample, progress: &Progress| {
        let row = trace_row(sample, period_s, counts_per_m, &chain, &core_trajectory);
        observer.sample(sample, &row, progress);
    };
    let received = match receive(client, options, experiment.periods, decimation, &mut watch) {
        Err(HostError::Cancelled) => return Err(stop_cancelled(client, 1)),
        other => other?,
    };
    client.stop(AXIS)?;
    client.set_stream(StreamMode::Off, 1)?;
    let Received {
        mut samples,
        duplicated,
        reordered,
        fault,
    } = received;
    samples.sort_by_key(|s| s.tick);
    // Expected: every decimation-th tick up to the end, or up to the fault that ended the run
    // (what the board streams in its safe state after it is not part of the run).
    let last = fault.map_or(experiment.periods, |f| u64::from(f.tick));
    let expected = (0..=last).step_by(usize::from(decimation)).count() as u64;
    let lost = expected.saturating_sub(samples.len() as u64);
    let (trace, metrics) = logged(
        &samples,
        (period_s, counts_per_m, &chain),
        &trajectory,
        experiment,
    );
    Ok(HostRun {
        trace,
        metrics,
        lost,
        duplicated,
        reordered,
        dropped: client.dropped_async() - dropped_before,
        fault,
        period_s,
        model,
    })
}

/// The trace of a run's samples (in tick order) and its metrics, as `host run` logs them;
/// `scale` is the control period, the encoder's counts per metre and the signal chain.
pub(crate) fn logged(
    samples: &[WireSample],
    (period_s, counts_per_m, chain): (f64, f64, &SignalChain),
    trajectory: &OwnedTrajectory,
    experiment: &Resolved,
) -> (Trace, Metrics) {
    let core_trajectory = trajectory.as_core();
    let rows = samples
        .iter()
        .map(|s| trace_row(s, period_s, counts_per_m, chain, &core_trajectory))
        .collect();
    let trace = Trace { rows };
    let metrics = pneubench_experiment::metrics::compute(
        &trace.rows,
        trajectory,
        experiment.initial_position_m,
        &experiment.metrics,
    );
    (trace, metrics)
}

struct Received {
    samples: Vec<WireSample>,
    duplicated: u64,
    reordered: u64,
    fault: Option<FaultEvent>,
}

/// How long a run waits for its next new sample: the asynchronous stream's wait, and the time
/// after which a synchronous run whose samples stopped advancing ends ([`HostError::Stalled`]).
pub(crate) struct Stall {
    /// At most this long without a new sample, max(2 s, 4 request timeouts).
    pub(crate) limit: Duration,
    since: Instant,
}

impl Stall {
    pub(crate) fn new<L: Link>(client: &Client<L>) -> Self {
        Self {
            limit: Duration::from_secs(2).max(client.timeout * 4),
            since: Instant::now(),
        }
    }

    /// A new sample arrived.
    pub(crate) fn progressed(&mut self) {
        self.since = Instant::now();
    }

    /// [`HostError::Stalled`] once no new sample came for longer than the limit, `newest` the
    /// newest tick received (none yet: the start is still awaited, never a stall).
    pub(crate) fn check(&self, newest: Option<u32>, last_tick: u64) -> Result<(), HostError> {
        match newest {
            Some(tick) if self.since.elapsed() > self.limit => Err(HostError::Stalled {
                tick,
                last_tick,
                waited_ms: self.since.elapsed().as_millis(),
            }),
            _ => Ok(()),
        }
    }
}

/// Receives the run's samples, through `last_tick` or the first faulted one.
fn receive<L: Link>(
    client: &mut Client<L>,
    options: &RunOptions,
    last_tick: u64,
    decimation: u16,
    watch: &mut dyn FnMut(&WireSample, &Progress),
) -> Result<Received, HostError> {
    let mut samples: Vec<WireSample> = Vec::with_capacity(last_tick as usize + 1);
    let mut newest: Option<u32> = None;
    let (mut duplicated, mut reordered) = (0u64, 0u64);
    let mut seen = vec![false; last_tick as usize + 1];
    let mut stall = Stall::new(client);
    let mut fault = None;
    let streaming = options.streaming;
    while newest.is_none_or(|t| u64::from(t) + u64::from(decimation) <= last_tick) {
        if options.cancelled() {
            return Err(HostError::Cancelled);
        }
        stall.check(newest, last_tick)?;
        let sample = match streaming {
            Streaming::Synchronous => Some(client.sample(AXIS)?),
            Streaming::Asynchronous { .. } => client.next_sample(stall.limit)?,
        };
        let Some(sample) = sample else {
            return Err(HostError::NoReply {
                rpc: "smpl (stream)".into(),
                attempts: 1,
                timeout_ms: stall.limit.as_millis(),
            });
        };
        if sample.axis != AXIS || (!sample.is_running() && !sample.is_faulted()) {
            continue; // another axis, or a sample from before the start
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
        stall.progressed();
        let received = samples.len() as u64;
        let expected = u64::from(newest.unwrap_or(tick)) / u64::from(decimation.max(1)) + 1;
        watch(
            &sample,
            &Progress {
                received,
                lost: expected.saturating_sub(received),
                duplicated,
                reordered,
            },
        );
        if sample.is_faulted() {
            // The board is in its safe state: the run ends here, the fault in the trace.
            fault = Some(FaultEvent {
                code: sample.fault,
                tick,
            });
            break;
        }
    }
    Ok(Received {
        samples,
        duplicated,
        reordered,
        fault,
    })
}

/// One trace row of a sample, as `host run` logs it: a board knows only what it measures, so
/// `x_m` is the encoder position, the commanded pressures come from the valve volts through
/// the signal chain, and `stuck` is false.
pub fn trace_row(
    s: &WireSample,
    period_s: f64,
    counts_per_m: f64,
    chain: &SignalChain,
    trajectory: &pneubench_core::Trajectory<'_>,
) -> TraceRow {
    let t_s = f64::from(s.tick) * period_s;
    let reference = trajectory.sample(t_s);
    let x = f64::from(s.encoder_counts) / counts_per_m;
    let volts = s.valve_uv.map(from_micro);
    let pressures = s.pressures_pa.map(f64::from);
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
        u_n: from_micro(s.force_micro),
        p1_cmd_pa: chain.voltage_to_pressure_pa(volts[0]),
        p2_cmd_pa: chain.voltage_to_pressure_pa(volts[1]),
        p1_pa: pressures[0],
        p2_pa: pressures[1],
        p1_sensor_pa: pressures[0],
        p2_sensor_pa: pressures[1],
        load_cell_n: f64::from(s.load_cell_mn) * 1e-3,
        valve1_v: volts[0],
        valve2_v: volts[1],
        stuck: false,
        saturated: s.status & status::SATURATED != 0,
        lock_engaged: s.status & status::LOCKED != 0,
        fault_code: s.fault as u8,
    }
}
