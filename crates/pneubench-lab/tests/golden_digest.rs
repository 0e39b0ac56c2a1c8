//! Golden digests: the SHA-256 of the built-in campaigns' `results.csv` (the bytes the CLI
//! writes) and of one realistic sampled run's `trace.csv`, against the digests committed in
//! `tests/golden/`. A refactoring must leave them as they are; a change that moves numbers on
//! purpose re-blesses them in a commit of its own that says why:
//!
//! ```sh
//! PNEUBENCH_BLESS=1 cargo test --release -p pneubench-lab --test golden_digest
//! ```

use pneubench_lab::Campaign;
use pneubench_lab::campaign::ResultsKind;
use pneubench_sim::{Config, Experiment};
use sha2::{Digest, Sha256};
use std::path::PathBuf;

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(format!("{name}.sha256"))
}

fn check(name: &str, bytes: &[u8]) {
    let digest: String = Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let path = golden(name);
    if std::env::var_os("PNEUBENCH_BLESS").is_some() {
        std::fs::write(&path, format!("{digest}\n")).expect("writes the golden digest");
        eprintln!("blessed {}: {digest}", path.display());
        return;
    }
    let expected = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (bless with PNEUBENCH_BLESS=1)", path.display()));
    assert_eq!(
        digest,
        expected.trim(),
        "{name}: the bytes changed; if on purpose, re-bless with PNEUBENCH_BLESS=1 in a commit \
         of its own that says why"
    );
}

fn campaign_csv(name: &str) -> Vec<u8> {
    let campaign = Campaign::load(name).expect("built-in campaign is valid");
    let results = campaign.run(None, &|| {}).expect("runs");
    match campaign.results {
        ResultsKind::Faults => pneubench_lab::faults::to_csv(&results),
        _ => pneubench_lab::results::to_csv(&results),
    }
    .expect("formats")
}

#[test]
fn thesis_campaign_results_are_unchanged() {
    check("thesis_results_csv", &campaign_csv("thesis"));
}

#[test]
fn faults_campaign_results_are_unchanged() {
    check("faults_results_csv", &campaign_csv("faults"));
}

/// The realistic sampled run of the exact-integration issue: scheme 2, Table 4.1, fopdt 20 ms,
/// static friction 0.9 N, 2000 counts per inch, the 38.1 mm step, with sensor noise on.
#[test]
fn realistic_sampled_trace_is_unchanged() {
    let text = "[plant]\nvalve = \"fopdt\"\npressure_sensor_noise_pa = 400.0\nload_cell_noise_n = 0.05\n\
                [controller]\nscheme = \"smc2\"\n[trajectory]\ntarget_mm = 38.1\n\
                [run]\ncontrol = \"sampled\"\nseed = 7\n";
    let config = Config::from_toml_str(text, "<golden>").expect("config parses");
    let trace = Experiment::from_config(&config, "<golden>")
        .expect("config is valid")
        .run();
    let mut writer = pneubench_sim::trace::csv_writer(Vec::new());
    trace.write_to(&mut writer).expect("formats");
    let bytes = writer.into_inner().expect("flushes");
    check("realistic_sampled_trace_csv", &bytes);
}
