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
