//! `pneubench igtl` end to end, against `pneubench board --pace realtime` on loopback:
//!
//! - a real OpenIGTLink client pneubench did not write (pyigtl 0.3.4 from PyPI, in a venv this
//!   test creates under `target/`) sends targets and receives pose and status; the stage
//!   reaches each target within 0.1 mm (`tests/igtl/pyigtl_client.py`);
//! - hostile messages (bad CRC, unknown header version, unknown type, malformed content, a
//!   huge body size) get STATUS errors and leave the stage untouched; a dropped connection
//!   stops the streams but not the stage, which finishes its move.
//!
//! - pyigtl drives the three-axis stage of `examples/stage_three_axis.toml` (simulated boards)
//!   to a diagonal target (`tests/igtl/pyigtl_stage.py`).
//!
//! No assertion here is about wall-clock time; waits are generous bounds. (The three-axis
//! test's arrival spread is the simulated boards' time, read at the bridge's polls.)

use pneubench_igtl::{
    Envelope, Message, Name, Parser, Position, Status, Text, Transform, crc::crc64, encode,
    status_code,
};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Process(Child);

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start(args: &[&str]) -> (Process, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(args)
        .stdout(Stdio::piped())
        .spawn()
        .expect("pneubench starts");
    let stdout = child.stdout.take().unwrap();
    let mut first = String::new();
    BufReader::new(stdout).read_line(&mut first).unwrap();
    let address = first
        .trim()
        .strip_prefix("listening on tcp://")
        .unwrap_or_else(|| panic!("{args:?} printed {first:?}"))
        .to_string();
    (Process(child), address)
}

/// The board and the bridge; the bridge's address.
fn board_and_bridge() -> (Process, Process, String) {
    let (board, board_address) = start(&["board", "--listen", "127.0.0.1:0"]);
    let url = format!("tcp://{board_address}");
    let (bridge, address) = start(&["igtl", "--listen", "127.0.0.1:0", "--connect", &url]);
    (board, bridge, address)
}

/// A python with pyigtl 0.3.4: `PNEUBENCH_PYIGTL_PYTHON`, or a venv made under `target/`.
fn pyigtl_python() -> Result<PathBuf, String> {
    if let Ok(python) = std::env::var("PNEUBENCH_PYIGTL_PYTHON") {
        return Ok(PathBuf::from(python));
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/pyigtl-venv");
    let python = venv.join("bin/python");
    let has_pyigtl = |python: &Path| {
        Command::new(python)
            .args([
                "-c",
                // The distribution's version: pyigtl 0.3.4's own `__version__` still says 0.3.2.
                "import importlib.metadata as m, pyigtl, sys; sys.exit(m.version('pyigtl') != '0.3.4')",
            ])
            .status()
            .is_ok_and(|s| s.success())
    };
    if has_pyigtl(&python) {
        return Ok(python);
    }
    let run = |program: &Path, args: &[&str]| -> Result<(), String> {
        let output = Command::new(program)
            .args(args)
            .output()
            .map_err(|e| format!("{} cannot run: {e}", program.display()))?;
        if output.status.success() {
            Ok(())
        } else {
            Err(format!(
                "{} {args:?} failed: {}",
                program.display(),
                String::from_utf8_lossy(&output.stderr).trim()
            ))
        }
    };
    run(
        Path::new("python3"),
        &["-m", "venv", venv.to_str().unwrap()],
    )?;
    run(
        &python,
        &["-m", "pip", "install", "--quiet", "pyigtl==0.3.4"],
    )?;
    if has_pyigtl(&python) {
        Ok(python)
    } else {
        Err("pyigtl 0.3.4 does not import after pip install".into())
    }
}

#[test]
fn pyigtl_sends_targets_and_the_stage_reaches_each_within_a_tenth_of_a_millimetre() {
    let python = match pyigtl_python() {
        Ok(python) => python,
        Err(why) => {
            eprintln!("SKIPPED: pyigtl 0.3.4 cannot be installed here ({why})");
            return;
        }
    };
    let (_board, _bridge, address) = board_and_bridge();
    let (host, port) = address.rsplit_once(':').unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/igtl/pyigtl_client.py");
    let output = Command::new(&python)
        .arg(&script)
        .args([host, port])
        .output()
        .expect("python runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    println!("{stdout}");
    assert!(
        output.status.success(),
        "pyigtl client failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(stdout.matches("reached ").count(), 3, "{stdout}");
}

/// The three-axis stage of `examples/stage_three_axis.toml` (simulated boards, real time), as
/// its header starts it (on a free port), driven by pyigtl: a diagonal target 40 mm away
/// reached within 0.1 mm on every axis, the axes arriving together (20 ms plus the bridge's
/// 10 ms poll period, at which it sees arrivals; the lockstep test in pneubench-bridge holds
/// them to 20 ms at 1 ms resolution), the combined pose, a refusal naming the axis.
#[test]
fn pyigtl_drives_the_three_axis_stage_to_a_diagonal_target() {
    let python = match pyigtl_python() {
        Ok(python) => python,
        Err(why) => {
            eprintln!("SKIPPED: pyigtl 0.3.4 cannot be installed here ({why})");
            return;
        }
    };
    let example =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/stage_three_axis.toml");
    let (_bridge, address) = start(&["igtl", "--listen", "127.0.0.1:0", example.to_str().unwrap()]);
    let (host, port) = address.rsplit_once(':').unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/igtl/pyigtl_stage.py");
    let output = Command::new(&python)
        .arg(&script)
        .args([host, port])
        .output()
        .expect("python runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    println!("{stdout}");
    assert!(
        output.status.success(),
        "pyigtl stage client failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(stdout.matches("reached ").count(), 2, "{stdout}");
}

/// A test peer: a socket and a parser, with owned copies of what arrives.
struct Peer {
    stream: TcpStream,
    parser: Box<Parser<65536>>,
}

#[derive(Debug, Clone, PartialEq)]
enum Got {
    Pose(f32),
    Status {
        device: String,
        code: u16,
        name: String,
        text: String,
    },
}

impl Peer {
    fn connect(address: &str) -> Self {
        let stream = TcpStream::connect(address).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        Self {
            stream,
            parser: Box::new(Parser::new(60000)),
        }
    }

    fn send(&mut self, bytes: &[u8]) {
        self.stream.write_all(bytes).unwrap();
    }

    /// Messages received within `wait`, and whether the link is still open.
    fn receive(&mut self, wait: Duration) -> (Vec<Got>, bool) {
        let deadline = Instant::now() + wait;
        let mut got = vec![];
        let mut buf = [0u8; 4096];
        while Instant::now() < deadline {
            let n = match self.stream.read(&mut buf) {
                Ok(0) => return (got, false),
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    continue;
                }
                Err(_) => return (got, false),
            };
            let mut rest = &buf[..n];
            while !rest.is_empty() {
                let (taken, event) = self.parser.feed(rest);
                rest = &rest[taken..];
                let Some(Ok(packet)) = event else { continue };
                let device = packet
                    .header
                    .device_name
                    .as_str()
                    .unwrap_or("?")
                    .to_string();
                match packet.message().unwrap() {
                    Message::Transform(t) => got.push(Got::Pose(t.translation_mm()[0])),
                    Message::Status(s) => got.push(Got::Status {
                        device,
                        code: s.code,
                        name: s.error_name.as_str().unwrap_or("?").to_string(),
                        text: String::from_utf8_lossy(s.message).into_owned(),
                    }),
                    other => panic!("unexpected {other:?}"),
                }
            }
        }
        (got, true)
    }

    /// Waits for a STATUS from `device` whose error name is `name` (any, if empty).
    fn status(&mut self, device: &str, name: &str, wait: Duration) -> (u16, String) {
        let deadline = Instant::now() + wait;
        while Instant::now() < deadline {
            let (got, open) = self.receive(Duration::from_millis(100));
            for got in got {
                if let Got::Status {
                    device: d,
                    code,
                    name: n,
                    text,
                } = got
                    && d == device
                    && (name.is_empty() || n == name)
                {
                    return (code, text);
                }
            }
            assert!(
                open,
                "the link closed before a STATUS {name:?} from {device}"
            );
        }
        panic!("no STATUS {name:?} from {device} within {wait:?}");
    }

    fn pose(&mut self) -> f32 {
        loop {
            let (got, open) = self.receive(Duration::from_millis(200));
            assert!(open, "the link closed");
            if let Some(Got::Pose(x)) = got.into_iter().rev().find(|g| matches!(g, Got::Pose(_))) {
                return x;
            }
        }
    }
}

fn message(version: u16, device: &str, message: &Message<'_>) -> Vec<u8> {
    let mut envelope = Envelope::v1(device).unwrap();
    envelope.version = version;
    let mut out = vec![0u8; 1024];
    let n = encode(&mut out, &envelope, message).unwrap();
    out.truncate(n);
    out
}

fn target(x_mm: f32) -> Vec<u8> {
    message(
        1,
        "Target",
        &Message::Transform(Transform::translation([x_mm, 0.0, 0.0])),
    )
}

#[test]
fn hostile_messages_get_status_errors_and_leave_the_stage_untouched() {
    let (_board, _bridge, address) = board_and_bridge();
    let mut peer = Peer::connect(&address);
    peer.status("StageState", "idle", Duration::from_secs(5));
    let start = peer.pose();
    let second = Duration::from_secs(5);

    let mut bad_crc = target(50.0);
    bad_crc[57] ^= 1;
    peer.send(&bad_crc);
    let (code, text) = peer.status("Target", "", second);
    assert_eq!(code, status_code::CHECKSUM_ERROR, "{text}");

    let mut version_3 = target(50.0);
    version_3[0..2].copy_from_slice(&3u16.to_be_bytes());
    peer.send(&version_3);
    let (code, text) = peer.status("Target", "", second);
    assert_eq!(code, status_code::UNKNOWN_VERSION, "{text}");

    peer.send(&message(
        2,
        "Image",
        &Message::Other {
            type_name: Name::new("IMAGE", "").unwrap(),
            content: &[0; 72],
        },
    ));
    let (code, text) = peer.status("Image", "", second);
    assert_eq!(code, status_code::ILLEGAL_INSTRUCTION, "{text}");

    // A TRANSFORM of 47 bytes with a correct CRC.
    let mut short = target(50.0)[..58 + 47].to_vec();
    short[42..50].copy_from_slice(&47u64.to_be_bytes());
    let crc = crc64(&short[58..]);
    short[50..58].copy_from_slice(&crc.to_be_bytes());
    peer.send(&short);
    let (code, text) = peer.status("Target", "", second);
    assert_eq!(code, status_code::UNKNOWN_ERROR, "{text}");
    assert!(text.contains("TRANSFORM content of 47 bytes"), "{text}");

    peer.send(&message(
        1,
        "Target",
        &Message::Position(Position {
            position_mm: [f32::NAN, 0.0, 0.0],
            quaternion: [0.0, 0.0, 0.0, 1.0],
        }),
    ));
    let (code, _) = peer.status("Target", "", second);
    assert_eq!(code, status_code::OVERFLOW);

    peer.send(&message(
        1,
        "Command",
        &Message::String(Text {
            encoding: 3,
            bytes: b"self-destruct",
        }),
    ));
    let (code, _) = peer.status("Command", "", second);
    assert_eq!(code, status_code::ILLEGAL_INSTRUCTION);
    peer.send(&message(
        1,
        "Peer",
        &Message::Status(Status {
            code: 1,
            subcode: 0,
            error_name: Name::EMPTY,
            message: b"",
        }),
    ));

    let still = peer.pose();
    assert!(
        (still - start).abs() < 0.1,
        "the stage moved from {start} to {still} mm"
    );
    let (code, text) = peer.status("StageState", "", Duration::from_secs(3));
    assert_eq!(code, status_code::OK);
    assert!(text.starts_with("idle"), "{text}");

    // A header announcing 2^40 bytes: a STATUS error, then the link is closed.
    let mut huge = target(50.0)[..58].to_vec();
    huge[42..50].copy_from_slice(&(1u64 << 40).to_be_bytes());
    peer.send(&huge);
    let (code, text) = peer.status("Target", "", second);
    assert_eq!(code, status_code::RESOURCE_ERROR, "{text}");
    let deadline = Instant::now() + second;
    while peer.receive(Duration::from_millis(100)).1 {
        assert!(Instant::now() < deadline, "the link stayed open");
    }

    // A new peer finds the stage where it was, and can drive it.
    let mut peer = Peer::connect(&address);
    let again = peer.pose();
    assert!((again - start).abs() < 0.1, "{again} vs {start}");
    peer.send(&target(30.0));
    let (code, text) = peer.status("Target", "", second);
    assert_eq!(code, status_code::OK, "{text}");
    // Drop it mid-move: the move goes on, and the next peer sees it reached.
    drop(peer);
    std::thread::sleep(Duration::from_millis(200));
    let mut peer = Peer::connect(&address);
    peer.status("StageState", "reached", Duration::from_secs(20));
    let reached = peer.pose();
    assert!((reached - 30.0).abs() <= 0.1, "pose {reached} mm");
}

/// A stage of two axes: x a `pneubench board` on TCP, y simulated in the bridge. A target
/// moves both; the `reached` STATUS gives both errors within the band. An axis with no board
/// and no `--connect` is explained.
#[test]
fn a_board_on_tcp_and_a_simulated_axis_make_one_stage() {
    let (_board, board_address) = start(&["board", "--listen", "127.0.0.1:0"]);
    let dir = std::env::temp_dir().join(format!("pneubench-igtl-mixed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("mixed.toml");
    std::fs::write(
        &config,
        format!(
            "[igtl]\npose_rate_hz = 50\n[[axes]]\nname = \"x\"\nboard = \"tcp://{board_address}\"\n\
             [[axes]]\nname = \"y\"\nboard = \"sim\"\n"
        ),
    )
    .unwrap();
    let (_bridge, address) = start(&["igtl", "--listen", "127.0.0.1:0", config.to_str().unwrap()]);
    let mut peer = Peer::connect(&address);
    peer.status("StageState", "idle", Duration::from_secs(5));
    peer.send(&message(
        1,
        "Target",
        &Message::Transform(Transform::translation([40.0, 30.0, 0.0])),
    ));
    let (code, text) = peer.status("Target", "", Duration::from_secs(5));
    assert_eq!(code, status_code::OK, "{text}");
    let (_, text) = peer.status("StageState", "reached", Duration::from_secs(20));
    let errors: Vec<f64> = text
        .split_once("errors (")
        .and_then(|(_, rest)| rest.split_once(')'))
        .map(|(list, _)| list.split(", ").map(|v| v.parse().unwrap()).collect())
        .unwrap_or_else(|| panic!("{text}"));
    assert_eq!(errors.len(), 2, "{text}");
    assert!(errors.iter().all(|e| *e <= 0.1), "{text}");
    assert!(peer.pose() > 39.9, "{text}");
    drop(peer);

    std::fs::write(&config, "[[axes]]\n[[axes]]\nboard = \"sim\"\n").unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(["igtl", "--listen", "127.0.0.1:0", config.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!output.status.success());
    let error = String::from_utf8_lossy(&output.stderr);
    assert!(
        error.contains("axis 1 names no board") && error.contains("--connect"),
        "{error}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_configs_and_a_missing_board_are_explained() {
    let dir = std::env::temp_dir().join(format!("pneubench-igtl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("stage.toml");
    std::fs::write(&config, "[igtl]\nworkspace_max_mm = [500]\n").unwrap();
    let run = |args: &[&str]| {
        let output = Command::new(env!("CARGO_BIN_EXE_pneubench"))
            .args(args)
            .output()
            .unwrap();
        assert!(!output.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    let config = config.to_str().unwrap();
    let listen = ["igtl", "--listen", "127.0.0.1:0", "--connect"];
    let error = run(&[&listen[..], &["tcp://127.0.0.1:9", config]].concat());
    assert!(
        error.contains("stage.toml") && error.contains("[igtl] workspace_max_mm"),
        "{error}"
    );
    let error = run(&[&listen[..], &["tcp://127.0.0.1:9", "--timeout-ms", "100"]].concat());
    assert!(error.contains("127.0.0.1:9"), "{error}");
    let _ = std::fs::remove_dir_all(&dir);
}
