//! Calibration of candidate plants on the thesis's chapter 5 (`pneubench calibrate`).
//!
//! Each candidate ([`candidates`]: a row of data, `[plant]` keys over the chapter 5 rig and a
//! small fixed set of free parameters) is fitted on Tables 5.1 to 5.6 and the section 5.2.1.3
//! weights up to 500 g ([`targets`]) by a deterministic, bounded search ([`search`]) of the loss
//! of [`loss`] (the pattern, then the final positions, then the first times in band as a
//! distribution), every evaluation's runs in parallel on the lab's runner ([`evaluate`]). Then
//! every candidate is scored on the held-out Tables 5.7 to 5.11 and the sine, and ranked by the
//! held-out deviance ([`score`]). The held-out tables never enter the fit: the fitted set's
//! campaign holds only the fitted tables.

pub mod candidates;
pub mod evaluate;
pub mod html;
pub mod loss;
pub mod output;
pub mod score;
pub mod search;
pub mod targets;

use crate::campaign::CampaignError;
use candidates::{Candidate, FreeParameter, Scale, Skipped};
use evaluate::Modelled;
use loss::{LossTerms, LossWeights};
use score::HeldOutScore;
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use targets::{Observation, Setup};

/// Parameters within this fraction of the range of a bound are "on the bound".
pub const ON_BOUND: f64 = 1e-3;

/// How to calibrate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Settings {
    /// Loss evaluations per candidate (each runs the fitted set once).
    pub budget: usize,
    /// Seed of the search's design.
    pub seed: u64,
    /// Worker threads.
    #[serde(skip)]
    pub threads: usize,
    /// The loss.
    pub weights: LossWeights,
}

/// A fitted parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fitted {
    /// Config key.
    pub key: String,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// Scale.
    pub scale: Scale,
    /// Start.
    pub start: f64,
    /// Fitted value.
    pub value: f64,
    /// Whether it ended on a bound (within [`ON_BOUND`] of the range).
    pub on_bound: bool,
}

/// One case of one candidate: the thesis and the model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseRow {
    /// `fitted` or `held_out`.
    pub set: &'static str,
    /// The thesis's values.
    pub thesis: Observation,
    /// The model's.
    pub model: Modelled,
}

/// One calibrated candidate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateResult {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Sources.
    pub sources: Vec<String>,
    /// Its `[plant]` keys (fixed).
    pub plant: toml::Table,
    /// Free parameters, fitted.
    pub fitted: Vec<Fitted>,
    /// Loss evaluations made.
    pub evaluations: usize,
    /// Loss terms on the fitted set.
    pub fit_loss: LossTerms,
    /// Loss terms on the held-out set (with the sine).
    pub held_out_loss: LossTerms,
    /// The same figures on the fitted set (what the fit reached).
    pub fitted_score: HeldOutScore,
    /// Held-out figures.
    pub held_out: HeldOutScore,
    /// AIC on the fitted set, 2 L_fit + 2 k (reported, not ranked by).
    pub aic_fit: f64,
    /// The criterion: held-out deviance, 2 L_held_out.
    pub criterion: f64,
    /// Rank (1 the best).
    pub rank: usize,
    /// Candidates whose criterion is within [`score::INDISTINGUISHABLE`].
    pub indistinguishable_from: Vec<String>,
    /// Runs (fitted and held out) in which the supervisor latched a fault.
    pub faulted_runs: usize,
    /// Warnings (a parameter on a bound).
    pub warnings: Vec<String>,
    /// Case by case.
    pub cases: Vec<CaseRow>,
}

/// A whole calibration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    /// Settings.
    pub settings: Settings,
    /// Fitted table ids.
    pub fitted_tables: Vec<String>,
    /// Held-out table ids.
    pub held_out_tables: Vec<String>,
    /// How candidates are ranked, in words.
    pub criterion: &'static str,
    /// Deviance difference within which candidates cannot be told apart.
    pub indistinguishable_within: f64,
    /// The sine RMS window start, s.
    pub sine_window_start_s: f64,
    /// Candidates, in rank order.
    pub candidates: Vec<CandidateResult>,
    /// Optional candidates this build's plant cannot run.
    pub skipped: Vec<Skipped>,
}

/// Calibration could not go on.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// The candidates file.
    #[error(transparent)]
    Candidates(#[from] candidates::CandidateError),
    /// A run or the reference campaign.
    #[error(transparent)]
    Campaign(#[from] CampaignError),
    /// A setting.
    #[error("{0}")]
    Settings(String),
}

fn values_at(candidate: &Candidate, unit: &[f64]) -> Vec<f64> {
    candidate
        .free
        .iter()
        .zip(unit)
        .map(|(p, u)| p.value_at(*u))
        .collect()
}

/// Checks a candidate's config at its start and both corners of its bounds: `Ok(None)` when it
/// runs, `Ok(Some(reason))` when an optional candidate cannot, an error naming the file, row
/// and key otherwise.
pub fn check_candidate(
    setup: &Setup,
    candidate: &Candidate,
    row: usize,
    origin: &str,
) -> Result<Option<String>, candidates::CandidateError> {
    let corners: [Vec<f64>; 3] = [
        candidate.start(),
        candidate.free.iter().map(|p| p.lower).collect(),
        candidate.free.iter().map(|p| p.upper).collect(),
    ];
    for (what, values) in ["start", "lower bounds", "upper bounds"]
        .iter()
        .zip(corners)
    {
        let plant = candidate.plant_with(&values);
        if let Err(e) = setup.run_set(&setup.targets.fitted, &plant) {
            let reason = format!("its [plant] at its {what} is refused: {e}");
            if candidate.optional {
                return Ok(Some(reason));
            }
            return Err(candidates::CandidateError {
                origin: origin.to_string(),
                message: format!("candidate {row} (`{}`): {reason}", candidate.name),
            });
        }
    }
    Ok(None)
}

/// Fits one candidate, then scores it on the held-out set. `progress` is called after every
/// evaluation; `cancel` stops the runs (an error).
pub fn calibrate_one(
    setup: &Setup,
    candidate: &Candidate,
    settings: &Settings,
    cancel: &AtomicBool,
    progress: &(dyn Fn() + Sync),
) -> Result<CandidateResult, CalibrateError> {
    let targets = &setup.targets;
    let fit_observations: Vec<Observation> = setup
        .run_set(&targets.fitted, &candidate.plant_with(&candidate.start()))?
        .observations
        .into_iter()
        .map(|(o, _)| o)
        .collect();
    let w = &settings.weights;
    let mut objective = |unit: &[f64]| -> Result<f64, CampaignError> {
        let plant = candidate.plant_with(&values_at(candidate, unit));
        let value = match setup.run_set(&targets.fitted, &plant) {
            // A point inside the bounds whose config is refused (a relation between keys).
            Err(CampaignError::Invalid { .. }) => f64::MAX,
            Err(e) => return Err(e),
            Ok(set) => {
                let modelled = evaluate::evaluate(&set, settings.threads, cancel)?;
                loss::loss(&fit_observations, &modelled, &targets.overshoot, w).total
            }
        };
        progress();
        Ok(value)
    };
    let start_unit: Vec<f64> = candidate
        .free
        .iter()
        .map(|p: &FreeParameter| p.unit_of(p.start))
        .collect();
    let found = search::minimise(&start_unit, settings.budget, settings.seed, &mut objective)?;
    let values = values_at(candidate, &found.unit);
    let Scored {
        fit_observations,
        fit_model,
        held_observations,
        held_model,
        fit_loss,
        held_out_loss,
        fitted_score,
        held_out,
    } = score_at(setup, candidate, &values, settings, cancel)?;
    let mut warnings = Vec::new();
    let fitted: Vec<Fitted> = candidate
        .free
        .iter()
        .zip(&found.unit)
        .zip(&values)
        .map(|((p, u), value)| {
            let on_bound = *u <= ON_BOUND || *u >= 1.0 - ON_BOUND;
            if on_bound {
                warnings.push(format!(
                    "{}: {} ended on a bound ({value} in [{}, {}]): the data push it there; \
                     widen the bound or read the fit as a limit",
                    candidate.name, p.key, p.lower, p.upper
                ));
            }
            Fitted {
                key: p.key.clone(),
                lower: p.lower,
                upper: p.upper,
                scale: p.scale,
                start: p.start,
                value: *value,
                on_bound,
            }
        })
        .collect();
    let rows = |set: &'static str, obs: &[Observation], model: &[Modelled]| -> Vec<CaseRow> {
        obs.iter()
            .zip(model)
            .map(|(o, m)| CaseRow {
                set,
                thesis: o.clone(),
                model: m.clone(),
            })
            .collect()
    };
    let mut cases = rows("fitted", &fit_observations, &fit_model);
    cases.extend(rows("held_out", &held_observations, &held_model));
    let faulted_runs = cases.iter().filter(|c| c.model.fault != "none").count();
    let k = candidate.free.len() as f64;
    Ok(CandidateResult {
        name: candidate.name.clone(),
        description: candidate.description.clone(),
        sources: candidate.sources.clone(),
        plant: candidate.plant.clone(),
        fitted,
        evaluations: found.evaluations,
        aic_fit: 2.0 * fit_loss.total + 2.0 * k,
        criterion: 2.0 * held_out_loss.total,
        fit_loss,
        held_out_loss,
        fitted_score,
        held_out,
        rank: 0,
        indistinguishable_from: Vec::new(),
        faulted_runs,
        warnings,
        cases,
    })
}

/// A candidate's runs and figures at given values of its free parameters.
pub struct Scored {
    /// The thesis's values on the fitted set.
    pub fit_observations: Vec<Observation>,
    /// The model's on the fitted set.
    pub fit_model: Vec<Modelled>,
    /// The thesis's values on the held-out set.
    pub held_observations: Vec<Observation>,
    /// The model's on the held-out set.
    pub held_model: Vec<Modelled>,
    /// Loss terms on the fitted set.
    pub fit_loss: LossTerms,
    /// Loss terms on the held-out set.
    pub held_out_loss: LossTerms,
    /// The figures on the fitted set.
    pub fitted_score: HeldOutScore,
    /// The figures on the held-out set.
    pub held_out: HeldOutScore,
}

/// Runs a candidate's fitted and held-out sets at `values` (its free parameters, in order)
/// and scores both: what [`calibrate_one`] reports for the values it found, and what a check of
/// shipped fitted values recomputes.
pub fn score_at(
    setup: &Setup,
    candidate: &Candidate,
    values: &[f64],
    settings: &Settings,
    cancel: &AtomicBool,
) -> Result<Scored, CalibrateError> {
    let targets = &setup.targets;
    let w = &settings.weights;
    let plant = candidate.plant_with(values);
    let fit_set = setup.run_set(&targets.fitted, &plant)?;
    let fit_model = evaluate::evaluate(&fit_set, settings.threads, cancel)?;
    let fit_observations: Vec<Observation> =
        fit_set.observations.into_iter().map(|(o, _)| o).collect();
    let held_set = setup.run_set(&targets.held_out, &plant)?;
    let held_model = evaluate::evaluate(&held_set, settings.threads, cancel)?;
    let held_observations: Vec<Observation> =
        held_set.observations.into_iter().map(|(o, _)| o).collect();
    let fit_loss = loss::loss(&fit_observations, &fit_model, &targets.overshoot, w);
    let held_out_loss = loss::loss(&held_observations, &held_model, &targets.overshoot, w);
    let fitted_score = score::held_out_score(&fit_observations, &fit_model, &targets.overshoot, w);
    let held_out = score::held_out_score(&held_observations, &held_model, &targets.overshoot, w);
    Ok(Scored {
        fit_observations,
        fit_model,
        held_observations,
        held_model,
        fit_loss,
        held_out_loss,
        fitted_score,
        held_out,
    })
}

/// The criterion in words (also in `calibration.json`).
pub const CRITERION: &str = "held-out deviance 2 L (the loss on Tables 5.7 to 5.11 and the sine \
    with the parameters fitted on Tables 5.1 to 5.6 and the weights up to 500 g): hold-out \
    validation; ties go to fewer free parameters";

/// Calibrates every candidate (in order) and ranks them.
pub fn calibrate(
    setup: &Setup,
    candidates: &[Candidate],
    skipped: Vec<Skipped>,
    settings: &Settings,
    cancel: &AtomicBool,
    progress: &(dyn Fn() + Sync),
) -> Result<Calibration, CalibrateError> {
    settings
        .weights
        .validate()
        .map_err(CalibrateError::Settings)?;
    if settings.budget == 0 {
        return Err(CalibrateError::Settings(
            "the budget must be at least 1".into(),
        ));
    }
    let mut results = Vec::with_capacity(candidates.len());
    for candidate in candidates {
        results.push(calibrate_one(setup, candidate, settings, cancel, progress)?);
    }
    let entries: Vec<(String, f64, usize)> = results
        .iter()
        .map(|r| (r.name.clone(), r.criterion, r.fitted.len()))
        .collect();
    for (result, (rank, close)) in results.iter_mut().zip(score::rank(&entries)) {
        result.rank = rank;
        result.indistinguishable_from = close;
    }
    results.sort_by_key(|r| r.rank);
    Ok(Calibration {
        settings: *settings,
        fitted_tables: setup.targets.fitted.clone(),
        held_out_tables: setup.targets.held_out.clone(),
        criterion: CRITERION,
        indistinguishable_within: score::INDISTINGUISHABLE,
        sine_window_start_s: evaluate::SINE_WINDOW_START_S,
        candidates: results,
        skipped,
    })
}

/// Loads a candidates file's rows and checks each against the setup: the candidates to run and
/// the optional ones skipped. `only` keeps the named ones (each must exist and run).
pub fn load_candidates(
    setup: &Setup,
    text: &str,
    origin: &str,
    only: Option<&[String]>,
) -> Result<(Vec<Candidate>, Vec<Skipped>), candidates::CandidateError> {
    let all = candidates::parse(text, origin, &setup.reserved)?;
    if let Some(names) = only {
        for name in names {
            if !all.iter().any(|c| &c.name == name) {
                let known: Vec<&str> = all.iter().map(|c| c.name.as_str()).collect();
                return Err(candidates::CandidateError {
                    origin: origin.to_string(),
                    message: format!(
                        "--only: no candidate `{name}` (there are: {})",
                        known.join(", ")
                    ),
                });
            }
        }
    }
    let mut run = Vec::new();
    let mut skipped = Vec::new();
    for (index, candidate) in all.into_iter().enumerate() {
        if only.is_some_and(|names| !names.contains(&candidate.name)) {
            continue;
        }
        match check_candidate(setup, &candidate, index + 1, origin)? {
            None => run.push(candidate),
            Some(reason) if only.is_some() => {
                return Err(candidates::CandidateError {
                    origin: origin.to_string(),
                    message: format!("candidate {} (`{}`): {reason}", index + 1, candidate.name),
                });
            }
            Some(reason) => skipped.push(Skipped {
                name: candidate.name,
                reason,
            }),
        }
    }
    Ok((run, skipped))
}
