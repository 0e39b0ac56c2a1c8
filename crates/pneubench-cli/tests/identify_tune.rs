//! `pneubench identify` and `pneubench tune` end to end.

mod common;
use common::{pneubench, scratch};

#[test]
fn identify_run_then_fit() {
    let dir = scratch("identify");
    let config = dir.join("rig.toml");
    std::fs::write(
        &config,
        "[plant]\nvalve_dead_time_s = 0.03\npressure_sensor_noise_pa = 300\n",
    )
    .unwrap();
    let logs = dir.join("logs");
    let output = pneubench(&[
        "identify",
        "run",
        config.to_str().unwrap(),
        "--out",
        logs.to_str().unwrap(),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let output = pneubench(&[
        "identify",
        "fit",
        logs.to_str().unwrap(),
        "--format",
        "json",
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let e: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let value = |k: &str| e[k]["value"].as_f64().unwrap();
    assert!((value("valve_dead_time_s") - 0.03).abs() <= 0.001);
    assert!((value("viscous_friction_ns_per_m") / 22.8 - 1.0).abs() < 0.05);
    // The text form is a [plant] section a config accepts.
    let output = pneubench(&["identify", "fit", logs.to_str().unwrap()]);
    let text = String::from_utf8(output.stdout).unwrap();
    pneubench_sim::Config::from_toml_str(&text, "fit").expect("pasteable into a config");
    let output = pneubench(&["identify", "fit", dir.join("nothing").to_str().unwrap()]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("experiments.toml"));
}

#[test]
fn tune_writes_gains() {
    let dir = scratch("tune");
    let config = dir.join("rig.toml");
    std::fs::write(&config, "[run]\nduration_s = 1.2\n").unwrap();
    let cases = dir.join("cases.toml");
    std::fs::write(&cases, "name = \"c\"\n[[cases]]\nname = \"step\"\nconfig = { trajectory = { target_mm = 20.0 } }\n").unwrap();
    let gains = dir.join("gains.toml");
    let output = pneubench(&[
        "tune",
        config.to_str().unwrap(),
        "--scheme",
        "smc2",
        "--cases",
        cases.to_str().unwrap(),
        "--out",
        gains.to_str().unwrap(),
        "--particles",
        "4",
        "--iterations",
        "2",
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert!(
        stdout.contains("Table 4.1") && stdout.contains("worst case"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&gains).unwrap();
    let parsed = pneubench_sim::Config::from_toml_str(&text, "gains").unwrap();
    assert_eq!(
        pneubench_sim::config::name_of(&parsed.controller.scheme),
        "smc2"
    );
    assert!(parsed.controller.lambda.is_some() && parsed.controller.exponent.is_some());
}

/// Search bounds from the case set's `[bounds]` and `--bound`, a warning on standard error and
/// in the JSON when a gain ends on one, and a held-out set the search never ran, reported apart.
#[test]
fn tune_bounds_warnings_and_held_out() {
    let dir = scratch("tune_bounds");
    let config = dir.join("rig.toml");
    std::fs::write(&config, "[run]\nduration_s = 1.0\n").unwrap();
    let cases = dir.join("cases.toml");
    std::fs::write(
        &cases,
        "name = \"c\"\n[bounds]\nlambda = [10.0, 10.001]\n[[cases]]\nname = \"step\"\nconfig = { trajectory = { target_mm = 20.0 } }\n",
    )
    .unwrap();
    let held_out = dir.join("held_out.toml");
    std::fs::write(
        &held_out,
        "name = \"h\"\n[[cases]]\nname = \"other\"\n[cases.matrix]\n\"trajectory.target_mm\" = [30.0, 40.0]\n",
    )
    .unwrap();
    let gains = dir.join("gains.toml");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "tune",
            config.to_str().unwrap(),
            "--scheme",
            "smc1",
            "--cases",
            cases.to_str().unwrap(),
            "--held-out",
            held_out.to_str().unwrap(),
            "--out",
            gains.to_str().unwrap(),
            "--particles",
            "2",
            "--iterations",
            "1",
            "--format",
            "json",
        ];
        args.extend_from_slice(extra);
        pneubench(&args)
    };
    let output = run(&["--bound", "k=30:30.01"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    for gain in ["lambda", "k"] {
        assert!(
            stderr.contains(&format!("warning: {gain} = ")) && stderr.contains("search bound"),
            "{stderr}"
        );
    }
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let on: Vec<&str> = json["on_bounds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["gain"].as_str().unwrap())
        .collect();
    assert!(on.contains(&"lambda") && on.contains(&"k"), "{on:?}");
    let origins: Vec<&str> = json["bounds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["origin"].as_str().unwrap())
        .collect();
    assert_eq!(origins, ["[bounds]", "--bound", "default"]);
    let held: Vec<&str> = json["held_out_cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["case"].as_str().unwrap())
        .collect();
    assert_eq!(held, ["other__30", "other__40"]);
    assert_eq!(json["tuned_cases"].as_array().unwrap().len(), 1);
    assert!(json["held_out_cost"].as_f64().unwrap() > 0.0);
    let text = std::fs::read_to_string(&gains).unwrap();
    assert!(
        text.contains("# WARNING: k = ") && text.contains("# Held-out cases (2"),
        "{text}"
    );
    // Bad bounds name the gain and are refused before anything runs.
    for (bound, expected) in [
        ("zeta=1:2", "`zeta`: not a gain this scheme tunes"),
        ("k=5:2", "`k` = [5, 2]"),
        ("k=5", "expected GAIN=LOW:HIGH"),
        // A move key, which smc1 has no profile for.
        (
            "move_landing_m=0.001:0.004",
            "`move_landing_m`: not a gain this scheme tunes",
        ),
    ] {
        let output = run(&["--bound", bound]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{bound} accepted");
        assert!(stderr.contains(expected), "{bound}: {stderr}");
    }
}

/// `tune --scheme dsmc`: the discrete-time law is tuned, compared with its default gains (not
/// Table 4.1, which is the thesis schemes'), and its file carries every gain it tuned, so that
/// `simulate` of it runs those gains.
#[test]
fn tune_dsmc_writes_every_tuned_gain() {
    let dir = scratch("tune-dsmc");
    let config = dir.join("dsmc.toml");
    std::fs::write(
        &config,
        "[controller]\nscheme = \"dsmc\"\n[run]\ncontrol = \"sampled\"\n",
    )
    .unwrap();
    let gains = dir.join("GAINS.toml");
    let output = pneubench(&[
        "tune",
        config.to_str().unwrap(),
        "--scheme",
        "dsmc",
        "--particles",
        "2",
        "--iterations",
        "1",
        "--out",
        gains.to_str().unwrap(),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(&gains).unwrap();
    assert!(text.contains("(default gains: "), "{text}");
    assert!(!text.contains("Table 4.1"), "{text}");
    for key in [
        "scheme = \"dsmc\"",
        "lambda = ",
        "k = ",
        "boundary = ",
        "exponent = ",
        "zeta = ",
    ] {
        assert!(text.contains(key), "{key} missing: {text}");
    }
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("default gains"), "{stdout}");
}
