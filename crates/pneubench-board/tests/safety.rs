//! The board keeps ticking and keeps its safety with or without a client: the watchdog on a
//! dropped link, the request budget, one controlling client, the physics at the board's rate,
//! and runs that repeat after a reset of the rig.

use pneubench_board::{BUSY_MESSAGE, Emulator, LinkSource, Pace, REQUEST_BUDGET, ResetError};
use pneubench_core::rng::PortableRng;
use pneubench_core::supervisor::FaultCode;
use pneubench_host::{Client, RunOptions, Streaming};
use pneubench_link::{Link, MemoryLink, memory_pair};
use pneubench_protocol::{
    Framing, MAX_FRAME_LEN, Method, Parser, Request, StreamMode, WireTrajectory,
};
use pneubench_sim::{Config, Experiment};
use std::io::{Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

fn experiment(text: &str) -> Experiment {
    Experiment::from_config(&Config::from_toml_str(text, "<test>").unwrap(), "<test>").unwrap()
}

/// Clients arriving on a channel, as connections on a listener.
struct Queue(mpsc::Receiver<MemoryLink>);

impl LinkSource<'static> for Queue {
    fn accept(&mut self) -> std::io::Result<Option<Box<dyn Link>>> {
        Ok(self.0.try_recv().ok().map(|l| Box::new(l) as Box<dyn Link>))
    }
}

/// A running board and the way to connect to it.
struct Board {
    connect: mpsc::Sender<MemoryLink>,
    stop: Arc<AtomicBool>,
    thread: JoinHandle<Emulator>,
}

impl Board {
    fn start(mut emulator: Emulator) -> Self {
        let (connect, incoming) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || {
                emulator.run(&mut Queue(incoming), &stop).unwrap();
                emulator
            })
        };
        Self {
            connect,
            stop,
            thread,
        }
    }

    fn client(&self) -> Client<MemoryLink> {
        let (host, board) = memory_pair();
        self.connect.send(board).unwrap();
        let mut client = Client::new(host, Framing::WithDataChecksum);
        // An in-memory link loses nothing: wait long rather than resend on a stalled machine.
        client.timeout = Duration::from_secs(10);
        client
    }

    fn raw(&self) -> MemoryLink {
        let (host, board) = memory_pair();
        self.connect.send(board).unwrap();
        host
    }

    fn stop(self) -> Emulator {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap()
    }
}

const WATCHDOG: &str = "[supervisor]\nwatchdog_s = 0.05\n[lock]\npresent = true\n\
    [trajectory]\ntarget_mm = 38.1\n[run]\nduration_s = 2.0\n";

/// The link dropped at a random tick of a run, 50 times (lockstep, synchronous streaming: each
/// `smpl` is a request and a tick): every time the watchdog latches within its bound of the
/// last request, the board goes on ticking with no host until the rod is at rest, and ends in
/// the safe state: valves vented, the lock engaged, the watchdog fault latched.
#[test]
fn link_dropped_at_a_random_tick_fifty_times() {
    let e = experiment(WATCHDOG);
    let watchdog_ticks = u64::from(e.supervisor.watchdog_ticks);
    let mut rng = PortableRng::seed_from_u64(19);
    for round in 0..50 {
        let drop_at = 1 + rng.next_u64() % 1500;
        let board = Board::start(Emulator::new(&e, Framing::WithDataChecksum, Pace::Lockstep));
        {
            let mut client = board.client();
            client.set_stream(StreamMode::Synchronous, 1).unwrap();
            let step = WireTrajectory::Step {
                initial_um: 0,
                target_um: 38_100,
                start_us: 0,
            };
            client.set_trajectory(0, step).unwrap();
            client.start(0).unwrap();
            for _ in 0..drop_at {
                client.sample(0).unwrap();
            }
        } // the link drops here
        // No request now (one would feed the watchdog): look at the board between stretches.
        let mut board = board;
        let start = Instant::now();
        let emulator = loop {
            std::thread::sleep(Duration::from_millis(10));
            let emulator = board.stop();
            let state = *emulator.rig.plant().state();
            if emulator.events().fault.is_some() && state.velocity_mps == 0.0 && state.lock_engaged
            {
                break emulator;
            }
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "round {round}, dropped at {drop_at}: {state:?} {:?} {:?}",
                emulator.events(),
                emulator.firmware.last_sample()
            );
            board = Board::start(emulator);
        };
        let events = emulator.events();
        let (code, at) = events.fault.expect("a fault latched");
        assert_eq!(
            code,
            FaultCode::Watchdog,
            "round {round}, dropped at {drop_at}"
        );
        // Requests after the drop (the status looks) come after the fault.
        assert!(
            at <= drop_at + watchdog_ticks + 1,
            "round {round}: dropped after tick {drop_at}, watchdog at {at}"
        );
        assert!(
            at >= drop_at + watchdog_ticks - 1,
            "round {round}: early at {at}"
        );
        assert!(events.ticks > at, "round {round}: no tick after the fault");
        let state = emulator.rig.plant().state();
        if drop_at > 200 {
            assert!(
                state.position_m > 0.03,
                "round {round}: the run did not move the rod"
            );
        }
        assert_eq!(state.velocity_mps, 0.0, "round {round}: still moving");
        assert!(state.lock_engaged, "round {round}: lock not engaged");
        let sample = emulator.firmware.last_sample();
        assert_eq!(sample.commanded_pa, [0.0, 0.0], "round {round}: not vented");
    }
}

/// In real time the loop ticks at its deadlines with no client at all, before and after one.
#[test]
fn realtime_board_ticks_without_a_client() {
    let e = experiment(WATCHDOG);
    let board = Board::start(Emulator::new(&e, Framing::WithDataChecksum, Pace::Realtime));
    std::thread::sleep(Duration::from_millis(100));
    {
        let mut client = board.client();
        client.start(0).unwrap();
    }
    // 50 periods of watchdog, then more: the board is looked at between stretches until the
    // fault and a tick after it are there (lateness on a loaded machine delays ticks; the
    // count of ticks is what the watchdog goes by).
    let mut board = board;
    let start = Instant::now();
    let emulator = loop {
        std::thread::sleep(Duration::from_millis(100));
        let emulator = board.stop();
        let events = emulator.events();
        if events.fault.is_some_and(|(_, at)| events.ticks > at) {
            break emulator;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no watchdog fault: {events:?}"
        );
        board = Board::start(emulator);
    };
    let events = emulator.events();
    let (code, at) = events.fault.expect("the watchdog fired");
    assert_eq!(code, FaultCode::Watchdog);
    let request = events.last_request_tick.unwrap();
    assert!(at - request <= u64::from(e.supervisor.watchdog_ticks) + 1);
    assert!(request > 0, "no tick before the client came");
    assert!(events.ticks > at, "no tick after the fault");
}

/// A flood of requests is answered within the per-period budget: between two streamed
/// samples (one per period) at most [`REQUEST_BUDGET`] replies, and every request answered.
#[test]
fn request_flood_is_served_within_the_budget() {
    let e = experiment("[run]\nduration_s = 5.0\n");
    let board = Board::start(Emulator::new(&e, Framing::WithDataChecksum, Pace::Lockstep));
    let mut link = board.raw();
    let frame = |request: Request| {
        let f = request.encode(pneubench_board::DEFAULT_MAC).unwrap();
        let mut bytes = [0u8; MAX_FRAME_LEN];
        let n = f.encode(Framing::WithDataChecksum, &mut bytes).unwrap();
        bytes[..n].to_vec()
    };
    let mut burst = frame(Request::SetStream {
        mode: StreamMode::Asynchronous,
        decimation: 1,
    });
    burst.extend(frame(Request::Start { axis: 0 }));
    const FLOOD: usize = 400;
    for _ in 0..FLOOD {
        burst.extend(frame(Request::Ping));
    }
    link.write_all(&burst).unwrap();
    let mut parser = Parser::new(Framing::WithDataChecksum);
    let (mut pongs, mut run, mut worst, mut samples) = (0, 0, 0, 0);
    let mut buf = [0u8; 4096];
    link.set_read_timeout(Duration::from_secs(5)).unwrap();
    while pongs < FLOOD {
        let n = link.read(&mut buf).unwrap();
        for &b in &buf[..n] {
            if let Some(f) = parser.push(b) {
                if &f.rpc == b"_png" {
                    pongs += 1;
                    run += 1;
                    worst = worst.max(run);
                } else if f.method == Method::Async {
                    samples += 1;
                    run = 0;
                }
            }
        }
    }
    drop(link);
    let emulator = board.stop();
    assert!(samples > FLOOD / REQUEST_BUDGET - 2, "{samples} samples");
    assert!(worst <= REQUEST_BUDGET, "{worst} replies in one period");
    assert!(emulator.events().max_requests_per_tick <= REQUEST_BUDGET);
}

/// One controlling client: a second one gets the busy message and is closed; once the first
/// goes, the next is served.
#[test]
fn one_controlling_client() {
    let e = experiment("");
    let board = Board::start(Emulator::new(&e, Framing::WithDataChecksum, Pace::Lockstep));
    let mut first = board.client();
    first.ping().unwrap();
    let mut second = board.raw();
    second.set_read_timeout(Duration::from_secs(5)).unwrap();
    let mut said = Vec::new();
    second.read_to_end(&mut said).unwrap();
    assert_eq!(String::from_utf8_lossy(&said), BUSY_MESSAGE);
    first.ping().unwrap();
    drop(first);
    let mut third = board.client();
    third.ping().unwrap();
    drop(third);
    let emulator = board.stop();
    assert_eq!(emulator.events().refused, 1);
}

/// A board started at 1 kHz runs a 100 Hz config at 100 Hz: the host's run is the
/// simulation's of that config, count for count. (`encoder_max_step_mm` is per period: at
/// 100 Hz the default 2.5 mm is 0.25 m/s, which this step exceeds, so it is raised here.)
#[test]
fn the_physics_follows_the_rate() {
    let e = experiment(
        "[controller]\nscheme = \"smc2\"\n[trajectory]\ntarget_mm = 38.1\n\
         [supervisor]\nencoder_max_step_mm = 25\n[run]\ncontrol_rate_hz = 100\nduration_s = 1.0\n",
    );
    let board = Board::start(Emulator::new(
        &experiment("[supervisor]\nencoder_max_step_mm = 25\n"),
        Framing::WithDataChecksum,
        Pace::Lockstep,
    ));
    let run =
        pneubench_host::run(&mut board.client(), &e.resolved(), Streaming::Synchronous).unwrap();
    board.stop();
    let simulated = e.simulate();
    assert!(simulated.trace.rows.iter().all(|r| r.fault_code == 0));
    assert_eq!(run.trace.rows.len(), simulated.trace.rows.len());
    for (host, sim) in run.trace.rows.iter().zip(&simulated.trace.rows) {
        assert_eq!(host.encoder_counts, sim.encoder_counts, "t = {}", sim.t_s);
    }
}

/// Two runs of one config, the rig reset before each (the host's `rset`, which calls
/// `reset_rig`), give identical traces; without the reset the next starts where the one
/// before ended. A reset while running is refused.
#[test]
fn runs_after_a_reset_repeat() {
    let text = "[plant]\npressure_sensor_noise_pa = 300\n[lock]\npresent = true\n\
        [trajectory]\ninitial_position_mm = 20\ntarget_mm = 60\n[run]\nduration_s = 0.8\n";
    let e = experiment(text);
    let mut emulator = Emulator::new(&e, Framing::WithDataChecksum, Pace::Lockstep);
    let mut traces = Vec::new();
    for reset in [true, true, false] {
        let board = Board::start(emulator);
        let options = RunOptions {
            reset,
            ..RunOptions::new(Streaming::Synchronous)
        };
        let run = pneubench_host::run_with(&mut board.client(), &e.resolved(), &options).unwrap();
        emulator = board.stop();
        traces.push(run.trace);
    }
    assert_eq!(traces[0], traces[1]);
    assert_ne!(
        traces[1].rows[0].encoder_counts,
        traces[2].rows[0].encoder_counts
    );
    assert_eq!(e.simulate().trace.rows.len(), traces[0].rows.len());
    emulator.firmware.board.start();
    assert_eq!(emulator.reset_rig(None), Err(ResetError::Running));
    emulator.firmware.board.stop();
    assert!(matches!(
        emulator.reset_rig(Some(1.0)),
        Err(ResetError::Position(..))
    ));
    emulator.reset_rig(Some(0.05)).unwrap();
    assert_eq!(emulator.rig.plant().state().position_m, 0.05);
}

/// A simulated rig whose integration gives up (a tolerance far too tight for stiff orifice
/// chambers) latches `plant_failure` on the board in that period: the run ends with a fault
/// the host sees, never on a frozen rig that reads as if nothing happened.
#[test]
fn a_plant_that_gives_up_latches_plant_failure() {
    let e = experiment(
        "[plant]\nrig = \"thesis_chapter_5\"\nchamber_model = \"orifice\"\n\
         orifice_proportional_band_pa = 100\norifice_fill_area_m2 = 1e-4\n\
         orifice_exhaust_area_m2 = 1e-4\n[controller]\nscheme = \"smc2\"\n\
         gains = \"table_4_1\"\n[trajectory]\ntarget_mm = 38.1\n\
         [run]\nduration_s = 0.3\nintegrator_tolerance = 1e-13\n",
    );
    // `simulate` of the same config stops at t = 0.067 s with the failure.
    let simulated = e.simulate();
    assert!(simulated.metrics.plant_failure.is_some());
    let board = Board::start(Emulator::new(&e, Framing::WithDataChecksum, Pace::Lockstep));
    let mut client = board.client();
    let run = pneubench_host::run(&mut client, &e.resolved(), Streaming::Synchronous).unwrap();
    let latched = client.status(0).unwrap().fault_tick;
    drop(client);
    let emulator = board.stop();
    let fault = run.fault.expect("a fault ends the run");
    assert_eq!(fault.code, FaultCode::PlantFailure);
    // Latched in the period after the one that failed (t = 0.067 s), whose sample carries it;
    // the host's run ends on it (a board polled synchronously waits for its host after a
    // fault), at every try.
    let (axis, latched_in) = emulator.events().plant_failure.expect("recorded");
    assert_eq!(axis, 0);
    assert_eq!(u64::from(fault.tick), latched_in, "{fault:?}");
    assert_eq!(latched, Some(fault.tick));
    let (firmware, rig) = emulator.axis(0).unwrap();
    assert!(rig.plant().integration_failure().is_some());
    assert!(!firmware.board.is_running());
}

/// A board that answers but stops ticking (its firmware answers `smpl` with the same sample
/// from tick 50 on): a synchronous host run ends with `Stalled` after its stall time, never
/// polls forever.
#[test]
fn a_host_run_on_a_board_that_stops_ticking_ends_stalled() {
    let e = experiment("[run]\nduration_s = 1.0\n");
    let (host, mut board_end) = memory_pair();
    let mut emulator = Emulator::new(&e, Framing::WithDataChecksum, Pace::Lockstep);
    let stop = Arc::new(AtomicBool::new(false));
    let board = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            let mut parser = Parser::new(Framing::WithDataChecksum);
            let mut buf = [0u8; 512];
            let mut ticks = 0;
            board_end
                .set_read_timeout(Duration::from_millis(5))
                .unwrap();
            while !stop.load(Ordering::Relaxed) {
                let n = match board_end.read(&mut buf) {
                    Ok(0) => break,
                    Ok(n) => n,
                    Err(_) => continue,
                };
                for &byte in &buf[..n] {
                    let Some(request) = parser.push(byte) else {
                        continue;
                    };
                    // The lockstep tick of a running `smpl`, until tick 50.
                    if &request.rpc == b"smpl" && emulator.firmware.board.is_running() && ticks < 50
                    {
                        emulator.step();
                        ticks += 1;
                    }
                    if let Some(reply) = emulator.handle_request(&request) {
                        let mut bytes = [0u8; MAX_FRAME_LEN];
                        let n = reply.encode(Framing::WithDataChecksum, &mut bytes).unwrap();
                        board_end.write_all(&bytes[..n]).unwrap();
                    }
                }
            }
        })
    };
    let mut client = Client::new(host, Framing::WithDataChecksum);
    client.timeout = Duration::from_millis(100);
    let error =
        pneubench_host::run(&mut client, &e.resolved(), Streaming::Synchronous).unwrap_err();
    stop.store(true, Ordering::Relaxed);
    drop(client);
    board.join().unwrap();
    // The newest tick the host saw, the run's end, and at least the stall time (2 s here).
    let pneubench_host::HostError::Stalled {
        tick,
        last_tick,
        waited_ms,
    } = error
    else {
        panic!("{error}");
    };
    assert_eq!((tick, last_tick), (49, 1000));
    assert!(waited_ms >= 2000, "{waited_ms} ms");
}
