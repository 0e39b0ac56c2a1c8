//! The time-optimal bound of a set-point move: the shortest time in which any law could bring
//! the piston from rest to rest at the target, given the largest forces the valves can give,
//! the friction, the valve lag and the dead time (SPEC-NOTES section 4).
//!
//! Model (units SI; the move is taken in its own direction, so `x` grows from 0 to `X`):
//!
//! ```text
//! command u(t) = +F_a for t < t1, then -F_b        (bang-bang, one switch)
//! force   f    = u through the valve's lags         (tau_i f_i' = f_{i-1} - f_i, f_0 = u)
//! motion  m x'' = f + F_k - c x' - F_c              (while moving, x' > 0)
//! start   the piston breaks away once f + F_k > F_s (static friction)
//! end     the first time x' returns to 0 after moving; t1 is chosen so that x there is X
//! bound   T = t_stop + t_0                          (the dead time delays everything)
//! ```
//!
//! `F_a` is the largest push in the direction of motion (full pressure on that chamber, the
//! other vented), `F_b` the largest push against it, `c` the viscous friction (damper
//! included), `F_c` and `F_s` the Coulomb and static friction, `F_k` any constant force along
//! the motion (the constant-force spring, negative when it pulls back). With every force
//! bounded by `F_a` and `F_b` at the valve input, no input reaches `X` with `x' = 0` sooner
//! (the bang-bang switch is the time-optimal control of this monotone system; a third switch to
//! bring the force back within static friction at the end would only add time). It is a lower
//! bound: the band (0.1 mm) is not subtracted and the end force is not required to hold the
//! piston.
//!
//! With the thesis rig (46.8 / 41.4 N, 0.268 kg, 22.8 N s/m, 0.8 N, 0.9 N) and a 30 ms dead
//! time it gives 42.6 / 64.2 / 80.9 ms for the 6.35 / 38.1 / 69.85 mm steps, and 58.0 / 87.2 /
//! 106.4 ms with a 20 ms first-order lag as well: the 42/64/81 and 58/87/106 ms of SPEC-NOTES
//! section 4.
//!
//! The integration is exact for a constant force over each step of [`STEP_S`] (the piston part,
//! as the plant does it) and exact for a held input through each lag; the switch time is found
//! by bisection (the stopping point grows with `t1`). Everything is bounded: at most
//! [`MAX_STEPS`] steps a trial, a fixed number of bisections, no allocation, no panic.

/// Integration step of the bound, s.
pub const STEP_S: f64 = 1.0e-5;
/// Most steps of one trial (10 s at [`STEP_S`]): a trial that has not stopped by then counts
/// as having gone past the target.
pub const MAX_STEPS: u32 = 1_000_000;
const BISECTIONS: u32 = 48;

/// What the bound needs to know about the rig, for one direction of motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundModel {
    /// Moving mass m, kg (carriage plus added weights).
    pub mass_kg: f64,
    /// Largest push in the direction of motion F_a, N.
    pub accelerate_force_n: f64,
    /// Largest push against the motion F_b, N.
    pub brake_force_n: f64,
    /// Viscous friction c, N s/m (damper included).
    pub viscous_ns_per_m: f64,
    /// Coulomb friction F_c, N.
    pub coulomb_n: f64,
    /// Static friction F_s, N.
    pub static_n: f64,
    /// Constant force along the motion F_k, N (a spring pulling back is negative).
    pub constant_force_n: f64,
    /// Time constants of the valve's first-order lags, s (0: no lag).
    pub lags_s: [f64; 2],
    /// Pure dead time of the valve, s.
    pub dead_time_s: f64,
}

impl BoundModel {
    /// The bound for a move of `distance_m` (> 0) from rest, s; `None` when the forces cannot
    /// move the piston (`F_a + F_k` not above static friction) or an input is not finite or
    /// negative where it must not be.
    pub fn time_optimal_s(&self, distance_m: f64) -> Option<f64> {
        let values = [
            self.mass_kg,
            self.accelerate_force_n,
            self.brake_force_n,
            self.viscous_ns_per_m,
            self.coulomb_n,
            self.static_n,
            self.lags_s[0],
            self.lags_s[1],
            self.dead_time_s,
        ];
        if values.iter().any(|v| !v.is_finite() || *v < 0.0)
            || !self.constant_force_n.is_finite()
            || !distance_m.is_finite()
            || self.mass_kg <= 0.0
        {
            return None;
        }
        if distance_m <= 0.0 {
            return Some(0.0);
        }
        if self.accelerate_force_n + self.constant_force_n <= self.static_n {
            return None;
        }
        // Grow t1 until the move reaches the target, then bisect.
        let mut hi = 1.0e-3;
        loop {
            match self.trial(hi) {
                Some((x, _)) if x < distance_m => {}
                _ => break,
            }
            hi *= 2.0;
            if hi > 10.0 {
                return None;
            }
        }
        let mut lo = 0.0;
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            match self.trial(mid) {
                Some((x, _)) if x < distance_m => lo = mid,
                _ => hi = mid,
            }
        }
        self.trial(hi).map(|(_, t)| t + self.dead_time_s)
    }

    /// Runs the bang-bang command switching at `t1`: where and when the piston stops (`None`
    /// if it does not stop within [`MAX_STEPS`]).
    fn trial(&self, t1_s: f64) -> Option<(f64, f64)> {
        let h = STEP_S;
        let retain = |tau: f64| if tau > 0.0 { libm::exp(-h / tau) } else { 0.0 };
        let (r1, r2) = (retain(self.lags_s[0]), retain(self.lags_s[1]));
        let (m, c) = (self.mass_kg, self.viscous_ns_per_m);
        let (mut f1, mut f2, mut x, mut v) = (0.0, 0.0, 0.0, 0.0);
        let mut moving = false;
        for step in 0..MAX_STEPS {
            let t = f64::from(step) * h;
            let u = if t < t1_s {
                self.accelerate_force_n
            } else {
                -self.brake_force_n
            };
            f1 = u + (f1 - u) * r1;
            f2 = f1 + (f2 - f1) * r2;
            let push = f2 + self.constant_force_n;
            if !moving {
                if push <= self.static_n {
                    continue;
                }
                moving = true;
            }
            let net = push - self.coulomb_n;
            let (x_next, v_next) = if c > 0.0 {
                let beta = c / m;
                let terminal = net / c;
                let decay = libm::exp(-beta * h);
                (
                    x + terminal * h + (v - terminal) * (1.0 - decay) / beta,
                    terminal + (v - terminal) * decay,
                )
            } else {
                (x + v * h + 0.5 * net / m * h * h, v + net / m * h)
            };
            if v_next <= 0.0 {
                // Stopped within this step: interpolate the instant and the place.
                let fraction = if v > v_next { v / (v - v_next) } else { 0.0 };
                return Some((x + 0.5 * v * fraction * h, t + fraction * h));
            }
            x = x_next;
            v = v_next;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::RigParameters;

    fn thesis(lag_s: f64) -> BoundModel {
        let rig = RigParameters::THESIS;
        BoundModel {
            mass_kg: 0.268,
            accelerate_force_n: rig.max_extend_force_n(),
            brake_force_n: rig.max_retract_force_n(),
            viscous_ns_per_m: 22.8,
            coulomb_n: 0.8,
            static_n: 0.9,
            constant_force_n: 0.0,
            lags_s: [lag_s, 0.0],
            dead_time_s: 0.03,
        }
    }

    /// SPEC-NOTES section 4: about 42/64/81 ms with 30 ms dead time, 58/87/106 ms with a
    /// 20 ms lag added.
    #[test]
    fn reproduces_the_spec_notes_figures() {
        for (lag, expected_ms) in [(0.0, [42.6, 64.2, 80.9]), (0.02, [58.0, 87.2, 106.4])] {
            for (distance, expected) in [0.00635, 0.0381, 0.06985].into_iter().zip(expected_ms) {
                let t = thesis(lag).time_optimal_s(distance).unwrap() * 1000.0;
                assert!(
                    (t - expected).abs() < 0.3,
                    "lag {lag}: {distance} m: {t} ms"
                );
            }
        }
    }

    /// Without friction, lag or dead time and with equal forces the bound is the analytic
    /// bang-bang time `2 sqrt(X m / F)`.
    #[test]
    fn frictionless_bang_bang_is_analytic() {
        let model = BoundModel {
            mass_kg: 0.5,
            accelerate_force_n: 10.0,
            brake_force_n: 10.0,
            viscous_ns_per_m: 0.0,
            coulomb_n: 0.0,
            static_n: 0.0,
            constant_force_n: 0.0,
            lags_s: [0.0, 0.0],
            dead_time_s: 0.0,
        };
        let t = model.time_optimal_s(0.04).unwrap();
        let analytic = 2.0 * libm::sqrt(0.04 * 0.5 / 10.0);
        assert!((t - analytic).abs() < 2.0 * STEP_S, "{t} vs {analytic}");
    }

    #[test]
    fn heavier_slower_and_impossible_cases() {
        let light = thesis(0.02).time_optimal_s(0.0381).unwrap();
        let mut heavy = thesis(0.02);
        heavy.mass_kg += 1.0;
        assert!(heavy.time_optimal_s(0.0381).unwrap() > light);
        let mut weak = thesis(0.02);
        weak.accelerate_force_n = 0.5;
        assert_eq!(weak.time_optimal_s(0.0381), None);
        assert_eq!(thesis(0.02).time_optimal_s(0.0), Some(0.0));
        let mut bad = thesis(0.02);
        bad.mass_kg = f64::NAN;
        assert_eq!(bad.time_optimal_s(0.0381), None);
    }
}
