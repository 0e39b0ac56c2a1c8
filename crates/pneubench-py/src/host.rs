//! The host client from Python: `connect(url)` drives a board (the emulated one of `pneubench
//! board`, or a real one) through the CLI's own client and run (`pneubench_host::run_observed`):
//! a run happens on a thread of its own that owns the client, and its samples come back as
//! trace rows in chunks while it streams; the finished run is `host run`'s trace and metrics.

use crate::{RunError, convert};
use pneubench_host::{Client, HostRun, ModelSource, Observer, Progress, RunOptions, Streaming};
use pneubench_link::Link;
use pneubench_protocol::fault::Described;
use pneubench_protocol::{AxisState, Framing, StreamMode, WireSample};
use pneubench_sim::{Trace, TraceRow};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The axis the client drives (today's board has one).
const AXIS: u8 = 0;

type BoardClient = Client<Box<dyn Link>>;

fn host_error(e: pneubench_host::HostError) -> PyErr {
    RunError::new_err(e.to_string())
}

/// A run on its own thread: its rows as they come, the flag that asks it to stop, and at its
/// end the client back.
struct Streamed {
    rows: Receiver<TraceRow>,
    cancel: Arc<AtomicBool>,
    done: JoinHandle<(BoardClient, Result<HostRun, String>)>,
}

impl Streamed {
    /// Asks the run to stop (the board is sent stop at the next sample) and waits for it.
    fn cancel(self) -> std::thread::Result<(BoardClient, Result<HostRun, String>)> {
        self.cancel.store(true, Ordering::SeqCst);
        self.done.join()
    }
}

/// Hands each kept sample's row to the Python side; never waits. Once `cancel` is set, it
/// ends the run: it unwinds out of `run_observed` with [`Cancelled`] (no panic message), and
/// the run's thread stops the board.
struct Rows {
    send: Sender<TraceRow>,
    cancel: Arc<AtomicBool>,
}

/// The payload of the unwind that ends a cancelled run.
struct Cancelled;

impl Observer for Rows {
    fn sample(&mut self, _sample: &WireSample, row: &TraceRow, _progress: &Progress) {
        if self.cancel.load(Ordering::SeqCst) {
            std::panic::resume_unwind(Box::new(Cancelled));
        }
        // A receiver gone (the Python side stopped reading) is not the run's concern.
        let _ = self.send.send(*row);
    }
}

/// Leaves the board safe after a run that did not end as `run_observed` ends one (cancelled,
/// failed or panicked): stop (the valves vent) and the stream off. Returns what failed.
fn make_safe(client: &mut BoardClient) -> Option<String> {
    let stopped = client
        .stop(AXIS)
        .and_then(|()| client.set_stream(StreamMode::Off, 1));
    client.clear_async();
    stopped.err().map(|e| e.to_string())
}

/// The body of a run's thread: the run, and the board made safe if it did not end normally.
fn run_thread(
    mut client: BoardClient,
    run: impl FnOnce(&mut BoardClient) -> Result<HostRun, pneubench_host::HostError>,
) -> (BoardClient, Result<HostRun, String>) {
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(&mut client)));
    let result = match result {
        Ok(Ok(run)) => Ok(run),
        Ok(Err(e)) => {
            let unsafe_left = make_safe(&mut client);
            Err(match unsafe_left {
                None => e.to_string(),
                Some(why) => format!("{e} (and stopping the board failed: {why})"),
            })
        }
        Err(cause) => {
            let what = if cause.is::<Cancelled>() {
                "the run was interrupted"
            } else {
                "pneubench panicked during the run"
            };
            Err(match make_safe(&mut client) {
                None => format!("{what}; the board was stopped"),
                Some(why) => format!("{what}, and stopping the board failed: {why}"),
            })
        }
    };
    (client, result)
}

/// A connection to a board.
#[pyclass(module = "pneubench._native", frozen)]
pub struct Board {
    url: String,
    inner: Mutex<Inner>,
}

/// The client, or the run that holds it.
struct Inner {
    client: Option<BoardClient>,
    streamed: Option<Streamed>,
}

impl Drop for Inner {
    /// A board dropped (garbage-collected) during a run stops that run first.
    fn drop(&mut self) {
        if let Some(streamed) = self.streamed.take() {
            let _ = streamed.cancel();
        }
    }
}

impl Board {
    fn inner(&self) -> PyResult<std::sync::MutexGuard<'_, Inner>> {
        self.inner
            .try_lock()
            .map_err(|_| RunError::new_err("the board is in use by another call"))
    }
}

impl Inner {
    /// The client, once a run in progress has ended (waiting for it, the GIL released).
    fn client(&mut self, py: Python<'_>) -> PyResult<&mut BoardClient> {
        if let Some(streamed) = self.streamed.take() {
            let done = streamed.done;
            let (client, _) = py
                .detach(move || done.join())
                .map_err(|_| crate::InternalError::new_err("the run's thread panicked"))?;
            self.client = Some(client);
        }
        self.client
            .as_mut()
            .ok_or_else(|| RunError::new_err("the board's connection was lost"))
    }
}

#[pymethods]
impl Board {
    /// The board's URL.
    #[getter]
    fn url(&self) -> &str {
        &self.url
    }

    /// Pings the board; returns its namespaces.
    fn ping(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        let mut inner = self.inner()?;
        let client = inner.client(py)?;
        py.detach(|| {
            client.ping()?;
            client.namespaces()
        })
        .map_err(host_error)
    }

    /// The board's state as `pneubench host status` prints it, as a dict.
    fn status<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut inner = self.inner()?;
        let client = inner.client(py)?;
        let s = py.detach(|| client.status(AXIS)).map_err(host_error)?;
        let dict = PyDict::new(py);
        let state = match s.state {
            AxisState::Idle => "idle",
            AxisState::Running => "running",
            AxisState::Fault => "fault",
        };
        dict.set_item("state", state)?;
        dict.set_item("tick", s.tick)?;
        dict.set_item("fault", s.fault.name())?;
        dict.set_item("fault_text", Described(s.fault).to_string())?;
        dict.set_item("fault_code", s.fault as u8)?;
        dict.set_item("fault_tick", s.fault_tick)?;
        dict.set_item("lateness_p50_us", s.lateness_p50_us)?;
        dict.set_item("lateness_p99_us", s.lateness_p99_us)?;
        dict.set_item("lateness_max_us", s.lateness_max_us)?;
        dict.set_item("overruns", s.overruns)?;
        dict.set_item("samples_sent", s.samples_sent)?;
        Ok(dict)
    }

    /// Clears a latched fault; returns its name, or `None` if none was latched.
    fn clear(&self, py: Python<'_>) -> PyResult<Option<String>> {
        let mut inner = self.inner()?;
        let client = inner.client(py)?;
        let code = py
            .detach(|| client.clear_latched_fault(AXIS))
            .map_err(host_error)?;
        Ok(code.map(|c| c.name().to_string()))
    }

    /// Stops a run (the valves vent).
    fn stop(&self, py: Python<'_>) -> PyResult<()> {
        let mut inner = self.inner()?;
        let client = inner.client(py)?;
        py.detach(|| client.stop(AXIS)).map_err(host_error)
    }

    /// Aborts: valves vented, rod lock engaged, fault `aborted` latched.
    fn abort(&self, py: Python<'_>) -> PyResult<()> {
        let mut inner = self.inner()?;
        let client = inner.client(py)?;
        py.detach(|| client.abort()).map_err(host_error)
    }

    /// Resets the axis (the rig back to its initial state).
    fn reset(&self, py: Python<'_>) -> PyResult<()> {
        let mut inner = self.inner()?;
        let client = inner.client(py)?;
        py.detach(|| client.reset(AXIS)).map_err(host_error)
    }

    /// start(config, decimation=1, sync=False)
    ///
    /// Starts a run of `config` as `pneubench host run` does (the axis reset first; the law's
    /// model the config's `model_*` keys, or the board's default model when it sets none) on a
    /// thread of its own. Take its rows with `next_rows`, its result with `finish`.
    #[pyo3(signature = (config, decimation=1, sync=false))]
    fn start(
        &self,
        py: Python<'_>,
        config: &Bound<'_, PyAny>,
        decimation: u16,
        sync: bool,
    ) -> PyResult<()> {
        if decimation == 0 {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "decimation must be at least 1",
            ));
        }
        let (config, experiment) = crate::experiment_of(config, None, None)?;
        let c = &config.controller;
        let model = if c.model_mass_kg.is_none()
            && c.model_viscous_friction_ns_per_m.is_none()
            && c.model_coulomb_friction_n.is_none()
        {
            ModelSource::Board
        } else {
            ModelSource::Experiment
        };
        let streaming = if sync {
            Streaming::Synchronous
        } else {
            Streaming::Asynchronous { decimation }
        };
        let options = RunOptions {
            model,
            ..RunOptions::new(streaming)
        };
        let mut inner = self.inner()?;
        inner.client(py)?;
        let client = inner.client.take().expect("a client");
        let resolved = experiment.resolved();
        let (send, rows) = std::sync::mpsc::channel();
        let cancel = Arc::new(AtomicBool::new(false));
        let observer = Rows {
            send,
            cancel: Arc::clone(&cancel),
        };
        let (spawned, back) = std::sync::mpsc::sync_channel(1);
        let done = std::thread::Builder::new()
            .name("pneubench-py-host-run".into())
            .spawn(move || {
                // The client comes through a channel, so that it is not lost if the spawn fails.
                let client = back
                    .recv()
                    .expect("the client is sent right after the spawn");
                let mut observer = observer;
                run_thread(client, |client| {
                    pneubench_host::run_observed(client, &resolved, &options, &mut observer)
                })
            });
        let done = match done {
            Ok(done) => done,
            Err(e) => {
                inner.client = Some(client);
                return Err(RunError::new_err(format!(
                    "cannot start the run's thread: {e}"
                )));
            }
        };
        spawned
            .send(client)
            .map_err(|_| crate::InternalError::new_err("the run's thread ended at its start"))?;
        inner.streamed = Some(Streamed { rows, cancel, done });
        Ok(())
    }

    /// cancel() -> str or None
    ///
    /// Ends a run in progress: the board is sent stop at its next sample (the valves vent, the
    /// stream is turned off), and the call waits for that (the GIL released). Returns what
    /// happened (`None` when no run was in progress, or it had already ended); the rows not
    /// yet taken are dropped, and `finish` then has nothing to return.
    fn cancel(&self, py: Python<'_>) -> PyResult<Option<String>> {
        let mut inner = self.inner()?;
        let Some(streamed) = inner.streamed.take() else {
            return Ok(None);
        };
        let (client, result) = py
            .detach(move || streamed.cancel())
            .map_err(|_| crate::InternalError::new_err("the run's thread panicked"))?;
        inner.client = Some(client);
        Ok(result.err())
    }

    /// next_rows(max_rows=1000, wait_s=0.1) -> (chunk or None, running)
    ///
    /// The rows received since the last call (up to `max_rows`; waiting up to `wait_s` for the
    /// first, the GIL released, Ctrl-C checked) as a trace dict of numpy arrays, or `None` if
    /// none came; `running` is false once the run has ended and every row was taken.
    #[pyo3(signature = (max_rows=1000, wait_s=0.1))]
    fn next_rows<'py>(
        &self,
        py: Python<'py>,
        max_rows: usize,
        wait_s: f64,
    ) -> PyResult<(Option<Bound<'py, PyDict>>, bool)> {
        let mut inner = self.inner()?;
        let Some(streamed) = inner.streamed.as_mut() else {
            return Ok((None, false));
        };
        let receiver = &mut streamed.rows;
        let deadline = Instant::now() + Duration::from_secs_f64(wait_s.clamp(0.0, 3600.0));
        let mut rows = Vec::new();
        let mut running = true;
        while rows.is_empty() && running {
            let step = deadline
                .saturating_duration_since(Instant::now())
                .min(Duration::from_millis(50));
            let r = &mut *receiver;
            let got = py.detach(move || r.recv_timeout(step));
            match got {
                Ok(row) => {
                    rows.push(row);
                    while rows.len() < max_rows.max(1) {
                        match receiver.try_recv() {
                            Ok(row) => rows.push(row),
                            Err(_) => break,
                        }
                    }
                }
                Err(RecvTimeoutError::Disconnected) => running = false,
                Err(RecvTimeoutError::Timeout) => {
                    py.check_signals()?;
                    if Instant::now() >= deadline {
                        break;
                    }
                }
            }
        }
        if rows.is_empty() {
            return Ok((None, running));
        }
        let chunk = convert::trace_dict(py, &Trace { rows })?;
        Ok((Some(chunk), true))
    }

    /// finish() -> (trace, metrics, counts)
    ///
    /// Waits for the run to end (the GIL released) and returns what `pneubench host run`
    /// writes: the trace (sorted by tick), the metrics, and a dict of `lost`, `duplicated`,
    /// `reordered`, `dropped`, `fault`, `fault_time_s`, `period_s`, `model`.
    fn finish<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        let mut inner = self.inner()?;
        let Some(streamed) = inner.streamed.take() else {
            return Err(RunError::new_err("no run was started"));
        };
        let done = streamed.done;
        let (client, result) = py
            .detach(move || done.join())
            .map_err(|_| crate::InternalError::new_err("the run's thread panicked"))?;
        inner.client = Some(client);
        let run = result.map_err(|e| RunError::new_err(format!("running on {}: {e}", self.url)))?;
        let trace = convert::trace_dict(py, &run.trace)?;
        let metrics = crate::pyser::to_py(py, &run.metrics)?;
        let counts = PyDict::new(py);
        counts.set_item("lost", run.lost)?;
        counts.set_item("duplicated", run.duplicated)?;
        counts.set_item("reordered", run.reordered)?;
        counts.set_item("dropped", run.dropped)?;
        counts.set_item("fault", run.fault.map(|f| f.code.name().to_string()))?;
        counts.set_item("fault_time_s", run.fault_time_s())?;
        counts.set_item("period_s", run.period_s)?;
        let model = PyDict::new(py);
        model.set_item("mass_kg", run.model.mass_kg)?;
        model.set_item(
            "viscous_friction_ns_per_m",
            run.model.viscous_friction_ns_per_m,
        )?;
        model.set_item("coulomb_friction_n", run.model.coulomb_friction_n)?;
        counts.set_item("model", model)?;
        Ok((trace, metrics, counts))
    }
}

/// connect(url, timeout_ms=500, legacy_framing=False) -> Board
///
/// Connects to a board (`tcp://HOST:PORT` or `serial:///dev/ttyX?baud=N`) and pings it.
#[pyfunction]
#[pyo3(signature = (url, timeout_ms=500, legacy_framing=false))]
pub fn connect(
    py: Python<'_>,
    url: &str,
    timeout_ms: u64,
    legacy_framing: bool,
) -> PyResult<Board> {
    let timeout = Duration::from_millis(timeout_ms.max(1));
    let framing = if legacy_framing {
        Framing::Legacy
    } else {
        Framing::WithDataChecksum
    };
    let client = py.detach(|| -> Result<BoardClient, String> {
        let link = pneubench_link::connect(url, timeout).map_err(|e| e.to_string())?;
        let mut client = Client::new(link, framing);
        client.timeout = timeout;
        client.ping().map_err(|e| format!("pinging {url}: {e}"))?;
        Ok(client)
    });
    let client = client.map_err(RunError::new_err)?;
    Ok(Board {
        url: url.to_string(),
        inner: Mutex::new(Inner {
            client: Some(client),
            streamed: None,
        }),
    })
}
