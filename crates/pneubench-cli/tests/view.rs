//! `pneubench view` end to end: a spawned `pneubench board` (real time), a spawned view, and
//! plain HTTP/1.1 requests: token refusal (401/403), the status JSON, a run started, watched
//! over the event stream and stopped, its trace as the status counted it, a thousand bad
//! requests that leave a run untouched, loopback by default, and review of the written run.

mod common;
use common::{Killed, request, spawn};

use serde_json::Value;
use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

struct View {
    _board: Killed,
    _view: Killed,
    addr: String,
    token: String,
}

fn view(out: &std::path::Path) -> View {
    let (board, lines) = spawn(
        &["board", "--listen", "127.0.0.1:0", "--pace", "realtime"],
        1,
    );
    let url = lines[0].strip_prefix("listening on ").unwrap().to_string();
    let (view, lines) = spawn(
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
    assert_eq!(token.len(), 32, "{token}");
    View {
        _board: board,
        _view: view,
        addr,
        token,
    }
}

fn status(v: &View) -> Value {
    let (code, body) = request(&v.addr, "GET", "/api/status", None, "");
    assert_eq!(code, 200, "{body}");
    serde_json::from_str(&body).unwrap()
}

fn wait_for(v: &View, what: &str, ok: impl Fn(&Value) -> bool) -> Value {
    let start = Instant::now();
    loop {
        let s = status(v);
        if ok(&s) {
            return s;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "waiting for {what}: {s}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

const STEP: &str = r#"{"trajectory":{"kind":"step","target_mm":10},"run":{"duration_s":DUR}}"#;

#[test]
fn controls_need_the_token_and_a_run_round_trips() {
    let out = common::scratch("view-round-trip");
    let v = view(&out);
    for path in [
        "/api/start",
        "/api/stop",
        "/api/abort",
        "/api/clear",
        "/api/gains",
        "/api/lock",
        "/api/release",
    ] {
        let (code, _) = request(&v.addr, "POST", path, None, "{}");
        assert_eq!(code, 401, "{path} without a token");
        let (code, _) = request(&v.addr, "POST", path, Some("0123"), "{}");
        assert_eq!(code, 403, "{path} with a wrong token");
    }
    let (code, page) = request(&v.addr, "GET", "/", None, "");
    assert!(code == 200 && page.contains("uPlot.iife.min.js"), "{code}");
    let (code, js) = request(&v.addr, "GET", "/uPlot.iife.min.js", None, "");
    assert!(code == 200 && js.len() > 40_000, "uPlot is embedded");
    let s = status(&v);
    assert_eq!(s["mode"], "live");
    assert_eq!(s["control"], false, "no token, no controls");
    let (_, body) = request(&v.addr, "GET", "/api/status", Some(&v.token), "");
    assert_eq!(
        serde_json::from_str::<Value>(&body).unwrap()["control"],
        true
    );

    // A run of 0.5 s, to its end: the trace holds what the status counted.
    let (code, body) = request(
        &v.addr,
        "POST",
        "/api/start",
        Some(&v.token),
        &STEP.replace("DUR", "0.5"),
    );
    assert_eq!(code, 200, "{body}");
    let s = wait_for(&v, "the run's end", |s| s["trace"].is_string());
    assert_eq!(s["scheme"], "smc2");
    let trace = std::fs::read_to_string(s["trace"].as_str().unwrap()).unwrap();
    let rows = trace.lines().count() - 1;
    assert_eq!(rows as u64, s["received"].as_u64().unwrap(), "{s}");
    assert_eq!(rows, 501, "every sample of 0.5 s at 1 kHz logged: {s}");
    assert_eq!(s["lost"], 0);
    let last = &s["last"];
    let x_mm = last["x_mm"].as_f64().unwrap();
    let tick = last["tick"].as_u64().unwrap() as usize;
    let line: Vec<&str> = trace.lines().nth(tick + 1).unwrap().split(',').collect();
    let header: Vec<&str> = trace.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "x_m").unwrap();
    let logged_mm = line[col].parse::<f64>().unwrap() * 1e3;
    assert!(
        (logged_mm - x_mm).abs() < 1e-9,
        "shown {x_mm} mm, logged {logged_mm} mm"
    );

    // A long run, watched over the stream, stopped: the board stops.
    let (code, body) = request(
        &v.addr,
        "POST",
        "/api/start",
        Some(&v.token),
        &STEP.replace("DUR", "60"),
    );
    assert_eq!(code, 200, "{body}");
    // Three browsers at once, each gets batches.
    let mut readers = Vec::new();
    for _ in 0..3 {
        let mut sse = TcpStream::connect(&v.addr).unwrap();
        sse.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        write!(sse, "GET /api/stream HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
        let mut reader = BufReader::new(sse);
        let mut line = String::new();
        while !line.starts_with("data: ") {
            line.clear();
            reader.read_line(&mut line).unwrap();
        }
        let batch: Value = serde_json::from_str(line.trim_start_matches("data: ")).unwrap();
        assert!(!batch["points"]["x_mm"].as_array().unwrap().is_empty());
        readers.push(reader);
    }
    wait_for(&v, "the board running", |s| {
        s["board_state"] == "running" && s["viewers"] == 3
    });
    let (code, body) = request(&v.addr, "POST", "/api/stop", Some(&v.token), "");
    assert!(code == 200 && body.contains("stopped"), "{code} {body}");
    let s = wait_for(&v, "the board idle", |s| s["board_state"] == "idle");
    assert_eq!(s["running"], false);
    assert!(s["trace"].as_str().unwrap().contains("run-002"), "{s}");

    // Lock, release, abort (a fault latched, in words; a start refused), clear.
    let tok = Some(v.token.as_str());
    let (code, body) = request(&v.addr, "POST", "/api/lock", tok, "");
    assert!(code == 200 && body.contains("engaged"), "{code} {body}");
    let (code, body) = request(&v.addr, "POST", "/api/release", tok, "");
    assert!(code == 200 && body.contains("released"), "{code} {body}");
    let (code, _) = request(&v.addr, "POST", "/api/abort", tok, "");
    assert_eq!(code, 200);
    let s = wait_for(&v, "the fault", |s| s["fault_code"] == 1);
    assert!(s["fault"].as_str().unwrap().contains("aborted"), "{s}");
    let (code, body) = request(
        &v.addr,
        "POST",
        "/api/start",
        tok,
        &STEP.replace("DUR", "1"),
    );
    assert!(
        code == 409 && body.contains("fault is latched"),
        "{code} {body}"
    );
    let (code, body) = request(&v.addr, "POST", "/api/clear", tok, "");
    assert!(
        code == 200 && body.contains("cleared fault aborted"),
        "{code} {body}"
    );
    wait_for(&v, "no fault", |s| s["fault"] == "no fault");

    // Review the first run.
    let (_review, lines) = spawn(
        &[
            "view",
            "--listen",
            "127.0.0.1:0",
            "--open",
            out.join("run-001").to_str().unwrap(),
        ],
        2,
    );
    let addr = lines[0]
        .strip_prefix("view on http://")
        .unwrap()
        .trim_end_matches('/');
    let (code, body) = request(addr, "GET", "/api/trace", None, "");
    assert_eq!(code, 200, "{body}");
    let t: Value = serde_json::from_str(&body).unwrap();
    assert_eq!(t["rows"], 501);
    let (code, _) = request(
        addr,
        "POST",
        "/api/stop",
        Some(lines[1].trim_start_matches("token: ")),
        "",
    );
    assert_eq!(code, 404, "review mode has no board");
}

#[test]
fn a_thousand_bad_requests_leave_the_run_untouched() {
    let out = common::scratch("view-bad-requests");
    let v = view(&out);
    let (code, body) = request(
        &v.addr,
        "POST",
        "/api/start",
        Some(&v.token),
        &STEP.replace("DUR", "60"),
    );
    assert_eq!(code, 200, "{body}");
    let before = wait_for(&v, "the board running", |s| s["board_state"] == "running");
    let t = Some(v.token.as_str());
    let bad: [(&str, Option<&str>, &str); 10] = [
        ("/api/stop", None, ""),
        ("/api/abort", Some("wrong"), ""),
        ("/api/start", t, "{not json"),
        ("/api/start", t, "[1,2]"),
        ("/api/start", t, r#"{"plant":{"mass_kg":1}}"#),
        ("/api/start", t, r#"{"trajectory":{"kind":"teleport"}}"#),
        ("/api/gains", t, r#"{"lambda":-1}"#),
        ("/api/gains", t, r#"{"k":"many"}"#),
        ("/api/gains", t, r#"{"boundary":0}"#),
        ("/api/gains", None, r#"{"lambda":1}"#),
    ];
    for i in 0..1000 {
        let (path, token, body) = bad[i % bad.len()];
        let (code, answer) = request(&v.addr, "POST", path, token, body);
        assert!(
            (400..500).contains(&code),
            "request {i} {path} {body}: {code} {answer}"
        );
    }
    let after = status(&v);
    assert_eq!(after["board_state"], "running", "{after}");
    assert_eq!(after["running"], true);
    assert_eq!(after["gains"], before["gains"]);
    assert_eq!(after["fault"], "no fault");
    assert_eq!(after["runs"], 1);
    assert!(after["refused_requests"].as_u64().unwrap() >= 1000);
    assert!(after["received"].as_u64() > before["received"].as_u64());
    let (code, _) = request(&v.addr, "POST", "/api/stop", t, "");
    assert_eq!(code, 200);
}

#[test]
fn another_address_needs_allow_remote() {
    let out = common::pneubench(&[
        "view",
        "--listen",
        "0.0.0.0:0",
        "--connect",
        "tcp://127.0.0.1:1",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--allow-remote"), "{err}");
}
