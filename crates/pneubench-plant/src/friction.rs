//! Friction: viscous, Coulomb and static, optionally by direction and near the back cap.
//!
//! Eq. 3.4 of the thesis, `F_fric = mu_v x' + mu_c sign(x')`, with static friction `mu_s`
//! (section 4.6.2.4: 0.9 N against 0.8 N Coulomb) holding the piston while it is at rest.
//! Chapter 5.3 observed that friction differs forward and backward and is higher near the back
//! cap: each coefficient has a forward (extending, x' > 0) and a backward value, and Coulomb and
//! static friction rise by `back_cap_extra_n` at x = 0, falling linearly to nothing at
//! `back_cap_zone_m`:
//!
//! ```text
//! extra(x) = back_cap_extra_n * max(0, 1 - x / back_cap_zone_m)
//! ```
//!
//! and, along the whole stroke, by `position_slope_n_per_m` per metre from the back cap (a
//! linear grade, e.g. a seal that tightens or a bore that narrows toward one end; N/m, either
//! sign, the config keeps the friction at or above 0 over the stroke):
//!
//! ```text
//! mu_c(dir, x) = mu_c(dir) + extra(x) + slope x,   mu_s(dir, x) = mu_s(dir) + extra(x) + slope x
//! ```
//!
//! A non-zero grade makes every sliding segment non-linear: the exact step hands them to the
//! adaptive integrator (see [`crate::exact`]); at rest the breakaway stays in closed form.

/// Friction coefficients. Forces N, viscous coefficients N s/m, lengths m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionParameters {
    /// Viscous coefficient moving forward (x' > 0), N s/m. Thesis: 22.8.
    pub viscous_forward_ns_per_m: f64,
    /// Viscous coefficient moving backward, N s/m.
    pub viscous_backward_ns_per_m: f64,
    /// Coulomb friction moving forward, N. Thesis: 0.8.
    pub coulomb_forward_n: f64,
    /// Coulomb friction moving backward, N.
    pub coulomb_backward_n: f64,
    /// Static (breakaway) friction forward, N. Thesis: 0.9.
    pub static_forward_n: f64,
    /// Static friction backward, N.
    pub static_backward_n: f64,
    /// Extra Coulomb and static friction at the back cap (x = 0), N.
    pub back_cap_extra_n: f64,
    /// Length over which the back-cap extra falls to zero, m.
    pub back_cap_zone_m: f64,
    /// Coulomb and static friction's change per metre from the back cap, N/m.
    pub position_slope_n_per_m: f64,
}

impl FrictionParameters {
    /// The thesis's identified friction, the same both ways, none extra at the back cap.
    pub const THESIS: Self = Self::symmetric(22.8, 0.8, 0.9);

    /// The same friction in both directions.
    pub const fn symmetric(viscous_ns_per_m: f64, coulomb_n: f64, static_n: f64) -> Self {
        Self {
            viscous_forward_ns_per_m: viscous_ns_per_m,
            viscous_backward_ns_per_m: viscous_ns_per_m,
            coulomb_forward_n: coulomb_n,
            coulomb_backward_n: coulomb_n,
            static_forward_n: static_n,
            static_backward_n: static_n,
            back_cap_extra_n: 0.0,
            back_cap_zone_m: 0.02,
            position_slope_n_per_m: 0.0,
        }
    }

    fn back_cap_extra_n(&self, position_m: f64) -> f64 {
        let grade = if self.position_slope_n_per_m == 0.0 {
            0.0
        } else {
            self.position_slope_n_per_m * position_m
        };
        if self.back_cap_extra_n == 0.0 || self.back_cap_zone_m <= 0.0 {
            return grade;
        }
        grade + self.back_cap_extra_n * (1.0 - position_m / self.back_cap_zone_m).clamp(0.0, 1.0)
    }

    /// Whether friction varies along the whole stroke (a non-zero grade).
    pub fn graded(&self) -> bool {
        self.position_slope_n_per_m != 0.0
    }

    /// Viscous coefficient for motion in `direction` (+1 forward, -1 backward), N s/m.
    pub fn viscous_ns_per_m(&self, direction: f64) -> f64 {
        if direction >= 0.0 {
            self.viscous_forward_ns_per_m
        } else {
            self.viscous_backward_ns_per_m
        }
    }

    /// Coulomb friction magnitude for motion in `direction` at `position_m`, N.
    pub fn coulomb_n(&self, direction: f64, position_m: f64) -> f64 {
        let base = if direction >= 0.0 {
            self.coulomb_forward_n
        } else {
            self.coulomb_backward_n
        };
        base + self.back_cap_extra_n(position_m)
    }

    /// Static friction magnitude resisting a push in `direction` at `position_m`, N.
    pub fn static_n(&self, direction: f64, position_m: f64) -> f64 {
        let base = if direction >= 0.0 {
            self.static_forward_n
        } else {
            self.static_backward_n
        };
        base + self.back_cap_extra_n(position_m)
    }
}

impl Default for FrictionParameters {
    fn default() -> Self {
        Self::THESIS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn direction_and_back_cap() {
        let mut f = FrictionParameters::symmetric(20.0, 0.8, 0.9);
        f.coulomb_backward_n = 1.0;
        f.back_cap_extra_n = 0.4;
        f.back_cap_zone_m = 0.01;
        assert_eq!(f.coulomb_n(1.0, 0.05), 0.8);
        assert_eq!(f.coulomb_n(-1.0, 0.05), 1.0);
        assert!((f.coulomb_n(1.0, 0.005) - 1.0).abs() < 1e-12);
        assert!((f.static_n(1.0, 0.0) - 1.3).abs() < 1e-12);
    }
}
