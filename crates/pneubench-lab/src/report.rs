//! The campaign report: one self-contained HTML file (inline CSS and SVG, no scripts, no
//! external files or links) with, per case, the thesis's tables with our values beside them
//! and figures like the thesis's.

use crate::campaign::{Campaign, Figures, RunResult, RunSet, TableSpec};
use crate::results::{Comparison, Quantity, comparisons_with};
use crate::svg::PALETTE;

mod figures;
mod guide;
mod kept;
mod random;
mod ranking;
use figures::figures;
pub use kept::{
    CaseSummary, Kept, MAX_FIGURE_POINTS, MAX_TABLE_RUNS, Selection, entered_late, selection,
};
use pneubench_sim::config::{SchemeName, name_of};
use std::fmt::Write;

/// What the report's header says about how it was made.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportInfo {
    /// The command that regenerates the report.
    pub command: String,
    /// When it was made (UTC).
    pub date: String,
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn fmt(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(|| "&mdash;".to_string(), |v| format!("{v:.digits$}"))
}

fn signed(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(String::new, |v| format!("{v:+.digits$}"))
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1320px;margin:1em auto;padding:0 1em;color:#222}\
h1{font-size:1.5em}h2{margin-top:2em;border-bottom:2px solid #ccc}h3{margin-top:1.6em}\
table{border-collapse:collapse;font-size:12px;margin:4px}td,th{border:1px solid #ccc;padding:2px 5px;text-align:right}\
th{background:#f3f3f3}td.l,th.l{text-align:left}caption{font-weight:bold;text-align:left;padding:3px 0;font-size:12px}\
.grid{display:flex;flex-wrap:wrap;gap:8px;align-items:flex-start}.note{font-size:11px;color:#555;max-width:420px;text-align:left}\
.meta{font-size:13px;color:#444}code{background:#f4f4f4;padding:1px 4px}.figs{display:flex;flex-wrap:wrap;gap:6px}\
.bad{color:#b00}.toc{font-size:13px;columns:2}.legend{font-size:12px;color:#333;max-width:1000px}\
.sum{font-size:13px}.cfg{font-size:12px;color:#444}details{margin:6px 0}summary{cursor:pointer;font-size:13px}";

fn scheme_color(scheme: SchemeName) -> &'static str {
    match scheme {
        SchemeName::Smc1 => PALETTE[0],
        SchemeName::Smc2 => PALETTE[1],
        SchemeName::Smc3 => PALETTE[2],
        SchemeName::Psmc => PALETTE[3],
        SchemeName::Pid => PALETTE[4],
        SchemeName::Pva => PALETTE[5],
        SchemeName::Dsmc => "#8c564b",
    }
}

fn scheme_title(scheme: SchemeName) -> String {
    match scheme {
        SchemeName::Psmc => return "Predictor scheme".to_string(),
        SchemeName::Pid => return "PID baseline".to_string(),
        SchemeName::Pva => return "PVA baseline".to_string(),
        SchemeName::Dsmc => return "Discrete-time scheme".to_string(),
        _ => {}
    }
    format!("Scheme {}", &name_of(&scheme)[3..])
}

/// The report as HTML text, from every run's result (see [`render_kept`]).
pub fn render(campaign: &Campaign, results: &[RunResult], info: &ReportInfo) -> String {
    let chosen = selection(campaign);
    let mut kept = Kept::new(campaign);
    for (index, result) in results.iter().enumerate() {
        kept.observe(&result.spec, &result.outcome.metrics);
        if campaign.results == crate::campaign::ResultsKind::Faults
            && kept.faults.len() < MAX_TABLE_RUNS
        {
            kept.faults.push(crate::faults::outcome(result));
        }
        if chosen.metrics.contains(&index) {
            let mut result = result.clone();
            if !chosen.traces.contains(&index) {
                result.outcome.trace = pneubench_sim::Trace::default();
            }
            kept.runs.insert(index, result);
        }
    }
    render_kept(campaign, &kept, info)
}

/// The report as HTML text, from the runs that [`selection`] picked.
pub fn render_kept<S: RunSet + ?Sized>(set: &S, kept: &Kept, info: &ReportInfo) -> String {
    let campaign = set.meta();
    let all = comparisons_with(set, &|i| kept.metrics(i));
    let total: usize = kept.runs_per_case.iter().sum();
    let mut html = String::new();
    let _ = write!(
        html,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style></head><body>",
        escape(&campaign.title_or_name())
    );
    let _ = write!(html, "<h1>{}</h1>", escape(&campaign.title_or_name()));
    let _ = write!(
        html,
        "<p class=\"meta\">pneubench {} &middot; {} &middot; {total} runs &middot; regenerate with <code>{}</code></p>",
        env!("CARGO_PKG_VERSION"),
        escape(&info.date),
        escape(&info.command)
    );
    html.push_str(&guide::legend(reference_word(campaign)));
    html.push_str(&guide::contents(campaign));
    html.push_str(&summary(campaign, &all));
    html.push_str(&ranking::section(campaign));
    if campaign.results == crate::campaign::ResultsKind::Faults {
        html.push_str(&faults_table(&kept.faults));
    }

    let groups = kept.finished_groups();
    let mut group = None;
    for (case_index, case) in campaign.cases.iter().enumerate() {
        if group.as_deref() != Some(case.group.as_str()) {
            group = Some(case.group.clone());
            if !case.group.is_empty() {
                let _ = write!(html, "<h2>{}</h2>", escape(&case.group));
            }
        }
        let runs: Vec<&RunResult> = kept
            .runs
            .values()
            .filter(|r| r.spec.case == case_index)
            .collect();
        let title = if case.title.is_empty() {
            &case.name
        } else {
            &case.title
        };
        let _ = write!(
            html,
            "<h3 id=\"{}\">{}</h3>",
            escape(&case.name),
            escape(title)
        );
        if let Some(summary) = kept.summaries.get(case_index) {
            html.push_str(&guide::case_summary(summary));
        }
        html.push_str(&random::section(set, &groups, &case.name));
        if let Some(first) = runs.first() {
            html.push_str(&guide::settings(case, first));
        }
        let tables: Vec<&TableSpec> = campaign
            .tables
            .iter()
            .filter(|t| t.case == case.name)
            .collect();
        if !tables.is_empty() {
            html.push_str("<div class=\"grid\">");
            for table in tables {
                html.push_str(&reference_table(set, kept, table, &all));
            }
            html.push_str("</div>");
        }
        if case.figures != Figures::None {
            let drawn: Vec<&RunResult> = runs
                .iter()
                .copied()
                .filter(|r| !r.outcome.trace.rows.is_empty())
                .collect();
            html.push_str(&figures(&drawn, case.figures));
        }
        let in_case = kept.runs_per_case.get(case_index).copied().unwrap_or(0);
        let listed: Vec<&RunResult> = runs.into_iter().take(MAX_TABLE_RUNS).collect();
        html.push_str(&runs_table(&listed, in_case));
    }
    html.push_str("</body></html>\n");
    html
}

impl Campaign {
    fn title_or_name(&self) -> String {
        if self.title.is_empty() {
            self.name.clone()
        } else {
            self.title.clone()
        }
    }
}

fn summary(campaign: &Campaign, all: &[Comparison]) -> String {
    let time: Vec<&Comparison> = all
        .iter()
        .filter(|c| c.quantity == Quantity::TimeToBandS)
        .collect();
    if time.is_empty() {
        return String::new();
    }
    let mut html = String::from(
        "<table><caption>Time to band against the reference values, per group of cases</caption>\
         <tr><th class=\"l\">group</th><th>values</th><th>within 0.05 s</th><th>median |&Delta;| (s)</th><th>never in band (ours)</th></tr>",
    );
    let mut groups: Vec<String> = Vec::new();
    for case in &campaign.cases {
        if !groups.contains(&case.group) {
            groups.push(case.group.clone());
        }
    }
    for group in groups {
        let in_group: Vec<&&Comparison> = time
            .iter()
            .filter(|c| {
                campaign
                    .tables
                    .iter()
                    .find(|t| t.id == c.table)
                    .and_then(|t| campaign.cases.iter().find(|k| k.name == t.case))
                    .is_some_and(|k| k.group == group)
            })
            .collect();
        if in_group.is_empty() {
            continue;
        }
        let mut diffs: Vec<f64> = in_group
            .iter()
            .filter_map(|c| c.difference())
            .map(f64::abs)
            .collect();
        diffs.sort_by(f64::total_cmp);
        let within = diffs.iter().filter(|d| **d <= 0.05).count();
        let never = in_group.iter().filter(|c| c.ours.is_none()).count();
        let median = if diffs.is_empty() {
            None
        } else {
            Some(diffs[diffs.len() / 2])
        };
        let _ = write!(
            html,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{within}</td><td>{}</td><td>{never}</td></tr>",
            escape(&group),
            in_group.len(),
            fmt(median, 3)
        );
    }
    html.push_str("</table>");
    html
}

fn faults_table(outcomes: &[crate::faults::FaultOutcome]) -> String {
    let mut html = String::from(
        "<table><caption>Faults: detection and the safe state (valves vented, lock engaged, fault latched), \
         times from the fault's start</caption><tr><th class=\"l\">fault</th><th class=\"l\">detected as</th>\
         <th>detected after (ms)</th><th>safe state after (ms)</th><th>max excursion (mm)</th>\
         <th>max pressure (kPa)</th><th>safe</th></tr>",
    );
    for o in outcomes {
        let _ = write!(
            html,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{:.3}</td><td>{:.0}</td><td{}>{}</td></tr>",
            escape(&o.fault),
            escape(&o.code),
            fmt(o.detected_after_ms, 0),
            fmt(o.safe_state_after_ms, 0),
            o.max_excursion_mm,
            o.max_pressure_pa / 1000.0,
            if o.safe { "" } else { " class=\"bad\"" },
            o.safe
        );
    }
    html.push_str("</table>");
    html
}

/// A dagger after a time to band reached only in the last 5 % of the run.
fn late_mark(m: &pneubench_sim::Metrics) -> &'static str {
    if entered_late(m) {
        "<span class=\"bad\" title=\"entered the band in the last 5 % of the run\">&dagger;</span>"
    } else {
        ""
    }
}

/// The word for a table's reference values: "thesis" for the built-in thesis campaign's
/// tables, "reference" for a user's.
pub fn reference_word(campaign: &Campaign) -> &'static str {
    if campaign.name == "thesis" {
        "thesis"
    } else {
        "reference"
    }
}

fn describe(run: &RunResult) -> String {
    let c = &run.spec.config;
    let e = &run.spec.experiment;
    let valve = match c.plant.valve {
        pneubench_sim::config::ValveName::Ideal => "ideal valves".to_string(),
        pneubench_sim::config::ValveName::VentDeadTime => format!(
            "vent_dead_time valves (dead time {} ms only on reopening from vent, below {} Pa; \
             filling &tau; = {} ms, exhausting &tau; = {:.1} ms, line delay {} ms)",
            c.plant.valve_dead_time_s * 1000.0,
            c.plant.vent_pressure_pa(),
            c.plant.valve_time_constant_s * 1000.0,
            c.plant.exhaust_time_constant_s() * 1000.0,
            c.plant.line_delay_s() * 1000.0
        ),
        other => format!(
            "{} valves (&tau; = {} ms, dead time {} ms)",
            name_of(&other),
            c.plant.valve_time_constant_s * 1000.0,
            c.plant.valve_dead_time_s * 1000.0
        ),
    };
    let chambers = if c.plant.orifice_chambers() {
        format!(
            "orifice chambers (Richer and Hurmuzlu: fill area {:.3e} m&sup2;, exhaust area {:.3e} \
             m&sup2;, proportional band {} Pa, supply {} Pa, dead volume {:.3e} m&sup3;)",
            c.plant.orifice_fill_area(),
            c.plant.orifice_exhaust_area(),
            c.plant.orifice_band_pa(),
            c.plant.orifice_supply_pa(),
            c.plant.with_lines_folded().dead_volume_m3()
        )
    } else {
        "regulated chambers (each at its valve's pressure, section 3.2)".to_string()
    };
    let chambers = if c.plant.trapped() {
        format!("{chambers}, the idle chamber trapped behind its shut valve")
    } else {
        chambers
    };
    let encoder = if c.plant.encoder_counts_per_inch > 0.0 {
        format!("encoder {} counts/in", c.plant.encoder_counts_per_inch)
    } else {
        "perfect position measurement".to_string()
    };
    format!(
        "<p class=\"cfg\">{} control at {} Hz, {valve}, {chambers}, {encoder}; plant mass {:.3} kg, viscous {:.1} N&nbsp;s/m, \
         Coulomb {} N, static {} N; gains <code>{}</code>; the law's model: {:.3} kg, {:.1} N&nbsp;s/m, {} N; {} s runs.</p>",
        name_of(&c.run.control),
        c.run.control_rate_hz,
        e.plant.total_mass_kg(),
        c.plant.viscous_friction_ns_per_m + c.plant.damper_ns_per_m,
        c.plant.coulomb_friction_n,
        c.plant.static_friction_n,
        name_of(&c.controller.gains),
        e.law.model.mass_kg,
        e.law.model.viscous_friction_ns_per_m,
        e.law.model.coulomb_friction_n,
        c.run.duration_s
    )
}

fn reference_table<S: RunSet + ?Sized>(
    set: &S,
    kept: &Kept,
    table: &TableSpec,
    all: &[Comparison],
) -> String {
    let campaign = set.meta();
    let schemes = [SchemeName::Smc1, SchemeName::Smc2, SchemeName::Smc3];
    let runs: Vec<Option<&RunResult>> = schemes
        .iter()
        .map(|s| set.table_run(table, *s).and_then(|i| kept.runs.get(&i)))
        .collect();
    let mut html = format!(
        "<table><caption>{}</caption><tr><th class=\"l\"></th>",
        escape(&table.title)
    );
    for s in schemes {
        let _ = write!(html, "<th colspan=\"3\">{}</th>", scheme_title(s));
    }
    html.push_str("</tr><tr><th></th>");
    for _ in schemes {
        let _ = write!(
            html,
            "<th>ours</th><th>{}</th><th>&Delta;</th>",
            reference_word(campaign)
        );
    }
    html.push_str("</tr>");
    let is_sine = runs
        .iter()
        .flatten()
        .any(|r| r.outcome.metrics.trajectory == "sine");
    let rows: &[(Quantity, usize)] = if is_sine {
        &[
            (Quantity::RmsErrorMm, 3),
            (Quantity::FirstTimeInBandS, 3),
            (Quantity::TimeToBandS, 3),
        ]
    } else {
        &[
            (Quantity::SsInch, 4),
            (Quantity::TimeToBandS, 3),
            (Quantity::OvershootMm, 4),
        ]
    };
    for &(quantity, digits) in rows {
        let _ = write!(html, "<tr><td class=\"l\">{}</td>", quantity.label());
        for (s, run) in schemes.iter().zip(&runs) {
            let ours = run.and_then(|r| quantity.ours(&r.outcome.metrics));
            let found = all
                .iter()
                .find(|c| c.table == table.id && c.scheme == *s && c.quantity == quantity);
            let class = match (quantity, found.and_then(Comparison::difference)) {
                (Quantity::TimeToBandS, Some(d)) if d.abs() > 0.05 => " class=\"bad\"",
                (Quantity::TimeToBandS, None) if found.is_some() => " class=\"bad\"",
                _ => "",
            };
            let _ = write!(
                html,
                "<td>{}</td><td>{}</td><td{class}>{}</td>",
                match run {
                    Some(r) if quantity == Quantity::TimeToBandS => {
                        format!("{}{}", fmt(ours, digits), late_mark(&r.outcome.metrics))
                    }
                    Some(_) => fmt(ours, digits),
                    None => String::new(),
                },
                found.map_or_else(String::new, |c| format!("{:.*}", digits, c.thesis)),
                found.map_or_else(String::new, |c| signed(c.difference(), digits))
            );
        }
        html.push_str("</tr>");
    }
    if !is_sine {
        html.push_str("<tr><td class=\"l\">SS (mm)</td>");
        for run in &runs {
            let _ = write!(
                html,
                "<td>{}</td><td></td><td></td>",
                run.map_or_else(String::new, |r| fmt(r.outcome.metrics.ss_position_mm, 3))
            );
        }
        html.push_str("</tr>");
    }
    html.push_str("</table>");
    if let Some(note) = &table.note {
        let _ = write!(
            html,
            "<p class=\"note\">{}: {}</p>",
            escape(&table.id),
            escape(note)
        );
    }
    format!("<div>{html}</div>")
}

fn runs_table(runs: &[&RunResult], in_case: usize) -> String {
    let summary = if in_case > runs.len() {
        format!(
            "The first {} of this case's {in_case} runs (every run is in <code>results.csv</code>)",
            runs.len()
        )
    } else {
        "All runs of this case".to_string()
    };
    let mut html = format!(
        "<details><summary>{summary}</summary><table><tr><th class=\"l\">run</th><th>seed</th>\
         <th>time to band (s)</th><th>overshoot (mm)</th><th>SS (mm)</th><th>SSE (mm)</th><th>RMS (mm)</th>\
         <th>rise 10-90 (s)</th><th>max p (kPa)</th><th class=\"l\">fault</th></tr>",
    );
    for run in runs {
        let m = &run.outcome.metrics;
        let _ = write!(
            html,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.4}</td><td>{}</td><td>{:.0}</td><td class=\"l\">{}</td></tr>",
            escape(&run.spec.id),
            run.spec.seed(),
            fmt(m.time_to_band_s, 3),
            late_mark(m),
            fmt(m.overshoot_mm, 4),
            fmt(m.ss_position_mm, 4),
            fmt(m.sse_mm, 4),
            m.rms_error_mm,
            fmt(m.rise_time_10_90_s, 3),
            m.max_pressure_pa / 1000.0,
            guide::fault_cell(m)
        );
    }
    html.push_str("</table></details>");
    html
}

/// Today's date and time in UTC from the system clock, as `YYYY-MM-DD HH:MM UTC`.
pub fn utc_now() -> String {
    let seconds = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64);
    let (days, rest) = (seconds.div_euclid(86_400), seconds.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02} UTC",
        rest / 3600,
        rest % 3600 / 60
    )
}
