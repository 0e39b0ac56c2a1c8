//! The linear baselines (`pid`, `pva`, `pneubench_core::linear`) on the realistic chapter 5 rig
//! (20 ms valve lag, static friction 0.9 N, 2000 counts per inch, 1 kHz, supervisor on) with
//! their default gains: every step of 6.35, 38.1 and 69.85 mm with loads 0 to 1 kg known to the
//! law ends within the 0.1 mm band with no overshoot beyond one encoder count. Their keys are
//! checked by name, and continuous mode refuses them (they keep state from period to period).

use pneubench_sim::{Config, Experiment, Metrics};

/// One encoder count, mm.
const COUNT_MM: f64 = 25.4 / 2000.0;

fn experiment(text: &str) -> Result<Experiment, String> {
    let config = Config::from_toml_str(text, "<inline>").map_err(|e| e.to_string())?;
    Experiment::from_config(&config, "<inline>").map_err(|e| e.to_string())
}

fn run(scheme: &str, target_mm: f64, load_kg: f64) -> Metrics {
    let text = format!(
        "[plant]\nrig = \"thesis_chapter_5\"\nadded_mass_kg = {load_kg}\n[controller]\n\
         scheme = \"{scheme}\"\n[trajectory]\ntarget_mm = {target_mm}\n[run]\nduration_s = 2.0\n"
    );
    experiment(&text).unwrap().simulate().metrics
}

#[test]
fn baselines_settle_every_step_and_known_load_without_overshoot() {
    let mut failures = Vec::new();
    for scheme in ["pid", "pva"] {
        for load in [0.0, 0.1, 0.5, 1.0] {
            for target in [6.35, 38.1, 69.85] {
                let m = run(scheme, target, load);
                let overshoot = m.overshoot_mm.unwrap_or(f64::INFINITY);
                if !(m.time_to_band_s.is_some_and(|t| t < 1.5)
                    && overshoot <= COUNT_MM + 1e-9
                    && m.sse_mm.is_some_and(|e| e <= 0.1)
                    && m.fault == "none")
                {
                    failures.push(format!(
                        "{scheme} {load} kg {target} mm: {:?} {overshoot} {:?} {}",
                        m.time_to_band_s, m.sse_mm, m.fault
                    ));
                }
                // Never faster than the time-optimal bound.
                assert!(
                    m.time_to_band_s.unwrap_or(f64::INFINITY) > m.time_optimal_bound_s.unwrap()
                );
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Without its integral, PID is a PD law that stops in the stiction dead band
/// `static friction / kp` (0.9 N / 800 N/m = 1.1 mm, outside the band): the integral is what
/// brings it in, so the test above checks the integral, not only the feedback.
#[test]
fn pid_without_integral_stops_in_the_stiction_dead_band() {
    let text = "[plant]\nrig = \"thesis_chapter_5\"\n[controller]\nscheme = \"pid\"\nkp = 800.0\n\
                ki = 0.0\n[trajectory]\ntarget_mm = 38.1\n[run]\nduration_s = 2.0\n";
    let m = experiment(text).unwrap().simulate().metrics;
    let sse = m.sse_mm.unwrap();
    assert!(m.time_to_band_s.is_none(), "{m:?}");
    // Stopped short, within the dead band (plus a count of quantisation).
    assert!(
        sse > 0.1 && sse <= 0.9 / 800.0 * 1000.0 + COUNT_MM,
        "sse {sse} mm"
    );
}

#[test]
fn bad_baseline_keys_are_named() {
    for (key, value) in [
        ("kp", "-1.0"),
        ("ki", "nan"),
        ("kd", "-0.5"),
        ("ka", "-2.0"),
        ("integral_limit_n", "-1.0"),
        ("integral_zone_mm", "-1.0"),
        ("acceleration_cutoff_hz", "0.0"),
    ] {
        let e = experiment(&format!(
            "[controller]\nscheme = \"pid\"\n{key} = {value}\n"
        ))
        .err()
        .unwrap_or_else(|| panic!("{key} = {value} accepted"));
        assert!(
            e.contains(&format!("`{key}`")) || e.contains(key),
            "{key}: {e}"
        );
        assert!(e.contains("[controller]"), "{key}: {e}");
    }
    let e = experiment("[controller]\nscheme = \"pva\"\n[run]\ncontrol = \"continuous\"\n")
        .err()
        .unwrap();
    assert!(e.contains("scheme") && e.contains("sampled"), "{e}");
}

/// The effective config of a baseline run holds its gains, and reading it back gives the
/// same trace.
#[test]
fn effective_config_holds_the_baseline_gains() {
    let config = Config::from_toml_str(
        "[controller]\nscheme = \"pva\"\n[trajectory]\ntarget_mm = 20.0\n",
        "<inline>",
    )
    .unwrap();
    let text = config.effective().to_toml_string();
    for key in ["kp = 10000.0", "kd = 600.0", "ka = 2.0"] {
        assert!(text.contains(key), "{key} missing:\n{text}");
    }
    let a = experiment(&config.to_toml_string()).unwrap().run();
    let b = experiment(&text).unwrap().run();
    assert_eq!(a.rows, b.rows);
}
