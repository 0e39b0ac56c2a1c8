//! The report's section of a random case: per matrix point, the yield, percentiles of time to
//! band and errors, histograms and empirical distribution functions, and the worst draws with
//! the config that reproduces each.

use super::{escape, fmt};
use crate::campaign::RunSet;
use crate::stats::{GroupStats, LogHistogram, Quantiles};
use crate::svg::{PALETTE, Plot, Series};
use std::fmt::Write;

/// Bins of the report's histograms.
const HISTOGRAM_BINS: usize = 30;

fn point_text(point: &[(String, toml::Value)]) -> String {
    point
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn quantile_row(label: &str, q: &Quantiles, digits: usize) -> String {
    format!(
        "<tr><td class=\"l\">{label}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
        q.count,
        fmt(q.mean, digits),
        fmt(q.min, digits),
        fmt(q.p50, digits),
        fmt(q.p90, digits),
        fmt(q.p99, digits),
        fmt(q.max, digits)
    )
}

fn histogram_plot(title: &str, x_label: &str, h: &LogHistogram, color: &'static str) -> String {
    let mut points = Vec::new();
    for (lo, hi, count) in h.linear(HISTOGRAM_BINS) {
        points.push((lo, count as f64));
        points.push((hi, count as f64));
    }
    if points.is_empty() {
        return String::new();
    }
    let plot = Plot {
        title: title.to_string(),
        x_label: x_label.to_string(),
        y_label: "runs".into(),
        series: vec![Series {
            label: format!("{} runs, {HISTOGRAM_BINS} bins", h.n),
            points,
            color,
            dashed: false,
        }],
        keep_order: true,
        ..Plot::default()
    };
    plot.to_svg(330.0, 230.0)
}

fn cdf_plot(title: &str, x_label: &str, h: &LogHistogram, color: &'static str) -> String {
    let mut points = Vec::new();
    let mut last = 0.0;
    for (x, f) in h.cdf() {
        points.push((x, last));
        points.push((x, f));
        last = f;
    }
    if points.is_empty() {
        return String::new();
    }
    let plot = Plot {
        title: title.to_string(),
        x_label: x_label.to_string(),
        y_label: "share of runs".into(),
        series: vec![Series {
            label: "empirical CDF".into(),
            points,
            color,
            dashed: false,
        }],
        y_range: Some((0.0, 1.0)),
        keep_order: true,
        ..Plot::default()
    };
    plot.to_svg(330.0, 230.0)
}

fn worst_table<S: RunSet + ?Sized>(set: &S, group: &GroupStats) -> String {
    let mut html = String::from(
        "<table><caption>The worst draws (never within the band first, then the slowest; \
         ties by final error)</caption><tr><th class=\"l\">run</th><th>time to band (s)</th>\
         <th>final |error| (mm)</th><th>overshoot (mm)</th><th class=\"l\">values</th></tr>",
    );
    for w in &group.worst {
        let _ = write!(
            html,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{:.4}</td><td>{}</td><td class=\"l\">{}</td></tr>",
            escape(&w.run),
            w.time_to_band_s
                .map_or_else(|| "never".to_string(), |t| format!("{t:.3}")),
            w.final_abs_error_mm,
            fmt(w.overshoot_mm, 4),
            escape(&point_text(&w.point))
        );
    }
    html.push_str("</table>");
    for w in &group.worst {
        if let Some(toml) = w.index.and_then(|i| set.reproduce(i)) {
            let _ = write!(
                html,
                "<details><summary>Reproduce {}: save as <code>run.toml</code>, then \
                 <code>pneubench simulate run.toml --out DIR</code></summary><pre class=\"cfg\">{}</pre></details>",
                escape(&w.run),
                escape(&toml)
            );
        }
    }
    html
}

/// The random statistics of case `case` (empty for a case without draws).
pub(super) fn section<S: RunSet + ?Sized>(set: &S, groups: &[GroupStats], case: &str) -> String {
    let mut html = String::new();
    for (n, group) in groups.iter().filter(|g| g.case == case).enumerate() {
        let color = PALETTE[n % PALETTE.len()];
        let at = if group.point.is_empty() {
            String::new()
        } else {
            format!(" at {}", escape(&point_text(&group.point)))
        };
        let _ = write!(
            html,
            "<p class=\"sum\"><b>Random draws{at}</b>: {} runs; yield {:.2} % ({} runs within the \
             band at the end, with no fault and an overshoot of at most {} mm); {} within the \
             band at the end; {} faulted.</p>",
            group.runs,
            100.0 * group.yield_fraction,
            group.yielded,
            group.overshoot_tolerance_mm,
            group.in_band,
            group.faulted
        );
        html.push_str(
            "<table><caption>Percentiles (from a logarithmic histogram: within 0.5 %; mean, \
             min and max exact)</caption><tr><th class=\"l\"></th><th>runs</th><th>mean</th>\
             <th>min</th><th>p50</th><th>p90</th><th>p99</th><th>max</th></tr>",
        );
        html.push_str(&quantile_row(
            "time to band (s), runs within the band",
            &group.time_to_band_s,
            3,
        ));
        html.push_str(&quantile_row(
            "final |error| (mm)",
            &group.final_abs_error_mm,
            4,
        ));
        html.push_str(&quantile_row("RMS error (mm)", &group.rms_error_mm, 4));
        html.push_str(&quantile_row("overshoot (mm)", &group.overshoot_mm, 4));
        html.push_str("</table><div class=\"figs\">");
        let h = &group.histograms;
        html.push_str(&histogram_plot(
            "Time to band",
            "t (s)",
            &h.time_to_band_s,
            color,
        ));
        html.push_str(&cdf_plot("Time to band", "t (s)", &h.time_to_band_s, color));
        html.push_str(&histogram_plot(
            "Final |error|",
            "mm",
            &h.final_abs_error_mm,
            color,
        ));
        html.push_str(&cdf_plot(
            "Final |error|",
            "mm",
            &h.final_abs_error_mm,
            color,
        ));
        html.push_str("</div>");
        html.push_str(&worst_table(set, group));
    }
    html
}
