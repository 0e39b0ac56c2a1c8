//! Composable, visible configuration from the command line: the effective config (every gain
//! and the law's model) reproduces the run byte for byte, configs layer key by key, named rigs
//! work from `simulate`, and `campaign NAME --dump` writes a built-in campaign to start from.

mod common;
use common::{pneubench, scratch};

use std::path::Path;

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

fn simulate(configs: &[&str], out: &Path) -> String {
    let mut args = vec!["simulate"];
    args.extend_from_slice(configs);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let output = pneubench(&args);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    std::fs::read_to_string(out.join("trace.csv")).unwrap()
}

#[test]
fn the_effective_config_holds_every_gain_and_repeats_the_trace() {
    let dir = scratch("effective");
    let config = write(
        &dir,
        "sine.toml",
        "[plant]\nrig = \"thesis_chapter_5\"\n[controller]\nscheme = \"smc3\"\n\
         gains = \"table_5_13\"\n[trajectory]\nkind = \"sine\"\n[run]\nduration_s = 0.5\n",
    );
    let first = dir.join("first");
    let trace = simulate(&[&config], &first);
    let effective = std::fs::read_to_string(first.join("config.toml")).unwrap();
    for key in [
        "lambda = 12.0",
        "k = 95.0",
        "boundary = 0.01",
        "exponent = 0.1",
        "zeta = 75.0",
        "model_mass_kg = 0.268",
        "model_viscous_friction_ns_per_m = 22.8",
        "model_coulomb_friction_n = 0.8",
        "pressure_sensor_noise_pa = 300.0",
    ] {
        assert!(effective.contains(key), "{key} missing from\n{effective}");
    }
    let second = dir.join("second");
    let again = simulate(&[first.join("config.toml").to_str().unwrap()], &second);
    assert_eq!(trace, again, "byte for byte");
    assert_eq!(
        effective,
        std::fs::read_to_string(second.join("config.toml")).unwrap()
    );
}

#[test]
fn later_files_override_earlier_ones() {
    let dir = scratch("layers");
    let rig = write(
        &dir,
        "rig.toml",
        "[plant]\nrig = \"thesis_chapter_5\"\nadded_mass_kg = 0.5\n",
    );
    let gains = write(
        &dir,
        "gains.toml",
        "[controller]\nscheme = \"smc1\"\nk = 30\n",
    );
    let run = write(
        &dir,
        "run.toml",
        "[plant]\nadded_mass_kg = 0.2\n[run]\nduration_s = 0.3\n",
    );
    let layered = simulate(&[&rig, &gains, &run], &dir.join("layered"));
    let single = write(
        &dir,
        "single.toml",
        "[plant]\nrig = \"thesis_chapter_5\"\nadded_mass_kg = 0.2\n\
         [controller]\nscheme = \"smc1\"\nk = 30\n[run]\nduration_s = 0.3\n",
    );
    assert_eq!(layered, simulate(&[&single], &dir.join("single")));
    // An error names the file it is in.
    let bad = write(&dir, "bad.toml", "[plant]\nrig = \"nope\"\n");
    let output = pneubench(&[
        "simulate",
        &rig,
        &bad,
        "--out",
        dir.join("x").to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("bad.toml") && stderr.contains("thesis_chapter_5"),
        "{stderr}"
    );
}

#[test]
fn campaign_dump_writes_a_builtin_campaign_to_start_from() {
    let dir = scratch("dump");
    let file = dir.join("mine.toml");
    let output = pneubench(&["campaign", "thesis", "--dump", file.to_str().unwrap()]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(&file).unwrap();
    assert_eq!(text, pneubench_lab::campaign::builtin("thesis").unwrap());
    let dumped = pneubench_lab::Campaign::load(file.to_str().unwrap()).unwrap();
    assert_eq!(
        dumped.runs.len(),
        pneubench_lab::Campaign::load("thesis").unwrap().runs.len()
    );
    // Never overwritten; unknown names are named.
    let output = pneubench(&["campaign", "thesis", "--dump", file.to_str().unwrap()]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("not overwritten"));
    let output = pneubench(&["campaign", "nope", "--dump", file.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&output.stderr).contains("built-in: thesis, faults"));
}

#[test]
fn tune_budgets_are_bounded() {
    let dir = scratch("tune-budget");
    let rig = write(&dir, "rig.toml", "[run]\nduration_s = 0.2\n");
    let out = dir.join("gains.toml");
    for (args, expected) in [
        (vec!["--particles", "1000000000"], "expected 2 to 10000"),
        (
            vec!["--iterations", "18446744073709551615"],
            "at most 100000",
        ),
        (
            vec!["--particles", "10000", "--iterations", "100000"],
            "more than the limit",
        ),
    ] {
        let mut all = vec![
            "tune",
            &rig,
            "--scheme",
            "smc1",
            "--out",
            out.to_str().unwrap(),
        ];
        all.extend(args);
        let output = pneubench(&all);
        assert!(!output.status.success());
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(expected), "{stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}
