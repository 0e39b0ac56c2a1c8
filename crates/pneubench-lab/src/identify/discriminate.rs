//! Which candidate plant (`pneubench calibrate`'s candidates) the identification logs support,
//! and which they cannot exclude.
//!
//! The experiments and what each tells apart:
//!
//! - the step from vent (`valve_step`) against the pressurised PRBS (`valve_prbs`, fitted once
//!   the chamber is pressurised): a dead time in both is always in the loop (`fopdt`); one only
//!   in the step is a dead time on reopening from vent (`vent_dead_time`); each to one sample
//!   ([`super::fit`]); the PRBS's bits are short pulses from a pressurised chamber;
//! - the constant-pressure runs (section 4.5): one chamber driven, the other commanded to vent,
//!   i.e. the idle valve "shut" (thesis line 499) while the driven one moves the piston. A vented
//!   idle chamber stays at 0 Pa gauge; a trapped one follows its volume, `(P + P_atm) V = const`
//!   (isothermal, the slowest motion the runs have). The rise of the idle chamber's pressure
//!   between the run's first and last samples is compared with the sensor's noise `sigma`
//!   (from the sample-to-sample differences, `std(diff) / sqrt 2`, robust to the slow rise): a
//!   rise above [`NOISE_SIGMAS`] `sigma` (and at least [`MIN_RISE_PA`]) is trapped air, and the
//!   dead volume follows from the isothermal law; a rise below it is vented air only where a
//!   trapped chamber with a dead volume as large as [`LARGEST_DEAD_VOLUME_M3`] would have shown
//!   one above it (the run moved the piston far enough); otherwise it cannot tell;
//! - the short pulses from vent (`vent_pulse_*`, [`super::pulse`]): a pulse shorter than the
//!   step's dead time raises the pressure with an always-on delay and not at all with a dead
//!   time on reopening from vent; they decide the valve model where they can, the PRBS where
//!   they cannot, and the other model is named as not excluded where neither can (or they
//!   disagree);
//! - the reversal (the backward runs start where the forward ones end, at the other stop) gives
//!   the same test from the other chamber.
//!
//! What none of them can tell: an always-on delay of `d` from a line of length `d c` (`c` the
//! speed of sound: a line's transport delay with its lag folded into the time constant is the
//! same first-order-plus-dead-time response); so with `d` of a sample or more, `long_lines` is
//! named as not excluded. The orifice chamber model is not tested by these fits (a choked fill
//! from vent rises as a ramp, not an exponential; only the step's residual hints at it).

use super::{Log, LogKind, Manifest};
use serde::Serialize;

/// A rise of the idle chamber's pressure above this many noise deviations is trapped air.
pub const NOISE_SIGMAS: f64 = 6.0;
/// ... and at least this, Pa (below the resolution of any rig's pressure sensor it means
/// nothing).
pub const MIN_RISE_PA: f64 = 1000.0;
/// A vented verdict needs a run that would have shown trapped air even behind this dead volume,
/// m³ (100 cm³: a long tube).
pub const LARGEST_DEAD_VOLUME_M3: f64 = 1.0e-4;
/// Atmospheric pressure, Pa.
const ATMOSPHERE_PA: f64 = 101_325.0;
/// Speed of sound in air at 20 °C, m/s.
const SPEED_OF_SOUND_MPS: f64 = 343.0;

/// A candidate the logs cannot exclude, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NotExcluded {
    /// Candidate (a `pneubench calibrate` name).
    pub name: String,
    /// Why the experiments cannot tell it from the supported one.
    pub why: String,
}

/// What the idle chamber did in the constant-pressure runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IdleChamberTest {
    /// `"trapped"`, `"vented"` or `"cannot tell"`.
    pub verdict: &'static str,
    /// The log it was read from (the run with the longest travel).
    pub log: String,
    /// The idle chamber's pressure rise over that run, Pa.
    pub rise_pa: f64,
    /// The threshold: [`NOISE_SIGMAS`] times the sensor's noise, at least [`MIN_RISE_PA`], Pa.
    pub threshold_pa: f64,
    /// The rise a trapped chamber behind [`LARGEST_DEAD_VOLUME_M3`] would have shown, Pa.
    pub trapped_rise_at_largest_dead_volume_pa: f64,
    /// The dead volume the rise gives (isothermal), m³, where trapped.
    pub dead_volume_m3: Option<f64>,
}

/// The candidate the logs support and the ones they cannot exclude.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Discrimination {
    /// The supported candidate (a `pneubench calibrate` name).
    pub supported: String,
    /// The candidates these experiments cannot tell from it.
    pub not_excluded: Vec<NotExcluded>,
    /// The idle-chamber test.
    pub idle_chamber: Option<IdleChamberTest>,
    /// The pulses from vent ([`super::pulse_test`]; `None` without pulse logs), set by
    /// [`super::fit`].
    pub vent_pulses: Option<super::PulseTest>,
}

fn noise_sigma(series: &[f64]) -> f64 {
    if series.len() < 3 {
        return 0.0;
    }
    let diffs: Vec<f64> = series.windows(2).map(|w| w[1] - w[0]).collect();
    let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
    let var = diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (diffs.len() - 1) as f64;
    (var / 2.0).sqrt()
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

/// The idle-chamber test over the constant-pressure logs (`None` without any).
pub fn idle_chamber_test(manifest: &Manifest, logs: &[Log]) -> Option<IdleChamberTest> {
    let d1 = manifest.bore_diameter_m;
    let d2 = manifest.rod_diameter_m;
    let areas = [
        std::f64::consts::FRAC_PI_4 * d1 * d1,
        std::f64::consts::FRAC_PI_4 * (d1 * d1 - d2 * d2),
    ];
    // The stroke: the furthest position any log reached (the backward runs start at the
    // front stop).
    let stroke = logs
        .iter()
        .flat_map(|l| l.rows.iter().map(|r| r.x_m))
        .fold(0.0, f64::max);
    let log = logs
        .iter()
        .filter(|l| l.spec.kind == LogKind::ConstantPressure && l.rows.len() >= 40)
        .max_by(|a, b| {
            let travel = |l: &Log| (l.rows[l.rows.len() - 1].x_m - l.rows[0].x_m).abs();
            travel(a).total_cmp(&travel(b))
        })?;
    // The idle chamber: 2 when 1 is driven, else 1; its swept length at x.
    let idle = if log.spec.chamber == 1 { 1 } else { 0 };
    let length = |x: f64| if idle == 1 { stroke - x } else { x };
    let series: Vec<f64> = log
        .rows
        .iter()
        .map(|r| {
            if idle == 1 {
                r.p2_sensor_pa
            } else {
                r.p1_sensor_pa
            }
        })
        .collect();
    let n = series.len();
    let window = (n / 10).clamp(5, 50);
    let (p_start, p_end) = (mean(&series[..window]), mean(&series[n - window..]));
    let x_start = mean(&log.rows[..window].iter().map(|r| r.x_m).collect::<Vec<_>>());
    let x_end = mean(
        &log.rows[n - window..]
            .iter()
            .map(|r| r.x_m)
            .collect::<Vec<_>>(),
    );
    let swept = |x: f64| areas[idle] * length(x).max(0.0);
    let (a_start, a_end) = (swept(x_start), swept(x_end));
    let rise = p_end - p_start;
    let threshold = (NOISE_SIGMAS * noise_sigma(&series)).max(MIN_RISE_PA);
    let v = LARGEST_DEAD_VOLUME_M3;
    let trapped_rise = (ATMOSPHERE_PA + p_start) * ((v + a_start) / (v + a_end) - 1.0);
    let (verdict, dead_volume_m3) = if rise.abs() > threshold {
        // (P_atm + p0)(V0 + a0) = (P_atm + p1)(V0 + a1), solved for V0.
        let (q0, q1) = (ATMOSPHERE_PA + p_start, ATMOSPHERE_PA + p_end);
        let v0 = (q1 * a_end - q0 * a_start) / (q0 - q1);
        ("trapped", (v0.is_finite() && v0 > 0.0).then_some(v0))
    } else if trapped_rise.abs() > threshold {
        ("vented", None)
    } else {
        ("cannot tell", None)
    };
    Some(IdleChamberTest {
        verdict,
        log: log.spec.file.clone(),
        rise_pa: rise,
        threshold_pa: threshold,
        trapped_rise_at_largest_dead_volume_pa: trapped_rise,
        dead_volume_m3,
    })
}

/// The supported candidate from the valve model, the always-on delay (s), the sample period
/// (s) and the idle-chamber test.
pub fn discriminate(
    valve_model: &str,
    always_on_delay_s: Option<f64>,
    period_s: f64,
    idle: Option<IdleChamberTest>,
) -> Discrimination {
    let mut not_excluded = Vec::new();
    let trapped = idle.as_ref().map(|t| t.verdict);
    let base = valve_model.to_string();
    let supported = match trapped {
        Some("trapped") => format!("{base}_trapped"),
        _ => base.clone(),
    };
    match trapped {
        Some("cannot tell") | None => not_excluded.push(NotExcluded {
            name: format!("{base}_trapped"),
            why: "the constant-pressure runs did not move the piston far enough (or are missing) \
                  to show whether the idle chamber vents or holds its air"
                .into(),
        }),
        _ => {}
    }
    if let Some(d) = always_on_delay_s.filter(|d| *d >= period_s - 1e-12) {
        not_excluded.push(NotExcluded {
            name: format!("{base}_long_lines"),
            why: format!(
                "an always-on delay of {d:.4} s is what {:.2} m of line gives (L = d c, its lag \
                 in the time constant): the valve experiments cannot tell the valve's own delay \
                 from a line's",
                d * SPEED_OF_SOUND_MPS
            ),
        });
    }
    not_excluded.push(NotExcluded {
        name: "orifice".into(),
        why: "not tested: the first-order fits do not test the shape of the rise (a choked fill \
              from vent is a ramp, not an exponential); compare the valve step's residual with \
              the sensor's noise"
            .into(),
    });
    Discrimination {
        supported,
        not_excluded,
        idle_chamber: idle,
        vent_pulses: None,
    }
}
