//! Automatic tuning of a scheme's gains (the thesis tuned by hand, sections 4.6 and 5.3).
//!
//! Particle swarm optimisation (argmin's `ParticleSwarm`, seeded) over the logarithms of the
//! scheme's gains within search bounds ([`bounds`]: defaults, a case set's `[bounds]` table,
//! `--bound GAIN=LOW:HIGH`; a tuned gain left on a bound is flagged in the result). For the
//! predicting schemes (psmc, dsmc) a bound may also name a key of the move profile and its
//! landing (`move_acceleration_mps2`, `move_speed_mps`, `move_landing_speed_mps`,
//! `move_landing_m`; [`bounds::MoveKey`]), which the swarm then searches with the gains, every
//! case taking the candidate's value; opt-in: without such a bound every case keeps CONFIG's
//! move profile and the search is the gains' alone, bit for bit as before.
//!
//! **Objective** (worst case over the case set, with hard constraints). Each case's run has a
//! *violation* ([`case_violation`], mm-like units, 0 when it meets every constraint):
//!
//! ```text
//! violation = max(0, overshoot_mm - one count)      (no overshoot beyond one encoder count)
//!           + max(0, sse_mm - 0.1)                  (steady-state error at most 0.1 mm)
//!           + [never settles in the band] 1
//!           + [a supervisor fault latched] 1
//! ```
//!
//! (one count is the rig's encoder resolution, 0.0127 mm at 2000 counts per inch) and a
//! *merit*: its time to band over its time-optimal bound (`time_optimal_bound_s`, rest to rest
//! with the maximum force, friction, valve lag and dead time; the time to band in seconds where
//! the case has no bound). A candidate is *feasible* when every case's violation is 0; its cost
//! is then the worst merit, the worst ratio to the bound. An infeasible candidate costs
//! [`INFEASIBLE`] plus the sum of its cases' violations: ranked behind every feasible one (a
//! merit is below [`INFEASIBLE`] by construction, [`case_merit`] caps it there), and among the
//! infeasible by how far they miss, which steers the swarm to the feasible region. Non-finite
//! costs are mapped to [`NON_FINITE`] (argmin issue 601). The search ranges lie inside those the
//! law accepts (`pneubench_core::law_parameters`), and every candidate passes the law's own
//! validation before it runs (a refused one costs [`NON_FINITE`]). Each candidate's cases run
//! in parallel.
//!
//! **Case sets.** The default is the robust set `campaigns/tune_robust.toml` ([`ROBUST`]): loads
//! known and unknown to the law up to 1 kg, dead times of 20 to 40 ms, friction within 40 % of
//! nominal, the twin's candidate plants and seeded random rigs, 40 cases. The chapter 5 set of
//! earlier versions stays selectable by its file (`campaigns/tune_chapter_5.toml`, the built-in
//! campaign `tune_chapter_5`).
//!
//! After the search, the tuned gains and the baseline (Table 4.1 for the thesis's schemes, the
//! law's default gains for the others) also run a held-out case set the swarm never saw (by
//! default `campaigns/tune_held_out.toml`, [`HELD_OUT`]: other targets, loads, dead times,
//! frictions, plants and random draws), so the output shows whether the tuned gains generalise
//! beyond the cases they were fitted on.

pub mod bounds;
mod report;

pub use bounds::{MoveKey, OnBound, SearchBound};

/// The default tuning case set (`campaigns/tune_robust.toml`, the built-in campaign
/// `tune_robust`): 40 steps on the always-on dead-time rig with loads 0 and 1 kg known and 0.5
/// and 1 kg unknown to the law, dead times of 20 and 40 ms, friction 40 % below and above
/// nominal, the twin's candidate plants with 1 kg unknown (vent dead time, second-order valve,
/// 5 m lines, trapped idle chamber with a bias), the vent dead time with 0.5 and 1 kg known,
/// and 8 seeded random rigs.
pub const ROBUST: &str = include_str!("../campaigns/tune_robust.toml");

/// The name of the default tuning case set as a built-in campaign.
pub const ROBUST_NAME: &str = "tune_robust";

/// The schemes `tune` searches the gains of (the sliding-mode laws; PID and PVA have gains of
/// their own, `[controller] kp` and the rest, which it does not tune).
pub const TUNABLE: [SchemeName; 5] = [
    SchemeName::Smc1,
    SchemeName::Smc2,
    SchemeName::Smc3,
    SchemeName::Psmc,
    SchemeName::Dsmc,
];

/// The default held-out case set (`campaigns/tune_held_out.toml`): targets 12.7, 50.8 and
/// 88.9 mm, known loads 0.2 and 0.7 kg, unknown loads 0.3 and 0.8 kg, dead times of 25 and 35 ms,
/// friction 30 % below and 35 % above nominal, candidate plants the tuning set leaves out (the
/// orifice chambers with the vent dead time, 2 m lines, a higher friction at the back cap) and
/// 8 random rigs of other draws, none of them in the default tuning set.
pub const HELD_OUT: &str = include_str!("../campaigns/tune_held_out.toml");

/// The cost from which infeasible candidates start (their total violation is added).
pub const INFEASIBLE: f64 = 1e6;

/// The cost of a candidate the law refuses or whose cost is not finite.
pub const NON_FINITE: f64 = 1e12;

/// The steady-state error a case may have, mm (a hard constraint).
pub const SSE_LIMIT_MM: f64 = 0.1;

/// The overshoot a case may have, encoder counts (a hard constraint).
pub const OVERSHOOT_LIMIT_COUNTS: f64 = 1.0;

use crate::campaign::{Campaign, CampaignError};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::particleswarm::ParticleSwarm;
use bounds::Knob;
use pneubench_core::move_profile::MoveProfile;
use pneubench_core::rng::PortableRng;
use pneubench_core::{LawParameter, ParameterError, Scheme, SlidingModeGains};
use pneubench_sim::config::{SchemeName, name_of};
use pneubench_sim::{Config, Metrics};
use rayon::prelude::*;
use serde::Serialize;

/// The gains being tuned, as `[controller]` keys.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Gains {
    /// Sliding-line slope, 1/s.
    pub lambda: f64,
    /// Switching gain.
    pub k: f64,
    /// Boundary layer, m/s.
    pub boundary: f64,
    /// Scheme 2 exponent.
    pub exponent: f64,
    /// Scheme 3 constant-rate term.
    pub zeta: f64,
}

/// One searched move-profile key and its value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MoveSetting {
    /// The `[controller]` key (`move_landing_m`, ...).
    pub key: &'static str,
    /// Its value, in the key's unit (m/s^2, m/s or m).
    pub value: f64,
    #[serde(skip)]
    move_key: MoveKey,
}

/// A candidate of the search: gains, and the values of the searched move keys (empty unless a
/// bound names one; every case keeps its own move profile for the others).
#[derive(Debug, Clone, PartialEq)]
struct Candidate {
    gains: Gains,
    moves: Vec<MoveSetting>,
}

/// How one case went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseResult {
    /// Run id of the case set.
    pub case: String,
    /// Its metrics.
    pub metrics: Metrics,
    /// How far it misses the hard constraints ([`case_violation`]; 0: it meets them).
    pub violation: f64,
    /// Its merit ([`case_merit`]: time to band over the bound).
    pub merit: f64,
    /// Its cost: the merit if it meets the constraints, else [`INFEASIBLE`] plus the violation.
    pub cost: f64,
}

/// The result of tuning.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneResult {
    /// Scheme.
    pub scheme: SchemeName,
    /// True when the search found no gains better than the baseline on the tuning cases: then
    /// `tuned` is the baseline (a warning says so).
    pub kept_baseline: bool,
    /// Tuned gains.
    pub tuned: Gains,
    /// The Table 4.1 gains.
    pub baseline: Gains,
    /// The tuned values of the searched move-profile keys, in search order (with the gains
    /// when `kept_baseline`: then CONFIG's values); empty, and absent from the JSON, unless a
    /// bound names a move key.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub tuned_move: Vec<MoveSetting>,
    /// The same keys' values in CONFIG's `[controller]`, which the baseline runs with.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub baseline_move: Vec<MoveSetting>,
    /// Cases with the tuned gains.
    pub tuned_cases: Vec<CaseResult>,
    /// Cases with Table 4.1.
    pub baseline_cases: Vec<CaseResult>,
    /// The objective of the tuned gains: their worst merit if feasible, else [`INFEASIBLE`]
    /// plus their total violation.
    pub tuned_cost: f64,
    /// The objective of the baseline gains.
    pub baseline_cost: f64,
    /// Whether the tuned gains meet every hard constraint on every case.
    pub tuned_feasible: bool,
    /// Whether the baseline gains do.
    pub baseline_feasible: bool,
    /// Objective evaluations.
    pub evaluations: u64,
    /// Evaluations in which a case tripped a supervisor fault (named per case in
    /// `metrics.fault`).
    pub faulted_candidates: u64,
    /// The search bounds used, gain by gain (then the move keys searched).
    pub bounds: Vec<SearchBound>,
    /// The search's best gains and move keys that ended on a search bound (each also a
    /// warning on the terminal), also when the baseline was kept instead.
    pub on_bounds: Vec<OnBound>,
    /// The held-out cases (never seen by the swarm) with the tuned gains; empty without a
    /// held-out set.
    pub held_out_cases: Vec<CaseResult>,
    /// The held-out cases with Table 4.1.
    pub held_out_baseline_cases: Vec<CaseResult>,
    /// The objective of the tuned gains on the held-out set (`None` without one).
    pub held_out_cost: Option<f64>,
    /// The objective of the baseline gains on the held-out set.
    pub held_out_baseline_cost: Option<f64>,
}

/// Particle swarm budget.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// Particles.
    pub particles: usize,
    /// Iterations.
    pub iterations: u64,
    /// Seed of the swarm.
    pub seed: u64,
}

/// The core's scheme of a config scheme name.
fn core_scheme(scheme: SchemeName) -> Scheme {
    scheme
}

/// The swarm's box: the logarithms of the search bounds.
fn log_box(bounds: &[SearchBound]) -> (Vec<f64>, Vec<f64>) {
    bounds.iter().map(|b| (b.low.ln(), b.high.ln())).unzip()
}

/// The candidate at a point of the swarm: its gains (`base` for those not searched) and the
/// searched move keys' values, each clamped to its bounds in its own units, so that the
/// rounding of `exp(ln(x))` (0.1 comes back as 0.10000000000000002) never leaves a bound.
fn candidate_of(bounds: &[SearchBound], p: &[f64], base: Gains) -> Candidate {
    let mut g = base;
    let mut moves = Vec::new();
    for (bound, x) in bounds.iter().zip(p) {
        let value = x.exp().clamp(bound.low, bound.high);
        match bound.knob {
            Knob::Gain(LawParameter::Lambda) => g.lambda = value,
            Knob::Gain(LawParameter::K) => g.k = value,
            Knob::Gain(LawParameter::Boundary) => g.boundary = value,
            Knob::Gain(LawParameter::Exponent) => g.exponent = value,
            Knob::Gain(LawParameter::Zeta) => g.zeta = value,
            Knob::Gain(_) => {}
            Knob::Move(key) => moves.push(MoveSetting {
                key: key.key(),
                value,
                move_key: key,
            }),
        }
    }
    Candidate { gains: g, moves }
}

impl Gains {
    /// The core's gains.
    pub fn to_core(&self) -> SlidingModeGains {
        SlidingModeGains {
            lambda: self.lambda,
            k: self.k,
            boundary: self.boundary,
            exponent: self.exponent,
            zeta: self.zeta,
        }
    }

    /// Checks the gains `scheme` uses with the law's own validation
    /// ([`SlidingModeGains::validate`]).
    pub fn validate(&self, scheme: SchemeName) -> Result<(), ParameterError> {
        self.to_core().validate(core_scheme(scheme))
    }
}

/// How far one run misses the hard constraints (0: it meets them), as the module documents:
/// overshoot beyond `count_mm` (one encoder count) and a steady-state error beyond
/// [`SSE_LIMIT_MM`], in mm, plus 1 if it never settles in the band and 1 if a supervisor fault
/// latched.
pub fn case_violation(metrics: &Metrics, count_mm: f64) -> f64 {
    let allowed = OVERSHOOT_LIMIT_COUNTS * count_mm;
    let overshoot = (metrics.overshoot_mm.unwrap_or(0.0) - allowed).max(0.0);
    let sse = (metrics.sse_mm.unwrap_or(0.0) - SSE_LIMIT_MM).max(0.0);
    let unsettled = if metrics.time_to_band_s.is_none() {
        1.0
    } else {
        0.0
    };
    let fault = if metrics.fault_time_s.is_some() {
        1.0
    } else {
        0.0
    };
    let violation = overshoot + sse + unsettled + fault;
    if violation.is_finite() {
        violation
    } else {
        NON_FINITE
    }
}

/// The merit of one run (lower is better): its time to band over its time-optimal bound, or
/// the time to band in seconds where it has no bound; the run's duration + 1 s where it never
/// settles; capped below [`INFEASIBLE`].
pub fn case_merit(metrics: &Metrics, duration_s: f64) -> f64 {
    let time = metrics.time_to_band_s.unwrap_or(duration_s + 1.0);
    let merit = match metrics.time_optimal_bound_s {
        Some(bound) if bound > 0.0 => time / bound,
        _ => time,
    };
    if merit.is_finite() {
        merit.min(INFEASIBLE * 0.5)
    } else {
        INFEASIBLE * 0.5
    }
}

/// The objective of a candidate over its cases: the worst merit if every case meets the
/// constraints, else [`INFEASIBLE`] plus the sum of the violations.
pub fn objective(cases: &[CaseResult]) -> f64 {
    let violation: f64 = cases.iter().map(|c| c.violation).sum();
    let cost = if violation > 0.0 {
        INFEASIBLE + violation
    } else {
        cases.iter().map(|c| c.merit).fold(0.0, f64::max)
    };
    if cost.is_finite() {
        cost.min(NON_FINITE)
    } else {
        NON_FINITE
    }
}

/// Whether every case meets the hard constraints.
pub fn feasible(cases: &[CaseResult]) -> bool {
    cases.iter().all(|c| c.violation == 0.0)
}

/// The cases of a tuning run: the case set's runs on the rig of `config`.
pub struct Tuner<'a> {
    cases: Campaign,
    held_out: Option<Campaign>,
    defaults: toml::Table,
    bounds: Vec<SearchBound>,
    scheme: SchemeName,
    /// CONFIG's move profile (the baseline's values of searched move keys).
    config_profile: MoveProfile,
    progress: &'a (dyn Fn() + Sync),
    evaluations: std::sync::atomic::AtomicU64,
    faulted: std::sync::atomic::AtomicU64,
}

impl<'a> Tuner<'a> {
    /// A tuner for `scheme` on the rig of `config` (as TOML text) over the case set (a campaign
    /// file's text; its runs are the cases, their controller replaced by the candidate). The
    /// case set may hold a `[bounds]` table (`gain = [LOW, HIGH]`) over the default bounds; no
    /// held-out set until [`Tuner::with_held_out`].
    pub fn new(
        config_toml: &str,
        config_origin: &str,
        case_set_toml: &str,
        case_set_origin: &str,
        scheme: SchemeName,
        progress: &'a (dyn Fn() + Sync),
    ) -> Result<Self, CampaignError> {
        let mut defaults: toml::Table = toml::from_str(config_toml)
            .map_err(|e: toml::de::Error| invalid(config_origin, e.to_string()))?;
        // The rig's own config is checked whole first.
        let config = Config::from_toml_str(config_toml, config_origin)
            .map_err(|e| invalid(config_origin, e.to_string()))?;
        // (The control period does not enter the move profile.)
        let config_profile = config
            .controller
            .predictor(&config.plant, 1e-3)
            .move_profile;
        let controller = defaults
            .entry("controller")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(c) = controller {
            c.insert("scheme".into(), toml::Value::String(name_of(&scheme)));
        }
        let mut bounds = bounds::default_bounds(scheme);
        let (cases, table) = case_set(&defaults, case_set_toml, case_set_origin)?;
        if let Some(table) = table {
            bounds::apply_table(&mut bounds, scheme, &table, case_set_origin)?;
        }
        Ok(Self {
            cases,
            held_out: None,
            defaults,
            bounds,
            scheme,
            config_profile,
            progress,
            evaluations: std::sync::atomic::AtomicU64::new(0),
            faulted: std::sync::atomic::AtomicU64::new(0),
        })
    }

    /// Adds a held-out case set (a campaign file's text, on the same rig and scheme), run after
    /// the search with the tuned gains and Table 4.1. A `[bounds]` table there is refused.
    pub fn with_held_out(mut self, toml_text: &str, origin: &str) -> Result<Self, CampaignError> {
        let (cases, table) = case_set(&self.defaults, toml_text, origin)?;
        if table.is_some() {
            return Err(invalid(
                origin,
                "[bounds] belongs in the tuning case set, not the held-out set".into(),
            ));
        }
        self.held_out = Some(cases);
        Ok(self)
    }

    /// Sets one gain's or move key's search range (a `--bound`, over the defaults and the case
    /// set's `[bounds]`); refused, naming the key, as [`bounds::set_bound`] says. The move keys'
    /// bounds are checked against every case when the search starts
    /// ([`bounds::check_move_bounds`]).
    pub fn set_bound(&mut self, gain: &str, low: f64, high: f64) -> Result<(), CampaignError> {
        bounds::set_bound(
            &mut self.bounds,
            self.scheme,
            gain,
            low,
            high,
            "--bound",
            "--bound",
        )
    }

    /// Checks the searched move keys' bounds against every case's move profile, tuning and
    /// held out ([`bounds::check_move_bounds`]); [`Tuner::tune`] does so first.
    pub fn check_bounds(&self) -> Result<(), CampaignError> {
        let cases = self
            .cases
            .runs
            .iter()
            .chain(self.held_out.iter().flat_map(|h| h.runs.iter()))
            .map(|r| (r.id.as_str(), &r.experiment.predictor.move_profile));
        bounds::check_move_bounds(&self.bounds, cases)
    }

    /// The search bounds in use.
    pub fn bounds(&self) -> &[SearchBound] {
        &self.bounds
    }

    /// The Table 4.1 gains of the scheme.
    pub fn baseline(&self) -> Gains {
        let g = pneubench_core::GainPreset::Table4_1.gains(core_scheme(self.scheme));
        Gains {
            lambda: g.lambda,
            k: g.k,
            boundary: g.boundary,
            exponent: g.exponent,
            zeta: g.zeta,
        }
    }

    /// Every case with `gains` (and each case's own move profile).
    pub fn evaluate(&self, gains: &Gains) -> Vec<CaseResult> {
        self.evaluate_candidate(&Candidate {
            gains: *gains,
            moves: Vec::new(),
        })
    }

    /// Every case with a candidate's gains and move keys.
    fn evaluate_candidate(&self, candidate: &Candidate) -> Vec<CaseResult> {
        let results = run_cases(&self.cases, candidate);
        (self.progress)();
        self.evaluations
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if results.iter().any(|c| c.metrics.fault_time_s.is_some()) {
            self.faulted
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        results
    }

    /// Tunes within `budget` (after [`Tuner::check_bounds`]).
    pub fn tune(&self, budget: Budget) -> Result<TuneResult, CampaignError> {
        self.check_bounds()?;
        let baseline = self.baseline();
        // The baseline keeps CONFIG's move profile: each case runs as its config says.
        let baseline_move: Vec<MoveSetting> = self
            .bounds
            .iter()
            .filter_map(|b| match b.knob {
                Knob::Move(key) => Some(MoveSetting {
                    key: key.key(),
                    value: key.of(&self.config_profile),
                    move_key: key,
                }),
                Knob::Gain(_) => None,
            })
            .collect();
        let base = Candidate {
            gains: baseline,
            moves: Vec::new(),
        };
        let problem = Objective {
            tuner: self,
            base: baseline,
        };
        let solver = ParticleSwarm::new(log_box(&self.bounds), budget.particles.max(2))
            .with_rng_generator(SwarmRng(PortableRng::seed_from_u64(budget.seed)));
        let fail = |e: argmin::core::Error| invalid("tune", e.to_string());
        let result = Executor::new(problem, solver)
            .configure(|state| state.max_iters(budget.iterations))
            .run()
            .map_err(fail)?;
        let state = result.state();
        let best = state
            .get_best_param()
            .ok_or_else(|| invalid("tune", "the swarm found no candidate".into()))?;
        let tuned = candidate_of(&self.bounds, &best.position, baseline);
        tuned.gains.validate(self.scheme).map_err(|e| {
            invalid(
                "tune",
                format!("the swarm's best gains are not usable: {e}"),
            )
        })?;
        let searched_cases = self.evaluate_candidate(&tuned);
        let baseline_cases = self.evaluate_candidate(&base);
        // The swarm never sees the baseline: when it found nothing better on the tuning cases,
        // the baseline is what tuning returns (and says so), never gains that do worse.
        let kept_baseline = objective(&baseline_cases) < objective(&searched_cases);
        let searched = tuned.clone();
        let (tuned, tuned_cases) = if kept_baseline {
            (base.clone(), baseline_cases.clone())
        } else {
            (tuned, searched_cases)
        };
        let (held_out_cases, held_out_baseline_cases) = match &self.held_out {
            Some(set) => (run_cases(set, &tuned), run_cases(set, &base)),
            None => (Vec::new(), Vec::new()),
        };
        // The search's best on a bound is worth a warning whether or not it was kept: a box
        // that is too tight is the likeliest reason the baseline won.
        let core = searched.gains.to_core();
        let on_bounds = bounds::on_bounds(&self.bounds, |knob| match knob {
            Knob::Gain(p) => p.of_gains(&core).unwrap_or(f64::NAN),
            Knob::Move(key) => searched
                .moves
                .iter()
                .find(|m| m.move_key == key)
                .map_or(f64::NAN, |m| m.value),
        });
        let tuned_move = if kept_baseline {
            baseline_move.clone()
        } else {
            tuned.moves
        };
        Ok(TuneResult {
            scheme: self.scheme,
            kept_baseline,
            tuned: tuned.gains,
            baseline,
            tuned_move,
            baseline_move,
            tuned_cost: objective(&tuned_cases),
            baseline_cost: objective(&baseline_cases),
            tuned_feasible: feasible(&tuned_cases),
            baseline_feasible: feasible(&baseline_cases),
            tuned_cases,
            baseline_cases,
            evaluations: self.evaluations.load(std::sync::atomic::Ordering::Relaxed),
            faulted_candidates: self.faulted.load(std::sync::atomic::Ordering::Relaxed),
            bounds: self.bounds.clone(),
            on_bounds,
            held_out_cost: self.held_out.as_ref().map(|_| objective(&held_out_cases)),
            held_out_baseline_cost: self
                .held_out
                .as_ref()
                .map(|_| objective(&held_out_baseline_cases)),
            held_out_cases,
            held_out_baseline_cases,
        })
    }
}

/// An error of the tuner naming `origin`.
fn invalid(origin: &str, message: String) -> CampaignError {
    CampaignError::Invalid {
        origin: origin.to_string(),
        message,
    }
}

/// A case set's campaign on the rig and scheme of `defaults` (the set's own `[defaults]` under
/// them), and its `[bounds]` table if it has one.
fn case_set(
    defaults: &toml::Table,
    text: &str,
    origin: &str,
) -> Result<(Campaign, Option<toml::Table>), CampaignError> {
    let mut set: toml::Table =
        toml::from_str(text).map_err(|e: toml::de::Error| invalid(origin, e.to_string()))?;
    let table = match set.remove("bounds") {
        None => None,
        Some(toml::Value::Table(t)) => Some(t),
        Some(_) => return Err(invalid(origin, "`bounds` must be a table".into())),
    };
    let merged = match set.remove("defaults") {
        Some(toml::Value::Table(mut own)) => {
            for (key, value) in defaults.clone() {
                own.insert(key, value);
            }
            own
        }
        _ => defaults.clone(),
    };
    set.insert("defaults".into(), toml::Value::Table(merged));
    let text = toml::to_string(&set).map_err(|e| invalid(origin, e.to_string()))?;
    Ok((Campaign::from_toml_str(&text, origin)?, table))
}

/// Every run of `cases` with a candidate's gains and move keys, in parallel.
fn run_cases(cases: &Campaign, candidate: &Candidate) -> Vec<CaseResult> {
    let gains = &candidate.gains;
    cases
        .runs
        .par_iter()
        .map(|run| {
            let mut experiment = run.experiment.clone();
            for m in &candidate.moves {
                m.move_key
                    .set(&mut experiment.predictor.move_profile, m.value);
            }
            let g = &mut experiment.law.gains;
            (g.lambda, g.k, g.boundary, g.exponent, g.zeta) = (
                gains.lambda,
                gains.k,
                gains.boundary,
                gains.exponent,
                gains.zeta,
            );
            let metrics = experiment.simulate().metrics;
            let cpm = experiment.plant.sensors.encoder_counts_per_m;
            let count_mm = if cpm > 0.0 { 1e3 / cpm } else { 0.0 };
            let violation = case_violation(&metrics, count_mm);
            let merit = case_merit(&metrics, experiment.duration_s());
            CaseResult {
                case: run.id.clone(),
                metrics,
                violation,
                merit,
                cost: if violation > 0.0 {
                    INFEASIBLE + violation
                } else {
                    merit
                },
            }
        })
        .collect()
}

struct Objective<'a, 'b> {
    tuner: &'b Tuner<'a>,
    base: Gains,
}

impl CostFunction for Objective<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
        let candidate = candidate_of(&self.tuner.bounds, p, self.base);
        // A candidate the law refuses is never simulated, and costs as a non-finite one.
        if candidate.gains.validate(self.tuner.scheme).is_err() {
            return Ok(NON_FINITE);
        }
        Ok(objective(&self.tuner.evaluate_candidate(&candidate)))
    }
}

/// The portable generator of the core, lent to argmin's swarm (which takes a `rand` 0.9
/// generator): the swarm's draws depend on our fixed algorithm, not on `rand`'s `StdRng`,
/// whose algorithm `rand` does not promise to keep.
struct SwarmRng(PortableRng);

impl rand09::RngCore for SwarmRng {
    fn next_u32(&mut self) -> u32 {
        self.0.next_u32()
    }

    fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    fn fill_bytes(&mut self, dest: &mut [u8]) {
        self.0.fill_bytes(dest);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every search range lies inside the range the law accepts, so the swarm never proposes a
    /// gain the config or the board would refuse.
    #[test]
    fn search_ranges_are_within_the_accepted_ranges() {
        for scheme in [SchemeName::Smc1, SchemeName::Smc2, SchemeName::Smc3] {
            let ranges = bounds::default_bounds(scheme);
            for b in &ranges {
                let range = pneubench_core::ParameterRange::closed(b.low, b.high);
                let Knob::Gain(parameter) = b.knob else {
                    panic!("{scheme:?}: a default bound on a move key")
                };
                assert!(
                    range.is_within(&parameter.accepted()),
                    "{scheme:?} {parameter}: {range} not within {}",
                    parameter.accepted()
                );
                assert!(parameter.used_by(core_scheme(scheme)));
            }
            // The corners of the log-space box give gains inside the ranges and accepted.
            let (low, high) = log_box(&ranges);
            let base = Gains {
                lambda: 1.0,
                k: 1.0,
                boundary: 1.0,
                exponent: 0.5,
                zeta: 1.0,
            };
            for corner in [&low, &high] {
                let g = candidate_of(&ranges, corner, base).gains;
                assert_eq!(g.validate(scheme), Ok(()), "{scheme:?} {g:?}");
                let core = g.to_core();
                for b in &ranges {
                    let Knob::Gain(parameter) = b.knob else {
                        unreachable!()
                    };
                    let value = parameter.of_gains(&core).unwrap();
                    assert!(
                        (b.low..=b.high).contains(&value),
                        "{scheme:?} {} = {value}",
                        b.gain
                    );
                }
            }
        }
    }

    #[test]
    fn refused_gains_are_named() {
        let mut g = Gains {
            lambda: 12.0,
            k: 32.0,
            boundary: 0.02,
            exponent: 0.1,
            zeta: 88.0,
        };
        g.boundary = -0.01;
        let error = g.validate(SchemeName::Smc1).unwrap_err();
        assert_eq!(error.parameter, LawParameter::Boundary);
        assert_eq!(error.value, -0.01);
    }
}
