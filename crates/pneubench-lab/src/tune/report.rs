//! The tuner's outputs: the `[controller]` section it writes and the text table it prints,
//! the tuning cases and the held-out cases, tuned against Table 4.1, with the bound warnings.

use super::{CaseResult, INFEASIBLE, MoveSetting, TuneResult};
use pneubench_sim::Metrics;
use pneubench_sim::config::{SchemeName, name_of};

/// What the tuned gains are compared with: Table 4.1 for the thesis's schemes, the law's
/// default gains for the others.
fn baseline_label(scheme: SchemeName) -> &'static str {
    match scheme {
        SchemeName::Smc1 | SchemeName::Smc2 | SchemeName::Smc3 => "Table 4.1",
        _ => "default gains",
    }
}

impl TuneResult {
    /// The warnings of the result: one line per gain left on a search bound, and one when the
    /// baseline was kept ([`TuneResult::kept_baseline`]).
    pub fn warnings(&self) -> Vec<String> {
        let mut warnings: Vec<String> = self.on_bounds.iter().map(|o| o.warning()).collect();
        if self.kept_baseline {
            warnings.push(format!(
                "the search found no gains better than {} on the tuning cases: the tuned gains \
                 are those (a larger budget or other bounds may find better ones)",
                baseline_label(self.scheme)
            ));
        }
        warnings
    }

    /// The tuned gains as a `[controller]` section, headed by comments: the objective, the
    /// held-out objective, the search bounds and any bound warnings.
    pub fn to_controller_toml(&self) -> String {
        let g = &self.tuned;
        let mut out = format!(
            "# Tuned by pneubench tune: {} ({}: {}).\n",
            verdict(self.tuned_cost),
            baseline_label(self.scheme),
            verdict(self.baseline_cost)
        );
        if let (Some(t), Some(b)) = (self.held_out_cost, self.held_out_baseline_cost) {
            out += &format!(
                "# Held-out cases ({}, not seen by the search): {} ({}: {}).\n",
                self.held_out_cases.len(),
                verdict(t),
                baseline_label(self.scheme),
                verdict(b)
            );
        }
        let bounds: Vec<String> = self
            .bounds
            .iter()
            .map(|b| format!("{} {}..{} ({})", b.gain, b.low, b.high, b.origin))
            .collect();
        out += &format!("# Search bounds: {}.\n", bounds.join(", "));
        if let Some(line) = self.move_line() {
            out += &format!("# Move keys searched with the gains: {line}.\n");
        }
        for warning in self.warnings() {
            out += &format!("# WARNING: {warning}.\n");
        }
        out += &format!(
            "[controller]\nscheme = \"{}\"\nlambda = {:.4}\nk = {:.4}\nboundary = {:.6}\n",
            name_of(&self.scheme),
            g.lambda,
            g.k,
            g.boundary
        );
        match self.scheme {
            SchemeName::Smc2 => out += &format!("exponent = {:.4}\n", g.exponent),
            SchemeName::Smc3 => out += &format!("zeta = {:.4}\n", g.zeta),
            // dsmc: the damping ratio and the reaching term are tuned too.
            SchemeName::Dsmc => {
                out += &format!("exponent = {:.4}\nzeta = {:.4}\n", g.exponent, g.zeta)
            }
            _ => {}
        }
        // The searched move keys (none unless a bound named one).
        for m in &self.tuned_move {
            out += &format!("{} = {:.6}\n", m.key, m.value);
        }
        out
    }

    /// The searched move keys, tuned against CONFIG's values: `move_landing_m 0.001234
    /// (CONFIG 0.003)`, comma-separated; `None` when no move key was searched.
    fn move_line(&self) -> Option<String> {
        if self.tuned_move.is_empty() {
            return None;
        }
        let pairs: Vec<String> = self
            .tuned_move
            .iter()
            .zip(&self.baseline_move)
            .map(|(t, b): (&MoveSetting, &MoveSetting)| {
                format!("{} {:.6} (CONFIG {})", t.key, t.value, b.value)
            })
            .collect();
        Some(pairs.join(", "))
    }

    /// A plain-text table, tuned against Table 4.1, case by case: the tuning cases, then the
    /// held-out cases where there are any (the bound warnings are [`TuneResult::warnings`]; the
    /// CLI prints them on standard error).
    pub fn table(&self) -> String {
        let mut out = format!(
            "tuned: {}; {}: {}\n",
            verdict(self.tuned_cost),
            baseline_label(self.scheme),
            verdict(self.baseline_cost)
        );
        if let Some(line) = self.move_line() {
            out += &format!(
                "move keys searched: {line}; the {} column runs CONFIG's move keys\n",
                baseline_label(self.scheme)
            );
        }
        out += &case_table(
            "case",
            baseline_label(self.scheme),
            &self.tuned_cases,
            &self.baseline_cases,
        );
        if self.faulted_candidates > 0 {
            out += &format!(
                "{} of {} candidates tripped a supervisor fault in at least one case\n",
                self.faulted_candidates, self.evaluations
            );
        }
        if !self.held_out_cases.is_empty() {
            out += "\nheld-out cases (not seen by the search):\n";
            if let (Some(t), Some(b)) = (self.held_out_cost, self.held_out_baseline_cost) {
                out += &format!(
                    "tuned: {}; {}: {}\n",
                    verdict(t),
                    baseline_label(self.scheme),
                    verdict(b)
                );
            }
            out += &case_table(
                "held-out case",
                baseline_label(self.scheme),
                &self.held_out_cases,
                &self.held_out_baseline_cases,
            );
        }
        out
    }
}

/// An objective in words: `feasible, worst ratio to the bound 6.39` or `INFEASIBLE (total
/// violation 0.4120)`.
fn verdict(cost: f64) -> String {
    if cost >= INFEASIBLE {
        format!("INFEASIBLE (total violation {:.4})", cost - INFEASIBLE)
    } else {
        format!("feasible, worst ratio to the bound {cost:.3}")
    }
}

/// One table of cases, tuned against the baseline `label` names, with its worst-case row: time
/// to band, its ratio to the time-optimal bound, overshoot and steady-state error, and a `*`
/// after a case that violates a hard constraint.
fn case_table(title: &str, label: &str, tuned: &[CaseResult], baseline: &[CaseResult]) -> String {
    let show = |v: Option<f64>, d: usize| v.map_or("none".to_string(), |v| format!("{v:.d$}"));
    let ratio = |m: &Metrics| match (m.time_to_band_s, m.time_optimal_bound_s) {
        (Some(t), Some(b)) if b > 0.0 => Some(t / b),
        _ => None,
    };
    let mark = |c: &CaseResult| if c.violation > 0.0 { "*" } else { " " };
    let mut out = format!(
        "{:<32} {:>31} {:>31}\n{:<32} {:>7} {:>6} {:>7} {:>6}  {:>7} {:>6} {:>7} {:>6} \n",
        title,
        "tuned",
        label,
        "",
        "t_band",
        "ratio",
        "over",
        "sse",
        "t_band",
        "ratio",
        "over",
        "sse"
    );
    for (t, b) in tuned.iter().zip(baseline) {
        out += &format!(
            "{:<32} {:>7} {:>6} {:>7} {:>6}{} {:>7} {:>6} {:>7} {:>6}{}\n",
            t.case,
            show(t.metrics.time_to_band_s, 3),
            show(ratio(&t.metrics), 2),
            show(t.metrics.overshoot_mm, 3),
            show(t.metrics.sse_mm, 3),
            mark(t),
            show(b.metrics.time_to_band_s, 3),
            show(ratio(&b.metrics), 2),
            show(b.metrics.overshoot_mm, 3),
            show(b.metrics.sse_mm, 3),
            mark(b)
        );
        for (which, m) in [("tuned", &t.metrics), (label, &b.metrics)] {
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
        let w = cases
            .iter()
            .map(|c| f(&c.metrics).unwrap_or(f64::INFINITY))
            .fold(0.0, f64::max);
        if w.is_finite() {
            format!("{w:.3}")
        } else {
            "none".to_string()
        }
    };
    out += &format!(
        "{:<32} {:>7} {:>6} {:>7} {:>6}  {:>7} {:>6} {:>7} {:>6} \n",
        "worst case",
        worst(tuned, &|m| m.time_to_band_s),
        worst(tuned, &ratio),
        worst(tuned, &|m| m.overshoot_mm),
        worst(tuned, &|m| m.sse_mm),
        worst(baseline, &|m| m.time_to_band_s),
        worst(baseline, &ratio),
        worst(baseline, &|m| m.overshoot_mm),
        worst(baseline, &|m| m.sse_mm)
    );
    out += "(* violates a hard constraint: overshoot beyond one count, sse over 0.1 mm, never \
            settled, or a fault)\n";
    out
}
