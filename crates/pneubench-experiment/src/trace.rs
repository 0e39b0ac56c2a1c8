//! The trace: one row per control period, written as `trace.csv`.
//!
//! Columns (SI, unit in the name): `t_s`, `x_ref_m` and `v_ref_mps` (the reference),
//! `x_m` (true piston position), `x_encoder_m` and `encoder_counts` (what the board reads),
//! `v_mps` (true velocity), `v_est_mps` (the estimate the sampled law uses), `error_m`
//! (`x_ref_m - x_encoder_m`, the controller's error), `s` (sliding variable, m/s), `u_n`
//! (commanded force), `p1_cmd_pa`/`p2_cmd_pa` (commanded chamber pressures), `p1_pa`/`p2_pa`
//! (true chamber pressures), `p1_sensor_pa`/`p2_sensor_pa` and `load_cell_n` (sensor readings),
//! `valve1_v`/`valve2_v` (servo-board output voltages), `stuck` (held by static friction) and
//! `saturated` (the force asked for more than the maximum pressure), `lock_engaged` (the lock
//! holds the rod) and `fault_code` (the supervisor's latched fault, 0 for none).
//! The row at time t shows the state at t and the command computed from it.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// One control period.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TraceRow {
    /// Time, s.
    pub t_s: f64,
    /// Reference position, m.
    pub x_ref_m: f64,
    /// Reference velocity, m/s.
    pub v_ref_mps: f64,
    /// True position, m.
    pub x_m: f64,
    /// Encoder position, m.
    pub x_encoder_m: f64,
    /// Encoder count.
    pub encoder_counts: i64,
    /// True velocity, m/s.
    pub v_mps: f64,
    /// Estimated velocity, m/s.
    pub v_est_mps: f64,
    /// Controller error x_ref - x_encoder, m.
    pub error_m: f64,
    /// Sliding variable, m/s.
    pub s: f64,
    /// Commanded force, N.
    pub u_n: f64,
    /// Commanded chamber 1 pressure, Pa.
    pub p1_cmd_pa: f64,
    /// Commanded chamber 2 pressure, Pa.
    pub p2_cmd_pa: f64,
    /// True chamber 1 pressure, Pa.
    pub p1_pa: f64,
    /// True chamber 2 pressure, Pa.
    pub p2_pa: f64,
    /// Chamber 1 sensor reading, Pa.
    pub p1_sensor_pa: f64,
    /// Chamber 2 sensor reading, Pa.
    pub p2_sensor_pa: f64,
    /// Load cell reading, N.
    pub load_cell_n: f64,
    /// Valve 1 board voltage, V.
    pub valve1_v: f64,
    /// Valve 2 board voltage, V.
    pub valve2_v: f64,
    /// Held by static friction.
    pub stuck: bool,
    /// Pressure limit reached.
    pub saturated: bool,
    /// The lock holds the rod.
    pub lock_engaged: bool,
    /// Latched fault code (0 none; see the supervisor's codes).
    pub fault_code: u8,
}

/// A whole run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Rows in time order.
    pub rows: Vec<TraceRow>,
}

/// A trace file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// I/O or CSV error.
    #[error("{path}: {cause}")]
    Csv {
        /// The file.
        path: String,
        /// Why.
        cause: csv::Error,
    },
}

impl Trace {
    /// Writes the trace as CSV with a header row.
    pub fn write_csv(&self, path: &Path) -> Result<(), TraceError> {
        let wrap = |cause| TraceError::Csv {
            path: path.display().to_string(),
            cause,
        };
        let mut writer = csv::Writer::from_path(path).map_err(wrap)?;
        self.write_to(&mut writer).map_err(wrap)?;
        writer.flush().map_err(|e| wrap(e.into()))
    }

    /// Writes the trace as CSV to any writer.
    pub fn write_to<W: std::io::Write>(
        &self,
        writer: &mut csv::Writer<W>,
    ) -> Result<(), csv::Error> {
        for row in &self.rows {
            writer.serialize(row)?;
        }
        Ok(())
    }

    /// Reads a trace written by [`Trace::write_csv`].
    pub fn read_csv(path: &Path) -> Result<Self, TraceError> {
        let wrap = |cause| TraceError::Csv {
            path: path.display().to_string(),
            cause,
        };
        let mut reader = csv::Reader::from_path(path).map_err(wrap)?;
        let rows = reader
            .deserialize()
            .collect::<Result<Vec<TraceRow>, _>>()
            .map_err(wrap)?;
        Ok(Self { rows })
    }
}

/// A CSV writer configured as pneubench writes traces.
pub fn csv_writer<W: std::io::Write>(inner: W) -> csv::Writer<W> {
    csv::WriterBuilder::new().from_writer(inner)
}
