//! `campaign` and `identify_fit`: the CLI's `pneubench campaign` and `pneubench identify fit`
//! through the same library calls, with results as arrays by column.

use crate::{ConfigError, RunError, convert, guarded, pool, run_batches};
use pneubench_lab::campaign::{CampaignError, ResultsKind};
use pneubench_lab::report::{ReportInfo, render, utc_now};
use pneubench_lab::{Campaign, RunResult};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};

fn campaign_error(e: CampaignError) -> PyErr {
    match e {
        CampaignError::Write { .. } => RunError::new_err(e.to_string()),
        _ => ConfigError::new_err(e.to_string()),
    }
}

fn io_error(what: &str, path: &Path, e: impl std::fmt::Display) -> PyErr {
    RunError::new_err(format!("cannot {what} {}: {e}", path.display()))
}

/// Writes through a temporary file and a rename, as the CLI does.
fn write_atomically(path: &Path, bytes: &[u8]) -> PyResult<()> {
    let temporary = path.with_extension("partial");
    std::fs::write(&temporary, bytes).map_err(|e| io_error("write", &temporary, e))?;
    std::fs::rename(&temporary, path).map_err(|e| io_error("move into place", path, e))
}

/// campaign(name_or_path, out=None, threads=None) -> dict
///
/// Runs a built-in campaign (`thesis`, `faults`, ...) or a campaign file, as `pneubench
/// campaign` does, and returns its results (the columns of results.csv) as arrays by column.
/// With `out`, also writes results.csv, results.json, report.html and runs/*.csv there.
#[pyfunction]
#[pyo3(signature = (name_or_path, out=None, threads=None))]
pub fn campaign<'py>(
    py: Python<'py>,
    name_or_path: PathBuf,
    out: Option<PathBuf>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let name = name_or_path.display().to_string();
    let campaign = guarded(|| Campaign::load(&name))?.map_err(campaign_error)?;
    let runs_dir = out.as_ref().map(|out| out.join("runs"));
    if let Some(dir) = &runs_dir {
        std::fs::create_dir_all(dir).map_err(|e| io_error("create directory", dir, e))?;
    }
    let pool = pool(threads)?;
    // One run at a time through the library's own loop, so signals are checked between
    // batches; results come back in run order.
    let singles: Vec<Campaign> = campaign
        .runs
        .iter()
        .map(|spec| Campaign {
            runs: vec![spec.clone()],
            ..campaign_shell(&campaign)
        })
        .collect();
    let done = run_batches(py, &pool, &singles, |single| {
        single.run(runs_dir.as_deref(), &|| ())
    })?;
    let mut results: Vec<RunResult> = Vec::with_capacity(done.len());
    for result in done {
        results.extend(result.map_err(campaign_error)?);
    }
    let faults = campaign.results == ResultsKind::Faults;
    let csv = guarded(|| {
        if faults {
            pneubench_lab::faults::to_csv(&results)
        } else {
            pneubench_lab::results::to_csv(&results)
        }
    })?
    .map_err(|e| RunError::new_err(format!("cannot format the results: {e}")))?;
    if let Some(out) = &out {
        write_atomically(&out.join("results.csv"), &csv)?;
        let json = guarded(|| pneubench_lab::results::to_json(&campaign, &results))?
            .map_err(|e| RunError::new_err(format!("cannot format the results: {e}")))?;
        // As the CLI's streamed results.json: no newline after the closing brace.
        write_atomically(&out.join("results.json"), json.as_bytes())?;
        let info = ReportInfo {
            command: format!("pneubench.campaign({name:?}, out={:?})", out.display()),
            date: utc_now(),
        };
        let html = guarded(|| render(&campaign, &results, &info))?;
        write_atomically(&out.join("report.html"), html.as_bytes())?;
    }
    convert::csv_columns(py, &csv)
}

/// The campaign without its runs (its cases, tables and kind of results).
fn campaign_shell(campaign: &Campaign) -> Campaign {
    Campaign {
        name: campaign.name.clone(),
        title: campaign.title.clone(),
        cases: Vec::new(),
        tables: Vec::new(),
        results: campaign.results,
        runs: Vec::new(),
    }
}

/// identify_fit(dir) -> dict
///
/// Fits the logs of a directory written by `pneubench identify run`, as `pneubench identify
/// fit DIR --format json` does, and returns the estimates as a dict.
#[pyfunction]
pub fn identify_fit<'py>(py: Python<'py>, dir: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    use pneubench_lab::identify;
    let estimates = py
        .detach(|| {
            guarded(|| {
                let (manifest, logs) = identify::read(&dir)?;
                identify::fit(&manifest, &logs)
            })
        })?
        .map_err(|e| RunError::new_err(e.to_string()))?;
    let value = serde_json::to_value(&estimates).map_err(|e| RunError::new_err(e.to_string()))?;
    convert::to_py(py, &value)
}
