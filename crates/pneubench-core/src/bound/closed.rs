//! The bound's step recurrence in closed form, to guess the switch step in one go.
//!
//! While the piston moves under a held command `u`, one step of [`super::Setup::step`] is
//! affine in `(f1, f2, x, v)` with constant coefficients (`r1`, `r2` the lags' retentions,
//! `d = exp(-c h / m)`, `beta = c / m`, `T_n` the terminal velocity of step n's force):
//!
//! ```text
//! f1_n = u + g r1^n                                  g = f1_0 - u
//! f2_n = u + A r1^n + B r2^n                         A = (1 - r2) g r1 / (r1 - r2), B = f2_0 - u - A
//! T_n  = (f2_{n+1} + F_k - F_c) / c = T + (A r1^{n+1} + B r2^{n+1}) / c,   T = (u + F_k - F_c) / c
//! v_n  = d^n v_0 + T (1 - d^n) + (1 - d) / c  sum_i C_i r_i (d^n - r_i^n) / (d - r_i)
//! x_n  = x_0 + h sum_{j<n} T_j + (v_0 - v_n) / beta  (since (v_j - T_j)(1 - d) = v_j - v_{j+1})
//! ```
//!
//! so the state after any number of accelerating steps, and where the braking that follows
//! stops, are a few exponentials each. It is the same recurrence as the steps in exact
//! arithmetic; in floating point it differs from them by rounding, so it only guesses where the
//! search looks first: every answer still comes from trials integrated step by step.
//! It does not apply (returns `None`) without viscous friction, to a piston at rest, or where
//! two of `r1`, `r2`, `d` coincide.

use super::{STEP_S, Setup, State};

/// `r^n` for `0 <= r < 1` (`0^0 = 1`).
fn power(r: f64, ln_r: f64, n: f64) -> f64 {
    if r == 0.0 {
        if n == 0.0 { 1.0 } else { 0.0 }
    } else {
        libm::exp(n * ln_r)
    }
}

/// The closed form of the steps from one state under one command.
struct Affine {
    u: f64,
    r: [f64; 2],
    ln_r: [f64; 2],
    ln_d: f64,
    d: f64,
    coefficient: [f64; 2],
    terminal: f64,
    c: f64,
    beta: f64,
    start: State,
}

impl Affine {
    fn new(setup: &Setup<'_>, start: State, u: f64) -> Option<Self> {
        let m = setup.model;
        let (r, d, c) = (setup.retain, setup.decay, m.viscous_ns_per_m);
        let distinct = |a: f64, b: f64| (a - b).abs() > 1e-9;
        if !(start.moving && c > 0.0 && d > 0.0 && d < 1.0)
            || (r[0] > 0.0 && (!distinct(r[0], r[1]) || !distinct(r[0], d)))
            || (r[1] > 0.0 && !distinct(r[1], d))
        {
            return None;
        }
        let g = start.f1 - u;
        let a = if r[0] == 0.0 {
            0.0
        } else {
            (1.0 - r[1]) * g * r[0] / (r[0] - r[1])
        };
        let ln = |r: f64| if r > 0.0 { libm::log(r) } else { 0.0 };
        Some(Self {
            u,
            r,
            ln_r: [ln(r[0]), ln(r[1])],
            ln_d: libm::log(d),
            d,
            coefficient: [a, start.f2 - u - a],
            terminal: (u + m.constant_force_n - m.coulomb_n) / c,
            c,
            beta: setup.beta,
            start,
        })
    }

    /// The state after `n` steps.
    fn after(&self, n: f64) -> State {
        let s = &self.start;
        let dn = libm::exp(n * self.ln_d);
        let rn = [
            power(self.r[0], self.ln_r[0], n),
            power(self.r[1], self.ln_r[1], n),
        ];
        let mut v = dn * s.v + self.terminal * (1.0 - dn);
        let mut sum_t = n * self.terminal;
        for ((r, c), rn) in self.r.into_iter().zip(self.coefficient).zip(rn) {
            if r > 0.0 {
                v += (1.0 - self.d) / self.c * c * r * (dn - rn) / (self.d - r);
                sum_t += c * r * (1.0 - rn) / ((1.0 - r) * self.c);
            }
        }
        State {
            f1: self.u + (s.f1 - self.u) * rn[0],
            f2: self.u + self.coefficient[0] * rn[0] + self.coefficient[1] * rn[1],
            x: s.x + STEP_S * sum_t + (s.v - v) / self.beta,
            v,
            moving: true,
        }
    }

    /// Where the piston stops (the first step that ends at `v <= 0`, interpolated as the steps
    /// do), or `None` if it does not within `limit` steps.
    fn stop_x(&self, limit: f64) -> Option<f64> {
        const CHUNK: f64 = 128.0;
        let mut below = 0.0;
        let mut above = CHUNK;
        while self.after(above).v > 0.0 {
            below = above;
            above += CHUNK;
            if above > limit {
                return None;
            }
        }
        // The first whole n with v_n <= 0 lies in (below, above].
        while above - below > 1.0 {
            let mid = libm::floor(0.5 * (below + above));
            if self.after(mid).v > 0.0 {
                below = mid;
            } else {
                above = mid;
            }
        }
        let (before, after) = (self.after(above - 1.0), self.after(above));
        let fraction = if before.v > after.v {
            before.v / (before.v - after.v)
        } else {
            0.0
        };
        Some(before.x + 0.5 * before.v * fraction * STEP_S)
    }
}

impl Setup<'_> {
    /// The closed form's switch step: the real `k > from` at which the braking trial of
    /// `k` accelerating steps (going on from `prefix`, which holds `from` of them) stops at
    /// `distance_m`, by a safeguarded secant on the closed-form stopping point; `None` where
    /// the closed form does not apply or the search does not settle.
    pub(super) fn closed_switch_guess(
        &self,
        prefix: State,
        from: u32,
        distance_m: f64,
        first_guess: f64,
    ) -> Option<f64> {
        let accelerate = Affine::new(self, prefix, self.model.accelerate_force_n)?;
        let limit = f64::from(super::MAX_STEPS);
        let stop = |k: f64| -> Option<f64> {
            let at = accelerate.after(k - f64::from(from));
            Affine::new(self, at, -self.model.brake_force_n)?.stop_x(limit)
        };
        let lo_k = f64::from(from);
        let mut a = (lo_k, stop(lo_k)? - distance_m);
        if a.1 >= 0.0 {
            return None;
        }
        let mut k = if first_guess.is_finite() && first_guess > lo_k {
            first_guess
        } else {
            2.0 * lo_k
        };
        let mut b = (k, stop(k)? - distance_m);
        // Bracket the root, then a secant kept inside the bracket (bisection as a fallback).
        let mut grow = 0;
        while b.1 < 0.0 {
            a = b;
            k *= 2.0;
            grow += 1;
            if grow > 20 || k > limit {
                return None;
            }
            b = (k, stop(k)? - distance_m);
        }
        // Illinois: an end kept twice in a row has its value halved, so both ends close in.
        let mut kept_side = 0i8;
        for _ in 0..60 {
            if b.0 - a.0 < 0.01 {
                break;
            }
            let secant = a.0 - a.1 * (b.0 - a.0) / (b.1 - a.1);
            let k = if secant > a.0 && secant < b.0 {
                secant
            } else {
                0.5 * (a.0 + b.0)
            };
            let f = stop(k)? - distance_m;
            if f.abs() < 1e-9 * distance_m {
                return Some(k);
            }
            if f < 0.0 {
                a = (k, f);
                if kept_side == 1 {
                    b.1 *= 0.5;
                }
                kept_side = 1;
            } else {
                b = (k, f);
                if kept_side == -1 {
                    a.1 *= 0.5;
                }
                kept_side = -1;
            }
        }
        Some(a.0 - a.1 * (b.0 - a.0) / (b.1 - a.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bound::BoundModel;

    /// The closed form is the steps' recurrence: after 3000 accelerating steps and where the
    /// braking then stops, it agrees with the steps integrated one by one to rounding.
    #[test]
    fn the_closed_form_is_the_step_recurrence() {
        for lags in [[0.02, 0.0], [0.0, 0.0], [0.02, 0.005]] {
            let model = BoundModel {
                mass_kg: 0.268,
                accelerate_force_n: 46.8,
                brake_force_n: 41.4,
                viscous_ns_per_m: 22.8,
                coulomb_n: 0.8,
                static_n: 0.9,
                constant_force_n: 0.0,
                lags_s: lags,
                dead_time_s: 0.0,
            };
            let setup = Setup::new(&model);
            let start = setup.accelerate(State::REST, 0, 500);
            assert!(start.moving);
            let stepped = setup.accelerate(start, 500, 3500);
            let closed = Affine::new(&setup, start, model.accelerate_force_n)
                .unwrap()
                .after(3000.0);
            for (a, b) in [
                (stepped.f1, closed.f1),
                (stepped.f2, closed.f2),
                (stepped.x, closed.x),
                (stepped.v, closed.v),
            ] {
                assert!(
                    (a - b).abs() <= 1e-10 * (1.0 + a.abs()),
                    "{lags:?}: {a} vs {b}"
                );
            }
            let (end, _) = setup.run_keeping(stepped, 3500, 3500, f64::INFINITY);
            let stepped_stop = end.unwrap().0;
            let closed_stop = Affine::new(&setup, stepped, -model.brake_force_n)
                .unwrap()
                .stop_x(1e6)
                .unwrap();
            assert!(
                (stepped_stop - closed_stop).abs() < 1e-10,
                "{lags:?}: {stepped_stop} vs {closed_stop}"
            );
        }
    }
}
