//! Expansion of a campaign's cases into runs: each case's base config, its matrix axes, the
//! run count (checked before anything is built) and the run at each matrix point (and draw).
//! Any run is built on its own from its index, so nothing needs to hold every run.

use super::{CampaignFile, CaseSpec, RunSpec};
use pneubench_sim::config::merge_tables;
use pneubench_sim::{Config, Experiment};

/// FNV-1a over the campaign seed and the run id.
pub(super) fn derive_seed(campaign_seed: u64, id: &str) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in campaign_seed.to_le_bytes().iter().chain(id.as_bytes()) {
        hash ^= u64::from(*byte);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

fn value_label(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) => format!("{f}"),
        toml::Value::Integer(i) => format!("{i}"),
        other => other.to_string(),
    }
}

pub(super) fn safe_name(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// One axis of a case's matrix: the dotted key and its values.
pub(super) type Axis = (String, Vec<toml::Value>);

impl CampaignFile {
    /// The config under every run of `case`: `[defaults]`, its profile, its `config`.
    pub(super) fn case_base(
        &self,
        case: &CaseSpec,
        where_case: &str,
    ) -> Result<toml::Table, String> {
        let mut base = self.defaults.clone();
        if let Some(profile) = &case.profile {
            let Some(table) = self.profiles.get(profile) else {
                let known: Vec<&str> = self.profiles.keys().map(String::as_str).collect();
                return Err(format!(
                    "{where_case}: unknown profile `{profile}` (defined: {})",
                    if known.is_empty() {
                        "none".to_string()
                    } else {
                        known.join(", ")
                    }
                ));
            };
            merge_tables(&mut base, table);
        }
        merge_tables(&mut base, &case.config);
        Ok(base)
    }
}

/// The axes of a case's matrix, checked.
pub(super) fn axes_of(case: &CaseSpec, where_case: &str) -> Result<Vec<Axis>, String> {
    let mut axes = Vec::with_capacity(case.matrix.len());
    for (key, values) in &case.matrix {
        let toml::Value::Array(list) = values else {
            return Err(format!(
                "{where_case}: matrix key \"{key}\" must be a list of values"
            ));
        };
        if list.is_empty() {
            return Err(format!(
                "{where_case}: matrix key \"{key}\" is an empty list: the matrix would have no \
                 runs"
            ));
        }
        if key.split('.').count() != 2 {
            return Err(format!(
                "{where_case}: matrix key \"{key}\" must be SECTION.KEY, e.g. \
                 \"controller.scheme\""
            ));
        }
        axes.push((key.clone(), list.clone()));
    }
    Ok(axes)
}

/// The number of matrix points and of runs (points times draws) of every case, checked for
/// overflow and against `limit` before any run is built.
pub(super) fn run_counts(
    cases: &[CaseSpec],
    draws: &[usize],
    limit: usize,
) -> Result<Vec<(usize, usize)>, String> {
    let too_many = |what: String| {
        format!(
            "{what}: more than {limit} runs (the limit of one campaign); split it into \
             several campaigns or shorten the matrix lists"
        )
    };
    let mut counts = Vec::with_capacity(cases.len());
    let mut total: usize = 0;
    for (case, draws) in cases.iter().zip(draws) {
        let mut points: usize = 1;
        for values in case.matrix.values() {
            let len = values.as_array().map_or(1, Vec::len);
            points = points
                .checked_mul(len)
                .filter(|c| *c <= limit)
                .ok_or_else(|| too_many(format!("case `{}`: its matrix has", case.name)))?;
        }
        let count = points
            .checked_mul(*draws)
            .filter(|c| *c <= limit)
            .ok_or_else(|| too_many(format!("case `{}`: its matrix and draws have", case.name)))?;
        total = total
            .checked_add(count)
            .filter(|t| *t <= limit)
            .ok_or_else(|| too_many("the cases together have".into()))?;
        counts.push((points, count));
    }
    Ok(counts)
}

/// Matrix point `index` of `axes`, the last axis varying fastest.
pub(super) fn point_of(axes: &[Axis], index: usize) -> Vec<(String, toml::Value)> {
    let mut point = Vec::with_capacity(axes.len());
    let mut rest = index;
    for (key, values) in axes.iter().rev() {
        point.push((key.clone(), values[rest % values.len()].clone()));
        rest /= values.len();
    }
    point.reverse();
    point
}

/// The id of a run: the case's name, its matrix labels, and `__rK` for draw `K`.
pub(super) fn run_id(case: &str, point: &[(String, toml::Value)], draw: Option<usize>) -> String {
    let labels: Vec<String> = point.iter().map(|(_, v)| value_label(v)).collect();
    let mut id = if labels.is_empty() {
        case.to_string()
    } else {
        safe_name(&format!("{case}__{}", labels.join("_")))
    };
    if let Some(draw) = draw {
        id.push_str(&format!("__r{draw}"));
    }
    id
}

/// The merged config table of one run: `base`, then `point` (matrix values and drawn values),
/// then its derived seed unless it sets `[run] seed`.
pub(super) fn config_table(
    base: &toml::Table,
    point: &[(String, toml::Value)],
    campaign_seed: u64,
    id: &str,
    where_case: &str,
) -> Result<toml::Table, String> {
    let mut table = base.clone();
    for (key, value) in point {
        let (section, name) = key.split_once('.').expect("checked when parsed");
        let entry = table
            .entry(section.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let toml::Value::Table(section_table) = entry else {
            return Err(format!("{where_case}: `{section}` is not a section"));
        };
        section_table.insert(name.to_string(), value.clone());
    }
    let has_seed =
        matches!(table.get("run"), Some(toml::Value::Table(r)) if r.contains_key("seed"));
    if !has_seed {
        let seed = derive_seed(campaign_seed, id) >> 1; // TOML integers are i64
        let entry = table
            .entry("run".to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(run) = entry {
            run.insert("seed".into(), toml::Value::Integer(seed as i64));
        }
    }
    Ok(table)
}

/// Builds and validates one run from its merged config table.
pub(super) fn build_run(
    table: toml::Table,
    run_origin: &str,
    id: String,
    case: usize,
    case_name: &str,
    point: Vec<(String, toml::Value)>,
) -> Result<RunSpec, String> {
    let config = Config::from_table(table, run_origin).map_err(|e| e.to_string())?;
    let experiment = Experiment::from_config(&config, run_origin).map_err(|e| e.to_string())?;
    Ok(RunSpec {
        id,
        case,
        case_name: case_name.to_string(),
        point,
        config,
        experiment,
    })
}
