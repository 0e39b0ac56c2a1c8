//! What a report keeps of a campaign's runs: the runs it shows and draws (chosen from the specs
//! before any run) and a summary of every case (updated as each run finishes).

use super::figures::point_label;
use crate::campaign::random::RandomSpec;
use crate::campaign::{Figures, RunResult, RunSet, RunSpec};
use crate::stats::{GroupStats, Observation};
use pneubench_sim::Metrics;
use pneubench_sim::config::SchemeName;
use std::collections::{BTreeMap, BTreeSet};

/// Most matrix points per case whose figures the report draws (the first ones); every run is
/// in `results.csv` and `runs/`.
pub const MAX_FIGURE_POINTS: usize = 12;

/// Most runs per case listed in the report's run table (the first ones).
pub const MAX_TABLE_RUNS: usize = 100;

/// Which runs the report needs: their metrics (tables) and their traces (figures). Chosen
/// from the run specs alone, before any run, so a campaign keeps only these in memory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Selection {
    /// Runs whose metrics the report shows.
    pub metrics: BTreeSet<usize>,
    /// Runs whose traces the report draws.
    pub traces: BTreeSet<usize>,
}

/// The runs a report of `campaign` shows and draws.
pub fn selection<S: RunSet + ?Sized>(set: &S) -> Selection {
    let campaign = set.meta();
    let mut chosen = Selection::default();
    let mut per_case: Vec<(usize, Vec<String>)> = vec![(0, Vec::new()); campaign.cases.len()];
    set.for_each_shown(&mut |index, case, point| {
        let (count, points) = &mut per_case[case];
        if *count < MAX_TABLE_RUNS {
            chosen.metrics.insert(index);
        }
        *count += 1;
        if campaign.cases[case].figures == Figures::None {
            return;
        }
        let label = point_label(point);
        if !points.contains(&label) && points.len() < MAX_FIGURE_POINTS {
            points.push(label.clone());
        }
        if points.contains(&label) {
            chosen.traces.insert(index);
            chosen.metrics.insert(index);
        }
    });
    for table in &campaign.tables {
        for scheme in [SchemeName::Smc1, SchemeName::Smc2, SchemeName::Smc3] {
            if let Some(index) = set.table_run(table, scheme) {
                chosen.metrics.insert(index);
            }
        }
    }
    if campaign.results == crate::campaign::ResultsKind::Faults {
        chosen
            .metrics
            .extend(0..set.run_count().min(MAX_TABLE_RUNS));
    }
    chosen
}

/// What a report is made from: the runs it shows (by index; traces only for those it
/// draws), the fault outcomes of a faults campaign, and how many runs there were.
#[derive(Debug, Clone, Default)]
pub struct Kept {
    /// The runs the report shows, by run index.
    pub runs: BTreeMap<usize, RunResult>,
    /// A faults campaign's outcomes (the first [`MAX_TABLE_RUNS`]).
    pub faults: Vec<crate::faults::FaultOutcome>,
    /// Runs in the campaign, per case.
    pub runs_per_case: Vec<usize>,
    /// Every case's summary over all its runs.
    pub summaries: Vec<CaseSummary>,
    /// Every case's random part, if it has one.
    pub random: Vec<Option<RandomSpec>>,
    /// The random cases' statistics, one group per matrix point, in order of first run.
    pub groups: Vec<GroupStats>,
    /// The cases' names.
    pub case_names: Vec<String>,
}

/// A case's summary over all its runs (bounded: counts and extremes, no list of runs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CaseSummary {
    /// Runs seen.
    pub runs: usize,
    /// Runs within the band at the end (`time_to_band_s` defined).
    pub in_band: usize,
    /// Of those, runs that entered the band in the last 5 % of the run.
    pub late: usize,
    /// Sum of the defined times to band, s.
    pub time_sum_s: f64,
    /// Slowest defined time to band, s, and its run.
    pub slowest: Option<(f64, String)>,
    /// Largest overshoot, mm, and its run.
    pub largest_overshoot: Option<(f64, String)>,
    /// Largest RMS error, mm.
    pub worst_rms_mm: f64,
    /// Runs that tripped a fault, per fault name.
    pub faults: BTreeMap<String, usize>,
}

/// Whether a run entered the band only in the last 5 % of its duration (its time to band then
/// says little more than that the run ended).
pub fn entered_late(m: &Metrics) -> bool {
    m.time_to_band_s
        .is_some_and(|t| t > 0.0 && t >= 0.95 * m.rms_window_s[1])
}

impl Kept {
    /// An empty set for `campaign`.
    pub fn new<S: RunSet + ?Sized>(set: &S) -> Self {
        let runs_per_case = set.case_counts();
        Self {
            runs: BTreeMap::new(),
            faults: Vec::new(),
            summaries: vec![CaseSummary::default(); runs_per_case.len()],
            random: (0..runs_per_case.len()).map(|c| set.random(c)).collect(),
            groups: Vec::new(),
            case_names: set.meta().cases.iter().map(|c| c.name.clone()).collect(),
            runs_per_case,
        }
    }

    /// Counts one finished run into its case's summary.
    pub fn observe(&mut self, spec: &RunSpec, m: &Metrics) {
        self.observe_run(None, spec.case, &spec.id, &spec.point, &Observation::of(m));
    }

    /// Counts one finished run (run `index` when known, of `case`, with its id and point) into
    /// its case's summary and, in a random case, its matrix point's statistics.
    pub fn observe_run(
        &mut self,
        index: Option<usize>,
        case: usize,
        id: &str,
        point: &[(String, toml::Value)],
        m: &Observation,
    ) {
        let Some(s) = self.summaries.get_mut(case) else {
            return;
        };
        s.runs += 1;
        if let Some(t) = m.time_to_band_s {
            s.in_band += 1;
            s.time_sum_s += t;
            if m.late {
                s.late += 1;
            }
            if s.slowest.as_ref().is_none_or(|(w, _)| t > *w) {
                s.slowest = Some((t, id.to_string()));
            }
        }
        if let Some(o) = m.overshoot_mm
            && s.largest_overshoot.as_ref().is_none_or(|(w, _)| o > *w)
        {
            s.largest_overshoot = Some((o, id.to_string()));
        }
        s.worst_rms_mm = s.worst_rms_mm.max(m.rms_error_mm);
        if m.fault_time_s.is_some() {
            *s.faults.entry(m.fault.clone()).or_insert(0) += 1;
        }
        let Some(Some(random)) = self.random.get(case) else {
            return;
        };
        let matrix: Vec<(String, toml::Value)> = point
            .iter()
            .filter(|(k, _)| !random.keys.iter().any(|(r, _)| r == k))
            .cloned()
            .collect();
        let name = self.case_names.get(case).map_or("", String::as_str);
        let at = self
            .groups
            .iter()
            .position(|g| g.case == *name && g.point == matrix);
        let group = match at {
            Some(at) => &mut self.groups[at],
            None => {
                let tolerance = random.overshoot_tolerance_mm;
                self.groups.push(GroupStats::new(name, matrix, tolerance));
                self.groups.last_mut().expect("just pushed")
            }
        };
        group.add(index, id, point, m);
    }

    /// The random cases' statistics as `results.json`'s `random` list (`None` without a
    /// random case).
    pub fn random_summary(&self) -> Option<serde_json::Value> {
        if self.random.iter().all(Option::is_none) {
            return None;
        }
        serde_json::to_value(self.finished_groups()).ok()
    }

    /// The groups with their summaries filled in.
    pub fn finished_groups(&self) -> Vec<GroupStats> {
        self.groups
            .iter()
            .map(|g| {
                let mut g = g.clone();
                g.finish();
                g
            })
            .collect()
    }

    /// The metrics of run `index`, if kept.
    pub fn metrics(&self, index: usize) -> Option<&pneubench_sim::Metrics> {
        self.runs.get(&index).map(|r| &r.outcome.metrics)
    }
}
