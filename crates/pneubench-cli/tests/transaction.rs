//! Output sets as transactions, end to end on the built binary: an interrupted campaign (SIGINT,
//! and SIGTERM on every fourth try) never leaves a directory that reads as complete, two writers to one `--out` never both succeed,
//! `--out` is checked before any run, and `--trace none` writes no trace.

mod common;
use common::{pneubench, scratch};

use sha2::{Digest, Sha256};
use std::collections::BTreeSet;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// 24 runs of 0.8 s: long enough that a signal can land before, during and after the runs.
const CAMPAIGN: &str = "name = \"interrupt\"\n[[cases]]\nname = \"steps\"\n\
    config = { run = { duration_s = 0.8 } }\n[cases.matrix]\n\
    \"trajectory.target_mm\" = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0]\n\
    \"controller.scheme\" = [\"smc1\", \"smc2\", \"smc3\"]\n";
const RUNS: usize = 24;

/// A small different campaign, to tell an old complete output from a new one.
const OLD: &str =
    "name = \"old\"\n[[cases]]\nname = \"old\"\nconfig = { run = { duration_s = 0.2 } }\n";

fn hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn files_under(root: &Path) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut pending = vec![root.to_path_buf()];
    while let Some(dir) = pending.pop() {
        for item in std::fs::read_dir(&dir).unwrap() {
            let path = item.unwrap().path();
            if path.is_dir() {
                pending.push(path);
            } else {
                let relative = path.strip_prefix(root).unwrap();
                out.insert(relative.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    out
}

/// Whether `dir` reads as complete (has a manifest); if so, checks that it is: every file
/// listed is there with its size and digest, and nothing else is. Returns the manifest.
fn complete(dir: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("manifest.json")).ok()?;
    let manifest: serde_json::Value = serde_json::from_str(&text).expect("manifest parses");
    assert_eq!(manifest["complete"], true);
    assert_eq!(manifest["exit_status"], 0);
    let mut listed = BTreeSet::new();
    for file in manifest["files"].as_array().unwrap() {
        let path = file["path"].as_str().unwrap();
        let bytes = std::fs::read(dir.join(path))
            .unwrap_or_else(|e| panic!("{}: listed {path} is missing: {e}", dir.display()));
        assert_eq!(
            file["bytes"].as_u64().unwrap(),
            bytes.len() as u64,
            "{path}"
        );
        assert_eq!(file["sha256"].as_str().unwrap(), hex(&bytes), "{path}");
        listed.insert(path.to_string());
    }
    listed.insert("manifest.json".to_string());
    assert_eq!(
        files_under(dir),
        listed,
        "{}: files beside the manifest's",
        dir.display()
    );
    Some(manifest)
}

/// Path and digest of every file but the report (which names its --out and date).
fn digests(manifest: &serde_json::Value) -> Vec<(String, String)> {
    manifest["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            (
                f["path"].as_str().unwrap().to_string(),
                f["sha256"].as_str().unwrap().to_string(),
            )
        })
        .filter(|(p, _)| p != "report.html")
        .collect()
}

/// Deterministic pseudo-random delays (SplitMix64).
fn delays(n: usize, max_ms: u64) -> Vec<u64> {
    let mut state: u64 = 0x5eed;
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

fn campaign_command(file: &str, out: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_pneubench"));
    command
        .args(["campaign", file, "--threads", "2", "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    command
}

#[test]
fn an_interrupted_campaign_never_reads_as_complete() {
    let dir = scratch("interrupt");
    let file = dir.join("c.toml");
    std::fs::write(&file, CAMPAIGN).unwrap();
    let old_file = dir.join("old.toml");
    std::fs::write(&old_file, OLD).unwrap();
    let (file, old_file) = (file.to_str().unwrap(), old_file.to_str().unwrap());

    // How long an uninterrupted run takes here, so the signals spread over all of it.
    let t0 = Instant::now();
    let full = dir.join("full");
    let status = campaign_command(file, &full).status().unwrap();
    assert!(status.success());
    let full_manifest = complete(&full).expect("an uninterrupted run is complete");
    assert_eq!(full_manifest["files"].as_array().unwrap().len(), 3 + RUNS);
    let span_ms = (t0.elapsed().as_millis() as u64 * 12 / 10).max(50);

    let mut outcomes = [0usize; 3]; // nothing written / old kept / new complete
    for (i, delay) in delays(20, span_ms).into_iter().enumerate() {
        let parent = dir.join(format!("try{i}"));
        std::fs::create_dir_all(&parent).unwrap();
        let out = parent.join("out");
        let with_old = i % 2 == 1;
        let old_manifest = with_old.then(|| {
            assert!(campaign_command(old_file, &out).status().unwrap().success());
            complete(&out).expect("the old output is complete")
        });
        let child = campaign_command(file, &out).spawn().unwrap();
        std::thread::sleep(Duration::from_millis(delay));
        // The shell's own `kill`: no procps needed. Every fourth try is a SIGTERM.
        let signal = if i % 4 == 3 { "TERM" } else { "INT" };
        let _ = Command::new("sh")
            .args(["-c", &format!("kill -{signal} {}", child.id())])
            .status();
        let output = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        match output.status.code() {
            Some(0) | Some(130) | None => {}
            other => panic!("try {i}: exit {other:?}: {stderr}"),
        }
        if output.status.code() == Some(130) {
            assert!(stderr.contains("interrupted"), "try {i}: {stderr}");
        }
        match complete(&out) {
            Some(manifest) if manifest["command"].to_string().contains("c.toml") => {
                // The new set, whole: the same results and traces as the uninterrupted run
                // (report.html differs only by its --out and date).
                assert_eq!(digests(&manifest), digests(&full_manifest), "try {i}");
                outcomes[2] += 1;
            }
            Some(manifest) => {
                assert_eq!(
                    Some(&manifest),
                    old_manifest.as_ref(),
                    "try {i}: a mixed set"
                );
                // Said what was kept, unless the signal came before the handler (then the
                // default action ended the process) or before the new set was started.
                assert!(
                    output.status.code().is_none()
                        || stderr.contains("previous complete output")
                        || stderr.contains("before any output was started"),
                    "try {i}: {stderr}"
                );
                outcomes[1] += 1;
            }
            None => {
                assert!(!with_old, "try {i}: the old complete output was lost");
                assert!(
                    !out.exists(),
                    "try {i}: {} exists without a manifest",
                    out.display()
                );
                outcomes[0] += 1;
            }
        }
        // No temporary set, old set or lock file is left beside it.
        let beside: Vec<String> = std::fs::read_dir(&parent)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n != "out")
            .collect();
        assert!(beside.is_empty(), "try {i}: left {beside:?}");
    }
    eprintln!("interrupted 20 times: nothing/old/new = {outcomes:?}");
    assert!(
        outcomes[0] + outcomes[1] > 0,
        "no signal landed before the end: the test did not test interruption"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn two_writers_to_one_out_never_both_succeed() {
    let dir = scratch("concurrent");
    // 300 runs of 2 s, long enough (tenths of a second) that the second writer starts while
    // the first still writes.
    let file = dir.join("c.toml");
    std::fs::write(
        &file,
        "name = \"long\"\n[[cases]]\nname = \"steps\"\n[cases.matrix]\n\
         \"plant.added_mass_kg\" = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]\n\
         \"trajectory.target_mm\" = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0]\n\
         \"controller.scheme\" = [\"smc1\", \"smc2\", \"smc3\"]\n",
    )
    .unwrap();
    let file = file.to_str().unwrap();
    // The second writer starts once the first holds the lock (its pid in the lock file),
    // not merely after it was spawned: on a loaded machine the first may not have reached its
    // lock yet, or may already be done. A first writer that finished before the lock was seen
    // makes the try inconclusive, and so does a second writer that started after the first
    // had finished; it is repeated.
    let mut conclusive = 0;
    for i in 0..20 {
        if conclusive == 3 {
            break;
        }
        let out = dir.join(format!("out{i}"));
        let lock = dir.join(format!(".out{i}.lock"));
        let spawn = || {
            campaign_command(file, &out)
                .args(["--trace", "none"])
                .spawn()
                .unwrap()
        };
        let mut a = spawn();
        let holder = format!("pid {} ", a.id());
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut held = false;
        while Instant::now() < deadline && a.try_wait().unwrap().is_none() {
            if std::fs::read_to_string(&lock).is_ok_and(|t| t.starts_with(&holder)) {
                held = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let b = spawn().wait_with_output().unwrap();
        let a = a.wait_with_output().unwrap();
        assert!(a.status.success(), "the first writer failed");
        assert!(
            complete(&out).is_some(),
            "the first writer's output is complete"
        );
        if !held || b.status.success() {
            // The first was done before the second took its lock (or before the lock was
            // seen): nothing to conclude. With a broken lock every try ends here, and the
            // count below fails.
            continue;
        }
        let stderr = String::from_utf8_lossy(&b.stderr);
        assert!(
            stderr.contains("another pneubench is writing it"),
            "unclear error: {stderr}"
        );
        conclusive += 1;
    }
    assert_eq!(
        conclusive, 3,
        "the first writer never held its lock long enough"
    );

    // Deterministic: the lock held here, a writer is refused and writes nothing.
    let out = dir.join("held");
    let lock = std::fs::File::create(dir.join(".held.lock")).unwrap();
    lock.try_lock().unwrap();
    let refused = campaign_command(file, &out)
        .args(["--trace", "none"])
        .output()
        .unwrap();
    assert!(!refused.status.success());
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains("another pneubench is writing it"),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    assert!(!out.exists(), "a refused writer created its --out");
    drop(lock);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn out_is_checked_before_anything_runs() {
    let dir = scratch("out-check");
    let config = dir.join("s.toml");
    std::fs::write(&config, "[run]\nduration_s = 0.3\n").unwrap();
    let config = config.to_str().unwrap();
    // A directory of someone else's files is never replaced.
    let theirs = dir.join("theirs");
    std::fs::create_dir_all(&theirs).unwrap();
    std::fs::write(theirs.join("notes.txt"), "mine").unwrap();
    let output = pneubench(&["simulate", config, "--out", theirs.to_str().unwrap()]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("not a complete pneubench output"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(theirs.join("notes.txt")).unwrap(),
        "mine"
    );
    assert!(
        !dir.join(".theirs.lock").exists(),
        "a refused --out leaves no lock file"
    );
    // A file where a directory should be.
    let output = pneubench(&[
        "simulate",
        config,
        "--out",
        theirs.join("notes.txt").to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("is not a directory"));

    // `host run` checks --out before the run: the board streamed nothing.
    let mut board = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(["board", "--pace", "lockstep", "--listen", "127.0.0.1:0"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(board.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    let url = first.trim().trim_start_matches("listening on ").to_string();
    let output = pneubench(&[
        "host",
        "--connect",
        &url,
        "run",
        config,
        "--out",
        theirs.to_str().unwrap(),
    ]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("not a complete pneubench output"));
    let status = pneubench(&["host", "--connect", &url, "status"]);
    let _ = board.kill();
    let _ = board.wait();
    let status = String::from_utf8_lossy(&status.stdout).into_owned();
    assert!(status.contains(" 0 samples streamed"), "{status}");

    // A complete earlier output is replaced whole; --trace none writes no trace.
    let out = dir.join("out");
    assert!(
        pneubench(&["simulate", config, "--out", out.to_str().unwrap()])
            .status
            .success()
    );
    assert!(complete(&out).unwrap().to_string().contains("trace.csv"));
    let output = pneubench(&[
        "simulate",
        config,
        "--trace",
        "none",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success());
    let manifest = complete(&out).unwrap();
    assert!(!out.join("trace.csv").exists());
    assert!(manifest["command"].to_string().contains("none"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_campaign_without_traces_writes_no_trace_and_the_same_results() {
    let dir = scratch("no-trace");
    let file = dir.join("c.toml");
    std::fs::write(
        &file,
        "name = \"n\"\n[[cases]]\nname = \"a\"\nconfig = { run = { duration_s = 0.3 } }\n\
         [cases.matrix]\n\"controller.scheme\" = [\"smc1\", \"smc2\", \"smc3\"]\n",
    )
    .unwrap();
    let file = file.to_str().unwrap();
    let (with, without) = (dir.join("with"), dir.join("without"));
    assert!(
        pneubench(&["campaign", file, "--out", with.to_str().unwrap()])
            .status
            .success()
    );
    let output = pneubench(&[
        "campaign",
        file,
        "--trace",
        "none",
        "--out",
        without.to_str().unwrap(),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(!without.join("runs").exists());
    assert_eq!(
        std::fs::read(with.join("results.csv")).unwrap(),
        std::fs::read(without.join("results.csv")).unwrap()
    );
    assert_eq!(
        complete(&without).unwrap()["files"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    // The report still draws its runs.
    let html = std::fs::read_to_string(without.join("report.html")).unwrap();
    assert!(html.contains("<svg"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_that_trips_a_fault_names_it_on_the_terminal_and_in_metrics() {
    let dir = scratch("fault");
    let config = dir.join("f.toml");
    std::fs::write(
        &config,
        "[plant]\nvalve = \"fopdt\"\nvalve_dead_time_s = 0.03\n[trajectory]\ntarget_mm = 100.0\n",
    )
    .unwrap();
    let out = dir.join("out");
    let output = pneubench(&[
        "simulate",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success());
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("FAULT stroke_limit at ") && stdout.contains("vented both valves"),
        "{stdout}"
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["fault"], "stroke_limit");
    let t = metrics["fault_time_s"].as_f64().expect("a fault time");
    assert!(t > 0.0 && t < 2.0, "{t}");
    // Without a fault: named `none`, no time.
    std::fs::write(&config, "[run]\nduration_s = 0.3\n").unwrap();
    let output = pneubench(&[
        "simulate",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--format",
        "json",
    ]);
    let metrics: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&output.stdout).trim()).unwrap();
    assert_eq!(metrics["fault"], "none");
    assert!(metrics["fault_time_s"].is_null());
    let _ = std::fs::remove_dir_all(&dir);
}
