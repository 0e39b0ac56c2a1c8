//! Identification on simulated rigs the fit did not see: parameters drawn within 40 % of the
//! thesis's, sensor noise on; every estimate within 5 % and the dead time within one sample.

use pneubench_lab::identify::{fit, read, run_experiments, write};
use pneubench_sim::{Config, Experiment};

/// A small deterministic generator (SplitMix64) for the draws.
fn draws(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        (z ^ (z >> 31)) as f64 / u64::MAX as f64
    }
}

fn within(name: &str, got: f64, truth: f64, fraction: f64) {
    if std::env::var("IDENTIFY_SWEEP").is_ok() {
        if (got - truth).abs() > fraction * truth.abs() {
            eprintln!("{name}: {:+.2} %", 100.0 * (got / truth - 1.0));
        }
        return;
    }
    assert!(
        (got - truth).abs() <= fraction * truth.abs(),
        "{name}: {got} vs {truth} ({:+.1} %)",
        100.0 * (got / truth - 1.0)
    );
}

#[test]
fn estimates_within_five_percent_on_unseen_rigs() {
    let seeds: u64 = std::env::var("IDENTIFY_SWEEP")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(6);
    for seed in 1..=seeds {
        let mut u = draws(seed);
        let mut spread = |value: f64| value * (0.6 + 0.8 * u());
        let viscous = spread(22.8);
        let viscous_backward = spread(22.8);
        let coulomb = spread(0.8);
        let coulomb_backward = spread(0.8);
        let static_forward = coulomb * (1.05 + 0.35 * u_fraction(seed, 1));
        let static_backward = coulomb_backward * (1.05 + 0.35 * u_fraction(seed, 2));
        let tau = spread(0.02);
        let dead = (spread(0.03) * 1000.0).round() / 1000.0;
        let gain = 0.9 + 0.2 * u_fraction(seed, 3);
        let mass = spread(0.268);
        let text = format!(
            "[plant]\nmoving_mass_kg = {mass}\nviscous_friction_ns_per_m = {viscous}\n\
             viscous_friction_backward_ns_per_m = {viscous_backward}\ncoulomb_friction_n = {coulomb}\n\
             coulomb_friction_backward_n = {coulomb_backward}\nstatic_friction_n = {static_forward}\n\
             static_friction_backward_n = {static_backward}\nvalve = \"fopdt\"\nvalve_gain = {gain}\n\
             valve_time_constant_s = {tau}\nvalve_dead_time_s = {dead}\npressure_sensor_noise_pa = 400\n\
             [run]\nseed = {seed}\n"
        );
        let experiment =
            Experiment::from_config(&Config::from_toml_str(&text, "<test>").unwrap(), "<test>")
                .unwrap();
        let (manifest, logs) = run_experiments(&experiment);
        // Through the files, as `identify run` and `identify fit` do.
        let dir =
            std::env::temp_dir().join(format!("pneubench-identify-{}-{seed}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap(); // `write` takes a directory that exists
        write(&dir, &manifest, &logs).unwrap();
        let (manifest, logs) = read(&dir).unwrap();
        let e = fit(&manifest, &logs).unwrap();
        let label = |n: &str| format!("seed {seed} {n}");
        within(&label("valve_gain"), e.valve_gain.value, gain, 0.05);
        within(
            &label("valve_time_constant_s"),
            e.valve_time_constant_s.value,
            tau,
            0.05,
        );
        assert!(
            (e.valve_dead_time_s.value - dead).abs() <= 0.001 + 1e-9,
            "seed {seed} dead time {} vs {dead}",
            e.valve_dead_time_s.value
        );
        within(
            &label("viscous"),
            e.viscous_friction_ns_per_m.value,
            viscous,
            0.05,
        );
        within(
            &label("viscous_backward"),
            e.viscous_friction_backward_ns_per_m.value,
            viscous_backward,
            0.05,
        );
        within(&label("coulomb"), e.coulomb_friction_n.value, coulomb, 0.05);
        within(
            &label("coulomb_backward"),
            e.coulomb_friction_backward_n.value,
            coulomb_backward,
            0.05,
        );
        within(
            &label("static"),
            e.static_friction_n.value,
            static_forward,
            0.05,
        );
        within(
            &label("static_backward"),
            e.static_friction_backward_n.value,
            static_backward,
            0.05,
        );
        // The PRBS run gives the valve as well.
        let [prbs_gain, prbs_tau, prbs_dead, _] = e.prbs_valve.expect("PRBS fitted");
        within(&label("prbs valve_gain"), prbs_gain, gain, 0.05);
        within(&label("prbs valve_time_constant_s"), prbs_tau, tau, 0.05);
        assert!(
            (prbs_dead - dead).abs() <= 0.001 + 1e-9,
            "seed {seed} PRBS dead time {prbs_dead} vs {dead}"
        );
        // The intervals hold the value they were fitted around.
        for est in [
            e.valve_gain,
            e.valve_time_constant_s,
            e.viscous_friction_ns_per_m,
            e.coulomb_friction_n,
        ] {
            assert!(est.ci95_low <= est.value && est.value <= est.ci95_high);
        }
    }
}

fn u_fraction(seed: u64, salt: u64) -> f64 {
    draws(seed * 1000 + salt)()
}

/// Bad logs get an error that names the file and says what the fit needs.
#[test]
fn bad_logs_are_explained() {
    let experiment = Experiment::from_config(&Config::default(), "<test>").unwrap();
    let (manifest, logs) = run_experiments(&experiment);
    let dir = std::env::temp_dir().join(format!("pneubench-identify-bad-{}", std::process::id()));
    let fresh = || {
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        write(&dir, &manifest, &logs).unwrap();
    };
    let error = || match read(&dir).and_then(|(m, l)| fit(&m, &l)) {
        Ok(_) => panic!("a bad log was fitted"),
        Err(e) => e.to_string(),
    };
    fresh();
    let step = dir.join("valve_step.csv");
    let text = std::fs::read_to_string(&step).unwrap();
    std::fs::write(&step, text.replacen("p2_sensor_pa", "p2_pa", 1)).unwrap();
    let message = error();
    assert!(
        message.contains("valve_step.csv") && message.contains("missing column(s) p2_sensor_pa"),
        "{message}"
    );

    fresh();
    let lines: Vec<&str> = text.lines().take(20).collect();
    std::fs::write(&step, lines.join("\n") + "\n").unwrap();
    assert!(error().contains("too short"), "{}", error());

    fresh();
    let mut nan = text.lines().map(str::to_string).collect::<Vec<_>>();
    nan[100] = nan[100].replacen(|c: char| c.is_ascii_digit(), "NaN", 1);
    std::fs::write(&step, nan.join("\n") + "\n").unwrap();
    let message = error();
    assert!(
        message.contains("valve_step.csv")
            && (message.contains("finite") || message.contains("row 101")),
        "{message}"
    );

    fresh();
    let run = dir.join("constant_forward_15psi.csv");
    let still: Vec<String> = std::fs::read_to_string(&run)
        .unwrap()
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                l.to_string()
            } else {
                let mut f: Vec<&str> = l.split(',').collect();
                f[5] = "0";
                f[6] = "0";
                f.join(",")
            }
        })
        .collect();
    std::fs::write(&run, still.join("\n") + "\n").unwrap();
    let message = error();
    assert!(
        message.contains("constant_forward_15psi.csv") && message.contains("no motion"),
        "{message}"
    );
}

/// The fitted `[plant]` section is one `simulate` takes (parsed and validated as a config);
/// a log with a pressure of 1e300 Pa is refused on reading (file, row, column, bound named);
/// and estimates no config accepts are refused with the key named, not printed.
#[test]
fn the_printed_section_is_a_config_and_implausible_logs_are_refused() {
    let experiment = Experiment::from_config(&Config::default(), "<test>").unwrap();
    let (manifest, logs) = run_experiments(&experiment);
    let estimates = fit(&manifest, &logs).unwrap();
    let section = estimates.to_checked_plant_toml("logs").expect("accepted");
    assert_eq!(section, estimates.to_plant_toml());
    let config = Config::from_toml_str(&section, "fitted").unwrap();
    assert!(Experiment::from_config(&config, "fitted").is_ok());

    let mut absurd = estimates.clone();
    absurd.valve_time_constant_s.value = 1e300;
    let message = absurd
        .to_checked_plant_toml("logs")
        .expect_err("refused")
        .to_string();
    assert!(
        message.contains("logs") && message.contains("valve_time_constant_s"),
        "{message}"
    );

    let dir = std::env::temp_dir().join(format!("pneubench-identify-1e300-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    write(&dir, &manifest, &logs).unwrap();
    let step = dir.join("valve_step.csv");
    let text = std::fs::read_to_string(&step).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut fields: Vec<String> = lines[50].split(',').map(str::to_string).collect();
    fields[3] = "1e300".to_string();
    lines[50] = fields.join(",");
    std::fs::write(&step, lines.join("\n") + "\n").unwrap();
    let message = read(&dir).expect_err("refused").to_string();
    for part in ["valve_step.csv", "row 51", "p1_sensor_pa = 1e300", "<= 1e8"] {
        assert!(message.contains(part), "{part}: {message}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
