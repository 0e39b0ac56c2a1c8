//! Metrics of a stage: several axes run together, each with its own trace and metrics.
//!
//! - `worst_final_error_mm`: the largest of the axes' `final_abs_error_mm` (the mean absolute
//!   error over the settle window, `pneubench_sim::metrics`).
//! - `arrivals_s`: each axis's arrival, the time of the first row after which its position
//!   stays within its band (`band_mm`) of its final reference point `r_i(T)` (for a step the
//!   `time_to_band_s`, to the row; for a point list the arrival at its end, where
//!   `time_to_band_s` would measure tracking of the moving reference); `None` when the last
//!   row is outside.
//! - `arrival_spread_s`: the largest minus the smallest arrival over the axes that move (whose
//!   final reference point is farther than their band from where they started; an axis that
//!   holds arrives by definition and is left out); `None` when a moving axis never arrives, or
//!   fewer than two axes move.
//! - `max_path_deviation_mm`: the largest distance, over the ticks the axes share, of the axis
//!   positions `q(t)` (one coordinate per axis, mm) from the straight line from where they
//!   started to where they were sent, the references' last point `r(T)`, in axis space (the
//!   start of an axis is its reference's first point if its reference moves, a point list's
//!   planned start, else its first position `q_i(0)`, a step from rest)
//!   (for a stage of orthogonal unit axes that is the stage frame's distance; the straight line
//!   of a coordinated move, or of steps that all start at once). `None` when the references
//!   themselves leave that line (a sine on one axis, steps at different times: more than 1 um
//!   from it), when no axis is sent anywhere, or when the traces share no tick.
//!
//! A straight-line distance `|r - ((r . d) / (d . d)) d|` with `r = q - r(0)`, `d = r(T) -
//! r(0)`: exact, no fit.

use pneubench_sim::{Metrics, TraceRow};
use serde::Serialize;

/// A reference farther than this from its own line (m) is not a straight-line move.
const LINE_TOLERANCE_M: f64 = 1e-6;

/// Metrics of a stage of several axes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageMetrics {
    /// Axes.
    pub axes: usize,
    /// Each axis's final absolute error, mm, axis 0 first.
    pub final_errors_mm: Vec<f64>,
    /// Each axis's arrival at its final reference point, s (`None`: not there at the end).
    pub arrivals_s: Vec<Option<f64>>,
    /// The largest final absolute error, mm.
    pub worst_final_error_mm: f64,
    /// The spread of the moving axes' arrival times, s.
    pub arrival_spread_s: Option<f64>,
    /// The largest distance of the axis positions from the references' straight line, mm.
    pub max_path_deviation_mm: Option<f64>,
}

fn distance_from_line(p: &[f64], a: &[f64], d: &[f64]) -> f64 {
    let r: Vec<f64> = p.iter().zip(a).map(|(p, a)| p - a).collect();
    let dd: f64 = d.iter().map(|v| v * v).sum();
    let along = r.iter().zip(d).map(|(r, d)| r * d).sum::<f64>() / dd;
    r.iter()
        .zip(d)
        .map(|(r, d)| (r - along * d).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The stage's metrics from every axis's trace and metrics, axis 0 first.
pub fn stage_metrics(traces: &[&[TraceRow]], metrics: &[&Metrics]) -> StageMetrics {
    let bands: Vec<f64> = metrics.iter().map(|m| m.band_mm).collect();
    let arrivals = traces
        .iter()
        .zip(&bands)
        .map(|(rows, band)| arrival_s(rows, band * 1e-3))
        .collect();
    stage_metrics_of(
        traces,
        metrics.iter().map(|m| m.final_abs_error_mm).collect(),
        arrivals,
        &bands,
    )
}

/// The first row's time after which `x_m` stays within `band_m` of the last reference point.
pub fn arrival_s(rows: &[TraceRow], band_m: f64) -> Option<f64> {
    let target = rows.last()?.x_ref_m;
    match rows.iter().rposition(|r| (r.x_m - target).abs() > band_m) {
        None => rows.first().map(|r| r.t_s),
        Some(last) => rows.get(last + 1).map(|r| r.t_s),
    }
}

/// [`stage_metrics`] from each axis's final absolute error (mm), arrival (s) and band (mm).
pub fn stage_metrics_of(
    traces: &[&[TraceRow]],
    final_errors_mm: Vec<f64>,
    arrivals_s: Vec<Option<f64>>,
    bands_mm: &[f64],
) -> StageMetrics {
    let worst_final_error_mm = final_errors_mm.iter().copied().fold(0.0, f64::max);
    let moving: Vec<usize> = traces
        .iter()
        .enumerate()
        .filter(|(i, rows)| match (rows.first(), rows.last()) {
            (Some(first), Some(last)) => {
                (last.x_ref_m - first.x_m).abs() * 1e3 > bands_mm.get(*i).copied().unwrap_or(0.0)
            }
            _ => false,
        })
        .map(|(i, _)| i)
        .collect();
    let arrival_spread_s = if moving.len() < 2 {
        None
    } else {
        let times: Option<Vec<f64>> = moving.iter().map(|&i| arrivals_s[i]).collect();
        times.map(|t| {
            t.iter().copied().fold(f64::MIN, f64::max) - t.iter().copied().fold(f64::MAX, f64::min)
        })
    };
    StageMetrics {
        axes: traces.len(),
        final_errors_mm,
        arrivals_s,
        worst_final_error_mm,
        arrival_spread_s,
        max_path_deviation_mm: path_deviation_mm(traces),
    }
}

fn path_deviation_mm(traces: &[&[TraceRow]]) -> Option<f64> {
    let ticks = traces.iter().map(|rows| rows.len()).min()?;
    if ticks == 0 {
        return None;
    }
    let at = |k: usize, f: fn(&TraceRow) -> f64| -> Vec<f64> {
        traces.iter().map(|rows| f(&rows[k])).collect()
    };
    let end = at(ticks - 1, |r| r.x_ref_m);
    let start: Vec<f64> = traces
        .iter()
        .zip(&end)
        .map(|(rows, e)| {
            let first = &rows[0];
            if (first.x_ref_m - e).abs() > LINE_TOLERANCE_M {
                first.x_ref_m
            } else {
                first.x_m
            }
        })
        .collect();
    let d: Vec<f64> = end.iter().zip(&start).map(|(e, s)| e - s).collect();
    if d.iter().all(|v| v.abs() <= LINE_TOLERANCE_M) {
        return None;
    }
    let mut worst: f64 = 0.0;
    for k in 0..ticks {
        if distance_from_line(&at(k, |r| r.x_ref_m), &start, &d) > LINE_TOLERANCE_M {
            return None;
        }
        worst = worst.max(distance_from_line(&at(k, |r| r.x_m), &start, &d));
    }
    Some(worst * 1e3)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(x_ref_m: f64, x_m: f64) -> TraceRow {
        TraceRow {
            x_ref_m,
            x_m,
            ..TraceRow::default()
        }
    }

    #[test]
    fn the_distance_from_the_line_is_exact() {
        // Two axes from (0, 0) to (3, 4) mm; the point (3, 0) mm is 2.4 mm from that line.
        let a = [row(0.0, 0.0), row(0.003, 0.003), row(0.003, 0.003)];
        let b = [row(0.0, 0.0), row(0.004, 0.0), row(0.004, 0.004)];
        let s = stage_metrics_of(&[&a, &b], vec![0.0; 2], vec![None; 2], &[0.1; 2]);
        assert!(
            (s.max_path_deviation_mm.unwrap() - 2.4).abs() < 1e-9,
            "{s:?}"
        );
        // A reference off its own line: no straight-line move, no deviation.
        let c = [row(0.0, 0.0), row(0.0, 0.0), row(0.004, 0.004)];
        let s = stage_metrics_of(&[&a, &c], vec![0.0; 2], vec![None; 2], &[0.1; 2]);
        assert_eq!(s.max_path_deviation_mm, None);
        // Steps that start at once from (0, 0): the line to their targets (3, 4) mm.
        let a = [row(0.003, 0.0), row(0.003, 0.003)];
        let b = [row(0.004, 0.0), row(0.004, 0.0)];
        let s = stage_metrics_of(&[&a, &b], vec![0.0; 2], vec![None; 2], &[0.1; 2]);
        assert!(
            (s.max_path_deviation_mm.unwrap() - 2.4).abs() < 1e-9,
            "{s:?}"
        );
        // Nothing sent anywhere.
        let still = [row(0.002, 0.002), row(0.002, 0.002)];
        let s = stage_metrics_of(&[&still, &still], vec![0.0; 2], vec![None; 2], &[0.1; 2]);
        assert_eq!(s.max_path_deviation_mm, None);
    }

    #[test]
    fn arrival_is_the_last_entry_into_the_band_of_the_final_point() {
        let rows: Vec<TraceRow> = [(0.0, 0.0), (0.5, 0.9), (1.0, 1.0), (1.2, 1.0), (1.0, 1.0)]
            .iter()
            .enumerate()
            .map(|(k, &(x, r))| TraceRow {
                t_s: k as f64,
                x_m: x * 1e-3,
                x_ref_m: r * 1e-3,
                ..TraceRow::default()
            })
            .collect();
        // Out of the 0.1 mm band of 1.0 mm at t = 3 (1.2 mm): arrived at t = 4.
        assert_eq!(arrival_s(&rows, 1e-4), Some(4.0));
        assert_eq!(arrival_s(&rows, 3e-4), Some(2.0));
        assert_eq!(arrival_s(&rows[..4], 1e-4), None);
    }

    #[test]
    fn arrivals_and_final_errors_over_the_moving_axes() {
        let moving = [row(0.0, 0.0), row(0.01, 0.01)];
        let still = [row(0.02, 0.02), row(0.02, 0.02)];
        let s = stage_metrics_of(
            &[&moving, &moving, &still],
            vec![0.01, 0.03, 0.0],
            vec![Some(0.5), Some(0.52), None],
            &[0.1; 3],
        );
        assert!((s.arrival_spread_s.unwrap() - 0.02).abs() < 1e-12);
        assert_eq!(s.worst_final_error_mm, 0.03);
        // A moving axis that never arrives: no spread.
        let s = stage_metrics_of(
            &[&moving, &moving],
            vec![0.0; 2],
            vec![Some(0.5), None],
            &[0.1; 2],
        );
        assert_eq!(s.arrival_spread_s, None);
    }
}
