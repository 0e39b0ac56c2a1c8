//! The safety supervisor on its own: each fault just below its threshold (no trip) and just
//! above (trips with its code), the safe state (valves vented, lock engaged, latched until
//! cleared), the watchdog, the lock on settle, and no false trip over a nominal closed-loop run
//! on a simple rig model.

use pneubench_core::board::{
    BoardLoop, Encoder, LoadCell, LockValve, PressureSensors, ValveOutputs, status,
};
use pneubench_core::braking::reaction_and_coast_m;
use pneubench_core::supervisor::{FaultCode, Inputs, LockState, Supervisor, SupervisorConfig};
use pneubench_core::{
    GainPreset, LawModel, RigParameters, Scheme, SignalChain, SlidingModeLaw, Trajectory,
    VelocityEstimator,
};

const PERIOD_S: f64 = 1e-3;
const COUNT_M: f64 = 1.27e-5;
const STROKE_M: f64 = 0.1016;

/// Every check off, no lock (the permissive settings), for a 4-inch stroke.
fn permissive() -> SupervisorConfig {
    SupervisorConfig::permissive(550e3, STROKE_M, PERIOD_S)
}

/// At rest mid-stroke, the reference on the piston, nothing pushing.
fn at_rest() -> Inputs {
    Inputs {
        counts: 4000,
        position_m: 4000.0 * COUNT_M,
        velocity_mps: 0.0,
        reference_m: 4000.0 * COUNT_M,
        pressures_pa: [0.0; 2],
        load_cell_n: 0.0,
        force_n: 0.0,
        pressure_force_n: 0.0,
    }
}

/// A started, running supervisor.
fn running(config: SupervisorConfig) -> Supervisor {
    let mut s = Supervisor::new(config);
    let input = at_rest();
    s.start(input.position_m, input.counts);
    s
}

/// Ticks `n` times with the same inputs (running), each followed by zero commands; the last
/// verdict's fault.
fn ticks(s: &mut Supervisor, input: &Inputs, n: u32) -> FaultCode {
    let mut fault = FaultCode::None;
    for _ in 0..n {
        fault = s.tick(input, true).fault;
        s.commanded([0.0; 2]);
    }
    fault
}

/// The safe state after a trip: no drive, the lock commanded engaged, and the code kept over
/// nominal ticks until a clear.
fn assert_safe_and_latched(s: &mut Supervisor, code: FaultCode) {
    for _ in 0..50 {
        let verdict = s.tick(&at_rest(), true);
        s.commanded([0.0; 2]);
        assert_eq!(verdict.fault, code);
        assert!(!verdict.drive, "{code:?}: still driving");
        assert!(verdict.lock_engaged, "{code:?}: lock not engaged");
    }
    s.clear();
    assert_eq!(s.fault(), FaultCode::None);
    let verdict = s.tick(&at_rest(), true);
    assert_eq!(
        verdict.fault,
        FaultCode::None,
        "{code:?} came back after a clear"
    );
    assert!(verdict.drive);
}

#[test]
fn encoder_jump_at_its_threshold() {
    let config = SupervisorConfig {
        encoder_max_step_counts: 100,
        ..permissive()
    };
    let mut s = running(config);
    let mut input = at_rest();
    ticks(&mut s, &input, 1);
    input.counts += 100; // exactly the largest plausible step
    assert_eq!(ticks(&mut s, &input, 1), FaultCode::None);
    input.counts += 101;
    assert_eq!(ticks(&mut s, &input, 1), FaultCode::EncoderJump);
    assert_safe_and_latched(&mut s, FaultCode::EncoderJump);
    // Backwards too.
    let mut s = running(config);
    let mut input = at_rest();
    ticks(&mut s, &input, 1);
    input.counts -= 101;
    assert_eq!(ticks(&mut s, &input, 1), FaultCode::EncoderJump);
}

#[test]
fn encoder_lost_at_its_threshold() {
    let config = SupervisorConfig {
        encoder_lost_ticks: 50,
        static_friction_n: 0.9,
        ..permissive()
    };
    let pushed = Inputs {
        pressure_force_n: 2.0 * 0.9 + 1e-9,
        ..at_rest()
    };
    // The first tick has no previous count to compare with: 50 unmoved ticks follow it.
    let mut s = running(config);
    assert_eq!(ticks(&mut s, &pushed, 50), FaultCode::None);
    assert_eq!(ticks(&mut s, &pushed, 1), FaultCode::EncoderLost);
    assert_safe_and_latched(&mut s, FaultCode::EncoderLost);
    // A force of exactly twice the static friction is no evidence: never trips.
    let mut s = running(config);
    let at_limit = Inputs {
        pressure_force_n: -2.0 * 0.9,
        ..at_rest()
    };
    assert_eq!(ticks(&mut s, &at_limit, 1000), FaultCode::None);
    // One count change restarts the count.
    let mut s = running(config);
    assert_eq!(ticks(&mut s, &pushed, 40), FaultCode::None);
    let moved = Inputs {
        counts: pushed.counts + 1,
        ..pushed
    };
    assert_eq!(ticks(&mut s, &moved, 1), FaultCode::None);
    assert_eq!(ticks(&mut s, &moved, 49), FaultCode::None);
    assert_eq!(ticks(&mut s, &moved, 1), FaultCode::EncoderLost);
    // Open loop (a held piston under pressure is the point of the valve step): off.
    let mut s = running(config);
    s.set_open_loop(true);
    assert_eq!(ticks(&mut s, &pushed, 1000), FaultCode::None);
}

#[test]
fn pressure_sensor_at_its_rail() {
    let range = 689_476.0;
    let config = SupervisorConfig {
        pressure_sensor_range_pa: range,
        sensor_window_ticks: 5,
        ..permissive()
    };
    let mut s = running(config);
    let below = Inputs {
        pressures_pa: [0.999 * range * (1.0 - 1e-9), 0.0],
        ..at_rest()
    };
    assert_eq!(ticks(&mut s, &below, 1000), FaultCode::None);
    let rail = Inputs {
        pressures_pa: [0.0, 0.999 * range],
        ..at_rest()
    };
    assert_eq!(ticks(&mut s, &rail, 4), FaultCode::None);
    assert_eq!(ticks(&mut s, &rail, 1), FaultCode::PressureSensor);
    assert_safe_and_latched(&mut s, FaultCode::PressureSensor);
    // Below the bottom rail (a negative reading past 2 % of the range: a cut wire).
    let mut s = running(config);
    let low_ok = Inputs {
        pressures_pa: [-0.02 * range, 0.0],
        ..at_rest()
    };
    assert_eq!(ticks(&mut s, &low_ok, 1000), FaultCode::None);
    let low = Inputs {
        pressures_pa: [-0.02 * range * (1.0 + 1e-9), 0.0],
        ..at_rest()
    };
    assert_eq!(ticks(&mut s, &low, 4), FaultCode::None);
    assert_eq!(ticks(&mut s, &low, 1), FaultCode::PressureSensor);
}

#[test]
fn load_cell_saturation_at_its_threshold() {
    let config = SupervisorConfig {
        load_cell_range_n: 889.6,
        sensor_window_ticks: 5,
        ..permissive()
    };
    let mut s = running(config);
    let below = Inputs {
        load_cell_n: -0.999 * 889.6 * (1.0 - 1e-9),
        ..at_rest()
    };
    assert_eq!(ticks(&mut s, &below, 1000), FaultCode::None);
    let saturated = Inputs {
        load_cell_n: -0.999 * 889.6,
        ..at_rest()
    };
    assert_eq!(ticks(&mut s, &saturated, 4), FaultCode::None);
    assert_eq!(ticks(&mut s, &saturated, 1), FaultCode::LoadCellSaturated);
    assert_safe_and_latched(&mut s, FaultCode::LoadCellSaturated);
}

/// With an instantaneous valve model (no lag, no dead time), the expected pressure is the last
/// command: a residual beyond `pressure_residual_pa` for `pressure_residual_ticks` trips.
#[test]
fn supply_loss_and_stuck_valve_at_their_thresholds() {
    let config = SupervisorConfig {
        pressure_residual_pa: 50e3,
        pressure_residual_ticks: 20,
        valve_time_constant_s: 0.0,
        valve_dead_time_ticks: 0,
        ..permissive()
    };
    let command = 200e3;
    let run = |measured: f64, n: u32| {
        let mut s = running(config);
        s.commanded([command, 0.0]);
        let input = Inputs {
            pressures_pa: [measured, 0.0],
            ..at_rest()
        };
        let mut fault = FaultCode::None;
        for _ in 0..n {
            fault = s.tick(&input, true).fault;
            s.commanded([command, 0.0]);
        }
        (fault, s)
    };
    // At the residual exactly: never.
    assert_eq!(run(command - 50e3, 1000).0, FaultCode::None);
    assert_eq!(run(command + 50e3, 1000).0, FaultCode::None);
    // Beyond it: after the persistence, not before.
    let low = command - 50e3 - 1.0;
    assert_eq!(run(low, 19).0, FaultCode::None);
    let (fault, mut s) = run(low, 20);
    assert_eq!(fault, FaultCode::SupplyLoss);
    assert_safe_and_latched(&mut s, FaultCode::SupplyLoss);
    let high = command + 50e3 + 1.0;
    assert_eq!(run(high, 19).0, FaultCode::None);
    let (fault, mut s) = run(high, 20);
    assert_eq!(fault, FaultCode::StuckValve);
    assert_safe_and_latched(&mut s, FaultCode::StuckValve);
}

/// The valve model the residual compares with is the configured first-order lag and dead
/// time: a chamber that follows exactly that model never trips, however tight the residual.
#[test]
fn a_chamber_that_follows_the_valve_model_never_trips() {
    let tau = 0.02;
    let dead = 25;
    let config = SupervisorConfig {
        pressure_residual_pa: 1.0,
        pressure_residual_ticks: 1,
        valve_time_constant_s: tau,
        valve_dead_time_ticks: dead,
        ..permissive()
    };
    let mut s = running(config);
    let alpha = 1.0 - (-PERIOD_S / tau).exp();
    let mut history = vec![0.0; dead as usize];
    let mut pressure = 0.0;
    for k in 0..2000 {
        let command = if (k / 300) % 2 == 0 { 300e3 } else { 50e3 };
        let input = Inputs {
            pressures_pa: [pressure, 0.0],
            ..at_rest()
        };
        assert_eq!(s.tick(&input, true).fault, FaultCode::None, "tick {k}");
        s.commanded([command, 0.0]);
        history.push(command);
        let delayed = history[history.len() - 1 - dead as usize];
        pressure += alpha * (delayed - pressure);
    }
}

#[test]
fn watchdog_trips_one_tick_after_its_silence() {
    let config = SupervisorConfig {
        watchdog_ticks: 100,
        ..permissive()
    };
    let mut s = running(config);
    assert_eq!(ticks(&mut s, &at_rest(), 100), FaultCode::None);
    assert_eq!(ticks(&mut s, &at_rest(), 1), FaultCode::Watchdog);
    assert_safe_and_latched(&mut s, FaultCode::Watchdog);
    // A heartbeat restarts the count; a stopped loop has no watchdog.
    let mut s = running(config);
    for _ in 0..10 {
        assert_eq!(ticks(&mut s, &at_rest(), 90), FaultCode::None);
        s.heartbeat();
    }
    let mut s = running(config);
    for _ in 0..1000 {
        assert_eq!(s.tick(&at_rest(), false).fault, FaultCode::None);
    }
    // Off when zero.
    let mut s = running(permissive());
    assert_eq!(ticks(&mut s, &at_rest(), 10_000), FaultCode::None);
}

/// The reaction-and-coast estimate of the stopping distance (what a rig without a lock uses
/// alone) is the reaction distance plus the coast-down of `m v' = -(F + c v)`:
/// checked against a fine numerical integration of that equation.
#[test]
fn stopping_distance_matches_the_coast_down_equation() {
    let config = SupervisorConfig {
        lock_holding_force_n: 40.0,
        lock_engage_ticks: 20,
        valve_dead_time_ticks: 10,
        valve_time_constant_s: 0.02,
        ..permissive()
    };
    for speed in [0.05, 0.3, 1.0] {
        let (m, c, force) = (0.268, 22.8, 40.0 + 0.8);
        let (mut v, mut x, dt) = (speed, 0.0, 1e-7);
        while v > 0.0 {
            // Midpoint step of m v' = -(F + c v).
            let a1 = -(force + c * v) / m;
            let vm = v + 0.5 * dt * a1;
            let a2 = -(force + c * vm) / m;
            x += dt * vm;
            v += dt * a2;
        }
        let reaction = speed * (30.0 * PERIOD_S + 0.02);
        let expected = reaction + x;
        let got = reaction_and_coast_m(&config, speed);
        assert!(
            (got - expected).abs() < 1e-6 * expected + 1e-9,
            "{speed} m/s: {got} vs {expected}"
        );
    }
}

#[test]
fn stroke_limit_at_its_threshold() {
    let config = SupervisorConfig {
        braking_margin_m: 0.005,
        braking_min_speed_mps: 0.02,
        lock_holding_force_n: 40.0,
        ..permissive()
    };
    let speed = 0.3;
    let stop = reaction_and_coast_m(&config, speed);
    let limit = STROKE_M - 0.005;
    let toward_end = |position_m: f64, velocity_mps: f64| Inputs {
        position_m,
        velocity_mps,
        ..at_rest()
    };
    let mut s = running(config);
    assert_eq!(
        ticks(&mut s, &toward_end(limit - stop - 1e-9, speed), 1),
        FaultCode::None
    );
    assert_eq!(
        ticks(&mut s, &toward_end(limit - stop + 1e-9, speed), 1),
        FaultCode::StrokeLimit
    );
    assert_safe_and_latched(&mut s, FaultCode::StrokeLimit);
    // Toward the back end.
    let mut s = running(config);
    assert_eq!(
        ticks(&mut s, &toward_end(0.005 + stop + 1e-9, -speed), 1),
        FaultCode::None
    );
    assert_eq!(
        ticks(&mut s, &toward_end(0.005 + stop - 1e-9, -speed), 1),
        FaultCode::StrokeLimit
    );
    // Slower than the minimum speed is no hazard, even at the end; moving away neither.
    let mut s = running(config);
    assert_eq!(
        ticks(&mut s, &toward_end(STROKE_M, 0.02), 100),
        FaultCode::None
    );
    assert_eq!(
        ticks(&mut s, &toward_end(STROKE_M - 0.001, -speed), 100),
        FaultCode::None
    );
}

#[test]
fn overshoot_guard_at_its_threshold() {
    let config = SupervisorConfig {
        overshoot_guard_m: 0.002,
        ..permissive()
    };
    // A move forward from 10 mm to 40 mm.
    let mut s = Supervisor::new(config);
    s.start(0.010, 787);
    let at = |position_m: f64| Inputs {
        position_m,
        reference_m: 0.040,
        ..at_rest()
    };
    assert_eq!(ticks(&mut s, &at(0.042 - 1e-9), 10), FaultCode::None);
    assert_eq!(ticks(&mut s, &at(0.042 + 1e-9), 1), FaultCode::Overshoot);
    assert_safe_and_latched(&mut s, FaultCode::Overshoot);
    // Short of the target in the direction of the move: never.
    let mut s = Supervisor::new(config);
    s.start(0.010, 787);
    assert_eq!(ticks(&mut s, &at(0.030), 100), FaultCode::None);
    // A move backward: past the target means below it.
    let mut s = Supervisor::new(config);
    s.start(0.060, 4724);
    assert_eq!(ticks(&mut s, &at(0.040 + 0.01), 10), FaultCode::None);
    assert_eq!(ticks(&mut s, &at(0.038 - 1e-9), 1), FaultCode::Overshoot);
}

/// The lock settings of a rig with a lock that engages on settle.
fn locking() -> SupervisorConfig {
    SupervisorConfig {
        lock_present: true,
        engage_on_settle: true,
        lock_holding_force_n: 40.0,
        settle_threshold_m: COUNT_M,
        settle_window_ticks: 200,
        lock_engage_ticks: 20,
        lock_release_ticks: 20,
        count_m: COUNT_M,
        band_m: 1e-4,
        ..permissive()
    }
}

/// Still and within the band for the settle window: the lock engages, holds after its engage
/// time (no drive), and releases (after its release time, valves vented) when the reference
/// moves away.
#[test]
fn lock_engages_on_settle_and_releases_on_a_new_move() {
    let mut s = running(locking());
    let settled = at_rest();
    let mut first_engaged = None;
    let mut first_locked = None;
    for k in 0..400u32 {
        let verdict = s.tick(&settled, true);
        s.commanded([0.0; 2]);
        assert_eq!(verdict.fault, FaultCode::None);
        if verdict.lock_engaged && first_engaged.is_none() {
            first_engaged = Some(k);
        }
        if s.lock_state() == LockState::Locked && first_locked.is_none() {
            first_locked = Some(k);
            assert!(!verdict.drive, "driving while locked");
        }
    }
    let engaged = first_engaged.expect("the lock engaged");
    // The window counts from the first tick (still_ticks reaches 200 on tick 199).
    assert!((199..=201).contains(&engaged), "engaged at tick {engaged}");
    let locked = first_locked.expect("the lock holds");
    assert_eq!(locked - engaged, 21, "engage time");
    // Not settled (off the band) never engages.
    let mut s = running(locking());
    let off = Inputs {
        reference_m: settled.position_m + 1.01e-4,
        ..settled
    };
    for _ in 0..1000 {
        assert!(!s.tick(&off, true).lock_engaged);
        s.commanded([0.0; 2]);
    }
    // A new move: released, vented for the release time, then driving again.
    let mut s = running(locking());
    ticks(&mut s, &settled, 400);
    assert_eq!(s.lock_state(), LockState::Locked);
    let moved = Inputs {
        reference_m: settled.position_m + 0.02,
        ..settled
    };
    let mut drive_after = None;
    for k in 0..100u32 {
        let verdict = s.tick(&moved, true);
        s.commanded([0.0; 2]);
        if verdict.drive {
            drive_after = Some(k);
            break;
        }
        assert!(!verdict.lock_engaged, "lock still engaged while releasing");
    }
    assert_eq!(drive_after, Some(21), "release time");
}

#[test]
fn lock_slip_at_its_threshold() {
    let locked = || {
        let mut s = running(locking());
        ticks(&mut s, &at_rest(), 400);
        assert_eq!(s.lock_state(), LockState::Locked);
        s
    };
    let slipped = |counts: i64| Inputs {
        counts: at_rest().counts + counts,
        position_m: (at_rest().counts + counts) as f64 * COUNT_M,
        ..at_rest()
    };
    let mut s = locked();
    assert_eq!(ticks(&mut s, &slipped(1), 100), FaultCode::None);
    assert_eq!(ticks(&mut s, &slipped(-1), 100), FaultCode::None);
    assert_eq!(ticks(&mut s, &slipped(2), 1), FaultCode::LockSlip);
    let mut s = locked();
    assert_eq!(ticks(&mut s, &slipped(-2), 1), FaultCode::LockSlip);
}

/// A fault with a lock fitted: the lock engages, then holds after its engage time; a clear
/// leaves it holding until the next move releases it. The first fault latched stays.
#[test]
fn safe_state_engages_and_holds_the_lock() {
    let mut s = running(locking());
    ticks(&mut s, &at_rest(), 5);
    s.latch(FaultCode::Aborted);
    s.latch(FaultCode::Watchdog);
    let verdict = s.tick(&at_rest(), true);
    assert_eq!(verdict.fault, FaultCode::Aborted);
    assert!(verdict.lock_engaged && !verdict.drive);
    assert!(matches!(s.lock_state(), LockState::Engaging(_)));
    ticks(&mut s, &at_rest(), 25);
    assert_eq!(s.lock_state(), LockState::Locked);
    s.clear();
    assert_eq!(s.lock_state(), LockState::Locked);
    let verdict = s.tick(&at_rest(), true);
    assert!(
        verdict.lock_engaged && !verdict.drive,
        "a clear does not release"
    );
}

/// Through the board loop: a trip vents both valves (the signal chain's voltage for 0 Pa),
/// engages the lock and stops the run; only a clear and a new start drive again.
#[test]
fn a_trip_vents_the_valves_and_engages_the_lock_through_the_board() {
    let rig = RigParameters::THESIS;
    let chain = SignalChain::new(&rig);
    let law = SlidingModeLaw::new(
        Scheme::Smc1,
        GainPreset::Table4_1.gains(Scheme::Smc1),
        LawModel::THESIS,
    );
    let mut board = BoardLoop::new(
        law,
        VelocityEstimator::difference(PERIOD_S),
        chain,
        PERIOD_S,
        1.0 / COUNT_M,
    );
    board.supervisor = Supervisor::new(SupervisorConfig {
        encoder_max_step_counts: 100,
        ..locking()
    });
    let mut rig_model = Rig::new(&rig, chain);
    let trajectory = Trajectory::Step {
        initial_m: 0.0254,
        target_m: 0.0381,
        start_s: 0.0,
    };
    rig_model.set_position(0.0254);
    board.start();
    let mut driven = false;
    for _ in 0..50 {
        let sample = board.tick(&trajectory, &mut rig_model);
        rig_model.advance(PERIOD_S);
        driven |= sample.commanded_pa.iter().any(|p| *p > 0.0);
    }
    assert!(driven, "the law drove before the fault");
    rig_model.jump_counts = 500;
    let vent_v = chain.pressure_to_voltage_v(0.0);
    let mut seen = 0;
    for _ in 0..100 {
        let sample = board.tick(&trajectory, &mut rig_model);
        rig_model.advance(PERIOD_S);
        if sample.fault != FaultCode::None {
            seen += 1;
            assert_eq!(sample.fault, FaultCode::EncoderJump);
            assert_eq!(sample.commanded_pa, [0.0; 2]);
            assert_eq!(sample.valve_volts, [vent_v; 2]);
            assert_eq!(rig_model.volts, [vent_v; 2]);
            assert!(rig_model.lock_engaged);
            assert!(sample.status & status::FAULT != 0 && sample.status & status::LOCKED != 0);
            assert!(sample.status & status::RUNNING == 0);
        }
    }
    assert_eq!(seen, 100, "latched from the first faulty tick on");
    assert!(!board.is_running());
    board.clear_fault();
    assert!(!board.has_fault());
}

/// A nominal closed-loop step on a simple rig model (eq. 3.8 with the chambers following the
/// valve model the supervisor assumes) with every check on: no trip from start to settled,
/// and the lock engages once settled.
#[test]
fn a_nominal_run_trips_nothing_and_locks_on_settle() {
    let rig = RigParameters::THESIS;
    let chain = SignalChain::new(&rig);
    for scheme in Scheme::ALL {
        let law = SlidingModeLaw::new(scheme, GainPreset::Table4_1.gains(scheme), LawModel::THESIS);
        let mut board = BoardLoop::new(
            law,
            VelocityEstimator::difference(PERIOD_S),
            chain,
            PERIOD_S,
            1.0 / COUNT_M,
        );
        board.supervisor = Supervisor::new(SupervisorConfig {
            max_pressure_pa: chain.max_pressure_pa(),
            stroke_m: rig.stroke_m,
            braking_margin_m: 0.002,
            overshoot_guard_m: 0.002,
            watchdog_ticks: 0,
            encoder_max_step_counts: 200,
            encoder_lost_ticks: 300,
            static_friction_n: 0.9,
            pressure_sensor_range_pa: 689_476.0,
            load_cell_range_n: 889.6,
            sensor_window_ticks: 5,
            pressure_residual_pa: 50e3,
            pressure_residual_ticks: 50,
            valve_time_constant_s: 0.02,
            valve_dead_time_ticks: 0,
            ..locking()
        });
        let mut rig_model = Rig::new(&rig, chain);
        rig_model.set_position(0.0254);
        let trajectory = Trajectory::Step {
            initial_m: 0.0254,
            target_m: 0.0635,
            start_s: 0.0,
        };
        board.start();
        let mut locked_at = None;
        for k in 0..4000 {
            let sample = board.tick(&trajectory, &mut rig_model);
            rig_model.advance(PERIOD_S);
            assert_eq!(
                sample.fault,
                FaultCode::None,
                "{scheme:?}: false trip at tick {k}, x = {} m",
                sample.position_m
            );
            if sample.status & status::LOCKED != 0 && locked_at.is_none() {
                locked_at = Some(k);
            }
        }
        let locked_at = locked_at.unwrap_or_else(|| panic!("{scheme:?}: never locked"));
        assert!(
            (rig_model.x - 0.0635).abs() <= 1e-4 + COUNT_M,
            "{scheme:?}: locked at {} m (tick {locked_at})",
            rig_model.x
        );
    }
}

/// A simple rig for the board loop: eq. 3.8, `m x'' = p1 A1 - p2 A2 - mu_v x' - mu_c sign(x')`
/// (semi-implicit Euler in 10 sub-steps per period; at rest it stays so while the pressure
/// force is below the static friction), the chambers a first-order lag (tau 20 ms) of the
/// commanded pressure, an ideal encoder of 12.7 um counts with an optional jump added.
struct Rig {
    x: f64,
    v: f64,
    pressures: [f64; 2],
    commanded: [f64; 2],
    volts: [f64; 2],
    lock_engaged: bool,
    jump_counts: i64,
    areas: [f64; 2],
    chain: SignalChain,
}

impl Rig {
    fn new(rig: &RigParameters, chain: SignalChain) -> Self {
        Self {
            x: 0.0,
            v: 0.0,
            pressures: [0.0; 2],
            commanded: [0.0; 2],
            volts: [0.0; 2],
            lock_engaged: false,
            jump_counts: 0,
            areas: [rig.bore_area_m2(), rig.rod_side_area_m2()],
            chain,
        }
    }

    fn set_position(&mut self, x: f64) {
        self.x = x;
        self.v = 0.0;
    }

    fn advance(&mut self, period_s: f64) {
        let (m, mu_v, mu_c, static_n) = (0.268, 22.8, 0.8, 0.9);
        let steps = 10;
        let dt = period_s / steps as f64;
        let alpha = 1.0 - (-dt / 0.02f64).exp();
        for _ in 0..steps {
            for (p, c) in self.pressures.iter_mut().zip(self.commanded) {
                *p += alpha * (c - *p);
            }
            let force = self.pressures[0] * self.areas[0] - self.pressures[1] * self.areas[1];
            if self.lock_engaged {
                self.v = 0.0;
                continue;
            }
            if self.v == 0.0 && force.abs() <= static_n {
                continue;
            }
            let friction = mu_v * self.v + mu_c * pneubench_core::control::sign(self.v);
            let a = (force - friction) / m;
            let v_next = self.v + a * dt;
            // Stop at zero velocity rather than reverse under Coulomb friction alone.
            self.v = if self.v != 0.0 && v_next * self.v < 0.0 && force.abs() <= static_n {
                0.0
            } else {
                v_next
            };
            self.x += self.v * dt;
        }
    }
}

impl Encoder for Rig {
    fn read_counts(&mut self) -> i64 {
        (self.x / COUNT_M).round() as i64 + self.jump_counts
    }
}

impl PressureSensors for Rig {
    fn read_pa(&mut self) -> [f64; 2] {
        self.pressures
    }
}

impl LoadCell for Rig {
    fn read_n(&mut self) -> f64 {
        0.0
    }
}

impl ValveOutputs for Rig {
    fn write_volts(&mut self, volts: [f64; 2]) {
        self.volts = volts;
        self.commanded = [
            self.chain.voltage_to_pressure_pa(volts[0]),
            self.chain.voltage_to_pressure_pa(volts[1]),
        ];
    }
}

impl LockValve for Rig {
    fn set_engaged(&mut self, engaged: bool) {
        self.lock_engaged = engaged;
    }
}
