//! `pneubench host run --view`: a live, read-only view of a host run on a real-time board.
//! While the run streams, the view's `GET /api/status` reports it (mode `host run`, running,
//! samples received growing, the run's scheme); controls are refused; afterwards the status
//! names the trace written, and the run's output (trace.csv, metrics.json) is byte for byte
//! the output of the same run without `--view`.

mod common;
use common::{Killed, request};

use serde_json::Value;
use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn status(addr: &str) -> Value {
    let (code, body) = request(addr, "GET", "/api/status", None, "");
    assert_eq!(code, 200, "{body}");
    serde_json::from_str(&body).unwrap()
}

const CONFIG: &str = "[controller]\nscheme = \"smc3\"\n[trajectory]\ntarget_mm = 30.0\n[run]\ncontrol = \"sampled\"\nduration_s = 2.0\n";

#[test]
fn a_host_run_is_watched_live_and_writes_what_it_writes_without_a_view() {
    let dir = common::scratch("host-view");
    let config = dir.join("step.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let mut board = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(["board", "--listen", "127.0.0.1:0", "--pace", "realtime"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(board.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    let _board = Killed(board);
    let url = first
        .trim()
        .strip_prefix("listening on ")
        .unwrap()
        .to_string();

    let watched = dir.join("watched");
    let mut host = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(["host", "--connect", &url, "run"])
        .arg(&config)
        .arg("--out")
        .arg(&watched)
        .args(["--format", "json", "--view", "--listen", "127.0.0.1:0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(host.stderr.take().unwrap());
    let mut line = String::new();
    stderr.read_line(&mut line).unwrap();
    let addr = line
        .trim()
        .strip_prefix("view of the run on http://")
        .and_then(|rest| rest.strip_suffix("/ (read-only)"))
        .unwrap_or_else(|| panic!("the view's address on stderr: {line}"))
        .to_string();
    let mut stdout = host.stdout.take().unwrap();
    let host = Killed(host);

    // The page is served, and the status follows the run while it streams.
    let (code, page) = request(&addr, "GET", "/", None, "");
    assert!(code == 200 && page.contains("uPlot.iife.min.js"), "{code}");
    let start = Instant::now();
    let mut seen: Vec<u64> = Vec::new();
    let mut last = Value::Null;
    while seen.len() < 3 {
        let s = status(&addr);
        assert_eq!(s["mode"], "host run", "{s}");
        assert_eq!(s["control"], false, "read-only: {s}");
        if s["running"] == true {
            let received = s["received"].as_u64().unwrap();
            if received > 0 && seen.last().is_none_or(|&r| received > r) {
                assert_eq!(s["scheme"], "smc3", "{s}");
                assert_eq!(s["duration_s"], 2.0, "{s}");
                assert_eq!(s["lost"], 0, "{s}");
                seen.push(received);
            }
        }
        last = s;
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the status never showed the run growing: {seen:?}, {last}"
        );
        if last["ended"].is_string() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(
        seen.len() >= 2,
        "the status showed the run's progress only {seen:?} times: {last}"
    );
    assert!(seen.windows(2).all(|w| w[0] < w[1]), "{seen:?}");
    let (code, body) = request(&addr, "POST", "/api/stop", None, "");
    assert_eq!(code, 401, "no control without a token: {body}");

    let mut json = String::new();
    stdout.read_to_string(&mut json).unwrap();
    let mut rest = String::new();
    stderr.read_to_string(&mut rest).unwrap();
    let mut host = host;
    assert!(host.0.wait().unwrap().success(), "{rest}");
    let metrics: Value = serde_json::from_str(json.trim()).unwrap();
    assert!(metrics["time_to_band_s"].is_number(), "{json}");

    let plain = dir.join("plain");
    let output = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(["host", "--connect", &url, "run"])
        .arg(&config)
        .arg("--out")
        .arg(&plain)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    for file in ["trace.csv", "metrics.json"] {
        let a = std::fs::read(watched.join(file)).unwrap();
        let b = std::fs::read(plain.join(file)).unwrap();
        assert!(a == b, "{file} differs with --view");
    }
    let rows = std::fs::read_to_string(watched.join("trace.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 1 + 2001);
}
