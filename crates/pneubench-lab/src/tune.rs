//! Automatic tuning of a scheme's gains (the thesis tuned by hand, sections 4.6 and 5.3).
//!
//! Particle swarm optimisation (argmin's `ParticleSwarm`, seeded) over the logarithms of the
//! scheme's gains within bounds: `lambda` 2 to 60 1/s; `k` 2 to 46 N (scheme 1) or 10 to 1000
//! (schemes 2 and 3); `boundary` 0.002 to 0.1 m/s; `exponent` 0.02 to 0.9 (scheme 2); `zeta` 5 to
//! 1000 (scheme 3). The objective is the worst case over the case set of
//!
//! ```text
//! time_to_band_s (the run's duration + 1 s if it never settles)
//!   + [overshoot_mm > 0] (1 + 10 overshoot_mm)
//!   + [sse_mm > 0.1] (1 + 10 (sse_mm - 0.1))
//! ```
//!
//! so that no overshoot and an SSE within 0.1 mm come first, then speed. Each candidate's cases
//! run in parallel. Non-finite costs are mapped to a large value (argmin issue 601). The search
//! ranges are [`ParameterRange`]s inside those the law accepts (`pneubench_core::law_parameters`),
//! and every candidate passes the law's own validation before it runs.

use crate::campaign::{Campaign, CampaignError};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::particleswarm::ParticleSwarm;
use pneubench_core::rng::PortableRng;
use pneubench_core::{LawParameter, ParameterError, ParameterRange, Scheme, SlidingModeGains};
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

/// How one case went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseResult {
    /// Run id of the case set.
    pub case: String,
    /// Its metrics.
    pub metrics: Metrics,
    /// Its objective term.
    pub cost: f64,
}

/// The result of tuning.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneResult {
    /// Scheme.
    pub scheme: SchemeName,
    /// Tuned gains.
    pub tuned: Gains,
    /// The Table 4.1 gains.
    pub baseline: Gains,
    /// Cases with the tuned gains.
    pub tuned_cases: Vec<CaseResult>,
    /// Cases with Table 4.1.
    pub baseline_cases: Vec<CaseResult>,
    /// Worst case, tuned.
    pub tuned_cost: f64,
    /// Worst case, Table 4.1.
    pub baseline_cost: f64,
    /// Objective evaluations.
    pub evaluations: u64,
    /// Evaluations in which a case tripped a supervisor fault (named per case in
    /// `metrics.fault`).
    pub faulted_candidates: u64,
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
    match scheme {
        SchemeName::Smc1 => Scheme::Smc1,
        SchemeName::Smc2 => Scheme::Smc2,
        SchemeName::Smc3 => Scheme::Smc3,
        SchemeName::Psmc => Scheme::Psmc,
    }
}

/// The search range of each gain the scheme uses, in the gain's own units (lambda 1/s, k,
/// boundary m/s, then scheme 2's exponent or scheme 3's zeta): closed ranges inside the ranges
/// the law accepts ([`LawParameter::accepted`]; a test checks it).
fn linear_bounds(scheme: SchemeName) -> Vec<(LawParameter, ParameterRange)> {
    let k = match scheme {
        SchemeName::Smc1 | SchemeName::Psmc => ParameterRange::closed(2.0, 46.0),
        _ => ParameterRange::closed(10.0, 1000.0),
    };
    let mut bounds = vec![
        (LawParameter::Lambda, ParameterRange::closed(2.0, 60.0)),
        (LawParameter::K, k),
        (LawParameter::Boundary, ParameterRange::closed(0.002, 0.1)),
    ];
    match scheme {
        SchemeName::Smc1 | SchemeName::Psmc => {}
        SchemeName::Smc2 => {
            bounds.push((LawParameter::Exponent, ParameterRange::closed(0.02, 0.9)))
        }
        SchemeName::Smc3 => bounds.push((LawParameter::Zeta, ParameterRange::closed(5.0, 1000.0))),
    }
    bounds
}

/// The swarm searches the logarithms of the gains.
fn bounds(scheme: SchemeName) -> (Vec<f64>, Vec<f64>) {
    linear_bounds(scheme)
        .into_iter()
        .filter_map(|(_, range)| range.finite_ends())
        .map(|(low, high)| (low.ln(), high.ln()))
        .unzip()
}

/// The gains at a point of the swarm, clamped to their bounds in their own units, so that the
/// rounding of `exp(ln(x))` (0.1 comes back as 0.10000000000000002) never leaves a bound.
fn gains_of(scheme: SchemeName, p: &[f64], base: Gains) -> Gains {
    let mut g = base;
    for ((parameter, range), x) in linear_bounds(scheme).into_iter().zip(p) {
        let value = range.clamp(x.exp()).unwrap_or(f64::NAN);
        match parameter {
            LawParameter::Lambda => g.lambda = value,
            LawParameter::K => g.k = value,
            LawParameter::Boundary => g.boundary = value,
            LawParameter::Exponent => g.exponent = value,
            LawParameter::Zeta => g.zeta = value,
            _ => {}
        }
    }
    g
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

/// The objective term of one run.
pub fn case_cost(metrics: &Metrics, duration_s: f64) -> f64 {
    let mut cost = metrics.time_to_band_s.unwrap_or(duration_s + 1.0);
    let overshoot = metrics.overshoot_mm.unwrap_or(0.0);
    if overshoot > 0.0 {
        cost += 1.0 + 10.0 * overshoot;
    }
    let sse = metrics.sse_mm.unwrap_or(0.0);
    if sse > 0.1 {
        cost += 1.0 + 10.0 * (sse - 0.1);
    }
    if cost.is_finite() { cost } else { 1e6 }
}

/// The cases of a tuning run: the case set's runs on the rig of `config`.
pub struct Tuner<'a> {
    cases: Campaign,
    scheme: SchemeName,
    progress: &'a (dyn Fn() + Sync),
    evaluations: std::sync::atomic::AtomicU64,
    faulted: std::sync::atomic::AtomicU64,
}

impl<'a> Tuner<'a> {
    /// A tuner for `scheme` on the rig of `config` (as TOML text) over the case set (a campaign
    /// file's text; its runs are the cases, their controller replaced by the candidate).
    pub fn new(
        config_toml: &str,
        config_origin: &str,
        case_set_toml: &str,
        case_set_origin: &str,
        scheme: SchemeName,
        progress: &'a (dyn Fn() + Sync),
    ) -> Result<Self, CampaignError> {
        let invalid = |origin: &str, message: String| CampaignError::Invalid {
            origin: origin.to_string(),
            message,
        };
        let mut defaults: toml::Table = toml::from_str(config_toml)
            .map_err(|e: toml::de::Error| invalid(config_origin, e.to_string()))?;
        // The rig's own config is checked whole first.
        Config::from_toml_str(config_toml, config_origin)
            .map_err(|e| invalid(config_origin, e.to_string()))?;
        let controller = defaults
            .entry("controller")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(c) = controller {
            c.insert("scheme".into(), toml::Value::String(name_of(&scheme)));
        }
        let mut set: toml::Table = toml::from_str(case_set_toml)
            .map_err(|e: toml::de::Error| invalid(case_set_origin, e.to_string()))?;
        let merged = match set.remove("defaults") {
            Some(toml::Value::Table(mut own)) => {
                for (key, value) in defaults {
                    own.insert(key, value);
                }
                own
            }
            _ => defaults,
        };
        set.insert("defaults".into(), toml::Value::Table(merged));
        let text = toml::to_string(&set).map_err(|e| invalid(case_set_origin, e.to_string()))?;
        let cases = Campaign::from_toml_str(&text, case_set_origin)?;
        Ok(Self {
            cases,
            scheme,
            progress,
            evaluations: std::sync::atomic::AtomicU64::new(0),
            faulted: std::sync::atomic::AtomicU64::new(0),
        })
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

    /// Every case with `gains`.
    pub fn evaluate(&self, gains: &Gains) -> Vec<CaseResult> {
        let results: Vec<CaseResult> = self
            .cases
            .runs
            .par_iter()
            .map(|run| {
                let mut experiment = run.experiment.clone();
                let g = &mut experiment.law.gains;
                (g.lambda, g.k, g.boundary, g.exponent, g.zeta) = (
                    gains.lambda,
                    gains.k,
                    gains.boundary,
                    gains.exponent,
                    gains.zeta,
                );
                let metrics = experiment.simulate().metrics;
                let cost = case_cost(&metrics, experiment.duration_s());
                CaseResult {
                    case: run.id.clone(),
                    metrics,
                    cost,
                }
            })
            .collect();
        (self.progress)();
        self.evaluations
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        if results.iter().any(|c| c.metrics.fault_time_s.is_some()) {
            self.faulted
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        results
    }

    /// Tunes within `budget`.
    pub fn tune(&self, budget: Budget) -> Result<TuneResult, CampaignError> {
        let baseline = self.baseline();
        let problem = Objective {
            tuner: self,
            base: baseline,
        };
        let solver = ParticleSwarm::new(bounds(self.scheme), budget.particles.max(2))
            .with_rng_generator(SwarmRng(PortableRng::seed_from_u64(budget.seed)));
        let fail = |e: argmin::core::Error| CampaignError::Invalid {
            origin: "tune".into(),
            message: e.to_string(),
        };
        let result = Executor::new(problem, solver)
            .configure(|state| state.max_iters(budget.iterations))
            .run()
            .map_err(fail)?;
        let state = result.state();
        let best = state
            .get_best_param()
            .ok_or_else(|| CampaignError::Invalid {
                origin: "tune".into(),
                message: "the swarm found no candidate".into(),
            })?;
        let tuned = gains_of(self.scheme, &best.position, baseline);
        tuned
            .validate(self.scheme)
            .map_err(|e| CampaignError::Invalid {
                origin: "tune".into(),
                message: format!("the swarm's best gains are not usable: {e}"),
            })?;
        let tuned_cases = self.evaluate(&tuned);
        let baseline_cases = self.evaluate(&baseline);
        let worst = |cases: &[CaseResult]| cases.iter().map(|c| c.cost).fold(0.0, f64::max);
        Ok(TuneResult {
            scheme: self.scheme,
            tuned,
            baseline,
            tuned_cost: worst(&tuned_cases),
            baseline_cost: worst(&baseline_cases),
            tuned_cases,
            baseline_cases,
            evaluations: self.evaluations.load(std::sync::atomic::Ordering::Relaxed),
            faulted_candidates: self.faulted.load(std::sync::atomic::Ordering::Relaxed),
        })
    }
}

struct Objective<'a, 'b> {
    tuner: &'b Tuner<'a>,
    base: Gains,
}

impl CostFunction for Objective<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
        let gains = gains_of(self.tuner.scheme, p, self.base);
        // A candidate the law refuses is never simulated, and costs as a non-finite one.
        if gains.validate(self.tuner.scheme).is_err() {
            return Ok(1e6);
        }
        let worst = self
            .tuner
            .evaluate(&gains)
            .iter()
            .map(|c| c.cost)
            .fold(0.0, f64::max);
        Ok(if worst.is_finite() { worst } else { 1e6 })
    }
}

impl TuneResult {
    /// The tuned gains as a `[controller]` section.
    pub fn to_controller_toml(&self) -> String {
        let g = &self.tuned;
        let mut out = format!(
            "# Tuned by pneubench tune: worst-case objective {:.4} (Table 4.1: {:.4}).\n[controller]\nscheme = \"{}\"\nlambda = {:.4}\nk = {:.4}\nboundary = {:.6}\n",
            self.tuned_cost,
            self.baseline_cost,
            name_of(&self.scheme),
            g.lambda,
            g.k,
            g.boundary
        );
        match self.scheme {
            SchemeName::Smc1 | SchemeName::Psmc => {}
            SchemeName::Smc2 => out += &format!("exponent = {:.4}\n", g.exponent),
            SchemeName::Smc3 => out += &format!("zeta = {:.4}\n", g.zeta),
        }
        out
    }

    /// A plain-text table, tuned against Table 4.1, case by case.
    pub fn table(&self) -> String {
        let show = |v: Option<f64>, d: usize| v.map_or("none".to_string(), |v| format!("{v:.d$}"));
        let mut out = format!(
            "{:<28} {:>22} {:>22}\n{:<28} {:>7} {:>7} {:>6} {:>7} {:>7} {:>6}\n",
            "case", "tuned", "Table 4.1", "", "t_band", "over", "sse", "t_band", "over", "sse"
        );
        for (t, b) in self.tuned_cases.iter().zip(&self.baseline_cases) {
            out += &format!(
                "{:<28} {:>7} {:>7} {:>6} {:>7} {:>7} {:>6}\n",
                t.case,
                show(t.metrics.time_to_band_s, 3),
                show(t.metrics.overshoot_mm, 3),
                show(t.metrics.sse_mm, 3),
                show(b.metrics.time_to_band_s, 3),
                show(b.metrics.overshoot_mm, 3),
                show(b.metrics.sse_mm, 3)
            );
            for (which, m) in [("tuned", &t.metrics), ("Table 4.1", &b.metrics)] {
                if let Some(time) = m.fault_time_s {
                    out += &format!(
                        "  FAULT with the {which} gains: {} at {time:.3} s ({})\n",
                        m.fault,
                        pneubench_sim::fault_meaning(&m.fault)
                    );
                }
            }
        }
        let worst = |cases: &[CaseResult], f: &dyn Fn(&Metrics) -> Option<f64>| {
            cases
                .iter()
                .map(|c| f(&c.metrics).unwrap_or(f64::INFINITY))
                .fold(0.0, f64::max)
        };
        out += &format!(
            "{:<28} {:>7} {:>7} {:>6} {:>7} {:>7} {:>6}\n",
            "worst case",
            format!("{:.3}", worst(&self.tuned_cases, &|m| m.time_to_band_s)),
            format!("{:.3}", worst(&self.tuned_cases, &|m| m.overshoot_mm)),
            format!("{:.3}", worst(&self.tuned_cases, &|m| m.sse_mm)),
            format!("{:.3}", worst(&self.baseline_cases, &|m| m.time_to_band_s)),
            format!("{:.3}", worst(&self.baseline_cases, &|m| m.overshoot_mm)),
            format!("{:.3}", worst(&self.baseline_cases, &|m| m.sse_mm))
        );
        if self.faulted_candidates > 0 {
            out += &format!(
                "{} of {} candidates tripped a supervisor fault in at least one case\n",
                self.faulted_candidates, self.evaluations
            );
        }
        out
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
            let ranges = linear_bounds(scheme);
            for (parameter, range) in &ranges {
                assert!(
                    range.is_within(&parameter.accepted()),
                    "{scheme:?} {parameter}: {range} not within {}",
                    parameter.accepted()
                );
                assert!(parameter.used_by(core_scheme(scheme)));
            }
            // The corners of the log-space box give gains inside the ranges and accepted.
            let (low, high) = bounds(scheme);
            let base = Gains {
                lambda: 1.0,
                k: 1.0,
                boundary: 1.0,
                exponent: 0.5,
                zeta: 1.0,
            };
            for corner in [&low, &high] {
                let g = gains_of(scheme, corner, base);
                assert_eq!(g.validate(scheme), Ok(()), "{scheme:?} {g:?}");
                let core = g.to_core();
                for (parameter, range) in &ranges {
                    let value = parameter.of_gains(&core).unwrap();
                    assert!(range.contains(value), "{scheme:?} {parameter} = {value}");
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
