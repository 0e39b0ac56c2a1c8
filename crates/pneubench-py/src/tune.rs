//! `tune`: the CLI's `pneubench tune` through the same library call (`pneubench_lab::tune::
//! Tuner`), with the search's result as Python objects.

use crate::{ConfigError, InternalError, RunError, convert};
use pneubench_lab::tune::{Budget, Tuner};
use pneubench_sim::config::{MAX_CONFIG_BYTES, SchemeName, read_bounded};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Most particles of the swarm (as the CLI).
const MAX_PARTICLES: usize = 10_000;
/// Most iterations of the swarm (as the CLI).
const MAX_ITERATIONS: u64 = 100_000;
/// Most candidates of one tuning (as the CLI).
const MAX_CANDIDATES: u64 = 1_000_000;

/// Unwinds a tuning that Ctrl-C cancelled (without the panic hook's message).
struct Cancelled;

/// A config given as a dict, a TOML string or a path, as TOML text and its origin (the
/// tuner merges it into each case's config, as the CLI gives it the file's text).
fn config_text(value: &Bound<'_, PyAny>) -> PyResult<(String, String)> {
    if let Ok(dict) = value.cast::<PyDict>() {
        let table = convert::table_of(dict, "<dict>", "")?;
        let text = toml::to_string(&table).map_err(|e| ConfigError::new_err(e.to_string()))?;
        return Ok((text, "<dict>".into()));
    }
    if let Ok(text) = value.cast::<PyString>() {
        let text = text.to_cow()?.into_owned();
        let is_path = !text.contains('\n')
            && !text.is_empty()
            && (text.ends_with(".toml") || Path::new(&text).is_file());
        if !is_path {
            return Ok((text, "<inline>".into()));
        }
        return read_path(&PathBuf::from(text));
    }
    if value.hasattr("__fspath__")? {
        return read_path(&value.extract::<PathBuf>()?);
    }
    Err(pyo3::exceptions::PyTypeError::new_err(format!(
        "tune's config is a dict, a TOML string or a path, not {}",
        value.get_type().name()?
    )))
}

fn read_path(path: &Path) -> PyResult<(String, String)> {
    let text = read_bounded(path, MAX_CONFIG_BYTES)
        .map_err(|e| ConfigError::new_err(format!("cannot read config {}: {e}", path.display())))?;
    Ok((text, path.display().to_string()))
}

fn cases_text(cases: Option<PathBuf>) -> PyResult<(String, String)> {
    let Some(path) = cases else {
        return Ok((
            pneubench_lab::tune::ROBUST.to_string(),
            pneubench_lab::tune::ROBUST_NAME.into(),
        ));
    };
    let name = path.to_string_lossy();
    if !path.exists()
        && let Some(text) = pneubench_lab::campaign::builtin(&name)
    {
        return Ok((text.to_string(), name.into_owned()));
    }
    let text = read_bounded(&path, pneubench_lab::campaign::MAX_CAMPAIGN_BYTES)
        .map_err(|e| ConfigError::new_err(format!("cannot read cases {}: {e}", path.display())))?;
    Ok((text, path.display().to_string()))
}

/// The held-out cases as the CLI's `--held-out` takes them: `None` the built-in
/// `tune_held_out`, `"none"` no held-out check, otherwise a campaign file.
fn held_out_text(held_out: Option<PathBuf>) -> PyResult<Option<(String, String)>> {
    match held_out {
        None => Ok(Some((
            pneubench_lab::tune::HELD_OUT.to_string(),
            "tune_held_out".into(),
        ))),
        Some(path) if path.as_os_str() == "none" => Ok(None),
        Some(path) => {
            let text =
                read_bounded(&path, pneubench_lab::campaign::MAX_CAMPAIGN_BYTES).map_err(|e| {
                    ConfigError::new_err(format!(
                        "cannot read held-out cases {}: {e}",
                        path.display()
                    ))
                })?;
            Ok(Some((text, path.display().to_string())))
        }
    }
}

fn scheme_of(name: &str) -> PyResult<SchemeName> {
    let tunable = pneubench_lab::tune::TUNABLE;
    tunable
        .into_iter()
        .find(|s| s.name() == name)
        .ok_or_else(|| {
            let names: Vec<_> = tunable.iter().map(|s| s.name()).collect();
            pyo3::exceptions::PyValueError::new_err(format!(
                "scheme {name:?}: expected one of {}",
                names.join(", ")
            ))
        })
}

fn check_budget(particles: usize, iterations: u64) -> PyResult<()> {
    let bad = |m: String| Err(pyo3::exceptions::PyValueError::new_err(m));
    if !(2..=MAX_PARTICLES).contains(&particles) {
        return bad(format!(
            "particles {particles}: expected 2 to {MAX_PARTICLES}"
        ));
    }
    if iterations > MAX_ITERATIONS {
        return bad(format!(
            "iterations {iterations}: expected at most {MAX_ITERATIONS}"
        ));
    }
    let candidates = (particles as u64).saturating_mul(iterations + 1);
    if candidates > MAX_CANDIDATES {
        return bad(format!(
            "particles {particles} iterations {iterations}: {candidates} candidates, more than \
             the limit of {MAX_CANDIDATES} (each runs every case)"
        ));
    }
    Ok(())
}

/// tune(config, scheme, cases=None, particles=24, iterations=25, seed=1, held_out=None,
///      bounds=None) -> (result, controller_toml, table)
///
/// Tunes `scheme`'s gains on the rig of `config` (a dict, a TOML string or a path) over the
/// case set `cases` (a campaign file, or a built-in's name; default `tune_robust`), as
/// `pneubench tune` does, with the same particle swarm, seed and result. Returns the result
/// as `--format json` prints it (a dict), the `[controller]` section the CLI writes to
/// GAINS.toml, and its table against Table 4.1. `held_out` is the CLI's `--held-out` (`None`:
/// the built-in `tune_held_out`; `"none"`: no held-out check; or a campaign file) and `bounds`
/// its `--bound`s, as `(gain, low, high)` tuples (for psmc and dsmc a gain may be a
/// move-profile key, as the CLI's). The search runs with the GIL released; Ctrl-C
/// stops it with `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (config, scheme, cases=None, particles=24, iterations=25, seed=1, held_out=None, bounds=None))]
#[allow(clippy::too_many_arguments)] // the CLI's options, one argument each
pub fn tune<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    scheme: &str,
    cases: Option<PathBuf>,
    particles: usize,
    iterations: u64,
    seed: u64,
    held_out: Option<PathBuf>,
    bounds: Option<Vec<(String, f64, f64)>>,
) -> PyResult<(Bound<'py, PyAny>, String, String)> {
    let scheme = scheme_of(scheme)?;
    check_budget(particles, iterations)?;
    let (config, config_origin) = config_text(config)?;
    let (cases, cases_origin) = cases_text(cases)?;
    let held_out = held_out_text(held_out)?;
    let bounds = bounds.unwrap_or_default();
    let cancel = AtomicBool::new(false);
    let budget = Budget {
        particles,
        iterations,
        seed,
    };
    let outcome = std::thread::scope(|scope| {
        let search = scope.spawn(|| {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                let progress = || {
                    if cancel.load(Ordering::Relaxed) {
                        std::panic::resume_unwind(Box::new(Cancelled));
                    }
                };
                let mut tuner = Tuner::new(
                    &config,
                    &config_origin,
                    &cases,
                    &cases_origin,
                    scheme,
                    &progress,
                )?;
                if let Some((text, origin)) = &held_out {
                    tuner = tuner.with_held_out(text, origin)?;
                }
                for (gain, low, high) in &bounds {
                    tuner.set_bound(gain, *low, *high)?;
                }
                tuner.tune(budget)
            }))
        });
        while !search.is_finished() {
            py.detach(|| std::thread::sleep(Duration::from_millis(20)));
            if let Err(interrupt) = py.check_signals() {
                cancel.store(true, Ordering::Relaxed);
                let _ = py.detach(|| search.join());
                return Err(interrupt);
            }
        }
        search
            .join()
            .map_err(|_| InternalError::new_err("the tuning thread panicked"))
    })?;
    let result = match outcome {
        Ok(Ok(result)) => result,
        Ok(Err(e)) => return Err(ConfigError::new_err(e.to_string())),
        Err(cause) if cause.is::<Cancelled>() => {
            return Err(pyo3::exceptions::PyKeyboardInterrupt::new_err(()));
        }
        Err(_) => return Err(InternalError::new_err("pneubench panicked while tuning")),
    };
    let value = serde_json::to_value(&result).map_err(|e| RunError::new_err(e.to_string()))?;
    Ok((
        convert::to_py(py, &value)?,
        result.to_controller_toml(),
        result.table(),
    ))
}
