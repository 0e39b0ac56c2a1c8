//! Campaign results: `results.csv` (one row per run), `results.json`, and the comparisons of
//! the reference tables (ours against the thesis's).

use crate::campaign::{Campaign, RunResult, TableSpec};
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
];

fn cell(value: Option<f64>) -> String {
    value.map_or_else(String::new, |v| format!("{v}"))
}

/// One row of `results.csv` for a run.
pub fn csv_row(result: &RunResult) -> Vec<String> {
    let spec = &result.spec;
    let c = &spec.config;
    let e = &spec.experiment;
    let m = &result.outcome.metrics;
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
    ]
}

/// `results.csv` as bytes.
pub fn to_csv(results: &[RunResult]) -> Result<Vec<u8>, csv::Error> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer.write_record(CSV_COLUMNS)?;
    for result in results {
        writer.write_record(csv_row(result))?;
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
}

/// `results.json` as text: every run with its matrix point, effective config and metrics,
/// and every comparison with a reference value.
pub fn to_json(campaign: &Campaign, results: &[RunResult]) -> Result<String, serde_json::Error> {
    let runs = results
        .iter()
        .map(|r| {
            let point = r
                .spec
                .point
                .iter()
                .map(|(k, v)| (k.clone(), serde_json::to_value(v).unwrap_or_default()))
                .collect();
            Ok(JsonRun {
                run: &r.spec.id,
                case: r.spec.case_name.clone(),
                scheme: name_of(&r.spec.scheme()),
                seed: r.spec.seed(),
                point,
                config: serde_json::to_value(&r.spec.config)?,
                metrics: &r.outcome.metrics,
            })
        })
        .collect::<Result<Vec<_>, serde_json::Error>>()?;
    serde_json::to_string_pretty(&JsonResults {
        campaign: &campaign.name,
        title: &campaign.title,
        pneubench_version: env!("CARGO_PKG_VERSION"),
        runs,
        comparisons: comparisons(campaign, results),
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
    let mut out = Vec::new();
    for table in &campaign.tables {
        for quantity in Quantity::ALL {
            for (&scheme, &thesis) in quantity.reference(table) {
                if let Some(index) = campaign.table_run(table, scheme) {
                    let result = &results[index];
                    out.push(Comparison {
                        table: table.id.clone(),
                        run: result.spec.id.clone(),
                        scheme,
                        quantity,
                        thesis,
                        ours: quantity.ours(&result.outcome.metrics),
                    });
                }
            }
        }
    }
    out
}
