//! The chamber pressure the supervisor expects from its commands (for the supply-loss and
//! stuck-valve checks), one tick at a time: the configured valve model fed with the commands
//! out of the supervisor's line of past commands (`valve_dead_time_ticks`, the delay always in
//! the loop).
//!
//! - First order (ideal, fopdt, second order as its first lag):
//!   `P += alpha_f (u - P)`, `alpha_f = 1 - exp(-T / tau_f)`.
//! - The valve whose dead time applies only on reopening from vent (`valve_vent_model`; the
//!   plant's `vent_dead_time`, model in `pneubench-plant`'s `valve` module): a vented chamber
//!   stays vented (`P += alpha_e (0 - P)`) until the command has stayed above
//!   `valve_vent_pressure_pa` for `valve_vent_dead_time_ticks`; a regulating one moves toward
//!   the command with `alpha_f` while filling and `alpha_e` while exhausting, and toward 0 with
//!   `alpha_e` under a vent command, vented again once below the threshold. Without it a
//!   step from vent would be expected a dead time too early and trip the supply-loss check.
//! - `idle_trapped` (the plant's trapped idle chamber): a shut valve (command at or below
//!   `valve_vent_pressure_pa`, or the vent model's valve not yet reopened) holds its chamber's
//!   air, whose pressure follows the piston; the model marks it `shut` and holds its value, and
//!   the supervisor, which skips the residual checks of a shut chamber, sets it to the reading.

use crate::supervisor::SupervisorConfig;

/// One chamber's expectation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpectedPressure {
    /// The pressure expected at the next reading, Pa.
    pub pa: f64,
    /// The valve model's chamber is vented (vent model only).
    pub vented: bool,
    /// Ticks of sustained demand while vented (vent model only).
    pub demand_ticks: u32,
    /// The valve is shut on a trapped chamber (`idle_trapped` only).
    pub shut: bool,
}

impl Default for ExpectedPressure {
    fn default() -> Self {
        Self {
            pa: 0.0,
            vented: true,
            demand_ticks: 0,
            shut: false,
        }
    }
}

/// The per-tick gains `1 - exp(-T / tau)` of the fill and exhaust lags.
pub fn alphas(c: &SupervisorConfig) -> (f64, f64) {
    let alpha = |tau: f64| {
        if tau > 0.0 {
            1.0 - libm::exp(-c.period_s / tau)
        } else {
            1.0
        }
    };
    let exhaust = if c.valve_vent_model {
        c.valve_exhaust_time_constant_s
    } else {
        c.valve_time_constant_s
    };
    (alpha(c.valve_time_constant_s), alpha(exhaust))
}

impl ExpectedPressure {
    /// Advances one tick with the command `delayed` (out of the line), the gains of
    /// [`alphas`].
    pub fn step(&mut self, c: &SupervisorConfig, (fill, exhaust): (f64, f64), delayed: f64) {
        let demand = delayed > c.valve_vent_pressure_pa;
        if !c.valve_vent_model {
            self.shut = c.idle_trapped && !demand;
            if !self.shut {
                self.pa += fill * (delayed - self.pa);
            }
            return;
        }
        if self.vented {
            if !demand {
                self.demand_ticks = 0;
            } else if self.demand_ticks >= c.valve_vent_dead_time_ticks {
                self.vented = false;
            }
        }
        self.shut = c.idle_trapped && (self.vented || !demand);
        let (goal, alpha) = if self.shut {
            (self.pa, 0.0)
        } else if self.vented || !demand {
            (0.0, exhaust)
        } else if delayed > self.pa {
            (delayed, fill)
        } else {
            (delayed, exhaust)
        };
        self.pa += alpha * (goal - self.pa);
        if self.vented && demand {
            self.demand_ticks = self.demand_ticks.saturating_add(1);
        }
        if !self.vented && !demand && self.pa < c.valve_vent_pressure_pa {
            self.vented = true;
            self.demand_ticks = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The vent model expects nothing for the dead time of a step from vent, then the fill lag;
    /// a pressurised chamber moves at once, exhausting with its own lag.
    #[test]
    fn vent_model_waits_only_from_vent() {
        let mut c = SupervisorConfig::permissive(6e5, 0.114, 1e-3);
        c.valve_vent_model = true;
        c.valve_vent_dead_time_ticks = 30;
        c.valve_exhaust_time_constant_s = 0.04;
        let gains = alphas(&c);
        let mut e = ExpectedPressure::default();
        for _ in 0..30 {
            e.step(&c, gains, 3e5);
            assert_eq!(e.pa, 0.0);
        }
        e.step(&c, gains, 3e5);
        assert!((e.pa - 3e5 * gains.0).abs() < 1e-6);
        for _ in 0..500 {
            e.step(&c, gains, 3e5);
        }
        let before = e.pa;
        e.step(&c, gains, 1e5);
        assert!((e.pa - (before + gains.1 * (1e5 - before))).abs() < 1e-6);
        assert!(!e.vented);
        for _ in 0..1000 {
            e.step(&c, gains, 0.0);
        }
        assert!(e.vented && e.pa < 2000.0);
    }
}
