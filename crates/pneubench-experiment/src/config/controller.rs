//! `[controller]`: the law, its gains and its model. Every gain key is checked whichever
//! scheme is chosen (an `exponent` of `nan` is refused under scheme 1 too), and so is the
//! filter cut-off whichever estimator is chosen.

use super::check::Check;
use super::plant::PlantConfig;
use super::{ConfigError, GainPreset, Scheme};
use pneubench_core::VelocityEstimator;
use pneubench_core::bias::BiasPressure;
use pneubench_core::control::{LawModel, SlidingModeGains, SlidingModeLaw};
use pneubench_core::linear::LinearGains;
use pneubench_core::predictor::Predictor;
use pneubench_core::rig::ValveKind;
use serde::{Deserialize, Serialize};

/// Velocity estimator names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorName {
    /// One-period backward difference.
    Difference,
    /// Backward difference through a first-order low-pass.
    Filtered,
    /// Levant's second-order robust exact differentiator
    /// ([`pneubench_core::estimator::Differentiator`]; `velocity_lipschitz_m_per_s3`).
    Levant,
    /// The board's model-based observer with a disturbance state
    /// ([`pneubench_core::predictor`]; `observer_bandwidth_rad_s`).
    Observer,
    /// The M/T method on the encoder's edge times from its capture timer
    /// ([`pneubench_core::edge_timing`]; `velocity_edge_timeout_s`, and the plant's
    /// `encoder_edge_timer_hz`).
    EdgeTiming,
}

/// `[controller]`: the law, its gains and its model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Which scheme.
    pub scheme: Scheme,
    /// Gain preset; the single gains below override it.
    pub gains: GainPreset,
    /// Sliding-line slope, 1/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// Switching gain.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k: Option<f64>,
    /// Boundary-layer width, m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub boundary: Option<f64>,
    /// Scheme 2 exponent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exponent: Option<f64>,
    /// Scheme 3 constant-rate term, m/s².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub zeta: Option<f64>,
    /// Mass the law believes, kg (default: the plant's moving plus added mass).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_mass_kg: Option<f64>,
    /// Viscous friction the law believes, N s/m (default: the plant's, damper included).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_viscous_friction_ns_per_m: Option<f64>,
    /// Coulomb friction the law believes, N (default: the plant's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_coulomb_friction_n: Option<f64>,
    /// Valve lag the predictor scheme assumes, s (default: the plant's `valve_time_constant_s`,
    /// 0 for an ideal valve).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_valve_time_constant_s: Option<f64>,
    /// Valve dead time the predictor scheme assumes, s (default: the plant's
    /// `valve_dead_time_s` for an fopdt valve, `valve_line_delay_s` for vent_dead_time, 0
    /// otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_valve_dead_time_s: Option<f64>,
    /// Linear baselines (`pid`, `pva`): position gain, N/m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kp: Option<f64>,
    /// PID: integral gain, N/(m s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ki: Option<f64>,
    /// PID and PVA: velocity gain, N s/m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kd: Option<f64>,
    /// PVA: acceleration gain, N s^2/m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ka: Option<f64>,
    /// PID: the largest integral force, N.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub integral_limit_n: Option<f64>,
    /// PID: the integral acts only within this error, mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub integral_zone_mm: Option<f64>,
    /// PVA: cut-off of the acceleration estimate's low-pass, Hz.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub acceleration_cutoff_hz: Option<f64>,
    /// Static friction the discrete-time scheme assumes at rest, N (default: the plant's
    /// `static_friction_n`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_static_friction_n: Option<f64>,
    /// Bias pressure of both chambers, Pa gauge: with it set, the law's force is commanded
    /// with both chambers pressurised ([`pneubench_core::bias`]) instead of one driven and
    /// one vented (the default, absent).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bias_pressure_pa: Option<f64>,
    /// Least pressure of either chamber under a bias, Pa gauge (default
    /// [`pneubench_core::bias::DEFAULT_MIN_PRESSURE_PA`]; above the plant's vent threshold).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bias_min_pressure_pa: Option<f64>,
    /// Bandwidth of the predictor scheme's observer, rad/s.
    pub observer_bandwidth_rad_s: f64,
    /// Half-width of the predicting schemes' (psmc, dsmc) reference preview, s: they track the
    /// mean of the reference over this window about the time one dead time ahead
    /// ([`pneubench_core::predictor::Predictor::preview_s`]); 0 turns it off.
    pub reference_preview_s: f64,
    /// The predicting schemes' (psmc, dsmc) move profile: a step is tracked as a path that
    /// accelerates and brakes at this, m/s^2 ([`pneubench_core::move_profile`]); 0 turns the
    /// profile off (a step is a jump).
    pub move_acceleration_mps2: f64,
    /// The move profile's cruising speed, m/s (0 turns the profile off).
    pub move_speed_mps: f64,
    /// The move profile's approach margin, m: the path ends this far short of the target,
    /// which the reference then holds (default one count of the thesis's encoder, 1.27e-5).
    pub move_approach_m: f64,
    /// The discrete-time scheme (dsmc) estimates the moving mass on line from the pressures
    /// and the encoder and uses it for the model's ([`pneubench_core::mass_estimate`]).
    pub mass_estimate: bool,
    /// With `mass_estimate`, the discrete-time scheme estimates the Coulomb friction beside
    /// the mass and uses it for the model's ([`pneubench_core::mass_estimate`], "Friction").
    pub friction_estimate: bool,
    /// With `friction_estimate`, the Coulomb friction's correction is linear in the position
    /// (default true; [`pneubench_core::mass_estimate`], "Friction along the stroke").
    pub friction_estimate_slope: bool,
    /// With `friction_estimate`, the friction regression's memory over travel, m (default
    /// 0.02; 0: none; at most 10; [`pneubench_core::mass_estimate`], "Memory over travel").
    pub friction_estimate_travel_m: f64,
    /// The predicting schemes (psmc, dsmc) estimate the valve's dead time on line from the
    /// commands and the pressure sensors, between `dead_time_estimate_min_s` and
    /// `dead_time_estimate_max_s` ([`pneubench_core::dead_time_estimate`]), and predict over it
    /// instead of over `model_valve_dead_time_s` (where it starts).
    pub dead_time_estimate: bool,
    /// The shortest dead time the estimate considers, s.
    pub dead_time_estimate_min_s: f64,
    /// The longest dead time the estimate considers, s.
    pub dead_time_estimate_max_s: f64,
    /// The dead-time estimate's memory, s: its costs forget over this.
    pub dead_time_estimate_memory_s: f64,
    /// The move profile's landing speed, m/s: the path brakes to it and lands over the last
    /// `move_landing_m` at a constant, gentler deceleration ([`pneubench_core::move_profile`]);
    /// 0 (the default): no landing. At most `move_speed_mps`.
    pub move_landing_speed_mps: f64,
    /// The move profile's landing distance, m (0, the default: no landing; both or neither).
    pub move_landing_m: f64,
    /// The move profile's in-position hold: the stillness after which the board holds the
    /// measured force near a resting reference, s (0, the default: no hold; at most 10;
    /// [`pneubench_core::move_profile`], "The hold").
    pub move_hold_s: f64,
    /// The hold's band, m (default two counts of the thesis's encoder, 2.54e-5; at most 1e-3).
    pub move_hold_band_m: f64,
    /// The cascaded pressure loop's proportional gain (dimensionless; 0, the default, with
    /// `pressure_loop_integral_per_s` 0: no inner loop; [`pneubench_core::pressure_loop`]).
    pub pressure_loop_gain: f64,
    /// The cascaded pressure loop's integral rate, 1/s (default 0).
    pub pressure_loop_integral_per_s: f64,
    /// The discrete-time scheme (dsmc) takes its force state from the pressure sensors
    /// (the pressure force) instead of from its valve model.
    pub measured_force: bool,
    /// Velocity estimator (sampled mode).
    pub velocity_estimator: EstimatorName,
    /// Cut-off of the filtered estimator, Hz.
    pub velocity_filter_cutoff_hz: f64,
    /// Lipschitz constant of the acceleration Levant's differentiator assumes, m/s^3.
    pub velocity_lipschitz_m_per_s3: f64,
    /// Edge timing: no count edge for this long reads as rest, s (speeds below one count per
    /// timeout read zero).
    pub velocity_edge_timeout_s: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            scheme: Scheme::Smc2,
            gains: GainPreset::Table4_1,
            lambda: None,
            k: None,
            boundary: None,
            exponent: None,
            zeta: None,
            model_mass_kg: None,
            model_viscous_friction_ns_per_m: None,
            model_coulomb_friction_n: None,
            model_valve_time_constant_s: None,
            model_valve_dead_time_s: None,
            kp: None,
            ki: None,
            kd: None,
            ka: None,
            integral_limit_n: None,
            integral_zone_mm: None,
            acceleration_cutoff_hz: None,
            model_static_friction_n: None,
            bias_pressure_pa: None,
            bias_min_pressure_pa: None,
            observer_bandwidth_rad_s: pneubench_core::predictor::OBSERVER_BANDWIDTH_RAD_S,
            reference_preview_s: pneubench_core::predictor::PREVIEW_S,
            move_acceleration_mps2: 0.0,
            move_speed_mps: 0.0,
            move_approach_m: pneubench_core::move_profile::APPROACH_M,
            mass_estimate: false,
            friction_estimate: false,
            friction_estimate_slope: true,
            friction_estimate_travel_m: pneubench_core::mass_estimate::DEFAULT_TRAVEL_M,
            dead_time_estimate: false,
            dead_time_estimate_min_s: 0.0,
            dead_time_estimate_max_s: pneubench_core::dead_time_estimate::DEFAULT_MAX_S,
            dead_time_estimate_memory_s: pneubench_core::dead_time_estimate::DEFAULT_MEMORY_S,
            move_landing_speed_mps: 0.0,
            move_landing_m: 0.0,
            move_hold_s: 0.0,
            move_hold_band_m: 2.54e-5,
            pressure_loop_gain: 0.0,
            pressure_loop_integral_per_s: 0.0,
            measured_force: false,
            velocity_estimator: EstimatorName::Difference,
            velocity_filter_cutoff_hz: 100.0,
            velocity_lipschitz_m_per_s3: pneubench_core::estimator::DEFAULT_LIPSCHITZ_M_PER_S3,
            velocity_edge_timeout_s: pneubench_core::edge_timing::DEFAULT_EDGE_TIMEOUT_S,
        }
    }
}

const CONTROLLER: &str = "controller";
/// Largest gain of any kind (lambda 1/s, k, boundary m/s, zeta m/s²).
const GAIN: f64 = 1.0e6;

impl ControllerConfig {
    /// The gains: the preset's for the scheme, with the single keys over them.
    pub fn gains(&self) -> SlidingModeGains {
        let preset = self.gains.gains(self.scheme);
        SlidingModeGains {
            lambda: self.lambda.unwrap_or(preset.lambda),
            k: self.k.unwrap_or(preset.k),
            boundary: self.boundary.unwrap_or(preset.boundary),
            exponent: self.exponent.unwrap_or(preset.exponent),
            zeta: self.zeta.unwrap_or(preset.zeta),
        }
    }

    /// The model the law believes: the keys given, the plant's own values otherwise.
    pub fn model(&self, plant: &PlantConfig) -> LawModel {
        LawModel {
            mass_kg: self.model_mass_kg.unwrap_or(plant.total_mass_kg()),
            viscous_friction_ns_per_m: self
                .model_viscous_friction_ns_per_m
                .unwrap_or(plant.viscous_friction_ns_per_m + plant.damper_ns_per_m),
            coulomb_friction_n: self
                .model_coulomb_friction_n
                .unwrap_or(plant.coulomb_friction_n),
        }
    }

    /// The law (gains and model resolved).
    pub fn law(&self, plant: &PlantConfig) -> SlidingModeLaw {
        SlidingModeLaw::new(self.scheme, self.gains(), self.model(plant))
    }

    /// The valve the predictor scheme assumes: lag and dead time, s.
    pub fn model_valve(&self, plant: &PlantConfig) -> (f64, f64) {
        let (lag, dead) = match plant.valve {
            ValveKind::Ideal => (0.0, 0.0),
            ValveKind::Fopdt => (plant.valve_time_constant_s, plant.valve_dead_time_s),
            ValveKind::SecondOrder => (plant.first_order_lag_s(), 0.0),
            // The delay always in the loop is the line's; the one from vent is not.
            ValveKind::VentDeadTime => (plant.valve_time_constant_s, plant.line_delay_s()),
        };
        (
            self.model_valve_time_constant_s.unwrap_or(lag),
            self.model_valve_dead_time_s.unwrap_or(dead),
        )
    }

    /// The predictor of the predictor and discrete-time schemes at a control period.
    pub fn predictor(&self, plant: &PlantConfig, period_s: f64) -> Predictor {
        let (lag, dead) = self.model_valve(plant);
        let mut predictor = Predictor::new(lag, dead, period_s);
        predictor.observer_bandwidth_rad_s = self.observer_bandwidth_rad_s;
        predictor.static_friction_n = self.model_static_friction(plant);
        predictor.preview_s = self.reference_preview_s;
        predictor.move_profile = pneubench_core::move_profile::MoveProfile {
            acceleration_mps2: self.move_acceleration_mps2,
            speed_mps: self.move_speed_mps,
            approach_m: self.move_approach_m,
            landing_speed_mps: self.move_landing_speed_mps,
            landing_m: self.move_landing_m,
            hold_s: self.move_hold_s,
            hold_band_m: self.move_hold_band_m,
        };
        predictor.mass.enabled = self.mass_estimate;
        predictor.mass.friction = self.friction_estimate;
        predictor.mass.slope = self.friction_estimate_slope;
        predictor.mass.travel_m = self.friction_estimate_travel_m;
        predictor.measured_force = self.measured_force;
        predictor
    }

    /// The on-line dead-time estimate at a control period (off unless `dead_time_estimate`).
    pub fn dead_time_estimate(
        &self,
        period_s: f64,
    ) -> pneubench_core::dead_time_estimate::DeadTimeEstimate {
        pneubench_core::dead_time_estimate::DeadTimeEstimate::from_times(
            self.dead_time_estimate,
            self.dead_time_estimate_min_s,
            self.dead_time_estimate_max_s,
            self.dead_time_estimate_memory_s,
            period_s,
        )
    }

    /// The static friction the discrete-time scheme assumes at rest, N: the key, or the
    /// plant's.
    pub fn model_static_friction(&self, plant: &PlantConfig) -> f64 {
        self.model_static_friction_n
            .unwrap_or(plant.static_friction_n)
    }

    /// The bias-pressure mapping, where `bias_pressure_pa` is set.
    pub fn bias(&self) -> Option<BiasPressure> {
        self.bias_pressure_pa.map(|bias_pa| BiasPressure {
            bias_pa,
            min_pa: self
                .bias_min_pressure_pa
                .unwrap_or(pneubench_core::bias::DEFAULT_MIN_PRESSURE_PA),
        })
    }

    /// The cascaded pressure loop, where either of its gains is above 0.
    pub fn pressure_loop(&self) -> Option<pneubench_core::pressure_loop::PressureLoop> {
        (self.pressure_loop_gain > 0.0 || self.pressure_loop_integral_per_s > 0.0).then(|| {
            pneubench_core::pressure_loop::PressureLoop::new(
                self.pressure_loop_gain,
                self.pressure_loop_integral_per_s,
            )
        })
    }

    fn validate_bias(&self, check: &Check<'_>, plant: &PlantConfig) -> Result<(), ConfigError> {
        if self.bias_pressure_pa.is_none() && self.bias_min_pressure_pa.is_some() {
            return Err(check.fail(
                CONTROLLER,
                "bias_min_pressure_pa",
                "set without bias_pressure_pa".to_string(),
                "bias_pressure_pa set as well",
            ));
        }
        let Some(b) = self.bias() else {
            return Ok(());
        };
        let vent = plant.vent_pressure_pa();
        if !(b.min_pa.is_finite() && b.min_pa > vent && b.min_pa < plant.max_pressure_pa) {
            return Err(check.fail(
                CONTROLLER,
                "bias_min_pressure_pa",
                format!("{}", b.min_pa),
                &format!(
                    "a pressure above the vent threshold ({vent} Pa) and below max_pressure_pa ({})",
                    plant.max_pressure_pa
                ),
            ));
        }
        if !b.is_valid(plant.max_pressure_pa) {
            return Err(check.fail(
                CONTROLLER,
                "bias_pressure_pa",
                format!("{}", b.bias_pa),
                &format!(
                    "a pressure from bias_min_pressure_pa ({}) to max_pressure_pa ({})",
                    b.min_pa, plant.max_pressure_pa
                ),
            ));
        }
        Ok(())
    }

    /// The linear baselines' gains: each key set, or the scheme's default
    /// ([`LinearGains::default_for`]).
    pub fn linear_gains(&self) -> LinearGains {
        let d = LinearGains::default_for(self.scheme);
        LinearGains {
            kp: self.kp.unwrap_or(d.kp),
            ki: self.ki.unwrap_or(d.ki),
            kd: self.kd.unwrap_or(d.kd),
            ka: self.ka.unwrap_or(d.ka),
            integral_limit_n: self.integral_limit_n.unwrap_or(d.integral_limit_n),
            integral_zone_m: self
                .integral_zone_mm
                .map_or(d.integral_zone_m, |mm| mm / 1000.0),
            acceleration_cutoff_hz: self
                .acceleration_cutoff_hz
                .unwrap_or(d.acceleration_cutoff_hz),
        }
    }

    /// The velocity estimator at a control period.
    pub fn estimator(&self, period_s: f64) -> VelocityEstimator {
        match self.velocity_estimator {
            EstimatorName::Difference => VelocityEstimator::difference(period_s),
            EstimatorName::Filtered => {
                VelocityEstimator::filtered(period_s, self.velocity_filter_cutoff_hz)
            }
            EstimatorName::Levant => {
                VelocityEstimator::levant(period_s, self.velocity_lipschitz_m_per_s3)
            }
            EstimatorName::Observer => {
                VelocityEstimator::observer(period_s, self.observer_bandwidth_rad_s)
            }
            EstimatorName::EdgeTiming => {
                VelocityEstimator::edge_timing(period_s, self.velocity_edge_timeout_s)
            }
        }
    }

    /// Checks every gain and model key (resolved against the preset and the plant) whichever
    /// scheme is chosen, then the law's own rules.
    pub fn validate(&self, check: &Check<'_>, plant: &PlantConfig) -> Result<(), ConfigError> {
        let g = self.gains();
        for (key, value) in [
            ("lambda", g.lambda),
            ("k", g.k),
            ("boundary", g.boundary),
            ("exponent", g.exponent),
            ("zeta", g.zeta),
        ] {
            check.positive(CONTROLLER, key, value, GAIN)?;
        }
        let m = self.model(plant);
        check.positive(CONTROLLER, "model_mass_kg", m.mass_kg, 1.0e3)?;
        check.non_negative(
            CONTROLLER,
            "model_viscous_friction_ns_per_m",
            m.viscous_friction_ns_per_m,
            2.0e6,
        )?;
        check.non_negative(
            CONTROLLER,
            "model_coulomb_friction_n",
            m.coulomb_friction_n,
            1.0e6,
        )?;
        check.non_negative(
            CONTROLLER,
            "model_static_friction_n",
            self.model_static_friction(plant),
            1.0e6,
        )?;
        let (lag, dead) = self.model_valve(plant);
        check.non_negative(CONTROLLER, "model_valve_time_constant_s", lag, 10.0)?;
        check.non_negative(CONTROLLER, "model_valve_dead_time_s", dead, 1.0)?;
        check.positive(
            CONTROLLER,
            "observer_bandwidth_rad_s",
            self.observer_bandwidth_rad_s,
            1.0e4,
        )?;
        check.non_negative(
            CONTROLLER,
            "reference_preview_s",
            self.reference_preview_s,
            pneubench_core::predictor::MAX_PREVIEW_S,
        )?;
        check.non_negative(
            CONTROLLER,
            "move_acceleration_mps2",
            self.move_acceleration_mps2,
            pneubench_core::move_profile::MAX_ACCELERATION_MPS2,
        )?;
        check.non_negative(
            CONTROLLER,
            "move_speed_mps",
            self.move_speed_mps,
            pneubench_core::move_profile::MAX_SPEED_MPS,
        )?;
        check.non_negative(
            CONTROLLER,
            "move_approach_m",
            self.move_approach_m,
            pneubench_core::move_profile::MAX_APPROACH_M,
        )?;
        if (self.move_acceleration_mps2 > 0.0) != (self.move_speed_mps > 0.0) {
            return Err(check.fail(
                CONTROLLER,
                if self.move_speed_mps > 0.0 {
                    "move_acceleration_mps2"
                } else {
                    "move_speed_mps"
                },
                "0".to_string(),
                "above 0 where the other move key is (a move profile needs both; 0 for both turns it off)",
            ));
        }
        check.non_negative(
            CONTROLLER,
            "move_landing_speed_mps",
            self.move_landing_speed_mps,
            pneubench_core::move_profile::MAX_SPEED_MPS,
        )?;
        check.non_negative(
            CONTROLLER,
            "move_landing_m",
            self.move_landing_m,
            pneubench_core::move_profile::MAX_LANDING_M,
        )?;
        check.non_negative(
            CONTROLLER,
            "move_hold_s",
            self.move_hold_s,
            pneubench_core::move_profile::MAX_HOLD_S,
        )?;
        check.non_negative(
            CONTROLLER,
            "move_hold_band_m",
            self.move_hold_band_m,
            pneubench_core::move_profile::MAX_HOLD_BAND_M,
        )?;
        if self.move_hold_s > 0.0
            && !(self.move_acceleration_mps2 > 0.0 && self.move_speed_mps > 0.0)
        {
            return Err(check.fail(
                CONTROLLER,
                "move_hold_s",
                self.move_hold_s,
                "0 unless move_acceleration_mps2 and move_speed_mps are above 0 (the hold is the \
                 end of a move profile)",
            ));
        }
        if (self.move_landing_speed_mps > 0.0) != (self.move_landing_m > 0.0) {
            return Err(check.fail(
                CONTROLLER,
                if self.move_landing_m > 0.0 {
                    "move_landing_speed_mps"
                } else {
                    "move_landing_m"
                },
                "0".to_string(),
                "above 0 where the other landing key is (a landing needs both; 0 for both turns it off)",
            ));
        }
        if self.move_landing_speed_mps > 0.0 && self.move_landing_speed_mps > self.move_speed_mps {
            return Err(check.fail(
                CONTROLLER,
                "move_landing_speed_mps",
                self.move_landing_speed_mps,
                &format!(
                    "at most move_speed_mps ({}): the landing is the end of a move profile",
                    self.move_speed_mps
                ),
            ));
        }
        if self.friction_estimate && !self.mass_estimate {
            return Err(check.fail(
                CONTROLLER,
                "friction_estimate",
                "true",
                "false unless mass_estimate = true (the friction is estimated in the mass \
                 estimate's regression)",
            ));
        }
        check.non_negative(
            CONTROLLER,
            "friction_estimate_travel_m",
            self.friction_estimate_travel_m,
            10.0,
        )?;
        check.non_negative(
            CONTROLLER,
            "dead_time_estimate_min_s",
            self.dead_time_estimate_min_s,
            1.0,
        )?;
        check.non_negative(
            CONTROLLER,
            "dead_time_estimate_max_s",
            self.dead_time_estimate_max_s,
            1.0,
        )?;
        if self.dead_time_estimate_max_s < self.dead_time_estimate_min_s {
            return Err(check.fail(
                CONTROLLER,
                "dead_time_estimate_max_s",
                self.dead_time_estimate_max_s,
                &format!(
                    "at least dead_time_estimate_min_s ({})",
                    self.dead_time_estimate_min_s
                ),
            ));
        }
        check.positive(
            CONTROLLER,
            "dead_time_estimate_memory_s",
            self.dead_time_estimate_memory_s,
            100.0,
        )?;
        check.positive(
            CONTROLLER,
            "velocity_filter_cutoff_hz",
            self.velocity_filter_cutoff_hz,
            1.0e6,
        )?;
        check.positive(
            CONTROLLER,
            "velocity_lipschitz_m_per_s3",
            self.velocity_lipschitz_m_per_s3,
            1.0e9,
        )?;
        // The wire carries it in whole microseconds: at least one.
        let timeout = check.positive(
            CONTROLLER,
            "velocity_edge_timeout_s",
            self.velocity_edge_timeout_s,
            10.0,
        )?;
        if timeout < 1e-6 {
            return Err(check.fail(
                CONTROLLER,
                "velocity_edge_timeout_s",
                format!("{timeout}"),
                "a time from 1e-6 to 10 s",
            ));
        }
        for (key, value) in self.linear_gains().entries() {
            let (key, value) = match key {
                "integral_zone_m" => ("integral_zone_mm", value * 1000.0),
                other => (other, value),
            };
            if key == "acceleration_cutoff_hz" {
                check.positive(CONTROLLER, key, value, 1.0e6)?;
            } else {
                check.non_negative(CONTROLLER, key, value, GAIN)?;
            }
        }
        self.validate_bias(check, plant)?;
        check.non_negative(
            CONTROLLER,
            "pressure_loop_gain",
            self.pressure_loop_gain,
            pneubench_core::pressure_loop::MAX_GAIN,
        )?;
        check.non_negative(
            CONTROLLER,
            "pressure_loop_integral_per_s",
            self.pressure_loop_integral_per_s,
            pneubench_core::pressure_loop::MAX_INTEGRAL_PER_S,
        )?;
        self.law(plant).validate().map_err(|e| {
            check.fail(
                CONTROLLER,
                "gains",
                format!("{e:?}"),
                "gains and a model the law accepts",
            )
        })
    }
}
