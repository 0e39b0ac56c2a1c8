//! The identification experiments run on the emulated board through the host (open-loop
//! pressure programs, `olrn`), and fit nearly as well as on the simulated rig directly.

use pneubench_board::{Emulator, Pace};
use pneubench_lab::identify::{fit, run_on_board};
use pneubench_protocol::Framing;
use pneubench_sim::{Config, Experiment};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[test]
fn identification_through_the_host() {
    let text = "[plant]\nvalve_dead_time_s = 0.025\nviscous_friction_ns_per_m = 18.0\ncoulomb_friction_n = 0.8\n\
                static_friction_n = 0.9\npressure_sensor_noise_pa = 300\n";
    let experiment =
        Experiment::from_config(&Config::from_toml_str(text, "<test>").unwrap(), "<test>").unwrap();
    let (host_end, mut board_end) = pneubench_link::memory_pair();
    let stop = Arc::new(AtomicBool::new(false));
    let mut emulator = Emulator::new(&experiment, Framing::WithDataChecksum, Pace::Lockstep);
    let board = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || emulator.serve(&mut board_end, &stop))
    };
    let mut client = pneubench_host::Client::new(host_end, Framing::WithDataChecksum);
    // An in-memory link loses nothing: wait long rather than resend on a stalled machine.
    client.timeout = std::time::Duration::from_secs(10);
    let (manifest, logs) =
        run_on_board(&mut client, &experiment.plant.rig, experiment.period_s).unwrap();
    stop.store(true, Ordering::Relaxed);
    drop(client);
    board.join().unwrap().unwrap();

    // 14 runs, and 10 short pulses from vent (5 lengths, each chamber).
    assert_eq!(logs.len(), 24);
    let e = fit(&manifest, &logs).unwrap();
    // Through the board too, the pulses from vent see the always-on 25 ms dead time.
    let pulses = e.candidates.vent_pulses.as_ref().expect("pulse logs");
    assert_eq!(pulses.verdict, "fopdt", "{pulses:?}");
    assert!(
        (pulses.dead_time_s.unwrap() - 0.025).abs() <= 0.001 + 1e-9,
        "{pulses:?}"
    );
    let within_fraction = |name: &str, got: f64, truth: f64, fraction: f64| {
        assert!(
            (got / truth - 1.0).abs() <= fraction,
            "{name}: {got} vs {truth}"
        );
    };
    let within = |name: &str, got: f64, truth: f64| within_fraction(name, got, truth, 0.05);
    within("valve_time_constant_s", e.valve_time_constant_s.value, 0.02);
    assert!(
        (e.valve_dead_time_s.value - 0.025).abs() <= 0.001 + 1e-9,
        "dead time {}",
        e.valve_dead_time_s.value
    );
    within("viscous", e.viscous_friction_ns_per_m.value, 18.0);
    within(
        "viscous_backward",
        e.viscous_friction_backward_ns_per_m.value,
        18.0,
    );
    // Through the board the forward Coulomb friction comes out 4 to 5 % low (the runs start
    // where the supervisor stopped the homing push, a few mm from the stop): a known bias.
    within_fraction("coulomb", e.coulomb_friction_n.value, 0.8, 0.08);
    within("coulomb_backward", e.coulomb_friction_backward_n.value, 0.8);
    within("static", e.static_friction_n.value, 0.9);
    within("static_backward", e.static_friction_backward_n.value, 0.9);
}
