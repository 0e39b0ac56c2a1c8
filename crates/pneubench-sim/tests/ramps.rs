//! Ramps: constant-velocity insertion moves (thesis section 2.3.1, 1 to 50 mm/s), built from
//! `[trajectory] kind = "ramp"`, and the tracking error while the reference moves
//! (`tracking_rms_mm`, `tracking_max_mm`, `motion_window_s`).

use pneubench_sim::experiment::MetricSettings;
use pneubench_sim::{Config, Experiment, Metrics, OwnedTrajectory, TraceRow, metrics};

fn config(body: &str) -> Result<Config, String> {
    Config::from_toml_str(body, "<inline>").map_err(|e| e.to_string())
}

/// The config's experiment, validated.
fn experiment(body: &str) -> Result<Experiment, String> {
    Experiment::from_config(&config(body)?, "<inline>").map_err(|e| e.to_string())
}

fn ramp(initial_mm: f64, target_mm: f64, velocity: f64, start_s: f64) -> OwnedTrajectory {
    let c = config(&format!(
        "[trajectory]\nkind = \"ramp\"\ninitial_position_mm = {initial_mm}\ntarget_mm = \
         {target_mm}\nramp_velocity_mm_per_s = {velocity}\nstep_time_s = {start_s}\n"
    ))
    .unwrap();
    c.trajectory.trajectory()
}

/// The ramp moves at the set speed between its start and `start + distance / speed`, and holds
/// before and after; backwards too.
#[test]
fn ramp_reference_moves_at_the_set_speed() {
    let r = ramp(10.0, 50.0, 20.0, 0.5);
    let core = r.as_core();
    for (t, x, v) in [
        (0.0, 0.010, 0.0),
        (0.5, 0.010, 0.0),
        (1.0, 0.020, 0.020),
        (2.499, 0.04998, 0.020),
        (2.5, 0.050, 0.0),
        (9.0, 0.050, 0.0),
    ] {
        let s = core.sample(t);
        assert!((s.position_m - x).abs() < 1e-12, "t {t}: {s:?}");
        assert!((s.velocity_mps - v).abs() < 1e-12, "t {t}: {s:?}");
    }
    let back = ramp(60.0, 20.0, 1.0, 0.0);
    let back = back.as_core();
    assert!((back.sample(10.0).position_m - 0.050).abs() < 1e-12);
    assert!((back.sample(10.0).velocity_mps + 0.001).abs() < 1e-15);
    assert_eq!(back.sample(40.0).velocity_mps, 0.0);
}

/// A piston that lags the moving reference by a constant `e` and is on it otherwise: the
/// tracking RMS and maximum are `e`, the window the first and last moving row; a step has none.
#[test]
fn tracking_error_is_measured_while_the_reference_moves() {
    let (lag, dt) = (5e-5, 1e-3);
    let r = ramp(0.0, 20.0, 10.0, 0.5);
    let core = r.as_core();
    let rows: Vec<TraceRow> = (0..=3000)
        .map(|k| {
            let t_s = k as f64 * dt;
            let s = core.sample(t_s);
            let error_m = if s.velocity_mps != 0.0 { lag } else { 0.0 };
            let x_m = s.position_m - error_m;
            TraceRow {
                t_s,
                x_ref_m: s.position_m,
                v_ref_mps: s.velocity_mps,
                x_m,
                x_encoder_m: x_m,
                error_m,
                ..TraceRow::default()
            }
        })
        .collect();
    let settings = MetricSettings {
        band_m: 1e-4,
        rms_window_start_s: 0.0,
        settle_window_s: 0.2,
    };
    let m = metrics::compute(&rows, &r, 0.0, &settings);
    assert!((m.tracking_rms_mm.unwrap() - 0.05).abs() < 1e-12, "{m:?}");
    assert!((m.tracking_max_mm.unwrap() - 0.05).abs() < 1e-12);
    let [first, last] = m.motion_window_s.unwrap();
    assert!(
        (first - 0.501).abs() < 1e-9 && (last - 2.499).abs() < 1e-9,
        "{first} {last}"
    );
    // Over the whole run the RMS is lower: the rows at rest have no error.
    assert!(m.rms_error_mm < 0.05);
    let step = OwnedTrajectory::Step {
        initial_m: 0.0,
        target_m: 0.02,
        start_s: 0.0,
    };
    let m = metrics::compute(&rows, &step, 0.0, &settings);
    assert_eq!(
        (m.tracking_rms_mm, m.tracking_max_mm, m.motion_window_s),
        (None, None, None)
    );
}

#[test]
fn bad_ramp_speeds_are_refused_naming_the_key() {
    for v in ["0.0", "-5.0", "2000.0", "nan"] {
        let e = experiment(&format!(
            "[trajectory]\nkind = \"ramp\"\nramp_velocity_mm_per_s = {v}\n"
        ))
        .unwrap_err();
        assert!(
            e.contains("ramp_velocity_mm_per_s") && e.contains("[trajectory]"),
            "{v}: {e}"
        );
    }
    let e = experiment("[trajectory]\nkind = \"ramp\"\ntarget_mm = 500.0\n").unwrap_err();
    assert!(e.contains("target_mm"), "{e}");
}

fn run(scheme: &str, velocity: f64) -> Metrics {
    let duration = 0.5 + 40.0 / velocity + 0.5;
    let text = format!(
        "[plant]\nrig = \"thesis_chapter_5\"\n[controller]\nscheme = \"{scheme}\"\n\
         [trajectory]\nkind = \"ramp\"\ninitial_position_mm = 10.0\ntarget_mm = 50.0\n\
         ramp_velocity_mm_per_s = {velocity}\nstep_time_s = 0.5\n[run]\nduration_s = {duration}\n"
    );
    experiment(&text).unwrap().simulate().metrics
}

/// On the realistic chapter 5 rig (20 ms lag, 2000 cpi, 1 kHz) scheme 1 with the Table 4.1
/// gains tracks 1 and 10 mm/s insertions within 0.1 mm RMS during the motion, and ends in the
/// band; the metrics are in `metrics.json` of every run.
#[test]
fn scheme_1_tracks_slow_insertions_on_the_realistic_rig() {
    for velocity in [1.0, 10.0] {
        let m = run("smc1", velocity);
        let rms = m.tracking_rms_mm.unwrap();
        assert!(rms <= 0.1, "{velocity} mm/s: tracking RMS {rms} mm");
        assert!(m.tracking_max_mm.unwrap() >= rms);
        assert!(m.final_abs_error_mm <= 0.1, "{velocity} mm/s: {m:?}");
        let [first, last] = m.motion_window_s.unwrap();
        let expected_end = 0.5 + 40.0 / velocity;
        assert!((first - 0.5).abs() < 2e-3 && (last - expected_end).abs() < 2e-3);
    }
}
