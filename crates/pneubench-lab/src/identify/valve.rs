//! The valve fits: first order plus dead time (eq. 3.9, MATLAB `procest` P1D) from the step
//! log, and the same model by simulation error from the PRBS log.
//!
//! Model of the driven chamber's pressure for a command step of `u` at `t0`:
//!
//! ```text
//! p(t) = K u (1 - exp(-(t - t0 - d) / tau))   for t > t0 + d,   0 before
//! ```
//!
//! with K the gain (dimensionless), tau the time constant (s) and d the dead time (s, on the
//! sample grid). For a fixed (tau, d) the model is linear in K, so K has a closed form; tau is
//! searched on its logarithm over 0.1 ms to 1 s by golden section; d by enumeration.

use super::stats::{golden_section, jacobian_variances, t95};
use super::{Estimate, IdentifyError, Log};
use nalgebra::DMatrix;

/// The range of the time-constant search, s.
const TAU_RANGE_S: (f64, f64) = (1e-4, 1.0);

/// First order plus dead time: step of size `u` at `t0`: `K u (1 - exp(-(t - t0 - d) / tau))`.
fn fopdt(t: f64, step_s: f64, u: f64, gain: f64, tau: f64, dead: f64) -> f64 {
    let s = t - step_s - dead;
    if s <= 0.0 {
        0.0
    } else {
        gain * u * (1.0 - (-s / tau).exp())
    }
}

/// The driven chamber's commands and measured pressures of a valve log.
fn valve_series(log: &Log) -> (Vec<f64>, Vec<f64>) {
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

struct ValveFit {
    gain: f64,
    tau: f64,
    dead: f64,
    sse: f64,
}

pub(super) fn fit_valve(log: &Log) -> Result<(Estimate, Estimate, Estimate, f64), IdentifyError> {
    let bad = |why: &str| IdentifyError::BadLog {
        file: log.spec.file.clone(),
        why: why.to_string(),
    };
    let rows = &log.rows;
    if rows.len() < 50 {
        return Err(bad("too short: a valve step needs at least 50 samples"));
    }
    let (command, measured) = valve_series(log);
    let u = command.iter().copied().fold(0.0, f64::max);
    if u <= 0.0 {
        return Err(bad("no step: the command never rises above 0"));
    }
    let step_s = rows
        .iter()
        .zip(&command)
        .find(|(_, c)| **c > 0.5 * u)
        .map(|(r, _)| r.t_s)
        .unwrap_or(log.spec.step_time_s);
    let period = (rows[rows.len() - 1].t_s - rows[0].t_s) / (rows.len() - 1) as f64;
    let times: Vec<f64> = rows.iter().map(|r| r.t_s).collect();
    if measured.iter().copied().fold(0.0, f64::max) < 0.1 * u {
        return Err(bad(
            "the pressure never follows the command: the valve step needs a response",
        ));
    }
    let sse_for = |gain: f64, tau: f64, dead: f64| -> f64 {
        times
            .iter()
            .zip(&measured)
            .map(|(t, y)| (y - fopdt(*t, step_s, u, gain, tau, dead)).powi(2))
            .sum()
    };
    // For fixed tau and dead time, the best gain is linear least squares.
    let best_gain = |tau: f64, dead: f64| -> f64 {
        let (num, den) = times
            .iter()
            .zip(&measured)
            .fold((0.0, 0.0), |(n, d), (t, y)| {
                let basis = fopdt(*t, step_s, u, 1.0, tau, dead);
                (n + basis * y, d + basis * basis)
            });
        if den > 0.0 { num / den } else { 0.0 }
    };
    let fit_tau = |dead: f64| -> Option<ValveFit> {
        // Golden section on log(tau) over TAU_RANGE_S.
        let cost = |log_tau: f64| {
            let tau = log_tau.exp();
            sse_for(best_gain(tau, dead), tau, dead)
        };
        let tau = golden_section(TAU_RANGE_S.0.ln(), TAU_RANGE_S.1.ln(), 80, cost)?.exp();
        let gain = best_gain(tau, dead);
        Some(ValveFit {
            gain,
            tau,
            dead,
            sse: sse_for(gain, tau, dead),
        })
    };
    let max_dead_samples = ((times[times.len() - 1] - step_s) * 0.5 / period) as usize;
    let best = (0..=max_dead_samples.min(200))
        .filter_map(|n| fit_tau(n as f64 * period))
        .min_by(|x, y| x.sse.total_cmp(&y.sse))
        .ok_or_else(|| bad("no dead time candidate"))?;
    // Intervals from the Jacobian of the model in (gain, tau), analytic:
    // dp/dK = u (1 - exp(-s / tau)), dp/dtau = -K u (s / tau^2) exp(-s / tau), s = t - t0 - d.
    let n = times.len();
    let jacobian = DMatrix::from_fn(n, 2, |i, j| {
        let s = times[i] - step_s - best.dead;
        if s <= 0.0 {
            return 0.0;
        }
        let decay = (-s / best.tau).exp();
        match j {
            0 => u * (1.0 - decay),
            _ => -best.gain * u * s / (best.tau * best.tau) * decay,
        }
    });
    // Three parameters were fitted (K, tau, d).
    let dof = n.saturating_sub(3).max(1);
    let variances = jacobian_variances(jacobian, best.sse / dof as f64);
    let (var_gain, var_tau) = (variances[0], variances[1]);
    let t = t95(dof);
    Ok((
        Estimate::pm(best.gain, t * var_gain.sqrt()),
        Estimate::pm(best.tau, t * var_tau.sqrt()),
        Estimate::pm(best.dead, period),
        (best.sse / n as f64).sqrt(),
    ))
}

/// The valve's first-order-plus-dead-time model fitted to any input (here the PRBS) by
/// simulation error: for a dead time of `d` samples and a time constant tau, the discrete
/// response to the held commands, `p[k+1] = K u[k-d] + (p[k] - K u[k-d]) exp(-T / tau)`, is
/// linear in K (closed form); tau by golden section, d on the grid. Exact for commands held
/// over each period. The fit starts where the chamber is first pressurised (its reading at
/// half the lowest positive command), so that its dead time is the one of a pressurised
/// chamber: a valve whose dead time applies only on reopening from vent shows it in the step
/// from vent ([`fit_valve`]) and not here.
pub(super) fn fit_valve_general(log: &Log) -> Result<(f64, f64, f64, f64), IdentifyError> {
    let bad = |why: &str| IdentifyError::BadLog {
        file: log.spec.file.clone(),
        why: why.to_string(),
    };
    let rows = &log.rows;
    if rows.len() < 100 {
        return Err(bad("too short: a PRBS fit needs at least 100 samples"));
    }
    let (command, measured) = valve_series(log);
    let period = (rows[rows.len() - 1].t_s - rows[0].t_s) / (rows.len() - 1) as f64;
    let lowest = command
        .iter()
        .copied()
        .filter(|&c| c > 0.0)
        .fold(f64::INFINITY, f64::min);
    let first = measured
        .iter()
        .position(|&p| p >= 0.5 * lowest)
        .unwrap_or(0);
    if rows.len() - first < 100 {
        return Err(bad(
            "too short: a PRBS fit needs at least 100 samples once the chamber is pressurised",
        ));
    }
    let (command, measured) = (&command[..], &measured[first..]);
    let unit_response = |tau: f64, delay: usize| -> Vec<f64> {
        let retain = (-period / tau).exp();
        let mut p = measured[0];
        let mut out = Vec::with_capacity(measured.len());
        for k in first..command.len() {
            out.push(p);
            let u = if k >= delay { command[k - delay] } else { 0.0 };
            p = u + (p - u) * retain;
        }
        out
    };
    let sse_gain = |tau: f64, delay: usize| -> (f64, f64) {
        // Unit-gain response r with the initial pressure removed; K from least squares.
        let r = unit_response(tau, delay);
        let (num, den) = r
            .iter()
            .zip(measured)
            .fold((0.0, 0.0), |(n, d), (ri, y)| (n + ri * y, d + ri * ri));
        let gain = if den > 0.0 { num / den } else { 0.0 };
        let sse = r
            .iter()
            .zip(measured)
            .map(|(ri, y)| (y - gain * ri).powi(2))
            .sum();
        (sse, gain)
    };
    let mut best = (f64::INFINITY, 0.0, 0.0, 0usize);
    for delay in 0..=100usize.min(rows.len() / 4) {
        let cost = |log_tau: f64| sse_gain(log_tau.exp(), delay).0;
        let Some(log_tau) = golden_section(TAU_RANGE_S.0.ln(), TAU_RANGE_S.1.ln(), 60, cost) else {
            continue;
        };
        let tau = log_tau.exp();
        let (sse, gain) = sse_gain(tau, delay);
        if sse < best.0 {
            best = (sse, gain, tau, delay);
        }
    }
    let (sse, gain, tau, delay) = best;
    if !sse.is_finite() {
        return Err(bad(
            "no fit: the squared error is not finite for any dead time",
        ));
    }
    Ok((
        gain,
        tau,
        delay as f64 * period,
        (sse / measured.len() as f64).sqrt(),
    ))
}

/// The fill and exhaust lags apart, from the PRBS log once pressurised: the discrete model of
/// [`fit_valve_general`] with the time constant `tau_f` while the target is above the pressure
/// (filling) and `tau_e` while below (exhausting), `p[k+1] = K u + (p[k] - K u) exp(-T / tau)`;
/// the delay (samples) held at the symmetric fit's; the two time constants and the gain by
/// golden section, each with the others held, four rounds from the symmetric fit. Returns `(tau_f, tau_e)`,
/// s.
pub(super) fn fit_fill_exhaust(log: &Log, gain: f64, tau: f64, delay_s: f64) -> (f64, f64) {
    let rows = &log.rows;
    let (command, measured) = valve_series(log);
    if rows.len() < 100 {
        return (tau, tau);
    }
    let period = (rows[rows.len() - 1].t_s - rows[0].t_s) / (rows.len() - 1) as f64;
    let delay = (delay_s / period).round() as usize;
    let lowest = command
        .iter()
        .copied()
        .filter(|&c| c > 0.0)
        .fold(f64::INFINITY, f64::min);
    let first = measured
        .iter()
        .position(|&p| p >= 0.5 * lowest)
        .unwrap_or(0);
    let sse = |gain: f64, fill: f64, exhaust: f64| -> f64 {
        let (rf, re) = ((-period / fill).exp(), (-period / exhaust).exp());
        let mut p = measured[first];
        let mut total = 0.0;
        for k in first..command.len() {
            total += (measured[k] - p).powi(2);
            let u = gain * if k >= delay { command[k - delay] } else { 0.0 };
            p = u + (p - u) * if u > p { rf } else { re };
        }
        total
    };
    let (mut gain, mut fill, mut exhaust) = (gain, tau, tau);
    for _ in 0..12 {
        if let Some(l) = golden_section(TAU_RANGE_S.0.ln(), TAU_RANGE_S.1.ln(), 60, |l| {
            sse(gain, l.exp(), exhaust)
        }) {
            fill = l.exp();
        }
        if let Some(l) = golden_section(TAU_RANGE_S.0.ln(), TAU_RANGE_S.1.ln(), 60, |l| {
            sse(gain, fill, l.exp())
        }) {
            exhaust = l.exp();
        }
        if let Some(g) = golden_section(0.5 * gain, 1.5 * gain, 60, |g| sse(g, fill, exhaust)) {
            gain = g;
        }
    }
    (fill, exhaust)
}
