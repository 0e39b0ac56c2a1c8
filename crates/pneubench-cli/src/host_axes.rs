//! `pneubench host --connect URL run CONFIG.toml --out DIR` where CONFIG has `[[axes]]`: every
//! axis of a board of several axes configured from its own experiment (the shared sections and
//! its `[axes.SECTION]` ones, as `pneubench board --config` reads them), run together
//! (`pneubench_host::run_axes`), and logged axis by axis:
//!
//! - `DIR/axis-N/trace.csv` and `DIR/axis-N/metrics.json`: axis N's, in the single-axis
//!   formats;
//! - `DIR/stage.json`: the axes, the axis whose fault ended the run, each axis's sample
//!   counters, and the stage's metrics (`pneubench_lab::stage`: worst final error, arrival
//!   spread, largest distance from the straight line in axis space).
//!
//! A CONFIG without `[[axes]]` is the single-axis run, its output unchanged.

use crate::output::{Format, Transaction};
use anyhow::Context;
use pneubench_host::{Client, ModelSource, RunOptions, Streaming};
use pneubench_link::Link;
use pneubench_protocol::fault::Described;
use std::path::Path;

/// Whether CONFIG describes several axes (has an `axes` key).
pub fn has_axes(config: &Path) -> bool {
    std::fs::read_to_string(config)
        .ok()
        .and_then(|text| text.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("axes"))
}

/// Whether any `[controller]` of the file (shared or an axis's) sets a model key.
fn sets_model(table: &toml::Table) -> bool {
    let in_controller = |t: &toml::Table| {
        t.get("controller")
            .and_then(toml::Value::as_table)
            .is_some_and(|c| c.keys().any(|k| k.starts_with("model_")))
    };
    let axes = table.get("axes").and_then(toml::Value::as_array);
    in_controller(table)
        || axes.is_some_and(|list| {
            list.iter()
                .filter_map(toml::Value::as_table)
                .any(in_controller)
        })
}

/// Runs every axis of CONFIG on the board and writes DIR.
pub fn run<L: Link>(
    client: &mut Client<L>,
    config: &Path,
    out: &Path,
    format: Format,
    streaming: Streaming,
    url: &str,
) -> anyhow::Result<()> {
    let transaction = Transaction::dir(out)?;
    let experiments = pneubench_board::config::board_experiments_from_path(config)?;
    let table: toml::Table = std::fs::read_to_string(config)?.parse()?;
    let axes_tables = table.get("axes").and_then(toml::Value::as_array);
    let has_plant = table.contains_key("plant")
        || axes_tables.is_some_and(|l| {
            l.iter()
                .filter_map(toml::Value::as_table)
                .any(|t| t.contains_key("plant") || t.contains_key("faults"))
        });
    if has_plant || table.contains_key("faults") {
        eprintln!(
            "warning: {} has [plant] or [[faults]] sections; a board runs on its own rigs, so they are ignored",
            config.display()
        );
    }
    let cancel = crate::host::stop_board_on_interrupt();
    let options = RunOptions {
        model: if sets_model(&table) {
            ModelSource::Experiment
        } else {
            ModelSource::Board
        },
        cancel: Some(cancel.0),
        ..RunOptions::new(streaming)
    };
    let resolved: Vec<_> = experiments.iter().map(|e| e.resolved()).collect();
    let run = cancel
        .check(pneubench_host::run_axes(client, &resolved, &options))
        .with_context(|| format!("running {} on {url}", config.display()))?;
    let traces: Vec<&[pneubench_sim::TraceRow]> =
        run.axes.iter().map(|a| a.trace.rows.as_slice()).collect();
    let metrics: Vec<_> = run.axes.iter().map(|a| &a.metrics).collect();
    let stage = pneubench_lab::stage::stage_metrics(&traces, &metrics);
    for (axis, result) in run.axes.iter().enumerate() {
        let dir = format!("axis-{axis}");
        transaction.create_subdir(&dir)?;
        transaction.write(&format!("{dir}/trace.csv"), &result.trace.to_csv_bytes())?;
        transaction.write(
            &format!("{dir}/metrics.json"),
            (serde_json::to_string_pretty(&result.metrics)? + "\n").as_bytes(),
        )?;
    }
    let counters: Vec<_> = run
        .axes
        .iter()
        .map(|a| {
            serde_json::json!({
                "samples": a.trace.rows.len(),
                "lost": a.lost,
                "duplicated": a.duplicated,
                "reordered": a.reordered,
                "dropped": a.dropped,
                "fault": a.fault.map(|f| f.code.name()),
                "fault_tick": a.fault.map(|f| f.tick),
            })
        })
        .collect();
    let summary = serde_json::json!({
        "axes": run.axes.len(),
        "fault_axis": run.fault_axis,
        "per_axis": counters,
        "stage": stage,
    });
    transaction.write(
        "stage.json",
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    transaction.commit()?;
    if let Some(axis) = run.fault_axis
        && let Some(fault) = run.axes[usize::from(axis)].fault
    {
        eprintln!(
            "fault {} on axis {axis} (tick {}): the board stopped and locked every axis; clear it with `pneubench host --connect {url} clear`",
            Described(fault.code),
            fault.tick
        );
    }
    match format {
        Format::Json => println!("{}", serde_json::to_string(&summary)?),
        Format::Text => {
            for (axis, a) in run.axes.iter().enumerate() {
                let m = &a.metrics;
                println!(
                    "axis {axis}: {} samples ({} lost); time_to_band_s {}; final_abs_error_mm {:.4}",
                    a.trace.rows.len(),
                    a.lost,
                    m.time_to_band_s
                        .map_or("none".into(), |t| format!("{t:.3}")),
                    m.final_abs_error_mm
                );
            }
            let opt =
                |v: Option<f64>, scale: f64| v.map_or("-".into(), |v| format!("{:.4}", v * scale));
            println!(
                "stage: worst final error {:.4} mm; arrival spread {} ms; largest distance from the line {} mm",
                stage.worst_final_error_mm,
                opt(stage.arrival_spread_s, 1e3),
                opt(stage.max_path_deviation_mm, 1.0)
            );
            println!(
                "wrote {}/axis-0 .. axis-{}/trace.csv, metrics.json, stage.json, manifest.json",
                out.display(),
                run.axes.len() - 1
            );
        }
    }
    Ok(())
}
