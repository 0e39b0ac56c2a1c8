//! The tuner's outputs: the `[controller]` section it writes and the text table it prints,
//! the tuning cases and the held-out cases, tuned against Table 4.1, with the bound warnings.

use super::{CaseResult, TuneResult};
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
    /// The warnings of the result: one line per gain left on a search bound.
    pub fn warnings(&self) -> Vec<String> {
        self.on_bounds.iter().map(|o| o.warning()).collect()
    }

    /// The tuned gains as a `[controller]` section, headed by comments: the objective, the
    /// held-out objective, the search bounds and any bound warnings.
    pub fn to_controller_toml(&self) -> String {
        let g = &self.tuned;
        let mut out = format!(
            "# Tuned by pneubench tune: worst-case objective {:.4} ({}: {:.4}).\n",
            self.tuned_cost,
            baseline_label(self.scheme),
            self.baseline_cost
        );
        if let (Some(t), Some(b)) = (self.held_out_cost, self.held_out_baseline_cost) {
            out += &format!(
                "# Held-out cases ({}, not seen by the search): worst-case objective {t:.4} \
                 ({}: {b:.4}).\n",
                self.held_out_cases.len(),
                baseline_label(self.scheme)
            );
        }
        let bounds: Vec<String> = self
            .bounds
            .iter()
            .map(|b| format!("{} {}..{} ({})", b.gain, b.low, b.high, b.origin))
            .collect();
        out += &format!("# Search bounds: {}.\n", bounds.join(", "));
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
        out
    }

    /// A plain-text table, tuned against Table 4.1, case by case: the tuning cases, then the
    /// held-out cases where there are any (the bound warnings are [`TuneResult::warnings`]; the
    /// CLI prints them on standard error).
    pub fn table(&self) -> String {
        let mut out = case_table(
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

/// One table of cases, tuned against the baseline `label` names, with its worst-case row.
fn case_table(title: &str, label: &str, tuned: &[CaseResult], baseline: &[CaseResult]) -> String {
    let show = |v: Option<f64>, d: usize| v.map_or("none".to_string(), |v| format!("{v:.d$}"));
    let mut out = format!(
        "{:<28} {:>22} {:>22}\n{:<28} {:>7} {:>7} {:>6} {:>7} {:>7} {:>6}\n",
        title, "tuned", label, "", "t_band", "over", "sse", "t_band", "over", "sse"
    );
    for (t, b) in tuned.iter().zip(baseline) {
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
        cases
            .iter()
            .map(|c| f(&c.metrics).unwrap_or(f64::INFINITY))
            .fold(0.0, f64::max)
    };
    out += &format!(
        "{:<28} {:>7} {:>7} {:>6} {:>7} {:>7} {:>6}\n",
        "worst case",
        format!("{:.3}", worst(tuned, &|m| m.time_to_band_s)),
        format!("{:.3}", worst(tuned, &|m| m.overshoot_mm)),
        format!("{:.3}", worst(tuned, &|m| m.sse_mm)),
        format!("{:.3}", worst(baseline, &|m| m.time_to_band_s)),
        format!("{:.3}", worst(baseline, &|m| m.overshoot_mm)),
        format!("{:.3}", worst(baseline, &|m| m.sse_mm))
    );
    out
}
