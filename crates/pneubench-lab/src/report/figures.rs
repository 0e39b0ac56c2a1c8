//! The report's figures: per case, one group of plots per matrix point (schemes overlaid).

use super::{scheme_color, scheme_title};
use crate::campaign::{Figures, RunResult};
use crate::svg::{Band, PALETTE, Plot, Series};

pub(super) fn point_label(point: &[(String, toml::Value)]) -> String {
    let parts: Vec<String> = point
        .iter()
        .filter(|(k, _)| k != "controller.scheme")
        .map(|(k, v)| {
            let name = k.split('.').nth(1).unwrap_or(k);
            let value = match v {
                toml::Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            format!("{name} = {value}")
        })
        .collect();
    parts.join(", ")
}

fn series(runs: &[&RunResult], f: impl Fn(&pneubench_sim::TraceRow) -> (f64, f64)) -> Vec<Series> {
    runs.iter()
        .map(|r| Series {
            label: scheme_title(r.spec.scheme()),
            points: r.outcome.trace.rows.iter().map(&f).collect(),
            color: scheme_color(r.spec.scheme()),
            dashed: false,
        })
        .collect()
}

pub(super) fn figures(runs: &[&RunResult], kind: Figures) -> String {
    let mut groups: Vec<(String, Vec<&RunResult>)> = Vec::new();
    for run in runs {
        let label = point_label(&run.spec.point);
        match groups.iter_mut().find(|(l, _)| *l == label) {
            Some((_, list)) => list.push(run),
            None => groups.push((label, vec![run])),
        }
    }
    let (w, h) = (430.0, 270.0);
    let mut html = String::new();
    for (label, group) in groups {
        let Some(first) = group.first() else { continue };
        let sine = first.outcome.metrics.trajectory == "sine";
        let band_mm = first.outcome.metrics.band_mm;
        let suffix = if label.is_empty() {
            String::new()
        } else {
            format!(" ({label})")
        };
        let mut position = Plot {
            title: format!("Position{suffix}"),
            x_label: "t (s)".into(),
            y_label: "x (mm)".into(),
            series: series(&group, |r| (r.t_s, r.x_encoder_m * 1000.0)),
            ..Plot::default()
        };
        for run in &group {
            let Some(t) = run.outcome.metrics.fault_time_s else {
                continue;
            };
            let rows = &run.outcome.trace.rows;
            let (lo, hi) = rows.iter().fold((0.0f64, 0.0f64), |(lo, hi), r| {
                let x = r.x_encoder_m * 1000.0;
                (
                    lo.min(x).min(r.x_ref_m * 1000.0),
                    hi.max(x).max(r.x_ref_m * 1000.0),
                )
            });
            position.series.push(Series {
                label: format!(
                    "fault {} at {t:.3} s, {}",
                    run.outcome.metrics.fault,
                    scheme_title(run.spec.scheme())
                ),
                points: vec![(t, lo), (t, hi)],
                color: "#d00",
                dashed: true,
            });
        }
        position.series.push(Series {
            label: "reference".into(),
            points: first
                .outcome
                .trace
                .rows
                .iter()
                .map(|r| (r.t_s, r.x_ref_m * 1000.0))
                .collect(),
            color: "#000",
            dashed: true,
        });
        let error_limit = if sine { 1.0 } else { 0.5 };
        let error = Plot {
            title: format!("Error near the target, 0.1 mm band{suffix}"),
            x_label: "t (s)".into(),
            y_label: "x_ref - x (mm)".into(),
            series: series(&group, |r| (r.t_s, r.error_m * 1000.0)),
            bands: vec![Band {
                low: -band_mm,
                high: band_mm,
            }],
            y_range: Some((-error_limit, error_limit)),
            ..Plot::default()
        };
        if !label.is_empty() {
            html.push_str(&super::describe(first).replacen(
                "<p class=\"cfg\">",
                &format!("<p class=\"cfg\"><b>{}</b>: ", super::escape(&label)),
                1,
            ));
        }
        html.push_str("<div class=\"figs\">");
        html.push_str(&position.to_svg(w, h));
        html.push_str(&error.to_svg(w, h));
        if kind == Figures::Full || sine {
            let sliding = Plot {
                title: format!("Sliding variable s{suffix}"),
                x_label: "t (s)".into(),
                y_label: "s (m/s)".into(),
                series: series(&group, |r| (r.t_s, r.s)),
                ..Plot::default()
            };
            html.push_str(&sliding.to_svg(w, h));
        }
        if kind == Figures::Full {
            let mut phase = Plot {
                title: format!("Phase plane, with s = 0{suffix}"),
                x_label: "e (mm)".into(),
                y_label: "de/dt (mm/s)".into(),
                series: series(&group, |r| {
                    (r.error_m * 1000.0, (r.v_ref_mps - r.v_est_mps) * 1000.0)
                }),
                keep_order: true,
                ..Plot::default()
            };
            let e_max = group
                .iter()
                .flat_map(|r| {
                    r.outcome
                        .trace
                        .rows
                        .iter()
                        .map(|row| row.error_m.abs() * 1000.0)
                })
                .fold(0.0, f64::max);
            for run in &group {
                let lambda = run.spec.experiment.law.gains.lambda;
                phase.series.push(Series {
                    label: format!("s = 0, {}", scheme_title(run.spec.scheme())),
                    points: vec![(0.0, 0.0), (e_max, -lambda * e_max)],
                    color: scheme_color(run.spec.scheme()),
                    dashed: true,
                });
            }
            html.push_str(&phase.to_svg(w, h));
            for run in &group {
                let rows = &run.outcome.trace.rows;
                let pressures = Plot {
                    title: format!(
                        "Chamber pressures, {}{suffix}",
                        scheme_title(run.spec.scheme())
                    ),
                    x_label: "t (s)".into(),
                    y_label: "kPa".into(),
                    series: vec![
                        Series {
                            label: "p1 (bore)".into(),
                            points: rows.iter().map(|r| (r.t_s, r.p1_pa / 1000.0)).collect(),
                            color: PALETTE[3],
                            dashed: false,
                        },
                        Series {
                            label: "p2 (rod)".into(),
                            points: rows.iter().map(|r| (r.t_s, r.p2_pa / 1000.0)).collect(),
                            color: PALETTE[4],
                            dashed: false,
                        },
                    ],
                    ..Plot::default()
                };
                let volts = Plot {
                    title: format!(
                        "Valve voltages, {}{suffix}",
                        scheme_title(run.spec.scheme())
                    ),
                    x_label: "t (s)".into(),
                    y_label: "V".into(),
                    series: vec![
                        Series {
                            label: "valve 1".into(),
                            points: rows.iter().map(|r| (r.t_s, r.valve1_v)).collect(),
                            color: PALETTE[3],
                            dashed: false,
                        },
                        Series {
                            label: "valve 2".into(),
                            points: rows.iter().map(|r| (r.t_s, r.valve2_v)).collect(),
                            color: PALETTE[4],
                            dashed: false,
                        },
                    ],
                    y_range: Some((0.0, 10.5)),
                    ..Plot::default()
                };
                html.push_str(&pressures.to_svg(w, h));
                html.push_str(&volts.to_svg(w, h));
            }
        }
        html.push_str("</div>");
    }
    html
}
