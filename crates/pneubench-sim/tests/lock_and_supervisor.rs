//! The rod lock and the supervisor on the simulated rig.

use pneubench_sim::{Config, Experiment, Outcome};
use proptest::prelude::*;

fn simulate(text: &str) -> Outcome {
    let config = Config::from_toml_str(text, "<test>").expect("config parses");
    Experiment::from_config(&config, "<test>")
        .expect("config is valid")
        .simulate()
}

const COUNT_M: f64 = 0.0254 / 2000.0;

fn locked_then_pushed(force_n: f64) -> Outcome {
    simulate(&format!(
        "[lock]\npresent = true\nholding_force_n = 30\n[trajectory]\ntarget_mm = 38.1\n\
         [run]\nduration_s = 2.0\n[[faults]]\nkind = \"external_force\"\nstart_s = 1.2\nforce_n = {force_n}\n"
    ))
}

/// Settled, the supervisor engages the lock; a push up to the holding force then moves the
/// rod by less than one count, with the valves vented.
#[test]
fn lock_holds_up_to_its_capacity() {
    for force in [10.0, -20.0, 29.0] {
        let outcome = locked_then_pushed(force);
        let rows = &outcome.trace.rows;
        let at_push = rows.iter().find(|r| r.t_s >= 1.2).unwrap();
        assert!(
            at_push.lock_engaged,
            "not locked before the push ({force} N)"
        );
        for r in rows.iter().filter(|r| r.t_s >= 1.2) {
            assert!(
                (r.x_m - at_push.x_m).abs() < COUNT_M,
                "{force} N moved the locked rod at {} s",
                r.t_s
            );
            assert_eq!(
                (r.p1_cmd_pa, r.p2_cmd_pa),
                (0.0, 0.0),
                "driving while locked"
            );
            assert_eq!(r.fault_code, 0);
        }
    }
}

/// Above the holding force the rod slips; the supervisor reports `lock_slip`.
#[test]
fn slip_above_capacity_is_detected() {
    let outcome = locked_then_pushed(45.0);
    let slip = outcome
        .trace
        .rows
        .iter()
        .find(|r| r.fault_code != 0)
        .expect("slip detected");
    assert_eq!(pneubench_sim::fault_name(slip.fault_code), "lock_slip");
    assert!(
        slip.t_s - 1.2 < 0.01,
        "detected {} s after the push",
        slip.t_s - 1.2
    );
}

/// A lock that is fitted but never engaged changes nothing: the run is identical, bit for
/// bit, to one without a lock.
#[test]
fn open_lock_is_invisible() {
    let base = "[plant]\npressure_sensor_noise_pa = 300\n[trajectory]\ntarget_mm = 69.85\n";
    let without = simulate(base);
    let with = simulate(&format!(
        "{base}[lock]\npresent = true\nengage_on_settle = false\n"
    ));
    assert_eq!(without.trace, with.trace);
}

/// A new move releases the lock, waits for it, and drives again.
#[test]
fn lock_releases_for_the_next_move() {
    let outcome = simulate(
        "[lock]\npresent = true\n[trajectory]\nkind = \"points\"\n\
         [[trajectory.points]]\nt_s = 0\nposition_mm = 20\n[[trajectory.points]]\nt_s = 1.0\nposition_mm = 20\n\
         [[trajectory.points]]\nt_s = 1.0001\nposition_mm = 50\n[run]\nduration_s = 2.5\n",
    );
    let rows = &outcome.trace.rows;
    assert!(
        rows.iter().any(|r| r.t_s < 1.0 && r.lock_engaged),
        "never locked at the first point"
    );
    let last = rows.last().unwrap();
    assert!(
        (last.x_m - 0.05).abs() < 1e-4,
        "did not reach the second point: {} m",
        last.x_m
    );
    assert!(last.lock_engaged, "not locked again at the end");
    assert!(rows.iter().all(|r| r.fault_code == 0));
}

/// One case of the pressure and stroke limits: the commanded and measured pressures stay at
/// or below the maximum, and the piston, starting away from the ends, never reaches a hard stop
/// (below 0 or past the stroke). `Err` names the first row that broke a limit.
#[allow(clippy::too_many_arguments)]
fn limits_hold(
    scheme: &str,
    lambda: f64,
    k: f64,
    boundary: f64,
    initial_mm: f64,
    target_mm: f64,
    added_mass_kg: f64,
    spring_force_n: f64,
    max_pressure_pa: f64,
) -> Result<(), String> {
    let outcome = simulate(&format!(
        "[plant]\nadded_mass_kg = {added_mass_kg}\nspring_force_n = {spring_force_n}\n\
         [controller]\nscheme = \"{scheme}\"\nlambda = {lambda}\nk = {k}\nboundary = {boundary}\n\
         [trajectory]\ninitial_position_mm = {initial_mm}\ntarget_mm = {target_mm}\n[lock]\npresent = true\n\
         [supervisor]\nmax_pressure_pa = {max_pressure_pa}\n[run]\nduration_s = 1.5\n"
    ));
    for r in &outcome.trace.rows {
        if r.p1_cmd_pa > max_pressure_pa || r.p2_cmd_pa > max_pressure_pa {
            return Err(format!("commanded over the maximum at {} s", r.t_s));
        }
        if r.p1_pa > max_pressure_pa + 1e-6 || r.p2_pa > max_pressure_pa + 1e-6 {
            return Err(format!("chamber over the maximum at {} s", r.t_s));
        }
        if r.x_m < -5e-5 || r.x_m > 0.114 {
            return Err(format!("hit a stop: x = {} at {} s", r.x_m, r.t_s));
        }
    }
    Ok(())
}

/// Found by the property below: a 9.4 N push toward the front end that the law's model does
/// not know, with 0.93 kg added, carried the piston into the front stop (x = 0.114033 m at
/// 0.085 s) although the stroke limit had latched.
#[test]
fn regression_unknown_push_toward_the_front_stop() {
    limits_hold(
        "smc2",
        54.41076158889893,
        51.05625472792136,
        0.002,
        80.40648619220254,
        107.63616853835711,
        0.9300770589616489,
        -9.398722835175109,
        569446.5365394879,
    )
    .unwrap();
}

/// Found by the property below: a fast retraction of a heavy carriage with high gains.
#[test]
fn regression_heavy_fast_retraction() {
    limits_hold(
        "smc1",
        39.77632792508653,
        506.9100765887382,
        0.002,
        92.66727032680463,
        5.0,
        0.9303617607061514,
        0.0,
        419544.9710519286,
    )
    .unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Over random gains, steps and loads the commanded pressure never exceeds the maximum and
    /// the piston, starting away from the ends, never reaches a hard stop (below 0 or past the
    /// stroke).
    #[test]
    fn pressure_and_stroke_limits_hold(
        scheme in prop_oneof![Just("smc1"), Just("smc2"), Just("smc3")],
        lambda in 4.0f64..60.0,
        k in 10.0f64..600.0,
        boundary in 0.002f64..0.05,
        initial_mm in 10.0f64..100.0,
        target_mm in 5.0f64..109.0,
        added_mass_kg in 0.0f64..1.0,
        spring_force_n in -10.0f64..10.0,
        max_pressure_pa in 2.0e5f64..689_476.0,
    ) {
        let verdict = limits_hold(
            scheme, lambda, k, boundary, initial_mm, target_mm, added_mass_kg, spring_force_n,
            max_pressure_pa,
        );
        prop_assert!(verdict.is_ok(), "{}", verdict.unwrap_err());
    }
}

/// Holding against a 8 N spring (about 120 kPa in chamber 1, below the 137.9 kPa residual),
/// a lost supply is detected as such: the chamber reads half of what the valve model expects.
/// (The lost-encoder check is off: holding a load still, with the chambers pushing more than
/// twice the static friction, reads to it as an encoder that stopped counting.)
#[test]
fn supply_loss_while_holding_at_a_low_pressure_is_detected() {
    let outcome = simulate(
        "[plant]\nspring_force_n = 8.0\n[trajectory]\ninitial_position_mm = 20\ntarget_mm = 38.1\n\
         [supervisor]\nencoder_lost_s = 0\n[run]\nduration_s = 1.5\n\
         [[faults]]\nkind = \"supply_loss\"\nstart_s = 1.0\nsupply_pa = 0.0\n",
    );
    let rows = &outcome.trace.rows;
    let before = rows.iter().find(|r| r.t_s >= 0.99).unwrap();
    assert!(
        before.p1_cmd_pa > 60_000.0 && before.p1_cmd_pa < 137_895.0,
        "holding at {} Pa",
        before.p1_cmd_pa
    );
    let fault = rows.iter().find(|r| r.fault_code != 0).expect("detected");
    assert_eq!(pneubench_sim::fault_name(fault.fault_code), "supply_loss");
    assert!(
        fault.t_s >= 1.0 && fault.t_s - 1.0 < 0.1,
        "at {} s",
        fault.t_s
    );
}
