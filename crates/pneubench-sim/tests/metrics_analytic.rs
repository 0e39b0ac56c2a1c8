//! The metrics on analytic signals, sampled at 1 kHz, against their closed forms:
//!
//! - an exponential approach `e(t) = e0 exp(-lambda t)`: time to band `ln(e0 / band) / lambda`,
//!   exact where it falls on the sample grid, and late by less than the chord's error
//!   (`lambda dt^2 / 4`) where it does not;
//! - a first-order step `x0 + A (1 - exp(-t / tau))`: stepinfo's 10-90 rise time `tau ln 9`,
//!   the 2 % settling time `tau ln 50` (the first sample after it), no overshoot;
//! - an underdamped second-order step with its peak on the grid: the overshoot
//!   `A exp(-pi zeta / sqrt(1 - zeta^2))`, its percentage and the peak position;
//! - a sine error of amplitude `a` over whole periods: RMS `a / sqrt(2)` (with the window's
//!   closing sample, a zero, counted: `a sqrt(N / 2 (N + 1))`) and maximum `a`.

// The metrics' public API (it stays in place when the module moves crates, by re-export).
use pneubench_sim::experiment::MetricSettings;
use pneubench_sim::{OwnedTrajectory, TraceRow, metrics};

const DT: f64 = 1e-3;

fn settings(band_m: f64) -> MetricSettings {
    MetricSettings {
        band_m,
        rms_window_start_s: 1.0,
        settle_window_s: 0.5,
    }
}

/// Rows at `t = k DT`, `k = 0..=n`, of a set-point move to `target_m`: the encoder reads
/// `x(t)`, the reference is the target.
fn step_rows(n: usize, target_m: f64, x: impl Fn(f64) -> f64) -> Vec<TraceRow> {
    (0..=n)
        .map(|k| {
            let t_s = k as f64 * DT;
            let x_m = x(t_s);
            TraceRow {
                t_s,
                x_ref_m: target_m,
                x_m,
                x_encoder_m: x_m,
                error_m: target_m - x_m,
                ..TraceRow::default()
            }
        })
        .collect()
}

fn step(initial_m: f64, target_m: f64) -> OwnedTrajectory {
    OwnedTrajectory::Step {
        initial_m,
        target_m,
        start_s: 0.0,
    }
}

#[test]
fn exponential_approach_reaches_the_band_at_ln_e0_over_band_over_lambda() {
    let (band, lambda) = (1e-4, 10.0);
    // On the grid: t* = 0.5 s exactly.
    let e0 = band * (lambda * 0.5f64).exp();
    let target = 0.05;
    let rows = step_rows(3000, target, |t| target - e0 * (-lambda * t).exp());
    let m = metrics::compute(
        &rows,
        &step(target - e0, target),
        target - e0,
        &settings(band),
    );
    let expected = (e0 / band).ln() / lambda;
    assert!((expected - 0.5).abs() < 1e-12);
    let got = m.time_to_band_s.unwrap();
    assert!((got - expected).abs() < 1e-9, "{got} vs {expected}");
    // A monotone approach enters the band once.
    assert!((m.first_time_in_band_s.unwrap() - expected).abs() < 1e-9);
    assert_eq!(m.overshoot_mm, Some(0.0));
    assert!(m.sse_mm.unwrap() < 1e-9);

    // Off the grid: the chord between two samples of the convex exp lies above it, so the
    // interpolated crossing is late, by less than lambda dt^2 / 4.
    for t_star in [0.3003, 0.41234, 0.7777] {
        let e0 = band * (lambda * t_star).exp();
        let rows = step_rows(3000, target, |t| target - e0 * (-lambda * t).exp());
        let m = metrics::compute(
            &rows,
            &step(target - e0, target),
            target - e0,
            &settings(band),
        );
        let got = m.time_to_band_s.unwrap();
        assert!(
            got >= t_star - 1e-12 && got - t_star < lambda * DT * DT / 4.0,
            "{t_star}: {got}"
        );
    }
}

#[test]
fn first_order_step_rise_and_settling_times() {
    let (x0, span, tau) = (0.0254, 0.0381, 0.05);
    let target = x0 + span;
    let rows = step_rows(3000, target, |t| x0 + span * (1.0 - (-t / tau).exp()));
    let m = metrics::compute(&rows, &step(x0, target), x0, &settings(1e-4));
    // 10-90 rise time tau ln 9; linear interpolation on the concave curve errs by less than
    // dt^2 / (8 tau) at each crossing.
    let rise = m.rise_time_10_90_s.unwrap();
    assert!(
        (rise - tau * 9f64.ln()).abs() < DT * DT / (4.0 * tau),
        "{rise} vs {}",
        tau * 9f64.ln()
    );
    // 2 %: |x - xf| = span exp(-t / tau) <= 0.02 span from tau ln 50 on; the metric gives the
    // first sample after the last one outside.
    let settling = m.settling_time_2pct_s.unwrap();
    let exact = tau * 50f64.ln();
    assert!(
        settling >= exact && settling - exact <= DT + 1e-12,
        "{settling} vs {exact}"
    );
    assert_eq!(m.overshoot_pct, Some(0.0));
    assert!((m.peak_mm.unwrap() - 1000.0 * target).abs() < 1e-9);
    assert!((m.ss_position_mm.unwrap() - 1000.0 * target).abs() < 1e-9);
}

#[test]
fn underdamped_step_overshoot() {
    let (x0, span, zeta): (f64, f64, f64) = (0.0508, -0.0254, 0.3); // a move backward
    let target = x0 + span;
    // Damped frequency chosen so that the peak, at pi / omega_d, is the sample at 0.2 s.
    let omega_d = std::f64::consts::PI / 0.2;
    let omega_n = omega_d / (1.0 - zeta * zeta).sqrt();
    let x = |t: f64| {
        let decay = (-zeta * omega_n * t).exp();
        x0 + span
            * (1.0
                - decay
                    * ((omega_d * t).cos()
                        + zeta / (1.0 - zeta * zeta).sqrt() * (omega_d * t).sin()))
    };
    let rows = step_rows(4000, target, x);
    let m = metrics::compute(&rows, &step(x0, target), x0, &settings(1e-4));
    let fraction = (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    let overshoot_mm = 1000.0 * span.abs() * fraction;
    assert!(
        (m.overshoot_mm.unwrap() - overshoot_mm).abs() < 1e-9,
        "{:?} vs {overshoot_mm}",
        m.overshoot_mm
    );
    assert!((m.overshoot_pct.unwrap() - 100.0 * fraction).abs() < 1e-6);
    assert!((m.peak_mm.unwrap() - 1000.0 * (target + span * fraction)).abs() < 1e-9);
}

#[test]
fn sine_error_rms_and_maximum() {
    let (a, f) = (0.002, 2.0);
    let rows: Vec<TraceRow> = (0..=3000)
        .map(|k| {
            let t_s = k as f64 * DT;
            let error_m = a * (2.0 * std::f64::consts::PI * f * t_s).sin();
            TraceRow {
                t_s,
                x_ref_m: 0.05 + error_m,
                x_encoder_m: 0.05,
                x_m: 0.05,
                error_m,
                p1_pa: 1e5 + 1e3 * t_s,
                p2_pa: 2e5 - 1e3 * t_s,
                ..TraceRow::default()
            }
        })
        .collect();
    let sine = OwnedTrajectory::Sine {
        amplitude_m: a,
        frequency_hz: f,
        offset_m: 0.05,
    };
    let m = metrics::compute(&rows, &sine, 0.05, &settings(1e-4));
    // The window [1, 3] s holds 2000 samples of four whole periods (sum of sin^2 = 1000) and
    // the closing sample at 3 s, sin(12 pi) = 0.
    let rms = a * (1000.0f64 / 2001.0).sqrt();
    assert!(
        (m.rms_error_mm - 1000.0 * rms).abs() < 1e-9,
        "{}",
        m.rms_error_mm
    );
    assert!((m.rms_error_mm - 1000.0 * a / 2f64.sqrt()).abs() < 1e-3);
    assert!((m.max_abs_error_mm - 1000.0 * a).abs() < 1e-9);
    assert_eq!(m.rms_window_s, [1.0, 3.0]);
    // A sine has no set-point metrics.
    assert_eq!(m.overshoot_mm, None);
    assert_eq!(m.rise_time_10_90_s, None);
    assert_eq!(m.settling_time_2pct_s, None);
    assert_eq!(m.sse_mm, None);
    // It ends at a zero of the error: in the band from its last entry, where
    // a |sin(2 pi f t)| = band, 3 s - asin(band / a) / (2 pi f) (nearly linear there).
    let entry = 3.0 - (1e-4 / a).asin() / (2.0 * std::f64::consts::PI * f);
    let got = m.time_to_band_s.unwrap();
    assert!((got - entry).abs() < 1e-7, "{got} vs {entry}");
    assert_eq!(m.first_time_in_band_s, Some(0.0));
    // The highest chamber pressure is chamber 2's at t = 0.
    assert_eq!(m.max_pressure_pa, 2e5);
}

#[test]
fn band_edge_cases() {
    let target = 0.05;
    // Always in the band: the first row.
    let rows = step_rows(1000, target, |_| target - 5e-5);
    let m = metrics::compute(&rows, &step(target, target), target, &settings(1e-4));
    assert_eq!(m.time_to_band_s, Some(0.0));
    // Outside at the end: none, however long it was inside before.
    let rows = step_rows(
        1000,
        target,
        |t| if t < 0.999 { target } else { target - 2e-4 },
    );
    let m = metrics::compute(&rows, &step(target, target), target, &settings(1e-4));
    assert_eq!(m.time_to_band_s, None);
    assert_eq!(m.first_time_in_band_s, Some(0.0));
    assert!((m.final_abs_error_mm - 0.2).abs() < 1e-9);
}
