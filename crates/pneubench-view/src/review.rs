//! Review of finished runs: one `trace.csv`, a directory holding one, or a campaign's (its
//! `runs/*.csv`, or `*/trace.csv` as `pneubench view` writes them).

use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// Most points a reviewed trace is decimated to for the page.
pub const MAX_POINTS: usize = 20_000;

/// Columns the page plots, with their scale to display units.
const COLUMNS: [(&str, &str, f64); 11] = [
    ("t_s", "t_s", 1.0),
    ("x_m", "x_mm", 1e3),
    ("x_ref_m", "ref_mm", 1e3),
    ("error_m", "error_mm", 1e3),
    ("s", "s", 1.0),
    ("p1_pa", "p1_kpa", 1e-3),
    ("p2_pa", "p2_kpa", 1e-3),
    ("valve1_v", "valve1_v", 1.0),
    ("valve2_v", "valve2_v", 1.0),
    ("load_cell_n", "load_n", 1.0),
    ("lock_engaged", "locked", 1.0),
];

/// The runs found under a path.
#[derive(Debug, Clone)]
pub struct Review {
    runs: Vec<(String, PathBuf)>,
}

impl Review {
    /// Finds the traces at `path`; an error names the path when there is none.
    pub fn open(path: &Path) -> Result<Self, String> {
        let mut runs = Vec::new();
        if path.is_file() {
            runs.push((name_of(path), path.to_path_buf()));
        } else if path.is_dir() {
            let direct = path.join("trace.csv");
            if direct.is_file() {
                runs.push(("trace.csv".into(), direct));
            }
            let mut found = Vec::new();
            for dir in [path.to_path_buf(), path.join("runs")] {
                let Ok(entries) = std::fs::read_dir(&dir) else {
                    continue;
                };
                for entry in entries.flatten() {
                    let p = entry.path();
                    if p.is_dir() && p.join("trace.csv").is_file() {
                        found.push((name_of(&p), p.join("trace.csv")));
                    } else if dir != path && p.extension().is_some_and(|e| e == "csv") {
                        found.push((name_of(&p), p));
                    }
                }
            }
            found.sort();
            runs.extend(found);
        } else {
            return Err(format!("{}: no such file or directory", path.display()));
        }
        if runs.is_empty() {
            return Err(format!(
                "{}: no trace.csv, */trace.csv or runs/*.csv there",
                path.display()
            ));
        }
        Ok(Self { runs })
    }

    /// The runs' names.
    pub fn names(&self) -> Vec<&str> {
        self.runs.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// The run `name` (or the first, if empty) as display columns, decimated to
    /// `MAX_POINTS`.
    pub fn load(&self, name: &str) -> Result<Value, String> {
        let (name, path) = if name.is_empty() {
            &self.runs[0]
        } else {
            self.runs
                .iter()
                .find(|(n, _)| n == name)
                .ok_or_else(|| format!("no run named `{name}`"))?
        };
        let mut reader =
            csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let headers = reader
            .headers()
            .map_err(|e| format!("{}: {e}", path.display()))?
            .clone();
        let index: Vec<Option<usize>> = COLUMNS
            .iter()
            .map(|(c, _, _)| headers.iter().position(|h| h == *c))
            .collect();
        if index[0].is_none() || index[1].is_none() {
            return Err(format!("{}: no t_s or x_m column", path.display()));
        }
        let mut rows = Vec::new();
        for (line, record) in reader.records().enumerate() {
            let record = record.map_err(|e| format!("{}: {e}", path.display()))?;
            let mut values = [f64::NAN; COLUMNS.len()];
            for (k, i) in index.iter().enumerate() {
                if let Some(i) = i {
                    let text = record.get(*i).unwrap_or("");
                    values[k] = match text {
                        "true" => 1.0,
                        "false" => 0.0,
                        t => t.parse::<f64>().map_err(|_| {
                            format!(
                                "{} line {}: `{t}` in {} is not a number",
                                path.display(),
                                line + 2,
                                COLUMNS[k].0
                            )
                        })?,
                    } * COLUMNS[k].2;
                }
            }
            rows.push(values);
        }
        let every = rows.len().div_ceil(MAX_POINTS).max(1);
        let kept: Vec<&[f64; COLUMNS.len()]> = rows.iter().step_by(every).collect();
        let mut points = serde_json::Map::new();
        for (k, (_, shown, _)) in COLUMNS.iter().enumerate() {
            let col: Vec<Value> = kept
                .iter()
                .map(|r| {
                    if r[k].is_finite() {
                        json!(r[k])
                    } else {
                        Value::Null
                    }
                })
                .collect();
            points.insert((*shown).to_string(), Value::Array(col));
        }
        Ok(json!({
            "run": name,
            "path": path.display().to_string(),
            "rows": rows.len(),
            "every": every,
            "points": points,
        }))
    }
}

fn name_of(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}
