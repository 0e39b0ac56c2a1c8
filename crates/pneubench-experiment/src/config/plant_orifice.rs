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
//! - `orifice_proportional_band_pa` (default [`DEFAULT_BAND_PA`], at least
//!   [`MIN_BAND_PA`] and at most 1e6): the error at which an orifice is fully open, Pa;
//! - the chambers' dead volume is `chamber_dead_volume_m3` (with the lines' volume added).
//!
//! Each key is checked whichever chamber model is chosen. Two bounds refuse combinations that
//! have no physical meaning:
//!
//! - the band at least [`MIN_BAND_PA`] (10 Pa, 1.5e-5 of the 100 psi range): below it the
//!   regulator is an on-off valve switching on errors no pressure sensor resolves (the
//!   thesis's transducers resolve some 100 Pa), and its chamber relaxes to the pilot at
//!   `alpha R T A q* / (V b)`, up to 1e13 1/s at the widest orifice, so every tick is a train
//!   of switchings the integrator must follow;
//! - with `chamber_model = "orifice"`, the dead volume (with the lines') at least the volume
//!   the piston sweeps into an end stop's cushion under full pressure,
//!   `A_max * A_1 * p_max / end_stop_stiffness_n_per_m` (`A_max` the larger piston area,
//!   `p_max` the larger of the supply and `max_pressure_pa`): with less, the cushioned piston
//!   would squeeze the chamber's air to a negative volume (the model floors it at 1e-3 of the
//!   dead volume, a numerical guard, not physics). The chapter 5 rig: 3.18e-8 m³ (32 mm³).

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

/// Narrowest proportional band accepted, Pa (see the module docs).
pub const MIN_BAND_PA: f64 = 10.0;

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
        let band = self.orifice_band_pa();
        if !(band.is_finite() && (MIN_BAND_PA..=1e6).contains(&band)) {
            return Err(check.fail(
                PLANT,
                "orifice_proportional_band_pa",
                band,
                &format!(
                    "a number from {MIN_BAND_PA} to 1000000 (a narrower band is an on-off \
                     valve switching on errors below any sensor's resolution)"
                ),
            ));
        }
        if self.orifice_chambers() {
            self.validate_cushion_volume(check)?;
        }
        Ok(())
    }

    /// The volume the piston sweeps into an end stop's cushion under full pressure, m³
    /// (`None` where a key it needs is out of range: that key's own check reports it).
    pub fn cushion_swept_volume_m3(&self) -> Option<f64> {
        let (bore, rod, k) = (
            self.bore_diameter_m,
            self.rod_diameter_m,
            self.end_stop_stiffness_n_per_m,
        );
        if !(bore > 0.0 && rod >= 0.0 && rod < bore && k > 0.0 && k.is_finite()) {
            return None;
        }
        let a1 = core::f64::consts::PI / 4.0 * bore * bore;
        let a2 = core::f64::consts::PI / 4.0 * (bore * bore - rod * rod);
        let p_max = self.orifice_supply_pa().max(self.max_pressure_pa);
        Some(a1.max(a2) * a1 * p_max / k)
    }

    /// With orifice chambers, how long the slower chamber may take to follow its valve, s:
    /// twice the longer of filling the largest chamber (`V = V_0 + A_1 L`) from vent to the
    /// supply at the choked rate `alpha_in R T A_fill C1 P_s / (sqrt(T) V)` and exhausting it
    /// from the supply to the end of choking (`P_atm / 0.528`) with the time constant
    /// `V sqrt(T) / (alpha_out R T A_exh C1)` (Richer and Hurmuzlu's `alpha_in = 1.4`,
    /// `alpha_out = 1`; the plant's `orifice` module has the equations); 0 with regulated
    /// chambers. The supervisor's pressure residual window is at least this long
    /// ([`super::SupervisorSection::supervisor`]): a chamber that fills slower than its valve's
    /// lag is the orifice's, not a lost supply or a stuck valve.
    pub fn orifice_response_s(&self) -> f64 {
        if !self.orifice_chambers() {
            return 0.0;
        }
        const ATMOSPHERE_PA: f64 = 101_325.0;
        const RT: f64 = 287.05 * 293.15;
        const CRITICAL_RATIO: f64 = 0.528_282;
        // C1 / sqrt(T) of the standard orifice equation for air, s/m.
        let c1 = (1.4 / 287.05 * (2.0f64 / 2.4).powf(2.4 / 0.4)).sqrt() / 293.15f64.sqrt();
        let bore_area = core::f64::consts::PI / 4.0 * self.bore_diameter_m.powi(2);
        let volume = self.with_lines_folded().dead_volume_m3() + bore_area * self.stroke_m;
        let supply_abs = ATMOSPHERE_PA + self.orifice_supply_pa();
        let fill_rate = 1.4 * RT * self.orifice_fill_area() * c1 * supply_abs / volume;
        let fill_s = self.orifice_supply_pa() / fill_rate;
        let exhaust_tau = volume / (RT * self.orifice_exhaust_area() * c1);
        let exhaust_s = exhaust_tau * (CRITICAL_RATIO * supply_abs / ATMOSPHERE_PA).ln().max(0.0);
        2.0 * fill_s.max(exhaust_s)
    }

    /// The dead volume against the cushion's swept volume (orifice chambers).
    fn validate_cushion_volume(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        let Some(swept) = self.cushion_swept_volume_m3() else {
            return Ok(());
        };
        let dead = self.with_lines_folded().dead_volume_m3();
        if dead < swept {
            return Err(check.fail(
                PLANT,
                "chamber_dead_volume_m3",
                dead,
                &format!(
                    "with chamber_model = \"orifice\", at least {swept:.3e} m³: the volume the \
                     piston sweeps into an end stop's cushion under full pressure (bore_diameter_m \
                     {}, max_pressure_pa or orifice_supply_pressure_pa {} Pa, \
                     end_stop_stiffness_n_per_m {}); less would squeeze the chamber's air to a \
                     negative volume",
                    self.bore_diameter_m,
                    self.orifice_supply_pa().max(self.max_pressure_pa),
                    self.end_stop_stiffness_n_per_m
                ),
            ));
        }
        Ok(())
    }
}
