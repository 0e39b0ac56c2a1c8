//! The friction fits (eq. 3.5 with one chamber driven): viscous and Coulomb friction from the
//! constant-pressure runs, static friction from the slow ramps.

use super::stats::t95;
use super::{IdentifyError, Log, LogRow};

/// The regression rows of a constant-pressure log: from breakaway (the pressure force reaching
/// the static friction `static_n`, fitted from the ramps; v = 0) on, the motion integrated
/// twice,
///
/// ```text
/// G(t) = int int F dt dt = m (x - x0) + mu_v int (x - x0) dt + mu_c (t - t0)^2 / 2
/// ```
///
/// which is linear in (m, mu_v, mu_c) and needs no differentiation of the quantized encoder.
pub(super) fn integrated_rows(
    log: &Log,
    area_m2: f64,
    static_n: f64,
) -> Result<Vec<([f64; 3], f64)>, IdentifyError> {
    let bad = |why: &str| IdentifyError::BadLog {
        file: log.spec.file.clone(),
        why: why.to_string(),
    };
    let rows = &log.rows;
    if rows.len() < 40 {
        return Err(bad(
            "too short: a constant-pressure run needs at least 40 samples",
        ));
    }
    let first = rows[0].encoder_counts;
    let Some(moving) = rows.iter().position(|r| r.encoder_counts != first) else {
        return Err(bad(
            "no motion: the encoder never changed; the friction fit needs the piston to move",
        ));
    };
    if (rows[rows.len() - 1].x_m - rows[0].x_m).abs() < 0.005 {
        return Err(bad(
            "no motion: the piston moved less than 5 mm; the friction fit needs a longer run",
        ));
    }
    // From the breakaway: the last sample before the pressure force passes the static
    // friction (the piston is at rest there, v = 0); the first count change comes later, once
    // it has already picked up speed.
    let force_of = |r: &LogRow| {
        (if log.spec.chamber == 1 {
            r.p1_sensor_pa
        } else {
            r.p2_sensor_pa
        }) * area_m2
    };
    // The crossing is taken on a 5-sample mean, so that sensor noise does not set it early.
    let smoothed = |i: usize| {
        let window = &rows[i.saturating_sub(2)..(i + 3).min(rows.len())];
        window.iter().map(force_of).sum::<f64>() / window.len() as f64
    };
    let start = (0..=moving)
        .find(|&i| smoothed(i) >= static_n)
        .unwrap_or(moving)
        .saturating_sub(1);
    let (t0, x0) = (rows[start].t_s, rows[start].x_m);
    let direction = if rows[rows.len() - 1].x_m >= x0 {
        1.0
    } else {
        -1.0
    };
    let force = |r: &LogRow| {
        (if log.spec.chamber == 1 {
            r.p1_sensor_pa
        } else {
            r.p2_sensor_pa
        }) * area_m2
    };
    let (mut inner, mut outer, mut x_integral) = (0.0, 0.0, 0.0);
    let mut out = Vec::new();
    for pair in rows[start..].windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let dt = b.t_s - a.t_s;
        let inner_before = inner;
        inner += 0.5 * (force(a) + force(b)) * dt;
        outer += 0.5 * (inner_before + inner) * dt;
        x_integral += 0.5 * ((a.x_m - x0) + (b.x_m - x0)) * dt * direction;
        let t = b.t_s - t0;
        out.push(([direction * (b.x_m - x0), x_integral, 0.5 * t * t], outer));
    }
    Ok(out)
}

/// The pressure force at breakaway, from a ramp log.
pub(super) fn breakaway_force(log: &Log, area_m2: f64) -> Result<(f64, f64), IdentifyError> {
    let bad = |why: &str| IdentifyError::BadLog {
        file: log.spec.file.clone(),
        why: why.to_string(),
    };
    let rows = &log.rows;
    let first = rows.first().ok_or_else(|| bad("empty"))?.encoder_counts;
    let at = rows.iter().position(|r| r.encoder_counts != first).ok_or_else(|| bad("no motion: the piston never broke away; the static-friction fit needs a ramp that moves it"))?;
    let t_break = rows[at].t_s;
    let window: Vec<&LogRow> = rows[..at]
        .iter()
        .filter(|r| r.t_s >= t_break - 0.3)
        .collect();
    if window.len() < 20 {
        return Err(bad(
            "too short: the static-friction fit needs 0.3 s of ramp before breakaway",
        ));
    }
    let pressure = |r: &LogRow| {
        if log.spec.chamber == 1 {
            r.p1_sensor_pa
        } else {
            r.p2_sensor_pa
        }
    };
    let nf = window.len() as f64;
    let tm = window.iter().map(|r| r.t_s).sum::<f64>() / nf;
    let pm = window.iter().map(|r| pressure(r)).sum::<f64>() / nf;
    let sxx = window.iter().map(|r| (r.t_s - tm).powi(2)).sum::<f64>();
    let slope = window
        .iter()
        .map(|r| (r.t_s - tm) * (pressure(r) - pm))
        .sum::<f64>()
        / sxx;
    let at_break = pm + slope * (t_break - tm);
    let residual = (window
        .iter()
        .map(|r| (pressure(r) - pm - slope * (r.t_s - tm)).powi(2))
        .sum::<f64>()
        / (nf - 2.0))
        .sqrt();
    let half = t95(window.len() - 2) * residual * (1.0 / nf + (t_break - tm).powi(2) / sxx).sqrt();
    // The force rises by slope * period while the first count is being crossed: half a period.
    Ok((at_break * area_m2, half * area_m2))
}
