//! `[plant]` keys of the candidate plant models beyond the thesis's valve (eq. 3.9): their
//! defaults, resolved values and checks. The models themselves are `pneubench-plant`'s.
//!
//! - `valve = "vent_dead_time"` (a dead time only on reopening from vent):
//!   `valve_exhaust_time_constant_s` (default: `valve_time_constant_s`),
//!   `valve_vent_pressure_pa` (default [`DEFAULT_VENT_PRESSURE_PA`], below the maximum
//!   pressure), `valve_line_delay_s` (default 0, at most [`super::plant::MAX_DEAD_TIME_S`]).
//! - `idle_chamber = "vented" | "trapped"` (default `vented`): with `trapped` a shut valve's
//!   chamber holds its air, `(P + P_atm) V^n` constant, with `chamber_dead_volume_m3` (default
//!   [`DEFAULT_DEAD_VOLUME_M3`], > 0 and at most 0.01) and `polytropic_index` (default 1, from 1
//!   to 1.4); not with the second-order valve (whose two stages have no shut position).
//!
//! - Long lines, `line_length_m` (default 0, at most 100) and `line_inner_diameter_m` (default
//!   [`DEFAULT_LINE_DIAMETER_M`], > 0 and at most 0.05): a tube of length `L` and inner
//!   diameter `d` between each valve and its chamber adds, with `c` = [`SPEED_OF_SOUND_MPS`],
//!   `mu` = [`AIR_VISCOSITY_PA_S`] and the mean absolute working pressure
//!   `P_m = P_atm + max_pressure_pa / 2`:
//!   - a transport delay `t_L = L / c` (about 2.9 ms per metre), always in the loop: added to
//!     the fopdt dead time or to the vent valve's `valve_line_delay_s`;
//!   - an attenuation, the lumped line's RC time constant: laminar (Hagen-Poiseuille)
//!     resistance `R = 128 mu L / (pi d^4)` (Pa s/m³) and isothermal capacitance
//!     `C = V_L / P_m` (m³/Pa), `tau_L = R C = 32 mu L^2 / (d^2 P_m)`; added to the valve's
//!     time constants (fill and exhaust), i.e. the lag of the valve and the line's lag in
//!     cascade taken as one lag with the sum of the two (same steady state and the same mean
//!     delay, the Elmore approximation), so the plant stays exactly integrable;
//!   - the line's volume `V_L = pi d^2 L / 4` added to the chamber's dead volume (what a
//!     trapped chamber compresses).
//!
//!   Only with `valve = "fopdt"` or `"vent_dead_time"` (the others have no delay line). Sources:
//!   the lumped-parameter (single RC section) model of a pneumatic transmission line with
//!   laminar flow; the delay at the speed of sound. Assumptions: laminar flow, isothermal
//!   line, one lumped section (valid while `t_L` is small against the valve's lag).
//!
//! - Friction along the stroke (thesis section 5.3): `friction_position_slope_n_per_m`
//!   (default 0, N/m, either sign): the Coulomb and static friction (each direction's, see the
//!   `*_backward_*` keys) change linearly with the distance from the back cap; refused where it
//!   would take the Coulomb friction below 0 at the far end.
//!
//! Each key is checked whichever model is chosen.

use super::ConfigError;
use super::check::Check;
use super::plant::{MAX_DEAD_TIME_S, PLANT, PlantConfig, TIME};
use serde::{Deserialize, Serialize};

/// What a shut valve's chamber does (`idle_chamber`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IdleChamberName {
    /// It vents (the thesis's model).
    Vented,
    /// It holds its air.
    Trapped,
}

/// Default dead volume at each end, m³ (1 cm³: ports and fittings; not in the thesis).
pub const DEFAULT_DEAD_VOLUME_M3: f64 = 1.0e-6;

/// Speed of sound in air at 20 °C, m/s (the lines' transport delay).
pub const SPEED_OF_SOUND_MPS: f64 = 343.0;

/// Dynamic viscosity of air at 20 °C, Pa s (the lines' resistance).
pub const AIR_VISCOSITY_PA_S: f64 = 1.81e-5;

/// Atmospheric pressure, Pa.
pub const ATMOSPHERE_PA: f64 = 101_325.0;

/// Default inner diameter of the lines, m (4 mm).
pub const DEFAULT_LINE_DIAMETER_M: f64 = 0.004;

/// What a line adds: its transport delay, s, its lag, s, its volume, m³.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineEffect {
    /// `L / c`, s.
    pub delay_s: f64,
    /// `32 mu L^2 / (d^2 P_m)`, s.
    pub lag_s: f64,
    /// `pi d^2 L / 4`, m³.
    pub volume_m3: f64,
}

/// Default vent threshold of the vent-dead-time valve, Pa gauge (2 kPa: well above the
/// sensors' noise, well below any working pressure).
pub const DEFAULT_VENT_PRESSURE_PA: f64 = 2000.0;

impl PlantConfig {
    /// The exhausting time constant, s (`valve_exhaust_time_constant_s`, default: filling).
    pub fn exhaust_time_constant_s(&self) -> f64 {
        self.valve_exhaust_time_constant_s
            .unwrap_or(self.valve_time_constant_s)
    }

    /// The vent threshold, Pa (`valve_vent_pressure_pa`, default 2000).
    pub fn vent_pressure_pa(&self) -> f64 {
        self.valve_vent_pressure_pa
            .unwrap_or(DEFAULT_VENT_PRESSURE_PA)
    }

    /// The valve's line delay, s (`valve_line_delay_s`, default 0).
    pub fn line_delay_s(&self) -> f64 {
        self.valve_line_delay_s.unwrap_or(0.0)
    }

    /// The delay always in the loop, s: the fopdt dead time, the vent valve's line delay, 0
    /// for the others.
    pub fn loop_delay_s(&self) -> f64 {
        match self.valve {
            super::ValveKind::Fopdt => self.valve_dead_time_s,
            super::ValveKind::VentDeadTime => self.line_delay_s(),
            super::ValveKind::Ideal | super::ValveKind::SecondOrder => 0.0,
        }
    }

    /// The valve's first-order lag as the law's default model and the supervisor's valve
    /// model take it, s: 0 for the ideal valve, `valve_time_constant_s` for the others, and
    /// for the second-order valve its second time constant (`valve_dead_time_s`) where the
    /// first is 0 (it is then the first-order lag of the second, as continuous mode and the
    /// plant integrate it).
    pub fn first_order_lag_s(&self) -> f64 {
        self.valve
            .first_order_lag_s(self.valve_time_constant_s, self.valve_dead_time_s)
    }

    /// Whether a shut valve's chamber holds its air.
    pub fn trapped(&self) -> bool {
        self.idle_chamber == Some(IdleChamberName::Trapped)
    }

    /// The dead volume at each end, m³.
    pub fn dead_volume_m3(&self) -> f64 {
        self.chamber_dead_volume_m3
            .unwrap_or(DEFAULT_DEAD_VOLUME_M3)
    }

    /// The polytropic index of the trapped air.
    pub fn polytropic(&self) -> f64 {
        self.polytropic_index.unwrap_or(1.0)
    }

    /// The friction's grade along the stroke, N/m.
    pub fn friction_grade_n_per_m(&self) -> f64 {
        self.friction_position_slope_n_per_m.unwrap_or(0.0)
    }

    /// What the lines add ([`LineEffect`]; zeros without lines).
    pub fn line_effect(&self) -> LineEffect {
        let l = self.line_length_m.unwrap_or(0.0);
        let d = self
            .line_inner_diameter_m
            .unwrap_or(DEFAULT_LINE_DIAMETER_M);
        if l <= 0.0 {
            return LineEffect {
                delay_s: 0.0,
                lag_s: 0.0,
                volume_m3: 0.0,
            };
        }
        let mean_pa = ATMOSPHERE_PA + 0.5 * self.max_pressure_pa;
        LineEffect {
            delay_s: l / SPEED_OF_SOUND_MPS,
            lag_s: 32.0 * AIR_VISCOSITY_PA_S * l * l / (d * d * mean_pa),
            volume_m3: core::f64::consts::FRAC_PI_4 * d * d * l,
        }
    }

    /// This config with the lines folded into the valve and chamber keys (delay into the
    /// dead time or line delay, lag into the time constants, volume into the dead volume) and
    /// `line_length_m` removed: what the plant, the supervisor and the predictor are built
    /// from. Unchanged without lines.
    pub fn with_lines_folded(&self) -> PlantConfig {
        let line = self.line_effect();
        if self.line_length_m.unwrap_or(0.0) <= 0.0 {
            return self.clone();
        }
        let mut p = self.clone();
        p.valve_exhaust_time_constant_s = Some(self.exhaust_time_constant_s() + line.lag_s);
        p.valve_time_constant_s = self.valve_time_constant_s + line.lag_s;
        match self.valve {
            super::ValveKind::VentDeadTime => {
                p.valve_line_delay_s = Some(self.line_delay_s() + line.delay_s);
            }
            _ => p.valve_dead_time_s = self.valve_dead_time_s + line.delay_s,
        }
        p.chamber_dead_volume_m3 = Some(self.dead_volume_m3() + line.volume_m3);
        p.line_length_m = None;
        p
    }

    /// Checks the candidate models' keys.
    pub(crate) fn validate_models(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        check.zero_or_between(
            PLANT,
            "valve_exhaust_time_constant_s",
            self.exhaust_time_constant_s(),
            super::plant::MIN_VALVE_TIME_S,
            TIME,
        )?;
        let vent = self.vent_pressure_pa();
        if !(vent.is_finite() && vent >= 0.0 && vent < self.max_pressure_pa) {
            return Err(check.fail(
                PLANT,
                "valve_vent_pressure_pa",
                vent,
                &format!(
                    "a number >= 0 and below max_pressure_pa ({})",
                    self.max_pressure_pa
                ),
            ));
        }
        check.non_negative(
            PLANT,
            "valve_line_delay_s",
            self.line_delay_s(),
            MAX_DEAD_TIME_S,
        )?;
        check.positive(PLANT, "chamber_dead_volume_m3", self.dead_volume_m3(), 0.01)?;
        let n = self.polytropic();
        if !(n.is_finite() && (1.0..=1.4).contains(&n)) {
            return Err(check.fail(
                PLANT,
                "polytropic_index",
                n,
                "a number from 1 (isothermal) to 1.4 (adiabatic)",
            ));
        }
        let grade = self.friction_grade_n_per_m();
        let weakest = self.coulomb_friction_n.min(self.coulomb_backward_n());
        if !(grade.is_finite() && grade.abs() <= 1.0e6 && weakest + grade * self.stroke_m >= 0.0) {
            return Err(check.fail(
                PLANT,
                "friction_position_slope_n_per_m",
                grade,
                &format!(
                    "a number from -{} (the Coulomb friction {weakest} N spread over the \
                     stroke {} m: never below 0) to 1000000",
                    weakest / self.stroke_m,
                    self.stroke_m
                ),
            ));
        }
        let length = self.line_length_m.unwrap_or(0.0);
        check.non_negative(PLANT, "line_length_m", length, 100.0)?;
        check.positive(
            PLANT,
            "line_inner_diameter_m",
            self.line_inner_diameter_m
                .unwrap_or(DEFAULT_LINE_DIAMETER_M),
            0.05,
        )?;
        if length > 0.0
            && !matches!(
                self.valve,
                super::ValveKind::Fopdt | super::ValveKind::VentDeadTime
            )
        {
            return Err(check.fail(
                PLANT,
                "line_length_m",
                length,
                &format!(
                    "0 with valve = \"{}\" (lines need \"fopdt\" or \"vent_dead_time\")",
                    self.valve.name()
                ),
            ));
        }
        self.validate_orifice(check)?;
        if self.trapped() && self.valve == super::ValveKind::SecondOrder {
            return Err(check.fail(
                PLANT,
                "idle_chamber",
                "\"trapped\"",
                "\"vented\" with valve = \"second_order\" (trapped needs \"ideal\", \"fopdt\" \
                 or \"vent_dead_time\")",
            ));
        }
        Ok(())
    }
}
