//! One evaluation: a run set on the lab's streaming runner (parallel over runs, results in run
//! order), and what the model gives for each observation.

use super::targets::RunSet;
use crate::campaign::CampaignError;
use crate::runner::RunOptions;
use pneubench_sim::config::TrajectoryKind;
use pneubench_sim::{Metrics, TraceRow};
use serde::Serialize;
use std::sync::atomic::AtomicBool;

/// The sine RMS window starts this long after the start (fixed before looking at any result:
/// it leaves out the convergence from the 29.21 mm initial error), s.
pub const SINE_WINDOW_START_S: f64 = 2.0;

/// INCH per mm.
const INCH_PER_MM: f64 = 1.0 / 25.4;

/// What the model gives for one observation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Modelled {
    /// Final position (mean over the settle window), inches.
    pub ss_inch: Option<f64>,
    /// First time within the band, s.
    pub first_time_in_band_s: Option<f64>,
    /// Whether the run ends within the band (`time_to_band_s` defined: from some time on it
    /// stays within the band to the end).
    pub ends_in_band: bool,
    /// Largest excursion past the target, mm (`None` for a sine).
    pub overshoot_mm: Option<f64>,
    /// RMS error from [`SINE_WINDOW_START_S`] to the end, mm (sines only).
    pub rms_window_mm: Option<f64>,
    /// RMS error over the whole run, mm (sines only).
    pub rms_whole_mm: Option<f64>,
    /// The supervisor's latched fault (`none` without one).
    pub fault: String,
}

/// RMS of the error over the rows with `t_s >= start`, mm.
pub fn rms_from(rows: &[TraceRow], start_s: f64) -> Option<f64> {
    let mut sum = 0.0;
    let mut n = 0usize;
    for row in rows.iter().filter(|r| r.t_s >= start_s) {
        sum += row.error_m * row.error_m;
        n += 1;
    }
    (n > 0).then(|| (sum / n as f64).sqrt() * 1000.0)
}

fn modelled(metrics: &Metrics, rows: &[TraceRow], sine: bool) -> Modelled {
    Modelled {
        ss_inch: metrics.ss_position_mm.map(|mm| mm * INCH_PER_MM),
        first_time_in_band_s: metrics.first_time_in_band_s,
        ends_in_band: metrics.time_to_band_s.is_some(),
        overshoot_mm: metrics.overshoot_mm,
        rms_window_mm: if sine {
            rms_from(rows, SINE_WINDOW_START_S)
        } else {
            None
        },
        rms_whole_mm: if sine { rms_from(rows, 0.0) } else { None },
        fault: metrics.fault.clone(),
    }
}

/// Runs the set on `threads` workers; one [`Modelled`] per observation, in order. Sines keep
/// their trace for the RMS windows; every other trace is dropped as soon as it is made.
pub fn evaluate(
    set: &RunSet,
    threads: usize,
    cancel: &AtomicBool,
) -> Result<Vec<Modelled>, CampaignError> {
    let runs = &set.campaign.runs;
    let sine = |index: usize| runs[index].config.trajectory.kind == TrajectoryKind::Sine;
    let mut by_run: Vec<Option<Modelled>> = vec![None; runs.len()];
    let options = RunOptions {
        traces: None,
        keep_trace: &sine,
        cancel,
        threads,
        progress: &|| {},
    };
    set.campaign.run_streaming(&options, |finished| {
        let is_sine = sine(finished.index);
        by_run[finished.index] = Some(modelled(
            &finished.outcome.metrics,
            &finished.outcome.trace.rows,
            is_sine,
        ));
        Ok(())
    })?;
    set.observations
        .iter()
        .map(|(_, index)| {
            by_run[*index].clone().ok_or_else(|| CampaignError::Write {
                path: "<calibrate>".into(),
                cause: format!("run {} gave no result", runs[*index].id),
            })
        })
        .collect()
}
