//! The report guides a reader: contents, legend, a summary for every case, "reference" for a
//! user's tables, per-group captions for sweeps, the late-band dagger, faults named and marked.

use pneubench_lab::Campaign;
use pneubench_lab::report::{ReportInfo, render};

const CAMPAIGN: &str = r#"
name = "mine"
[[cases]]
name = "sweep"
title = "A mass sweep"
group = "Mine"
config = { run = { duration_s = 1.0 } }
[cases.matrix]
"plant.added_mass_kg" = [0.05, 1.0]
"controller.scheme" = ["smc1", "smc2"]
[[cases]]
name = "faulty"
group = "Mine"
config = { plant = { valve = "fopdt", valve_dead_time_s = 0.03 }, trajectory = { target_mm = 100.0 } }
[[cases]]
name = "late"
config = { run = { duration_s = 0.41 } }
[[tables]]
id = "mine-1"
title = "My values"
case = "sweep"
where = { "plant.added_mass_kg" = 0.05 }
time_to_band_s = { smc1 = 0.4, smc2 = 0.4 }
"#;

/// The report of a campaign's text, run here.
fn rendered(text: &str) -> String {
    let campaign = Campaign::from_toml_str(text, "<test>").unwrap();
    let results = campaign.run(None, &|| {}).unwrap();
    let info = ReportInfo {
        command: "c".into(),
        date: "d".into(),
    };
    render(&campaign, &results, &info)
}

#[test]
fn the_report_guides_its_reader() {
    let campaign = Campaign::from_toml_str(CAMPAIGN, "<mine>").unwrap();
    let results = campaign.run(None, &|| {}).unwrap();
    let info = ReportInfo {
        command: "c".into(),
        date: "d".into(),
    };
    let html = render(&campaign, &results, &info);
    // Contents with links to every case, and the legend with the thesis's notation.
    for case in ["sweep", "faulty", "late"] {
        assert!(
            html.contains(&format!("<a href=\"#{case}\">")),
            "no link to {case}"
        );
    }
    assert!(html.contains("x = 0.25(t)"));
    // A user's table is "reference", never "thesis".
    assert!(html.contains("<th>ours</th><th>reference</th>"));
    assert!(!html.contains("<th>thesis</th>"));
    // Every case has a summary over all its runs.
    assert_eq!(html.matches("<p class=\"sum\">").count(), 3);
    assert!(html.contains("4 runs: "));
    // Each group of a sweep is captioned with its own values.
    assert!(html.contains("<b>added_mass_kg = 0.05</b>"));
    assert!(
        html.contains("<b>added_mass_kg = 1.0</b>") || html.contains("<b>added_mass_kg = 1</b>")
    );
    assert!(
        html.contains("plant mass 1.268 kg"),
        "the 1 kg group's caption"
    );
    // The fault is named in the runs table and the summary, and marked on the figure.
    let faulty = &results
        .iter()
        .find(|r| r.spec.case_name == "faulty")
        .unwrap()
        .outcome
        .metrics;
    assert_eq!(faulty.fault, "stroke_limit");
    assert!(html.contains("faults: 1 stroke_limit"));
    assert!(html.contains("fault stroke_limit at "));
    // A band entered in the last 5 % of the run is flagged.
    let late = &results
        .iter()
        .find(|r| r.spec.case_name == "late")
        .unwrap()
        .outcome
        .metrics;
    let t = late.time_to_band_s.expect("enters the band");
    assert!(t >= 0.95 * 0.41, "the case should enter the band late: {t}");
    assert!(html.contains("entered it only in the last 5 % of the run"));
}

/// Each case's settings line names its chamber model: the regulated chambers, or the orifice
/// chambers with their areas, band, supply and dead volume (and a trapped idle chamber).
#[test]
fn the_settings_line_names_the_chamber_model() {
    let text = r#"
name = "chambers"
[[cases]]
name = "regulated"
config = { run = { duration_s = 0.2 } }
[[cases]]
name = "orifice"
config = { plant = { rig = "thesis_chapter_5", chamber_model = "orifice", orifice_fill_area_m2 = 3e-7, idle_chamber = "trapped" }, run = { duration_s = 0.2 } }
"#;
    let html = rendered(text);
    let settings: Vec<&str> = html
        .split("<p class=\"cfg\">")
        .skip(1)
        .map(|s| s.split("</p>").next().unwrap())
        .collect();
    assert_eq!(settings.len(), 2, "{settings:?}");
    assert!(
        settings[0].contains("regulated chambers"),
        "{}",
        settings[0]
    );
    assert!(
        settings[1].contains("orifice chambers")
            && settings[1].contains("fill area 3.000e-7")
            && settings[1].contains("band 20000 Pa")
            && settings[1].contains("idle chamber trapped"),
        "{}",
        settings[1]
    );
}
