//! The board thread: the one owner of the host's [`Client`]. It takes controls from a bounded
//! queue, receives every sample of a run at full rate (kept for `trace.csv`), and hands the
//! page a display-decimated batch every [`BATCH`] through a broadcast channel that never
//! blocks it (a slow browser loses batches; the server counts them).

use crate::snapshot::{Gains, Lateness, LivePoint, Snapshot};
use pneubench_core::supervisor::FaultCode;
use pneubench_core::{RigParameters, SignalChain, SlidingModeGains};
use pneubench_host::{Client, FaultEvent, HostError, ModelSource};
use pneubench_link::Link;
use pneubench_protocol::fault::Described;
use pneubench_protocol::{AxisState, BoardStatus, StreamMode, WireSample};
use pneubench_sim::{Experiment, OwnedTrajectory, Trace, TraceRow};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, RecvTimeoutError, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{broadcast, oneshot};

/// The axis the view drives (today's board has one).
const AXIS: u8 = 0;
/// How often the page gets a batch (40 per second).
pub const BATCH: Duration = Duration::from_millis(25);
/// How often the board's status (lateness, fault) is asked.
const STATUS_EVERY: Duration = Duration::from_millis(250);
/// Points per second of run time sent to the page (the log keeps every sample).
pub const DISPLAY_RATE_HZ: f64 = 200.0;

/// A control, validated by the server before it gets here.
#[derive(Debug)]
pub enum Command {
    /// Configure the board from the experiment and start it.
    Start(Box<Experiment>),
    /// Stop the run (the valves vent) and write its trace.
    Stop,
    /// Abort: valves vented, rod lock engaged, fault `aborted` latched.
    Abort,
    /// Clear a latched fault.
    Clear,
    /// Send new gains (already validated as the config is).
    Gains(SlidingModeGains),
    /// Engage (`true`) or release the rod lock.
    Lock(bool),
    /// The process is ending (a signal): stop the run in progress, if any, write it as a
    /// complete set, answer what was done, and serve nothing more.
    Shutdown,
}

/// Where the view's runs go: each run is handed over whole, once, to become one complete
/// output set (the CLI writes it through its output transaction, with a `manifest.json`).
pub trait RunWriter: Send + 'static {
    /// Writes one run's files (`trace.csv`, `metrics.json`: a name and its bytes) as one
    /// set; returns the set's directory, or why it could not be written (then nothing of it
    /// may be left behind).
    fn write_run(&mut self, files: &[(&str, Vec<u8>)]) -> Result<PathBuf, String>;
}

/// A control and where its answer goes.
#[derive(Debug)]
pub struct Job {
    /// The control.
    pub command: Command,
    /// The answer: what was done, or why not.
    pub reply: oneshot::Sender<Result<String, String>>,
}

/// A run in progress.
struct Active {
    experiment: Experiment,
    trajectory: OwnedTrajectory,
    samples: Vec<WireSample>,
    seen: Vec<bool>,
    newest: Option<u32>,
    duplicated: u64,
    reordered: u64,
    fault: Option<FaultEvent>,
    counts_per_m: f64,
    period_s: f64,
    chain: SignalChain,
    dropped_before: u64,
    display_every: u32,
    pending: Vec<LivePoint>,
}

/// The board thread's state.
pub struct Worker<L: Link> {
    client: Client<L>,
    snapshot: Arc<Mutex<Snapshot>>,
    batches: broadcast::Sender<Arc<str>>,
    writer: Box<dyn RunWriter>,
    active: Option<Active>,
}

impl<L: Link> Worker<L> {
    /// A worker over `client`; each run goes to `writer` when it ends.
    pub fn new(
        client: Client<L>,
        snapshot: Arc<Mutex<Snapshot>>,
        batches: broadcast::Sender<Arc<str>>,
        writer: Box<dyn RunWriter>,
    ) -> Self {
        Self {
            client,
            snapshot,
            batches,
            writer,
            active: None,
        }
    }

    /// Serves `jobs` until every sender is gone.
    pub fn run(mut self, jobs: Receiver<Job>) {
        let mut last_batch = Instant::now();
        let mut last_status = Instant::now() - STATUS_EVERY;
        loop {
            // Controls first, without waiting while a run streams.
            let job = if self.active.is_some() {
                match jobs.try_recv() {
                    Ok(job) => Some(job),
                    Err(TryRecvError::Empty) => None,
                    Err(TryRecvError::Disconnected) => return,
                }
            } else {
                match jobs.recv_timeout(BATCH) {
                    Ok(job) => Some(job),
                    Err(RecvTimeoutError::Timeout) => None,
                    Err(RecvTimeoutError::Disconnected) => return,
                }
            };
            if let Some(job) = job {
                if matches!(job.command, Command::Shutdown) {
                    let _ = job.reply.send(Ok(self.shut_down()));
                    return;
                }
                let answer = self.handle(job.command);
                if let Err(why) = &answer {
                    self.snapshot.lock().expect("snapshot").last_error = Some(why.clone());
                }
                let _ = job.reply.send(answer);
            }
            if self.active.is_some() {
                self.receive();
            }
            if last_batch.elapsed() >= BATCH {
                last_batch = Instant::now();
                self.flush();
            }
            if last_status.elapsed() >= STATUS_EVERY {
                last_status = Instant::now();
                self.poll_status();
            }
        }
    }

    /// Ends the run in progress for a process that is ending: the board stopped (the valves
    /// vent), every sample received so far written as a complete set.
    fn shut_down(&mut self) -> String {
        if self.active.is_none() {
            return "no run was in progress".into();
        }
        let stopped = match self.client.stop(AXIS) {
            Ok(()) => "the board stopped",
            Err(_) => "the board did not answer `stop`",
        };
        self.finish(&format!("the run in progress was interrupted ({stopped})"))
    }

    fn handle(&mut self, command: Command) -> Result<String, String> {
        let text = |e: HostError| e.to_string();
        match command {
            Command::Shutdown => Ok(self.shut_down()),
            Command::Start(experiment) => {
                if self.active.is_some() {
                    return Err("a run is in progress; stop it first".into());
                }
                self.start(*experiment).map_err(text)
            }
            Command::Stop => {
                self.client.stop(AXIS).map_err(text)?;
                Ok(self.finish("stopped; the valves vent"))
            }
            Command::Abort => {
                self.client.abort().map_err(text)?;
                Ok(
                    self.finish(
                        "aborted: valves vented, rod lock engaged, fault `aborted` latched",
                    ),
                )
            }
            Command::Clear => match self.client.clear_latched_fault(AXIS).map_err(text)? {
                Some(code) => Ok(format!("cleared fault {}", Described(code))),
                None => Ok("no fault was latched".into()),
            },
            Command::Gains(gains) => {
                self.client.set_gains(AXIS, &gains).map_err(text)?;
                self.snapshot.lock().expect("snapshot").gains = Gains::of(&gains);
                Ok("gains set".into())
            }
            Command::Lock(engaged) => {
                self.client.set_lock(AXIS, engaged).map_err(text)?;
                Ok(if engaged {
                    "rod lock engaged"
                } else {
                    "rod lock released"
                }
                .into())
            }
        }
    }

    /// Configures the board as `pneubench host run` does (the board's own model) and starts.
    fn start(&mut self, experiment: Experiment) -> Result<String, HostError> {
        let client = &mut self.client;
        let info = client.info(AXIS)?;
        client.stop(AXIS)?;
        let board = client.status(AXIS)?;
        if board.fault != FaultCode::None {
            return Err(HostError::Unsupported(format!(
                "a fault is latched on the board: {}; clear it first",
                Described(board.fault)
            )));
        }
        client.reset(AXIS)?;
        let period_s = client.set_rate_hz(1.0 / experiment.period_s)?;
        // The board's own model (the law's model comes from the board, as the view always did).
        let (trajectory, _) =
            pneubench_host::configure(client, AXIS, &experiment.resolved(), ModelSource::Board)?;
        client.set_stream(StreamMode::Asynchronous, 1)?;
        client.clear_async();
        let dropped_before = client.dropped_async();
        client.start(AXIS)?;
        let rig = RigParameters {
            max_pressure_pa: f64::from(info.max_pressure_pa),
            ..RigParameters::THESIS
        };
        let display_every = ((1.0 / period_s) / DISPLAY_RATE_HZ).round().max(1.0) as u32;
        {
            let mut snap = self.snapshot.lock().expect("snapshot");
            snap.begin_run(&experiment, trajectory.kind_name());
        }
        self.active = Some(Active {
            seen: vec![false; experiment.periods as usize + 1],
            samples: Vec::with_capacity(experiment.periods as usize + 1),
            experiment,
            trajectory,
            newest: None,
            duplicated: 0,
            reordered: 0,
            fault: None,
            counts_per_m: info.counts_per_m().unwrap_or(1e6),
            period_s,
            chain: SignalChain::new(&rig),
            dropped_before,
            display_every,
            pending: Vec::new(),
        });
        Ok("started".into())
    }

    /// Takes every sample waiting (up to one batch's time), keeps it, marks the display ones.
    fn receive(&mut self) {
        let deadline = Instant::now() + BATCH;
        while Instant::now() < deadline {
            let sample = match self.client.next_sample(Duration::from_millis(5)) {
                Ok(Some(sample)) => sample,
                Ok(None) => return,
                Err(e) => {
                    self.snapshot.lock().expect("snapshot").last_error = Some(e.to_string());
                    self.finish("the link failed");
                    return;
                }
            };
            let Some(run) = self.active.as_mut() else {
                return;
            };
            if sample.axis != AXIS || (!sample.is_running() && !sample.is_faulted()) {
                continue;
            }
            let tick = sample.tick;
            if u64::from(tick) > run.experiment.periods {
                self.finish("the run reached its duration");
                return;
            }
            if run.seen[tick as usize] {
                run.duplicated += 1;
                continue;
            }
            run.seen[tick as usize] = true;
            if run.newest.is_some_and(|n| tick < n) {
                run.reordered += 1;
            } else {
                run.newest = Some(tick);
            }
            run.samples.push(sample);
            let faulted = sample.is_faulted();
            if tick % run.display_every == 0 || faulted {
                let row = row(&sample, run);
                run.pending.push(LivePoint::of(&row, tick));
            }
            if faulted {
                run.fault = Some(FaultEvent {
                    code: sample.fault,
                    tick,
                });
                let _ = self.client.stop(AXIS);
                self.finish("a fault ended the run");
                return;
            }
            if u64::from(tick) >= run.experiment.periods {
                let _ = self.client.stop(AXIS);
                self.finish("the run reached its duration");
                return;
            }
        }
    }

    /// Sends the pending display points and the counters to the page.
    fn flush(&mut self) {
        let Some(run) = self.active.as_mut() else {
            return;
        };
        let points = std::mem::take(&mut run.pending);
        let mut snap = self.snapshot.lock().expect("snapshot");
        snap.update_counts(
            run.samples.len() as u64,
            lost(run),
            run.duplicated,
            run.reordered,
            self.client.dropped_async() - run.dropped_before,
        );
        if let Some(last) = points.last() {
            snap.last = Some(last.clone());
        }
        drop(snap);
        if !points.is_empty() {
            let json = serde_json::json!({ "points": crate::snapshot::columns(&points) });
            // No receiver is not an error: nobody is watching.
            let _ = self.batches.send(Arc::from(json.to_string()));
        }
    }

    fn poll_status(&mut self) {
        match self.client.status(AXIS) {
            Ok(s) => show_status(&mut self.snapshot.lock().expect("snapshot"), &s),
            Err(e) => {
                let mut snap = self.snapshot.lock().expect("snapshot");
                snap.link_ok = false;
                snap.last_error = Some(e.to_string());
            }
        }
    }

    /// Ends the run in progress (if any): writes its trace and metrics; returns `what`.
    fn finish(&mut self, what: &str) -> String {
        let _ = self.client.set_stream(StreamMode::Off, 1);
        self.flush();
        let Some(mut run) = self.active.take() else {
            return what.to_string();
        };
        run.samples.sort_by_key(|s| s.tick);
        let rows: Vec<TraceRow> = run.samples.iter().map(|s| row(s, &run)).collect();
        let trace = Trace { rows };
        let metrics = pneubench_sim::metrics::compute(
            &trace.rows,
            &run.trajectory,
            run.experiment.initial_position_m,
            &run.experiment.metrics,
        );
        let written = serde_json::to_string_pretty(&metrics)
            .map_err(|e| e.to_string())
            .and_then(|json| {
                let files = [
                    ("trace.csv", trace.to_csv_bytes()),
                    ("metrics.json", (json + "\n").into_bytes()),
                ];
                self.writer.write_run(&files)
            });
        let mut snap = self.snapshot.lock().expect("snapshot");
        snap.update_counts(
            run.samples.len() as u64,
            lost(&run),
            run.duplicated,
            run.reordered,
            self.client.dropped_async() - run.dropped_before,
        );
        snap.running = false;
        snap.ended = Some(what.to_string());
        let received = run.samples.len();
        match written {
            Ok(dir) => {
                snap.trace = Some(dir.join("trace.csv").display().to_string());
                format!(
                    "{what}; wrote {} ({received} samples)",
                    dir.join("trace.csv").display()
                )
            }
            Err(e) => {
                let why = format!("{what}; its {received} samples were not written: {e}");
                snap.last_error = Some(why.clone());
                why
            }
        }
    }
}

/// The board's `stat` answer into the page's status.
pub(crate) fn show_status(snap: &mut Snapshot, s: &BoardStatus) {
    snap.board_state = match s.state {
        AxisState::Idle => "idle",
        AxisState::Running => "running",
        AxisState::Fault => "fault",
    }
    .into();
    snap.board_tick = s.tick;
    snap.fault_code = s.fault as u8;
    snap.fault = match s.fault {
        FaultCode::None => "no fault".into(),
        code => Described(code).to_string(),
    };
    snap.lateness = Lateness {
        p50_us: s.lateness_p50_us,
        p99_us: s.lateness_p99_us,
        max_us: s.lateness_max_us,
        overruns: s.overruns,
    };
    snap.link_ok = true;
}

/// Samples expected up to the newest (or the fault) but not received.
fn lost(run: &Active) -> u64 {
    let last = run
        .fault
        .map(|f| f.tick)
        .or(run.newest)
        .map_or(0, |t| u64::from(t) + 1);
    last.saturating_sub(run.samples.len() as u64)
}

/// One trace row of a sample, as `pneubench host run` logs it.
fn row(s: &WireSample, run: &Active) -> TraceRow {
    pneubench_host::trace_row(
        s,
        run.period_s,
        run.counts_per_m,
        &run.chain,
        &run.trajectory.as_core(),
    )
}
