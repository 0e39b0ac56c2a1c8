//! The thesis campaign's section on the twin: the candidate plants ranked on chapter 5, the
//! fitted and the held-out tables apart, and what the twin can and cannot predict.
//!
//! Every number here is read from `crates/pneubench-lab/calibrate/ranking.json`, the file that
//! `pneubench calibrate --out DIR` writes as `DIR/ranking.json` (the command, the budget and
//! the seed are in it and in the section). The campaign does not re-fit (a calibration takes
//! minutes; the campaign is the README's first command and runs in CI); instead the test
//! `tests/shipped_ranking.rs` re-runs every shipped candidate at its shipped fitted values and
//! checks that the fitted and held-out figures are the ones shipped, bit for bit, and that the
//! file holds every candidate of `candidates.toml`.

use super::escape;
use crate::campaign::Campaign;
use serde_json::Value;
use std::fmt::Write;

/// The shipped ranking (`pneubench calibrate`'s `ranking.json`).
pub const SHIPPED: &str = include_str!("../../calibrate/ranking.json");

/// Within this fraction of the thesis's sine RMS the goal is met.
const SINE_GOAL: f64 = 0.3;

fn num(v: &Value, digits: usize) -> String {
    v.as_f64()
        .map_or_else(|| "&mdash;".to_string(), |x| format!("{x:.digits$}"))
}

fn count(v: &Value, key: &str) -> u64 {
    v[key].as_u64().unwrap_or(0)
}

fn statements_kept(score: &Value) -> (u64, u64) {
    let list = score["statements"]
        .as_array()
        .map_or(&[][..], Vec::as_slice);
    let broken: u64 = list.iter().map(|s| count(s, "broken")).sum();
    let runs = list.len() as u64;
    (runs - broken.min(runs), runs)
}

/// The section, for the thesis campaign only (empty for the others).
pub(super) fn section(campaign: &Campaign) -> String {
    if campaign.name != "thesis" {
        return String::new();
    }
    let Ok(ranking) = serde_json::from_str::<Value>(SHIPPED) else {
        return "<h2 id=\"twin\">The twin</h2><p class=\"bad\">ranking.json does not parse</p>"
            .into();
    };
    let candidates = ranking["candidates"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let mut html = String::from(
        "<h2 id=\"twin\">The twin: candidate plants ranked on chapter 5</h2><p class=\"legend\">",
    );
    let _ = write!(
        html,
        "From <code>crates/pneubench-lab/calibrate/ranking.json</code>, written by <code>{}</code> \
         (budget {} evaluations per candidate, seed {}); the test <code>shipped_ranking</code> \
         re-runs every candidate at these fitted values and checks each figure. Fitted on Tables \
         {}; held out (never fitted): Tables {}. Criterion: {}; candidates within {} of each \
         other's deviance cannot be told apart by these data. Sine RMS from {} s to the end \
         (the window fixed before looking) and over the whole run.</p>",
        escape(ranking["command"].as_str().unwrap_or("")),
        ranking["settings"]["budget"],
        ranking["settings"]["seed"],
        list(&ranking["fitted_tables"]),
        list(&ranking["held_out_tables"]),
        escape(ranking["criterion"].as_str().unwrap_or("")),
        num(&ranking["indistinguishable_within"], 1),
        num(&ranking["sine_window_start_s"], 0),
    );
    html.push_str(&ranking_table(&candidates));
    html.push_str("<div class=\"grid\">");
    html.push_str(&figures_table(
        &candidates,
        "fitted_score",
        "On the fitted tables (what the fit reached)",
    ));
    html.push_str(&figures_table(
        &candidates,
        "held_out",
        "On the held-out tables (the check)",
    ));
    html.push_str("</div>");
    html.push_str(&sine_table(&candidates));
    html.push_str(&can_and_cannot(&candidates));
    html
}

fn list(v: &Value) -> String {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(Value::as_str)
                .collect::<Vec<_>>()
                .join(", ")
        })
        .unwrap_or_default()
}

fn ranking_table(candidates: &[Value]) -> String {
    let mut html = String::from(
        "<table><caption>Ranking (lower held-out deviance is better)</caption><tr><th>rank</th>\
         <th class=\"l\">candidate</th><th>k</th><th class=\"l\">fitted</th><th>fit loss</th>\
         <th>AIC (fit)</th><th>held-out deviance</th><th class=\"l\">cannot be told from</th></tr>",
    );
    for c in candidates {
        let fitted: Vec<String> = c["fitted"]
            .as_array()
            .map_or(&[][..], Vec::as_slice)
            .iter()
            .map(|f| {
                let key = f["key"].as_str().unwrap_or("").trim_start_matches("plant.");
                let bound = if f["on_bound"].as_bool() == Some(true) {
                    " (on a bound)"
                } else {
                    ""
                };
                format!(
                    "{key} = {:.4e}{bound}",
                    f["value"].as_f64().unwrap_or(f64::NAN)
                )
            })
            .collect();
        let _ = write!(
            html,
            "<tr><td>{}</td><td class=\"l\">{}</td><td>{}</td><td class=\"l\">{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td class=\"l\">{}</td></tr>",
            c["rank"],
            escape(c["name"].as_str().unwrap_or("")),
            c["k"],
            escape(&fitted.join("; ")),
            num(&c["fit_loss"], 2),
            num(&c["aic_fit"], 2),
            num(&c["criterion"], 2),
            escape(&list(&c["indistinguishable_from"])),
        );
    }
    html.push_str("</table>");
    html
}

fn figures_table(candidates: &[Value], key: &str, caption: &str) -> String {
    let mut html = format!(
        "<table><caption>{caption}</caption><tr><th class=\"l\">candidate</th><th>median |dt| s</th>\
         <th>worst |dt| s</th><th>in/out of band as the thesis</th><th>thesis out, twin out</th>\
         <th>overshoot statements kept</th></tr>"
    );
    for c in candidates {
        let s = &c[key];
        let (kept, statements) = statements_kept(s);
        let _ = write!(
            html,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}/{}</td><td>{}/{}</td><td>{}</td></tr>",
            escape(c["name"].as_str().unwrap_or("")),
            num(&s["median_abs_time_s"], 3),
            num(&s["worst_abs_time_s"], 3),
            count(s, "band_agree"),
            count(s, "band_runs"),
            count(s, "thesis_out_model_out"),
            count(s, "thesis_out"),
            if statements == 0 {
                "&mdash;".to_string()
            } else {
                format!("{kept}/{statements}")
            },
        );
    }
    html.push_str("</table>");
    html
}

fn sines(c: &Value) -> &[Value] {
    c["held_out"]["sine"]
        .as_array()
        .map_or(&[][..], Vec::as_slice)
}

fn sine_table(candidates: &[Value]) -> String {
    let mut html = String::from(
        "<table><caption>Sine (Table 5.14, held out): RMS error, mm, from 2 s to the end / whole \
         run, against the thesis's (goal: within 30 % from 2 s)</caption><tr><th class=\"l\">candidate</th>",
    );
    if let Some(first) = candidates.first() {
        for s in sines(first) {
            let _ = write!(
                html,
                "<th>{} (thesis {})</th>",
                escape(s["scheme"].as_str().unwrap_or("")),
                num(&s["thesis_mm"], 3)
            );
        }
    }
    html.push_str("</tr>");
    for c in candidates {
        let _ = write!(
            html,
            "<tr><td class=\"l\">{}</td>",
            escape(c["name"].as_str().unwrap_or(""))
        );
        for s in sines(c) {
            let ratio = s["window_ratio"].as_f64().unwrap_or(f64::NAN);
            let class = if (ratio - 1.0).abs() <= SINE_GOAL {
                ""
            } else {
                " class=\"bad\""
            };
            let _ = write!(
                html,
                "<td{class}>{} / {} ({:+.0} %)</td>",
                num(&s["window_mm"], 3),
                num(&s["whole_mm"], 3),
                100.0 * (ratio - 1.0)
            );
        }
        html.push_str("</tr>");
    }
    html.push_str("</table>");
    html
}

fn can_and_cannot(candidates: &[Value]) -> String {
    let Some(best) = candidates.first() else {
        return String::new();
    };
    let name = escape(best["name"].as_str().unwrap_or(""));
    let h = &best["held_out"];
    let (kept, statements) = statements_kept(h);
    let (mut met, mut missed) = (Vec::new(), Vec::new());
    for s in sines(best) {
        let ratio = s["window_ratio"].as_f64().unwrap_or(f64::NAN);
        let scheme = s["scheme"].as_str().unwrap_or("").to_string();
        if (ratio - 1.0).abs() <= SINE_GOAL {
            met.push(scheme);
        } else {
            missed.push(format!("{scheme} ({:+.0} %)", 100.0 * (ratio - 1.0)));
        }
    }
    let close = list(&best["indistinguishable_from"]);
    let mut html = String::from("<h3>What the twin can and cannot predict</h3><ul class=\"sum\">");
    let _ = write!(
        html,
        "<li>Best on the held-out tables: <b>{name}</b>. {}</li>",
        if close.is_empty() {
            "No other candidate is within the deviance margin: the data tell it from the others."
                .to_string()
        } else {
            format!("These data cannot tell it from: {}.", escape(&close))
        }
    );
    let _ = write!(
        html,
        "<li>Whether a step ends within 0.1 mm: as the thesis's in {}/{} held-out runs; of the {} \
         the thesis ended outside, the twin ends {} outside.</li>",
        count(h, "band_agree"),
        count(h, "band_runs"),
        count(h, "thesis_out"),
        count(h, "thesis_out_model_out"),
    );
    let _ = write!(
        html,
        "<li>Overshoot as the thesis states it: {kept} of {statements} statements kept.</li>\
         <li>First times in band: median |difference| {} s, worst {} s. The thesis's are single \
         runs that scatter (SPEC-NOTES section 6): the twin predicts their spread, not each run.</li>",
        num(&h["median_abs_time_s"], 3),
        num(&h["worst_abs_time_s"], 3),
    );
    let _ = write!(
        html,
        "<li>Sine RMS from 2 s: within 30 % of the thesis for {}{}.</li>",
        if met.is_empty() {
            "no scheme".to_string()
        } else {
            met.join(", ")
        },
        if missed.is_empty() {
            String::new()
        } else {
            format!("; outside for {}", missed.join(", "))
        }
    );
    html.push_str(
        "<li>Not predicted: what chapter 5 does not measure (the chambers' pressures, dead volumes \
         and orifice sizes are fitted as whatever reproduces the positions, not measured), the 1 kg \
         cases and Table 5.12 (excluded), and seal wear. A user's own rig needs its own \
         calibration (<code>pneubench identify</code>, then <code>pneubench calibrate</code>).</li></ul>",
    );
    html
}
