//! The one validation layer: every key checked before anything runs, used or not by the chosen
//! scheme, valve, trajectory kind or lock setting; bounded values and bounded files.

use pneubench_sim::{Config, Experiment};

fn refusal(text: &str) -> String {
    let config = match Config::from_toml_str(text, "bad.toml") {
        Ok(config) => config,
        Err(e) => return e.to_string(),
    };
    match Experiment::from_config(&config, "bad.toml") {
        Ok(_) => panic!("accepted: {text:?}"),
        Err(e) => e.to_string(),
    }
}

fn assert_refused(text: &str, expected: &[&str]) {
    let message = refusal(text);
    assert!(message.contains("bad.toml"), "{message}");
    for part in expected {
        assert!(
            message.contains(part),
            "{text:?} gave {message:?}, wanted {part:?}"
        );
    }
}

/// Non-finite or out-of-range values in keys the chosen scheme, estimator, trajectory kind,
/// lock or fault kind does not use are refused (they used to be accepted and written back as
/// `nan`).
#[test]
fn invalid_values_in_unused_keys_are_refused() {
    let cases = [
        (
            "[controller]\nscheme = \"smc1\"\nexponent = nan\n",
            "[controller] exponent = NaN",
        ),
        (
            "[controller]\nscheme = \"smc2\"\nzeta = inf\n",
            "[controller] zeta = inf",
        ),
        (
            "[controller]\nscheme = \"smc1\"\nzeta = -3\n",
            "[controller] zeta = -3",
        ),
        (
            "[controller]\nvelocity_estimator = \"difference\"\nvelocity_filter_cutoff_hz = nan\n",
            "[controller] velocity_filter_cutoff_hz = NaN",
        ),
        (
            "[controller]\nvelocity_estimator = \"observer\"\nvelocity_lipschitz_m_per_s3 = 0\n",
            "[controller] velocity_lipschitz_m_per_s3 = 0",
        ),
        (
            "[controller]\nvelocity_estimator = \"levant\"\nvelocity_lipschitz_m_per_s3 = nan\n",
            "[controller] velocity_lipschitz_m_per_s3 = NaN",
        ),
        (
            "[controller]\nvelocity_estimator = \"edge_timing\"\nvelocity_edge_timeout_s = 0\n",
            "[controller] velocity_edge_timeout_s = 0",
        ),
        (
            "[controller]\nvelocity_edge_timeout_s = 1e-7\n",
            "[controller] velocity_edge_timeout_s = 0.0000001",
        ),
        (
            "[plant]\nencoder_edge_timer_hz = -1\n",
            "[plant] encoder_edge_timer_hz = -1",
        ),
        (
            "[controller]\nscheme = \"dsmc\"\nreference_preview_s = -0.01\n",
            "[controller] reference_preview_s = -0.01",
        ),
        (
            "[controller]\nscheme = \"psmc\"\nreference_preview_s = 2.0\n",
            "[controller] reference_preview_s = 2",
        ),
        (
            "[trajectory]\nkind = \"step\"\namplitude_mm = nan\n",
            "[trajectory] amplitude_mm = NaN",
        ),
        (
            "[trajectory]\nkind = \"step\"\nfrequency_hz = -1\n",
            "[trajectory] frequency_hz = -1",
        ),
        (
            "[trajectory]\nkind = \"step\"\noffset_mm = inf\n",
            "[trajectory] offset_mm = inf",
        ),
        (
            "[trajectory]\nkind = \"sine\"\ntarget_mm = nan\n",
            "[trajectory] target_mm = NaN",
        ),
        (
            "[trajectory]\nkind = \"sine\"\nstep_time_s = -1\n",
            "[trajectory] step_time_s = -1",
        ),
        (
            "[lock]\npresent = false\nholding_force_n = nan\n",
            "[lock] holding_force_n = NaN",
        ),
        (
            "[lock]\npresent = false\nengage_delay_s = -1\n",
            "[lock] engage_delay_s = -1",
        ),
        (
            "[[faults]]\nkind = \"encoder_lost\"\nstart_s = 0.1\nforce_n = nan\n",
            "[faults] faults[0].force_n = NaN",
        ),
        (
            "[[faults]]\nkind = \"encoder_lost\"\nstart_s = 0.1\nsupply_pa = -5\n",
            "[faults] faults[0].supply_pa = -5",
        ),
    ];
    for (text, expected) in cases {
        assert_refused(text, &[expected, "expected"]);
    }
}

/// The robust recipe's keys: a landing needs both keys and no more speed than the move's, the
/// friction estimate needs the mass estimate, and the dead-time estimate's range is ordered,
/// at most 64 candidates and 127 periods, its memory above 0.
#[test]
fn the_robust_recipes_keys_are_checked() {
    let dsmc =
        "[controller]\nscheme = \"dsmc\"\nmove_acceleration_mps2 = 20.0\nmove_speed_mps = 0.3\n";
    for (extra, expected) in [
        (
            "move_landing_m = 0.003\n",
            "[controller] move_landing_speed_mps = 0",
        ),
        (
            "move_landing_speed_mps = 0.02\n",
            "[controller] move_landing_m = 0",
        ),
        (
            "move_landing_speed_mps = 0.5\nmove_landing_m = 0.003\n",
            "[controller] move_landing_speed_mps = 0.5",
        ),
        (
            "move_landing_speed_mps = 0.02\nmove_landing_m = 0.5\n",
            "[controller] move_landing_m = 0.5",
        ),
        (
            "move_landing_speed_mps = nan\nmove_landing_m = 0.003\n",
            "[controller] move_landing_speed_mps = NaN",
        ),
        (
            "friction_estimate = true\n",
            "[controller] friction_estimate = true",
        ),
        (
            "dead_time_estimate = true\ndead_time_estimate_min_s = 0.04\ndead_time_estimate_max_s = 0.02\n",
            "[controller] dead_time_estimate_max_s = 0.02",
        ),
        (
            "dead_time_estimate = true\ndead_time_estimate_max_s = 0.1\n",
            "[controller] dead_time_estimate_max_s = 0.1",
        ),
        (
            "dead_time_estimate = true\ndead_time_estimate_min_s = 0.1\ndead_time_estimate_max_s = 0.13\n",
            "[controller] dead_time_estimate_max_s = 0.13",
        ),
        (
            "dead_time_estimate_memory_s = 0\n",
            "[controller] dead_time_estimate_memory_s = 0",
        ),
        (
            "dead_time_estimate_min_s = -1\n",
            "[controller] dead_time_estimate_min_s = -1",
        ),
        (
            "friction_estimate_travel_m = -0.02\n",
            "[controller] friction_estimate_travel_m = -0.02",
        ),
        (
            "friction_estimate_travel_m = 11\n",
            "[controller] friction_estimate_travel_m = 11",
        ),
        ("move_hold_s = 11\n", "[controller] move_hold_s = 11"),
        (
            "move_hold_band_m = 0.002\n",
            "[controller] move_hold_band_m = 0.002",
        ),
    ] {
        assert_refused(&format!("{dsmc}{extra}"), &[expected, "expected"]);
    }
    assert_refused(
        "[controller]\nscheme = \"dsmc\"\nmove_hold_s = 0.05\n",
        &["[controller] move_hold_s = 0.05", "move profile"],
    );
    let recipe = format!(
        "{dsmc}move_landing_speed_mps = 0.02\nmove_landing_m = 0.003\nmass_estimate = true\n\
         friction_estimate = true\ndead_time_estimate = true\nmove_hold_s = 0.05\n\
         friction_estimate_slope = false\nfriction_estimate_travel_m = 0.0\n"
    );
    let config = Config::from_toml_str(&recipe, "good.toml").unwrap();
    assert!(Experiment::from_config(&config, "good.toml").is_ok());
}

/// The cascaded pressure loop's gains: finite, 0 to 100 and 0 to 1e4 1/s, and sampled mode
/// only (the loop reads the board's sensors every period); the bias pressure sampled mode only.
#[test]
fn the_pressure_loops_keys_are_checked() {
    for (text, expected) in [
        (
            "[controller]\npressure_loop_gain = -1\n",
            "[controller] pressure_loop_gain = -1",
        ),
        (
            "[controller]\npressure_loop_gain = 101\n",
            "[controller] pressure_loop_gain = 101",
        ),
        (
            "[controller]\npressure_loop_gain = nan\n",
            "[controller] pressure_loop_gain = NaN",
        ),
        (
            "[controller]\npressure_loop_integral_per_s = 2e4\n",
            "[controller] pressure_loop_integral_per_s = 20000",
        ),
        (
            "[controller]\npressure_loop_gain = 1\n[run]\ncontrol = \"continuous\"\n",
            "[controller] pressure_loop_gain = 1",
        ),
        (
            "[controller]\npressure_loop_integral_per_s = 5\n[run]\ncontrol = \"continuous\"\n",
            "[controller] pressure_loop_integral_per_s = 5",
        ),
        // psmc's predictor is the board's (continuous mode ran scheme 1 with its gains).
        (
            "[controller]\nscheme = \"psmc\"\n[run]\ncontrol = \"continuous\"\n",
            "[controller] scheme = \"psmc\"",
        ),
        // The bias too is the board's (continuous mode used to ignore it).
        (
            "[controller]\nbias_pressure_pa = 100000\n[run]\ncontrol = \"continuous\"\n",
            "[controller] bias_pressure_pa = 100000",
        ),
    ] {
        assert_refused(text, &[expected, "expected"]);
    }
    let good = "[controller]\nscheme = \"pid\"\npressure_loop_gain = 1\npressure_loop_integral_per_s = 50\n";
    let config = Config::from_toml_str(good, "good.toml").unwrap();
    let experiment = Experiment::from_config(&config, "good.toml").unwrap();
    assert!(experiment.pressure_loop.is_some());
}

/// Nothing that is accepted is written back as `nan` or `inf`.
#[test]
fn an_accepted_config_writes_back_finite_values() {
    let config = Config::from_toml_str("[controller]\nscheme = \"smc1\"\n", "x").unwrap();
    Experiment::from_config(&config, "x").unwrap();
    let text = config.effective().to_toml_string();
    assert!(!text.contains("nan") && !text.contains("inf"), "{text}");
}

/// A dead time of 1e300 s used to panic with "capacity overflow" (1e5 to 1e12 aborted on
/// allocation); now it is refused, as is a dead time that fits the bound in seconds but not
/// in integrator steps.
#[test]
fn absurd_dead_times_are_refused_not_allocated() {
    for value in ["1e300", "1e12", "1e5", "2.0"] {
        assert_refused(
            &format!("[plant]\nvalve = \"fopdt\"\nvalve_dead_time_s = {value}\n"),
            &["[plant] valve_dead_time_s", "at most 1"],
        );
    }
    // Unused by the ideal valve, still checked.
    assert_refused(
        "[plant]\nvalve = \"ideal\"\nvalve_dead_time_s = 1e300\n",
        &["[plant] valve_dead_time_s"],
    );
    assert_refused(
        "[plant]\nvalve_dead_time_s = 0.5\n[run]\ncontrol_rate_hz = 100000\nintegrator_substeps = 10000\nduration_s = 0.01\n",
        &["[plant] valve_dead_time_s = 0.5", "integrator steps"],
    );
}

/// A 1e6 Hz sine at 1 kHz used to be accepted and alias; now it is refused with the reason.
#[test]
fn a_sine_faster_than_the_control_rate_allows_is_refused() {
    assert_refused(
        "[trajectory]\nkind = \"sine\"\nfrequency_hz = 1e6\n",
        &[
            "[trajectory] frequency_hz = 1000000",
            "at most 100 Hz",
            "control_rate_hz = 1000",
            "aliases",
        ],
    );
    assert_refused(
        "[trajectory]\nkind = \"sine\"\nfrequency_hz = 11\n[run]\ncontrol_rate_hz = 100\n",
        &["at most 10 Hz"],
    );
    let ok = Config::from_toml_str(
        "[trajectory]\nkind = \"sine\"\nfrequency_hz = 100\n[run]\nduration_s = 0.1\n",
        "ok",
    )
    .unwrap();
    Experiment::from_config(&ok, "ok").expect("ten periods per cycle is accepted");
}

/// Counts and sizes have limits.
#[test]
fn counts_are_bounded() {
    let mut points = String::from("[trajectory]\nkind = \"points\"\n");
    for i in 0..100_001 {
        points.push_str(&format!(
            "[[trajectory.points]]\nt_s = {i}\nposition_mm = 1\n"
        ));
    }
    assert_refused(
        &points,
        &["[trajectory] points = 100001 entries", "at most 100000"],
    );
    let fault = "[[faults]]\nkind = \"encoder_lost\"\nstart_s = 0.1\n";
    assert_refused(&fault.repeat(1001), &["at most 1000 [[faults]]"]);
    assert_refused(
        "[[faults]]\nkind = \"encoder_jump\"\nstart_s = 0.1\ncounts = 9000000000000000000\n",
        &["faults[0].counts"],
    );
    assert_refused(
        "[run]\ncontrol_rate_hz = 1e7\nduration_s = 1e-6\n",
        &["[run] control_rate_hz"],
    );
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "pneubench-validation-{}-{name}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A config larger than the limit fails fast with a clear error, whatever it holds: a file of
/// newlines one byte over the limit, a 100 MB (sparse) file, and an endless device.
#[test]
fn huge_config_files_are_refused_after_the_limit() {
    let limit = pneubench_sim::config::MAX_CONFIG_BYTES;
    let dir = scratch("huge");
    let newlines = dir.join("newlines.toml");
    std::fs::write(&newlines, vec![b'\n'; limit as usize + 1]).unwrap();
    let sparse = dir.join("sparse.toml");
    std::fs::File::create(&sparse)
        .unwrap()
        .set_len(100_000_000)
        .unwrap();
    let mut paths = vec![newlines.clone(), sparse];
    if std::path::Path::new("/dev/zero").exists() {
        paths.push("/dev/zero".into());
    }
    for path in paths {
        let message = Config::from_path(&path).unwrap_err().to_string();
        assert!(
            message.contains(&path.display().to_string())
                && message.contains(&format!("larger than the limit of {limit} bytes")),
            "{message}"
        );
    }
    // Exactly the limit is read (and parsed: newlines are an empty config).
    std::fs::write(&newlines, vec![b'\n'; limit as usize]).unwrap();
    assert_eq!(Config::from_path(&newlines).unwrap(), Config::default());
    std::fs::remove_dir_all(&dir).ok();
}

/// The effective config holds every resolved value and runs the same experiment.
#[test]
fn the_effective_config_runs_the_same_experiment() {
    let text = "[plant]\nrig = \"thesis_chapter_5\"\nadded_mass_kg = 0.2\n\
                [controller]\nscheme = \"smc3\"\ngains = \"table_5_13\"\n[run]\nduration_s = 0.4\n";
    let config = Config::from_toml_str(text, "x").unwrap();
    let effective = config.effective().to_toml_string();
    for key in [
        "lambda = ",
        "k = ",
        "boundary = ",
        "exponent = ",
        "zeta = ",
        "model_mass_kg = 0.468",
        "model_viscous_friction_ns_per_m = ",
        "model_coulomb_friction_n = ",
        "rms_window_start_s = ",
        "pressure_sensor_noise_pa = 300.0",
    ] {
        assert!(effective.contains(key), "{key} missing from\n{effective}");
    }
    let again = Config::from_toml_str(&effective, "effective").unwrap();
    assert_eq!(
        again.effective(),
        again,
        "the effective config is a fixed point"
    );
    let a = Experiment::from_config(&config, "x").unwrap();
    let b = Experiment::from_config(&again, "effective").unwrap();
    assert_eq!(a, b);
    assert_eq!(a.simulate(), b.simulate());
}

/// Files merge key by key, later over earlier; a named rig stands under the keys given.
#[test]
fn layered_files_and_rigs() {
    let dir = scratch("layers");
    let rig = dir.join("rig.toml");
    std::fs::write(
        &rig,
        "[plant]\nrig = \"thesis_chapter_5\"\nadded_mass_kg = 0.5\n",
    )
    .unwrap();
    let gains = dir.join("gains.toml");
    std::fs::write(&gains, "[controller]\nscheme = \"smc1\"\nk = 30\n").unwrap();
    let experiment = dir.join("experiment.toml");
    std::fs::write(
        &experiment,
        "[plant]\nadded_mass_kg = 0.1\n[controller]\nlambda = 9\n",
    )
    .unwrap();
    let config = Config::from_paths(&[rig.clone(), gains.clone(), experiment.clone()]).unwrap();
    assert_eq!(config.plant.added_mass_kg, 0.1);
    assert_eq!(config.plant.pressure_sensor_noise_pa, 300.0);
    assert_eq!(config.controller.k, Some(30.0));
    assert_eq!(config.controller.lambda, Some(9.0));
    assert_eq!(
        config.controller.scheme,
        pneubench_sim::config::Scheme::Smc1
    );
    // The rig's values equal the chapter 5 keys written out.
    let explicit = Config::from_toml_str(
        "[plant]\nvalve = \"fopdt\"\nvalve_time_constant_s = 0.02\nvalve_dead_time_s = 0.0\n\
         static_friction_n = 0.9\nencoder_counts_per_inch = 2000\nadc_bits = 10\n\
         pressure_sensor_noise_pa = 300\nload_cell_noise_n = 0.02\nadded_mass_kg = 0.5\n",
        "explicit",
    )
    .unwrap();
    let named = Config::from_path(&rig).unwrap();
    assert_eq!(
        pneubench_sim::config::PlantConfig {
            rig: None,
            ..named.plant
        },
        explicit.plant
    );
    // An error in one file names it, with its line.
    std::fs::write(&gains, "[controller]\nschem = \"smc1\"\n").unwrap();
    let message = Config::from_paths(&[rig, gains.clone(), experiment])
        .unwrap_err()
        .to_string();
    assert!(
        message.contains(&gains.display().to_string()) && message.contains("line 2"),
        "{message}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A valve time constant or dead time above 0 but below a nanosecond is refused (0 is the
/// valve without it): from about 1e-290 s down, `1 / tau` overflowed the integrators into a
/// NaN trajectory or an infinite lag that held the piston still.
#[test]
fn valve_times_too_short_for_their_rate_are_refused() {
    for key in [
        "valve_time_constant_s",
        "valve_dead_time_s",
        "valve_exhaust_time_constant_s",
    ] {
        for value in ["1e-300", "5e-324", "1e-10"] {
            assert_refused(
                &format!("[plant]\nvalve = \"second_order\"\n{key} = {value}\n"),
                &[key, "0, or a finite number of at least 1e-9"],
            );
        }
        for value in ["0", "1e-9", "0.02"] {
            let text = format!("[plant]\nvalve = \"second_order\"\n{key} = {value}\n");
            let config = Config::from_toml_str(&text, "ok.toml").expect("parses");
            Experiment::from_config(&config, "ok.toml")
                .unwrap_or_else(|e| panic!("{key} = {value} refused: {e}"));
        }
    }
}
