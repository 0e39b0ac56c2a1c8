//! A board of several axes: one loop ticks every axis, requests are routed by their axis
//! index, a fault on one axis stops and locks the others in the same period, and each axis's
//! run equals `simulate` of its own experiment, sample for sample.

use pneubench_board::config::board_experiments;
use pneubench_board::{Emulator, Pace};
use pneubench_core::supervisor::FaultCode;
use pneubench_host::{Client, HostError, RunOptions, Streaming};
use pneubench_protocol::{Framing, WireError};
use pneubench_sim::Experiment;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Three axes: different loads, laws and targets; axis 1 holds still at its start.
const STAGE: &str = "[run]\nduration_s = 1.0\n[trajectory]\ninitial_position_mm = 20.0\n\
    [[axes]]\n[axes.trajectory]\ntarget_mm = 45.0\n\
    [[axes]]\n[axes.trajectory]\ntarget_mm = 20.0\n[axes.plant]\nadded_mass_kg = 0.05\n\
    [[axes]]\n[axes.controller]\nscheme = \"smc1\"\n[axes.trajectory]\ntarget_mm = 10.0\n[axes.plant]\nadded_mass_kg = 0.1\n";

fn with_board<T>(
    experiments: &[Experiment],
    pace: Pace,
    f: impl FnOnce(&mut Client<pneubench_link::MemoryLink>) -> T,
) -> (T, Emulator) {
    let (host_end, mut board_end) = pneubench_link::memory_pair();
    let stop = Arc::new(AtomicBool::new(false));
    let refs: Vec<&Experiment> = experiments.iter().collect();
    let mut emulator = Emulator::with_axes(&refs, Framing::WithDataChecksum, pace).unwrap();
    let board = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            emulator.serve(&mut board_end, &stop).unwrap();
            emulator
        })
    };
    let mut client = Client::new(host_end, Framing::WithDataChecksum);
    client.timeout = std::time::Duration::from_secs(10);
    let out = f(&mut client);
    stop.store(true, Ordering::Relaxed);
    drop(client);
    (out, board.join().unwrap())
}

#[test]
fn each_axis_runs_as_simulate_runs_it_in_one_tick() {
    let experiments = board_experiments(STAGE, "<stage>").unwrap();
    assert_eq!(experiments.len(), 3);
    let resolved: Vec<_> = experiments.iter().map(Experiment::resolved).collect();
    for streaming in [
        Streaming::Synchronous,
        Streaming::Asynchronous { decimation: 1 },
    ] {
        let (run, board) = with_board(&experiments, Pace::Lockstep, |client| {
            pneubench_host::run_axes(client, &resolved, &RunOptions::new(streaming)).unwrap()
        });
        assert_eq!(run.axes.len(), 3);
        assert_eq!(run.fault_axis, None);
        for (axis, (host, experiment)) in run.axes.iter().zip(&experiments).enumerate() {
            let simulated = experiment.simulate();
            assert_eq!(
                (host.lost, host.duplicated, host.reordered),
                (0, 0, 0),
                "axis {axis}, {streaming:?}: {} rows, from t = {:?} to {:?}",
                host.trace.rows.len(),
                host.trace.rows.first().map(|r| r.t_s),
                host.trace.rows.last().map(|r| r.t_s)
            );
            assert_eq!(
                host.trace.rows.len(),
                simulated.trace.rows.len(),
                "axis {axis}"
            );
            for (h, s) in host.trace.rows.iter().zip(&simulated.trace.rows) {
                assert_eq!(
                    h.encoder_counts, s.encoder_counts,
                    "axis {axis}, t = {}",
                    s.t_s
                );
                assert!((h.u_n - s.u_n).abs() < 1e-6, "axis {axis}, t = {}", s.t_s);
            }
            let (h, s) = (&host.metrics, &simulated.metrics);
            assert_eq!(h.time_to_band_s.is_some(), s.time_to_band_s.is_some());
            assert!((h.sse_mm.unwrap() - s.sse_mm.unwrap()).abs() < 1e-9);
            // Every axis ticked in every period.
            let (_, rig) = board.axis(axis).unwrap();
            assert!(rig.plant().state().position_m > 0.0);
        }
        // Axis 0 moved up, axis 2 down, axis 1 stayed: they are different rigs.
        let end = |a: usize| run.axes[a].trace.rows.last().unwrap().x_m * 1e3;
        println!(
            "{streaming:?}: axes end at {:.3}, {:.3}, {:.3} mm",
            end(0),
            end(1),
            end(2)
        );
        assert!((end(0) - 45.0).abs() < 0.2 && (end(1) - 20.0).abs() < 0.2);
        assert!((end(2) - 10.0).abs() < 0.2);
    }
}

#[test]
fn requests_are_routed_by_axis_and_unknown_axes_refused() {
    let experiments = board_experiments(STAGE, "<stage>").unwrap();
    let ((), _) = with_board(&experiments, Pace::Lockstep, |client| {
        for axis in 0..3 {
            let info = client.info(axis).unwrap();
            assert_eq!((info.axis, info.axes), (axis, 3));
        }
        for axis in [3u8, 4, 254] {
            // (255 is every axis to `strt`: its own test is below.)
            for result in [
                client.info(axis).map(|_| ()),
                client.start(axis),
                client.sample(axis).map(|_| ()),
                client.set_lock(axis, true),
            ] {
                match result {
                    Err(HostError::Refused { error, .. }) => {
                        assert_eq!(error, WireError::NoSuchAxis)
                    }
                    other => panic!("axis {axis}: {other:?}"),
                }
            }
        }
        // The default models differ with the loads: each axis answers from its own firmware.
        let m1 = client.default_model(1).unwrap();
        let m2 = client.default_model(2).unwrap();
        assert!(m2.mass_kg > m1.mass_kg, "{m1:?} {m2:?}");
        // `rate` is refused while any axis runs, and accepted for all once they are idle.
        client.start(2).unwrap();
        match client.set_rate_hz(500.0) {
            Err(HostError::Refused { error, .. }) => assert_eq!(error, WireError::Busy),
            other => panic!("{other:?}"),
        }
        client.stop(2).unwrap();
        client.set_rate_hz(500.0).unwrap();
        for axis in 0..3 {
            assert_eq!(client.info(axis).unwrap().period_s(), Some(2e-3));
        }
    });
}

#[test]
fn a_start_of_every_axis_starts_all_in_one_period_or_none() {
    let experiments = board_experiments(STAGE, "<stage>").unwrap();
    let ((), board) = with_board(&experiments, Pace::Lockstep, |client| {
        // Axis 1 already runs: the start of every axis is refused with its `Busy`, and the
        // axes it had started before axis 1 stop again.
        client.start(1).unwrap();
        match client.start(pneubench_protocol::EVERY_AXIS) {
            Err(HostError::Refused { error, .. }) => assert_eq!(error, WireError::Busy),
            other => panic!("{other:?}"),
        }
        for axis in [0u8, 2] {
            let status = client.status(axis).unwrap();
            assert_ne!(
                status.state,
                pneubench_protocol::AxisState::Running,
                "axis {axis}"
            );
        }
        client.stop(1).unwrap();
        // Idle, every axis starts, and all are on tick 0 of the same period.
        client.start(pneubench_protocol::EVERY_AXIS).unwrap();
        let ticks: Vec<_> = (0..3).map(|a| client.status(a).unwrap()).collect();
        for status in &ticks {
            assert_eq!(status.state, pneubench_protocol::AxisState::Running);
            assert_eq!(status.tick, ticks[0].tick);
        }
        client.stop(pneubench_protocol::EVERY_AXIS).unwrap_err();
        for axis in 0..3 {
            client.stop(axis).unwrap();
        }
    });
    for axis in 0..3 {
        assert!(!board.axis(axis).unwrap().0.board.is_running());
    }
}

#[test]
fn a_fault_on_one_axis_stops_and_locks_every_axis_in_the_same_period() {
    // Axis 2 loses its supply at 0.3 s.
    let text = STAGE.to_string() + "[[axes.faults]]\nkind = \"supply_loss\"\nstart_s = 0.3\n";
    let experiments = board_experiments(&text, "<stage>").unwrap();
    assert!(experiments[0].faults.is_empty() && experiments[2].faults.len() == 1);
    let resolved: Vec<_> = experiments.iter().map(Experiment::resolved).collect();
    let ((run, latched), board) = with_board(&experiments, Pace::Lockstep, |client| {
        let run =
            pneubench_host::run_axes(client, &resolved, &RunOptions::new(Streaming::Synchronous))
                .unwrap();
        // The board settles and locks on its own after the run (free-running in lockstep,
        // at its own pace): wait for every axis's lock rather than race it.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        for axis in 0..3u8 {
            while client.sample(axis).unwrap().status & pneubench_core::board::status::LOCKED == 0 {
                assert!(
                    std::time::Instant::now() < deadline,
                    "axis {axis}: never locked"
                );
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        }
        (run, client.status(2).unwrap().fault_tick.unwrap())
    });
    assert_eq!(run.fault_axis, Some(2));
    let fault = run.axes[2].fault.unwrap();
    assert_eq!(fault.code, FaultCode::SupplyLoss);
    println!(
        "supply_loss on axis 2 latched at tick {latched} (first faulted sample: tick {})",
        fault.tick
    );
    let tick_of = |axis: usize| {
        let run = &run.axes[axis];
        (run.trace.rows.last().unwrap().t_s / run.period_s).round() as u32
    };
    // Axis 0's sample of the tick that latched it is its last running one: that tick stopped it.
    assert_eq!(tick_of(0), latched);
    for axis in 0..3 {
        let (firmware, _) = board.axis(axis).unwrap();
        assert!(!firmware.board.is_running(), "axis {axis} still runs");
        let last = firmware.last_sample();
        assert!(
            last.status & pneubench_core::board::status::LOCKED != 0,
            "axis {axis}: not locked"
        );
        assert!(tick_of(axis) <= fault.tick, "axis {axis}");
    }
    assert_eq!(
        board.axis(0).unwrap().0.board.supervisor.fault(),
        FaultCode::None
    );
}

#[test]
fn bad_board_configs_are_named() {
    let error = |text: &str| board_experiments(text, "b.toml").unwrap_err().to_string();
    let e = error("[[axes]]\n[[axes]]\n[[axes]]\n[[axes]]\n[[axes]]\n");
    assert!(e.contains("b.toml") && e.contains("1 to 4 axes"), "{e}");
    let e = error("[[axes]]\n[[axes]]\n[axes.run]\ncontrol_rate_hz = 500\n");
    assert!(
        e.contains("axis 1") && e.contains("control_rate_hz") && e.contains("1000"),
        "{e}"
    );
    let e = error("[[axes]]\nname = \"x\"\n");
    assert!(
        e.contains("axis 0") && e.contains("unknown key `name`"),
        "{e}"
    );
    let e = error("[[axes]]\n[axes.plant]\nstroke = 1\n");
    assert!(e.contains("axis 0") && e.contains("stroke"), "{e}");
    let e = error("axes = 2\n");
    assert!(e.contains("array of tables"), "{e}");
    // Without [[axes]]: the one-axis board as before.
    assert_eq!(board_experiments("", "b.toml").unwrap().len(), 1);
    assert!(Emulator::with_axes(&[], Framing::WithDataChecksum, Pace::Lockstep).is_err());
}
