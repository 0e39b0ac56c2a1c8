//! An interrupted `pneubench view` loses no run: a real SIGINT or SIGTERM to the view process,
//! at pseudo-random moments before, during and after a board run, leaves its `--out` holding
//! complete output sets only (`run-NNN/` with a `manifest.json` that lists every file with its
//! size and SHA-256, and nothing else beside them: no temporary set, no lock file); the run in
//! progress is stopped on the board and written whole, and the terminal says which.

mod common;
use common::{request, spawn_piped};

use serde_json::Value;
use sha2::{Digest, Sha256};
use std::collections::BTreeSet;
use std::io::Read;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Checks that `dir` is a complete set: its manifest lists every file beside it with its size
/// and digest. Returns the rows of its trace.
fn complete_run(dir: &Path) -> usize {
    let text = std::fs::read_to_string(dir.join("manifest.json"))
        .unwrap_or_else(|e| panic!("{}: no manifest: {e}", dir.display()));
    let manifest: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(manifest["complete"], true);
    let mut listed = BTreeSet::new();
    for file in manifest["files"].as_array().unwrap() {
        let path = file["path"].as_str().unwrap();
        let bytes = std::fs::read(dir.join(path)).unwrap();
        assert_eq!(file["bytes"].as_u64().unwrap(), bytes.len() as u64);
        assert_eq!(file["sha256"].as_str().unwrap(), hex(&bytes), "{path}");
        listed.insert(path.to_string());
    }
    listed.insert("manifest.json".into());
    let present: BTreeSet<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(present, listed, "{}", dir.display());
    let wanted: BTreeSet<String> = ["manifest.json", "metrics.json", "trace.csv"]
        .map(String::from)
        .into();
    assert_eq!(present, wanted, "{}", dir.display());
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    trace.lines().count() - 1
}

/// Deterministic pseudo-random delays (SplitMix64).
fn delays(n: usize, max_ms: u64) -> Vec<u64> {
    let mut state: u64 = 0x71e3;
    (0..n)
        .map(|_| {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            (z ^ (z >> 31)) % max_ms
        })
        .collect()
}

#[test]
fn an_interrupted_view_keeps_every_run_whole() {
    let out = common::scratch("view-interrupt").join("runs");
    let (_board, lines) = spawn_piped(
        &["board", "--listen", "127.0.0.1:0", "--pace", "realtime"],
        1,
    );
    let url = lines[0].strip_prefix("listening on ").unwrap().to_string();
    let mut kept = 0usize;
    let mut mid_run = 0usize;
    // Runs of 0.6 s: a delay of up to 0.9 s lands before the first sample, during the run, or
    // after its end.
    for (i, delay_ms) in delays(8, 900).into_iter().enumerate() {
        let (mut view, lines) = spawn_piped(
            &[
                "view",
                "--listen",
                "127.0.0.1:0",
                "--connect",
                &url,
                "--out",
                out.to_str().unwrap(),
            ],
            2,
        );
        let addr = lines[0]
            .strip_prefix("view on http://")
            .unwrap()
            .trim_end_matches('/')
            .to_string();
        let token = lines[1].strip_prefix("token: ").unwrap().to_string();
        // The last try signals with no run started at all.
        if i < 7 {
            let body = r#"{"trajectory":{"kind":"step","target_mm":10},"run":{"duration_s":0.6}}"#;
            let (code, answer) = request(&addr, "POST", "/api/start", Some(&token), body);
            assert_eq!(code, 200, "{answer}");
            std::thread::sleep(Duration::from_millis(delay_ms));
        }
        let signal = if i % 2 == 1 { "TERM" } else { "INT" };
        let sent = Command::new("sh")
            .args(["-c", &format!("kill -{signal} {}", view.0.id())])
            .status()
            .unwrap();
        assert!(sent.success());
        let start = Instant::now();
        let status = loop {
            if let Some(status) = view.0.try_wait().unwrap() {
                break status;
            }
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "the view did not end"
            );
            std::thread::sleep(Duration::from_millis(20));
        };
        let mut stderr = String::new();
        view.0
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut stderr)
            .unwrap();
        assert_eq!(status.code(), Some(130), "try {i}: {stderr}");
        assert!(stderr.contains("view interrupted: "), "try {i}: {stderr}");

        // Only complete sets in --out, and nothing beside them.
        let mut names: Vec<String> = std::fs::read_dir(&out)
            .map(|d| {
                d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        names.sort();
        let expected: Vec<String> = (1..=names.len()).map(|n| format!("run-{n:03}")).collect();
        assert_eq!(names, expected, "try {i}: {stderr}");
        let new_runs = names.len() - kept;
        kept = names.len();
        if stderr.contains("was interrupted (the board stopped); wrote") {
            // Stopped mid-run: the set holds every sample received, as the message counts.
            assert_eq!(new_runs, 1, "try {i}: {stderr}");
            let rows = complete_run(&out.join(names.last().unwrap()));
            assert!(
                stderr.contains(&format!("({rows} samples)")),
                "try {i}: {rows} rows; {stderr}"
            );
            assert!(
                rows < 601,
                "try {i}: interrupted, yet all 601 rows: {stderr}"
            );
            mid_run += 1;
        } else {
            assert!(
                stderr.contains("no run was in progress"),
                "try {i}: {stderr}"
            );
            // The run had ended by itself, complete; or had not started (the last try).
            assert_eq!(new_runs, usize::from(i < 7), "try {i}: {stderr}");
            if i < 7 {
                assert_eq!(complete_run(&out.join(names.last().unwrap())), 601);
            }
        }
    }
    eprintln!("{mid_run} of 7 signals landed during a run");
    assert!(
        mid_run >= 2,
        "too few signals landed during a run: {mid_run}"
    );
    assert!(kept >= 7, "every started run is kept: {kept}");
}
