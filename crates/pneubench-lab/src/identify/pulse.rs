//! The short pulses from vent: which dead time the valve has, one on reopening from vent
//! (`valve = "vent_dead_time"`) or one always in the loop (`fopdt` with `valve_dead_time_s`,
//! or a long line).
//!
//! The experiment (`vent_pulse_chamberC_Nms`, [`super::plans`]): both chambers vented, the
//! piston held at a stop by the driven chamber (blocked, as in the valve step), one chamber's
//! command raised to half the maximum pressure for `L` = [`PULSE_LENGTHS_S`] (3 to 60 ms,
//! shorter and longer than a plausible 30 ms dead time), then back to vent; one chamber at a
//! time.
//!
//! What each model predicts, with `d` the dead time of the step from vent
//! (`valve_dead_time_s`, [`super::fit`]) and `tau` the lag:
//!
//! - a dead time on reopening from vent: the valve reopens only once its target has stayed
//!   above the vent threshold for `d`, so a pulse with `L < d` gives no pressure rise at all,
//!   and one with `L > d` a rise of `L - d`;
//! - an always-on delay `d` (valve or line): every pulse passes, delayed by `d`, a rise of
//!   `K u (1 - exp(-L / tau))`: at `L` = 3 ms and `tau` = 20 ms, 14 % of the step's, far above
//!   any pressure sensor's noise.
//!
//! The test: a pulse *rose* where its peak (of the moving mean over [`SMOOTHING_SAMPLES`]
//! samples) above the baseline (the first sample) exceeds [`super::NOISE_SIGMAS`] noise deviations (from the
//! sample-to-sample differences) and [`super::MIN_RISE_PA`]. Pulses within
//! [`MARGIN_SAMPLES`] samples of `d` are not used (either model may or may not pass them). The
//! verdict: `"vent_dead_time"` where no pulse shorter than `d` rose and every longer one did;
//! `"fopdt"` where every pulse rose, a shorter one included (or the step from vent has no dead
//! time); `"cannot tell"` where no pulse is shorter than `d` (both models pass every pulse:
//! then only the pressurised PRBS's dead time can tell them apart) or the pulses disagree.
//! So the pulses tell the two apart for dead times of 5 ms and more (the shortest pulse, 3 ms,
//! plus [`MARGIN_SAMPLES`] samples at 1 kHz), where the step's dead time includes any line
//! delay (a line delays both edges of a pulse: with a vent dead time `d` and a line delay
//! `t_L`, the step's dead time is `d + t_L` and a pulse between `d` and `d + t_L` long passes,
//! which makes the pulses disagree where the plan has one).
//!
//! The dead time from the pulses ([`PulseTest::dead_time_s`]): the verdict's model (`fopdt`
//! where it cannot tell: up to a pulse's end the two are the same rise from `d`) fitted to
//! every pulse that rose, over the samples up to its end (and, for an always-on delay, the
//! step's dead time after it), by simulation error of the discrete first-order model with the
//! step's lag (the PRBS's exhaust lag while exhausting, where known), `d` on the sample grid,
//! the gain in closed form (the model is linear in it). Where the idle valve holds its air
//! (`idle_chamber = "trapped"`), a pulse's chamber holds its pressure after the pulse: the
//! baseline is therefore the first sample (both chambers vented), the noise from the last
//! fifth of the run (vented again, or held). Assumed: the sensor reads the driven chamber near
//! its inlet (thesis line 504), the piston cannot move (it is pushed into its stop), and the
//! rig lets the board command a chamber to vent and back within a sample.

use super::{Log, LogKind, MIN_RISE_PA, NOISE_SIGMAS};
use serde::Serialize;

/// The pulse lengths of the plan, s.
pub const PULSE_LENGTHS_S: [f64; 5] = [0.003, 0.01, 0.02, 0.04, 0.06];
/// Pulses within this many samples of the dead time from vent are not used in the verdict.
pub const MARGIN_SAMPLES: f64 = 2.0;
/// A pulse's peak is that of its moving mean over this many samples.
pub const SMOOTHING_SAMPLES: usize = 5;
/// The longest dead time the pulse fit tries, samples.
const MAX_DEAD_SAMPLES: usize = 100;

/// One pulse's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PulseResult {
    /// The log.
    pub log: String,
    /// Its chamber.
    pub chamber: u8,
    /// The pulse's length, s (the time its command stayed above 0).
    pub length_s: f64,
    /// Its peak above the baseline (of the moving mean over [`SMOOTHING_SAMPLES`] samples), Pa.
    pub peak_pa: f64,
    /// The threshold it is compared with, Pa.
    pub threshold_pa: f64,
    /// Whether it rose (peak above the threshold).
    pub rose: bool,
}

/// What the pulses from vent say about the valve's dead time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PulseTest {
    /// `"vent_dead_time"`, `"fopdt"` or `"cannot tell"`.
    pub verdict: &'static str,
    /// Why, in words.
    pub why: String,
    /// The dead time the pulses give (the verdict's model), s; `None` where none rose.
    pub dead_time_s: Option<f64>,
    /// Each pulse.
    pub pulses: Vec<PulseResult>,
}

fn driven(log: &Log) -> (Vec<f64>, Vec<f64>) {
    log.rows
        .iter()
        .map(|r| {
            if log.spec.chamber == 1 {
                (r.command1_pa, r.p1_sensor_pa)
            } else {
                (r.command2_pa, r.p2_sensor_pa)
            }
        })
        .unzip()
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

/// The unit-gain response of the discrete first-order model to `command` (held over each
/// period), from 0 Pa: `p[k+1] = u + (p[k] - u) r`, `r` the filling or exhausting retention.
/// `vent`: the target is the command from sample `dead` on if the command has been on that
/// long without interruption, else 0 (vented); otherwise the command delayed by `dead`.
fn unit_response(command: &[f64], dead: usize, vent: bool, retain: [f64; 2]) -> Vec<f64> {
    let mut p = 0.0;
    let mut on_for = 0usize;
    let mut out = Vec::with_capacity(command.len());
    for k in 0..command.len() {
        out.push(p);
        let u = if vent {
            on_for = if command[k] > 0.0 { on_for + 1 } else { 0 };
            if on_for > dead { command[k] } else { 0.0 }
        } else if k >= dead {
            command[k - dead]
        } else {
            0.0
        };
        p = u + (p - u) * if u > p { retain[0] } else { retain[1] };
    }
    out
}

/// The dead time (samples) of least squared error over `logs` for the model (`vent` or not),
/// the gain in closed form.
///
/// Each pulse is fitted over its first `on + 1 + extra` samples (`on` the samples its command
/// is on): up to its end both models are the same response (a rise from `d` to `L`), so that
/// neither what follows (venting, or a trapped chamber holding its air) nor the model's choice
/// biases the dead time; `extra` (the step's dead time, for an always-on delay) lets a pulse
/// shorter than the delay show its rise.
fn fit_dead_samples(
    logs: &[(Vec<f64>, Vec<f64>)],
    vent: bool,
    retain: [f64; 2],
    extra: usize,
) -> usize {
    let logs: Vec<(Vec<f64>, Vec<f64>)> = logs
        .iter()
        .map(|(c, y)| {
            let on = c.iter().filter(|u| **u > 0.0).count();
            let n = (on + 1 + extra).min(c.len());
            (c[..n].to_vec(), y[..n].to_vec())
        })
        .collect();
    let logs = &logs[..];
    let mut best = (f64::INFINITY, 0usize);
    for dead in 0..=MAX_DEAD_SAMPLES {
        let responses: Vec<Vec<f64>> = logs
            .iter()
            .map(|(c, _)| unit_response(c, dead, vent, retain))
            .collect();
        let (num, den) = responses
            .iter()
            .zip(logs)
            .flat_map(|(r, (_, y))| r.iter().zip(y))
            .fold((0.0, 0.0), |(n, d), (r, y)| (n + r * y, d + r * r));
        let gain = if den > 0.0 { num / den } else { 0.0 };
        let sse: f64 = responses
            .iter()
            .zip(logs)
            .flat_map(|(r, (_, y))| r.iter().zip(y))
            .map(|(r, y)| (y - gain * r).powi(2))
            .sum();
        if sse < best.0 {
            best = (sse, dead);
        }
    }
    best.1
}

/// The pulse test over the `vent_pulse` logs (`None` without any), given the dead time of the
/// step from vent `step_dead_s`, the fill and exhaust lags `[tau_f, tau_e]` (s) and the sample
/// period (s).
pub fn pulse_test(
    logs: &[Log],
    step_dead_s: f64,
    lags_s: [f64; 2],
    period_s: f64,
) -> Option<PulseTest> {
    let pulse_logs: Vec<&Log> = logs
        .iter()
        .filter(|l| l.spec.kind == LogKind::VentPulse && l.rows.len() >= 20)
        .collect();
    if pulse_logs.is_empty() {
        return None;
    }
    let mut pulses = Vec::new();
    let mut series = Vec::new();
    for log in &pulse_logs {
        let (command, measured) = driven(log);
        let n = measured.len();
        let baseline = measured[0];
        let y: Vec<f64> = measured.iter().map(|p| p - baseline).collect();
        // The peak of the 5-sample moving mean: a rise lasts many samples (the valve's lag),
        // the sensor's noise does not.
        let peak = y
            .windows(SMOOTHING_SAMPLES)
            .map(|w| w.iter().sum::<f64>() / SMOOTHING_SAMPLES as f64)
            .fold(f64::NEG_INFINITY, f64::max);
        let threshold = (NOISE_SIGMAS * noise_sigma(&measured[n - n / 5..])).max(MIN_RISE_PA);
        let length_s = command.iter().filter(|c| **c > 0.0).count() as f64 * period_s;
        let rose = peak > threshold;
        pulses.push(PulseResult {
            log: log.spec.file.clone(),
            chamber: log.spec.chamber,
            length_s,
            peak_pa: peak,
            threshold_pa: threshold,
            rose,
        });
        if rose {
            series.push((command, y));
        }
    }
    let margin = MARGIN_SAMPLES * period_s;
    let shorter: Vec<&PulseResult> = pulses
        .iter()
        .filter(|p| p.length_s < step_dead_s - margin + 1e-9)
        .collect();
    let longer: Vec<&PulseResult> = pulses
        .iter()
        .filter(|p| p.length_s > step_dead_s + margin - 1e-9)
        .collect();
    let ms = |s: f64| s * 1e3;
    let (verdict, why) = if step_dead_s < margin {
        (
            "fopdt",
            format!(
                "the step from vent has no dead time ({:.0} ms) for a vent dead time to explain",
                ms(step_dead_s)
            ),
        )
    } else if shorter.is_empty() {
        (
            "cannot tell",
            format!(
                "no pulse is shorter than the step's dead time of {:.0} ms: both models pass every pulse",
                ms(step_dead_s)
            ),
        )
    } else if shorter.iter().all(|p| !p.rose) && longer.iter().all(|p| p.rose) {
        (
            "vent_dead_time",
            format!(
                "no pulse shorter than the step's dead time of {:.0} ms raised the pressure, every longer one did",
                ms(step_dead_s)
            ),
        )
    } else if shorter.iter().all(|p| p.rose) && longer.iter().all(|p| p.rose) {
        (
            "fopdt",
            format!(
                "every pulse raised the pressure, those shorter than the step's dead time of {:.0} ms included: the delay is always in the loop",
                ms(step_dead_s)
            ),
        )
    } else {
        (
            "cannot tell",
            "the pulses disagree: some shorter than the step's dead time rose and some did not, \
             or a longer one did not"
                .to_string(),
        )
    };
    let retain = [(-period_s / lags_s[0]).exp(), (-period_s / lags_s[1]).exp()];
    let extra = if verdict == "fopdt" {
        (step_dead_s / period_s).round() as usize + MARGIN_SAMPLES as usize
    } else {
        0
    };
    let dead_time_s = (!series.is_empty()).then(|| {
        fit_dead_samples(&series, verdict == "vent_dead_time", retain, extra) as f64 * period_s
    });
    Some(PulseTest {
        verdict,
        why,
        dead_time_s,
        pulses,
    })
}
