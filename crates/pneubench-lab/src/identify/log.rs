//! The logs: what each experiment recorded (one CSV per run), the manifest `experiments.toml`
//! that says what each log is and the cylinder's geometry, and their reading and writing.
//!
//! Reading checks what the fits need: the columns by name (a missing one is named), every
//! value finite and within its plausibility bound ([`COLUMN_BOUNDS`]: the file, row, column,
//! value and bound are named), and time increasing.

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
    /// A short command pulse from vent, piston held ([`super::pulse_test`]).
    VentPulse,
}

/// The largest magnitude each log column may hold, in its unit: times up to 1e7 s (four
/// months), pressures (commands and sensors, Pa gauge) up to 1e8 Pa (the largest pressure a
/// config accepts, `max_pressure_pa`), positions up to 10 m (the longest stroke a config
/// accepts), encoder counts up to 1e15. A value past its bound is no measurement of a
/// pneumatic cylinder (a unit slip, a corrupted file) and would fit to a `[plant]` section no
/// config accepts.
pub const COLUMN_BOUNDS: [(&str, f64); 7] = [
    ("t_s", 1.0e7),
    ("command1_pa", 1.0e8),
    ("command2_pa", 1.0e8),
    ("p1_sensor_pa", 1.0e8),
    ("p2_sensor_pa", 1.0e8),
    ("encoder_counts", 1.0e15),
    ("x_m", 10.0),
];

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

/// Writes the manifest and the logs into `dir`, which must exist: it is not created here, so a
/// directory that an interrupted writer removed stays removed.
pub fn write(dir: &Path, manifest: &Manifest, logs: &[Log]) -> Result<(), IdentifyError> {
    let io = io_error;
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
    let manifest = manifest_from_str(&text, &path.display().to_string())?;
    let mut logs = Vec::new();
    for spec in &manifest.logs {
        let path = dir.join(&spec.file);
        let file = std::fs::File::open(&path).map_err(|e| io(&path, &e))?;
        logs.push(log_from_reader(spec, file, &path.display().to_string())?);
    }
    Ok((manifest, logs))
}

/// Parses the text of an `experiments.toml`; `origin` (a path) names it in errors.
///
/// The geometry is checked: a finite bore diameter over 0 and a finite rod diameter of 0 or more
/// and under the bore (the fits divide by both chambers' areas).
pub fn manifest_from_str(text: &str, origin: &str) -> Result<Manifest, IdentifyError> {
    let manifest: Manifest = toml::from_str(text).map_err(|e| IdentifyError::Io {
        path: origin.to_string(),
        cause: e.to_string(),
    })?;
    let (bore, rod) = (manifest.bore_diameter_m, manifest.rod_diameter_m);
    let why = if !(bore.is_finite() && bore > 0.0) {
        Some(format!(
            "bore_diameter_m = {bore}: must be a finite number over 0 (m)"
        ))
    } else if !(rod.is_finite() && rod >= 0.0 && rod < bore) {
        Some(format!(
            "rod_diameter_m = {rod}: must be a finite number from 0 up to under bore_diameter_m = {bore} (m)"
        ))
    } else {
        None
    };
    match why {
        Some(why) => Err(IdentifyError::BadLog {
            file: origin.to_string(),
            why,
        }),
        None => Ok(manifest),
    }
}

/// Reads one log's CSV from `reader`, described by `spec`; `origin` (a path) names it in
/// errors. Checks the columns by name and every value finite.
pub fn log_from_reader<R: std::io::Read>(
    spec: &LogSpec,
    reader: R,
    origin: &str,
) -> Result<Log, IdentifyError> {
    let bad = |why: String| IdentifyError::BadLog {
        file: origin.to_string(),
        why,
    };
    let io = |e: &dyn std::fmt::Display| IdentifyError::Io {
        path: origin.to_string(),
        cause: e.to_string(),
    };
    let mut reader = csv::Reader::from_reader(reader);
    let headers = reader.headers().map_err(|e| io(&e))?.clone();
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
        let columns = [
            row.t_s,
            row.command1_pa,
            row.command2_pa,
            row.p1_sensor_pa,
            row.p2_sensor_pa,
            row.encoder_counts as f64,
            row.x_m,
        ];
        for ((column, bound), value) in COLUMN_BOUNDS.iter().zip(columns) {
            if value.abs() > *bound {
                return Err(bad(format!(
                    "row {}: {column} = {value:e} is past its plausibility bound |{column}| <= \
                     {bound:e} (no measurement of a pneumatic cylinder: a unit slip or a \
                     corrupted file?)",
                    line + 2
                )));
            }
        }
        if let Some(last) = rows.last().map(|r: &LogRow| r.t_s)
            && row.t_s <= last
        {
            return Err(bad(format!(
                "row {}: t_s = {} does not follow the previous row's {last}; the fit needs \
                 time increasing from row to row",
                line + 2,
                row.t_s
            )));
        }
        rows.push(row);
    }
    Ok(Log {
        spec: spec.clone(),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MANIFEST: &str = "bore_diameter_m = 0.0093\nrod_diameter_m = 0.003175\n\n[[logs]]\nfile = \"a.csv\"\nkind = \"ramp\"\nchamber = 1\n";

    #[test]
    fn time_must_increase_from_row_to_row() {
        let spec = manifest_from_str(MANIFEST, "experiments.toml")
            .unwrap()
            .logs[0]
            .clone();
        let header = "t_s,command1_pa,command2_pa,p1_sensor_pa,p2_sensor_pa,encoder_counts,x_m\n";
        let good = format!("{header}0.0,0,0,0,0,0,0.0\n0.001,0,0,0,0,0,0.0\n");
        assert!(log_from_reader(&spec, good.as_bytes(), "a.csv").is_ok());
        let constant = format!("{header}0.5,0,0,0,0,0,0.0\n0.5,0,0,0,0,0,0.0\n");
        let message = log_from_reader(&spec, constant.as_bytes(), "a.csv")
            .expect_err("a constant time column is refused")
            .to_string();
        assert!(
            message.contains("a.csv") && message.contains("row 3"),
            "{message}"
        );
    }

    #[test]
    fn manifest_geometry_must_be_finite_and_positive() {
        assert!(manifest_from_str(MANIFEST, "experiments.toml").is_ok());
        for (key, bad) in [
            ("bore_diameter_m = 0.0093", "bore_diameter_m = nan"),
            ("bore_diameter_m = 0.0093", "bore_diameter_m = -0.0093"),
            ("bore_diameter_m = 0.0093", "bore_diameter_m = 0.0"),
            ("rod_diameter_m = 0.003175", "rod_diameter_m = inf"),
            ("rod_diameter_m = 0.003175", "rod_diameter_m = -0.001"),
            ("rod_diameter_m = 0.003175", "rod_diameter_m = 0.01"),
        ] {
            let text = MANIFEST.replace(key, bad);
            match manifest_from_str(&text, "experiments.toml") {
                Err(IdentifyError::BadLog { file, why }) => {
                    assert_eq!(file, "experiments.toml");
                    assert!(why.contains(bad.split(' ').next().unwrap()), "{why}");
                }
                other => panic!("{bad}: {other:?}"),
            }
        }
    }

    #[test]
    fn a_log_reads_from_bytes_and_names_a_missing_column() {
        let spec = manifest_from_str(MANIFEST, "m").unwrap().logs[0].clone();
        let csv = "t_s,command1_pa,command2_pa,p1_sensor_pa,p2_sensor_pa,encoder_counts,x_m\n0.0,1,2,3,4,5,0.001\n";
        let log = log_from_reader(&spec, csv.as_bytes(), "a.csv").unwrap();
        assert_eq!(log.rows.len(), 1);
        assert_eq!(log.rows[0].encoder_counts, 5);
        let err = log_from_reader(&spec, "t_s,x_m\n0,0\n".as_bytes(), "a.csv").unwrap_err();
        assert!(format!("{err:?}").contains("command1_pa"), "{err:?}");
        let nan = csv.replace("0.001", "NaN");
        assert!(log_from_reader(&spec, nan.as_bytes(), "a.csv").is_err());
    }

    /// A value past its column's plausibility bound is refused with the file, row, column,
    /// value and bound; one at the bound is read.
    #[test]
    fn implausible_values_are_refused_by_column() {
        let spec = manifest_from_str(MANIFEST, "m").unwrap().logs[0].clone();
        let header = "t_s,command1_pa,command2_pa,p1_sensor_pa,p2_sensor_pa,encoder_counts,x_m\n";
        let row = |values: [&str; 7]| format!("{header}0.0,0,0,0,0,0,0.0\n{}\n", values.join(","));
        let fine = ["0.001", "0", "0", "0", "0", "0", "0.0"];
        assert!(log_from_reader(&spec, row(fine).as_bytes(), "a.csv").is_ok());
        let mut at_bound = fine;
        at_bound[3] = "1e8";
        assert!(log_from_reader(&spec, row(at_bound).as_bytes(), "a.csv").is_ok());
        for (i, value, column) in [
            (3, "1e300", "p1_sensor_pa"),
            (4, "-2e8", "p2_sensor_pa"),
            (1, "1e9", "command1_pa"),
            (6, "11", "x_m"),
            (5, "10000000000000000", "encoder_counts"),
            (0, "1e8", "t_s"),
        ] {
            let mut values = fine;
            values[i] = value;
            let message = log_from_reader(&spec, row(values).as_bytes(), "a.csv")
                .expect_err(value)
                .to_string();
            for part in ["a.csv", "row 3", column, "plausibility bound"] {
                assert!(message.contains(part), "{value}: {message}");
            }
        }
    }
}
