//! `identify fit` names the candidate plant the logs support and the ones they cannot exclude,
//! on simulated rigs of each kind with parameters it did not see and sensor noise on: a
//! trapped idle chamber (and its dead volume from the compression), long lines, a dead time on
//! reopening from vent, an always-on dead time; dead times within one sample; and where its
//! experiments cannot tell (a line against a valve's own delay), it says so. The short pulses
//! from vent tell the two dead times apart without the PRBS, find the dead time within one
//! sample, and say they cannot tell where every pulse is longer than the dead time.

use pneubench_lab::identify::{Estimates, fit, run_experiments};
use pneubench_sim::{Config, Experiment};

fn identify(plant: &str, seed: u64) -> Estimates {
    let text = format!("[plant]\n{plant}\npressure_sensor_noise_pa = 400\n[run]\nseed = {seed}\n");
    let experiment =
        Experiment::from_config(&Config::from_toml_str(&text, "<test>").unwrap(), "<test>")
            .unwrap();
    let (manifest, logs) = run_experiments(&experiment);
    fit(&manifest, &logs).unwrap()
}

fn within_a_sample(name: &str, got: f64, truth: f64) {
    assert!(
        (got - truth).abs() <= 0.001 + 1e-9,
        "{name}: {got} vs {truth}"
    );
}

fn not_excluded(e: &Estimates) -> Vec<&str> {
    e.candidates
        .not_excluded
        .iter()
        .map(|n| n.name.as_str())
        .collect()
}

struct Case {
    plant: &'static str,
    pulse_verdict: &'static str,
    fill_exhaust_s: [f64; 2],
    supported: &'static str,
    from_vent_s: f64,
    from_pressure_s: f64,
    lines_not_excluded: bool,
}

/// The 4.2 m line's lag, 32 mu L^2 / (d^2 P_m), s.
const LINE_LAG: f64 = 32.0 * 1.81e-5 * 4.2 * 4.2 / (0.004 * 0.004 * (101_325.0 + 0.5 * 689_476.0));

#[test]
fn identify_names_the_candidate_and_what_it_cannot_exclude() {
    // Line: 4.2 m of 4 mm tube, a 12.2 ms delay (L / 343 m/s): as an fopdt with that dead time.
    let line_delay = 4.2 / 343.0;
    let cases = [
        Case {
            pulse_verdict: "vent_dead_time",
            fill_exhaust_s: [0.017, 0.017],
            plant: "valve = \"vent_dead_time\"\nvalve_dead_time_s = 0.027\nvalve_time_constant_s = 0.017\n\
                    idle_chamber = \"trapped\"\nchamber_dead_volume_m3 = 2.5e-6",
            supported: "vent_dead_time_trapped",
            from_vent_s: 0.027,
            from_pressure_s: 0.0,
            lines_not_excluded: false,
        },
        Case {
            pulse_verdict: "fopdt",
            fill_exhaust_s: [0.016 + LINE_LAG, 0.016 + LINE_LAG],
            plant: "valve = \"fopdt\"\nvalve_dead_time_s = 0.0\nvalve_time_constant_s = 0.016\nline_length_m = 4.2",
            supported: "fopdt",
            from_vent_s: line_delay,
            from_pressure_s: line_delay,
            lines_not_excluded: true,
        },
        Case {
            pulse_verdict: "vent_dead_time",
            fill_exhaust_s: [0.022, 0.03],
            plant: "valve = \"vent_dead_time\"\nvalve_dead_time_s = 0.033\nvalve_time_constant_s = 0.022\n\
                    valve_exhaust_time_constant_s = 0.03",
            supported: "vent_dead_time",
            from_vent_s: 0.033,
            from_pressure_s: 0.0,
            lines_not_excluded: false,
        },
        Case {
            pulse_verdict: "fopdt",
            fill_exhaust_s: [0.024, 0.024],
            plant: "valve = \"fopdt\"\nvalve_dead_time_s = 0.008\nvalve_time_constant_s = 0.024",
            supported: "fopdt",
            from_vent_s: 0.008,
            from_pressure_s: 0.008,
            lines_not_excluded: true,
        },
    ];
    for (seed, case) in cases.iter().enumerate() {
        let e = identify(case.plant, seed as u64 + 11);
        eprintln!("{}: {:?}", case.plant.replace('\n', " "), e.candidates);
        let name = case.plant;
        assert_eq!(
            e.candidates.supported, case.supported,
            "{name}: {:?}",
            e.candidates
        );
        within_a_sample(name, e.valve_dead_time_s.value, case.from_vent_s);
        // The short pulses from vent: the valve model, and the dead time within one sample.
        let pulses = e.candidates.vent_pulses.as_ref().expect("pulse logs");
        assert_eq!(pulses.verdict, case.pulse_verdict, "{name}: {pulses:?}");
        within_a_sample(
            name,
            pulses.dead_time_s.expect("a pulse that rose"),
            case.from_vent_s,
        );
        within_a_sample(
            name,
            e.valve_dead_time_from_pressure_s.expect("a PRBS log").value,
            case.from_pressure_s,
        );
        // Fill and exhaust lags apart, each within 5 % (the exhaust lag of the vent valve is
        // its own; the others' are the one lag).
        let [fill, exhaust] = e.fill_exhaust_time_constants_s.expect("a PRBS log");
        for (got, truth) in [
            (fill, case.fill_exhaust_s[0]),
            (exhaust, case.fill_exhaust_s[1]),
        ] {
            assert!(
                (got - truth).abs() < 0.05 * truth,
                "{name}: {got} vs {truth}"
            );
        }
        let idle = e
            .candidates
            .idle_chamber
            .as_ref()
            .expect("constant-pressure logs");
        let others = not_excluded(&e);
        let lines = others.iter().any(|n| n.ends_with("_long_lines"));
        assert_eq!(lines, case.lines_not_excluded, "{name}: {others:?}");
        assert!(
            !others.iter().any(|n| n.ends_with("_trapped")),
            "{name}: {others:?}"
        );
        if case.supported.ends_with("_trapped") {
            assert_eq!(idle.verdict, "trapped");
            // The dead volume from the isothermal compression, within 30 % of the truth (the
            // compression is not quite isothermal in the model: n = 1 here, so it is).
            let v0 = idle.dead_volume_m3.expect("a dead volume");
            assert!((v0 - 2.5e-6).abs() < 0.3 * 2.5e-6, "{name}: {v0}");
            assert!(e.to_plant_toml().contains("idle_chamber = \"trapped\""));
        } else {
            assert_eq!(idle.verdict, "vented", "{name}: {idle:?}");
            assert!(!e.to_plant_toml().contains("idle_chamber"));
        }
    }
}

/// Without a run that moves the piston far, the idle-chamber test says it cannot tell, and the
/// trapped variant is named as not excluded.
#[test]
fn identify_says_when_it_cannot_tell_the_idle_chamber() {
    use pneubench_lab::identify::{discriminate, idle_chamber_test};
    let text = "[plant]\nvalve = \"fopdt\"\npressure_sensor_noise_pa = 400\n[run]\nseed = 3\n";
    let experiment =
        Experiment::from_config(&Config::from_toml_str(text, "<test>").unwrap(), "<test>").unwrap();
    let (manifest, mut logs) = run_experiments(&experiment);
    // Keep only the first 30 ms of each constant-pressure run: the piston has not moved yet.
    for log in &mut logs {
        if log.spec.kind == pneubench_lab::identify::LogKind::ConstantPressure {
            log.rows.truncate(45);
        }
    }
    let idle = idle_chamber_test(&manifest, &logs).expect("constant-pressure logs");
    assert_eq!(idle.verdict, "cannot tell", "{idle:?}");
    let d = discriminate("fopdt", Some(0.0), 0.001, Some(idle));
    assert_eq!(d.supported, "fopdt");
    assert!(d.not_excluded.iter().any(|n| n.name == "fopdt_trapped"));
}

fn vent_logs(
    plant: &str,
    seed: u64,
) -> (
    pneubench_lab::identify::Manifest,
    Vec<pneubench_lab::identify::Log>,
) {
    let text = format!("[plant]\n{plant}\npressure_sensor_noise_pa = 400\n[run]\nseed = {seed}\n");
    let experiment =
        Experiment::from_config(&Config::from_toml_str(&text, "<test>").unwrap(), "<test>")
            .unwrap();
    run_experiments(&experiment)
}

/// Without the pressurised PRBS the pulses alone tell a dead time on reopening from vent from
/// an always-on one; with only pulses longer than the dead time (and no PRBS) it cannot tell,
/// and names the other valve model as not excluded.
#[test]
fn the_pulses_from_vent_tell_the_dead_times_apart_or_say_they_cannot() {
    use pneubench_lab::identify::LogKind;
    let cases = [
        (
            "valve = \"vent_dead_time\"\nvalve_dead_time_s = 0.031\nvalve_time_constant_s = 0.019",
            "vent_dead_time",
            0.031,
        ),
        (
            "valve = \"fopdt\"\nvalve_dead_time_s = 0.029\nvalve_time_constant_s = 0.021",
            "fopdt",
            0.029,
        ),
    ];
    for (i, (plant, model, dead)) in cases.into_iter().enumerate() {
        let (manifest, mut logs) = vent_logs(plant, 40 + i as u64);
        logs.retain(|l| l.spec.kind != LogKind::ValvePrbs);
        let e = fit(&manifest, &logs).unwrap();
        let pulses = e.candidates.vent_pulses.as_ref().unwrap();
        eprintln!("{plant}: {pulses:?}");
        assert_eq!(pulses.verdict, model, "{plant}: {pulses:?}");
        assert_eq!(e.valve_model, model, "{plant}");
        assert_eq!(e.candidates.supported, model, "{plant}");
        within_a_sample(plant, pulses.dead_time_s.unwrap(), dead);
        within_a_sample(plant, e.valve_dead_time_s.value, dead);
        let other = if model == "fopdt" {
            "vent_dead_time"
        } else {
            "fopdt"
        };
        assert!(
            !not_excluded(&e).contains(&other),
            "{plant}: {:?}",
            e.candidates
        );
        if model == "vent_dead_time" {
            // The shorter pulses gave no rise at all, the longer ones did.
            for p in &pulses.pulses {
                assert_eq!(p.rose, p.length_s > dead, "{plant}: {p:?}");
            }
            assert!(e.to_plant_toml().contains("valve = \"vent_dead_time\""));
        } else {
            assert!(pulses.pulses.iter().all(|p| p.rose), "{plant}: {pulses:?}");
        }
        // Only the pulses longer than the dead time: both models pass them all.
        logs.retain(|l| {
            l.spec.kind != LogKind::VentPulse
                || l.spec.file.ends_with("40ms.csv")
                || l.spec.file.ends_with("60ms.csv")
        });
        let e = fit(&manifest, &logs).unwrap();
        let pulses = e.candidates.vent_pulses.as_ref().unwrap();
        assert_eq!(pulses.verdict, "cannot tell", "{plant}: {pulses:?}");
        assert_eq!(pulses.pulses.len(), 4);
        within_a_sample(plant, pulses.dead_time_s.unwrap(), dead);
        assert_eq!(e.valve_model, "fopdt", "{plant}");
        assert!(
            not_excluded(&e).contains(&"vent_dead_time"),
            "{plant}: {:?}",
            e.candidates
        );
    }
}
