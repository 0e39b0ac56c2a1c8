//! `[plant]`: the rig, simulated or real. Every key is checked, whichever valve model is
//! chosen; `rig` names a built-in rig whose values stand under the keys given.

use super::check::Check;
use super::{ConfigError, ValveKind};
use serde::{Deserialize, Serialize};

/// Encoder counts per metre of a "perfect" encoder (`encoder_counts_per_inch = 0`): fine
/// enough that the count never shows (the plant uses the same value).
pub const PERFECT_ENCODER_COUNTS_PER_M: f64 = 1e9;

/// Longest valve dead time, s: the dead time is a buffer of integrator steps.
pub const MAX_DEAD_TIME_S: f64 = 1.0;

/// Shortest valve time constant or dead time above 0, s (1 ns, far below any valve's: a
/// shorter one, down to 1e-300 s, made the integrators' rates overflow into NaN or an
/// infinite lag; 0 is the valve without it).
pub const MIN_VALVE_TIME_S: f64 = 1.0e-9;

/// Most integrator steps the dead-time buffer may hold (`valve_dead_time_s` times
/// `control_rate_hz` times `integrator_substeps`).
pub const MAX_DEAD_TIME_STEPS: f64 = 1.0e6;

/// `[plant]`: the simulated rig.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// A built-in rig (`thesis_chapter_4`, `thesis_chapter_5`) whose values stand under the
    /// keys given here.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rig: Option<String>,
    /// Moving mass without weights, kg.
    pub moving_mass_kg: f64,
    /// Weights on the carriage, kg.
    pub added_mass_kg: f64,
    /// Viscous friction, N s/m (forward, and backward unless overridden).
    pub viscous_friction_ns_per_m: f64,
    /// Viscous friction moving backward, N s/m (default: as forward).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub viscous_friction_backward_ns_per_m: Option<f64>,
    /// Coulomb friction, N.
    pub coulomb_friction_n: f64,
    /// Coulomb friction moving backward, N (default: as forward).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coulomb_friction_backward_n: Option<f64>,
    /// Static (breakaway) friction, N; at least the Coulomb friction.
    pub static_friction_n: f64,
    /// Static friction pushing backward, N (default: as forward).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub static_friction_backward_n: Option<f64>,
    /// Extra Coulomb and static friction at the back cap, N (thesis 5.3).
    pub back_cap_extra_friction_n: f64,
    /// Length over which the back-cap extra falls to zero, m.
    pub back_cap_zone_m: f64,
    /// Damper in parallel, N s/m (adds to viscous friction).
    pub damper_ns_per_m: f64,
    /// Bore diameter, m.
    pub bore_diameter_m: f64,
    /// Rod diameter, m (an assumption: not in the thesis).
    pub rod_diameter_m: f64,
    /// Stroke, m.
    pub stroke_m: f64,
    /// Maximum chamber pressure, Pa gauge.
    pub max_pressure_pa: f64,
    /// Constant-force spring, N (positive pulls back).
    pub spring_force_n: f64,
    /// Valve model.
    pub valve: ValveKind,
    /// Valve static gain.
    pub valve_gain: f64,
    /// Valve time constant, s.
    pub valve_time_constant_s: f64,
    /// Valve dead time, s (fopdt; for vent_dead_time the delay from vent) or second time
    /// constant (second_order).
    pub valve_dead_time_s: f64,
    /// vent_dead_time: exhausting time constant, s (default: `valve_time_constant_s`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub valve_exhaust_time_constant_s: Option<f64>,
    /// vent_dead_time: below it a chamber counts as vented, and a target at or below it vents,
    /// Pa (default 2000).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub valve_vent_pressure_pa: Option<f64>,
    /// vent_dead_time: the delay always in the loop, s (default 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub valve_line_delay_s: Option<f64>,
    /// What a shut valve's chamber does: `vented` (default) or `trapped` (holds its air).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub idle_chamber: Option<super::plant_models::IdleChamberName>,
    /// Dead volume at each end of the cylinder, m³ (default 1e-6).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chamber_dead_volume_m3: Option<f64>,
    /// Polytropic index of the trapped air, 1 (isothermal) to 1.4 (adiabatic) (default 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub polytropic_index: Option<f64>,
    /// Change of the Coulomb and static friction per metre from the back cap, N/m (default 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub friction_position_slope_n_per_m: Option<f64>,
    /// Length of each tube from valve to chamber, m (default 0: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub line_length_m: Option<f64>,
    /// Inner diameter of the tubes, m (default 0.004).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub line_inner_diameter_m: Option<f64>,
    /// The chambers: `regulated` (default: at the valve's pressure) or `orifice` (flow
    /// through the regulator's orifices).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chamber_model: Option<super::plant_orifice::ChamberModelName>,
    /// orifice: the supply orifice's effective area, m² (default 2e-7).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orifice_fill_area_m2: Option<f64>,
    /// orifice: the exhaust orifice's effective area, m² (default: the fill area).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orifice_exhaust_area_m2: Option<f64>,
    /// orifice: the supply, Pa gauge (default: `max_pressure_pa`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orifice_supply_pressure_pa: Option<f64>,
    /// orifice: the error at which an orifice is fully open, Pa (default 20000).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orifice_proportional_band_pa: Option<f64>,
    /// Encoder resolution, counts per inch (0 = perfect).
    pub encoder_counts_per_inch: f64,
    /// The encoder decoder's capture timer, Hz (0 = none): the resolution of the edge times
    /// the `edge_timing` estimator reads (`pneubench_plant::edges`).
    pub encoder_edge_timer_hz: f64,
    /// End-stop cushion stiffness, N/m.
    pub end_stop_stiffness_n_per_m: f64,
    /// End-stop cushion damping, N s/m.
    pub end_stop_damping_ns_per_m: f64,
    /// Pressure sensor range, Pa.
    pub pressure_sensor_range_pa: f64,
    /// Pressure sensor output at full range, V.
    pub pressure_sensor_full_scale_v: f64,
    /// Pressure sensor noise (standard deviation), Pa.
    pub pressure_sensor_noise_pa: f64,
    /// Load cell range (both ways), N.
    pub load_cell_range_n: f64,
    /// Load cell output at full range, V.
    pub load_cell_full_scale_v: f64,
    /// Load cell noise (standard deviation), N.
    pub load_cell_noise_n: f64,
    /// ADC resolution of the analog inputs, bits (0 = none).
    pub adc_bits: u32,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            rig: None,
            moving_mass_kg: 0.268,
            added_mass_kg: 0.0,
            viscous_friction_ns_per_m: 22.8,
            viscous_friction_backward_ns_per_m: None,
            coulomb_friction_n: 0.8,
            coulomb_friction_backward_n: None,
            static_friction_n: 0.9,
            static_friction_backward_n: None,
            back_cap_extra_friction_n: 0.0,
            back_cap_zone_m: 0.02,
            damper_ns_per_m: 0.0,
            bore_diameter_m: 0.0093,
            rod_diameter_m: 0.003175,
            stroke_m: 0.114,
            max_pressure_pa: 689_476.0,
            spring_force_n: 0.0,
            valve: ValveKind::Fopdt,
            valve_gain: 1.0,
            valve_time_constant_s: 0.02,
            valve_dead_time_s: 0.0,
            valve_exhaust_time_constant_s: None,
            valve_vent_pressure_pa: None,
            valve_line_delay_s: None,
            idle_chamber: None,
            chamber_dead_volume_m3: None,
            polytropic_index: None,
            friction_position_slope_n_per_m: None,
            line_length_m: None,
            line_inner_diameter_m: None,
            chamber_model: None,
            orifice_fill_area_m2: None,
            orifice_exhaust_area_m2: None,
            orifice_supply_pressure_pa: None,
            orifice_proportional_band_pa: None,
            encoder_counts_per_inch: 2000.0,
            encoder_edge_timer_hz: pneubench_core::edge_timing::DEFAULT_EDGE_TIMER_HZ,
            end_stop_stiffness_n_per_m: 1.0e5,
            end_stop_damping_ns_per_m: 50.0,
            pressure_sensor_range_pa: 689_476.0,
            pressure_sensor_full_scale_v: 5.0,
            pressure_sensor_noise_pa: 0.0,
            load_cell_range_n: 44.482_216,
            load_cell_full_scale_v: 10.0,
            load_cell_noise_n: 0.0,
            adc_bits: 10,
        }
    }
}

pub(crate) const PLANT: &str = "plant";
/// Largest mass, kg.
const MASS: f64 = 1.0e3;
/// Largest friction, damping, spring or cushion damping, N or N s/m.
const FORCE: f64 = 1.0e6;
/// Largest pressure, Pa (1000 bar).
const PRESSURE: f64 = 1.0e8;
/// Largest length, m.
const LENGTH: f64 = 10.0;
/// Largest time constant, s.
pub(crate) const TIME: f64 = 10.0;

impl PlantConfig {
    /// Viscous friction moving backward, N s/m.
    pub fn viscous_backward_ns_per_m(&self) -> f64 {
        self.viscous_friction_backward_ns_per_m
            .unwrap_or(self.viscous_friction_ns_per_m)
    }

    /// Coulomb friction moving backward, N.
    pub fn coulomb_backward_n(&self) -> f64 {
        self.coulomb_friction_backward_n
            .unwrap_or(self.coulomb_friction_n)
    }

    /// Static friction pushing backward, N.
    pub fn static_backward_n(&self) -> f64 {
        self.static_friction_backward_n
            .unwrap_or(self.static_friction_n)
    }

    /// Moving plus added mass, kg.
    pub fn total_mass_kg(&self) -> f64 {
        self.moving_mass_kg + self.added_mass_kg
    }

    /// One encoder count, m.
    pub fn count_m(&self) -> f64 {
        if self.encoder_counts_per_inch > 0.0 {
            0.0254 / self.encoder_counts_per_inch
        } else {
            1.0 / PERFECT_ENCODER_COUNTS_PER_M
        }
    }

    /// Checks every key, whichever valve model is chosen.
    pub fn validate(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        check.positive(PLANT, "moving_mass_kg", self.moving_mass_kg, MASS)?;
        check.non_negative(PLANT, "added_mass_kg", self.added_mass_kg, MASS)?;
        for (key, value) in [
            ("viscous_friction_ns_per_m", self.viscous_friction_ns_per_m),
            ("coulomb_friction_n", self.coulomb_friction_n),
            ("damper_ns_per_m", self.damper_ns_per_m),
            ("back_cap_extra_friction_n", self.back_cap_extra_friction_n),
            ("end_stop_damping_ns_per_m", self.end_stop_damping_ns_per_m),
            (
                "viscous_friction_backward_ns_per_m",
                self.viscous_backward_ns_per_m(),
            ),
            ("coulomb_friction_backward_n", self.coulomb_backward_n()),
        ] {
            check.non_negative(PLANT, key, value, FORCE)?;
        }
        check.positive(PLANT, "back_cap_zone_m", self.back_cap_zone_m, LENGTH)?;
        self.validate_static_friction(check)?;
        let bore = check.positive(PLANT, "bore_diameter_m", self.bore_diameter_m, 1.0)?;
        if !(self.rod_diameter_m.is_finite()
            && self.rod_diameter_m >= 0.0
            && self.rod_diameter_m < bore)
        {
            return Err(check.fail(
                PLANT,
                "rod_diameter_m",
                self.rod_diameter_m,
                &format!("a number >= 0 and below bore_diameter_m ({bore})"),
            ));
        }
        check.positive(PLANT, "stroke_m", self.stroke_m, LENGTH)?;
        check.positive(PLANT, "max_pressure_pa", self.max_pressure_pa, PRESSURE)?;
        check.finite(PLANT, "spring_force_n", self.spring_force_n, FORCE)?;
        check.positive(PLANT, "valve_gain", self.valve_gain, 100.0)?;
        check.zero_or_between(
            PLANT,
            "valve_time_constant_s",
            self.valve_time_constant_s,
            MIN_VALVE_TIME_S,
            TIME,
        )?;
        check.zero_or_between(
            PLANT,
            "valve_dead_time_s",
            self.valve_dead_time_s,
            MIN_VALVE_TIME_S,
            MAX_DEAD_TIME_S,
        )?;
        self.validate_models(check)?;
        check.non_negative(
            PLANT,
            "encoder_counts_per_inch",
            self.encoder_counts_per_inch,
            1.0e7,
        )?;
        check.positive(
            PLANT,
            "end_stop_stiffness_n_per_m",
            self.end_stop_stiffness_n_per_m,
            1.0e10,
        )?;
        self.validate_sensors(check)
    }

    fn validate_static_friction(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        let (forward, backward) = (self.static_friction_n, self.static_backward_n());
        if !(forward.is_finite() && forward >= self.coulomb_friction_n && forward <= FORCE) {
            return Err(check.fail(
                PLANT,
                "static_friction_n",
                forward,
                &format!(
                    "a number >= coulomb_friction_n ({}) and at most {FORCE}",
                    self.coulomb_friction_n
                ),
            ));
        }
        let coulomb_backward = self.coulomb_backward_n();
        if !(backward.is_finite() && backward >= coulomb_backward && backward <= FORCE) {
            return Err(check.fail(
                PLANT,
                "static_friction_backward_n",
                backward,
                &format!(
                    "a number >= the backward Coulomb friction ({coulomb_backward}) and at \
                     most {FORCE}"
                ),
            ));
        }
        Ok(())
    }

    fn validate_sensors(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        check.non_negative(
            PLANT,
            "encoder_edge_timer_hz",
            self.encoder_edge_timer_hz,
            1.0e10,
        )?;
        let range = check.positive(
            PLANT,
            "pressure_sensor_range_pa",
            self.pressure_sensor_range_pa,
            PRESSURE,
        )?;
        check.positive(
            PLANT,
            "pressure_sensor_full_scale_v",
            self.pressure_sensor_full_scale_v,
            100.0,
        )?;
        check.non_negative(
            PLANT,
            "pressure_sensor_noise_pa",
            self.pressure_sensor_noise_pa,
            range,
        )?;
        let range = check.positive(PLANT, "load_cell_range_n", self.load_cell_range_n, FORCE)?;
        check.positive(
            PLANT,
            "load_cell_full_scale_v",
            self.load_cell_full_scale_v,
            100.0,
        )?;
        check.non_negative(PLANT, "load_cell_noise_n", self.load_cell_noise_n, range)?;
        if self.adc_bits > 24 {
            return Err(check.fail(
                PLANT,
                "adc_bits",
                self.adc_bits,
                "an integer from 0 (none) to 24",
            ));
        }
        Ok(())
    }
}
