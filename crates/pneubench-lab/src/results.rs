//! Campaign results: `results.csv` (one row per run), `results.json`, and the comparisons of
//! the reference tables (ours against the thesis's).

use crate::campaign::{Campaign, CampaignError, RunResult, RunSet, RunSpec, TableSpec};
use pneubench_sim::Metrics;
use pneubench_sim::config::{SchemeName, name_of};
use serde::Serialize;

/// Inches per millimetre.
const INCH_PER_MM: f64 = 1.0 / 25.4;

/// The columns of `results.csv`, in order.
pub const CSV_COLUMNS: &[&str] = &[
    "run",
    "case",
    "scheme",
    "trajectory",
    "target_mm",
    "added_mass_kg",
    "damper_ns_per_m",
    "model_mass_kg",
    "model_viscous_friction_ns_per_m",
    "control",
    "valve",
    "valve_dead_time_s",
    "seed",
    "time_to_band_s",
    "first_time_in_band_s",
    "overshoot_mm",
    "overshoot_pct",
    "peak_mm",
    "ss_position_mm",
    "ss_position_inch",
    "sse_mm",
    "rms_error_mm",
    "max_abs_error_mm",
    "rise_time_10_90_s",
    "settling_time_2pct_s",
    "max_pressure_pa",
    "final_abs_error_mm",
    "fault",
    "fault_time_s",
];

/// Matrix keys that already have a column of their own in `results.csv`.
const KEYS_WITH_A_COLUMN: &[&str] = &[
    "controller.scheme",
    "trajectory.target_mm",
    "plant.added_mass_kg",
    "plant.damper_ns_per_m",
    "controller.model_mass_kg",
    "controller.model_viscous_friction_ns_per_m",
    "run.control",
    "run.seed",
    "plant.valve",
    "plant.valve_dead_time_s",
];

/// Whether a matrix key has a fixed column of its own in `results.csv`.
pub fn has_column(key: &str) -> bool {
    KEYS_WITH_A_COLUMN.contains(&key)
}

/// The swept keys of `runs` that get a column of their own after [`CSV_COLUMNS`]: every
/// matrix key (dotted, as in the campaign file) without a fixed column, in order of first
/// appearance.
pub fn swept_keys<'a>(runs: impl IntoIterator<Item = &'a RunSpec>) -> Vec<String> {
    let mut keys: Vec<String> = Vec::new();
    for run in runs {
        for (key, _) in &run.point {
            if !KEYS_WITH_A_COLUMN.contains(&key.as_str()) && !keys.contains(key) {
                keys.push(key.clone());
            }
        }
    }
    keys
}

/// The header of `results.csv`: [`CSV_COLUMNS`], then the swept keys.
pub fn csv_header(swept: &[String]) -> Vec<String> {
    CSV_COLUMNS
        .iter()
        .map(|c| c.to_string())
        .chain(swept.iter().cloned())
        .collect()
}

/// A matrix value as a CSV cell: numbers as written, booleans as 0/1, strings as they are.
fn point_cell(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => format!("{f}"),
        toml::Value::Integer(i) => format!("{i}"),
        toml::Value::Boolean(b) => u8::from(*b).to_string(),
        other => other.to_string(),
    }
}

fn cell(value: Option<f64>) -> String {
    value.map_or_else(String::new, |v| format!("{v}"))
}

/// One row of `results.csv` for a run, with the campaign's `swept` keys.
pub fn csv_row(result: &RunResult, swept: &[String]) -> Vec<String> {
    csv_row_of(&result.spec, &result.outcome.metrics, swept)
}

/// One row of `results.csv` from a run's spec and metrics.
pub fn csv_row_of(spec: &RunSpec, m: &Metrics, swept: &[String]) -> Vec<String> {
    let c = &spec.config;
    let e = &spec.experiment;
    let target = match c.trajectory.kind {
        pneubench_sim::config::TrajectoryKind::Step => Some(c.trajectory.target_mm),
        _ => None,
    };
    vec![
        spec.id.clone(),
        spec.case_name.clone(),
        name_of(&c.controller.scheme),
        m.trajectory.clone(),
        cell(target),
        format!("{}", c.plant.added_mass_kg),
        format!("{}", c.plant.damper_ns_per_m),
        format!("{}", e.law.model.mass_kg),
        format!("{}", e.law.model.viscous_friction_ns_per_m),
        name_of(&c.run.control),
        name_of(&c.plant.valve),
        format!("{}", c.plant.valve_dead_time_s),
        format!("{}", c.run.seed),
        cell(m.time_to_band_s),
        cell(m.first_time_in_band_s),
        cell(m.overshoot_mm),
        cell(m.overshoot_pct),
        cell(m.peak_mm),
        cell(m.ss_position_mm),
        cell(m.ss_position_mm.map(|v| v * INCH_PER_MM)),
        cell(m.sse_mm),
        cell(Some(m.rms_error_mm)),
        cell(Some(m.max_abs_error_mm)),
        cell(m.rise_time_10_90_s),
        cell(m.settling_time_2pct_s),
        cell(Some(m.max_pressure_pa)),
        cell(Some(m.final_abs_error_mm)),
        m.fault.clone(),
        cell(m.fault_time_s),
    ]
    .into_iter()
    .chain(swept.iter().map(|key| {
        spec.point
            .iter()
            .find(|(k, _)| k == key)
            .map_or_else(String::new, |(_, v)| point_cell(v))
    }))
    .collect()
}

/// `results.csv` as bytes.
pub fn to_csv(results: &[RunResult]) -> Result<Vec<u8>, csv::Error> {
    let swept = swept_keys(results.iter().map(|r| &r.spec));
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer.write_record(csv_header(&swept))?;
    for result in results {
        writer.write_record(csv_row(result, &swept))?;
    }
    writer.into_inner().map_err(|e| e.into_error().into())
}

#[derive(Serialize)]
struct JsonRun<'a> {
    run: &'a str,
    case: String,
    scheme: String,
    seed: u64,
    point: serde_json::Map<String, serde_json::Value>,
    config: serde_json::Value,
    metrics: &'a Metrics,
}

#[derive(Serialize)]
struct JsonResults<'a> {
    campaign: &'a str,
    title: &'a str,
    pneubench_version: &'static str,
    runs: Vec<JsonRun<'a>>,
    comparisons: Vec<Comparison>,
    #[serde(skip_serializing_if = "Option::is_none")]
    random: Option<serde_json::Value>,
}

fn json_run<'a>(spec: &'a RunSpec, metrics: &'a Metrics) -> Result<JsonRun<'a>, serde_json::Error> {
    let point = spec
        .point
        .iter()
        .map(|(k, v)| (k.clone(), serde_json::to_value(v).unwrap_or_default()))
        .collect();
    Ok(JsonRun {
        run: &spec.id,
        case: spec.case_name.clone(),
        scheme: name_of(&spec.scheme()),
        seed: spec.seed(),
        point,
        config: serde_json::to_value(&spec.config)?,
        metrics,
    })
}

/// One run of `results.json`, pretty-printed and indented as an element of its `runs` list.
pub fn json_run_text(spec: &RunSpec, metrics: &Metrics) -> Result<String, serde_json::Error> {
    Ok(indent(&serde_json::to_string_pretty(&json_run(
        spec, metrics,
    )?)?))
}

/// The text of `results.json` before its first run.
pub fn json_head(campaign: &Campaign) -> Result<String, serde_json::Error> {
    Ok(format!(
        "{{\n  \"campaign\": {},\n  \"title\": {},\n  \"pneubench_version\": {},\n  \"runs\": [",
        serde_json::to_string(&campaign.name)?,
        serde_json::to_string(&campaign.title)?,
        serde_json::to_string(env!("CARGO_PKG_VERSION"))?
    ))
}

/// The text of `results.json` after its last run (`any_runs`: whether runs were written).
pub fn json_tail(comparisons: &[Comparison], any_runs: bool) -> Result<String, serde_json::Error> {
    json_tail_with(comparisons, None, any_runs)
}

/// [`json_tail`] with the random cases' statistics after the comparisons.
pub fn json_tail_with(
    comparisons: &[Comparison],
    random: Option<&serde_json::Value>,
    any_runs: bool,
) -> Result<String, serde_json::Error> {
    let mut text = String::from(if any_runs { "\n  ],\n" } else { "],\n" });
    text.push_str("  \"comparisons\": [");
    for (i, c) in comparisons.iter().enumerate() {
        text.push_str(if i == 0 { "\n" } else { ",\n" });
        text.push_str(&indent(&serde_json::to_string_pretty(c)?));
    }
    text.push_str(if comparisons.is_empty() { "]" } else { "\n  ]" });
    if let Some(random) = random {
        text.push_str(",\n  \"random\": ");
        let pretty = serde_json::to_string_pretty(random)?;
        for (i, line) in pretty.lines().enumerate() {
            if i > 0 {
                text.push_str("\n  ");
            }
            text.push_str(line);
        }
    }
    text.push_str("\n}");
    Ok(text)
}

/// Indents a pretty-printed JSON value by two levels (four spaces) on every line.
fn indent(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + text.len() / 8);
    for (i, line) in text.lines().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        out.push_str("    ");
        out.push_str(line);
    }
    out
}

/// `results.json` as text: every run with its matrix point, effective config and metrics,
/// and every comparison with a reference value.
pub fn to_json(campaign: &Campaign, results: &[RunResult]) -> Result<String, serde_json::Error> {
    let runs = results
        .iter()
        .map(|r| json_run(&r.spec, &r.outcome.metrics))
        .collect::<Result<Vec<_>, serde_json::Error>>()?;
    serde_json::to_string_pretty(&JsonResults {
        campaign: &campaign.name,
        title: &campaign.title,
        pneubench_version: env!("CARGO_PKG_VERSION"),
        runs,
        comparisons: comparisons(campaign, results),
        random: {
            let mut kept = crate::report::Kept::new(campaign);
            for r in results {
                kept.observe(&r.spec, &r.outcome.metrics);
            }
            kept.random_summary()
        },
    })
}

/// Which metric a comparison is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// `time_to_band_s`.
    TimeToBandS,
    /// `first_time_in_band_s`.
    FirstTimeInBandS,
    /// Steady-state position, inches.
    SsInch,
    /// `rms_error_mm`.
    RmsErrorMm,
    /// `overshoot_mm`.
    OvershootMm,
}

impl Quantity {
    /// All quantities, in the order tables show them.
    pub const ALL: [Quantity; 5] = [
        Quantity::SsInch,
        Quantity::TimeToBandS,
        Quantity::OvershootMm,
        Quantity::FirstTimeInBandS,
        Quantity::RmsErrorMm,
    ];

    /// The table's reference values for this quantity.
    pub fn reference(self, table: &TableSpec) -> &std::collections::BTreeMap<SchemeName, f64> {
        match self {
            Quantity::TimeToBandS => &table.time_to_band_s,
            Quantity::FirstTimeInBandS => &table.first_time_in_band_s,
            Quantity::SsInch => &table.ss_inch,
            Quantity::RmsErrorMm => &table.rms_error_mm,
            Quantity::OvershootMm => &table.overshoot_mm,
        }
    }

    /// Our value from a run's metrics.
    pub fn ours(self, metrics: &Metrics) -> Option<f64> {
        match self {
            Quantity::TimeToBandS => metrics.time_to_band_s,
            Quantity::FirstTimeInBandS => metrics.first_time_in_band_s,
            Quantity::SsInch => metrics.ss_position_mm.map(|v| v * INCH_PER_MM),
            Quantity::RmsErrorMm => Some(metrics.rms_error_mm),
            Quantity::OvershootMm => metrics.overshoot_mm,
        }
    }

    /// Row label.
    pub fn label(self) -> &'static str {
        match self {
            Quantity::TimeToBandS => "time to band (s)",
            Quantity::FirstTimeInBandS => "first in band (s)",
            Quantity::SsInch => "SS (in)",
            Quantity::RmsErrorMm => "RMS error (mm)",
            Quantity::OvershootMm => "overshoot (mm)",
        }
    }
}

/// One reference value and ours.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// Table id.
    pub table: String,
    /// Run id.
    pub run: String,
    /// Scheme.
    pub scheme: SchemeName,
    /// What.
    pub quantity: Quantity,
    /// The reference (thesis) value.
    pub thesis: f64,
    /// Ours (`None` when undefined, e.g. never within the band).
    pub ours: Option<f64>,
}

impl Comparison {
    /// ours - thesis.
    pub fn difference(&self) -> Option<f64> {
        self.ours.map(|o| o - self.thesis)
    }
}

/// Every reference value of every table with our value beside it.
pub fn comparisons(campaign: &Campaign, results: &[RunResult]) -> Vec<Comparison> {
    comparisons_with(campaign, &|i| results.get(i).map(|r| &r.outcome.metrics))
}

/// [`comparisons`] from a lookup of run index to metrics (the runs the tables pick).
pub fn comparisons_with<'m, S: RunSet + ?Sized>(
    set: &S,
    metrics_of: &dyn Fn(usize) -> Option<&'m Metrics>,
) -> Vec<Comparison> {
    let campaign = set.meta();
    let mut out = Vec::new();
    for table in &campaign.tables {
        for quantity in Quantity::ALL {
            for (&scheme, &thesis) in quantity.reference(table) {
                if let Some(index) = set.table_run(table, scheme) {
                    let Some(metrics) = metrics_of(index) else {
                        continue;
                    };
                    let Ok(spec) = set.spec(index) else {
                        continue;
                    };
                    out.push(Comparison {
                        table: table.id.clone(),
                        run: spec.id.clone(),
                        scheme,
                        quantity,
                        thesis,
                        ours: quantity.ours(metrics),
                    });
                }
            }
        }
    }
    out
}

/// `results.csv` and `results.json` written as runs finish (in run order), so that a
/// campaign never holds every run's results: the same bytes as [`to_csv`] (or
/// [`crate::faults::to_csv`]) and [`to_json`].
pub struct ResultsWriter {
    csv: csv::Writer<std::io::BufWriter<std::fs::File>>,
    json: std::io::BufWriter<std::fs::File>,
    dir: std::path::PathBuf,
    runs: usize,
    swept: Vec<String>,
}

impl ResultsWriter {
    /// Creates `dir/results.csv` and `dir/results.json` and writes their heads.
    pub fn create<S: RunSet + ?Sized>(
        dir: &std::path::Path,
        set: &S,
    ) -> Result<Self, CampaignError> {
        let campaign = set.meta();
        let open = |name: &str| {
            let path = dir.join(name);
            std::fs::File::create(&path)
                .map(std::io::BufWriter::new)
                .map_err(|e| write_error(&path, e))
        };
        let mut csv = csv::Writer::from_writer(open("results.csv")?);
        let swept = set.swept_keys();
        let columns = match campaign.results {
            crate::campaign::ResultsKind::Faults => crate::faults::CSV_COLUMNS
                .iter()
                .map(|c| c.to_string())
                .collect(),
            crate::campaign::ResultsKind::Metrics => csv_header(&swept),
        };
        csv.write_record(columns)
            .map_err(|e| write_error(&dir.join("results.csv"), e))?;
        let mut json = open("results.json")?;
        let head = json_head(campaign).map_err(|e| write_error(&dir.join("results.json"), e))?;
        std::io::Write::write_all(&mut json, head.as_bytes())
            .map_err(|e| write_error(&dir.join("results.json"), e))?;
        Ok(Self {
            csv,
            json,
            dir: dir.to_path_buf(),
            runs: 0,
            swept,
        })
    }

    /// Appends one run (the next in run order): its `results.csv` row (the fault row for a
    /// faults campaign) and its `results.json` entry.
    pub fn push(
        &mut self,
        spec: &RunSpec,
        metrics: &Metrics,
        fault: Option<&crate::faults::FaultOutcome>,
    ) -> Result<(), CampaignError> {
        let csv_path = self.dir.join("results.csv");
        let row = match fault {
            Some(o) => crate::faults::csv_row(o),
            None => csv_row_of(spec, metrics, &self.swept),
        };
        self.csv
            .write_record(row)
            .map_err(|e| write_error(&csv_path, e))?;
        let json_path = self.dir.join("results.json");
        let text = json_run_text(spec, metrics).map_err(|e| write_error(&json_path, e))?;
        let sep = if self.runs == 0 { "\n" } else { ",\n" };
        std::io::Write::write_all(&mut self.json, sep.as_bytes())
            .and_then(|()| std::io::Write::write_all(&mut self.json, text.as_bytes()))
            .map_err(|e| write_error(&json_path, e))?;
        self.runs += 1;
        Ok(())
    }

    /// Appends one run's `results.csv` row and `results.json` entry as another writer wrote
    /// them (a shard's, for the merge).
    pub fn push_raw(&mut self, row: &csv::ByteRecord, json: &str) -> Result<(), CampaignError> {
        self.csv
            .write_byte_record(row)
            .map_err(|e| write_error(&self.dir.join("results.csv"), e))?;
        let sep = if self.runs == 0 { "\n" } else { ",\n" };
        std::io::Write::write_all(&mut self.json, sep.as_bytes())
            .and_then(|()| std::io::Write::write_all(&mut self.json, json.as_bytes()))
            .map_err(|e| write_error(&self.dir.join("results.json"), e))?;
        self.runs += 1;
        Ok(())
    }

    /// Writes `results.json`'s comparisons and closes both files.
    pub fn finish(self, comparisons: &[Comparison]) -> Result<(), CampaignError> {
        self.finish_with(comparisons, None)
    }

    /// Writes `results.json`'s comparisons and the random cases' statistics (see
    /// [`crate::report::Kept::random_summary`]), and closes both files.
    pub fn finish_with(
        mut self,
        comparisons: &[Comparison],
        random: Option<&serde_json::Value>,
    ) -> Result<(), CampaignError> {
        let json_path = self.dir.join("results.json");
        let tail = json_tail_with(comparisons, random, self.runs > 0)
            .map_err(|e| write_error(&json_path, e))?;
        std::io::Write::write_all(&mut self.json, tail.as_bytes())
            .and_then(|()| std::io::Write::flush(&mut self.json))
            .map_err(|e| write_error(&json_path, e))?;
        self.csv
            .flush()
            .map_err(|e| write_error(&self.dir.join("results.csv"), e))
    }
}

fn write_error(path: &std::path::Path, cause: impl std::fmt::Display) -> CampaignError {
    CampaignError::Write {
        path: path.display().to_string(),
        cause: cause.to_string(),
    }
}
