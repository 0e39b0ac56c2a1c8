//! `trace.npy`: the trace as a NumPy structured array (format version 1.0).
//!
//! The file is the `.npy` format of NumPy's `numpy.lib.format` (version 1.0): the magic
//! `\x93NUMPY`, the version bytes `1 0`, a little-endian `u16` header length, and an ASCII
//! header, a Python dict literal padded with spaces and ended by `\n` so that the data starts
//! at a multiple of 64 bytes. The header's `descr` is a structured dtype with one field per
//! [`CSV_COLUMNS`] entry, in the same order and with the same names: `<f8` for the 19 floats,
//! `<i8` for `encoder_counts`, `|b1` for the three flags and `|u1` for `fault_code`; the
//! records are packed (164 bytes each), `shape` is `(rows,)`. `numpy.load("trace.npy")` gives
//! an array whose columns are `a["x_m"]`, ..., with every float bit for bit as in the run (the
//! CSV's shortest round-trip text reads back to the same bits too); `pandas.DataFrame(a)`
//! gives a frame. Writing is a copy of the rows' bytes: a small fraction of the run, where the
//! CSV's 48 000 shortest round-trip floats cost about as much as the run itself.

use super::{CSV_COLUMNS, Trace, TraceRow};

/// The bytes of one record.
pub const NPY_RECORD_BYTES: usize = 19 * 8 + 8 + 3 + 1;

/// The magic string and version 1.0 of the `.npy` format.
const MAGIC: &[u8; 8] = b"\x93NUMPY\x01\x00";

/// The type code of column `name` in the structured dtype.
fn type_code(name: &str) -> &'static str {
    match name {
        "encoder_counts" => "<i8",
        "stuck" | "saturated" | "lock_engaged" => "|b1",
        "fault_code" => "|u1",
        _ => "<f8",
    }
}

/// The header dict (before padding) for `rows` rows.
fn header_dict(rows: usize) -> String {
    let fields: Vec<String> = CSV_COLUMNS
        .iter()
        .map(|name| format!("('{name}', '{}')", type_code(name)))
        .collect();
    format!(
        "{{'descr': [{}], 'fortran_order': False, 'shape': ({rows},), }}",
        fields.join(", ")
    )
}

/// The whole header (magic, version, length, padded dict) for `rows` rows.
fn header(rows: usize) -> Vec<u8> {
    let dict = header_dict(rows);
    // magic + version (8) + length (2) + dict + padding + '\n', a multiple of 64.
    let unpadded = 10 + dict.len() + 1;
    let total = unpadded.div_ceil(64) * 64;
    let length = u16::try_from(total - 10).expect("the header is well under 64 KiB");
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&length.to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(total - 1, b' ');
    out.push(b'\n');
    out
}

impl Trace {
    /// `trace.npy` as bytes (see the module docs); an empty trace gives an array of 0 rows.
    pub fn to_npy_bytes(&self) -> Vec<u8> {
        let mut out = header(self.rows.len());
        out.reserve(self.rows.len() * NPY_RECORD_BYTES);
        for r in &self.rows {
            let (a, b) = r.float_columns();
            for v in a {
                out.extend_from_slice(&v.to_le_bytes());
            }
            out.extend_from_slice(&r.encoder_counts.to_le_bytes());
            for v in b {
                out.extend_from_slice(&v.to_le_bytes());
            }
            out.extend_from_slice(&[
                u8::from(r.stuck),
                u8::from(r.saturated),
                u8::from(r.lock_engaged),
                r.fault_code,
            ]);
        }
        out
    }

    /// Reads the bytes [`Trace::to_npy_bytes`] writes. Any other `.npy` (another dtype, order
    /// or version, a cut or padded file) is refused with what differs.
    pub fn from_npy_bytes(bytes: &[u8]) -> Result<Self, String> {
        if bytes.len() < 10 || &bytes[..8] != MAGIC {
            return Err("not a version 1.0 .npy file (bad magic or version)".into());
        }
        let length = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
        let Some(text) = bytes.get(10..10 + length) else {
            return Err(format!(
                "its header says {length} bytes, the file is shorter"
            ));
        };
        let text = std::str::from_utf8(text).map_err(|_| "its header is not ASCII".to_string())?;
        let dict = text.trim_end_matches([' ', '\n']);
        let rows = dict
            .rsplit_once("'shape': (")
            .and_then(|(_, tail)| tail.split_once(",)"))
            .and_then(|(n, _)| n.parse::<usize>().ok())
            .ok_or_else(|| format!("its header has no one-dimensional shape: {dict}"))?;
        if dict != header_dict(rows) {
            return Err(format!(
                "its header is not a pneubench trace's (columns, types or order differ): {dict}"
            ));
        }
        let data = &bytes[10 + length..];
        if data.len() != rows * NPY_RECORD_BYTES {
            return Err(format!(
                "{rows} rows of {NPY_RECORD_BYTES} bytes need {} bytes of data, it has {}",
                rows * NPY_RECORD_BYTES,
                data.len()
            ));
        }
        let rows = data
            .chunks_exact(NPY_RECORD_BYTES)
            .map(|record| {
                let f = |i: usize| {
                    f64::from_le_bytes(record[i * 8..i * 8 + 8].try_into().expect("8 bytes"))
                };
                let flag = |i: usize| match record[160 + i] {
                    0 => Ok(false),
                    1 => Ok(true),
                    other => Err(format!("a flag holds {other}, not 0 or 1")),
                };
                Ok(TraceRow {
                    t_s: f(0),
                    x_ref_m: f(1),
                    v_ref_mps: f(2),
                    x_m: f(3),
                    x_encoder_m: f(4),
                    encoder_counts: i64::from_le_bytes(record[40..48].try_into().expect("8")),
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
                    stuck: flag(0)?,
                    saturated: flag(1)?,
                    lock_engaged: flag(2)?,
                    fault_code: record[163],
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Self { rows })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Trace {
        let rows = (0..5)
            .map(|i| TraceRow {
                t_s: f64::from(i) * 1e-3,
                x_m: 0.1 + f64::from(i) / 3.0,
                encoder_counts: -7 * i64::from(i),
                p2_sensor_pa: -0.0,
                valve2_v: f64::MIN_POSITIVE,
                stuck: i % 2 == 0,
                lock_engaged: i == 3,
                fault_code: u8::try_from(i).unwrap() * 40,
                ..TraceRow::default()
            })
            .collect();
        Trace { rows }
    }

    #[test]
    fn header_is_aligned_and_names_every_column() {
        let bytes = sample().to_npy_bytes();
        let length = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
        assert_eq!((10 + length) % 64, 0);
        assert_eq!(bytes[10 + length - 1], b'\n');
        let text = std::str::from_utf8(&bytes[10..10 + length]).unwrap();
        for name in CSV_COLUMNS {
            assert!(text.contains(&format!("('{name}', ")), "{name}");
        }
        assert!(text.contains("'shape': (5,)"), "{text}");
        assert_eq!(bytes.len(), 10 + length + 5 * NPY_RECORD_BYTES);
    }

    #[test]
    fn round_trips_bit_for_bit() {
        let trace = sample();
        let back = Trace::from_npy_bytes(&trace.to_npy_bytes()).unwrap();
        assert_eq!(back.rows.len(), trace.rows.len());
        for (a, b) in trace.rows.iter().zip(&back.rows) {
            assert_eq!(a, b);
            assert_eq!(
                a.p2_sensor_pa.to_bits(),
                b.p2_sensor_pa.to_bits(),
                "-0.0 kept"
            );
        }
        let empty = Trace::default();
        assert!(
            Trace::from_npy_bytes(&empty.to_npy_bytes())
                .unwrap()
                .rows
                .is_empty()
        );
    }

    #[test]
    fn other_files_are_refused_with_what_differs() {
        let bytes = sample().to_npy_bytes();
        let cut = Trace::from_npy_bytes(&bytes[..bytes.len() - 3]).unwrap_err();
        assert!(cut.contains("need 820 bytes of data, it has 817"), "{cut}");
        assert!(
            Trace::from_npy_bytes(b"col,col\n1,2\n")
                .unwrap_err()
                .contains("bad magic")
        );
        let mut other = bytes.clone();
        let at = other.windows(3).position(|w| w == b"<i8").unwrap();
        other[at + 2] = b'4';
        assert!(
            Trace::from_npy_bytes(&other)
                .unwrap_err()
                .contains("columns, types or order")
        );
        let mut flag = bytes;
        let last = flag.len() - 4;
        flag[last] = 2;
        assert!(
            Trace::from_npy_bytes(&flag)
                .unwrap_err()
                .contains("a flag holds 2")
        );
        assert!(Trace::from_npy_bytes(&[0x93, b'N']).is_err());
    }
}
