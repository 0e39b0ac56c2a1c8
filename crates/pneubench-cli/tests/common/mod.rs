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

/// The encoder counts of an in-process `simulate` of a config.
pub fn simulated_counts(config: &str) -> Vec<i64> {
    pneubench_sim::Experiment::from_config(
        &pneubench_sim::Config::from_toml_str(config, "<test>").unwrap(),
        "<test>",
    )
    .unwrap()
    .simulate()
    .trace
    .rows
    .iter()
    .map(|r| r.encoder_counts)
    .collect()
}

/// The robust recipe's controller keys for dsmc (a move profile with a landing and the hold,
/// the mass, friction and dead-time estimates, the measured force, the bias, its surface), with
/// the model's dead time 20 ms, so that on a valve of another dead time the estimate has
/// something to find, and the hold's band and the friction's memory over travel off their
/// defaults, so that a board left at its defaults would run another run.
pub const ROBUST_RECIPE: &str = "move_acceleration_mps2 = 20.0\nmove_speed_mps = 0.3\n\
     move_landing_speed_mps = 0.02\nmove_landing_m = 0.003\n\
     move_hold_s = 0.02\nmove_hold_band_m = 3.81e-5\n\
     friction_estimate_travel_m = 0.015\n\
     mass_estimate = true\nfriction_estimate = true\nmeasured_force = true\n\
     dead_time_estimate = true\ndead_time_estimate_min_s = 0.0\n\
     dead_time_estimate_max_s = 0.06\ndead_time_estimate_memory_s = 0.5\n\
     bias_pressure_pa = 100000.0\nlambda = 60.0\nexponent = 1.4\n\
     model_valve_dead_time_s = 0.02\n";

/// Asserts that each of the robust recipe's keys that `mvld` and `estm` carry (the landing,
/// the hold, the friction estimate and its memory over travel, the dead-time estimate), and all
/// of them together, change the run of `config`: `simulate` without them is another run than
/// `counts`.
pub fn assert_the_recipes_new_keys_matter(config: &str, counts: &[i64], what: &str) {
    for dropped in [
        &["move_landing"][..],
        &["move_hold"],
        &["friction_estimate"],
        &["friction_estimate_travel_m"],
        &["dead_time_estimate"],
        &[
            "move_landing",
            "move_hold",
            "friction_estimate",
            "dead_time_estimate",
        ],
    ] {
        let without: String = config
            .lines()
            .filter(|l| !dropped.iter().any(|d| l.starts_with(d)))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_ne!(
            counts,
            simulated_counts(&without),
            "{what}: the run without {dropped:?} is the same"
        );
    }
}

/// The cascaded pressure loop's keys (`prlp` over Bowler): a gain of 1 and an integral rate of
/// 50 1/s, both exact in the wire's thousandths.
pub const PRESSURE_LOOP: &str = "pressure_loop_gain = 1.0\npressure_loop_integral_per_s = 50.0\n";

/// Asserts that the pressure loop's keys change the run of `config`: `simulate` without them is
/// another run than `counts`.
pub fn assert_the_pressure_loop_matters(config: &str, counts: &[i64], what: &str) {
    let without: String = config
        .lines()
        .filter(|l| !l.starts_with("pressure_loop_"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(without, config, "{what}: the config has no pressure loop");
    assert_ne!(
        counts,
        simulated_counts(&without),
        "{what}: the run without the pressure loop is the same"
    );
}
