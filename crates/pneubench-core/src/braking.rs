//! The stopping distance the supervisor's stroke limit uses: an upper bound on how far the rod
//! travels once the safe state is commanded (valves vented, lock engaged).
//!
//! The rod moves toward an end at `v0 >= 0`. From the moment the safe state is written, along
//! the direction of motion, the forces on the moving mass `m` are bounded as follows:
//!
//! - chamber pressures: the valves are first-order lags `tau` behind a dead time `t_d`
//!   (thesis eq. 3.9). During the dead time each chamber still follows commands already sent,
//!   so its pressure stays between its present value and the extremes of those commands: the
//!   pressure force toward the end is at most `F_d`, the largest force any mix of those
//!   pressures gives. After the dead time both chambers vent with the same lag, so the force
//!   is at most `F_d exp(-(t - t_d) / tau)` (zero at once for an ideal valve, `tau = 0`);
//! - an external force the board does not know (a spring, gravity on an inclined axis, a
//!   push), at most `F_ext` toward the end, all the time: the configured bound
//!   ([`SupervisorConfig::external_force_n`]);
//! - Coulomb friction `mu_c` and viscous friction `mu_v v` against the motion (the law's
//!   model, assumed not to exceed the real friction), and the lock's holding force `F_lock`
//!   once its engage time `t_lock` has passed.
//!
//! The moving mass is the law's model mass. The bound integrates `m dv/dt = F(t) - mu_v v`
//! with `F(t) = F_p(t) + F_ext - mu_c - F_lock [t >= t_lock]` in steps of `h`, each step with
//! the force at its start held constant and solved exactly. That force bound can only fall
//! over time (the pressure bound decays, the lock only adds), so the held value is the step's
//! largest and the result is an upper bound on the true distance (comparison principle for
//! `dv/dt = f(t) - (mu_v / m) v`). When the net force at the moment the rod would stop still
//! pushes, the rod does not stop: the distance is infinite (the safe state cannot hold it).
//!
//! The supervisor uses the larger of this bound and the older reaction-and-coast estimate
//! ([`reaction_and_coast_m`]) when a lock is fitted. Without a lock, venting alone cannot
//! stop a rod driven at speed within the stroke (the chambers push for several valve time
//! constants while friction alone brakes), and no push stronger than friction can be resisted
//! at all, so no useful bound exists: the estimate alone decides, without the external force
//! (tripping could not help against it): a documented limit of a lockless rig.

use crate::supervisor::{DELAY_LEN, Inputs, SupervisorConfig};

/// Integration step of the bound, s.
const STEP_S: f64 = 5e-4;

/// Longest time the bound follows the rod, s: a rod still moving after this is taken to
/// reach the end (infinite distance).
const HORIZON_S: f64 = 2.0;

/// What the stopping distance starts from, along the direction of motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrakingStart {
    /// Speed toward the end, m/s (>= 0).
    pub speed_mps: f64,
    /// Largest pressure force toward the end during the valves' dead time (at least the
    /// present one), N; negative when the chambers brake.
    pub dead_time_force_n: f64,
}

/// The stroke limit: whether the stopping distance from now, toward the end the rod moves to,
/// would pass that end's braking margin. With a lock fitted, the larger of the estimate and
/// the bound; without, the estimate alone, push-free (see the module's documentation).
pub(crate) fn stroke_limit_reached(
    c: &SupervisorConfig,
    input: &Inputs,
    last_counts: Option<i64>,
    delay: (&[[f64; DELAY_LEN]; 2], usize),
) -> bool {
    let s = crate::control::sign(input.velocity_mps);
    let room_m = if s > 0.0 {
        c.stroke_m - c.braking_margin_m - input.position_m
    } else {
        input.position_m - c.braking_margin_m
    };
    if !room_m.is_finite() {
        return false;
    }
    let mut free = *c;
    if !c.lock_present {
        free.external_force_n = 0.0;
    }
    let estimate = reaction_and_coast_m(&free, libm::fabs(input.velocity_mps));
    let stop = if c.lock_present {
        let start = braking_start(c, input, last_counts, delay, s);
        estimate.max(stopping_distance_m(c, &start, room_m.max(0.0)))
    } else {
        estimate
    };
    stop > room_m
}

/// Where the worst-case stop starts for a rod moving toward `s` (+1 or -1): the speed (the
/// larger of the estimate and the last count difference, plus a period of the largest
/// acceleration, since the estimate is up to a period old) and the largest pressure force
/// toward the end while the valves' dead time runs out (`delay`: the supervisor's line of
/// commands and its head; those not yet applied may push harder than the chambers do now).
pub(crate) fn braking_start(
    c: &SupervisorConfig,
    input: &Inputs,
    last_counts: Option<i64>,
    delay: (&[[f64; DELAY_LEN]; 2], usize),
    s: f64,
) -> BrakingStart {
    let (line, head) = delay;
    let pending = (0..(c.valve_dead_time_ticks as usize).min(DELAY_LEN - 1)).map(|back| {
        let i = (head + DELAY_LEN - 1 - back) % DELAY_LEN;
        [line[0][i], line[1][i]]
    });
    let raw_mps = last_counts.map_or(0.0, |last| {
        (input.counts - last) as f64 * c.count_m / c.period_s
    });
    let push_now_n = s * input.pressure_force_n;
    let mut p1 = [input.pressures_pa[0]; 2];
    let mut p2 = [input.pressures_pa[1]; 2];
    for [c1, c2] in pending {
        p1 = [p1[0].min(c1), p1[1].max(c1)];
        p2 = [p2[0].min(c2), p2[1].max(c2)];
    }
    let dead_time_force_n = if s > 0.0 {
        p1[1] * c.bore_area_m2 - p2[0] * c.rod_side_area_m2
    } else {
        p2[1] * c.rod_side_area_m2 - p1[0] * c.bore_area_m2
    }
    .max(push_now_n);
    let accel =
        (push_now_n + c.external_force_n - c.model_coulomb_n).max(0.0) / c.model_mass_kg.max(1e-6);
    BrakingStart {
        speed_mps: libm::fabs(input.velocity_mps).max(s * raw_mps) + accel * c.period_s,
        dead_time_force_n,
    }
}

/// Constant net force `force_n` against viscous `c` on mass `m` for `h` seconds from speed
/// `v0`: the distance, the end speed, and whether the rod stopped within `h` (only when
/// `force_n <= 0`; the distance is then the distance to the stop).
fn step(v0: f64, force_n: f64, c: f64, m: f64, h: f64) -> (f64, f64, bool) {
    if force_n <= 0.0 {
        let brake = -force_n;
        // Time and distance to stop under the braking force and viscous friction.
        let (t_stop, d_stop) = if c > 0.0 {
            let t = (m / c) * libm::log1p(c * v0 / brake.max(1e-12));
            let d = (m / c) * (v0 - (brake / c) * libm::log1p(c * v0 / brake.max(1e-12)));
            (t, d)
        } else if brake > 0.0 {
            (m * v0 / brake, m * v0 * v0 / (2.0 * brake))
        } else {
            (f64::INFINITY, f64::INFINITY)
        };
        if t_stop <= h {
            return (d_stop.max(0.0), 0.0, true);
        }
    }
    let (d, v) = if c > 0.0 {
        let beta = c / m;
        let terminal = force_n / c;
        let decay = libm::exp(-beta * h);
        (
            terminal * h + (v0 - terminal) * (1.0 - decay) / beta,
            terminal + (v0 - terminal) * decay,
        )
    } else {
        let a = force_n / m;
        (v0 * h + 0.5 * a * h * h, v0 + a * h)
    };
    (d, v, false)
}

/// The lag with which the safe state's vent empties a pressurised chamber, s: the exhaust lag
/// of the vent model (whose dead time from vent never delays a vent: only the line,
/// `valve_dead_time_ticks`, does), the valve's lag otherwise.
pub fn venting_time_constant_s(c: &SupervisorConfig) -> f64 {
    if c.valve_vent_model {
        c.valve_exhaust_time_constant_s
    } else {
        c.valve_time_constant_s
    }
}

/// The reaction-and-coast estimate: the reaction distance `v t_r` (the lock closing, the
/// chambers venting: `t_r = t_lock + tau + t_d`, the speed held, the external force adding
/// `F_ext t_r^2 / (2 m)`) plus the coast-down against the lock and friction less the external
/// force, `(m / c) (v - (F / c) ln(1 + c v / F))` with `F = F_lock + mu_c - F_ext`, `c = mu_v`
/// (`m v^2 / (2 F)` when `c = 0`; infinite when `F <= 0`). It ignores the pressure still
/// pushing while the valves vent: an estimate, not a bound, used where no bound exists (see
/// [`stopping_distance_m`]).
pub fn reaction_and_coast_m(c: &SupervisorConfig, speed_mps: f64) -> f64 {
    let reaction_s = (c.lock_engage_ticks + c.valve_dead_time_ticks) as f64 * c.period_s
        + venting_time_constant_s(c);
    let (m, viscous) = (c.model_mass_kg, c.model_viscous_ns_per_m);
    let brake = c.lock_holding_force_n + c.model_coulomb_n - c.external_force_n;
    if c.external_force_n > 0.0 && brake <= 0.0 {
        return f64::INFINITY;
    }
    let force = brake.max(1e-6);
    let coast = if viscous > 0.0 {
        (m / viscous) * (speed_mps - (force / viscous) * libm::log1p(viscous * speed_mps / force))
    } else {
        m * speed_mps * speed_mps / (2.0 * force)
    };
    let pushed = if c.external_force_n > 0.0 {
        c.external_force_n * reaction_s * reaction_s / (2.0 * m.max(1e-6))
    } else {
        0.0
    };
    speed_mps * reaction_s + pushed + coast
}

/// How far the rod travels from `start` before it stops, once the safe state is commanded; an
/// upper bound under the assumptions of this module. Stops counting past `limit_m` (the
/// result is then some distance beyond it) and returns infinity for a rod the safe state
/// cannot stop within two seconds.
pub fn stopping_distance_m(c: &SupervisorConfig, start: &BrakingStart, limit_m: f64) -> f64 {
    let m = c.model_mass_kg.max(1e-6);
    let viscous = c.model_viscous_ns_per_m.max(0.0);
    let t_dead = c.valve_dead_time_ticks as f64 * c.period_s;
    let t_lock = c.lock_engage_ticks as f64 * c.period_s;
    let tau = venting_time_constant_s(c);
    let pressure_at = |t: f64| {
        if t < t_dead {
            start.dead_time_force_n
        } else if tau > 0.0 {
            start.dead_time_force_n * libm::exp(-(t - t_dead) / tau)
        } else {
            0.0
        }
    };
    // Once the pressure has vented and the lock holds, a push left over never lets it stop.
    let lock = if c.lock_present {
        c.lock_holding_force_n
    } else {
        0.0
    };
    if c.external_force_n - c.model_coulomb_n - lock > 0.0 {
        return f64::INFINITY;
    }
    let (mut t, mut v, mut x) = (0.0, start.speed_mps.max(0.0), 0.0);
    while t < HORIZON_S {
        let lock = if t >= t_lock { lock } else { 0.0 };
        // At rest already: only a net push restarts it.
        let net = pressure_at(t) + c.external_force_n - c.model_coulomb_n - lock;
        if v <= 0.0 && net <= 0.0 {
            return x;
        }
        let (d, end_speed, stopped) = step(v, net, viscous, m, STEP_S);
        x += d;
        if stopped {
            // Stopped with the force no longer pushing; it can only fall from here.
            return x;
        }
        if x > limit_m {
            return x;
        }
        v = end_speed.max(0.0);
        t += STEP_S;
    }
    f64::INFINITY
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> SupervisorConfig {
        let mut c = SupervisorConfig::permissive(6e5, 0.114, 1e-3);
        c.lock_present = true;
        c.lock_holding_force_n = 30.0;
        c.model_mass_kg = 1.2;
        c.model_viscous_ns_per_m = 0.0;
        c.model_coulomb_n = 0.8;
        c.lock_engage_ticks = 0;
        c.valve_time_constant_s = 0.0;
        c
    }

    /// No pressure, the lock at once, no viscous friction: the analytic `m v^2 / (2 F)`.
    #[test]
    fn constant_braking_is_exact() {
        let c = config();
        let start = BrakingStart {
            speed_mps: 0.5,
            dead_time_force_n: 0.0,
        };
        let d = stopping_distance_m(&c, &start, 1.0);
        let exact = 1.2 * 0.25 / (2.0 * 30.8);
        assert!((d - exact).abs() < 1e-12, "{d} vs {exact}");
    }

    /// A push the safe state cannot hold: infinite; a venting chamber that pushes, an unknown
    /// force and a late lock each lengthen the stop.
    #[test]
    fn every_push_lengthens_the_stop() {
        let c = config();
        let start = BrakingStart {
            speed_mps: 0.5,
            dead_time_force_n: 0.0,
        };
        let base = stopping_distance_m(&c, &start, 1.0);
        let mut held = c;
        held.external_force_n = 40.0;
        assert_eq!(stopping_distance_m(&held, &start, 1.0), f64::INFINITY);
        let mut pushed = c;
        pushed.external_force_n = 9.4;
        let mut venting = c;
        venting.valve_time_constant_s = 0.02;
        let venting_start = BrakingStart {
            dead_time_force_n: 120.0,
            ..start
        };
        let mut late = c;
        late.lock_engage_ticks = 20;
        for longer in [
            stopping_distance_m(&pushed, &start, 1.0),
            stopping_distance_m(&venting, &venting_start, 1.0),
            stopping_distance_m(&late, &start, 1.0),
        ] {
            assert!(longer > base * 1.05, "{longer} vs {base}");
        }
        // The pushed stop against 21.4 N instead of 30.8 N: exact again.
        let exact = 1.2 * 0.25 / (2.0 * 21.4);
        assert!((stopping_distance_m(&pushed, &start, 1.0) - exact).abs() < 1e-12);
    }
}
