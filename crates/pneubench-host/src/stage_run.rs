//! A run of several axes of one board: each axis configured from its own experiment (law,
//! estimator, trajectory; one control rate for the board), all started by one `strt` of
//! [`EVERY_AXIS`] in the same control period, every axis's samples received and logged as
//! [`crate::run`] logs one axis's.
//!
//! Samples: synchronous streaming asks `smpl` of every axis in turn, axis 0 first (in
//! lockstep a `smpl` of axis 0 runs the board's tick, the others answer that tick's sample);
//! asynchronous streaming takes the board's ASYNC samples and sorts them by their axis index.
//! The run ends at the experiments' duration (every axis to the longest), or at the first
//! sample that carries a fault on any axis: the board's stage supervisor then stops and locks
//! every axis, so the stage's run is over; [`StageRun::fault_axis`] says which axis faulted.

use crate::run::{FaultEvent, HostRun, ModelSource, RunOptions, Streaming};
use crate::{Client, HostError, wire_trajectory};
use pneubench_core::supervisor::FaultCode;
use pneubench_core::{RigParameters, SignalChain};
use pneubench_experiment::{OwnedTrajectory, Resolved};
use pneubench_link::Link;
use pneubench_protocol::{EVERY_AXIS, StreamMode, WireError, WireSample, WireTrajectory};

/// A finished run of several axes.
#[derive(Debug, Clone, PartialEq)]
pub struct StageRun {
    /// One run per axis, axis 0 first (the axis index is the position).
    pub axes: Vec<HostRun>,
    /// The axis whose fault ended the run, if one did.
    pub fault_axis: Option<u8>,
}

/// Checks that the board has `axes` axes and that none has a fault latched; stops them all.
fn check_axes<L: Link>(
    client: &mut Client<L>,
    axes: usize,
) -> Result<Vec<pneubench_protocol::BoardInfo>, HostError> {
    client.ping()?;
    let first = client.info(0)?;
    if usize::from(first.axes) < axes {
        return Err(HostError::Unsupported(format!(
            "the run has {axes} axes and the board {}: give it a config of {axes} [[axes]] (pneubench board --config)",
            first.axes
        )));
    }
    let mut infos = Vec::with_capacity(axes);
    for axis in 0..axes as u8 {
        let info = client.info(axis)?;
        client.stop(axis)?;
        let status = client.status(axis)?;
        if status.fault != FaultCode::None {
            return Err(HostError::Unsupported(format!(
                "a fault is latched on axis {axis} of the board: {}; clear it first",
                pneubench_protocol::fault::Described(status.fault)
            )));
        }
        infos.push(info);
    }
    Ok(infos)
}

/// Configures axis `axis` from `experiment`: the law, its gains and model, the estimator, the
/// bias, the pressure loop, the predictor (its preview, move profile and landing, and the mass,
/// friction and dead-time estimates), the linear baselines' gains and the trajectory (what
/// [`crate::run_with`] sends for axis 0, and the view for its runs); returns the trajectory as
/// the board holds it and the law's model used.
pub fn configure<L: Link>(
    client: &mut Client<L>,
    axis: u8,
    experiment: &Resolved,
    model: ModelSource,
) -> Result<(OwnedTrajectory, pneubench_core::control::LawModel), HostError> {
    let law = &experiment.law;
    let model = match model {
        ModelSource::Experiment => law.model,
        ModelSource::Board => client.default_model(axis)?,
    };
    client.set_scheme(axis, law.scheme)?;
    client.set_gains(axis, &law.gains)?;
    client.set_model(axis, &model)?;
    client.set_estimator(axis, &experiment.estimator)?;
    client.set_bias(axis, experiment.bias.as_ref())?;
    client.set_pressure_loop(axis, experiment.pressure_loop.as_ref())?;
    client.set_predictor(axis, &experiment.predictor)?;
    client.set_preview(axis, experiment.predictor.preview_s)?;
    client.set_move_profile(axis, &experiment.predictor)?;
    client.set_landing(axis, &experiment.predictor)?;
    client.set_estimates(
        axis,
        &experiment.predictor,
        &experiment.dead_time,
        experiment.period_s,
    )?;
    client.set_linear_gains(axis, &experiment.linear.gains)?;
    let trajectory = wire_trajectory(&experiment.trajectory);
    match &trajectory {
        OwnedTrajectory::Points(points) => client.load_point_list(axis, points)?,
        other => {
            let wire = WireTrajectory::from_core(&other.as_core()).expect("a step or a sine");
            client.set_trajectory(axis, wire)?;
        }
    }
    Ok((trajectory, model))
}

/// Runs axis `i` of the board on `experiments[i]`, every axis together. All experiments must
/// share one control period (the board has one loop).
pub fn run_axes<L: Link>(
    client: &mut Client<L>,
    experiments: &[Resolved],
    options: &RunOptions,
) -> Result<StageRun, HostError> {
    let n = experiments.len();
    if n == 0 || n > 255 {
        return Err(HostError::Unsupported(format!("{n} axes: 1 to 255")));
    }
    let period = experiments[0].period_s;
    if let Some(i) = experiments.iter().position(|e| e.period_s != period) {
        return Err(HostError::Unsupported(format!(
            "axis {i} runs at {} Hz and axis 0 at {} Hz: one board has one control rate",
            1.0 / experiments[i].period_s,
            1.0 / period
        )));
    }
    let infos = check_axes(client, n)?;
    if options.reset {
        for axis in 0..n as u8 {
            client.reset(axis)?;
        }
    }
    let period_s = client.set_rate_hz(1.0 / period)?;
    let mut setups = Vec::with_capacity(n);
    for (axis, experiment) in experiments.iter().enumerate() {
        setups.push(configure(client, axis as u8, experiment, options.model)?);
    }
    let (mode, decimation) = match options.streaming {
        Streaming::Synchronous => (StreamMode::Synchronous, 1u16),
        Streaming::Asynchronous { decimation } => (StreamMode::Asynchronous, decimation.max(1)),
    };
    client.set_stream(mode, decimation)?;
    client.clear_async();
    let dropped_before = client.dropped_async();
    start_every_axis(client, n as u8)?;
    let last_tick = experiments.iter().map(|e| e.periods).max().unwrap_or(0);
    let received = match receive(client, options, n, last_tick, decimation) {
        Err(HostError::Cancelled) => return Err(crate::run::stop_cancelled(client, n as u8)),
        other => other?,
    };
    for axis in 0..n as u8 {
        client.stop(axis)?;
    }
    client.set_stream(StreamMode::Off, 1)?;
    let dropped = client.dropped_async() - dropped_before;
    let mut axes = Vec::with_capacity(n);
    for (axis, (mut samples, (duplicated, reordered))) in received.samples.into_iter().enumerate() {
        let experiment = &experiments[axis];
        let info = &infos[axis];
        let counts_per_m = info.counts_per_m().unwrap_or(1e6);
        let rig = RigParameters {
            max_pressure_pa: f64::from(info.max_pressure_pa),
            ..RigParameters::THESIS
        };
        let chain = SignalChain::new(&rig);
        let (trajectory, model) = &setups[axis];
        samples.sort_by_key(|s| s.tick);
        let own_end = experiment.periods.min(last_tick);
        samples.retain(|s| u64::from(s.tick) <= own_end);
        let fault = received
            .fault
            .filter(|(a, _)| usize::from(*a) == axis)
            .map(|(_, f)| f);
        let end = received
            .fault
            .map_or(own_end, |(_, f)| u64::from(f.tick).min(own_end));
        let expected = (0..=end).step_by(usize::from(decimation)).count() as u64;
        let lost = expected.saturating_sub(samples.len() as u64);
        let (trace, metrics) = crate::run::logged(
            &samples,
            (period_s, counts_per_m, &chain),
            trajectory,
            experiment,
        );
        axes.push(HostRun {
            trace,
            metrics,
            lost,
            duplicated,
            reordered,
            dropped: if axis == 0 { dropped } else { 0 },
            fault,
            period_s,
            model: *model,
        });
    }
    Ok(StageRun {
        axes,
        fault_axis: received.fault.map(|(a, _)| a),
    })
}

/// Starts axes `0..n` in one control period ([`EVERY_AXIS`]), so that every axis's run begins
/// on the same tick; a board that does not know that index (`NoSuchAxis`) gets one `strt`
/// per axis, and its loop may tick between them. One axis: its own `strt`.
fn start_every_axis<L: Link>(client: &mut Client<L>, n: u8) -> Result<(), HostError> {
    if n > 1 {
        match client.start(EVERY_AXIS) {
            Err(HostError::Refused {
                error: WireError::NoSuchAxis,
                ..
            }) => {}
            other => return other,
        }
    }
    for axis in 0..n {
        client.start(axis)?;
    }
    Ok(())
}

/// Samples per axis with (duplicated, reordered), and the first fault (axis, event).
struct Received {
    samples: Vec<(Vec<WireSample>, (u64, u64))>,
    fault: Option<(u8, FaultEvent)>,
}

/// Receives every axis's samples through `last_tick`, or to the first faulted one.
fn receive<L: Link>(
    client: &mut Client<L>,
    options: &RunOptions,
    n: usize,
    last_tick: u64,
    decimation: u16,
) -> Result<Received, HostError> {
    let mut out: Vec<(Vec<WireSample>, (u64, u64))> =
        (0..n).map(|_| (Vec::new(), (0, 0))).collect();
    let mut seen = vec![vec![false; last_tick as usize + 1]; n];
    let mut newest: Vec<Option<u32>> = vec![None; n];
    let mut stall = crate::run::Stall::new(client);
    let done = |newest: &[Option<u32>]| {
        newest
            .iter()
            .all(|t| t.is_some_and(|t| u64::from(t) + u64::from(decimation) > last_tick))
    };
    // Synchronous: rounds of every axis; a round whose samples show no axis running ends it
    // (the stage stopped: nothing more will come).
    let mut next_axis = 0usize;
    let mut idle_round = true;
    let streaming = options.streaming;
    while !done(&newest) {
        if options.cancelled() {
            return Err(HostError::Cancelled);
        }
        stall.check(newest.iter().flatten().max().copied(), last_tick)?;
        let sample = match streaming {
            Streaming::Synchronous => {
                let axis = next_axis as u8;
                next_axis = (next_axis + 1) % n;
                let sample = client.sample(axis)?;
                if sample.is_running() || sample.is_faulted() {
                    idle_round = false;
                }
                if next_axis == 0 {
                    if idle_round && newest.iter().any(Option::is_some) {
                        break;
                    }
                    idle_round = true;
                }
                Some(sample)
            }
            Streaming::Asynchronous { .. } => client.next_sample(stall.limit)?,
        };
        let Some(sample) = sample else {
            return Err(HostError::NoReply {
                rpc: "smpl (stream)".into(),
                attempts: 1,
                timeout_ms: stall.limit.as_millis(),
            });
        };
        let axis = usize::from(sample.axis);
        if axis >= n || (!sample.is_running() && !sample.is_faulted()) {
            continue;
        }
        let tick = sample.tick;
        if u64::from(tick) > last_tick {
            newest[axis] = Some(tick);
            continue;
        }
        let (samples, (duplicated, reordered)) = &mut out[axis];
        if seen[axis][tick as usize] {
            *duplicated += 1;
            continue;
        }
        seen[axis][tick as usize] = true;
        if newest[axis].is_some_and(|t| tick < t) {
            *reordered += 1;
        } else {
            newest[axis] = Some(tick);
        }
        samples.push(sample);
        stall.progressed();
        if sample.is_faulted() {
            return Ok(Received {
                samples: out,
                fault: Some((
                    sample.axis,
                    FaultEvent {
                        code: sample.fault,
                        tick,
                    },
                )),
            });
        }
    }
    Ok(Received {
        samples: out,
        fault: None,
    })
}
