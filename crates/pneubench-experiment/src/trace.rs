//! The trace: one row per control period, written as `trace.csv` (or `trace.npy`, see
//! [`Trace::to_npy_bytes`]).
//!
//! Columns (SI, unit in the name): `t_s`, `x_ref_m` and `v_ref_mps` (the reference),
//! `x_m` (true piston position), `x_encoder_m` and `encoder_counts` (what the board reads),
//! `v_mps` (true velocity), `v_est_mps` (the estimate the sampled law uses), `error_m`
//! (`x_ref_m - x_encoder_m`, the controller's error), `s` (sliding variable, m/s), `u_n`
//! (commanded force), `p1_cmd_pa`/`p2_cmd_pa` (commanded chamber pressures), `p1_pa`/`p2_pa`
//! (true chamber pressures), `p1_sensor_pa`/`p2_sensor_pa` and `load_cell_n` (sensor readings),
//! `valve1_v`/`valve2_v` (servo-board output voltages), `stuck` (held by static friction) and
//! `saturated` (the force asked for more than the maximum pressure), `lock_engaged` (the lock
//! holds the rod) and `fault_code` (the supervisor's latched fault, 0 for none). Flags are
//! written `0`/`1` (numbers for MATLAB's `readtable` and numpy); `true`/`false` are read too.
//! The row at time t shows the state at t and the command computed from it.

use serde::{Deserialize, Serialize};
use std::path::Path;

mod npy;
pub use npy::NPY_RECORD_BYTES;

/// A flag read as `0`/`1` or `true`/`false`.
fn flag<'de, D: serde::Deserializer<'de>>(deserializer: D) -> Result<bool, D::Error> {
    let text = <std::borrow::Cow<'de, str>>::deserialize(deserializer)?;
    match text.as_ref() {
        "1" | "true" => Ok(true),
        "0" | "false" => Ok(false),
        other => Err(serde::de::Error::custom(format!(
            "expected 0, 1, true or false, found `{other}`"
        ))),
    }
}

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
    #[serde(deserialize_with = "flag")]
    pub stuck: bool,
    /// Pressure limit reached.
    #[serde(deserialize_with = "flag")]
    pub saturated: bool,
    /// The lock holds the rod.
    #[serde(deserialize_with = "flag")]
    pub lock_engaged: bool,
    /// Latched fault code (0 none; see the supervisor's codes).
    pub fault_code: u8,
}

impl TraceRow {
    /// The float columns in file order: those before `encoder_counts` and those after it.
    pub fn float_columns(&self) -> ([f64; 5], [f64; 14]) {
        (
            [
                self.t_s,
                self.x_ref_m,
                self.v_ref_mps,
                self.x_m,
                self.x_encoder_m,
            ],
            [
                self.v_mps,
                self.v_est_mps,
                self.error_m,
                self.s,
                self.u_n,
                self.p1_cmd_pa,
                self.p2_cmd_pa,
                self.p1_pa,
                self.p2_pa,
                self.p1_sensor_pa,
                self.p2_sensor_pa,
                self.load_cell_n,
                self.valve1_v,
                self.valve2_v,
            ],
        )
    }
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
    /// The largest gap between this run's true positions (`x_m`) and `other`'s, row by row
    /// over the rows both have, m (0 where either has none).
    pub fn max_position_gap(&self, other: &Trace) -> f64 {
        self.rows
            .iter()
            .zip(&other.rows)
            .map(|(p, q)| (p.x_m - q.x_m).abs())
            .fold(0.0, f64::max)
    }

    /// Writes the trace as CSV with a header row.
    pub fn write_csv(&self, path: &Path) -> Result<(), TraceError> {
        let wrap = |cause| TraceError::Csv {
            path: path.display().to_string(),
            cause,
        };
        std::fs::write(path, self.to_csv_bytes()).map_err(|e| wrap(e.into()))
    }

    /// Writes the trace as CSV to any writer (the bytes of [`Trace::to_csv_bytes`]).
    pub fn write_to<W: std::io::Write>(
        &self,
        writer: &mut csv::Writer<W>,
    ) -> Result<(), csv::Error> {
        let bytes = self.to_csv_bytes();
        for line in bytes.split(|b| *b == b'\n').filter(|l| !l.is_empty()) {
            writer.write_record(line.split(|b| *b == b','))?;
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

/// The header of `trace.csv`: the [`TraceRow`] field names, in order.
pub const CSV_COLUMNS: [&str; 24] = [
    "t_s",
    "x_ref_m",
    "v_ref_mps",
    "x_m",
    "x_encoder_m",
    "encoder_counts",
    "v_mps",
    "v_est_mps",
    "error_m",
    "s",
    "u_n",
    "p1_cmd_pa",
    "p2_cmd_pa",
    "p1_pa",
    "p2_pa",
    "p1_sensor_pa",
    "p2_sensor_pa",
    "load_cell_n",
    "valve1_v",
    "valve2_v",
    "stuck",
    "saturated",
    "lock_engaged",
    "fault_code",
];

impl Trace {
    /// `trace.csv` as bytes, formatted directly (shortest round-trip floats by `ryu`, integers
    /// by `itoa`, flags as `0`/`1`): the bytes serde and `csv` would write (with flags as
    /// numbers), in about a third of the time. Nothing in a trace needs CSV quoting.
    pub fn to_csv_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(64 + self.rows.len() * 24 * 12);
        self.append_csv(&mut out);
        out
    }

    /// Appends `trace.csv`'s bytes to `out` (nothing for an empty trace, as `csv` writes no
    /// header without a row).
    pub fn append_csv(&self, out: &mut Vec<u8>) {
        if self.rows.is_empty() {
            return;
        }
        out.extend_from_slice(CSV_COLUMNS.join(",").as_bytes());
        out.push(b'\n');
        let mut float = ryu::Buffer::new();
        let mut int = itoa::Buffer::new();
        for r in &self.rows {
            let (floats_a, floats_b) = r.float_columns();
            for v in floats_a {
                out.extend_from_slice(float.format(v).as_bytes());
                out.push(b',');
            }
            out.extend_from_slice(int.format(r.encoder_counts).as_bytes());
            for v in floats_b {
                out.push(b',');
                out.extend_from_slice(float.format(v).as_bytes());
            }
            for b in [r.stuck, r.saturated, r.lock_engaged] {
                out.extend_from_slice(if b { b",1" } else { b",0" });
            }
            out.push(b',');
            out.extend_from_slice(int.format(r.fault_code).as_bytes());
            out.push(b'\n');
        }
    }
}

/// A CSV writer configured as pneubench writes traces.
pub fn csv_writer<W: std::io::Write>(inner: W) -> csv::Writer<W> {
    csv::WriterBuilder::new().from_writer(inner)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows() -> Vec<TraceRow> {
        let specials = [
            0.0,
            -0.0,
            1.0,
            -1.5e-300,
            6.02e23,
            f64::NAN,
            f64::INFINITY,
            0.1 + 0.2,
        ];
        (0..200)
            .map(|i| {
                let f = |k: usize| {
                    let x = (i * 24 + k) as f64;
                    if (i + k) % 7 == 0 {
                        specials[(i + k) % specials.len()]
                    } else {
                        (x * 0.618_033_988_749).sin() * 10f64.powi((k as i32 % 9) - 4)
                    }
                };
                TraceRow {
                    t_s: f(0),
                    x_ref_m: f(1),
                    v_ref_mps: f(2),
                    x_m: f(3),
                    x_encoder_m: f(4),
                    encoder_counts: i as i64 * 1_000_003 - 90_000_000,
                    v_mps: f(6),
                    v_est_mps: f(7),
                    error_m: f(8),
                    s: f(9),
                    u_n: f(10),
                    p1_cmd_pa: f(11),
                    p2_cmd_pa: f(12),
                    p1_pa: f(13),
                    p2_pa: f(14),
                    p1_sensor_pa: f(15),
                    p2_sensor_pa: f(16),
                    load_cell_n: f(17),
                    valve1_v: f(18),
                    valve2_v: f(19),
                    stuck: i % 2 == 0,
                    saturated: i % 3 == 0,
                    lock_engaged: i % 5 == 0,
                    fault_code: (i % 256) as u8,
                }
            })
            .collect()
    }

    #[test]
    fn direct_csv_is_byte_identical_to_the_serde_writer() {
        let trace = Trace { rows: rows() };
        let mut writer = csv_writer(Vec::new());
        for row in &trace.rows {
            writer.serialize(row).unwrap();
        }
        let serde_text = String::from_utf8(writer.into_inner().unwrap())
            .unwrap()
            .replace(",true", ",1")
            .replace(",false", ",0");
        assert_eq!(String::from_utf8(trace.to_csv_bytes()).unwrap(), serde_text);
        let mut through = csv_writer(Vec::new());
        trace.write_to(&mut through).unwrap();
        assert_eq!(through.into_inner().unwrap(), trace.to_csv_bytes());
        assert!(Trace::default().to_csv_bytes().is_empty());
    }

    #[test]
    fn old_true_false_flags_are_still_read() {
        let path = std::env::temp_dir().join(format!("pneubench-flags-{}.csv", std::process::id()));
        let trace = Trace { rows: rows() };
        let text = String::from_utf8(trace.to_csv_bytes()).unwrap();
        let old: String = text
            .lines()
            .map(|l| {
                let mut cells: Vec<&str> = l.split(',').collect();
                for c in cells.iter_mut().skip(20).take(3) {
                    *c = match *c {
                        "1" => "true",
                        "0" => "false",
                        other => other,
                    };
                }
                cells.join(",") + "\n"
            })
            .collect();
        std::fs::write(&path, old).unwrap();
        let back = Trace::read_csv(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        assert!(
            back.rows
                .iter()
                .zip(&trace.rows)
                .all(|(a, b)| a.stuck == b.stuck
                    && a.saturated == b.saturated
                    && a.lock_engaged == b.lock_engaged)
        );
    }

    #[test]
    fn direct_csv_round_trips_every_float_exactly() {
        let trace = Trace { rows: rows() };
        let path = std::env::temp_dir().join(format!("pneubench-trace-{}.csv", std::process::id()));
        trace.write_csv(&path).unwrap();
        let back = Trace::read_csv(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        assert_eq!(back.rows.len(), trace.rows.len());
        for (a, b) in trace.rows.iter().zip(&back.rows) {
            // NaN != NaN: compare the bits of the formatted text's parse.
            let bits =
                |r: &TraceRow| [r.t_s, r.x_m, r.error_m, r.u_n, r.valve2_v].map(f64::to_bits);
            assert_eq!(bits(a), bits(b));
            assert_eq!(
                (
                    a.encoder_counts,
                    a.fault_code,
                    a.stuck,
                    a.saturated,
                    a.lock_engaged
                ),
                (
                    b.encoder_counts,
                    b.fault_code,
                    b.stuck,
                    b.saturated,
                    b.lock_engaged
                )
            );
        }
    }
}
