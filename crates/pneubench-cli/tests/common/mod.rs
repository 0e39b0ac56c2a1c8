//! Helpers shared by the CLI's end-to-end tests.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

/// Runs `pneubench` with `args` and waits for it.
pub fn pneubench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(args)
        .output()
        .expect("pneubench runs")
}

/// A fresh, empty directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pneubench-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Kills the child on drop, so that a failed test leaves nothing running.
pub struct Killed(pub Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Spawns `pneubench args` (stderr to the test's) and returns it with its first `lines` lines
/// of stdout; the rest of stdout is drained so the child never blocks on it.
pub fn spawn(args: &[&str], lines: usize) -> (Killed, Vec<String>) {
    spawn_with(args, lines, Stdio::inherit())
}

/// [`spawn`] with stderr piped, for a test that reads it.
pub fn spawn_piped(args: &[&str], lines: usize) -> (Killed, Vec<String>) {
    spawn_with(args, lines, Stdio::piped())
}

fn spawn_with(args: &[&str], lines: usize, stderr: Stdio) -> (Killed, Vec<String>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(stderr)
        .spawn()
        .unwrap();
    let mut reader = BufReader::new(child.stdout.take().unwrap());
    let mut got = Vec::new();
    for _ in 0..lines {
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        got.push(line.trim().to_string());
    }
    std::thread::spawn(move || {
        let mut sink = Vec::new();
        let _ = reader.read_to_end(&mut sink);
    });
    (Killed(child), got)
}

/// One HTTP/1.1 request (with the view's token header when given); the status code and the
/// body.
pub fn request(
    addr: &str,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: &str,
) -> (u16, String) {
    let mut stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let auth = token.map_or(String::new(), |t| format!("x-pneubench-token: {t}\r\n"));
    write!(
        stream,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n{auth}content-type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut text = String::new();
    stream.read_to_string(&mut text).unwrap();
    let code = text[9..12].parse().unwrap();
    let body = text
        .split_once("\r\n\r\n")
        .map_or("", |(_, b)| b)
        .to_string();
    (code, body)
}
