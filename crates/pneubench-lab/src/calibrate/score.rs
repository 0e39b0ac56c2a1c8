//! Held-out scores, the criterion and the ranking.
//!
//! The criterion is the held-out deviance `D = 2 L_held_out` (the loss of [`super::loss`] on
//! Tables 5.7 to 5.11 and the sine, with the parameters fitted on the other tables): hold-out
//! validation, the cross-validation of a fixed split. It is chosen over an information
//! criterion (AIC = 2 L_fit + 2 k is reported beside it) because the loss is a pseudo
//! likelihood (assumed Laplace scales, counts of pattern mismatches, single-shot data whose
//! errors are not independent), so AIC's penalty of one unit per parameter has no footing
//! here, while the held-out deviance charges a free parameter for what it costs: a parameter
//! that fits the scatter of the fitted tables makes the held-out ones worse. Candidates are
//! ranked by `D`, ties (within 1e-9) going to fewer free parameters. Two candidates whose `D`
//! differ by at most [`INDISTINGUISHABLE`] (a likelihood ratio of e, the usual "no real
//! difference" of Burnham and Anderson) are named as ones the data cannot tell apart.

use super::evaluate::Modelled;
use super::loss::{LossWeights, overshoot_mismatches, overshoots, thesis_ends_in_band};
use super::targets::{Observation, OvershootStatement, Overshoots};
use pneubench_sim::config::SchemeName;
use serde::Serialize;

/// Deviance difference within which two candidates cannot be told apart.
pub const INDISTINGUISHABLE: f64 = 2.0;

/// One overshoot statement and how the model kept it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatementScore {
    /// Tables.
    pub tables: Vec<String>,
    /// Schemes.
    pub schemes: Vec<SchemeName>,
    /// What the thesis says.
    pub overshoots: Overshoots,
    /// Where.
    pub source: String,
    /// Mismatches (0: kept).
    pub broken: usize,
}

/// An overshoot the thesis measured, and the model's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OvershootScore {
    /// Table.
    pub table: String,
    /// Scheme.
    pub scheme: SchemeName,
    /// Thesis, mm.
    pub thesis_mm: f64,
    /// Model, mm.
    pub model_mm: Option<f64>,
}

/// The sine of one scheme.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SineScore {
    /// Scheme.
    pub scheme: SchemeName,
    /// Table 5.14, mm.
    pub thesis_mm: f64,
    /// Model, RMS from 2 s to the end, mm.
    pub window_mm: Option<f64>,
    /// Model, RMS over the whole run, mm.
    pub whole_mm: Option<f64>,
    /// window_mm / thesis_mm.
    pub window_ratio: Option<f64>,
}

/// The held-out figures of one candidate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeldOutScore {
    /// Step runs with a thesis rise time.
    pub step_runs: usize,
    /// Median |first time in band - thesis| over those runs, run by run, s (a run never in
    /// the band counts as its duration + 1 s).
    pub median_abs_time_s: Option<f64>,
    /// Worst such difference, s.
    pub worst_abs_time_s: Option<f64>,
    /// Runs that end in or out of the band as the thesis's did.
    pub band_agree: usize,
    /// Runs with a thesis final position.
    pub band_runs: usize,
    /// Runs the thesis's end within the band: how many the model ends within it too.
    pub thesis_in_model_in: usize,
    /// Runs the thesis's end outside the band: how many the model ends outside it too.
    pub thesis_out_model_out: usize,
    /// Runs the thesis's end outside the band.
    pub thesis_out: usize,
    /// Overshoot statements.
    pub statements: Vec<StatementScore>,
    /// Overshoots the thesis measured.
    pub measured_overshoots: Vec<OvershootScore>,
    /// The sines.
    pub sine: Vec<SineScore>,
}

fn median(sorted: &[f64]) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    Some(if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    })
}

/// The held-out figures of one candidate.
pub fn held_out_score(
    observations: &[Observation],
    modelled: &[Modelled],
    statements: &[OvershootStatement],
    w: &LossWeights,
) -> HeldOutScore {
    let mut differences = Vec::new();
    let (mut band_agree, mut band_runs, mut in_in, mut out_out, mut thesis_out) = (0, 0, 0, 0, 0);
    let mut measured = Vec::new();
    let mut sine = Vec::new();
    for (o, m) in observations.iter().zip(modelled) {
        if o.target_mm.is_some()
            && let Some(t) = o.rise_s
        {
            let ours = m.first_time_in_band_s.unwrap_or(o.duration_s + 1.0);
            differences.push((ours - t).abs());
        }
        if let Some(thesis_in) = thesis_ends_in_band(o, w.band_mm) {
            band_runs += 1;
            band_agree += usize::from(thesis_in == m.ends_in_band);
            in_in += usize::from(thesis_in && m.ends_in_band);
            out_out += usize::from(!thesis_in && !m.ends_in_band);
            thesis_out += usize::from(!thesis_in);
        }
        if let Some(thesis_mm) = o.overshoot_mm {
            measured.push(OvershootScore {
                table: o.table.clone(),
                scheme: o.scheme,
                thesis_mm,
                model_mm: m.overshoot_mm,
            });
        }
        if let Some(thesis_mm) = o.rms_mm {
            sine.push(SineScore {
                scheme: o.scheme,
                thesis_mm,
                window_mm: m.rms_window_mm,
                whole_mm: m.rms_whole_mm,
                window_ratio: m.rms_window_mm.map(|r| r / thesis_mm),
            });
        }
    }
    differences.sort_by(f64::total_cmp);
    let broken = overshoot_mismatches(observations, modelled, statements, w.overshoot_threshold_mm);
    let statements = statements
        .iter()
        .zip(broken)
        .filter_map(|(s, b)| {
            b.map(|broken| StatementScore {
                tables: s.tables.clone(),
                schemes: s.schemes.clone(),
                overshoots: s.overshoots,
                source: s.source.clone(),
                broken,
            })
        })
        .collect();
    HeldOutScore {
        step_runs: differences.len(),
        median_abs_time_s: median(&differences),
        worst_abs_time_s: differences.last().copied(),
        band_agree,
        band_runs,
        thesis_in_model_in: in_in,
        thesis_out_model_out: out_out,
        thesis_out,
        statements,
        measured_overshoots: measured,
        sine,
    }
}

/// Whether a modelled run overshoots, for the tables.
pub fn overshoot_flag(m: &Modelled, w: &LossWeights) -> bool {
    overshoots(m, w.overshoot_threshold_mm)
}

/// Ranks by criterion (ties to fewer parameters, then by name): the rank of each entry (1 the
/// best) and, for each, the others within [`INDISTINGUISHABLE`] of it, in rank order.
pub fn rank(entries: &[(String, f64, usize)]) -> Vec<(usize, Vec<String>)> {
    let mut order: Vec<usize> = (0..entries.len()).collect();
    order.sort_by(|&a, &b| {
        let (ea, eb) = (&entries[a], &entries[b]);
        if (ea.1 - eb.1).abs() <= 1e-9 {
            ea.2.cmp(&eb.2).then_with(|| ea.0.cmp(&eb.0))
        } else {
            ea.1.total_cmp(&eb.1)
        }
    });
    let mut out = vec![(0, Vec::new()); entries.len()];
    for (position, &i) in order.iter().enumerate() {
        let close = order
            .iter()
            .filter(|&&j| j != i && (entries[j].1 - entries[i].1).abs() <= INDISTINGUISHABLE)
            .map(|&j| entries[j].0.clone())
            .collect();
        out[i] = (position + 1, close);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranks_by_criterion_ties_to_fewer_parameters_and_names_the_close_ones() {
        let entries = vec![
            ("a".to_string(), 10.0, 2),
            ("b".to_string(), 10.0, 0),
            ("c".to_string(), 11.5, 1),
            ("d".to_string(), 30.0, 0),
        ];
        let ranked = rank(&entries);
        assert_eq!(ranked[1].0, 1);
        assert_eq!(ranked[0].0, 2);
        assert_eq!(ranked[2].0, 3);
        assert_eq!(ranked[3].0, 4);
        assert_eq!(
            ranked[2].1,
            vec!["b".to_string(), "a".to_string()],
            "in rank order"
        );
        assert!(ranked[3].1.is_empty());
    }
}
