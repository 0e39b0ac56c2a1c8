//! Stage campaigns: cases that move a stage of several axes (one board of up to four axes, as
//! `pneubench board --config` with `[[axes]]` builds it), with per-axis and stage metrics.
//!
//! ```toml
//! name = "diagonal"
//! [stage]                                # the stage: shared sections and [[stage.axes]]
//! run = { duration_s = 2.5 }
//! trajectory = { initial_position_mm = 20.0 }
//! [[stage.axes]]
//! [[stage.axes]]
//! plant = { added_mass_kg = 0.05 }
//! [[cases]]
//! name = "diagonal 40 mm"
//! target_mm = [36.0, 44.0]               # a coordinated move to this point (axis mm)
//! max_speed_mm_s = 40.0                  # default 40
//! [[cases]]
//! name = "steps"                         # no target: each axis's own [trajectory]
//! config = { trajectory = { target_mm = 40.0 } }   # over the stage's shared sections
//! axes = [{}, { trajectory = { target_mm = 30.0 } }]  # over each axis's own, in order
//! ```
//!
//! A case with `target_mm` is a coordinated move (`pneubench_bridge::plan_coordinated`, the
//! rule `pneubench igtl` moves by): from each axis's initial position, every axis on the
//! slowest one's minimum-jerk duration, each axis's trajectory the plan's point list. A case
//! without it runs each axis's own `[trajectory]`. Every case runs on the emulated board of
//! several axes in lockstep through the host (`pneubench_host::run_axes`): the board's one
//! loop ticks every axis, and a fault on one stops and locks them all, as on the bench. Each
//! axis's trace and metrics are those `host run` writes (encoder positions); the stage's are
//! [`crate::stage`]'s. Same file, same results, bit for bit.

use crate::CampaignError;
use crate::stage::{StageMetrics, stage_metrics};
use pneubench_board::{Emulator, Pace};
use pneubench_host::{Client, RunOptions, StageRun, Streaming};
use pneubench_protocol::Framing;
use pneubench_sim::{Experiment, OwnedTrajectory};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// One case as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageCase {
    /// Its name.
    pub name: String,
    /// A coordinated move's target, axis mm, one per axis.
    pub target_mm: Option<Vec<f64>>,
    /// The coordinated move's top speed per axis, mm/s.
    #[serde(default = "default_speed")]
    pub max_speed_mm_s: f64,
    /// Sections over the stage's shared ones.
    #[serde(default)]
    pub config: toml::Table,
    /// Sections over each axis's own, axis 0 first (fewer than the axes: the rest as they
    /// are).
    #[serde(default)]
    pub axes: Vec<toml::Table>,
}

fn default_speed() -> f64 {
    40.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: String,
    stage: toml::Table,
    cases: Vec<StageCase>,
}

/// A loaded stage campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct StageCampaign {
    /// Its name.
    pub name: String,
    /// The cases, each with its axes' experiments (trajectories planned).
    pub cases: Vec<(StageCase, Vec<Experiment>)>,
}

/// One case's results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageCaseResult {
    /// The case.
    pub name: String,
    /// The coordinated move's duration, s (`None`: the axes' own trajectories).
    pub planned_s: Option<f64>,
    /// Each axis's metrics.
    pub axes: Vec<pneubench_sim::Metrics>,
    /// The axis whose fault ended the run.
    pub fault_axis: Option<u8>,
    /// The stage's metrics.
    pub stage: StageMetrics,
}

fn invalid(origin: &str, message: String) -> CampaignError {
    CampaignError::Invalid {
        origin: origin.to_string(),
        message,
    }
}

impl StageCampaign {
    /// Parses a stage campaign; every case's axes are built and planned here, so that errors
    /// come before any run.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, CampaignError> {
        let file: File = toml::from_str(text).map_err(|e| invalid(origin, e.to_string()))?;
        if file.cases.is_empty() {
            return Err(invalid(origin, "no [[cases]]".into()));
        }
        let mut cases = Vec::with_capacity(file.cases.len());
        let mut seen = std::collections::HashSet::new();
        for case in file.cases {
            let here = format!("{origin}, case {:?}", case.name);
            if !seen.insert(case.name.clone()) {
                // Rows of results.csv and the report are told apart by the case name.
                return Err(invalid(&here, "a second case has this name".into()));
            }
            let mut table = file.stage.clone();
            pneubench_sim::config::merge_tables(&mut table, &case.config);
            if let Some(toml::Value::Array(list)) = table.get_mut("axes") {
                if case.axes.len() > list.len() {
                    return Err(invalid(
                        &here,
                        format!(
                            "axes: {} tables for a stage of {} axes",
                            case.axes.len(),
                            list.len()
                        ),
                    ));
                }
                for (entry, over) in list.iter_mut().zip(&case.axes) {
                    if let toml::Value::Table(entry) = entry {
                        pneubench_sim::config::merge_tables(entry, over);
                    }
                }
            }
            let text = toml::to_string(&table).map_err(|e| invalid(&here, e.to_string()))?;
            let mut experiments = pneubench_board::config::board_experiments(&text, &here)
                .map_err(|e| invalid(&here, e.to_string()))?;
            if !table.contains_key("axes") {
                return Err(invalid(&here, "[stage] has no [[stage.axes]]".into()));
            }
            if let Some(target) = &case.target_mm {
                plan(&mut experiments, target, case.max_speed_mm_s, &here)?;
            }
            cases.push((case, experiments));
        }
        Ok(Self {
            name: file.name,
            cases,
        })
    }

    /// Runs every case, in order.
    pub fn run(&self) -> Result<Vec<StageCaseResult>, CampaignError> {
        self.cases
            .iter()
            .map(|(case, experiments)| {
                let run = run_on_board(experiments)
                    .map_err(|e| invalid(&case.name, format!("the run failed: {e}")))?;
                let traces: Vec<&[pneubench_sim::TraceRow]> =
                    run.axes.iter().map(|a| a.trace.rows.as_slice()).collect();
                let metrics: Vec<_> = run.axes.iter().map(|a| &a.metrics).collect();
                let planned_s =
                    case.target_mm
                        .as_ref()
                        .and_then(|_| match &experiments[0].trajectory {
                            OwnedTrajectory::Points(p) => p.last().map(|p| p.t_s),
                            _ => None,
                        });
                Ok(StageCaseResult {
                    name: case.name.clone(),
                    planned_s,
                    stage: stage_metrics(&traces, &metrics),
                    axes: run.axes.into_iter().map(|a| a.metrics).collect(),
                    fault_axis: run.fault_axis,
                })
            })
            .collect()
    }
}

/// Each axis's trajectory: the coordinated plan to `target_mm`.
fn plan(
    experiments: &mut [Experiment],
    target_mm: &[f64],
    speed_mm_s: f64,
    origin: &str,
) -> Result<(), CampaignError> {
    if target_mm.len() != experiments.len() || target_mm.iter().any(|t| !t.is_finite()) {
        return Err(invalid(
            origin,
            format!(
                "target_mm = {target_mm:?}: one finite value per axis ({} axes)",
                experiments.len()
            ),
        ));
    }
    // Within each axis's stroke, as a single axis's `[trajectory] target_mm` must be.
    for (axis, (t, e)) in target_mm.iter().zip(experiments.iter()).enumerate() {
        let stroke_mm = e.plant.rig.stroke_m * 1e3;
        if !(0.0..=stroke_mm).contains(t) {
            return Err(invalid(
                origin,
                format!(
                    "target_mm = {target_mm:?}: axis {axis}'s value {t} is not a position \
                     within its stroke, 0 to {stroke_mm} mm"
                ),
            ));
        }
    }
    if !(speed_mm_s.is_finite() && speed_mm_s > 0.0 && speed_mm_s <= 1000.0) {
        return Err(invalid(
            origin,
            format!("max_speed_mm_s = {speed_mm_s}: a number > 0 and at most 1000"),
        ));
    }
    let from: Vec<f64> = experiments.iter().map(|e| e.initial_position_m).collect();
    let to: Vec<f64> = target_mm.iter().map(|t| t * 1e-3).collect();
    let limits: Vec<(f64, &_)> = experiments
        .iter()
        .map(|e| (speed_mm_s * 1e-3, &e.supervisor))
        .collect();
    let plans = pneubench_bridge::plan_coordinated(&from, &to, &limits)
        .map_err(|(axis, e)| invalid(origin, format!("axis {axis}: {e}")))?;
    for (experiment, plan) in experiments.iter_mut().zip(plans) {
        if plan.duration_s > experiment.duration_s() {
            return Err(invalid(
                origin,
                format!(
                    "the move takes {:.3} s and [run] duration_s is {} s: give it longer",
                    plan.duration_s,
                    experiment.duration_s()
                ),
            ));
        }
        experiment.trajectory = OwnedTrajectory::Points(plan.points);
    }
    Ok(())
}

/// The axes run on an emulated board of several axes, through the host, in lockstep.
fn run_on_board(experiments: &[Experiment]) -> Result<StageRun, String> {
    let framing = Framing::WithDataChecksum;
    let refs: Vec<&Experiment> = experiments.iter().collect();
    let mut board =
        Emulator::with_axes(&refs, framing, Pace::Lockstep).map_err(|e| e.to_string())?;
    let (host_end, mut board_end) = pneubench_link::memory_pair();
    let stop = Arc::new(AtomicBool::new(false));
    let serving = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || board.serve(&mut board_end, &stop))
    };
    let mut client = Client::new(host_end, framing);
    // An in-memory link loses nothing: wait rather than resend on a loaded machine.
    client.timeout = std::time::Duration::from_secs(30);
    let resolved: Vec<_> = experiments.iter().map(Experiment::resolved).collect();
    let run = pneubench_host::run_axes(
        &mut client,
        &resolved,
        &RunOptions::new(Streaming::Synchronous),
    );
    stop.store(true, Ordering::Relaxed);
    drop(client);
    let _ = serving.join();
    run.map_err(|e| e.to_string())
}

fn opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or(String::new(), |v| format!("{:.digits$}", v * scale))
}

/// `results.csv`: one row per case and axis (its metrics), then the case's stage metrics on
/// every row of the case.
pub fn results_csv(results: &[StageCaseResult]) -> String {
    let mut out = String::from(
        "case,axis,time_to_band_s,final_abs_error_mm,overshoot_mm,fault,stage_worst_final_error_mm,stage_arrival_spread_s,stage_max_path_deviation_mm,stage_fault_axis\n",
    );
    for r in results {
        for (axis, m) in r.axes.iter().enumerate() {
            out += &format!(
                "{},{axis},{},{},{},{},{},{},{},{}\n",
                r.name.replace(',', ";"),
                opt(m.time_to_band_s, 1.0, 6),
                m.final_abs_error_mm,
                opt(m.overshoot_mm, 1.0, 6),
                m.fault,
                r.stage.worst_final_error_mm,
                opt(r.stage.arrival_spread_s, 1.0, 6),
                opt(r.stage.max_path_deviation_mm, 1.0, 6),
                r.fault_axis.map_or(String::new(), |a| a.to_string()),
            );
        }
    }
    out
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The stage table of a report: one row per case (worst final error, arrival spread, largest
/// distance from the line, each axis's final error and arrival), as an HTML `<table>`.
pub fn stage_table_html(results: &[StageCaseResult]) -> String {
    let mut out = String::from(
        "<table>\n<tr><th>case</th><th>planned s</th><th>worst final error mm</th><th>arrival spread ms</th><th>max distance from the line mm</th><th>per axis: final error mm / arrival s</th><th>fault</th></tr>\n",
    );
    for r in results {
        let per_axis: Vec<String> = r
            .axes
            .iter()
            .enumerate()
            .map(|(i, m)| {
                format!(
                    "{i}: {:.4} / {}",
                    m.final_abs_error_mm,
                    opt(m.time_to_band_s, 1.0, 3)
                )
            })
            .collect();
        let fault = r.fault_axis.map_or("none".to_string(), |a| {
            format!("{} on axis {a}", r.axes[usize::from(a)].fault)
        });
        out += &format!(
            "<tr><td>{}</td><td>{}</td><td>{:.4}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(&r.name),
            opt(r.planned_s, 1.0, 3),
            r.stage.worst_final_error_mm,
            opt(r.stage.arrival_spread_s, 1e3, 1),
            opt(r.stage.max_path_deviation_mm, 1.0, 4),
            escape(&per_axis.join("; ")),
            escape(&fault)
        );
    }
    out + "</table>\n"
}

/// A self-contained HTML report of a stage campaign: its table.
pub fn report_html(name: &str, results: &[StageCaseResult]) -> String {
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{0}</title>\n<style>table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:2px 6px}}</style></head>\n<body><h1>Stage campaign {0}</h1>\n<p>Each case on the emulated board of several axes in lockstep; per-axis metrics from the encoder; arrival spread over the axes that move; distance from the straight line from the start to the references' last point, in axis space.</p>\n{1}</body></html>\n",
        escape(name),
        stage_table_html(results)
    )
}
