//! Campaigns: test matrices as data.
//!
//! A campaign file (TOML) holds cases; each case is a partial experiment config (the sections
//! of a `simulate` config) and a matrix of config keys to vary. Every run's config is built by
//! merging, in order, `[defaults]`, the case's `profile` (from `[profiles.NAME]`), the case's
//! `config`, and one point of its matrix: the cartesian product of the `[cases.matrix]` lists,
//! keyed by dotted config keys (`"controller.scheme"`, `"plant.added_mass_kg"`, ...), the last
//! key varying fastest.
//!
//! ```toml
//! name = "mine"
//! seed = 7
//! [profiles.rig]
//! plant = { valve = "fopdt" }
//! [[cases]]
//! name = "steps"
//! profile = "rig"
//! config = { run = { duration_s = 1.5 } }
//! [cases.matrix]
//! "trajectory.target_mm" = [6.35, 38.1]
//! "controller.scheme" = ["smc1", "smc2", "smc3"]
//! ```
//!
//! Seeds: a run whose merged config sets `[run] seed` keeps it; otherwise its seed is derived
//! from the campaign's `seed` and the run's id (FNV-1a), so adding or reordering cases never
//! changes another run's seed. Every run's seed is recorded in the results.
//!
//! `[[tables]]` entries hold reference values (the thesis's) for one case, one point of its
//! matrix (`where`) and each scheme; the report sets ours beside them.
//!
//! Everything is checked before any run starts: unknown keys, empty matrices, unknown schemes,
//! presets or profiles, invalid values, tables that match no run.

use pneubench_sim::config::{SchemeName, name_of, read_bounded};
use pneubench_sim::{Config, Experiment, Outcome};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashSet};
use std::path::Path;

mod expand;
pub mod plan;
pub mod random;
pub use plan::{MAX_PLAN_RUNS, MAX_RANDOM_POINTS, Plan, RunSet};

/// The built-in campaigns: name and TOML text.
pub const BUILTIN: &[(&str, &str)] = &[
    ("thesis", include_str!("../campaigns/thesis.toml")),
    ("faults", include_str!("../campaigns/faults.toml")),
    ("control", include_str!("../campaigns/control.toml")),
    (
        "tune_chapter_5",
        include_str!("../campaigns/tune_chapter_5.toml"),
    ),
    ("tune_robust", include_str!("../campaigns/tune_robust.toml")),
    (
        "tune_held_out",
        include_str!("../campaigns/tune_held_out.toml"),
    ),
];

/// Which results a campaign writes besides `results.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResultsKind {
    /// `results.csv` with one row of metrics per run.
    #[default]
    Metrics,
    /// `results.csv` with one row per fault run: detection, safe state, excursion, pressure.
    Faults,
}

/// The text of a built-in campaign.
pub fn builtin(name: &str) -> Option<&'static str> {
    BUILTIN
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}

/// A campaign could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The file could not be read.
    #[error("cannot read campaign {path}: {cause}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        cause: std::io::Error,
    },
    /// The file is malformed or inconsistent.
    #[error("invalid campaign {origin}: {message}")]
    Invalid {
        /// The file or built-in name.
        origin: String,
        /// What is wrong, and where.
        message: String,
    },
    /// Reading an output (a shard's results) failed, or it is not what it should be.
    #[error("cannot read {path}: {cause}")]
    ReadOutput {
        /// The file or directory.
        path: String,
        /// Why.
        cause: String,
    },
    /// Writing results failed.
    #[error("cannot write {path}: {cause}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        cause: String,
    },
}

/// Which figures the report draws for a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Figures {
    /// Position against reference and the error near the target.
    #[default]
    Basic,
    /// Also the sliding variable, the phase plane, pressures and valve voltages.
    Full,
    /// None.
    None,
}

/// One case of a campaign file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSpec {
    /// Identifier, unique in the campaign (letters, digits, `_`, `-`, `.`).
    pub name: String,
    /// Heading in the report.
    #[serde(default)]
    pub title: String,
    /// Group heading in the report (e.g. a chapter).
    #[serde(default)]
    pub group: String,
    /// A profile of `[profiles]` merged under `config`.
    #[serde(default)]
    pub profile: Option<String>,
    /// A partial experiment config.
    #[serde(default)]
    pub config: toml::Table,
    /// Dotted config keys, each with a non-empty list of values.
    #[serde(default)]
    pub matrix: toml::Table,
    /// Random draws: `draws = N` and dotted config keys, each with a distribution (see
    /// [`random`]); crossed with the matrix (every point sees the same draws).
    #[serde(default)]
    pub random: toml::Table,
    /// Figures in the report.
    #[serde(default)]
    pub figures: Figures,
}

/// Reference values for one case and matrix point, per scheme.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Identifier (the thesis's table or section number).
    pub id: String,
    /// Caption.
    pub title: String,
    /// The case it compares with.
    pub case: String,
    /// Matrix values that pick the runs (schemes aside).
    #[serde(default, rename = "where")]
    pub filter: toml::Table,
    /// Reference time to band, s.
    #[serde(default)]
    pub time_to_band_s: BTreeMap<SchemeName, f64>,
    /// Reference first time in band, s.
    #[serde(default)]
    pub first_time_in_band_s: BTreeMap<SchemeName, f64>,
    /// Reference steady-state position, inches.
    #[serde(default)]
    pub ss_inch: BTreeMap<SchemeName, f64>,
    /// Reference RMS error, mm.
    #[serde(default)]
    pub rms_error_mm: BTreeMap<SchemeName, f64>,
    /// Reference overshoot, mm.
    #[serde(default)]
    pub overshoot_mm: BTreeMap<SchemeName, f64>,
    /// A remark shown under the table.
    #[serde(default)]
    pub note: Option<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CampaignFile {
    name: String,
    #[serde(default)]
    title: String,
    #[serde(default = "default_seed")]
    seed: u64,
    #[serde(default)]
    results: ResultsKind,
    #[serde(default)]
    defaults: toml::Table,
    #[serde(default)]
    profiles: BTreeMap<String, toml::Table>,
    #[serde(default)]
    cases: Vec<CaseSpec>,
    #[serde(default)]
    tables: Vec<TableSpec>,
}

fn default_seed() -> u64 {
    1
}

/// One run: its id, case, matrix point, config and experiment.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Unique id, also the trace's file name under `runs/`.
    pub id: String,
    /// Index of its case in [`Campaign::cases`].
    pub case: usize,
    /// Its case's name.
    pub case_name: String,
    /// The matrix point: dotted key and value.
    pub point: Vec<(String, toml::Value)>,
    /// The merged config (seed filled in).
    pub config: Config,
    /// The validated experiment.
    pub experiment: Experiment,
}

impl RunSpec {
    /// The run's scheme.
    pub fn scheme(&self) -> SchemeName {
        self.config.controller.scheme
    }

    /// The run's seed.
    pub fn seed(&self) -> u64 {
        self.config.run.seed
    }
}

/// A loaded, expanded and validated campaign.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// Name.
    pub name: String,
    /// Title.
    pub title: String,
    /// Cases, in file order.
    pub cases: Vec<CaseSpec>,
    /// Reference tables.
    pub tables: Vec<TableSpec>,
    /// Which results it writes.
    pub results: ResultsKind,
    /// Every run, case by case, matrix point by matrix point.
    pub runs: Vec<RunSpec>,
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// What was run.
    pub spec: RunSpec,
    /// Its trace and metrics.
    pub outcome: Outcome,
}

fn values_equal(a: &toml::Value, b: &toml::Value) -> bool {
    let number = |v: &toml::Value| match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    match (number(a), number(b)) {
        (Some(x), Some(y)) => (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1.0),
        _ => a == b,
    }
}

/// Most runs a campaign may expand to (all cases together).
pub const MAX_RUNS: usize = 100_000;

/// Largest campaign file, bytes.
pub const MAX_CAMPAIGN_BYTES: u64 = 4 << 20;

/// The text of a built-in campaign by name, or of a campaign file by path (at most
/// [`MAX_CAMPAIGN_BYTES`]).
pub fn campaign_text(name_or_path: &str) -> Result<String, CampaignError> {
    if let Some(text) = builtin(name_or_path) {
        return Ok(text.to_string());
    }
    let path = Path::new(name_or_path);
    if !path.exists() && !name_or_path.ends_with(".toml") {
        let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        return Err(CampaignError::Invalid {
            origin: name_or_path.to_string(),
            message: format!(
                "no built-in campaign of that name and no such file (built-in: {})",
                names.join(", ")
            ),
        });
    }
    read_bounded(path, MAX_CAMPAIGN_BYTES).map_err(|cause| CampaignError::Read {
        path: name_or_path.to_string(),
        cause,
    })
}

/// Every scheme a table has a reference value for.
fn table_schemes(table: &TableSpec) -> BTreeSet<SchemeName> {
    table
        .time_to_band_s
        .keys()
        .chain(table.first_time_in_band_s.keys())
        .chain(table.ss_inch.keys())
        .chain(table.rms_error_mm.keys())
        .chain(table.overshoot_mm.keys())
        .copied()
        .collect()
}

impl Campaign {
    /// Loads a built-in campaign by name, or a campaign file by path (at most
    /// [`MAX_CAMPAIGN_BYTES`]).
    pub fn load(name_or_path: &str) -> Result<Self, CampaignError> {
        let text = campaign_text(name_or_path)?;
        Self::from_toml_str(&text, name_or_path)
    }

    /// Parses, expands and validates campaign text; `origin` names it in errors. Expansion is
    /// linear in the number of runs, which is checked against [`MAX_RUNS`] first; every run is
    /// held (see [`Plan`] for a campaign built run by run).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, CampaignError> {
        let plan = Plan::from_toml_str(text, origin, MAX_RUNS)?;
        let mut runs = Vec::with_capacity(plan.len());
        let mut ids = HashSet::with_capacity(plan.len());
        for index in 0..plan.len() {
            let run = plan.build(index)?;
            if !ids.insert(run.id.clone()) {
                return Err(CampaignError::Invalid {
                    origin: origin.to_string(),
                    message: format!("case `{}`: run id {} is not unique", run.case_name, run.id),
                });
            }
            runs.push(run);
        }
        let campaign = Self {
            runs,
            ..plan.campaign
        };
        campaign
            .check_tables()
            .map_err(|message| CampaignError::Invalid {
                origin: origin.to_string(),
                message,
            })?;
        Ok(campaign)
    }

    /// A faults campaign has faults in every run; every table picks one run per scheme.
    fn check_tables(&self) -> Result<(), String> {
        if self.results == ResultsKind::Faults {
            if let Some(run) = self.runs.iter().find(|r| r.config.faults.is_empty()) {
                return Err(format!(
                    "run {}: a faults campaign needs a [[faults]] entry in every run",
                    run.id
                ));
            }
        }
        for table in &self.tables {
            let Some(case) = self.cases.iter().position(|c| c.name == table.case) else {
                return Err(format!("table `{}`: no case `{}`", table.id, table.case));
            };
            for scheme in table_schemes(table) {
                let matches = self.table_runs(table, case, scheme);
                if matches.len() != 1 {
                    return Err(format!(
                        "table `{}`: `where` picks {} runs of case `{}` for {} (needs exactly one)",
                        table.id,
                        matches.len(),
                        table.case,
                        name_of(&scheme)
                    ));
                }
            }
        }
        Ok(())
    }

    fn table_runs(&self, table: &TableSpec, case: usize, scheme: SchemeName) -> Vec<usize> {
        self.runs
            .iter()
            .enumerate()
            .filter(|(_, run)| run.case == case && run.scheme() == scheme)
            .filter(|(_, run)| {
                table.filter.iter().all(|(key, wanted)| {
                    run.point
                        .iter()
                        .any(|(k, v)| k == key && values_equal(v, wanted))
                })
            })
            .map(|(i, _)| i)
            .collect()
    }

    /// The index of the run a table compares with for a scheme, if any.
    pub fn table_run(&self, table: &TableSpec, scheme: SchemeName) -> Option<usize> {
        let case = self.cases.iter().position(|c| c.name == table.case)?;
        let found = self.table_runs(table, case, scheme);
        (found.len() == 1).then(|| found[0])
    }

    /// Runs every run in parallel, calling `progress` after each; writes each trace to
    /// `runs_dir/<id>.csv` when given. Results come back in run order.
    pub fn run(
        &self,
        runs_dir: Option<&Path>,
        progress: &(dyn Fn() + Sync),
    ) -> Result<Vec<RunResult>, CampaignError> {
        use rayon::prelude::*;
        self.runs
            .par_iter()
            .map(|spec| {
                let outcome = spec.experiment.simulate();
                if let Some(dir) = runs_dir {
                    let path = dir.join(format!("{}.csv", spec.id));
                    outcome
                        .trace
                        .write_csv(&path)
                        .map_err(|e| CampaignError::Write {
                            path: path.display().to_string(),
                            cause: e.to_string(),
                        })?;
                }
                progress();
                Ok(RunResult {
                    spec: spec.clone(),
                    outcome,
                })
            })
            .collect()
    }
}
