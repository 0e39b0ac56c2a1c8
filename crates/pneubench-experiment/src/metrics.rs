//! Metrics of a run (SPEC-NOTES section 5), computed on what the board sees: the encoder
//! position (`x_encoder_m`; the true position when the encoder is perfect).
//!
//! - `time_to_band_s`, the thesis's "rise time": the first time after which |error| stays at
//!   or below the band (0.1 mm) to the end of the run; the crossing is interpolated linearly
//!   between the two rows around it. `null` if the error is outside the band at the end.
//! - `first_time_in_band_s`: the first time |error| is within the band (`null` if never).
//! - Set-point moves (step, point list), with `x0` the initial position, `xf` the final
//!   reference and `dir = sign(xf - x0)`:
//!   - `overshoot_mm`: the largest `dir (x - xf)`, at least 0;
//!   - `ss_position_mm`: mean position over the final `settle_window_s`; `sse_mm` its
//!     distance to `xf`;
//!   - `rise_time_10_90_s`, `settling_time_2pct_s`, `overshoot_pct`, `peak_mm` as MATLAB's
//!     `stepinfo` defines them, with the initial value `x0` given explicitly and the final
//!     value `ss_position_mm`.
//!
//!   These are `null` for a sine.
//! - `rms_error_mm`, `max_abs_error_mm`: over `rms_window_s` = [`rms_window_start_s`, end].
//! - `tracking_rms_mm`, `tracking_max_mm`: the RMS and the largest |error| over the rows in
//!   which the reference moves (its velocity `x_d'` at the row's time is not zero: a ramp's or a
//!   point list's moving segments, the whole of a sine); `motion_window_s` the first and last
//!   such row. All three `null` when the reference never moves (a step).
//! - `max_pressure_pa`: the highest true chamber pressure.
//! - `fault`: the supervisor's latched fault by name (`none`, `stroke_limit`, `supply_loss`,
//!   ...), and `fault_time_s` the time of the first row that shows it (`null` without a
//!   fault). A latched fault puts the board in the safe state (both valves vented, the lock
//!   engaged, the fault latched): the metrics after it describe a stopped rig, not the law.
//! - `time_optimal_bound_s`, `air_used_l`: the time-optimal bound of the move and the free air
//!   let into the chambers ([`crate::effort`]); [`compute`] leaves them `null`, the run that
//!   knows the plant fills them in.

use crate::trace::TraceRow;
use crate::trajectory::OwnedTrajectory;
use serde::{Deserialize, Serialize};

/// Metric settings, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricSettings {
    /// Band of `time_to_band_s`, m.
    pub band_m: f64,
    /// Start of the RMS window, s.
    pub rms_window_start_s: f64,
    /// Final window for the steady state, s.
    pub settle_window_s: f64,
}

/// The metrics of one run, as written to `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Trajectory kind (`step`, `sine`, `points`).
    pub trajectory: String,
    /// First time after which |error| stays within the band, s.
    pub time_to_band_s: Option<f64>,
    /// First time |error| is within the band, s.
    pub first_time_in_band_s: Option<f64>,
    /// The band, mm.
    pub band_mm: f64,
    /// Largest excursion past the target in the direction of motion, mm.
    pub overshoot_mm: Option<f64>,
    /// stepinfo overshoot, % of the move.
    pub overshoot_pct: Option<f64>,
    /// stepinfo peak: the position of the largest excursion, mm.
    pub peak_mm: Option<f64>,
    /// Mean position over the final window, mm.
    pub ss_position_mm: Option<f64>,
    /// |ss_position - target|, mm.
    pub sse_mm: Option<f64>,
    /// RMS error over the RMS window, mm.
    pub rms_error_mm: f64,
    /// Largest |error| over the RMS window, mm.
    pub max_abs_error_mm: f64,
    /// 10 to 90 % rise time, s.
    pub rise_time_10_90_s: Option<f64>,
    /// 2 % settling time, s.
    pub settling_time_2pct_s: Option<f64>,
    /// Highest chamber pressure, Pa.
    pub max_pressure_pa: f64,
    /// The RMS window, [start, end] s.
    pub rms_window_s: [f64; 2],
    /// The steady-state window, [start, end] s.
    pub settle_window_s: [f64; 2],
    /// Final |error|, mm.
    pub final_abs_error_mm: f64,
    /// The supervisor's latched fault, by name (`none` without one).
    #[serde(default = "no_fault")]
    pub fault: String,
    /// When the fault latched, s.
    #[serde(default)]
    pub fault_time_s: Option<f64>,
    /// Which plant integrator ran: `exact`, `exact+adaptive`, `adaptive`, `fixed_step`;
    /// in continuous mode `rosenbrock` or `fixed_step_continuous`.
    #[serde(default)]
    pub plant_integrator: String,
    /// Time-optimal bound of the move, s ([`crate::effort`]; `null` for a sine or when not
    /// known).
    #[serde(default)]
    pub time_optimal_bound_s: Option<f64>,
    /// Free air let into the chambers, litres at 101.325 kPa and 20 °C ([`crate::effort`]).
    #[serde(default)]
    pub air_used_l: Option<f64>,
    /// RMS |error| while the reference moves, mm (`null` if it never moves).
    #[serde(default)]
    pub tracking_rms_mm: Option<f64>,
    /// Largest |error| while the reference moves, mm.
    #[serde(default)]
    pub tracking_max_mm: Option<f64>,
    /// First and last row in which the reference moves, [start, end] s.
    #[serde(default)]
    pub motion_window_s: Option<[f64; 2]>,
    /// Where the plant's integrator gave up (the orifice chambers' step budget spent in one
    /// control period): the run stopped there and its figures cover only what ran. Absent
    /// from `metrics.json` when the run finished (every accepted run of the test suite).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_failure: Option<String>,
}

/// The tracking error while the reference moves: (RMS mm, max mm, [first, last] s), or `None`
/// when it never moves.
fn tracking(rows: &[TraceRow], trajectory: &OwnedTrajectory) -> Option<(f64, f64, [f64; 2])> {
    let core = trajectory.as_core();
    let moving: Vec<&TraceRow> = rows
        .iter()
        .filter(|r| core.sample(r.t_s).velocity_mps != 0.0)
        .collect();
    let (first, last) = (moving.first()?, moving.last()?);
    let sum: f64 = moving.iter().map(|r| r.error_m * r.error_m).sum();
    let max = moving.iter().map(|r| r.error_m.abs()).fold(0.0, f64::max);
    Some((
        mm((sum / moving.len() as f64).sqrt()),
        mm(max),
        [first.t_s, last.t_s],
    ))
}

fn no_fault() -> String {
    "none".to_string()
}

fn mm(m: f64) -> f64 {
    m * 1000.0
}

/// The time at which |error| crosses `band` between rows `a` (outside) and `b` (inside).
fn crossing_time(a: &TraceRow, b: &TraceRow, band: f64) -> f64 {
    let (ea, eb) = (a.error_m.abs(), b.error_m.abs());
    if ea <= eb {
        return b.t_s;
    }
    let fraction = ((ea - band) / (ea - eb)).clamp(0.0, 1.0);
    a.t_s + fraction * (b.t_s - a.t_s)
}

/// Computes the metrics of `rows` for `trajectory`, starting at `initial_position_m`.
pub fn compute(
    rows: &[TraceRow],
    trajectory: &OwnedTrajectory,
    initial_position_m: f64,
    settings: &MetricSettings,
) -> Metrics {
    let band = settings.band_m;
    let t_end = rows.last().map_or(0.0, |r| r.t_s);
    let outside = |r: &TraceRow| r.error_m.abs() > band;

    let time_to_band_s = match rows.iter().rposition(outside) {
        None => rows.first().map(|r| r.t_s),
        Some(i) if i + 1 == rows.len() => None,
        Some(i) => Some(crossing_time(&rows[i], &rows[i + 1], band)),
    };
    let first_time_in_band_s = rows.iter().position(|r| !outside(r)).map(|i| {
        if i == 0 {
            rows[0].t_s
        } else {
            crossing_time(&rows[i - 1], &rows[i], band)
        }
    });

    let window_start = settings.rms_window_start_s;
    let window: Vec<&TraceRow> = rows.iter().filter(|r| r.t_s >= window_start).collect();
    let rms_error_mm = if window.is_empty() {
        0.0
    } else {
        mm(
            (window.iter().map(|r| r.error_m * r.error_m).sum::<f64>() / window.len() as f64)
                .sqrt(),
        )
    };
    let max_abs_error_mm = mm(window.iter().map(|r| r.error_m.abs()).fold(0.0, f64::max));
    let max_pressure_pa = rows
        .iter()
        .map(|r| r.p1_pa.max(r.p2_pa))
        .fold(0.0, f64::max);

    let settle_start = (t_end - settings.settle_window_s).max(0.0);
    let settled: Vec<f64> = rows
        .iter()
        .filter(|r| r.t_s >= settle_start)
        .map(|r| r.x_encoder_m)
        .collect();

    let mut metrics = Metrics {
        trajectory: trajectory.kind_name().to_string(),
        time_to_band_s,
        first_time_in_band_s,
        band_mm: mm(band),
        overshoot_mm: None,
        overshoot_pct: None,
        peak_mm: None,
        ss_position_mm: None,
        sse_mm: None,
        rms_error_mm,
        max_abs_error_mm,
        rise_time_10_90_s: None,
        settling_time_2pct_s: None,
        max_pressure_pa,
        rms_window_s: [window_start, t_end],
        settle_window_s: [settle_start, t_end],
        final_abs_error_mm: rows.last().map_or(0.0, |r| mm(r.error_m.abs())),
        fault: no_fault(),
        fault_time_s: None,
        plant_integrator: String::new(),
        time_optimal_bound_s: None,
        air_used_l: None,
        tracking_rms_mm: None,
        tracking_max_mm: None,
        motion_window_s: None,
        plant_failure: None,
    };
    if let Some((rms, max, window)) = tracking(rows, trajectory) {
        metrics.tracking_rms_mm = Some(rms);
        metrics.tracking_max_mm = Some(max);
        metrics.motion_window_s = Some(window);
    }
    if let Some(row) = rows.iter().find(|r| r.fault_code != 0) {
        // A byte that is no fault code (it cannot come from the supervisor) reads as
        // `unknown`, never as `none`.
        metrics.fault = pneubench_core::supervisor::FaultCode::try_from(row.fault_code)
            .map_or("unknown", pneubench_core::supervisor::FaultCode::name)
            .to_string();
        metrics.fault_time_s = Some(row.t_s);
    }

    if trajectory.is_set_point() && !settled.is_empty() {
        let target = trajectory.as_core().final_position_m(t_end);
        let x0 = initial_position_m;
        let dir = if target >= x0 { 1.0 } else { -1.0 };
        let ss = settled.iter().sum::<f64>() / settled.len() as f64;
        let peak = rows
            .iter()
            .map(|r| r.x_encoder_m)
            .fold(x0, |best, x| if dir * (x - best) > 0.0 { x } else { best });
        let overshoot = rows
            .iter()
            .map(|r| dir * (r.x_encoder_m - target))
            .fold(0.0, f64::max);
        metrics.overshoot_mm = Some(mm(overshoot));
        metrics.ss_position_mm = Some(mm(ss));
        metrics.sse_mm = Some(mm((ss - target).abs()));
        metrics.peak_mm = Some(mm(peak));
        let span = ss - x0;
        if span.abs() > 0.0 {
            metrics.overshoot_pct = Some((100.0 * dir * (peak - ss) / span.abs()).max(0.0));
            let crossing = |fraction: f64| {
                let level = x0 + fraction * span;
                rows.iter()
                    .position(|r| dir * (r.x_encoder_m - level) >= 0.0)
                    .map(|i| {
                        if i == 0 {
                            rows[0].t_s
                        } else {
                            let (a, b) = (&rows[i - 1], &rows[i]);
                            let (ya, yb) = (a.x_encoder_m, b.x_encoder_m);
                            if yb == ya {
                                b.t_s
                            } else {
                                a.t_s + (level - ya) / (yb - ya) * (b.t_s - a.t_s)
                            }
                        }
                    })
            };
            if let (Some(t10), Some(t90)) = (crossing(0.1), crossing(0.9)) {
                metrics.rise_time_10_90_s = Some(t90 - t10);
            }
            let tolerance = 0.02 * span.abs();
            metrics.settling_time_2pct_s = match rows
                .iter()
                .rposition(|r| (r.x_encoder_m - ss).abs() > tolerance)
            {
                None => Some(rows[0].t_s),
                Some(i) if i + 1 == rows.len() => None,
                Some(i) => Some(rows[i + 1].t_s),
            };
        }
    }
    metrics
}
