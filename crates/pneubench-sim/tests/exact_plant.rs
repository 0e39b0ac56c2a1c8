//! The exact plant step against independent references, on the sampled closed loop: the
//! realistic rig (scheme 1, 2, 3 with Table 4.1 gains, fopdt 20 ms or a second-order valve,
//! static friction 0.9 N, 2000 cpi, a 38.1 mm step) gives the same encoder count on every row,
//! positions within 1e-8 m and `time_to_band_s` within 0.1 ms of
//!
//! - the former fixed-step integrator at 1000 sub-steps per period (independent code), where
//!   that is resolved (no cushion contact: its end-stop force is held over each sub-step, first
//!   order in time, and is shown to converge to the exact step below);
//! - every sliding segment integrated adaptively (Dormand-Prince 5(4), tolerance 1e-13), for
//!   every variant: loads, end-stop contact, the lock, the back-cap zone, a dead time of 2.5
//!   ticks.

use pneubench_sim::{Config, Experiment, Outcome};

fn simulate(text: &str) -> Outcome {
    let config = Config::from_toml_str(text, "<test>").expect("config parses");
    Experiment::from_config(&config, "<test>")
        .expect("config is valid")
        .simulate()
}

fn with_integrator(base: &str, integrator: &str) -> String {
    format!("{base}\n[run]\ncontrol = \"sampled\"\n{integrator}\n")
}

/// Compares a run against its reference: counts on every row, positions, time_to_band_s.
fn compare(name: &str, base: &str, reference: &str) -> String {
    let exact = simulate(&with_integrator(base, "plant_integrator = \"exact\""));
    let reference = simulate(&with_integrator(base, reference));
    let mut count_diffs = 0;
    let mut max_dx: f64 = 0.0;
    for (a, b) in exact.trace.rows.iter().zip(&reference.trace.rows) {
        if a.encoder_counts != b.encoder_counts {
            count_diffs += 1;
        }
        max_dx = max_dx.max((a.x_m - b.x_m).abs());
    }
    let dt = match (
        exact.metrics.time_to_band_s,
        reference.metrics.time_to_band_s,
    ) {
        (Some(a), Some(b)) => (a - b).abs(),
        (None, None) => 0.0,
        _ => f64::INFINITY,
    };
    assert_eq!(count_diffs, 0, "{name}: rows with another encoder count");
    assert!(max_dx < 1e-8, "{name}: positions differ by {max_dx:e} m");
    assert!(dt < 1e-4, "{name}: time_to_band_s differs by {dt:e} s");
    exact.metrics.plant_integrator
}

const FIXED_1000: &str = "plant_integrator = \"fixed_step\"\nintegrator_substeps = 1000";
const ADAPTIVE: &str = "plant_integrator = \"adaptive\"\nintegrator_tolerance = 1e-13";
const VALVES: [(&str, &str); 2] = [
    ("fopdt", "valve = \"fopdt\""),
    (
        "second_order",
        "valve = \"second_order\"\nvalve_dead_time_s = 0.005",
    ),
];
/// 5 N pushing the piston at 1.5 s, after the lock engaged: it holds (30 N), static friction
/// alone would not (0.9 N).
const LOCK: &str = "[trajectory]\ntarget_mm = 38.1\n[lock]\npresent = true\n\
    [[faults]]\nkind = \"external_force\"\nstart_s = 1.5\nforce_n = 5.0";

/// The variants: name, `[plant]` lines, the rest, whether segments must go adaptive.
const VARIANTS: [(&str, &str, &str, bool); 7] = [
    ("no load", "", "[trajectory]\ntarget_mm = 38.1", false),
    (
        "500 g and a 2 N spring into the back cushion",
        "added_mass_kg = 0.5\nspring_force_n = 2.0",
        "[trajectory]\ntarget_mm = 38.1",
        true,
    ),
    (
        "1 kg",
        "added_mass_kg = 1.0",
        "[trajectory]\ninitial_position_mm = 10\ntarget_mm = 48.1",
        false,
    ),
    (
        "end-stop contact",
        "spring_force_n = -3.0",
        "[trajectory]\ninitial_position_mm = 100\ntarget_mm = 114\n[supervisor]\nenabled = false",
        true,
    ),
    ("lock", "", LOCK, false),
    (
        "back-cap zone",
        "back_cap_extra_friction_n = 0.3",
        "[trajectory]\ninitial_position_mm = 2\ntarget_mm = 40.1",
        true,
    ),
    (
        "dead time 2.5 ticks",
        "valve_dead_time_s = 0.0025",
        "[trajectory]\ntarget_mm = 38.1\n[supervisor]\nenabled = false",
        false,
    ),
];

fn base(valve_lines: &str, plant: &str, scheme: &str, rest: &str) -> String {
    format!("[plant]\n{valve_lines}\n{plant}\n[controller]\nscheme = \"{scheme}\"\n{rest}")
}

/// The realistic run (and its lock variant) against the 1000-sub-step integrator.
#[test]
fn realistic_run_matches_the_1000_substep_reference() {
    for (valve, valve_lines) in VALVES {
        for (variant, plant, rest) in [
            ("no load", "", "[trajectory]\ntarget_mm = 38.1"),
            ("lock", "", LOCK),
        ] {
            for scheme in ["smc1", "smc2", "smc3"] {
                let name = format!("{valve}, {variant}, {scheme}");
                let used = compare(&name, &base(valve_lines, plant, scheme, rest), FIXED_1000);
                assert_eq!(used, "exact", "{name}");
            }
        }
    }
}

/// Every variant against adaptive integration of every sliding segment at tolerance 1e-13.
#[test]
fn every_variant_matches_the_adaptive_reference() {
    for (valve, valve_lines) in VALVES {
        for (variant, plant, rest, adaptive) in VARIANTS {
            if valve == "second_order" && variant.starts_with("dead time") {
                continue; // the second-order valve has no dead time
            }
            for scheme in ["smc1", "smc2", "smc3"] {
                let name = format!("{valve}, {variant}, {scheme}");
                let used = compare(&name, &base(valve_lines, plant, scheme, rest), ADAPTIVE);
                let expected = if adaptive { "exact+adaptive" } else { "exact" };
                assert_eq!(used, expected, "{name}: which path ran");
            }
        }
    }
}

/// The fixed-step integrator converges to the exact step at first order where it is off:
/// in the back cushion, the error over the first 10 ms falls about threefold from 1000 to
/// 3000 sub-steps and again to 10 000.
#[test]
fn fixed_step_converges_to_the_exact_step_in_the_cushion() {
    let text = base(
        "valve = \"second_order\"\nvalve_dead_time_s = 0.005",
        "added_mass_kg = 0.5\nspring_force_n = 2.0",
        "smc1",
        "[trajectory]\ntarget_mm = 38.1\n[run]\nduration_s = 0.01",
    );
    let exact = simulate(&format!("{text}\nplant_integrator = \"exact\""));
    let error = |substeps: u32| {
        let fixed = simulate(&format!(
            "{text}\nplant_integrator = \"fixed_step\"\nintegrator_substeps = {substeps}"
        ));
        exact.trace.max_position_gap(&fixed.trace)
    };
    let (e1, e3, e10) = (error(1000), error(3000), error(10_000));
    assert!(e1 > 1e-11, "the cushion is reached: {e1:e}");
    for (coarse, fine) in [(e1, e3), (e3, e10)] {
        let ratio = coarse / fine;
        assert!((2.5..3.6).contains(&ratio), "{e1:e} {e3:e} {e10:e}");
    }
}
