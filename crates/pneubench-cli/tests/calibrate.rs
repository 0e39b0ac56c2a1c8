//! `pneubench calibrate` end to end: the output set (calibration.json, calibration.csv, a fitted
//! NAME.toml that `simulate` takes, report.html, manifest.json) and clear errors for a bad
//! candidates file, an unknown `--only` name and a bad weight.

mod common;
use common::{pneubench, scratch};

#[test]
fn calibrate_writes_its_set_and_the_fitted_config_simulates() {
    let dir = scratch("calibrate-set");
    let out = dir.join("cal");
    let output = pneubench(&[
        "calibrate",
        "--only",
        "fopdt_20ms",
        "--budget",
        "1",
        "--threads",
        "2",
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
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let candidate = &json["candidates"][0];
    assert_eq!(candidate["name"], "fopdt_20ms");
    assert_eq!(candidate["rank"], 1);
    assert!(candidate["criterion"].as_f64().unwrap().is_finite());
    assert_eq!(json["sine_window_start_s"], 2.0);
    let sine = candidate["held_out"]["sine"].as_array().unwrap();
    assert_eq!(sine.len(), 3);
    // The whole run includes the convergence from 29.21 mm: its RMS is the larger.
    for s in sine {
        assert!(s["whole_mm"].as_f64().unwrap() > s["window_mm"].as_f64().unwrap());
    }
    for file in [
        "calibration.json",
        "report.html",
        "manifest.json",
        "fopdt_20ms.toml",
    ] {
        assert!(out.join(file).exists(), "{file}");
    }
    let csv = std::fs::read_to_string(out.join("calibration.csv")).unwrap();
    // 36 fitted and 18 held-out cases, and the header.
    assert_eq!(csv.lines().count(), 1 + 36 + 18, "{csv}");
    assert!(csv.lines().any(|l| l.contains(",held_out,5.9,smc1,")));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("What the twin can and cannot predict"));
    let simulated = pneubench(&[
        "simulate",
        out.join("fopdt_20ms.toml").to_str().unwrap(),
        "--out",
        dir.join("sim").to_str().unwrap(),
        "--trace",
        "none",
    ]);
    assert!(
        simulated.status.success(),
        "{}",
        String::from_utf8_lossy(&simulated.stderr)
    );
}

#[test]
fn bad_input_is_refused_naming_what_and_where() {
    let dir = scratch("calibrate-bad");
    let file = dir.join("mine.toml");
    std::fs::write(
        &file,
        "[[candidates]]\nname = \"a\"\ndescription = \"x\"\n[[candidates]]\nname = \"b\"\n\
         description = \"y\"\n[[candidates.free]]\nkey = \"plant.back_cap_zone_m\"\nlower = 0.05\n\
         upper = 0.01\nscale = \"linear\"\nstart = 0.02\n",
    )
    .unwrap();
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let run = |args: &[&str]| {
        let output = pneubench(args);
        assert!(!output.status.success(), "{args:?} succeeded");
        assert!(!std::path::Path::new(out).exists(), "{args:?} wrote {out}");
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    let message = run(&[
        "calibrate",
        "--candidates",
        file.to_str().unwrap(),
        "--out",
        out,
    ]);
    for word in [
        "mine.toml",
        "candidate 2 (`b`)",
        "plant.back_cap_zone_m",
        "lower",
    ] {
        assert!(message.contains(word), "`{word}` not in: {message}");
    }
    let message = run(&["calibrate", "--only", "nope", "--out", out]);
    assert!(
        message.contains("nope") && message.contains("fopdt_20ms"),
        "{message}"
    );
    let message = run(&["calibrate", "--weights", "pattern=x", "--out", out]);
    assert!(message.contains("pattern=x"), "{message}");
    let message = run(&["calibrate", "--weights", "colour=1", "--out", out]);
    assert!(message.contains("colour"), "{message}");
    let message = run(&["calibrate", "--budget", "0", "--out", out]);
    assert!(message.contains("--budget"), "{message}");
}
