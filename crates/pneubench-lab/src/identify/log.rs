//! The logs: what each experiment recorded (one CSV per run), the manifest `experiments.toml`
//! that says what each log is and the cylinder's geometry, and their reading and writing.
//!
//! Reading checks what the fits need: the columns by name (a missing one is named), and every
//! value finite (the row is named).

use super::IdentifyError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What a log is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogKind {
    /// Valve step, piston held.
    ValveStep,
    /// Valve driven by a pseudo-random binary sequence, piston held.
    ValvePrbs,
    /// Constant pressure.
    ConstantPressure,
    /// Slow force ramp to breakaway.
    Ramp,
}

/// One log's description in `experiments.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogSpec {
    /// File name (CSV) beside `experiments.toml`.
    pub file: String,
    /// What it is.
    pub kind: LogKind,
    /// Chamber driven (1 forward, 2 backward).
    pub chamber: u8,
    /// Step time (valve step), s.
    #[serde(default)]
    pub step_time_s: f64,
}

/// `experiments.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Bore diameter, m.
    pub bore_diameter_m: f64,
    /// Rod diameter, m.
    pub rod_diameter_m: f64,
    /// Logs.
    pub logs: Vec<LogSpec>,
}

/// One row of a log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LogRow {
    /// Time, s.
    pub t_s: f64,
    /// Chamber 1 pressure command, Pa.
    pub command1_pa: f64,
    /// Chamber 2 pressure command, Pa.
    pub command2_pa: f64,
    /// Chamber 1 pressure sensor, Pa.
    pub p1_sensor_pa: f64,
    /// Chamber 2 pressure sensor, Pa.
    pub p2_sensor_pa: f64,
    /// Encoder count.
    pub encoder_counts: i64,
    /// Encoder position, m.
    pub x_m: f64,
}

/// A log and its description.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    /// Description.
    pub spec: LogSpec,
    /// Rows.
    pub rows: Vec<LogRow>,
}

pub(super) fn manifest_of(rig: &pneubench_core::RigParameters, logs: &[Log]) -> Manifest {
    Manifest {
        bore_diameter_m: rig.bore_diameter_m,
        rod_diameter_m: rig.rod_diameter_m,
        logs: logs.iter().map(|l| l.spec.clone()).collect(),
    }
}

fn io_error(path: &Path, cause: &dyn std::fmt::Display) -> IdentifyError {
    IdentifyError::Io {
        path: path.display().to_string(),
        cause: cause.to_string(),
    }
}

/// Writes the manifest and the logs into `dir`.
pub fn write(dir: &Path, manifest: &Manifest, logs: &[Log]) -> Result<(), IdentifyError> {
    let io = io_error;
    std::fs::create_dir_all(dir).map_err(|e| io(dir, &e))?;
    for log in logs {
        let path = dir.join(&log.spec.file);
        let mut writer = csv::Writer::from_path(&path).map_err(|e| io(&path, &e))?;
        for row in &log.rows {
            writer.serialize(row).map_err(|e| io(&path, &e))?;
        }
        writer.flush().map_err(|e| io(&path, &e))?;
    }
    let path = dir.join("experiments.toml");
    let text = toml::to_string(manifest).map_err(|e| io(&path, &e))?;
    std::fs::write(&path, text).map_err(|e| io(&path, &e))
}

/// Reads `dir/experiments.toml` and its logs.
pub fn read(dir: &Path) -> Result<(Manifest, Vec<Log>), IdentifyError> {
    let path = dir.join("experiments.toml");
    let io = io_error;
    let text = std::fs::read_to_string(&path).map_err(|e| io(&path, &e))?;
    let manifest: Manifest = toml::from_str(&text).map_err(|e| io(&path, &e))?;
    let mut logs = Vec::new();
    for spec in &manifest.logs {
        let path = dir.join(&spec.file);
        let bad = |why: String| IdentifyError::BadLog {
            file: path.display().to_string(),
            why,
        };
        let mut reader = csv::Reader::from_path(&path).map_err(|e| io(&path, &e))?;
        let headers = reader.headers().map_err(|e| io(&path, &e))?.clone();
        let needed = [
            "t_s",
            "command1_pa",
            "command2_pa",
            "p1_sensor_pa",
            "p2_sensor_pa",
            "encoder_counts",
            "x_m",
        ];
        let missing: Vec<&str> = needed
            .iter()
            .copied()
            .filter(|c| !headers.iter().any(|h| h == *c))
            .collect();
        if !missing.is_empty() {
            return Err(bad(format!(
                "missing column(s) {}; a log needs {}",
                missing.join(", "),
                needed.join(", ")
            )));
        }
        let mut rows = Vec::new();
        for (line, row) in reader.deserialize::<LogRow>().enumerate() {
            let row = row.map_err(|e| bad(format!("row {}: {e}", line + 2)))?;
            let values = [
                row.t_s,
                row.command1_pa,
                row.command2_pa,
                row.p1_sensor_pa,
                row.p2_sensor_pa,
                row.x_m,
            ];
            if values.iter().any(|v| !v.is_finite()) {
                return Err(bad(format!(
                    "row {}: a value is not a finite number (NaN or infinite); the fit needs finite samples",
                    line + 2
                )));
            }
            rows.push(row);
        }
        logs.push(Log {
            spec: spec.clone(),
            rows,
        });
    }
    Ok((manifest, logs))
}
