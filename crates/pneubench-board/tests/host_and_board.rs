//! The host driving the emulated board over an in-memory link, against `simulate`, and the
//! firmware's answers to the reference core RPCs.

use pneubench_board::{Emulator, Pace};
use pneubench_core::supervisor::FaultCode;
use pneubench_host::{Client, HostError, Streaming};
use pneubench_protocol::{AxisState, Framing, Method};
use pneubench_sim::{Config, Experiment};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

fn experiment(text: &str) -> Experiment {
    Experiment::from_config(&Config::from_toml_str(text, "<test>").unwrap(), "<test>").unwrap()
}

/// Runs `f` with a client connected to a fresh emulator of `board_config`.
fn with_board<T>(
    board_config: &str,
    pace: Pace,
    framing: Framing,
    f: impl FnOnce(&mut Client<pneubench_link::MemoryLink>) -> T,
) -> T {
    let (host_end, mut board_end) = pneubench_link::memory_pair();
    let stop = Arc::new(AtomicBool::new(false));
    let mut emulator = Emulator::new(&experiment(board_config), framing, pace);
    let board = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || emulator.serve(&mut board_end, &stop))
    };
    let mut client = Client::new(host_end, framing);
    // An in-memory link loses nothing: a resend would only come from a stalled machine, and a
    // resent `smpl` in lockstep shifts the trace by a tick. Wait long instead.
    client.timeout = std::time::Duration::from_secs(10);
    let out = f(&mut client);
    stop.store(true, Ordering::Relaxed);
    drop(client);
    board.join().unwrap().unwrap();
    out
}

const STEP: &str =
    "[controller]\nscheme = \"smc2\"\n[trajectory]\ntarget_mm = 38.1\n[run]\nduration_s = 1.0\n";

/// In lockstep the board's run is the simulation's, sample for sample: same positions, same
/// law, same metrics; no sample lost, both streaming modes, both framings.
#[test]
fn lockstep_run_equals_simulate() {
    let e = experiment(STEP);
    let simulated = e.simulate();
    for (streaming, framing) in [
        (
            Streaming::Asynchronous { decimation: 1 },
            Framing::WithDataChecksum,
        ),
        (Streaming::Synchronous, Framing::Legacy),
    ] {
        let run = with_board("", Pace::Lockstep, framing, |client| {
            pneubench_host::run(client, &e.resolved(), streaming).unwrap()
        });
        assert_eq!(
            (run.lost, run.duplicated, run.reordered),
            (0, 0, 0),
            "{streaming:?}"
        );
        assert_eq!(run.trace.rows.len(), simulated.trace.rows.len());
        for (host, sim) in run.trace.rows.iter().zip(&simulated.trace.rows) {
            assert_eq!(host.encoder_counts, sim.encoder_counts, "t = {}", sim.t_s);
            assert!((host.u_n - sim.u_n).abs() < 1e-6, "t = {}", sim.t_s);
        }
        let (h, s) = (&run.metrics, &simulated.metrics);
        assert!((h.time_to_band_s.unwrap() - s.time_to_band_s.unwrap()).abs() < 1e-9);
        assert!((h.sse_mm.unwrap() - s.sse_mm.unwrap()).abs() < 1e-9);
    }
}

/// Decimated asynchronous streaming delivers every n-th tick and counts nothing lost.
#[test]
fn decimated_stream() {
    let e = experiment(STEP);
    let run = with_board("", Pace::Lockstep, Framing::WithDataChecksum, |client| {
        pneubench_host::run(
            client,
            &e.resolved(),
            Streaming::Asynchronous { decimation: 5 },
        )
        .unwrap()
    });
    assert_eq!(run.trace.rows.len(), 201);
    assert_eq!(run.lost, 0);
    assert!(
        run.trace
            .rows
            .windows(2)
            .all(|w| (w[1].t_s - w[0].t_s - 0.005).abs() < 1e-12)
    );
}

/// The core namespaces answer as the reference stack does, error codes included.
#[test]
fn core_namespaces_and_errors() {
    with_board("", Pace::Lockstep, Framing::WithDataChecksum, |client| {
        let ping = client.ping().unwrap();
        assert!(
            ping.upstream
                && ping.method == Method::Post
                && ping.mac == pneubench_board::DEFAULT_MAC
        );
        assert_eq!(
            client.namespaces().unwrap(),
            ["bcs.core.*;0.3;;", "bcs.rpc.*;0.3;;", "pnb.bench.*;0.3;;"]
        );
        let rpc = client.call(Method::Get, b"_rpc", &[2, 0]).unwrap();
        assert_eq!(&rpc.args()[..3], &[2, 0, 27]);
        assert_eq!(&rpc.args()[3..7], b"info");
        assert_eq!(rpc.id, 1, "answered by namespace 1");
        let args = client.call(Method::Get, b"args", &[2, 3]).unwrap();
        // schm: POST [I08 axis, I08 scheme] -> POST [I08 axis, I08 scheme]
        assert_eq!(args.args(), &[2, 3, 0x20, 2, 8, 8, 0x20, 2, 8, 8]);
        let refused = |r: Result<_, HostError>| match r {
            Err(HostError::Refused { zone, section, .. }) => (zone, section),
            other => panic!("not refused: {other:?}"),
        };
        assert_eq!(refused(client.call(Method::Get, b"nope", &[])), (0, 0x00));
        assert_eq!(
            refused(client.call(Method::Post, b"_png", &[])),
            (0, 0x00),
            "_png has no POST"
        );
        assert_eq!(refused(client.call(Method::Get, b"_nms", &[9])), (0, 0x05));
        assert_eq!(
            refused(client.call(Method::Get, b"_nms", &[0, 0])),
            (0, 0x04)
        );
        assert_eq!(
            refused(client.call(Method::Get, b"_rpc", &[7, 0])),
            (0, 0x09)
        );
        assert_eq!(
            refused(client.call(Method::Get, b"_rpc", &[0, 9])),
            (0, 0x0a)
        );
        assert_eq!(
            refused(client.call(Method::Other(0x55), b"_png", &[])),
            (0, 0x7f)
        );
        assert_eq!(
            refused(client.call(Method::Post, b"schm", &[0, 9])),
            (0x50, 2)
        );
        assert_eq!(
            refused(client.call(Method::Post, b"gain", &[0, 1, 2])),
            (0x50, 1)
        );
        // Over-long arguments are refused too.
        assert_eq!(
            refused(client.call(Method::Post, b"schm", &[0, 1, 0])),
            (0x50, 1)
        );
        // Only axis 0 exists.
        assert_eq!(
            refused(client.call(Method::Post, b"schm", &[1, 1])),
            (0x50, 6)
        );
        // Running: configuration is refused until stopped.
        client.start(0).unwrap();
        assert_eq!(
            refused(client.call(Method::Post, b"schm", &[0, 1])),
            (0x50, 3)
        );
        client.abort().unwrap();
        let status = client.status(0).unwrap();
        assert_eq!(
            (status.state, status.fault),
            (AxisState::Fault, FaultCode::Aborted)
        );
        assert_eq!(refused(client.call(Method::Post, b"strt", &[0])), (0x50, 4));
        client.clear_fault(0).unwrap();
        assert_eq!(client.status(0).unwrap().state, AxisState::Idle);
    });
}

/// A point list longer than one frame goes in chunks of 31 and is followed (positions in
/// whole micrometres, as the wire carries them).
#[test]
fn point_list_in_chunks() {
    let mut text = String::from("[trajectory]\nkind = \"points\"\n");
    for i in 0..=80 {
        text += &format!(
            "[[trajectory.points]]\nt_s = {}\nposition_mm = {}\n",
            i as f64 * 0.02,
            ((20.0 + (i as f64 * 0.1).sin() * 5.0) * 1000.0).round() / 1000.0
        );
    }
    text += "[run]\nduration_s = 1.5\n";
    let e = experiment(&text);
    let run = with_board("", Pace::Lockstep, Framing::WithDataChecksum, |client| {
        pneubench_host::run(
            client,
            &e.resolved(),
            Streaming::Asynchronous { decimation: 1 },
        )
        .unwrap()
    });
    let simulated = e.simulate();
    assert_eq!(run.lost, 0);
    for (host, sim) in run.trace.rows.iter().zip(&simulated.trace.rows) {
        assert!((host.x_ref_m - sim.x_ref_m).abs() < 1e-6);
        assert_eq!(host.encoder_counts, sim.encoder_counts);
    }
}

/// No board: a clear error after the retries, never a hang.
#[test]
fn no_board_answers() {
    let (host_end, _silent) = pneubench_link::memory_pair();
    let mut client = Client::new(host_end, Framing::WithDataChecksum);
    client.timeout = std::time::Duration::from_millis(20);
    let message = client.ping().unwrap_err().to_string();
    assert!(
        message.contains("no reply to `_png`") && message.contains("3 attempts"),
        "{message}"
    );
}

/// Garbage on the link is skipped; the next good reply still arrives.
#[test]
fn garbage_then_reply() {
    use std::io::Write;
    let (host_end, mut board_end) = pneubench_link::memory_pair();
    let mut client = Client::new(host_end, Framing::WithDataChecksum);
    let responder = std::thread::spawn(move || {
        let mut reply = pneubench_protocol::Frame::new([1; 6], Method::Post, *b"_png");
        reply.upstream = true;
        let mut bytes = [0u8; 64];
        let n = reply.encode(Framing::WithDataChecksum, &mut bytes).unwrap();
        board_end
            .write_all(&[0xff, 0x03, 0x00, 0x12, 0x03, 0x03, 0x77])
            .unwrap();
        board_end.write_all(&bytes[..n]).unwrap();
        board_end
    });
    assert_eq!(client.ping().unwrap().mac, [1; 6]);
    assert!(client.parser_stats().skipped_bytes > 0);
    drop(responder.join().unwrap());
}
