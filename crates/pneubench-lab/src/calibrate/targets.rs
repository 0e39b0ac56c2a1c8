//! What is fitted and what is checked: the tables of a campaign (the built-in thesis campaign)
//! split into a fitted and a held-out set (`crates/pneubench-lab/calibrate/targets.toml`), the
//! thesis's statements about overshoot, and the campaign of one set with a candidate's
//! `[plant]` laid over its cases.
//!
//! The targets' `config` (the built-in one switches the supervisor off: the thesis's rig had
//! none, and its numbers are of the bare law) and then a candidate's `[plant]` table are merged
//! into the `config` of every case the set's tables compare with (`[plant]` over the case's
//! profile: the chapter 5 rig); the keys the cases set themselves (`damper_ns_per_m`, the
//! matrix's `added_mass_kg`) are reserved and no candidate may touch them, so the merge order
//! never matters. Only the runs the set's tables pick are run; every run keeps the seed the
//! thesis campaign gives it.

use crate::campaign::{Campaign, CampaignError, TableSpec};
use pneubench_sim::config::TrajectoryKind;
use pneubench_sim::config::{SchemeName, merge_tables};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

/// The rig every candidate lies over, unless its row names another: the chapter 5 rig of
/// `crates/pneubench-experiment/rigs/thesis_chapter_5.toml`.
pub const BASE_RIG: &str = "thesis_chapter_5";

/// The built-in fitted and held-out sets and overshoot statements.
pub const BUILTIN_TARGETS: &str = include_str!("../../calibrate/targets.toml");

/// Which overshoot the thesis reports of a set of runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Overshoots {
    /// No listed run overshoots.
    None,
    /// Every listed run overshoots.
    All,
    /// At least one listed run overshoots.
    Some,
}

/// One statement of the thesis about overshoot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OvershootStatement {
    /// Table ids.
    pub tables: Vec<String>,
    /// Schemes.
    pub schemes: Vec<SchemeName>,
    /// What the thesis says of those runs.
    pub overshoots: Overshoots,
    /// Where it says it.
    pub source: String,
}

/// The fitted and held-out sets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Targets {
    /// Table ids fitted.
    pub fitted: Vec<String>,
    /// Table ids held out.
    pub held_out: Vec<String>,
    /// Overshoot statements (of either set).
    #[serde(default)]
    pub overshoot: Vec<OvershootStatement>,
    /// Config sections merged into every case of both sets (under the candidate's `[plant]`).
    #[serde(default)]
    pub config: toml::Table,
}

/// One reference run: a table's scheme, with the thesis's values.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Observation {
    /// Table id.
    pub table: String,
    /// Scheme.
    pub scheme: SchemeName,
    /// Run id (of the thesis campaign).
    pub run: String,
    /// The step's target, mm (`None` for a sine).
    pub target_mm: Option<f64>,
    /// The run's duration, s.
    pub duration_s: f64,
    /// Final position, inches.
    pub ss_inch: Option<f64>,
    /// Rise time: the first time in the 0.1 mm band (thesis line 682), s. From the table's
    /// `first_time_in_band_s`, or its `time_to_band_s` (the chapter 5 tables store the thesis's
    /// "rise time" there).
    pub rise_s: Option<f64>,
    /// Sine RMS error, mm.
    pub rms_mm: Option<f64>,
    /// Overshoot the thesis reports, mm.
    pub overshoot_mm: Option<f64>,
}

/// A set of runs to evaluate: the campaign (its runs only those the tables pick) and one
/// observation per table and scheme, each with the index of its run in the campaign.
#[derive(Debug, Clone)]
pub struct RunSet {
    /// The campaign.
    pub campaign: Campaign,
    /// Observations, table by table (in the set's order), scheme by scheme.
    pub observations: Vec<(Observation, usize)>,
}

/// The reference data: the campaign's text as a table, and the targets.
#[derive(Debug, Clone)]
pub struct Setup {
    base: toml::Table,
    origin: String,
    /// The fitted and held-out sets.
    pub targets: Targets,
    /// The `plant.` keys the cases set (no candidate may touch them).
    pub reserved: Vec<String>,
}

fn invalid(origin: &str, message: String) -> CampaignError {
    CampaignError::Invalid {
        origin: origin.to_string(),
        message,
    }
}

impl Setup {
    /// The reference campaign's text and the targets' text; checks that every table id of the
    /// targets is in the campaign, and that no id is both fitted and held out.
    pub fn new(
        campaign_text: &str,
        campaign_origin: &str,
        targets_text: &str,
        targets_origin: &str,
    ) -> Result<Self, CampaignError> {
        let targets: Targets =
            toml::from_str(targets_text).map_err(|e| invalid(targets_origin, e.to_string()))?;
        // The whole campaign must load as it is (its own checks).
        let campaign = Campaign::from_toml_str(campaign_text, campaign_origin)?;
        let base: toml::Table =
            toml::from_str(campaign_text).map_err(|e| invalid(campaign_origin, e.to_string()))?;
        let ids: BTreeSet<&str> = campaign.tables.iter().map(|t| t.id.as_str()).collect();
        let fitted: BTreeSet<&str> = targets.fitted.iter().map(String::as_str).collect();
        for id in targets.fitted.iter().chain(&targets.held_out) {
            if !ids.contains(id.as_str()) {
                return Err(invalid(
                    targets_origin,
                    format!("table `{id}` is not in campaign {campaign_origin}"),
                ));
            }
        }
        if let Some(id) = targets
            .held_out
            .iter()
            .find(|id| fitted.contains(id.as_str()))
        {
            return Err(invalid(
                targets_origin,
                format!("table `{id}` is both fitted and held out"),
            ));
        }
        for (n, statement) in targets.overshoot.iter().enumerate() {
            for id in &statement.tables {
                if !ids.contains(id.as_str()) {
                    return Err(invalid(
                        targets_origin,
                        format!(
                            "overshoot statement {}: table `{id}` is not in the campaign",
                            n + 1
                        ),
                    ));
                }
            }
        }
        if targets.config.contains_key("plant") {
            return Err(invalid(
                targets_origin,
                "`config` may not hold [plant] keys: the plant is the candidates'".into(),
            ));
        }
        let mut reserved = BTreeSet::new();
        for case in &campaign.cases {
            if let Some(toml::Value::Table(plant)) = case.config.get("plant") {
                reserved.extend(plant.keys().map(|k| format!("plant.{k}")));
            }
            reserved.extend(
                case.matrix
                    .keys()
                    .filter(|k| k.starts_with("plant."))
                    .cloned(),
            );
        }
        Ok(Self {
            base,
            origin: campaign_origin.to_string(),
            targets,
            reserved: reserved.into_iter().collect(),
        })
    }

    /// The built-in thesis campaign and targets.
    pub fn thesis() -> Result<Self, CampaignError> {
        let text = crate::campaign::builtin("thesis").unwrap_or_default();
        Self::new(
            text,
            "thesis",
            BUILTIN_TARGETS,
            "built-in calibrate targets",
        )
    }

    /// The runs of the tables `ids` with `plant` merged into their cases' `[plant]`.
    pub fn run_set(&self, ids: &[String], plant: &toml::Table) -> Result<RunSet, CampaignError> {
        let mut table = self.base.clone();
        let wanted: BTreeSet<&str> = ids.iter().map(String::as_str).collect();
        let mut cases_used = BTreeSet::new();
        if let Some(toml::Value::Array(tables)) = table.get_mut("tables") {
            tables.retain(|t| {
                let id = t.get("id").and_then(toml::Value::as_str).unwrap_or("");
                let keep = wanted.contains(id);
                if keep && let Some(case) = t.get("case").and_then(toml::Value::as_str) {
                    cases_used.insert(case.to_string());
                }
                keep
            });
        }
        if let Some(toml::Value::Array(cases)) = table.get_mut("cases") {
            cases.retain(|c| {
                let name = c.get("name").and_then(toml::Value::as_str).unwrap_or("");
                cases_used.contains(name)
            });
            for case in cases.iter_mut() {
                let toml::Value::Table(case) = case else {
                    continue;
                };
                let config = case
                    .entry("config")
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                if let toml::Value::Table(config) = config {
                    merge_tables(config, &self.targets.config);
                    // A candidate lies over the chapter 5 rig as it was before any calibration
                    // (fopdt, no dead time), whatever rig the campaign's profile names now.
                    let mut plant = plant.clone();
                    plant
                        .entry("rig")
                        .or_insert_with(|| toml::Value::String(BASE_RIG.into()));
                    let mut over = toml::Table::new();
                    over.insert("plant".into(), toml::Value::Table(plant));
                    merge_tables(config, &over);
                }
            }
        }
        let text = toml::to_string(&table).map_err(|e| invalid(&self.origin, e.to_string()))?;
        let mut campaign = Campaign::from_toml_str(&text, &self.origin)?;
        // The observations, in the order of `ids`, and the runs they pick.
        let mut picked = Vec::new();
        for id in ids {
            let Some(spec) = campaign.tables.iter().find(|t| &t.id == id) else {
                continue;
            };
            for scheme in schemes_of(spec) {
                if let Some(index) = campaign.table_run(spec, scheme) {
                    picked.push((observation(spec, scheme, &campaign, index), index));
                }
            }
        }
        let keep: BTreeSet<usize> = picked.iter().map(|(_, i)| *i).collect();
        let renumber: std::collections::BTreeMap<usize, usize> = keep
            .iter()
            .enumerate()
            .map(|(new, old)| (*old, new))
            .collect();
        let mut index = 0;
        campaign.runs.retain(|_| {
            index += 1;
            keep.contains(&(index - 1))
        });
        let observations = picked.into_iter().map(|(o, i)| (o, renumber[&i])).collect();
        Ok(RunSet {
            campaign,
            observations,
        })
    }
}

/// The schemes a table gives a value for, in order.
fn schemes_of(table: &TableSpec) -> Vec<SchemeName> {
    let set: BTreeSet<SchemeName> = table
        .time_to_band_s
        .keys()
        .chain(table.first_time_in_band_s.keys())
        .chain(table.ss_inch.keys())
        .chain(table.rms_error_mm.keys())
        .chain(table.overshoot_mm.keys())
        .copied()
        .collect();
    set.into_iter().collect()
}

fn observation(
    table: &TableSpec,
    scheme: SchemeName,
    campaign: &Campaign,
    run: usize,
) -> Observation {
    let spec = &campaign.runs[run];
    let trajectory = &spec.config.trajectory;
    let target_mm = (trajectory.kind == TrajectoryKind::Step).then_some(trajectory.target_mm);
    Observation {
        table: table.id.clone(),
        scheme,
        run: spec.id.clone(),
        target_mm,
        duration_s: spec.config.run.duration_s,
        ss_inch: table.ss_inch.get(&scheme).copied(),
        rise_s: table
            .first_time_in_band_s
            .get(&scheme)
            .or_else(|| table.time_to_band_s.get(&scheme))
            .copied(),
        rms_mm: table.rms_error_mm.get(&scheme).copied(),
        overshoot_mm: table.overshoot_mm.get(&scheme).copied(),
    }
}
