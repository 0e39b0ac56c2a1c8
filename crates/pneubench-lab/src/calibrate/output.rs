//! What `pneubench calibrate` writes: `calibration.json`, `calibration.csv` (per candidate per
//! case, thesis against model), `NAME.toml` (a candidate's fitted `[plant]`, ready for
//! `simulate`), `ranking.json` (the ranking without the case rows: what the thesis campaign's
//! report shows), `report.html`, and the ranking table it prints.

use super::{Calibration, CandidateResult};
use pneubench_sim::config::name_of;
use std::fmt::Write as _;

fn opt(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(String::new, |v| format!("{v:.digits$}"))
}

fn flag(value: Option<bool>) -> &'static str {
    match value {
        Some(true) => "yes",
        Some(false) => "no",
        None => "",
    }
}

/// `calibration.json`.
pub fn to_json(calibration: &Calibration) -> Result<String, serde_json::Error> {
    serde_json::to_string_pretty(calibration).map(|s| s + "\n")
}

/// The command that writes `ranking.json` (the file shipped as
/// `crates/pneubench-lab/calibrate/ranking.json`, which the thesis campaign's report shows).
pub const RANKING_COMMAND: &str = "pneubench calibrate --out DIR (DIR/ranking.json)";

/// `ranking.json`: the ranking without the case-by-case rows: per candidate its free
/// parameters as fitted, the fitted set's and the held-out set's figures apart, the criterion
/// and the candidates it cannot be told from; the settings that made it and the command.
pub fn ranking_json(calibration: &Calibration) -> Result<String, serde_json::Error> {
    let candidates: Vec<serde_json::Value> = calibration
        .candidates
        .iter()
        .map(|c| {
            serde_json::json!({
                "name": c.name,
                "description": c.description,
                "k": c.fitted.len(),
                "fitted": c.fitted,
                // The fitted values bit for bit (a JSON number may parse back an ulp off).
                "fitted_bits": c
                    .fitted
                    .iter()
                    .map(|f| format!("{:016x}", f.value.to_bits()))
                    .collect::<Vec<_>>(),
                "fit_loss": c.fit_loss.total,
                "aic_fit": c.aic_fit,
                "criterion": c.criterion,
                "rank": c.rank,
                "indistinguishable_from": c.indistinguishable_from,
                "faulted_runs": c.faulted_runs,
                "fitted_score": c.fitted_score,
                "held_out": c.held_out,
            })
        })
        .collect();
    let value = serde_json::json!({
        "command": RANKING_COMMAND,
        "settings": calibration.settings,
        "fitted_tables": calibration.fitted_tables,
        "held_out_tables": calibration.held_out_tables,
        "criterion": calibration.criterion,
        "indistinguishable_within": calibration.indistinguishable_within,
        "sine_window_start_s": calibration.sine_window_start_s,
        "candidates": candidates,
        "skipped": calibration.skipped,
    });
    serde_json::to_string_pretty(&value).map(|s| s + "\n")
}

/// The CSV columns of `calibration.csv`.
pub const CSV_COLUMNS: [&str; 18] = [
    "candidate",
    "set",
    "table",
    "scheme",
    "run",
    "thesis_ss_inch",
    "model_ss_inch",
    "ss_difference_counts",
    "thesis_ends_in_band",
    "model_ends_in_band",
    "thesis_first_time_in_band_s",
    "model_first_time_in_band_s",
    "thesis_overshoot_mm",
    "model_overshoot_mm",
    "thesis_rms_mm",
    "model_rms_window_mm",
    "model_rms_whole_mm",
    "model_fault",
];

/// `calibration.csv`: one row per candidate per case.
pub fn to_csv(calibration: &Calibration) -> Result<Vec<u8>, csv::Error> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer.write_record(CSV_COLUMNS)?;
    let band = calibration.settings.weights.band_mm;
    for c in &calibration.candidates {
        for row in &c.cases {
            let (o, m) = (&row.thesis, &row.model);
            let counts = match (o.ss_inch, m.ss_inch) {
                (Some(a), Some(b)) => Some((b - a) * 25.4 / super::loss::COUNT_MM),
                _ => None,
            };
            writer.write_record([
                c.name.clone(),
                row.set.to_string(),
                o.table.clone(),
                name_of(&o.scheme),
                o.run.clone(),
                opt(o.ss_inch, 4),
                opt(m.ss_inch, 5),
                opt(counts, 1),
                flag(super::loss::thesis_ends_in_band(o, band)).to_string(),
                flag(o.target_mm.map(|_| m.ends_in_band)).to_string(),
                opt(o.rise_s, 3),
                opt(m.first_time_in_band_s, 3),
                opt(o.overshoot_mm, 4),
                opt(m.overshoot_mm, 4),
                opt(o.rms_mm, 3),
                opt(m.rms_window_mm, 4),
                opt(m.rms_whole_mm, 4),
                m.fault.clone(),
            ])?;
        }
    }
    writer.flush()?;
    writer
        .into_inner()
        .map_err(|e| csv::Error::from(e.into_error()))
}

/// A candidate's fitted config: `[plant] rig = "thesis_chapter_5"`, its keys and its fitted
/// values, with a header that says where they come from.
pub fn fitted_toml(c: &CandidateResult) -> String {
    let mut plant = toml::Table::new();
    plant.insert("rig".into(), toml::Value::String("thesis_chapter_5".into()));
    for (key, value) in &c.plant {
        plant.insert(key.clone(), value.clone());
    }
    for p in &c.fitted {
        plant.insert(
            p.key.trim_start_matches("plant.").to_string(),
            toml::Value::Float(p.value),
        );
    }
    let mut doc = toml::Table::new();
    doc.insert("plant".into(), toml::Value::Table(plant));
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Candidate `{}`, calibrated by pneubench calibrate",
        c.name
    );
    let _ = writeln!(
        out,
        "# on the thesis's Tables 5.1 to 5.6 and weights up to 500 g (rank {}, held-out deviance {:.2}).",
        c.rank, c.criterion
    );
    for p in &c.fitted {
        let _ = writeln!(
            out,
            "# fitted: {} = {} (bounds {} to {}, {}){}",
            p.key,
            p.value,
            p.lower,
            p.upper,
            name_of(&p.scale),
            if p.on_bound { " ON A BOUND" } else { "" }
        );
    }
    let _ = writeln!(
        out,
        "# Use it under an experiment: pneubench simulate {}.toml EXPERIMENT.toml --out DIR",
        c.name
    );
    out.push_str(&toml::to_string(&doc).unwrap_or_default());
    out
}

/// The ranking as a text table.
pub fn ranking_table(calibration: &Calibration) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<4} {:<24} {:>2} {:>9} {:>9} {:>8} {:>8} {:>7} {:>7}  sine RMS 2 s..end / whole (mm)",
        "rank", "candidate", "k", "fit L", "held D", "med dt", "max dt", "band", "over"
    );
    for c in &calibration.candidates {
        let h = &c.held_out;
        let statements_kept = h.statements.iter().filter(|s| s.broken == 0).count();
        let sine: Vec<String> = h
            .sine
            .iter()
            .map(|s| {
                format!(
                    "{} {}/{} vs {}",
                    name_of(&s.scheme),
                    opt(s.window_mm, 3),
                    opt(s.whole_mm, 3),
                    s.thesis_mm
                )
            })
            .collect();
        let _ = writeln!(
            out,
            "{:<4} {:<24} {:>2} {:>9.2} {:>9.2} {:>8} {:>8} {:>7} {:>7}  {}",
            c.rank,
            c.name,
            c.fitted.len(),
            c.fit_loss.total,
            c.criterion,
            opt(h.median_abs_time_s, 3),
            opt(h.worst_abs_time_s, 3),
            format!("{}/{}", h.band_agree, h.band_runs),
            format!("{}/{}", statements_kept, h.statements.len()),
            sine.join(", ")
        );
    }
    for c in &calibration.candidates {
        if !c.indistinguishable_from.is_empty() {
            let _ = writeln!(
                out,
                "cannot tell apart: {} and {} (held-out deviance within {})",
                c.name,
                c.indistinguishable_from.join(", "),
                calibration.indistinguishable_within
            );
        }
        for w in &c.warnings {
            let _ = writeln!(out, "warning: {w}");
        }
    }
    for s in &calibration.skipped {
        // The plant's list of the keys it knows is in calibration.json; here, the key it refused.
        let reason = s
            .reason
            .split(", expected one of")
            .next()
            .unwrap_or(&s.reason);
        let _ = writeln!(out, "skipped: {}: {reason}", s.name);
    }
    out
}

pub(crate) fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
