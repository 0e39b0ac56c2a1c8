//! The loss: the thesis's numbers against the model's, in the issue's order of trust.
//!
//! ```text
//! L = w_pattern (M_band + M_overshoot)
//!   + w_final  sum_i min(|x_i - x*_i| / q, C)                      q = 1 count = 0.0127 mm
//!   + w_time   sum_j |t_(j) - t*_(j)| / tau                         tau = 0.1 s
//!   + w_sine   sum_s |ln(r_s / r*_s)| / ln(1.3)                     (held out only)
//! ```
//!
//! - `M_band`: runs whose "ends within the band" differs from the thesis's (the thesis's from its
//!   final position: |SS - target| <= band + 0.00635 mm, half the 0.0005 in to which it prints
//!   SS, since it counts 0.004 in as within its "0.1 mm (0.004 in)"; the model's:
//!   `time_to_band_s` defined, the error within the band from some time to the end).
//! - `M_overshoot`: overshoot statements broken: for `none`, each listed run that overshoots
//!   (overshoot_mm above the threshold); for `all`, each that does not; for `some`, 1 when none
//!   does.
//! - `x_i`: final positions (the mean over the settle window; the thesis's SS), C = 50 counts
//!   (also the value of a run without one).
//! - `t_(j)`, `t*_(j)`: the model's and the thesis's first times in band, each sorted on its own
//!   (the j-th smallest against the j-th smallest: the distance between the two distributions,
//!   robust to single-shot scatter that the run-by-run difference is not); a run never within
//!   the band counts as its duration + 1 s.
//! - `r_s`, `r*_s`: the sine RMS from 2 s to the end against Table 5.14.
//!
//! Read as a negative log-likelihood (Laplace errors with scale 1/w_final counts and
//! tau/w_time, a pattern mismatch costing w_pattern nats, RMS ratios with scale ln 1.3 / w_sine),
//! 2 L is a deviance, which is how the scores compare candidates. Defaults: w_pattern = 5 (a
//! mismatch is as bad as a 10-count error: the pattern is the most trusted target), w_final =
//! 0.5 (scale 2 counts: "to a count or two"), w_time = 1, w_sine = 1.

use super::evaluate::Modelled;
use super::targets::{Observation, OvershootStatement, Overshoots};
use serde::{Deserialize, Serialize};

/// One encoder count at 2000 counts per inch, mm.
pub const COUNT_MM: f64 = 0.0127;
/// Time scale of the time term, s.
pub const TIME_SCALE_S: f64 = 0.1;
/// Cap of one final-position term, counts.
pub const FINAL_CAP_COUNTS: f64 = 50.0;

/// The weights of the loss and the thresholds of the pattern.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LossWeights {
    /// Per pattern mismatch.
    pub pattern: f64,
    /// Per count of final-position error.
    pub final_position: f64,
    /// Per 0.1 s of sorted first-time-in-band difference.
    pub time: f64,
    /// Per ln(1.3) of sine RMS ratio (held out only).
    pub sine: f64,
    /// The band, mm.
    pub band_mm: f64,
    /// An overshoot above this is an overshoot, mm.
    pub overshoot_threshold_mm: f64,
}

impl Default for LossWeights {
    fn default() -> Self {
        Self {
            pattern: 5.0,
            final_position: 0.5,
            time: 1.0,
            sine: 1.0,
            band_mm: 0.1,
            overshoot_threshold_mm: 0.1,
        }
    }
}

impl LossWeights {
    /// Checks that every weight is finite and at least 0 and the thresholds positive.
    pub fn validate(&self) -> Result<(), String> {
        for (name, w) in [
            ("pattern", self.pattern),
            ("final", self.final_position),
            ("time", self.time),
            ("sine", self.sine),
        ] {
            if !(w.is_finite() && (0.0..=1e6).contains(&w)) {
                return Err(format!("weight {name} = {w}: expected 0 to 1e6"));
            }
        }
        for (name, v) in [
            ("band_mm", self.band_mm),
            ("overshoot_threshold_mm", self.overshoot_threshold_mm),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 100.0) {
                return Err(format!("{name} = {v}: expected above 0 and below 100"));
            }
        }
        Ok(())
    }
}

/// The terms of the loss on one set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LossTerms {
    /// Runs whose end (in or out of the band) differs from the thesis's.
    pub band_mismatches: usize,
    /// Runs with a thesis final position.
    pub band_runs: usize,
    /// Overshoot statements broken (counted as above).
    pub overshoot_mismatches: usize,
    /// Sum of final-position errors, counts (each capped).
    pub final_counts_sum: f64,
    /// Mean final-position error, counts.
    pub final_counts_mean: f64,
    /// Sum of sorted first-time differences, s.
    pub time_sorted_sum_s: f64,
    /// Mean sorted first-time difference, s.
    pub time_sorted_mean_s: f64,
    /// Sum of |ln(RMS ratio)| over the sines.
    pub sine_log_ratio_sum: f64,
    /// The loss L.
    pub total: f64,
}

/// Whether a modelled run overshoots.
pub fn overshoots(m: &Modelled, threshold_mm: f64) -> bool {
    m.overshoot_mm.is_some_and(|o| o > threshold_mm)
}

/// Half the resolution to which the thesis prints its final positions (0.0005 in, one count),
/// mm.
pub const THESIS_SS_HALF_DIGIT_MM: f64 = 0.5 * 0.0005 * 25.4;

/// The thesis's end: within the band or not, from its final position. The thesis prints SS to
/// 0.0005 in and counts 0.004 in (0.1016 mm) as within "the 0.1 mm (0.004\") accuracy
/// requirement" (section 5.2.1.2, line 1003; Table 5.5 scheme 3 ends 0.004 in short), so the band is widened by half a printed digit.
pub fn thesis_ends_in_band(o: &Observation, band_mm: f64) -> Option<bool> {
    let (ss, target) = (o.ss_inch?, o.target_mm?);
    Some((ss * 25.4 - target).abs() <= band_mm + THESIS_SS_HALF_DIGIT_MM)
}

/// The overshoot statements about this set broken by the model: for each statement, how many
/// (see the module's docs), and whether it applies to the set at all.
pub fn overshoot_mismatches(
    observations: &[Observation],
    modelled: &[Modelled],
    statements: &[OvershootStatement],
    threshold_mm: f64,
) -> Vec<Option<usize>> {
    statements
        .iter()
        .map(|s| {
            let runs: Vec<bool> = observations
                .iter()
                .zip(modelled)
                .filter(|(o, _)| s.tables.contains(&o.table) && s.schemes.contains(&o.scheme))
                .map(|(_, m)| overshoots(m, threshold_mm))
                .collect();
            if runs.is_empty() {
                return None;
            }
            let over = runs.iter().filter(|o| **o).count();
            Some(match s.overshoots {
                Overshoots::None => over,
                Overshoots::All => runs.len() - over,
                Overshoots::Some => usize::from(over == 0),
            })
        })
        .collect()
}

/// The loss on one set.
pub fn loss(
    observations: &[Observation],
    modelled: &[Modelled],
    statements: &[OvershootStatement],
    w: &LossWeights,
) -> LossTerms {
    let mut band_mismatches = 0;
    let mut band_runs = 0;
    let mut final_sum = 0.0;
    let mut final_n = 0usize;
    let mut thesis_times = Vec::new();
    let mut model_times = Vec::new();
    let mut sine_sum = 0.0;
    for (o, m) in observations.iter().zip(modelled) {
        if let Some(thesis_in) = thesis_ends_in_band(o, w.band_mm) {
            band_runs += 1;
            if thesis_in != m.ends_in_band {
                band_mismatches += 1;
            }
        }
        if let Some(ss) = o.ss_inch {
            let counts = m.ss_inch.map_or(FINAL_CAP_COUNTS, |x| {
                ((x - ss).abs() * 25.4 / COUNT_MM).min(FINAL_CAP_COUNTS)
            });
            final_sum += if counts.is_finite() {
                counts
            } else {
                FINAL_CAP_COUNTS
            };
            final_n += 1;
        }
        if let Some(t) = o.rise_s {
            thesis_times.push(t);
            let ours = m.first_time_in_band_s.unwrap_or(o.duration_s + 1.0);
            model_times.push(if ours.is_finite() {
                ours
            } else {
                o.duration_s + 1.0
            });
        }
        if let (Some(r), Some(ours)) = (o.rms_mm, m.rms_window_mm) {
            let ratio = (ours.max(1e-6) / r).ln().abs();
            sine_sum += if ratio.is_finite() { ratio } else { 20.0 };
        }
    }
    thesis_times.sort_by(f64::total_cmp);
    model_times.sort_by(f64::total_cmp);
    let time_sum: f64 = thesis_times
        .iter()
        .zip(&model_times)
        .map(|(a, b)| (a - b).abs())
        .sum();
    let overshoot_mismatches: usize =
        overshoot_mismatches(observations, modelled, statements, w.overshoot_threshold_mm)
            .into_iter()
            .flatten()
            .sum();
    let total = w.pattern * (band_mismatches + overshoot_mismatches) as f64
        + w.final_position * final_sum
        + w.time * time_sum / TIME_SCALE_S
        + w.sine * sine_sum / 1.3f64.ln();
    let mean = |sum: f64, n: usize| if n == 0 { 0.0 } else { sum / n as f64 };
    LossTerms {
        band_mismatches,
        band_runs,
        overshoot_mismatches,
        final_counts_sum: final_sum,
        final_counts_mean: mean(final_sum, final_n),
        time_sorted_sum_s: time_sum,
        time_sorted_mean_s: mean(time_sum, thesis_times.len()),
        sine_log_ratio_sum: sine_sum,
        total,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pneubench_sim::config::SchemeName;

    fn observation(table: &str, scheme: SchemeName, target_mm: f64, ss_inch: f64) -> Observation {
        Observation {
            table: table.into(),
            scheme,
            run: format!("{table}_{scheme:?}"),
            target_mm: Some(target_mm),
            duration_s: 3.0,
            ss_inch: Some(ss_inch),
            rise_s: Some(0.3),
            rms_mm: None,
            overshoot_mm: None,
        }
    }

    fn model(ss_inch: f64, ends_in_band: bool, overshoot_mm: f64) -> Modelled {
        Modelled {
            ss_inch: Some(ss_inch),
            first_time_in_band_s: Some(0.3),
            ends_in_band,
            overshoot_mm: Some(overshoot_mm),
            rms_window_mm: None,
            rms_whole_mm: None,
            fault: "none".into(),
        }
    }

    #[test]
    fn the_thesis_band_counts_0_004_in_as_within_and_0_005_in_as_outside() {
        let within = observation("5.5", SchemeName::Smc3, 38.1, 1.496);
        let outside = observation("5.9", SchemeName::Smc1, 69.85, 2.745);
        assert_eq!(thesis_ends_in_band(&within, 0.1), Some(true));
        assert_eq!(thesis_ends_in_band(&outside, 0.1), Some(false));
    }

    #[test]
    fn a_model_equal_to_the_thesis_has_zero_loss_and_each_term_counts() {
        let obs = vec![
            observation("a", SchemeName::Smc1, 38.1, 1.5),
            observation("a", SchemeName::Smc2, 38.1, 1.5),
        ];
        let statement = |overshoots| OvershootStatement {
            tables: vec!["a".into()],
            schemes: vec![SchemeName::Smc1, SchemeName::Smc2],
            overshoots,
            source: String::new(),
        };
        let w = LossWeights::default();
        let same = vec![model(1.5, true, 0.0), model(1.5, true, 0.0)];
        let none = [statement(Overshoots::None)];
        assert_eq!(loss(&obs, &same, &none, &w).total, 0.0);
        // One run 2 counts long (0.001 in) and overshooting 0.3 mm, the other ending outside.
        let off = vec![model(1.501, true, 0.3), model(1.5, false, 0.0)];
        let terms = loss(&obs, &off, &none, &w);
        assert_eq!(terms.band_mismatches, 1);
        assert_eq!(terms.overshoot_mismatches, 1);
        assert!((terms.final_counts_sum - 2.0).abs() < 1e-9, "{terms:?}");
        assert!(
            (terms.total - (5.0 * 2.0 + 0.5 * 2.0)).abs() < 1e-9,
            "{terms:?}"
        );
        let count = |s, m: &[Modelled]| overshoot_mismatches(&obs, m, &[statement(s)], 0.1)[0];
        assert_eq!(count(Overshoots::All, &off), Some(1));
        assert_eq!(count(Overshoots::Some, &off), Some(0));
        assert_eq!(count(Overshoots::Some, &same), Some(1));
        let other = OvershootStatement {
            tables: vec!["b".into()],
            ..statement(Overshoots::All)
        };
        assert_eq!(overshoot_mismatches(&obs, &off, &[other], 0.1)[0], None);
    }

    #[test]
    fn first_times_are_compared_as_distributions() {
        let mut obs = vec![
            observation("a", SchemeName::Smc1, 38.1, 1.5),
            observation("a", SchemeName::Smc2, 38.1, 1.5),
        ];
        obs[0].rise_s = Some(0.2);
        obs[1].rise_s = Some(0.6);
        let mut m = vec![model(1.5, true, 0.0), model(1.5, true, 0.0)];
        // The same two times, the other way round: the same distribution.
        m[0].first_time_in_band_s = Some(0.6);
        m[1].first_time_in_band_s = Some(0.2);
        let w = LossWeights::default();
        assert_eq!(loss(&obs, &m, &[], &w).time_sorted_sum_s, 0.0);
        m[1].first_time_in_band_s = None;
        let terms = loss(&obs, &m, &[], &w);
        assert!(
            (terms.time_sorted_sum_s - (0.4 + 3.4)).abs() < 1e-9,
            "{terms:?}"
        );
    }
}
