//! The `pneubench` command end to end: files written, formats, errors, exit codes.

mod common;
use common::{pneubench, scratch};

use std::path::Path;

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

#[test]
fn simulate_writes_trace_and_metrics_and_prints_json() {
    let dir = scratch("simulate");
    let config = write(
        &dir,
        "step.toml",
        "[controller]\nscheme = \"smc3\"\n[run]\nduration_s = 1.0\n",
    );
    let out = dir.join("out");
    let output = pneubench(&[
        "simulate",
        &config,
        "--out",
        out.to_str().unwrap(),
        "--format",
        "json",
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8(output.stdout).unwrap();
    let printed: serde_json::Value =
        serde_json::from_str(stdout.trim()).expect("stdout is one JSON object");
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(printed, written);
    for key in [
        "time_to_band_s",
        "band_mm",
        "overshoot_mm",
        "ss_position_mm",
        "sse_mm",
        "rms_error_mm",
        "max_abs_error_mm",
        "rise_time_10_90_s",
        "settling_time_2pct_s",
        "max_pressure_pa",
        "rms_window_s",
    ] {
        assert!(printed.get(key).is_some(), "metrics.json lacks {key}");
    }
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let header = trace.lines().next().unwrap();
    for column in [
        "t_s", "x_ref_m", "x_m", "v_mps", "error_m", "s", "u_n", "p1_pa", "p2_pa", "valve1_v",
        "valve2_v",
    ] {
        assert!(
            header.split(',').any(|c| c == column),
            "trace.csv lacks {column}"
        );
    }
    assert_eq!(trace.lines().count(), 1 + 1001);
    // The effective config written beside the results reproduces them exactly.
    let again = dir.join("again");
    let output = pneubench(&[
        "simulate",
        out.join("config.toml").to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(output.status.success());
    assert_eq!(
        trace,
        std::fs::read_to_string(again.join("trace.csv")).unwrap()
    );
}

#[test]
fn bad_input_gives_a_clear_error_and_a_failure_exit() {
    let dir = scratch("bad");
    let cases = [
        ("[plant]\nstroke_m = -3\n", "[plant] stroke_m = -3"),
        ("[plant]\nvalve = \"fast\"\n", "unknown variant `fast`"),
        ("[trajectory]\ntarget_mm = 120\n", "target_mm"),
        ("not toml at all = = =", "TOML parse error"),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let config = write(&dir, &format!("bad{i}.toml"), text);
        let output = pneubench(&[
            "simulate",
            &config,
            "--out",
            dir.join("o").to_str().unwrap(),
        ]);
        assert!(!output.status.success());
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            stderr.contains(&config) && stderr.contains(expected),
            "{stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    let output = pneubench(&["simulate", "/no/such/file.toml"]);
    assert!(!output.status.success());
    assert!(
        String::from_utf8_lossy(&output.stderr).contains("cannot read config /no/such/file.toml")
    );
    let output = pneubench(&["simulate"]);
    assert_eq!(output.status.code(), Some(2), "clap usage error");
    let output = pneubench(&[
        "campaign",
        "nonesuch",
        "--out",
        dir.join("c").to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("built-in: thesis"));
}

const CAMPAIGN: &str = r#"
name = "e2e"
title = "End-to-end campaign"
[[cases]]
name = "steps"
title = "Two steps"
group = "Group A"
figures = "full"
config = { run = { duration_s = 0.8 } }
[cases.matrix]
"trajectory.target_mm" = [6.35, 38.1]
"controller.scheme" = ["smc1", "smc2", "smc3"]
[[cases]]
name = "sine"
config = { trajectory = { kind = "sine" }, run = { duration_s = 2.0 } }
[[tables]]
id = "T1"
title = "Table T1"
case = "steps"
where = { "trajectory.target_mm" = 38.1 }
time_to_band_s = { smc1 = 0.5, smc2 = 0.4, smc3 = 0.5 }
ss_inch = { smc1 = 1.5 }
"#;

#[test]
fn campaign_writes_results_report_and_traces() {
    let dir = scratch("campaign");
    let file = write(&dir, "e2e.toml", CAMPAIGN);
    let out = dir.join("out");
    let output = pneubench(&["campaign", &file, "--out", out.to_str().unwrap()]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert!(
        stdout.contains("T1") && stdout.contains("7 runs"),
        "{stdout}"
    );
    assert!(
        !stdout.contains('\r'),
        "no progress bar when stdout is not a terminal"
    );

    let mut reader = csv::Reader::from_path(out.join("results.csv")).unwrap();
    let headers = reader.headers().unwrap().clone();
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 7);
    let col = |name: &str| headers.iter().position(|h| h == name).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["runs"].as_array().unwrap().len(), 7);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();

    for row in &rows {
        let run = &row[col("run")];
        let trace = out.join("runs").join(format!("{run}.csv"));
        assert!(trace.exists(), "no trace for {run}");
        // results.csv carries the run's own metrics, as its trace gives them.
        let metrics = pneubench_sim::metrics::compute(
            &pneubench_sim::Trace::read_csv(&trace).unwrap().rows,
            &if run.starts_with("sine") {
                pneubench_sim::OwnedTrajectory::Sine {
                    amplitude_m: 0.0254,
                    frequency_hz: 0.05,
                    offset_m: 0.02921,
                }
            } else {
                pneubench_sim::OwnedTrajectory::Step {
                    initial_m: 0.0,
                    target_m: row[col("target_mm")].parse::<f64>().unwrap() / 1000.0,
                    start_s: 0.0,
                }
            },
            0.0,
            &pneubench_sim::experiment::MetricSettings {
                band_m: 1e-4,
                rms_window_start_s: if run.starts_with("sine") { 1.0 } else { 0.4 },
                settle_window_s: 0.2,
            },
        );
        let listed: f64 = row[col("rms_error_mm")].parse().unwrap();
        assert!(
            (listed - metrics.rms_error_mm).abs() < 1e-9,
            "{run}: {listed} vs {}",
            metrics.rms_error_mm
        );
        if let Some(t) = metrics.time_to_band_s {
            let listed: f64 = row[col("time_to_band_s")].parse().unwrap();
            assert!((listed - t).abs() < 1e-9);
            // The report shows that same number in its table of all runs.
            assert!(
                html.contains(&format!("{t:.3}")),
                "{run}: {t:.3} not in the report"
            );
        }
    }
    // The thesis-style table puts ours beside the reference and the difference.
    let smc2 = rows
        .iter()
        .find(|r| &r[col("run")] == "steps__38.1_smc2")
        .unwrap();
    let ours: f64 = smc2[col("time_to_band_s")].parse().unwrap();
    assert!(html.contains("Table T1"));
    assert!(
        html.contains(&format!("{:+.3}", ours - 0.4)),
        "difference not shown"
    );

    // Self-contained: nothing loaded from outside, no scripts.
    for forbidden in [
        "http:", "https:", "src=", "<link", "<script", "@import", "url(http",
    ] {
        assert!(!html.contains(forbidden), "report contains {forbidden}");
    }
    assert!(html.contains("<svg") && html.contains("pneubench campaign"));
}

/// Continuous mode on a configuration its Rosenbrock integrator does not take (here the
/// vent-dead-time valve) says so on stderr: the fixed step it falls back to is first order and
/// not error-controlled. A configuration on the Rosenbrock path, and sampled mode, do not.
#[test]
fn simulate_warns_when_continuous_mode_falls_back_to_the_fixed_step() {
    let dir = scratch("fixed_step_warning");
    let run = |name: &str, text: &str| {
        let config = write(&dir, name, text);
        let out = dir.join(name.replace(".toml", ""));
        let output = pneubench(&["simulate", &config, "--out", out.to_str().unwrap()]);
        assert!(output.status.success(), "{name}");
        String::from_utf8(output.stderr).unwrap()
    };
    let short = run(
        "short_dead_time.toml",
        "[plant]\nrig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.000005\n[run]\ncontrol = \"continuous\"\nduration_s = 0.2\n",
    );
    for part in [
        "warning: ",
        "short_dead_time.toml",
        "a fopdt dead time below a hundredth of the control period",
        "20 sub-steps a control period",
        "not error-controlled",
    ] {
        assert!(short.contains(part), "{short:?} lacks {part:?}");
    }
    let quiet = [
        (
            "fopdt.toml",
            "[plant]\nrig = \"thesis_chapter_5\"\n[run]\ncontrol = \"continuous\"\nduration_s = 0.2\n",
        ),
        (
            "orifice.toml",
            "[plant]\nrig = \"thesis_chapter_5\"\nchamber_model = \"orifice\"\n[run]\ncontrol = \"continuous\"\nduration_s = 0.2\n",
        ),
        (
            "trapped.toml",
            "[plant]\nrig = \"thesis_chapter_5\"\nidle_chamber = \"trapped\"\n[run]\ncontrol = \"continuous\"\nduration_s = 0.2\n",
        ),
        (
            "vent.toml",
            "[plant]\nrig = \"thesis_chapter_5_vent_dead_time\"\n[run]\ncontrol = \"continuous\"\nduration_s = 0.2\n",
        ),
        (
            "sampled.toml",
            "[plant]\nrig = \"thesis_chapter_5_vent_dead_time\"\n[run]\nduration_s = 0.2\n",
        ),
    ];
    for (name, text) in quiet {
        let stderr = run(name, text);
        assert!(!stderr.contains("warning"), "{name}: {stderr:?}");
    }
}
