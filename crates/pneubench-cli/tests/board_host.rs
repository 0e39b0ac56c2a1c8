//! `pneubench board` and `pneubench host` end to end, as separate processes, over loopback TCP
//! and over a pseudo-terminal, in real time: a 1.5 in step with scheme 2 against `simulate` of
//! the same config in sampled mode. No assertion here is about wall-clock time.

mod common;
use common::scratch;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Board(Child);

impl Drop for Board {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_board(args: &[&str]) -> (Board, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .arg("board")
        .args(args)
        .stdout(Stdio::piped())
        .spawn()
        .expect("board starts");
    let stdout = child.stdout.take().unwrap();
    let mut first = String::new();
    BufReader::new(stdout).read_line(&mut first).unwrap();
    (Board(child), first.trim().to_string())
}

fn metrics(args: &[&str]) -> (serde_json::Value, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8(output.stdout).unwrap();
    (
        serde_json::from_str(stdout.lines().last().unwrap()).unwrap(),
        stdout,
    )
}

const CONFIG: &str = "[controller]\nscheme = \"smc2\"\n[trajectory]\ntarget_mm = 38.1\n[run]\ncontrol = \"sampled\"\nduration_s = 2.0\n";

fn compare_with_simulate(url: &str, dir: &std::path::Path) {
    let config = dir.join("step.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let config = config.to_str().unwrap();
    let out = dir.join("host");
    // A long reply timeout: a resend after a stall on a loaded machine would shift the trace.
    let (host, _) = metrics(&[
        "host",
        "--connect",
        url,
        "--timeout-ms",
        "5000",
        "run",
        config,
        "--out",
        out.to_str().unwrap(),
        "--format",
        "json",
    ]);
    let (sim, _) = metrics(&[
        "simulate",
        config,
        "--out",
        dir.join("sim").to_str().unwrap(),
        "--format",
        "json",
    ]);
    let t = |m: &serde_json::Value| m["time_to_band_s"].as_f64().expect("settles");
    assert!(
        (t(&host) - t(&sim)).abs() <= 0.005,
        "time_to_band_s: host {} vs simulate {}",
        t(&host),
        t(&sim)
    );
    let count_mm = 25.4 / 2000.0;
    let sse = |m: &serde_json::Value| m["sse_mm"].as_f64().unwrap();
    assert!(
        (sse(&host) - sse(&sim)).abs() <= count_mm,
        "sse_mm: host {} vs simulate {}",
        sse(&host),
        sse(&sim)
    );
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().count(), 1 + 2001, "a sample lost");
}

#[test]
fn host_drives_board_over_tcp() {
    let dir = scratch("tcp");
    let (_board, first) = start_board(&["--listen", "127.0.0.1:0"]);
    let url = first
        .strip_prefix("listening on ")
        .expect("board prints its address")
        .to_string();
    let (_, ping) = {
        let output = Command::new(env!("CARGO_BIN_EXE_pneubench"))
            .args(["host", "--connect", &url, "ping"])
            .output()
            .unwrap();
        (output.status, String::from_utf8(output.stdout).unwrap())
    };
    assert!(ping.contains("pnb.bench"), "{ping}");
    compare_with_simulate(&url, &dir);
    let status = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(["host", "--connect", &url, "status"])
        .output()
        .unwrap();
    let status = String::from_utf8(status.stdout).unwrap();
    // The host logged every one of the run's 2001 samples (compare_with_simulate); the board
    // streamed those and, in real time, may stream one or two more before the host's stop
    // reaches it: how many is wall-clock timing, which no test asserts on.
    let streamed: u64 = status
        .trim()
        .split(", ")
        .find_map(|part| part.strip_suffix(" samples streamed"))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no sample count in {status}"));
    assert!(
        status.contains("state idle") && streamed >= 2001,
        "{status}"
    );
}

#[test]
fn host_drives_board_over_a_pseudo_terminal() {
    let dir = scratch("pty");
    let (_board, path) = start_board(&["--pty"]);
    assert!(path.starts_with("/dev/"), "{path}");
    compare_with_simulate(&format!("serial://{path}?baud=460800"), &dir);
}

#[test]
fn host_without_a_board_fails_clearly() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("tcp://{}", listener.local_addr().unwrap());
    // Something accepts but never answers: a clear error after the retries.
    let output = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(["host", "--connect", &url, "--timeout-ms", "50", "ping"])
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("no reply to `_png`"), "{stderr}");
    drop(listener);
    // Nothing listens at all.
    let output = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(["host", "--connect", &url, "ping"])
        .output()
        .unwrap();
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("cannot open"));
}

/// Starts `host run CONFIG` against the board at `url`, kills the host once its run is under
/// way, and returns the board's `host status` line once `settled` holds for it. The host's
/// start-up (process, connection, a dozen set-up requests) has no fixed duration on a loaded
/// machine: a kill that came before the run started (the board still idle) is tried again
/// with a longer wait, and the status is polled, not read after a fixed sleep.
fn kill_host_mid_run(
    url: &str,
    config: &Path,
    dir: &Path,
    extra: &[&str],
    settled: impl Fn(&str) -> bool,
) -> String {
    let mut last = String::new();
    for (attempt, wait_ms) in [1500u64, 4000, 10_000].into_iter().enumerate() {
        let mut host = Command::new(env!("CARGO_BIN_EXE_pneubench"))
            .args(["host", "--connect", url, "run", config.to_str().unwrap()])
            .args(extra)
            .arg("--out")
            .arg(dir.join(format!("host{attempt}")))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(wait_ms));
        host.kill().unwrap();
        host.wait().unwrap();
        // Polled every 300 ms (more than a 0.1 s watchdog, so the polling never feeds it).
        let deadline = Instant::now() + Duration::from_secs(20);
        while Instant::now() < deadline {
            let output = Command::new(env!("CARGO_BIN_EXE_pneubench"))
                .args(["host", "--connect", url, "--timeout-ms", "5000", "status"])
                .output()
                .unwrap();
            last = String::from_utf8_lossy(&output.stdout).into_owned();
            if settled(&last) {
                return last;
            }
            if last.contains("state idle") {
                break; // killed before its run started: try again, waiting longer
            }
            std::thread::sleep(Duration::from_millis(300));
        }
    }
    last
}

/// A `--pty` board outlives its host: the host killed in the middle of a streaming run, the
/// board still runs and answers the next host on the same pseudo-terminal.
#[test]
fn pty_board_survives_its_host() {
    let dir = scratch("pty-survives");
    let (mut board, path) = start_board(&["--pty"]);
    let url = format!("serial://{path}?baud=460800");
    let config = dir.join("long.toml");
    std::fs::write(
        &config,
        "[trajectory]\nkind = \"sine\"\n[run]\ncontrol = \"sampled\"\nduration_s = 30.0\n",
    )
    .unwrap();
    let status = kill_host_mid_run(&url, &config, &dir, &[], |status| {
        status.contains("state running")
    });
    assert!(board.0.try_wait().unwrap().is_none(), "the board exited");
    assert!(status.contains("state running"), "{status}");
    assert!(board.0.try_wait().unwrap().is_none(), "the board exited");
}

/// With the watchdog on, a host killed in the middle of a TCP run leaves a board that goes on
/// ticking: the watchdog fires with no host, and the next host finds the fault latched.
#[test]
fn dropped_tcp_host_trips_the_watchdog() {
    let dir = scratch("tcp-dropped");
    let board_config = dir.join("board.toml");
    std::fs::write(&board_config, "[supervisor]\nwatchdog_s = 0.1\n").unwrap();
    let (mut board, first) = start_board(&[
        "--listen",
        "127.0.0.1:0",
        "--config",
        board_config.to_str().unwrap(),
    ]);
    let url = first.strip_prefix("listening on ").unwrap().to_string();
    let config = dir.join("long.toml");
    std::fs::write(
        &config,
        "[trajectory]\nkind = \"sine\"\n[run]\ncontrol = \"sampled\"\nduration_s = 30.0\n",
    )
    .unwrap();
    let status = kill_host_mid_run(&url, &config, &dir, &["--stream", "sync"], |status| {
        status.contains("state fault,")
    });
    assert!(
        status.contains("state fault,") && status.contains("fault watchdog (4): "),
        "{status}"
    );
    assert!(board.0.try_wait().unwrap().is_none(), "the board exited");
}

/// Ctrl-C (SIGINT) on `host run` in the middle of a run: the host tells the board to stop
/// before it exits with 130, so the board is idle at once (a host killed outright leaves it
/// running: `pty_board_survives_its_host`), and no output is left.
#[test]
fn interrupted_host_stops_the_board() {
    let dir = scratch("tcp-interrupted");
    let (mut board, first) = start_board(&["--listen", "127.0.0.1:0"]);
    let url = first.strip_prefix("listening on ").unwrap().to_string();
    let config = dir.join("long.toml");
    std::fs::write(
        &config,
        "[trajectory]\nkind = \"sine\"\n[run]\ncontrol = \"sampled\"\nduration_s = 30.0\n",
    )
    .unwrap();
    let mut told = String::new();
    // The host's start-up has no fixed duration on a loaded machine: a signal that came
    // before its run was set up is tried again with a longer wait.
    for (attempt, wait_ms) in [1500u64, 4000, 10_000].into_iter().enumerate() {
        let out = dir.join(format!("host{attempt}"));
        let host = Command::new(env!("CARGO_BIN_EXE_pneubench"))
            .args(["host", "--connect", &url, "run", config.to_str().unwrap()])
            .arg("--out")
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(wait_ms));
        let sent = Command::new("kill")
            .args(["-INT", &host.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let output = host.wait_with_output().unwrap();
        told = String::from_utf8_lossy(&output.stderr).into_owned();
        assert_eq!(output.status.code(), Some(130), "{told}");
        assert!(!out.exists(), "an interrupted run left {}", out.display());
        if told.contains("the board was told to stop") {
            break;
        }
    }
    assert!(told.contains("the board was told to stop"), "{told}");
    let output = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(["host", "--connect", &url, "--timeout-ms", "5000", "status"])
        .output()
        .unwrap();
    let status = String::from_utf8_lossy(&output.stdout);
    assert!(status.contains("state idle"), "{status}");
    assert!(
        !status.contains(" 0 samples streamed"),
        "the run never started: {status}"
    );
    assert!(board.0.try_wait().unwrap().is_none(), "the board exited");
}

/// SIGINT while `host run` waits for a board that accepts and never answers: the host still
/// exits with 130 (not with its timeout's error) and leaves nothing.
#[test]
fn interrupted_host_waiting_for_a_silent_board_exits_130() {
    let dir = scratch("tcp-silent-interrupted");
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("tcp://{}", listener.local_addr().unwrap());
    let config = dir.join("step.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let out = dir.join("host");
    let host = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(["host", "--connect", &url, "run", config.to_str().unwrap()])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let sent = Command::new("kill")
        .args(["-INT", &host.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let output = host.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert!(!out.exists());
    drop(listener);
}
