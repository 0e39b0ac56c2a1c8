//! # pneubench-py
//!
//! The native module `pneubench._native` of the Python package `pneubench` (built by maturin
//! from the repository's `pyproject.toml`; the package itself is `python/pneubench`). A thin
//! layer over `pneubench-sim` and `pneubench-lab`: it converts configs from Python objects,
//! results to numpy arrays and errors to Python exceptions, and has no logic of its own.
//!
//! - Errors: a bad config raises `ConfigError` (a `ValueError`) with the message the CLI prints
//!   after `error: `; other failures raise `RunError` (a `RuntimeError`); a panic anywhere below
//!   is caught here and raised as `InternalError` (a `RuntimeError`), never unwinding into
//!   the interpreter.
//! - Long calls release the GIL while they compute and check for signals between batches of
//!   runs, so Ctrl-C raises `KeyboardInterrupt`.

mod campaign;
mod convert;
mod host;
mod pyser;
mod tune;

use pneubench_sim::Experiment;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use std::time::Instant;

pyo3::create_exception!(
    pneubench,
    ConfigError,
    pyo3::exceptions::PyValueError,
    "A config (or campaign) could not be used: the message is the CLI's, naming the file or \
     origin, the key and what is accepted."
);
pyo3::create_exception!(
    pneubench,
    RunError,
    pyo3::exceptions::PyRuntimeError,
    "A run, a campaign or a fit failed for another reason than its config (I/O, bad logs)."
);
pyo3::create_exception!(
    pneubench,
    InternalError,
    pyo3::exceptions::PyRuntimeError,
    "pneubench itself failed (a panic caught at the boundary): a bug to report."
);

/// Runs `f`, turning a panic into `InternalError`.
fn guarded<T>(f: impl FnOnce() -> T) -> PyResult<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|cause| {
        let why = cause
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| cause.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown cause".into());
        InternalError::new_err(format!("pneubench panicked: {why}"))
    })
}

/// A validated config, kept so the effective config is written only when asked for.
#[pyclass(module = "pneubench._native", frozen)]
struct EffectiveConfig {
    config: pneubench_sim::Config,
}

#[pymethods]
impl EffectiveConfig {
    /// The effective config as TOML (every resolved value), as `simulate` writes config.toml.
    fn toml(&self) -> PyResult<String> {
        guarded(|| self.config.effective().to_toml_string())
    }
}

fn experiment_of(
    value: &Bound<'_, PyAny>,
    seed: Option<u64>,
    inline: Option<&str>,
) -> PyResult<(pneubench_sim::Config, Experiment)> {
    let mut loaded = convert::load(value, inline)?;
    if let Some(seed) = seed {
        loaded.config.run.seed = seed;
    }
    let experiment = guarded(|| Experiment::from_config(&loaded.config, &loaded.origin))?
        .map_err(|e| ConfigError::new_err(e.to_string()))?;
    Ok((loaded.config, experiment))
}

/// simulate(config, seed=None) -> (trace, metrics, effective_config, run_time_s)
///
/// One run on the simulated rig. `config` is a dict (sections as dicts), a TOML string, a path
/// or a list of paths (merged key by key, later over earlier); `seed` replaces `[run] seed`.
/// Returns the trace (column name to numpy array), the metrics (a dict, the keys of
/// metrics.json), the effective config, the run's own time in seconds (without the
/// conversions) and, where continuous mode fell back to the fixed step although the
/// Rosenbrock integrator was asked for, the warning that says why
/// (`Experiment::continuous_fixed_step_warning`; the package warns with it), else `None`.
#[pyfunction]
#[pyo3(signature = (config, seed=None))]
#[allow(
    clippy::type_complexity,
    reason = "the tuple the Python wrapper unpacks"
)]
fn simulate<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    seed: Option<u64>,
) -> PyResult<(
    Bound<'py, PyDict>,
    Bound<'py, PyAny>,
    EffectiveConfig,
    f64,
    Option<String>,
)> {
    let (config, experiment) = experiment_of(config, seed, None)?;
    let (outcome, seconds) = timed(py, || experiment.simulate())?;
    let trace = convert::trace_dict(py, &outcome.trace)?;
    let metrics = pyser::to_py(py, &outcome.metrics)?;
    let fixed_step = experiment.continuous_fixed_step_warning();
    Ok((
        trace,
        metrics,
        EffectiveConfig { config },
        seconds,
        fixed_step,
    ))
}

/// Why a config has no state grid ([`Experiment::solve_states`]).
fn no_state_grid() -> PyErr {
    RunError::new_err(
        "solve takes continuous mode on its Rosenbrock path (`[run] control = \"continuous\"`, \
         `continuous_integrator = \"rosenbrock\"`, a valve and chambers that path integrates: \
         README \"How the plant is integrated\"); simulate runs every other config",
    )
}

/// `f` with the GIL released and a panic caught ([`guarded`]), and its own wall time, s.
fn timed<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<(T, f64)> {
    py.detach(|| {
        guarded(|| {
            let started = Instant::now();
            let out = f();
            (out, started.elapsed().as_secs_f64())
        })
    })
}

/// The state grid of a run ([`Experiment::solve_states`]) as a dict of numpy arrays, or
/// the error that says why the config has none.
fn state_dict<'py>(
    py: Python<'py>,
    grid: Option<pneubench_sim::StateGrid>,
) -> PyResult<Bound<'py, PyDict>> {
    let Some(grid) = grid else {
        return Err(no_state_grid());
    };
    let dict = PyDict::new(py);
    dict.set_item("t_s", numpy::PyArray1::from_vec(py, grid.t_s))?;
    dict.set_item("x_m", numpy::PyArray1::from_vec(py, grid.x_m))?;
    dict.set_item("v_mps", numpy::PyArray1::from_vec(py, grid.v_mps))?;
    Ok(dict)
}

/// solve(config, seed=None) -> (dict, float)
///
/// The closed loop's true position and velocity at every control period and nothing else
/// (continuous mode's Rosenbrock path; no trace, no metrics), the GIL released, and the
/// solve's own time in seconds.
#[pyfunction]
#[pyo3(signature = (config, seed=None))]
fn solve<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    seed: Option<u64>,
) -> PyResult<(Bound<'py, PyDict>, f64)> {
    let (_, experiment) = experiment_of(config, seed, None)?;
    let (grid, seconds) = timed(py, || experiment.solve_states())?;
    Ok((state_dict(py, grid)?, seconds))
}

/// _solve_prepared(prepared) -> float
///
/// [`solve`] of a prepared experiment, its grid dropped: returns the solve's own time in
/// seconds (the benchmark's counterpart of a peer ODE solver's call, `bench/peers.py`).
#[pyfunction(name = "_solve_prepared")]
fn solve_prepared(py: Python<'_>, prepared: &Prepared) -> PyResult<f64> {
    match timed(py, || prepared.experiment.solve_states())? {
        (Some(_), seconds) => Ok(seconds),
        (None, _) => Err(no_state_grid()),
    }
}

/// A validated experiment, held for the overhead benchmark (`bench/python_overhead.py`):
/// `_run_prepared` runs it alone, with no conversion on either side of the run.
#[pyclass(module = "pneubench._native", frozen)]
struct Prepared {
    experiment: Experiment,
}

/// _prepare(config, seed=None) -> Prepared
///
/// The config converted and validated as `simulate` does it, not run (for the benchmark).
#[pyfunction(name = "_prepare")]
#[pyo3(signature = (config, seed=None))]
fn prepare(config: &Bound<'_, PyAny>, seed: Option<u64>) -> PyResult<Prepared> {
    let (_, experiment) = experiment_of(config, seed, None)?;
    Ok(Prepared { experiment })
}

/// _run_prepared(prepared) -> float
///
/// The run alone, as `simulate` runs it (the GIL released), its outcome dropped: returns the
/// run's own time in seconds, measured as `simulate` measures it.
#[pyfunction(name = "_run_prepared")]
fn run_prepared(py: Python<'_>, prepared: &Prepared) -> PyResult<f64> {
    // The outcome dropped after the clock stops, as before.
    let (outcome, seconds) = timed(py, || prepared.experiment.simulate())?;
    drop(outcome);
    Ok(seconds)
}

/// A pool of `threads` workers (all cores when `None`).
fn pool(threads: Option<usize>) -> PyResult<rayon::ThreadPool> {
    if threads == Some(0) {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "threads must be at least 1",
        ));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| RunError::new_err(format!("cannot start the worker threads: {e}")))
}

/// Runs `items` on `pool` in batches, the GIL released, checking for signals between batches.
fn run_batches<T: Sync, R: Send>(
    py: Python<'_>,
    pool: &rayon::ThreadPool,
    items: &[T],
    work: impl Fn(&T) -> R + Sync,
) -> PyResult<Vec<R>> {
    let batch = 32 * pool.current_num_threads().max(1);
    let mut results = Vec::with_capacity(items.len());
    for chunk in items.chunks(batch) {
        let done = py.detach(|| {
            guarded(|| pool.install(|| chunk.par_iter().map(&work).collect::<Vec<R>>()))
        })?;
        results.extend(done);
        py.check_signals()?;
    }
    Ok(results)
}

/// simulate_many(configs, threads=None, traces=False) -> (metrics, traces or None)
///
/// Many runs in parallel (each config as for `simulate`; errors name `configs[i]` for a dict
/// or TOML string). Returns the metrics as a dict of arrays by key, in the order of
/// `configs`, and the traces (a list of dicts of arrays) only when `traces` is true.
#[pyfunction]
#[pyo3(signature = (configs, threads=None, traces=false))]
fn simulate_many<'py>(
    py: Python<'py>,
    configs: &Bound<'py, PyAny>,
    threads: Option<usize>,
    traces: bool,
) -> PyResult<(Bound<'py, PyDict>, Option<Bound<'py, PyList>>)> {
    let experiments = configs
        .try_iter()?
        .enumerate()
        .map(|(i, item)| Ok(experiment_of(&item?, None, Some(&format!("configs[{i}]")))?.1))
        .collect::<PyResult<Vec<_>>>()?;
    let pool = pool(threads)?;
    let outcomes = run_batches(py, &pool, &experiments, |experiment| {
        let mut outcome = experiment.simulate();
        if !traces {
            outcome.trace.rows = Vec::new();
        }
        let metrics = serde_json::to_value(&outcome.metrics);
        (outcome.trace, metrics)
    })?;
    let mut values = Vec::with_capacity(outcomes.len());
    for (_, metrics) in &outcomes {
        values.push(
            metrics
                .as_ref()
                .map_err(|e| RunError::new_err(e.to_string()))?,
        );
    }
    let columns = PyDict::new(py);
    if let Some(serde_json::Value::Object(first)) = values.first() {
        for key in first.keys() {
            let column: Vec<&serde_json::Value> = values
                .iter()
                .map(|v| v.get(key).unwrap_or(&serde_json::Value::Null))
                .collect();
            columns.set_item(key, convert::column(py, &column)?)?;
        }
    }
    let traces = if traces {
        let list = PyList::empty(py);
        for (trace, _) in &outcomes {
            list.append(convert::trace_dict(py, trace)?)?;
        }
        Some(list)
    } else {
        None
    };
    Ok((columns, traces))
}

/// The native module of the `pneubench` package.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add_class::<EffectiveConfig>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_many, m)?)?;
    m.add_class::<Prepared>()?;
    m.add_function(wrap_pyfunction!(prepare, m)?)?;
    m.add_function(wrap_pyfunction!(run_prepared, m)?)?;
    m.add_function(wrap_pyfunction!(solve, m)?)?;
    m.add_function(wrap_pyfunction!(solve_prepared, m)?)?;
    m.add_function(wrap_pyfunction!(campaign::campaign, m)?)?;
    m.add_function(wrap_pyfunction!(campaign::identify_fit, m)?)?;
    m.add_function(wrap_pyfunction!(tune::tune, m)?)?;
    m.add_function(wrap_pyfunction!(host::connect, m)?)?;
    m.add_class::<host::Board>()?;
    Ok(())
}
