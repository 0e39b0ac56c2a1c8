//! The typed host against the emulated board, in lockstep over an in-memory link: runs repeat
//! (reset), a run that a fault ends names it and counts nothing after it as lost, the law's
//! model comes from the board when asked, and the host's receive queue is bounded.

mod common;

use pneubench_board::{Emulator, Pace};
use pneubench_core::pressure_loop::PressureLoop;
use pneubench_core::supervisor::FaultCode;
use pneubench_host::{Client, ModelSource, RunOptions, Streaming};
use pneubench_protocol::{AxisState, Framing};
use pneubench_sim::{Config, Experiment};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

fn experiment(text: &str) -> Experiment {
    Experiment::from_config(&Config::from_toml_str(text, "<test>").unwrap(), "<test>").unwrap()
}

fn with_board<T>(
    board_config: &str,
    f: impl FnOnce(&mut Client<pneubench_link::MemoryLink>) -> T,
) -> T {
    let (host_end, mut board_end) = pneubench_link::memory_pair();
    let stop = Arc::new(AtomicBool::new(false));
    let mut emulator = Emulator::new(
        &experiment(board_config),
        Framing::WithDataChecksum,
        Pace::Lockstep,
    );
    let board = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || emulator.serve(&mut board_end, &stop))
    };
    let mut client = Client::new(host_end, Framing::WithDataChecksum);
    // An in-memory link loses nothing: wait long rather than resend on a stalled machine.
    client.timeout = std::time::Duration::from_secs(10);
    let out = f(&mut client);
    stop.store(true, Ordering::Relaxed);
    drop(client);
    board.join().unwrap().unwrap();
    out
}

const STEP: &str =
    "[controller]\nscheme = \"smc2\"\n[trajectory]\ntarget_mm = 38.1\n[run]\nduration_s = 0.6\n";

/// Two runs of one config on one board give the same trace, because each starts with a reset;
/// without it the second starts where the first ended.
#[test]
fn board_runs_repeat() {
    let e = experiment(STEP);
    let streaming = Streaming::Asynchronous { decimation: 1 };
    let (first, second, unreset) = with_board("", |client| {
        let first = pneubench_host::run(client, &e.resolved(), streaming).unwrap();
        let second = pneubench_host::run(client, &e.resolved(), streaming).unwrap();
        let options = RunOptions {
            reset: false,
            ..RunOptions::new(streaming)
        };
        let unreset = pneubench_host::run_with(client, &e.resolved(), &options).unwrap();
        (first, second, unreset)
    });
    assert_eq!(first.trace, second.trace);
    assert_eq!(first.lost, 0);
    let start = |run: &pneubench_host::HostRun| run.trace.rows[0].encoder_counts;
    assert_ne!(
        start(&first),
        start(&unreset),
        "without a reset the run starts where the last ended"
    );
}

/// A fault ends the run: named, timed, and what the board streams after it is not lost.
#[test]
fn a_fault_is_named_and_nothing_after_it_is_lost() {
    let board = "[plant]\nencoder_counts_per_inch = 2000\n[[faults]]\nkind = \"encoder_jump\"\nstart_s = 0.1\ncounts = 500\n";
    let e = experiment(STEP);
    let run = with_board(board, |client| {
        let run = pneubench_host::run(
            client,
            &e.resolved(),
            Streaming::Asynchronous { decimation: 1 },
        )
        .unwrap();
        let status = client.status(0).unwrap();
        assert_eq!(
            (status.state, status.fault),
            (AxisState::Fault, FaultCode::EncoderJump)
        );
        assert_eq!(status.fault_tick, run.fault.map(|f| f.tick));
        // A latched fault: a clear error before anything runs, and `rset` refused.
        let message = pneubench_host::run(client, &e.resolved(), Streaming::Synchronous)
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("encoder_jump") && message.contains("clear"),
            "{message}"
        );
        assert!(client.reset(0).is_err());
        assert_eq!(
            client.clear_latched_fault(0).unwrap(),
            Some(FaultCode::EncoderJump)
        );
        client.reset(0).unwrap();
        run
    });
    let fault = run.fault.expect("the run faulted");
    assert_eq!(fault.code, FaultCode::EncoderJump);
    let t = run.fault_time_s().unwrap();
    assert!((0.1..0.2).contains(&t), "fault at {t} s");
    assert_eq!(run.lost, 0, "samples after the fault are not lost");
    assert_eq!(run.trace.rows.len() as u32, fault.tick + 1);
    assert_eq!(
        run.trace.rows.last().unwrap().fault_code,
        FaultCode::EncoderJump as u8
    );
}

/// The law's default model is the board's; a run can take it instead of the config's.
#[test]
fn the_model_from_the_board() {
    let board = "[controller]\nmodel_mass_kg = 0.5\nmodel_viscous_friction_ns_per_m = 30\nmodel_coulomb_friction_n = 1.5\n";
    let e = experiment(STEP);
    let (default, run) = with_board(board, |client| {
        let default = client.default_model(0).unwrap();
        let options = RunOptions {
            model: ModelSource::Board,
            ..RunOptions::new(Streaming::Synchronous)
        };
        (
            default,
            pneubench_host::run_with(client, &e.resolved(), &options).unwrap(),
        )
    });
    assert_eq!(
        (
            default.mass_kg,
            default.viscous_friction_ns_per_m,
            default.coulomb_friction_n
        ),
        (0.5, 30.0, 1.5)
    );
    assert_eq!(run.model, default);
    assert_ne!(e.law.model, default);
}

/// Typed setters reach the board; refusals name the error in words.
#[test]
fn typed_requests_and_refusals() {
    with_board("", |client| {
        let info = client.info(0).unwrap();
        assert_eq!((info.axis, info.axes, info.buffer_points), (0, 1, 256));
        let message = client.info(1).unwrap_err().to_string();
        assert!(message.contains("no such axis"), "{message}");
        client.abort().unwrap();
        let message = client.start(0).unwrap_err().to_string();
        assert!(message.contains("a fault is latched"), "{message}");
        assert_eq!(
            client.clear_latched_fault(0).unwrap(),
            Some(FaultCode::Aborted)
        );
        assert_eq!(client.clear_latched_fault(0).unwrap(), None);
    });
}

/// A host that does not read for a while keeps at most its queue's capacity, and counts the
/// rest as dropped.
#[test]
fn the_receive_queue_is_bounded() {
    with_board("", |client| {
        client.async_capacity = 50;
        client
            .set_stream(pneubench_protocol::StreamMode::Asynchronous, 1)
            .unwrap();
        client.start(0).unwrap();
        // Synchronous calls while the board streams: the samples pile up in the queue.
        std::thread::sleep(std::time::Duration::from_millis(100));
        client.status(0).unwrap();
        client.stop(0).unwrap();
        assert!(client.dropped_async() > 0, "nothing dropped");
        let mut kept = 0;
        while client
            .next_sample(std::time::Duration::from_millis(50))
            .unwrap()
            .is_some()
        {
            kept += 1;
        }
        // The queue held at most 50 (and the board may send a last few after the stop).
        assert!(kept <= 50 + 5, "{kept} kept");
    });
}

mod cli {
    use std::io::{BufRead, BufReader};
    use std::process::{Child, Command, Stdio};

    struct Board(Child);

    impl Drop for Board {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }

    fn host(url: &str, args: &[&str]) -> (bool, String, String) {
        let output = Command::new(env!("CARGO_BIN_EXE_pneubench"))
            .args(["host", "--connect", url, "--timeout-ms", "5000"])
            .args(args)
            .output()
            .unwrap();
        (
            output.status.success(),
            String::from_utf8_lossy(&output.stdout).into_owned(),
            String::from_utf8_lossy(&output.stderr).into_owned(),
        )
    }

    /// `host run` of a config of `text` written into `dir`, its output in `dir/run`.
    fn host_run(
        url: &str,
        dir: &std::path::Path,
        text: &str,
    ) -> (bool, String, String, std::path::PathBuf) {
        let config = dir.join("config.toml");
        std::fs::write(&config, text).unwrap();
        let out_dir = dir.join("run");
        let (ok, out, err) = host(
            url,
            &[
                "run",
                config.to_str().unwrap(),
                "--out",
                out_dir.to_str().unwrap(),
            ],
        );
        (ok, out, err, out_dir)
    }

    fn board(args: &[&str]) -> (Board, String) {
        let mut child = Command::new(env!("CARGO_BIN_EXE_pneubench"))
            .arg("board")
            .args(args)
            .stdout(Stdio::piped())
            .spawn()
            .expect("board starts");
        let mut first = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut first)
            .unwrap();
        let url = first
            .trim()
            .strip_prefix("listening on ")
            .unwrap()
            .to_string();
        (Board(child), url)
    }

    /// A run that a fault ends says so on the terminal: name, code, meaning, time, what the
    /// supervisor did; nothing streamed after it is lost; `status` names it with its time.
    #[test]
    fn host_run_names_the_fault() {
        let dir = std::env::temp_dir().join(format!("pneubench-host-fault-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let board_config = dir.join("board.toml");
        std::fs::write(
            &board_config,
            "[plant]\nencoder_counts_per_inch = 2000\n[[faults]]\nkind = \"encoder_jump\"\nstart_s = 0.1\ncounts = 500\n",
        )
        .unwrap();
        let (_board, url) = board(&[
            "--config",
            board_config.to_str().unwrap(),
            "--listen",
            "127.0.0.1:0",
            "--pace",
            "lockstep",
        ]);
        let (ok, out, err, _) = host_run(
            &url,
            &dir,
            "[trajectory]\ntarget_mm = 38.1\n[run]\nduration_s = 1.0\n",
        );
        assert!(ok, "{err}");
        assert!(
            err.contains("fault encoder_jump (5): the encoder jumped")
                && err.contains("vented both valves and engaged the rod lock")
                && err.contains(" at 0.1"),
            "{err}"
        );
        assert!(
            out.contains("(0 lost") && out.contains("ended by fault encoder_jump"),
            "{out}"
        );
        let (ok, out, _) = host(&url, &["status"]);
        assert!(
            ok && out.contains("fault encoder_jump (5)") && out.contains("(0.1"),
            "{out}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `host status`, `abort`, `reset`, `clear`, `stop` and `run` on a board process, with
    /// faults in words and a warning for a `[plant]` the board does not have.
    #[test]
    fn host_commands_on_a_board() {
        let mut child = Command::new(env!("CARGO_BIN_EXE_pneubench"))
            .args(["board", "--listen", "127.0.0.1:0"])
            .stdout(Stdio::piped())
            .spawn()
            .expect("board starts");
        let mut first = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut first)
            .unwrap();
        let _board = Board(child);
        let url = first
            .trim()
            .strip_prefix("listening on ")
            .unwrap()
            .to_string();

        let (ok, out, _) = host(&url, &["status"]);
        assert!(
            ok && out.contains("state idle") && out.contains("no fault"),
            "{out}"
        );
        let (ok, out, _) = host(&url, &["abort"]);
        assert!(ok && out.contains("aborted"), "{out}");
        let (ok, out, _) = host(&url, &["status"]);
        assert!(
            ok && out.contains("state fault")
                && out.contains("fault aborted (1): the host sent `abrt`"),
            "{out}"
        );
        let (ok, _, err) = host(&url, &["reset"]);
        assert!(!ok && err.contains("a fault is latched"), "{err}");
        let (ok, out, _) = host(&url, &["clear"]);
        assert!(ok && out.contains("cleared fault aborted"), "{out}");
        let (ok, out, _) = host(&url, &["clear"]);
        assert!(ok && out.contains("no fault was latched"), "{out}");
        let (ok, out, _) = host(&url, &["reset"]);
        assert!(ok && out.contains("reset"), "{out}");
        let (ok, out, _) = host(&url, &["stop"]);
        assert!(ok && out.contains("stopped"), "{out}");

        let dir = std::env::temp_dir().join(format!("pneubench-host-cmds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let config = dir.join("with_plant.toml");
        std::fs::write(
            &config,
            "[plant]\nadded_mass_kg = 0.2\n[trajectory]\ntarget_mm = 10\n[run]\nduration_s = 0.3\n",
        )
        .unwrap();
        let out_dir = dir.join("run");
        let (ok, out, err) = host(
            &url,
            &[
                "run",
                config.to_str().unwrap(),
                "--out",
                out_dir.to_str().unwrap(),
            ],
        );
        assert!(ok, "{err}");
        assert!(err.contains("warning") && err.contains("[plant]"), "{err}");
        // No model_* keys: the law's model is the board's default.
        assert!(out.contains("law model: mass"), "{out}");
        assert!(out.contains("301 samples (0 lost"), "{out}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `host run` of a config with `bias_pressure_pa` on a board process: the run goes
    /// through (`bias` over TCP), both chambers stay at or above the least pressure, and it
    /// settles as the simulation does.
    #[test]
    fn host_runs_a_bias_pressure_on_a_board_process() {
        let dir = std::env::temp_dir().join(format!("pneubench-host-bias-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (_board, url) = board(&["--listen", "127.0.0.1:0", "--pace", "lockstep"]);
        let text = "[controller]\nscheme = \"dsmc\"\nbias_pressure_pa = 100000.0\n[trajectory]\ntarget_mm = 38.1\n[run]\nduration_s = 1.0\n";
        let (ok, out, err, out_dir) = host_run(&url, &dir, text);
        assert!(ok, "{err}");
        assert!(out.contains("(0 lost"), "{out}");
        let trace = std::fs::read_to_string(out_dir.join("trace.csv")).unwrap();
        let mut lines = trace.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
        let (p1, p2, counts) = (
            column("p1_cmd_pa"),
            column("p2_cmd_pa"),
            column("encoder_counts"),
        );
        let rows: Vec<Vec<f64>> = lines
            .map(|l| {
                l.split(',')
                    .map(|v| v.parse().unwrap_or(f64::NAN))
                    .collect()
            })
            .collect();
        assert_eq!(rows.len(), 1001);
        // The first tick starts from rest before the law runs; from then on both are biased.
        for row in &rows[1..] {
            assert!(row[p1] >= 19_999.0 && row[p2] >= 19_999.0, "{row:?}");
        }
        let simulated = pneubench_sim::Experiment::from_config(
            &pneubench_sim::Config::from_toml_str(text, "<test>").unwrap(),
            "<test>",
        )
        .unwrap()
        .simulate();
        let last = simulated.trace.rows.last().unwrap().encoder_counts as f64;
        assert_eq!(rows.last().unwrap()[counts], last);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `host run` on a board process in lockstep of a predicting scheme (psmc, dsmc) whose
    /// predictor's valve lag and dead time differ from the board's default (20 ms, 30 ms), of
    /// PID with its own `kp` and `kd`, and of psmc and dsmc along the sine with a reference
    /// preview other than the default, and of dsmc and psmc with a move profile (dsmc with the
    /// mass estimate), and of dsmc with the robust recipe (landing, friction and dead-time
    /// estimates), and of PID over the cascaded pressure loop: the trace is the simulation's
    /// count for count (the predictor over `pred`, the gains over `lgan`, the preview over
    /// `prvw`, the move profile and the mass estimate over `mvpf`, the landing over `mvld`, the
    /// friction and dead-time estimates over `estm`, the pressure loop over `prlp`), and the
    /// keys matter (the simulation without them, or without any one of the recipe's landing,
    /// friction and dead-time keys, is another run). The runs share one board process: each
    /// run's `pred` puts the defaults back for the next, and its `prlp` turns the loop off for
    /// the run after PID's.
    #[test]
    fn host_runs_the_configs_predictor_and_linear_gains_on_a_board_process() {
        let dir = std::env::temp_dir().join(format!("pneubench-host-pred-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (_board, url) = board(&["--listen", "127.0.0.1:0", "--pace", "lockstep"]);
        let step = "[trajectory]\ntarget_mm = 38.1\n[run]\nduration_s = 0.6\n";
        // The sine of Table 5.14 under a preview other than the default 20 ms: over `prvw`.
        let sine = "[trajectory]\nkind = \"sine\"\n[run]\nduration_s = 1.0\n";
        let predictor = "model_valve_time_constant_s = 0.035\nmodel_valve_dead_time_s = 0.012\n";
        let preview = "reference_preview_s = 0.035\n";
        // The move profile and the mass estimate: over `mvpf`.
        let moves = "move_acceleration_mps2 = 20.0\nmove_speed_mps = 0.3\nmove_approach_m = 2.54e-5\nmass_estimate = true\nmeasured_force = true\n";
        // The robust recipe: its landing over `mvld`, the friction and dead-time estimates
        // over `estm` (the model's dead time 20 ms on the board's valve without one).
        let recipe = super::common::ROBUST_RECIPE;
        for (scheme, keys, tail) in [
            ("psmc", predictor, step),
            ("dsmc", predictor, step),
            ("pid", "kp = 2500.0\nkd = 80.0\n", step),
            ("psmc", preview, sine),
            ("dsmc", preview, sine),
            ("dsmc", moves, step),
            ("dsmc", recipe, step),
            ("pid", super::common::PRESSURE_LOOP, step),
            (
                "psmc",
                "move_acceleration_mps2 = 15.0\nmove_speed_mps = 0.25\n",
                step,
            ),
        ] {
            let text = format!("[controller]\nscheme = \"{scheme}\"\n{keys}{tail}");
            let plain = format!("[controller]\nscheme = \"{scheme}\"\n{tail}");
            let (ok, out, err, out_dir) = host_run(&url, &dir, &text);
            assert!(ok, "{scheme}: {err}");
            assert!(out.contains("(0 lost"), "{scheme}: {out}");
            let trace = std::fs::read_to_string(out_dir.join("trace.csv")).unwrap();
            let mut lines = trace.lines();
            let header: Vec<&str> = lines.next().unwrap().split(',').collect();
            let counts = header.iter().position(|h| *h == "encoder_counts").unwrap();
            let board: Vec<i64> = lines
                .map(|l| l.split(',').nth(counts).unwrap().parse().unwrap())
                .collect();
            let simulate = super::common::simulated_counts;
            let simulated = simulate(&text);
            assert_eq!(board.len(), simulated.len(), "{scheme}");
            for (k, (b, s)) in board.iter().zip(&simulated).enumerate() {
                assert_eq!(b, s, "{scheme}: tick {k}");
            }
            assert_ne!(
                simulated,
                simulate(&plain),
                "{scheme}: the keys change the run"
            );
            if keys == recipe {
                super::common::assert_the_recipes_new_keys_matter(&text, &simulated, scheme);
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// A bias pressure travels over Bowler (`bias`): the board's run is the simulation's, count
/// for count, with both chambers commanded at or above the least pressure all along; the
/// setting is idle only, and an unusable one is refused with the board's words. A plain run
/// after it turns the bias off again.
#[test]
fn a_bias_pressure_runs_on_the_board_as_simulated() {
    let biased = experiment(&STEP.replace(
        "scheme = \"smc2\"\n",
        "scheme = \"dsmc\"\nbias_pressure_pa = 100000.0\n",
    ));
    let plain = experiment(&STEP.replace("scheme = \"smc2\"\n", "scheme = \"dsmc\"\n"));
    let simulated = biased.simulate();
    let unbiased = plain.simulate();
    let min_pa = pneubench_core::bias::DEFAULT_MIN_PRESSURE_PA;
    with_board("", |client| {
        let run = pneubench_host::run(client, &biased.resolved(), Streaming::Synchronous).unwrap();
        assert_eq!(run.trace.rows.len(), simulated.trace.rows.len());
        for (host, sim) in run.trace.rows.iter().zip(&simulated.trace.rows) {
            assert_eq!(host.encoder_counts, sim.encoder_counts, "t = {}", sim.t_s);
            assert!(
                host.p1_cmd_pa >= min_pa - 1.0 && host.p2_cmd_pa >= min_pa - 1.0,
                "t = {}: {} {}",
                sim.t_s,
                host.p1_cmd_pa,
                host.p2_cmd_pa
            );
        }
        let vented = |rows: &[pneubench_experiment::TraceRow]| {
            rows.iter()
                .any(|r| r.p1_cmd_pa == 0.0 || r.p2_cmd_pa == 0.0)
        };
        assert!(
            vented(&unbiased.trace.rows),
            "the plain run vents a chamber"
        );
        let run = pneubench_host::run(client, &plain.resolved(), Streaming::Synchronous).unwrap();
        for (host, sim) in run.trace.rows.iter().zip(&unbiased.trace.rows) {
            assert_eq!(host.encoder_counts, sim.encoder_counts, "t = {}", sim.t_s);
        }
        let bias = pneubench_core::bias::BiasPressure {
            bias_pa: 100_000.0,
            min_pa,
        };
        // Least above bias: refused.
        let bad = pneubench_core::bias::BiasPressure {
            bias_pa: 10_000.0,
            min_pa,
        };
        let message = client.set_bias(0, Some(&bad)).unwrap_err().to_string();
        assert!(message.contains("out of range"), "{message}");
        client.start(0).unwrap();
        let message = client.set_bias(0, Some(&bias)).unwrap_err().to_string();
        assert!(message.contains("not while running"), "{message}");
        client.stop(0).unwrap();
        client.set_bias(0, Some(&bias)).unwrap();
        client.set_bias(0, None).unwrap();
    });
}

/// The cascaded pressure loop travels over Bowler (`prlp`): PID over it on the board is the
/// simulation's run count for count, and another run than PID without it; a plain run after it
/// turns the loop off again (the simulation's plain run, count for count). The setting is idle
/// only, and one outside the config's limits is refused with the board's words.
#[test]
fn a_pressure_loop_runs_on_the_board_as_simulated() {
    let pid = STEP.replace("scheme = \"smc2\"\n", "scheme = \"pid\"\n");
    let cascaded = experiment(&pid.replace(
        "scheme = \"pid\"\n",
        &format!("scheme = \"pid\"\n{}", common::PRESSURE_LOOP),
    ));
    let plain = experiment(&pid);
    assert!(cascaded.pressure_loop.is_some() && plain.pressure_loop.is_none());
    let simulated = cascaded.simulate();
    let uncascaded = plain.simulate();
    let counts = |rows: &[pneubench_experiment::TraceRow]| -> Vec<i64> {
        rows.iter().map(|r| r.encoder_counts).collect()
    };
    assert_ne!(
        counts(&simulated.trace.rows),
        counts(&uncascaded.trace.rows),
        "the loop changes the run"
    );
    with_board("", |client| {
        for (e, sim) in [(&cascaded, &simulated), (&plain, &uncascaded)] {
            let run = pneubench_host::run(client, &e.resolved(), Streaming::Synchronous).unwrap();
            assert_eq!(counts(&run.trace.rows), counts(&sim.trace.rows));
        }
        let refusal = |client: &mut Client<_>, l: PressureLoop| {
            client
                .set_pressure_loop(0, Some(&l))
                .unwrap_err()
                .to_string()
        };
        let good = PressureLoop::new(1.0, 50.0);
        for bad in [
            PressureLoop::new(100.001, 0.0),
            PressureLoop::new(1.0, 10_000.001),
            PressureLoop::new(-0.001, 0.0),
        ] {
            let message = refusal(client, bad);
            assert!(message.contains("out of range"), "{bad:?}: {message}");
        }
        client.start(0).unwrap();
        let message = refusal(client, good);
        assert!(message.contains("not while running"), "{message}");
        client.stop(0).unwrap();
        client.set_pressure_loop(0, Some(&good)).unwrap();
        client.set_pressure_loop(0, None).unwrap();
    });
}

/// The new velocity estimators travel over Bowler (`vest` 3, 4 and 5): in lockstep the
/// board's run is the simulation's, count for count, for a thesis scheme (the estimator's
/// velocity) and for the discrete-time scheme (the predictor started from the estimator's
/// state). Edge timing reads the emulated rig's capture timer on the board's side.
#[test]
fn the_new_estimators_run_on_the_board_as_simulated() {
    for estimator in [
        "velocity_estimator = \"levant\"\nvelocity_lipschitz_m_per_s3 = 2000.0\n",
        "velocity_estimator = \"observer\"\nobserver_bandwidth_rad_s = 80.0\n",
        "velocity_estimator = \"edge_timing\"\nvelocity_edge_timeout_s = 0.02\n",
    ] {
        for scheme in ["smc2", "dsmc"] {
            let e = experiment(&STEP.replace(
                "scheme = \"smc2\"\n",
                &format!("scheme = \"{scheme}\"\n{estimator}"),
            ));
            let difference = experiment(
                &STEP.replace("scheme = \"smc2\"\n", &format!("scheme = \"{scheme}\"\n")),
            )
            .simulate();
            let simulated = e.simulate();
            let run = with_board("", |client| {
                pneubench_host::run(client, &e.resolved(), Streaming::Synchronous).unwrap()
            });
            assert_eq!(run.trace.rows.len(), simulated.trace.rows.len());
            for (host, sim) in run.trace.rows.iter().zip(&simulated.trace.rows) {
                // Velocity travels in micrometres per second.
                assert_eq!(
                    host.encoder_counts, sim.encoder_counts,
                    "{scheme} {estimator}: t = {}",
                    sim.t_s
                );
                assert!(
                    (host.v_est_mps - sim.v_est_mps).abs() <= 1e-6,
                    "{scheme} {estimator}: t = {}",
                    sim.t_s
                );
            }
            // The estimator is in use: the run is not the difference's.
            assert!(
                simulated
                    .trace
                    .rows
                    .iter()
                    .zip(&difference.trace.rows)
                    .any(|(a, b)| a.v_est_mps != b.v_est_mps),
                "{scheme} {estimator}"
            );
        }
    }
}
