//! `[plant]` keys of the physical chamber model (`chamber_model = "orifice"`: mass flow
//! through the regulator's orifices into chambers of finite volume, after Richer and Hurmuzlu
//! 2000; the model is `pneubench-plant`'s `orifice` module): their defaults, resolved values
//! and checks.
//!
//! - `chamber_model = "regulated" | "orifice"` (default `regulated`: each chamber is at the
//!   pressure its valve delivers, the thesis's section 3.2). With `orifice` the valve model
//!   (`valve = ...`) gives the regulator's pilot pressure, and the chamber fills and exhausts
//!   through orifices toward it;
//! - `orifice_fill_area_m2` (default [`DEFAULT_ORIFICE_AREA_M2`], > 0 and at most 1e-4): the
//!   supply orifice's effective area (discharge coefficient times area), m²;
//! - `orifice_exhaust_area_m2` (default: the fill area, > 0 and at most 1e-4), m²;
//! - `orifice_supply_pressure_pa` (default `max_pressure_pa`, > 0 and at most 1e7): the
//!   supply, Pa gauge (not in the thesis);
//! - `orifice_proportional_band_pa` (default [`DEFAULT_BAND_PA`], > 0 and at most 1e6): the
//!   error at which an orifice is fully open, Pa;
//! - the chambers' dead volume is `chamber_dead_volume_m3` (with the lines' volume added).
//!
//! Each key is checked whichever chamber model is chosen.

use super::ConfigError;
use super::check::Check;
use super::plant::{PLANT, PlantConfig};
use serde::{Deserialize, Serialize};

/// The chamber model (`chamber_model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChamberModelName {
    /// Each chamber at its valve's pressure (the thesis's model).
    Regulated,
    /// Flow through the regulator's orifices (Richer and Hurmuzlu 2000).
    Orifice,
}

/// Default effective area of each orifice, m² (0.2 mm²: fills the mid-stroke bore chamber
/// from vent to 200 kPa in about 20 ms, the thesis's stated response).
pub const DEFAULT_ORIFICE_AREA_M2: f64 = 2.0e-7;

/// Default proportional band of the regulator, Pa (20 kPa, 3 % of its range).
pub const DEFAULT_BAND_PA: f64 = 2.0e4;

impl PlantConfig {
    /// Whether the chambers are the orifice model.
    pub fn orifice_chambers(&self) -> bool {
        self.chamber_model == Some(ChamberModelName::Orifice)
    }

    /// The supply orifice's effective area, m².
    pub fn orifice_fill_area(&self) -> f64 {
        self.orifice_fill_area_m2.unwrap_or(DEFAULT_ORIFICE_AREA_M2)
    }

    /// The exhaust orifice's effective area, m² (default: the fill area).
    pub fn orifice_exhaust_area(&self) -> f64 {
        self.orifice_exhaust_area_m2
            .unwrap_or_else(|| self.orifice_fill_area())
    }

    /// The supply, Pa gauge (default: `max_pressure_pa`).
    pub fn orifice_supply_pa(&self) -> f64 {
        self.orifice_supply_pressure_pa
            .unwrap_or(self.max_pressure_pa)
    }

    /// The regulator's proportional band, Pa.
    pub fn orifice_band_pa(&self) -> f64 {
        self.orifice_proportional_band_pa.unwrap_or(DEFAULT_BAND_PA)
    }

    /// Checks the orifice model's keys.
    pub(crate) fn validate_orifice(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        check.positive(
            PLANT,
            "orifice_fill_area_m2",
            self.orifice_fill_area(),
            1e-4,
        )?;
        check.positive(
            PLANT,
            "orifice_exhaust_area_m2",
            self.orifice_exhaust_area(),
            1e-4,
        )?;
        check.positive(
            PLANT,
            "orifice_supply_pressure_pa",
            self.orifice_supply_pa(),
            1e7,
        )?;
        check.positive(
            PLANT,
            "orifice_proportional_band_pa",
            self.orifice_band_pa(),
            1e6,
        )?;
        Ok(())
    }
}
