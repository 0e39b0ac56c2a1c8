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

    /// Checks the candidate models' keys.
    pub(crate) fn validate_models(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        check.non_negative(
            PLANT,
            "valve_exhaust_time_constant_s",
            self.exhaust_time_constant_s(),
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
