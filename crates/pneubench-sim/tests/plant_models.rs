//! The candidate plant models through the config, in the sampled board loop and in continuous
//! mode: their keys refused with the key and the accepted range, the exact step against the
//! fixed-step reference at 1000 sub-steps, and the supervisor's valve model keeping up with
//! them (no false supply-loss or stuck-valve trip).

use pneubench_sim::{Config, Experiment, Outcome};

fn experiment(text: &str) -> Result<Experiment, String> {
    let config = Config::from_toml_str(text, "m.toml").map_err(|e| e.to_string())?;
    Experiment::from_config(&config, "m.toml").map_err(|e| e.to_string())
}

fn simulate(text: &str) -> Outcome {
    experiment(text).expect("valid").simulate()
}

fn assert_refused(text: &str, expected: &[&str]) {
    let message = match experiment(text) {
        Ok(_) => panic!("accepted: {text:?}"),
        Err(e) => e,
    };
    for part in expected {
        assert!(
            message.contains(part),
            "{text:?} gave {message:?}, wanted {part:?}"
        );
    }
}

const VENT: &str = "[plant]\nrig = \"thesis_chapter_5\"\nvalve = \"vent_dead_time\"\n\
    valve_dead_time_s = 0.03\nvalve_time_constant_s = 0.02\n";

#[test]
fn vent_valve_keys_are_checked() {
    assert_refused(
        "[plant]\nvalve_exhaust_time_constant_s = -1\n",
        &[
            "[plant] valve_exhaust_time_constant_s = -1",
            "0, or a finite number of at least 1e-9 and at most 10",
        ],
    );
    assert_refused(
        "[plant]\nvalve = \"ideal\"\nvalve_vent_pressure_pa = 1e7\n",
        &[
            "[plant] valve_vent_pressure_pa",
            "below max_pressure_pa (689476)",
        ],
    );
    assert_refused(
        "[plant]\nvalve_vent_pressure_pa = nan\n",
        &["[plant] valve_vent_pressure_pa = NaN"],
    );
    assert_refused(
        "[plant]\nvalve_line_delay_s = 2\n",
        &["[plant] valve_line_delay_s = 2", "at most 1"],
    );
    assert_refused(
        "[plant]\nvalve_line_delay_s = 0.5\n[run]\ncontrol_rate_hz = 100000\n\
         integrator_substeps = 10000\nduration_s = 0.01\n",
        &["[plant] valve_line_delay_s = 0.5", "integrator steps"],
    );
    assert_refused("[plant]\nvalve = \"vent\"\n", &["vent_dead_time"]);
}

/// The chapter 5 step with the Table 4.1 gains, a 0.5 ms line (half a tick: a breakpoint) and
/// a 30 ms exhaust lag: the
/// exact step against the fixed-step valve and plant at 1000 sub-steps, count for count, with
/// the supervisor on and nothing tripped.
#[test]
fn vent_valve_exact_step_matches_the_fixed_step_reference() {
    for scheme in ["smc1", "smc2", "smc3"] {
        let base = format!(
            "{VENT}valve_exhaust_time_constant_s = 0.03\nvalve_line_delay_s = 0.0005\n\
             [controller]\nscheme = \"{scheme}\"\n[trajectory]\ntarget_mm = 38.1\n"
        );
        let exact = simulate(&format!("{base}[run]\nplant_integrator = \"exact\"\n"));
        let fixed = simulate(&format!(
            "{base}[run]\nplant_integrator = \"fixed_step\"\nintegrator_substeps = 1000\n"
        ));
        assert_eq!(exact.metrics.fault, "none", "{scheme}");
        assert_eq!(fixed.metrics.fault, "none", "{scheme}");
        let mut max_dx: f64 = 0.0;
        for (a, b) in exact.trace.rows.iter().zip(&fixed.trace.rows) {
            assert_eq!(
                a.encoder_counts, b.encoder_counts,
                "{scheme} at {} s",
                a.t_s
            );
            max_dx = max_dx.max((a.x_m - b.x_m).abs());
        }
        assert!(max_dx < 1e-7, "{scheme}: {max_dx:e} m");
    }
}

/// From vent, the first 30 ms of the step move nothing: both chambers read 0 Pa (to the
/// sensors' noise) though the law commands full pressure; a pressurised chamber then follows.
#[test]
fn vent_valve_holds_off_the_first_fill_in_the_loop() {
    let out = simulate(&format!(
        "{VENT}pressure_sensor_noise_pa = 0\n[trajectory]\ntarget_mm = 38.1\n[run]\nduration_s = 0.1\n"
    ));
    for row in &out.trace.rows {
        if row.t_s < 0.03 - 1e-9 {
            assert_eq!(row.p1_pa, 0.0, "t = {}", row.t_s);
        }
    }
    assert!(out.trace.rows.iter().any(|r| r.p1_pa > 1e5));
}

/// Continuous mode integrates the same valve on its Rosenbrock path (its convergence:
/// `continuous_valve_lag.rs`); the step settles.
#[test]
fn vent_valve_runs_in_continuous_mode() {
    let out = simulate(&format!(
        "{VENT}[trajectory]\ntarget_mm = 38.1\n[run]\ncontrol = \"continuous\"\nduration_s = 2\n"
    ));
    assert_eq!(out.metrics.plant_integrator, "rosenbrock");
    assert!(out.metrics.first_time_in_band_s.is_some());
}

const TRAPPED: &str = "[plant]\nrig = \"thesis_chapter_5\"\nidle_chamber = \"trapped\"\n";

#[test]
fn trapped_chamber_keys_are_checked() {
    assert_refused(
        "[plant]\npolytropic_index = 1.5\n",
        &[
            "[plant] polytropic_index = 1.5",
            "from 1 (isothermal) to 1.4",
        ],
    );
    assert_refused(
        "[plant]\nchamber_dead_volume_m3 = 0\n",
        &["[plant] chamber_dead_volume_m3 = 0", "> 0 and at most 0.01"],
    );
    assert_refused(
        "[plant]\nvalve = \"second_order\"\nidle_chamber = \"trapped\"\n",
        &["[plant] idle_chamber", "second_order"],
    );
    assert_refused(
        "[plant]\nidle_chamber = \"closed\"\n",
        &["vented", "trapped"],
    );
}

/// The chapter 5 step with a trapped idle chamber (fopdt and vent_dead_time valves): the
/// supervisor (which skips the residual checks of a shut chamber) trips nothing, and the
/// trapped segments go adaptive. (The closed loop with trapped air is sensitive: a shut
/// chamber keeps whatever it held, so nm-sized integrator differences grow; the integrators
/// are compared open loop in the plant's tests/trapped.rs.)
#[test]
fn trapped_chamber_runs_in_the_sampled_loop() {
    for valve in [
        "valve = \"fopdt\"",
        "valve = \"vent_dead_time\"\nvalve_dead_time_s = 0.03",
    ] {
        for scheme in ["smc1", "smc2", "smc3"] {
            let out = simulate(&format!(
                "{TRAPPED}{valve}\npolytropic_index = 1.4\n[controller]\nscheme = \"{scheme}\"\n\
                 [trajectory]\ntarget_mm = 38.1\n"
            ));
            assert_eq!(out.metrics.fault, "none", "{valve} {scheme}");
            assert_eq!(out.metrics.plant_integrator, "exact+adaptive");
        }
    }
}

/// The idle chamber's pressure rises as the piston compresses it (isothermal: P2 + P_atm =
/// P_atm V2(x0) / V2(x)); in continuous mode the ideal valve with a trapped chamber keeps the
/// fixed step (the ideal valve's Rosenbrock loop has no chamber states to trap air in; behind
/// the lag valves it takes theirs: `continuous_valve_lag.rs`).
#[test]
fn trapped_idle_chamber_in_the_loop() {
    let out = simulate(&format!(
        "{TRAPPED}pressure_sensor_noise_pa = 0\n[trajectory]\ntarget_mm = 38.1\n[run]\nduration_s = 0.2\n"
    ));
    let (a2, v0, stroke) = (
        std::f64::consts::FRAC_PI_4 * (0.0093f64.powi(2) - 0.003175f64.powi(2)),
        1e-6,
        0.114,
    );
    let v2 = |x: f64| v0 + a2 * (stroke - x);
    let x0 = out.trace.rows[0].x_m;
    // Until chamber 2 is first commanded above the vent threshold, it holds its first air.
    let shut = out.trace.rows.iter().take_while(|r| r.p2_cmd_pa <= 2000.0);
    let mut checked = 0;
    for row in shut {
        if row.x_m > x0 + 1e-3 {
            checked += 1;
            let expected = 101_325.0 * v2(x0) / v2(row.x_m) - 101_325.0;
            assert!(
                (row.p2_pa - expected).abs() < 1e-6 * 101_325.0,
                "t = {}",
                row.t_s
            );
        }
    }
    assert!(checked > 5, "{checked} rows checked");
    let continuous = simulate(&format!(
        "{TRAPPED}valve = \"ideal\"\n[trajectory]\ntarget_mm = 38.1\n[run]\ncontrol = \"continuous\"\n\
         duration_s = 1\n"
    ));
    assert_eq!(continuous.metrics.plant_integrator, "fixed_step_continuous");
}

#[test]
fn line_keys_are_checked() {
    assert_refused(
        "[plant]\nline_length_m = -1\n",
        &["[plant] line_length_m = -1", ">= 0 and at most 100"],
    );
    assert_refused(
        "[plant]\nline_length_m = 1e3\n",
        &["[plant] line_length_m", "at most 100"],
    );
    assert_refused(
        "[plant]\nline_inner_diameter_m = 0\n",
        &["[plant] line_inner_diameter_m = 0", "> 0 and at most 0.05"],
    );
    assert_refused(
        "[plant]\nvalve = \"ideal\"\nline_length_m = 3\n",
        &[
            "[plant] line_length_m = 3",
            "\"fopdt\" or \"vent_dead_time\"",
        ],
    );
}

/// A 3.43 m line of 4 mm bore: a transport delay of L / c = 10 ms (ten ticks, exact to one
/// step), an added lag of 32 mu L^2 / (d^2 P_m) (P_m the mean absolute working pressure) and
/// the line's volume in the dead volume; the step response of the chamber behind it is 0 for
/// the delay, then the first-order rise with the summed time constant.
#[test]
fn a_line_delays_and_attenuates_as_its_formula_says() {
    let (l, d, tau) = (3.43, 0.004, 0.02);
    let lag = 32.0 * 1.81e-5 * l * l / (d * d * (101_325.0 + 0.5 * 689_476.0));
    for (valve, dead) in [("fopdt", 0.0), ("vent_dead_time", 0.03)] {
        let text = format!(
            "[plant]\nvalve = \"{valve}\"\nvalve_dead_time_s = {dead}\nvalve_time_constant_s = {tau}\n\
             line_length_m = {l}\nidle_chamber = \"trapped\"\n"
        );
        let config = pneubench_sim::Config::from_toml_str(&text, "m.toml").unwrap();
        let e = Experiment::from_config(&config, "m.toml").unwrap();
        let v = e.plant.valve;
        assert!((v.time_constant_s - (tau + lag)).abs() < 1e-15, "{valve}");
        assert!(
            (v.exhaust_time_constant_s - (tau + lag)).abs() < 1e-15,
            "{valve}"
        );
        assert!(
            (v.loop_delay_s() - 0.01).abs() < 1e-15,
            "{valve}: {}",
            v.loop_delay_s()
        );
        let volume = std::f64::consts::FRAC_PI_4 * d * d * l;
        assert!((e.plant.chambers.dead_volume_m3 - (1e-6 + volume)).abs() < 1e-18);
        // The supervisor models the same line: ten ticks always in the loop.
        assert_eq!(e.supervisor.valve_dead_time_ticks, 10, "{valve}");
        let mut params = e.plant;
        params.chambers.idle = pneubench_plant::IdleChamber::Vented;
        params.friction.static_forward_n = 1e3;
        let mut plant = pneubench_plant::Plant::new(params, 1e-3, 0.05);
        let u = 2.0e5;
        for n in 1..=200 {
            plant.advance_exact([u, 0.0], 1e-3, 1e-10, true);
            let t = n as f64 * 1e-3;
            let start = 0.01 + dead;
            let expected = if t <= start + 1e-12 {
                0.0
            } else {
                u * (1.0 - (-(t - start) / (tau + lag)).exp())
            };
            let got = plant.state().chamber1_pa;
            assert!(
                (got - expected).abs() < 1e-6,
                "{valve} t = {t}: {got} vs {expected}"
            );
        }
    }
    // Without a line nothing changes.
    let plain = experiment("[plant]\nvalve = \"fopdt\"\n").unwrap();
    assert_eq!(plain.plant.valve.dead_time_s, 0.0);
    assert_eq!(plain.plant.valve.time_constant_s, 0.02);
}

/// The chapter 5 step through 5 m lines (vent_dead_time valve): runs in the sampled loop with
/// the supervisor on, tripping nothing.
#[test]
fn long_lines_run_in_the_loop() {
    let out = simulate(&format!(
        "{VENT}line_length_m = 5\n[trajectory]\ntarget_mm = 38.1\n"
    ));
    assert_eq!(out.metrics.fault, "none");
}

/// The friction grade's key: refused where it would take the Coulomb friction below 0 at the
/// far end; accepted, it reaches the plant and the chapter 5 step runs (adaptive segments).
#[test]
fn friction_grade_is_checked_and_used() {
    assert_refused(
        "[plant]\nfriction_position_slope_n_per_m = -10\n",
        &[
            "[plant] friction_position_slope_n_per_m = -10",
            "never below 0",
        ],
    );
    assert_refused(
        "[plant]\nfriction_position_slope_n_per_m = nan\n",
        &["[plant] friction_position_slope_n_per_m = NaN"],
    );
    let out = simulate(
        "[plant]\nrig = \"thesis_chapter_5\"\nfriction_position_slope_n_per_m = 5\n\
         coulomb_friction_backward_n = 1.0\nstatic_friction_backward_n = 1.1\n\
         [trajectory]\ntarget_mm = 38.1\n",
    );
    assert_eq!(out.metrics.plant_integrator, "exact+adaptive");
    assert_eq!(out.metrics.fault, "none");
}

/// A second-order valve with its first time constant 0 is the first-order lag of its second
/// (`valve_dead_time_s`), and it is modelled so everywhere: the plant's exact step, the law's
/// default valve model and the supervisor's. On the thesis rig in sampled mode, a step with
/// psmc (which rolls its valve model) and a 1 Hz sine with scheme 2 run bit for bit as the
/// fopdt valve of that lag without dead time. (The supervisor and the law took the lag as 0
/// before: on the sine the two runs were 25.7 mm apart.)
#[test]
fn a_second_order_valve_without_its_first_lag_is_the_lag_of_its_second() {
    let runs = [
        "[controller]\nscheme = \"psmc\"\n[trajectory]\ntarget_mm = 38.1\n",
        "[controller]\nscheme = \"smc2\"\n[trajectory]\nkind = \"sine\"\nfrequency_hz = 1.0\n",
    ];
    for run in runs {
        let with = |valve: &str| {
            simulate(&format!(
                "[plant]\nrig = \"thesis_chapter_5\"\n{valve}\n{run}[run]\nduration_s = 2.0\n"
            ))
        };
        let second =
            with("valve = \"second_order\"\nvalve_time_constant_s = 0\nvalve_dead_time_s = 0.02");
        let first = with("valve = \"fopdt\"\nvalve_time_constant_s = 0.02\nvalve_dead_time_s = 0");
        assert_eq!(second.trace.rows, first.trace.rows, "{run}");
        assert!(
            second.trace.rows.iter().any(|r| r.x_m > 0.01),
            "{run}: it moved"
        );
    }
}
