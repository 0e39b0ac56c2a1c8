//! Closed-loop behaviour of the simulated rig: convergence of the integrator, reproducibility,
//! and what sampling and valve dynamics do to the thesis's laws (SPEC-NOTES section 3).

use pneubench_sim::{Config, Experiment, Outcome};

fn simulate(text: &str) -> Outcome {
    let config = Config::from_toml_str(text, "<test>").expect("config parses");
    Experiment::from_config(&config, "<test>")
        .expect("config is valid")
        .simulate()
}

fn chapter_4(scheme: &str, target_mm: f64, substeps: u32) -> String {
    format!(
        "[plant]\nvalve = \"ideal\"\nencoder_counts_per_inch = 0\nstatic_friction_n = 0.8\n\
         [controller]\nscheme = \"{scheme}\"\n[trajectory]\ntarget_mm = {target_mm}\n\
         [run]\ncontrol = \"continuous\"\nintegrator_substeps = {substeps}\n"
    )
}

fn realistic(scheme: &str, target_mm: f64, substeps: u32, valve: &str) -> String {
    format!(
        "[plant]\n{valve}\n[controller]\nscheme = \"{scheme}\"\n[trajectory]\n\
         target_mm = {target_mm}\n[run]\ncontrol = \"sampled\"\nintegrator_substeps = {substeps}\n"
    )
}

/// Halving the integrator step (20 sub-steps per period, the default, against 40) moves
/// `time_to_band_s` by under 1 ms, in both modes, with static friction above Coulomb.
///
/// With encoder quantization the sampled loop is a discontinuous map: which period a count
/// changes in decides the next command, and `time_to_band_s` moves by up to about 10 ms
/// between step sizes once two runs first read different counts. That case is checked on the
/// trajectory instead: until the two runs first read different counts, their positions agree
/// within 1 um.
#[test]
fn integrator_is_converged() {
    let perfect = "valve = \"fopdt\"\nencoder_counts_per_inch = 0";
    for scheme in ["smc1", "smc2", "smc3"] {
        for target in [6.35, 38.1, 69.85] {
            let ch4_static = |substeps| {
                chapter_4(scheme, target, substeps)
                    .replace("static_friction_n = 0.8", "static_friction_n = 0.9")
            };
            let coarse = simulate(&ch4_static(20)).metrics.time_to_band_s.unwrap();
            let fine = simulate(&ch4_static(40)).metrics.time_to_band_s.unwrap();
            assert!(
                (coarse - fine).abs() < 1e-3,
                "continuous {scheme} {target}: {coarse} vs {fine}"
            );
            let coarse = simulate(&realistic(scheme, target, 20, perfect))
                .metrics
                .time_to_band_s
                .unwrap();
            let fine = simulate(&realistic(scheme, target, 40, perfect))
                .metrics
                .time_to_band_s
                .unwrap();
            assert!(
                (coarse - fine).abs() < 1e-3,
                "sampled {scheme} {target}: {coarse} vs {fine}"
            );

            let quantized = "valve = \"fopdt\"";
            let coarse = simulate(&realistic(scheme, target, 20, quantized)).trace;
            let fine = simulate(&realistic(scheme, target, 40, quantized)).trace;
            let same_counts = coarse
                .rows
                .iter()
                .zip(&fine.rows)
                .take_while(|(a, b)| a.encoder_counts == b.encoder_counts);
            let mut compared = 0;
            for (a, b) in same_counts {
                assert!(
                    (a.x_m - b.x_m).abs() < 1e-6,
                    "quantized {scheme} {target} at {} s",
                    a.t_s
                );
                compared += 1;
            }
            assert!(
                compared > 20,
                "quantized {scheme} {target}: counts split after {compared} periods"
            );
        }
    }
}

/// On the sliding surface e = e0 exp(-lambda t) (eq. 4.3), so with a quick reaching phase the
/// time to 0.1 mm is close to ln(e0 / 0.1 mm) / lambda: 12 1/s for schemes 1 and 3, 16 for 2.
#[test]
fn continuous_time_to_band_follows_the_sliding_line() {
    for (scheme, lambda) in [("smc1", 12.0), ("smc2", 16.0), ("smc3", 12.0)] {
        for target in [6.35f64, 38.1, 69.85] {
            let m = simulate(&chapter_4(scheme, target, 10)).metrics;
            let ideal = (target / 0.1).ln() / lambda;
            let got = m.time_to_band_s.unwrap();
            assert!(
                got >= ideal - 1e-3 && got < ideal + 0.02,
                "{scheme} {target}: {got} vs {ideal}"
            );
            assert_eq!(m.overshoot_mm, Some(0.0), "{scheme} {target}");
        }
    }
}

/// The same config and seed give byte-identical traces, noise included; another seed differs.
#[test]
fn runs_are_reproducible_bit_for_bit() {
    let text = |seed: u64| {
        format!(
            "[plant]\npressure_sensor_noise_pa = 800\nload_cell_noise_n = 0.05\n\
             [run]\nseed = {seed}\nduration_s = 0.5\n"
        )
    };
    let csv = |seed| {
        let mut bytes = Vec::new();
        let mut writer = pneubench_sim::trace::csv_writer(&mut bytes);
        simulate(&text(seed)).trace.write_to(&mut writer).unwrap();
        drop(writer);
        bytes
    };
    assert_eq!(csv(3), csv(3));
    assert_ne!(csv(3), csv(4));
}

fn sign_changes(outcome: &Outcome) -> usize {
    outcome
        .trace
        .rows
        .windows(2)
        .filter(|w| (w[0].u_n > 0.0) != (w[1].u_n > 0.0))
        .count()
}

/// SPEC-NOTES section 3: sampled at 1 kHz with an ideal valve, the boundary layer is unstable
/// (k / (m d) T well above 2): the force switches chamber nearly every period, scheme 1 ends
/// in a limit cycle outside the band and schemes 2 and 3 overshoot. A 20 ms valve lag filters
/// that chatter and the steps settle within 0.1 mm with no overshoot; a 30 ms dead time makes
/// every scheme oscillate by many millimetres.
#[test]
fn sampling_and_valve_dynamics() {
    for scheme in ["smc1", "smc2", "smc3"] {
        let ideal = simulate(&realistic(scheme, 38.1, 20, "valve = \"ideal\""));
        let chatter = sign_changes(&ideal);
        assert!(
            chatter > 800,
            "{scheme} ideal: {chatter} chamber switches in 2 s"
        );
        let m = &ideal.metrics;
        if scheme == "smc1" {
            assert!(
                m.time_to_band_s.is_none(),
                "{scheme} ideal settles: {:?}",
                m.time_to_band_s
            );
        } else {
            assert!(
                m.overshoot_mm.unwrap() > 0.0,
                "{scheme} ideal: no overshoot"
            );
        }
        let lagged = simulate(&realistic(scheme, 38.1, 20, "valve = \"fopdt\""));
        assert!(
            sign_changes(&lagged) * 5 < chatter,
            "{scheme}: the lag does not filter the chatter"
        );
    }
    for scheme in ["smc1", "smc2", "smc3"] {
        for target in [6.35, 38.1, 69.85] {
            let lag = "valve = \"fopdt\"\nvalve_time_constant_s = 0.02";
            let m = simulate(&realistic(scheme, target, 20, lag)).metrics;
            assert_eq!(m.overshoot_mm, Some(0.0), "{scheme} {target} lag");
            assert!(
                m.sse_mm.unwrap() <= 0.1,
                "{scheme} {target} lag: {:?}",
                m.sse_mm
            );
            let t = m.time_to_band_s.expect("settles");
            assert!(t > 0.2 && t < 0.7, "{scheme} {target} lag: {t}");

            let dead = "valve = \"fopdt\"\nvalve_time_constant_s = 0.02\nvalve_dead_time_s = 0.03";
            let m = simulate(&realistic(scheme, target, 20, dead)).metrics;
            assert!(
                m.overshoot_mm.unwrap() > 5.0,
                "{scheme} {target} dead time: {:?}",
                m.overshoot_mm
            );
            assert!(m.time_to_band_s.is_none());
        }
    }
}

/// The commanded pressure never leaves [0, max] and the valve voltages stay in 2 to 10 V.
#[test]
fn commands_stay_in_range() {
    let outcome = simulate("[plant]\nvalve = \"ideal\"\n[trajectory]\ntarget_mm = 69.85\n");
    for row in &outcome.trace.rows {
        for p in [row.p1_cmd_pa, row.p2_cmd_pa, row.p1_pa, row.p2_pa] {
            assert!((0.0..=689_476.0).contains(&p));
        }
        for v in [row.valve1_v, row.valve2_v] {
            assert!((2.0..=10.0).contains(&v));
        }
        assert!(
            row.p1_cmd_pa == 0.0 || row.p2_cmd_pa == 0.0,
            "one chamber vented"
        );
    }
}

fn error_of(text: &str) -> String {
    let config = match Config::from_toml_str(text, "bad.toml") {
        Ok(config) => config,
        Err(e) => return e.to_string(),
    };
    match Experiment::from_config(&config, "bad.toml") {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

/// Every kind of bad config names the file, the key and what is accepted.
#[test]
fn bad_configs_are_explained() {
    let cases = [
        ("[plant]\nmoving_mas_kg = 1\n", "moving_mass_kg"),
        ("[plant]\nmoving_mass_kg = \"heavy\"\n", "expected f64"),
        (
            "[plant]\nmoving_mass_kg = -0.2\n",
            "[plant] moving_mass_kg = -0.2: expected a finite number > 0",
        ),
        (
            "[trajectory]\ntarget_mm = 150\n",
            "[trajectory] target_mm = 150: expected a position within the stroke, 0 to 114 mm",
        ),
        ("[run]\ncontrol_rate_hz = 0\n", "[run] control_rate_hz = 0"),
        (
            "[controller]\nscheme = \"smc9\"\n",
            "expected one of `smc1`, `smc2`, `smc3`",
        ),
        ("[controller]\ngains = \"table_9\"\n", "table_4_1"),
        ("[controller]\nboundary = 0\n", "[controller] boundary = 0"),
        ("[plant]\nstatic_friction_n = 0.5\n", "coulomb_friction_n"),
        (
            "[plant]\nvalve = \"magic\"\n",
            "`ideal`, `fopdt`, `second_order`",
        ),
        ("[trajectory]\nkind = \"points\"\n", "[trajectory] points"),
        (
            "[trajectory]\nkind = \"points\"\n[[trajectory.points]]\nt_s = 1\nposition_mm = 5\n[[trajectory.points]]\nt_s = 0.5\nposition_mm = 5\n",
            "points[1].t_s",
        ),
        (
            "[trajectory]\nkind = \"sine\"\noffset_mm = 10\n",
            "offset_mm",
        ),
        ("[run]\nduration_s = 1e9\n", "rows"),
        ("[metrics]\nrms_window_start_s = 5\n", "rms_window_start_s"),
        ("[runn]\nseed = 1\n", "unknown field `runn`"),
    ];
    for (text, expected) in cases {
        let message = error_of(text);
        assert!(message.contains("bad.toml"), "{message}");
        assert!(
            message.contains(expected),
            "{text:?} gave {message:?}, wanted {expected:?}"
        );
    }
}

/// A point list is followed like a sequence of set points.
#[test]
fn point_list_trajectory() {
    let outcome = simulate(
        "[plant]\nvalve = \"fopdt\"\n[trajectory]\nkind = \"points\"\n\
         [[trajectory.points]]\nt_s = 0\nposition_mm = 0\n\
         [[trajectory.points]]\nt_s = 0.5\nposition_mm = 20\n\
         [[trajectory.points]]\nt_s = 3\nposition_mm = 20\n\
         [run]\nduration_s = 2.5\n",
    );
    let m = outcome.metrics;
    assert_eq!(m.trajectory, "points");
    assert!(m.sse_mm.unwrap() <= 0.1, "{:?}", m.sse_mm);
}
