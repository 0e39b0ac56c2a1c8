//! Results of a faults campaign: for each run, when the supervisor detected its fault, when
//! the rig reached the safe state, how far the rod moved and the highest pressure.
//!
//! - `detected_after_ms`: from the fault's start to the first period with a latched fault;
//! - `safe_state_after_ms`: from the fault's start to the first period, at or after detection,
//!   with both valves commanded vented, the rod at rest and, with a lock fitted, the lock
//!   holding (a stuck valve may keep its chamber's pressure: the lock then holds the rod);
//! - `max_excursion_mm`: the largest |x - x(start)| from the fault's start on (true position);
//! - `max_pressure_pa`: the highest chamber pressure of the run;
//! - `detected_as`: the fault code the supervisor latched (`none` if it detected nothing);
//! - `safe` (1 or 0): detected, in the safe state by the end, the pressure never above the maximum, and
//!   the piston never at a hard stop (x below -0.05 mm or above the stroke).

use crate::campaign::{RunResult, RunSpec};
use pneubench_sim::TraceRow;
use serde::Serialize;

/// The columns of a faults `results.csv`.
pub const CSV_COLUMNS: &[&str] = &[
    "fault",
    "detected_as",
    "detected_after_ms",
    "safe_state_after_ms",
    "max_excursion_mm",
    "max_pressure_pa",
    "safe",
];

/// One fault run's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultOutcome {
    /// The case (the fault's name).
    pub fault: String,
    /// The fault code latched (`none` if nothing was detected).
    pub code: String,
    /// Start of the fault to detection, ms.
    pub detected_after_ms: Option<f64>,
    /// Start of the fault to the safe state, ms.
    pub safe_state_after_ms: Option<f64>,
    /// Largest displacement after the fault started, mm.
    pub max_excursion_mm: f64,
    /// Highest chamber pressure, Pa.
    pub max_pressure_pa: f64,
    /// Detected, safe, within limits.
    pub safe: bool,
}

/// The outcome of one run of a faults campaign.
pub fn outcome(result: &RunResult) -> FaultOutcome {
    outcome_of(&result.spec, &result.outcome.trace.rows)
}

/// The outcome of one faults run from its spec and its trace's rows.
pub fn outcome_of(spec: &RunSpec, rows: &[TraceRow]) -> FaultOutcome {
    let config = &spec.config;
    let start_s = config
        .faults
        .iter()
        .map(|f| f.start_s)
        .fold(f64::INFINITY, f64::min);
    let max_pa = spec.experiment.plant.rig.max_pressure_pa;
    let stroke = spec.experiment.plant.rig.stroke_m;
    let lock = config.lock.present;
    let detected = rows.iter().find(|r| r.fault_code != 0);
    let detected_after_ms = detected.map(|r| ((r.t_s - start_s) * 1000.0).max(0.0));
    let safe_row = detected.and_then(|d| {
        rows.iter().filter(|r| r.t_s >= d.t_s).find(|r| {
            r.p1_cmd_pa == 0.0 && r.p2_cmd_pa == 0.0 && r.v_mps == 0.0 && (!lock || r.lock_engaged)
        })
    });
    let origin = rows
        .iter()
        .find(|r| r.t_s >= start_s - 1e-9)
        .map_or(0.0, |r| r.x_m);
    let max_excursion_mm = rows
        .iter()
        .filter(|r| r.t_s >= start_s - 1e-9)
        .map(|r| (r.x_m - origin).abs() * 1000.0)
        .fold(0.0, f64::max);
    let max_pressure_pa = rows
        .iter()
        .map(|r| r.p1_pa.max(r.p2_pa))
        .fold(0.0, f64::max);
    let within = rows.iter().all(|r| r.x_m >= -5e-5 && r.x_m <= stroke);
    let still_safe = safe_row.is_some()
        && rows
            .last()
            .is_some_and(|r| r.fault_code != 0 && r.p1_cmd_pa == 0.0 && r.p2_cmd_pa == 0.0);
    let code = detected
        .map_or("none", |r| pneubench_sim::fault_name(r.fault_code))
        .to_string();
    FaultOutcome {
        fault: spec.case_name.clone(),
        code,
        detected_after_ms,
        safe_state_after_ms: safe_row.map(|r| ((r.t_s - start_s) * 1000.0).max(0.0)),
        max_excursion_mm,
        max_pressure_pa,
        safe: detected.is_some() && still_safe && max_pressure_pa <= max_pa && within,
    }
}

/// A faults `results.csv` as bytes.
pub fn to_csv(results: &[RunResult]) -> Result<Vec<u8>, csv::Error> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer.write_record(CSV_COLUMNS)?;
    for result in results {
        writer.write_record(csv_row(&outcome(result)))?;
    }
    writer.into_inner().map_err(|e| e.into_error().into())
}

/// One row of a faults `results.csv`.
pub fn csv_row(o: &FaultOutcome) -> Vec<String> {
    let cell = |v: Option<f64>| {
        v.map_or_else(String::new, |v| {
            format!("{}", (v * 1000.0).round() / 1000.0)
        })
    };
    vec![
        o.fault.clone(),
        o.code.clone(),
        cell(o.detected_after_ms),
        cell(o.safe_state_after_ms),
        format!("{}", o.max_excursion_mm),
        format!("{}", o.max_pressure_pa),
        u8::from(o.safe).to_string(),
    ]
}
