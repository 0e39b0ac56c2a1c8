//! A campaign as a plan: every run built on demand from its index, so that a campaign of a
//! million draws never holds a million run specs (a spec is about 2 KiB).
//!
//! Run order: case by case; within a case, matrix point by matrix point (the last key
//! varying fastest) and, in a random case, draw by draw within each point. Run `i` of a case
//! with `D` draws is point `i / D`, draw `i % D`.

use super::expand::{
    Axis, axes_of, build_run, config_table, point_of, run_counts, run_id, safe_name,
};
use super::random::{self, RandomSpec};
use super::{Campaign, CampaignError, CampaignFile, ResultsKind, RunSpec, TableSpec};
use pneubench_sim::config::{SchemeName, name_of};
use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet, HashSet};

/// Most matrix points a random case may have (each gets its own summary statistics).
pub const MAX_RANDOM_POINTS: usize = 64;

/// Most runs a campaign run by plan (`pneubench campaign`) may have.
pub const MAX_PLAN_RUNS: usize = 20_000_000;

/// One case's part of the run order.
#[derive(Debug, Clone)]
struct Part {
    start: usize,
    count: usize,
    axes: Vec<Axis>,
    random: Option<RandomSpec>,
    base: toml::Table,
}

/// A loaded and checked campaign whose runs are built one at a time.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Its name, title, cases, tables and kind of results (`runs` is empty).
    pub campaign: Campaign,
    parts: Vec<Part>,
    total: usize,
    seed: u64,
    origin: String,
    tables: Vec<BTreeMap<SchemeName, Vec<usize>>>,
}

/// Called with a run's index, case and point (see [`RunSet::for_each_shown`]).
pub type ShownRun<'a> = dyn FnMut(usize, usize, &[(String, toml::Value)]) + 'a;

/// What a report and the results writers need of a campaign's runs: implemented by a
/// [`Campaign`] (every run held) and a [`Plan`] (every run built when asked).
pub trait RunSet: Sync {
    /// The campaign's name, title, cases, tables and kind of results.
    fn meta(&self) -> &Campaign;
    /// The number of runs.
    fn run_count(&self) -> usize;
    /// Run `index`.
    fn spec(&self, index: usize) -> Result<Cow<'_, RunSpec>, CampaignError>;
    /// The number of runs of every case.
    fn case_counts(&self) -> Vec<usize>;
    /// The run a table compares with for a scheme, if exactly one.
    fn table_run(&self, table: &TableSpec, scheme: SchemeName) -> Option<usize>;
    /// The keys of `results.csv`'s extra columns (see [`crate::results::swept_keys`]).
    fn swept_keys(&self) -> Vec<String>;
    /// Calls `f(index, case, point)` for every run a report may show: every run, or in a
    /// random case only its first runs and the first draws of every point.
    fn for_each_shown(&self, f: &mut ShownRun<'_>);
    /// A case's random part, if it has one.
    fn random(&self, case: usize) -> Option<RandomSpec>;
    /// The config that reproduces run `index` with `pneubench simulate`, as TOML, when known.
    fn reproduce(&self, _index: usize) -> Option<String> {
        None
    }
}

impl RunSet for Campaign {
    fn meta(&self) -> &Campaign {
        self
    }
    fn run_count(&self) -> usize {
        self.runs.len()
    }
    fn spec(&self, index: usize) -> Result<Cow<'_, RunSpec>, CampaignError> {
        self.runs
            .get(index)
            .map(Cow::Borrowed)
            .ok_or_else(|| CampaignError::Invalid {
                origin: self.name.clone(),
                message: format!("no run {index}"),
            })
    }
    fn case_counts(&self) -> Vec<usize> {
        let mut counts = vec![0; self.cases.len()];
        for run in &self.runs {
            counts[run.case] += 1;
        }
        counts
    }
    fn table_run(&self, table: &TableSpec, scheme: SchemeName) -> Option<usize> {
        Campaign::table_run(self, table, scheme)
    }
    fn swept_keys(&self) -> Vec<String> {
        crate::results::swept_keys(&self.runs)
    }
    fn for_each_shown(&self, f: &mut ShownRun<'_>) {
        for (index, run) in self.runs.iter().enumerate() {
            f(index, run.case, &run.point);
        }
    }
    fn random(&self, case: usize) -> Option<RandomSpec> {
        let case = self.cases.get(case)?;
        random::parse(&case.random, &case.name).ok().flatten()
    }
}

impl Plan {
    /// Loads a built-in campaign or a campaign file (see [`Campaign::load`]) as a plan of at
    /// most `limit` runs.
    pub fn load(name_or_path: &str, limit: usize) -> Result<Self, CampaignError> {
        let text = super::campaign_text(name_or_path)?;
        Self::from_toml_str(&text, name_or_path, limit)
    }

    /// Parses and checks campaign text (everything but the runs' configs, which
    /// [`Plan::check`] builds); `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str, limit: usize) -> Result<Self, CampaignError> {
        let invalid = |message: String| CampaignError::Invalid {
            origin: origin.to_string(),
            message,
        };
        let file: CampaignFile = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        if file.cases.is_empty() {
            return Err(invalid(
                "no [[cases]]: a campaign needs at least one case".into(),
            ));
        }
        let mut randoms = Vec::with_capacity(file.cases.len());
        for case in &file.cases {
            let where_case = format!("case `{}`", case.name);
            randoms.push(random::parse(&case.random, &where_case).map_err(invalid)?);
        }
        let draws: Vec<usize> = randoms
            .iter()
            .map(|r| r.as_ref().map_or(1, |r| r.draws))
            .collect();
        let counts = run_counts(&file.cases, &draws, limit).map_err(invalid)?;
        let mut seen = BTreeSet::new();
        let mut parts: Vec<Part> = Vec::with_capacity(file.cases.len());
        let mut start = 0;
        for ((case, (points, count)), random) in file.cases.iter().zip(counts).zip(&randoms) {
            let where_case = format!("case `{}`", case.name);
            if case.name.is_empty() || safe_name(&case.name) != case.name {
                return Err(invalid(format!(
                    "{where_case}: name must be non-empty letters, digits, `_`, `-` or `.`"
                )));
            }
            if !seen.insert(case.name.clone()) {
                return Err(invalid(format!(
                    "{where_case}: a second case has this name"
                )));
            }
            let axes = axes_of(case, &where_case).map_err(invalid)?;
            if let Some(random) = random {
                if points > MAX_RANDOM_POINTS {
                    return Err(invalid(format!(
                        "{where_case}: a random case's matrix may have at most \
                         {MAX_RANDOM_POINTS} points (it has {points})"
                    )));
                }
                if let Some((key, _)) = random
                    .keys
                    .iter()
                    .find(|(k, _)| case.matrix.contains_key(k))
                {
                    return Err(invalid(format!(
                        "{where_case}: \"{key}\" is both a matrix key and a random key"
                    )));
                }
            }
            parts.push(Part {
                start,
                count,
                axes,
                random: random.clone(),
                base: file.case_base(case, &where_case).map_err(invalid)?,
            });
            start += count;
        }
        let mut plan = Self {
            campaign: Campaign {
                name: file.name,
                title: file.title,
                cases: file.cases,
                tables: file.tables,
                results: file.results,
                runs: Vec::new(),
            },
            parts,
            total: start,
            seed: file.seed,
            origin: origin.to_string(),
            tables: Vec::new(),
        };
        plan.check_ids().map_err(invalid)?;
        plan.tables = plan.find_table_runs()?;
        Ok(plan)
    }

    /// The number of runs.
    pub fn len(&self) -> usize {
        self.total
    }

    /// Whether it has no runs (never: a campaign has at least one).
    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    fn part_of(&self, index: usize) -> (usize, &Part) {
        let p = self.parts.partition_point(|p| p.start <= index) - 1;
        (p, &self.parts[p])
    }

    /// The case of run `index`.
    pub fn case_of(&self, index: usize) -> usize {
        self.part_of(index).0
    }

    /// Run `index`'s case, matrix point and values drawn (one list, matrix keys first), its
    /// draw (in a random case) and its id; no config is built.
    pub fn point(
        &self,
        index: usize,
    ) -> (usize, Vec<(String, toml::Value)>, Option<usize>, String) {
        let (case, part) = self.part_of(index);
        let local = index - part.start;
        let name = &self.campaign.cases[case].name;
        let draws = part.random.as_ref().map_or(1, |r| r.draws);
        let mut point = point_of(&part.axes, local / draws);
        let draw = part.random.as_ref().map(|_| local % draws);
        let id = run_id(name, &point, draw);
        if let (Some(random), Some(draw)) = (&part.random, draw) {
            point.extend(random::draw_values(random, self.seed, name, draw));
        }
        (case, point, draw, id)
    }

    /// Run `index`'s merged config table: as TOML, the config that reproduces it with
    /// `pneubench simulate`.
    pub fn config_table(&self, index: usize) -> Result<toml::Table, CampaignError> {
        let (case, point, _, id) = self.point(index);
        let where_case = format!("case `{}`", self.campaign.cases[case].name);
        config_table(&self.parts[case].base, &point, self.seed, &id, &where_case).map_err(
            |message| CampaignError::Invalid {
                origin: self.origin.clone(),
                message,
            },
        )
    }

    /// Builds run `index`.
    pub fn build(&self, index: usize) -> Result<RunSpec, CampaignError> {
        let (case, point, _, id) = self.point(index);
        let name = &self.campaign.cases[case].name;
        let invalid = |message: String| CampaignError::Invalid {
            origin: self.origin.clone(),
            message,
        };
        let where_case = format!("case `{name}`");
        let table = config_table(&self.parts[case].base, &point, self.seed, &id, &where_case)
            .map_err(invalid)?;
        let run_origin = format!("{}, {where_case}, run {id}", self.origin);
        build_run(table, &run_origin, id, case, name, point).map_err(invalid)
    }

    /// Builds every run once (in parallel, dropping each) and reports the first invalid one:
    /// everything is checked before any run starts, in memory independent of the run count.
    pub fn check(&self) -> Result<(), CampaignError> {
        use rayon::prelude::*;
        let faults = self.campaign.results == ResultsKind::Faults;
        let found = (0..self.total)
            .into_par_iter()
            .find_map_first(|i| match self.build(i) {
                Err(e) => Some(e),
                Ok(run) if faults && run.config.faults.is_empty() => Some(CampaignError::Invalid {
                    origin: self.origin.clone(),
                    message: format!(
                        "run {}: a faults campaign needs a [[faults]] entry in every run",
                        run.id
                    ),
                }),
                Ok(_) => None,
            });
        found.map_or(Ok(()), Err)
    }

    /// Ids are unique: every matrix point's id, and no id of a case without draws looks like a
    /// draw (`BASE__rK`) of a random case's point `BASE`.
    fn check_ids(&self) -> Result<(), String> {
        let mut plain = HashSet::new();
        let mut bases = HashSet::new();
        for (case, part) in self.parts.iter().enumerate() {
            let name = &self.campaign.cases[case].name;
            let points = part.axes.iter().map(|(_, v)| v.len()).product::<usize>();
            for p in 0..points {
                let id = run_id(name, &point_of(&part.axes, p), None);
                let fresh = if part.random.is_some() {
                    bases.insert(id.clone())
                } else {
                    plain.insert(id.clone())
                };
                if !fresh {
                    return Err(format!("case `{name}`: run id {id} is not unique"));
                }
            }
        }
        for id in &plain {
            if let Some((base, draw)) = id.rsplit_once("__r")
                && !draw.is_empty()
                && draw.bytes().all(|b| b.is_ascii_digit())
                && bases.contains(base)
            {
                return Err(format!(
                    "run id {id} is not unique (a draw of the random case's point {base} has it)"
                ));
            }
        }
        Ok(())
    }

    /// The runs each table picks, per scheme; a table may compare only with a case without
    /// draws.
    fn find_table_runs(&self) -> Result<Vec<BTreeMap<SchemeName, Vec<usize>>>, CampaignError> {
        let invalid = |message: String| CampaignError::Invalid {
            origin: self.origin.clone(),
            message,
        };
        let mut out = Vec::with_capacity(self.campaign.tables.len());
        for table in &self.campaign.tables {
            let Some(case) = self
                .campaign
                .cases
                .iter()
                .position(|c| c.name == table.case)
            else {
                return Err(invalid(format!(
                    "table `{}`: no case `{}`",
                    table.id, table.case
                )));
            };
            let part = &self.parts[case];
            if part.random.is_some() {
                return Err(invalid(format!(
                    "table `{}`: case `{}` is a random case (a table compares one run per scheme)",
                    table.id, table.case
                )));
            }
            let mut by_scheme: BTreeMap<SchemeName, Vec<usize>> = BTreeMap::new();
            for index in part.start..part.start + part.count {
                let run = self.build(index)?;
                let matches = table.filter.iter().all(|(key, wanted)| {
                    run.point
                        .iter()
                        .any(|(k, v)| k == key && super::values_equal(v, wanted))
                });
                if matches {
                    by_scheme.entry(run.scheme()).or_default().push(index);
                }
            }
            for scheme in super::table_schemes(table) {
                let found = by_scheme.get(&scheme).map_or(0, Vec::len);
                if found != 1 {
                    return Err(invalid(format!(
                        "table `{}`: `where` picks {found} runs of case `{}` for {} (needs \
                         exactly one)",
                        table.id,
                        table.case,
                        name_of(&scheme)
                    )));
                }
            }
            out.push(by_scheme);
        }
        Ok(out)
    }
}

impl RunSet for Plan {
    fn meta(&self) -> &Campaign {
        &self.campaign
    }
    fn run_count(&self) -> usize {
        self.total
    }
    fn spec(&self, index: usize) -> Result<Cow<'_, RunSpec>, CampaignError> {
        self.build(index).map(Cow::Owned)
    }
    fn case_counts(&self) -> Vec<usize> {
        self.parts.iter().map(|p| p.count).collect()
    }
    fn table_run(&self, table: &TableSpec, scheme: SchemeName) -> Option<usize> {
        let t = self
            .campaign
            .tables
            .iter()
            .position(|t| std::ptr::eq(t, table) || t.id == table.id)?;
        match self.tables.get(t)?.get(&scheme)?.as_slice() {
            [one] => Some(*one),
            _ => None,
        }
    }
    fn swept_keys(&self) -> Vec<String> {
        let mut keys: Vec<String> = Vec::new();
        for part in &self.parts {
            let random = part
                .random
                .iter()
                .flat_map(|r| r.keys.iter().map(|(k, _)| k));
            for key in part.axes.iter().map(|(k, _)| k).chain(random) {
                if !crate::results::has_column(key) && !keys.contains(key) {
                    keys.push(key.clone());
                }
            }
        }
        keys
    }
    fn for_each_shown(&self, f: &mut ShownRun<'_>) {
        let shown = crate::report::MAX_TABLE_RUNS.max(crate::report::MAX_FIGURE_POINTS);
        for (case, part) in self.parts.iter().enumerate() {
            let draws = part.random.as_ref().map_or(1, |r| r.draws);
            for local in 0..part.count {
                if draws > 1 && local >= shown && local % draws >= shown {
                    continue;
                }
                let (_, point, _, _) = self.point(part.start + local);
                f(part.start + local, case, &point);
            }
        }
    }
    fn random(&self, case: usize) -> Option<RandomSpec> {
        self.parts.get(case).and_then(|p| p.random.clone())
    }
    fn reproduce(&self, index: usize) -> Option<String> {
        toml::to_string(&self.config_table(index).ok()?).ok()
    }
}
