//! `report.html` of `pneubench calibrate`: the ranking, the fitted and the held-out tables
//! apart, and what the twin can and cannot predict (read off the numbers, candidate by
//! candidate). Self-contained: no script, no external file.

use super::output::escape;
use super::{Calibration, CandidateResult};
use pneubench_sim::config::name_of;
use std::fmt::Write as _;

fn opt(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(|| "&ndash;".to_string(), |v| format!("{v:.digits$}"))
}

fn yes_no(value: bool) -> &'static str {
    if value { "yes" } else { "no" }
}

fn ranking(out: &mut String, cal: &Calibration) {
    out.push_str("<h2>Ranking</h2>\n<p>Criterion: ");
    out.push_str(&escape(cal.criterion));
    let _ = writeln!(
        out,
        ". Candidates within {} of each other cannot be told apart by these data.</p>",
        cal.indistinguishable_within
    );
    out.push_str(
        "<table><tr><th>rank</th><th>candidate</th><th>free</th><th>fit L</th><th>AIC (fit)</th>\
         <th>held-out D</th><th>median |&Delta;t| (s)</th><th>worst |&Delta;t| (s)</th>\
         <th>ends in/out of band as the thesis</th><th>overshoot statements kept</th>\
         <th>cannot tell apart from</th></tr>\n",
    );
    for c in &cal.candidates {
        let h = &c.held_out;
        let kept = h.statements.iter().filter(|s| s.broken == 0).count();
        let fitted: Vec<String> = c
            .fitted
            .iter()
            .map(|p| {
                format!(
                    "{} = {:.4}{}",
                    escape(&p.key),
                    p.value,
                    if p.on_bound { " (on a bound)" } else { "" }
                )
            })
            .collect();
        let _ = writeln!(
            out,
            "<tr><td>{}</td><td><b>{}</b></td><td>{}</td><td>{:.2}</td><td>{:.2}</td><td>{:.2}</td>\
             <td>{}</td><td>{}</td><td>{}/{}</td><td>{}/{}</td><td>{}</td></tr>",
            c.rank,
            escape(&c.name),
            if fitted.is_empty() {
                "none".to_string()
            } else {
                fitted.join("<br>")
            },
            c.fit_loss.total,
            c.aic_fit,
            c.criterion,
            opt(h.median_abs_time_s, 3),
            opt(h.worst_abs_time_s, 3),
            h.band_agree,
            h.band_runs,
            kept,
            h.statements.len(),
            escape(&c.indistinguishable_from.join(", "))
        );
    }
    out.push_str("</table>\n");
    if !cal.skipped.is_empty() {
        out.push_str("<p>Skipped (this build's plant does not know their keys):</p><ul>\n");
        for s in &cal.skipped {
            let reason = s
                .reason
                .split(", expected one of")
                .next()
                .unwrap_or(&s.reason);
            let _ = writeln!(out, "<li>{}: {}</li>", escape(&s.name), escape(reason));
        }
        out.push_str("</ul>\n");
    }
}

fn sine_table(out: &mut String, cal: &Calibration) {
    let _ = writeln!(
        out,
        "<h2>Sine (held out), Table 5.14</h2>\n<p>RMS error from {} s after the start to the \
         end (fixed before looking) and over the whole run, against the thesis's (window not \
         stated).</p>",
        cal.sine_window_start_s
    );
    out.push_str("<table><tr><th>candidate</th><th>scheme</th><th>thesis (mm)</th><th>2 s to end (mm)</th><th>whole run (mm)</th><th>2 s to end / thesis</th></tr>\n");
    for c in &cal.candidates {
        for s in &c.held_out.sine {
            let _ = writeln!(
                out,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                escape(&c.name),
                name_of(&s.scheme),
                s.thesis_mm,
                opt(s.window_mm, 3),
                opt(s.whole_mm, 3),
                opt(s.window_ratio, 2)
            );
        }
    }
    out.push_str("</table>\n");
}

fn cases_table(out: &mut String, c: &CandidateResult, set: &str, band_mm: f64) {
    out.push_str(
        "<table><tr><th>table</th><th>scheme</th><th>SS thesis (in)</th><th>SS model (in)</th>\
         <th>in band: thesis / model</th><th>first in band: thesis / model (s)</th>\
         <th>overshoot model (mm)</th><th>fault</th></tr>\n",
    );
    for row in c.cases.iter().filter(|r| r.set == set) {
        let (o, m) = (&row.thesis, &row.model);
        let thesis_in = super::loss::thesis_ends_in_band(o, band_mm);
        let _ = writeln!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{} / {}</td><td>{} / {}</td>\
             <td>{}</td><td>{}</td></tr>",
            escape(&o.table),
            name_of(&o.scheme),
            opt(o.ss_inch, 4),
            opt(m.ss_inch, 4),
            thesis_in.map_or("&ndash;", yes_no),
            if o.target_mm.is_some() {
                yes_no(m.ends_in_band)
            } else {
                "&ndash;"
            },
            opt(o.rise_s, 2),
            opt(m.first_time_in_band_s, 3),
            opt(m.overshoot_mm, 3),
            escape(&m.fault)
        );
    }
    out.push_str("</table>\n");
}

/// What the twin can and cannot predict, read off the best candidate's numbers.
fn verdict(out: &mut String, cal: &Calibration) {
    out.push_str("<h2>What the twin can and cannot predict</h2>\n<ul>\n");
    let Some(best) = cal.candidates.first() else {
        out.push_str("<li>No candidate ran.</li></ul>\n");
        return;
    };
    let h = &best.held_out;
    let _ = writeln!(
        out,
        "<li>Best on the held-out tables: <b>{}</b> (held-out deviance {:.2}).{}</li>",
        escape(&best.name),
        best.criterion,
        if best.indistinguishable_from.is_empty() {
            String::new()
        } else {
            format!(
                " The data cannot tell it apart from: {}.",
                escape(&best.indistinguishable_from.join(", "))
            )
        }
    );
    let _ = writeln!(
        out,
        "<li>Whether a run ends within the band: {} of {} held-out runs as the thesis's \
         ({} of the {} that ended outside it).</li>",
        h.band_agree, h.band_runs, h.thesis_out_model_out, h.thesis_out
    );
    let _ = writeln!(
        out,
        "<li>First time in band, run by run: median |difference| {} s, worst {} s over {} \
         held-out steps. Single shots of neighbouring cases scatter widely (scheme 2: 0.13, \
         0.70, 0.20 s at 50, 200, 500 g), so single times are not what a twin predicts; the loss \
         compares their distribution.</li>",
        opt(h.median_abs_time_s, 3),
        opt(h.worst_abs_time_s, 3),
        h.step_runs
    );
    for s in &h.statements {
        let _ = writeln!(
            out,
            "<li>Overshoot ({}; {}): {}</li>",
            escape(&s.tables.join(", ")),
            escape(&s.source),
            if s.broken == 0 {
                "reproduced".to_string()
            } else {
                format!("not reproduced ({} mismatches)", s.broken)
            }
        );
    }
    for s in &h.sine {
        let _ = writeln!(
            out,
            "<li>Sine, {}: {} mm from 2 s on against the thesis's {} mm (ratio {}; the goal is \
             within 30 %).</li>",
            name_of(&s.scheme),
            opt(s.window_mm, 3),
            s.thesis_mm,
            opt(s.window_ratio, 2)
        );
    }
    out.push_str(
        "<li>Not predicted: the 1 kg cases and Table 5.12 (re-tuned on the rig with gains the \
         thesis does not give), the run-to-run scatter (every number of the thesis is a single \
         shot), and the chamber pressures (the tables hold none).</li>\n</ul>\n",
    );
}

/// The whole report.
pub fn report_html(cal: &Calibration) -> String {
    let mut out = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>pneubench calibrate</title><style>body{font-family:sans-serif;max-width:80em;\
         margin:1em auto}table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid \
         #bbb;padding:2px 6px;font-size:90%}th{background:#eee}</style></head><body>\n\
         <h1>Calibration of the candidate plants on the thesis's chapter 5</h1>\n",
    );
    let _ = writeln!(
        out,
        "<p>Fitted on: {}. Held out (never fitted): {}. Budget {} evaluations per candidate, \
         seed {}. Loss weights: pattern {}, final position {} per count, time {} per 0.1 s, \
         sine {} per ln 1.3; band {} mm, overshoot above {} mm.</p>",
        escape(&cal.fitted_tables.join(", ")),
        escape(&cal.held_out_tables.join(", ")),
        cal.settings.budget,
        cal.settings.seed,
        cal.settings.weights.pattern,
        cal.settings.weights.final_position,
        cal.settings.weights.time,
        cal.settings.weights.sine,
        cal.settings.weights.band_mm,
        cal.settings.weights.overshoot_threshold_mm
    );
    ranking(&mut out, cal);
    verdict(&mut out, cal);
    sine_table(&mut out, cal);
    let band = cal.settings.weights.band_mm;
    for c in &cal.candidates {
        let _ = writeln!(
            out,
            "<h2>{} (rank {})</h2>\n<p>{}</p>\n<p>Sources: {}</p>",
            escape(&c.name),
            c.rank,
            escape(&c.description),
            escape(&c.sources.join("; "))
        );
        for w in &c.warnings {
            let _ = writeln!(out, "<p><b>Warning:</b> {}</p>", escape(w));
        }
        let _ = writeln!(
            out,
            "<h3>Fitted tables</h3><p>Loss {:.2}: {} band and {} overshoot mismatches, final \
             position {:.2} counts on average, sorted first times {:.3} s apart on average.</p>",
            c.fit_loss.total,
            c.fit_loss.band_mismatches,
            c.fit_loss.overshoot_mismatches,
            c.fit_loss.final_counts_mean,
            c.fit_loss.time_sorted_mean_s
        );
        cases_table(&mut out, c, "fitted", band);
        let _ = writeln!(
            out,
            "<h3>Held-out tables</h3><p>Loss {:.2}: {} band and {} overshoot mismatches, final \
             position {:.2} counts on average, sorted first times {:.3} s apart on average.</p>",
            c.held_out_loss.total,
            c.held_out_loss.band_mismatches,
            c.held_out_loss.overshoot_mismatches,
            c.held_out_loss.final_counts_mean,
            c.held_out_loss.time_sorted_mean_s
        );
        cases_table(&mut out, c, "held_out", band);
    }
    out.push_str("</body></html>\n");
    out
}
