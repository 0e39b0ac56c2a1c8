//! The parts of the report that guide a reader: the notation legend, the table of contents,
//! each case's summary and settings, and faults in words.

use super::{CaseSummary, describe, escape};
use crate::campaign::{Campaign, CaseSpec, RunResult};
use pneubench_sim::Metrics;
use std::fmt::Write;

/// The notation legend; `reference` is "thesis" or "reference".
pub(super) fn legend(reference: &str) -> String {
    format!(
        "<div class=\"legend\"><p><b>How to read this report.</b> Every number comes from the runs \
         of this campaign, written beside this file (<code>results.csv</code>, \
         <code>results.json</code>, <code>runs/*.csv</code> unless run with \
         <code>--trace none</code>). Positions are those the controller sees (the encoder's).</p><ul>\
         <li><b>Time to band</b> (the thesis's &ldquo;rise time&rdquo;): the time after which the \
         position error stays within the band (0.1&nbsp;mm) to the end of the run; \
         &mdash; means undefined (not within the band at the end). \
         <span class=\"bad\">&dagger;</span> marks a time reached only in the last 5&nbsp;% of the \
         run: it says little more than that the run ended.</li>\
         <li>In tables, <i>ours</i>, <i>{reference}</i> (the table's {reference} values) and \
         <i>&Delta;</i> = ours &minus; {reference}; red: more than 0.05&nbsp;s off, or never in band.</li>\
         <li><b>x = 0.25(t)</b>, <b>1.5(t)</b>, <b>2.75(t)</b>: the thesis's notation for a step \
         reference of 0.25, 1.5 or 2.75 inches (6.35, 38.1, 69.85&nbsp;mm) applied at t&nbsp;=&nbsp;0 \
         from x&nbsp;=&nbsp;0. SS: the mean position over the final window; SSE its distance to the \
         target.</li>\
         <li><b>Faults</b>: when the supervisor latches a fault it vents both valves, engages the \
         lock (if fitted) and stops driving; the run's metrics after it describe a stopped rig. \
         Faulted runs are named in the tables and marked on the figures by a dashed red line.</li></ul></div>"
    )
}

/// A table of contents: groups and their cases, linked.
pub(super) fn contents(campaign: &Campaign) -> String {
    let mut html = String::from("<details open><summary>Contents</summary><ul class=\"toc\">");
    let mut group: Option<&str> = None;
    for case in &campaign.cases {
        if group != Some(case.group.as_str()) {
            if group.is_some_and(|g| !g.is_empty()) {
                html.push_str("</ul></li>");
            }
            group = Some(case.group.as_str());
            if !case.group.is_empty() {
                let _ = write!(html, "<li>{}<ul>", escape(&case.group));
            }
        }
        let title = if case.title.is_empty() {
            &case.name
        } else {
            &case.title
        };
        let _ = write!(
            html,
            "<li><a href=\"#{}\">{}</a></li>",
            escape(&case.name),
            escape(title)
        );
    }
    if group.is_some_and(|g| !g.is_empty()) {
        html.push_str("</ul></li>");
    }
    html.push_str("</ul></details>");
    html
}

/// One line on how a case's runs went, over all of them.
pub(super) fn case_summary(s: &CaseSummary) -> String {
    if s.runs == 0 {
        return String::new();
    }
    let mut text = format!("{} run{}: ", s.runs, if s.runs == 1 { "" } else { "s" });
    let _ = write!(text, "{} within the band at the end", s.in_band);
    if s.in_band > 0 {
        let _ = write!(
            text,
            " (mean time to band {:.3} s",
            s.time_sum_s / s.in_band as f64
        );
        if let Some((t, run)) = &s.slowest {
            let _ = write!(text, ", slowest {t:.3} s in {}", escape(run));
        }
        text.push(')');
    }
    if s.late > 0 {
        let _ = write!(
            text,
            "; <span class=\"bad\">{} entered it only in the last 5 % of the run &dagger;</span>",
            s.late
        );
    }
    if let Some((o, run)) = &s.largest_overshoot {
        let _ = write!(text, "; largest overshoot {o:.4} mm ({})", escape(run));
    }
    let _ = write!(text, "; largest RMS error {:.4} mm", s.worst_rms_mm);
    if !s.faults.is_empty() {
        let names: Vec<String> = s
            .faults
            .iter()
            .map(|(name, n)| format!("{n} {}", escape(name)))
            .collect();
        let _ = write!(
            text,
            "; <span class=\"bad\">faults: {}</span>",
            names.join(", ")
        );
    }
    format!("<p class=\"sum\">{text}.</p>")
}

/// The case's settings: those of its first run, and the keys its matrix sweeps (each figure
/// group is captioned with its own values).
pub(super) fn settings(case: &CaseSpec, first: &RunResult) -> String {
    let swept: Vec<String> = case
        .matrix
        .iter()
        .filter(|(k, _)| k.as_str() != "controller.scheme")
        .map(|(k, v)| {
            let values = match v {
                toml::Value::Array(list) => list
                    .iter()
                    .map(|x| match x {
                        toml::Value::String(s) => s.clone(),
                        other => other.to_string(),
                    })
                    .collect::<Vec<_>>()
                    .join(", "),
                other => other.to_string(),
            };
            format!("<code>{}</code> = {}", escape(k), escape(&values))
        })
        .collect();
    if swept.is_empty() {
        return describe(first);
    }
    format!(
        "<p class=\"cfg\">Swept: {}. The settings of the first run follow; each group of figures \
         below is captioned with its own.</p>{}",
        swept.join("; "),
        describe(first)
    )
}

/// A run's fault in words for a table cell (empty without one).
pub(super) fn fault_cell(m: &Metrics) -> String {
    match m.fault_time_s {
        Some(t) => format!(
            "<span class=\"bad\" title=\"{}\">{} at {t:.3} s</span>",
            escape(pneubench_sim::fault_meaning(&m.fault)),
            escape(&m.fault)
        ),
        None => String::new(),
    }
}
