//! The law's settings on the wire: gains, model, velocity estimator.

use super::{Args, EstimatorKind};
use crate::error::WireError;
use crate::frame::{ArgWriter, FrameError};
use crate::units::{from_micro, from_milli, to_micro, to_milli};
use pneubench_core::control::{LawModel, SlidingModeGains};
use pneubench_core::dead_time_estimate::DeadTimeEstimate;
use pneubench_core::estimator::VelocityEstimator;
use pneubench_core::linear::LinearGains;
use pneubench_core::predictor::Predictor;

/// Sliding-mode gains in micro-units: lambda (u 1/s), k, boundary (u m/s), exponent, zeta
/// (u m/s^2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct WireGains {
    /// lambda, x 1e6.
    pub lambda: i32,
    /// k, x 1e6.
    pub k: i32,
    /// Boundary layer, x 1e6.
    pub boundary: i32,
    /// Exponent (scheme 2), x 1e6.
    pub exponent: i32,
    /// zeta (scheme 3), x 1e6.
    pub zeta: i32,
}

impl WireGains {
    /// The core's gains in wire units.
    pub fn from_gains(g: &SlidingModeGains) -> Self {
        Self {
            lambda: to_micro(g.lambda),
            k: to_micro(g.k),
            boundary: to_micro(g.boundary),
            exponent: to_micro(g.exponent),
            zeta: to_micro(g.zeta),
        }
    }

    /// The core's gains.
    pub fn to_gains(self) -> SlidingModeGains {
        SlidingModeGains {
            lambda: from_micro(self.lambda),
            k: from_micro(self.k),
            boundary: from_micro(self.boundary),
            exponent: from_micro(self.exponent),
            zeta: from_micro(self.zeta),
        }
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        w.i32(self.lambda)?
            .i32(self.k)?
            .i32(self.boundary)?
            .i32(self.exponent)?
            .i32(self.zeta)?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        Ok(Self {
            lambda: r.i32()?,
            k: r.i32()?,
            boundary: r.i32()?,
            exponent: r.i32()?,
            zeta: r.i32()?,
        })
    }
}

/// The law's model in micro-units: mass (u kg), viscous friction (u N s/m), Coulomb friction
/// (u N).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct WireModel {
    /// Mass, u kg.
    pub mass_ukg: i32,
    /// Viscous friction, u N s/m.
    pub viscous_u_ns_per_m: i32,
    /// Coulomb friction, u N.
    pub coulomb_un: i32,
}

impl WireModel {
    /// The core's model in wire units.
    pub fn from_model(m: &LawModel) -> Self {
        Self {
            mass_ukg: to_micro(m.mass_kg),
            viscous_u_ns_per_m: to_micro(m.viscous_friction_ns_per_m),
            coulomb_un: to_micro(m.coulomb_friction_n),
        }
    }

    /// The core's model.
    pub fn to_model(self) -> LawModel {
        LawModel {
            mass_kg: from_micro(self.mass_ukg),
            viscous_friction_ns_per_m: from_micro(self.viscous_u_ns_per_m),
            coulomb_friction_n: from_micro(self.coulomb_un),
        }
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        w.i32(self.mass_ukg)?
            .i32(self.viscous_u_ns_per_m)?
            .i32(self.coulomb_un)?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        Ok(Self {
            mass_ukg: r.i32()?,
            viscous_u_ns_per_m: r.i32()?,
            coulomb_un: r.i32()?,
        })
    }
}

/// `n / scale`, correctly rounded: a config value with no more decimals than the unit keeps
/// comes back bit for bit (what a product with `1/scale` does not promise).
fn scaled(value: i32, scale: f64) -> f64 {
    f64::from(value) / scale
}

/// The predictor of the predicting schemes (4 and 7) in wire units (`pred`): valve lag (us),
/// dead time (us; the board rounds it to control periods as
/// [`Predictor::new`] does), observer bandwidth (mrad/s), static friction (mN), and whether
/// the observer carries the disturbance state. Every value the config accepts fits: lag up to
/// 10 s, dead time up to 1 s, bandwidth up to 1e4 rad/s, static friction up to 1e6 N.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct WirePredictor {
    /// Valve time constant, us.
    pub valve_time_constant_us: i32,
    /// Valve dead time, us.
    pub dead_time_us: i32,
    /// Observer bandwidth, mrad/s.
    pub observer_bandwidth_mrad_s: i32,
    /// Static friction at rest, mN.
    pub static_friction_mn: i32,
    /// Whether the observer carries the disturbance state.
    pub extended: bool,
}

/// The largest valve lag the board takes, us (the config's 10 s).
pub const MAX_VALVE_TIME_CONSTANT_US: i32 = 10_000_000;
/// The largest dead time the board takes, us (the config's 1 s).
pub const MAX_DEAD_TIME_US: i32 = 1_000_000;
/// The largest observer bandwidth the board takes, mrad/s (the config's 1e4 rad/s).
pub const MAX_OBSERVER_BANDWIDTH_MRAD_S: i32 = 10_000_000;
/// The largest static friction the board takes, mN (the config's 1e6 N).
pub const MAX_STATIC_FRICTION_MN: i32 = 1_000_000_000;
/// The longest reference preview the board takes (`prvw`), us (the config's
/// [`pneubench_core::predictor::MAX_PREVIEW_S`], 1 s).
pub const MAX_PREVIEW_US: i32 = 1_000_000;

impl WirePredictor {
    /// The core's predictor in wire units (its dead time as periods times the period).
    pub fn from_predictor(p: &Predictor) -> Self {
        Self {
            valve_time_constant_us: to_micro(p.valve_time_constant_s),
            dead_time_us: to_micro(p.dead_time_s()),
            observer_bandwidth_mrad_s: to_milli(p.observer_bandwidth_rad_s),
            static_friction_mn: to_milli(p.static_friction_n),
            extended: p.extended,
        }
    }

    /// A fresh predictor at a control period, or `None` where a value is outside what the
    /// config accepts (lag and dead time `0..=` their maxima, bandwidth `1..=` its maximum,
    /// static friction `0..=` its maximum).
    pub fn to_predictor(self, period_s: f64) -> Option<Predictor> {
        let usable = (0..=MAX_VALVE_TIME_CONSTANT_US).contains(&self.valve_time_constant_us)
            && (0..=MAX_DEAD_TIME_US).contains(&self.dead_time_us)
            && (1..=MAX_OBSERVER_BANDWIDTH_MRAD_S).contains(&self.observer_bandwidth_mrad_s)
            && (0..=MAX_STATIC_FRICTION_MN).contains(&self.static_friction_mn);
        if !usable {
            return None;
        }
        let mut p = Predictor::new(
            scaled(self.valve_time_constant_us, 1e6),
            scaled(self.dead_time_us, 1e6),
            period_s,
        );
        p.observer_bandwidth_rad_s = scaled(self.observer_bandwidth_mrad_s, 1e3);
        p.static_friction_n = scaled(self.static_friction_mn, 1e3);
        p.extended = self.extended;
        Some(p)
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        w.i32(self.valve_time_constant_us)?
            .i32(self.dead_time_us)?
            .i32(self.observer_bandwidth_mrad_s)?
            .i32(self.static_friction_mn)?
            .u8(u8::from(self.extended))?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        Ok(Self {
            valve_time_constant_us: r.i32()?,
            dead_time_us: r.i32()?,
            observer_bandwidth_mrad_s: r.i32()?,
            static_friction_mn: r.i32()?,
            extended: r.bool()?,
        })
    }
}

/// The move profile of the predicting schemes and the discrete-time scheme's mass estimate and
/// measured force in wire units (`mvpf`): acceleration (mm/s^2), speed (um/s), approach margin
/// (nm), whether the mass is estimated on line, and whether the force state follows the
/// measured pressure force. Every value the config accepts fits (acceleration up to
/// [`pneubench_core::move_profile::MAX_ACCELERATION_MPS2`], speed up to
/// [`pneubench_core::move_profile::MAX_SPEED_MPS`], margin up to
/// [`pneubench_core::move_profile::MAX_APPROACH_M`]); finer than a unit is rounded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct WireMoveProfile {
    /// Acceleration and braking of the path, mm/s^2 (0: off).
    pub acceleration_mm_s2: i32,
    /// Cruising speed of the path, um/s (0: off).
    pub speed_um_s: i32,
    /// Approach margin, nm.
    pub approach_nm: i32,
    /// Whether the discrete-time scheme estimates the moving mass.
    pub mass_estimate: bool,
    /// Whether the discrete-time scheme's force state follows the measured pressure force.
    pub measured_force: bool,
}

/// The largest move acceleration the board takes, mm/s^2.
pub const MAX_MOVE_ACCELERATION_MM_S2: i32 = 10_000_000;
/// The largest move speed the board takes, um/s.
pub const MAX_MOVE_SPEED_UM_S: i32 = 10_000_000;
/// The largest approach margin the board takes, nm.
pub const MAX_APPROACH_NM: i32 = 1_000_000;

impl Default for WireMoveProfile {
    fn default() -> Self {
        Self::from_predictor(&Predictor::new(0.0, 0.0, 1e-3))
    }
}

impl WireMoveProfile {
    /// A predictor's move profile and its mass-estimate and measured-force switches in wire
    /// units.
    pub fn from_predictor(p: &Predictor) -> Self {
        Self {
            acceleration_mm_s2: to_milli(p.move_profile.acceleration_mps2),
            speed_um_s: to_micro(p.move_profile.speed_mps),
            approach_nm: crate::units::round_i32(p.move_profile.approach_m * 1e9),
            mass_estimate: p.mass.enabled,
            measured_force: p.measured_force,
        }
    }

    /// Sets them on a predictor, or `None` (the predictor unchanged) where a value is outside
    /// what the config accepts, or only one of acceleration and speed is 0.
    pub fn apply(self, p: &mut Predictor) -> Option<()> {
        let usable = (0..=MAX_MOVE_ACCELERATION_MM_S2).contains(&self.acceleration_mm_s2)
            && (0..=MAX_MOVE_SPEED_UM_S).contains(&self.speed_um_s)
            && (0..=MAX_APPROACH_NM).contains(&self.approach_nm)
            && (self.acceleration_mm_s2 > 0) == (self.speed_um_s > 0);
        if !usable {
            return None;
        }
        p.move_profile = pneubench_core::move_profile::MoveProfile {
            acceleration_mps2: from_milli(self.acceleration_mm_s2),
            speed_mps: from_micro(self.speed_um_s),
            approach_m: f64::from(self.approach_nm) / 1e9,
            ..p.move_profile
        };
        p.mass.enabled = self.mass_estimate;
        p.measured_force = self.measured_force;
        Some(())
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        w.i32(self.acceleration_mm_s2)?
            .i32(self.speed_um_s)?
            .i32(self.approach_nm)?
            .u8(u8::from(self.mass_estimate))?
            .u8(u8::from(self.measured_force))?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        Ok(Self {
            acceleration_mm_s2: r.i32()?,
            speed_um_s: r.i32()?,
            approach_nm: r.i32()?,
            mass_estimate: r.bool()?,
            measured_force: r.bool()?,
        })
    }
}

/// The end of the move profile in wire units (`mvld`): landing speed (um/s) and landing
/// distance (nm), both 0 (no landing, the default) or both above 0; then the in-position
/// hold's stillness (us, 0: no hold) and band (nm). Every value the config accepts fits (speed
/// up to [`pneubench_core::move_profile::MAX_SPEED_MPS`], 1e7 um/s; distance up to
/// [`pneubench_core::move_profile::MAX_LANDING_M`], 1e8 nm; the hold up to
/// [`pneubench_core::move_profile::MAX_HOLD_S`], 1e7 us, its band up to
/// [`pneubench_core::move_profile::MAX_HOLD_BAND_M`], 1e6 nm); finer than a unit is rounded
/// (to the nearest, ties away from zero).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct WireLanding {
    /// Landing speed `v_l`, um/s (0: no landing; at most the move speed).
    pub speed_um_s: i32,
    /// Landing distance `d_l`, nm (0: no landing).
    pub landing_nm: i32,
    /// The hold's stillness, us (0: no hold).
    pub hold_us: i32,
    /// The hold's band, nm.
    pub hold_band_nm: i32,
}

/// The longest hold stillness the board takes, us
/// ([`pneubench_core::move_profile::MAX_HOLD_S`]).
pub const MAX_HOLD_US: i32 = 10_000_000;

/// The widest hold band the board takes, nm
/// ([`pneubench_core::move_profile::MAX_HOLD_BAND_M`]).
pub const MAX_HOLD_BAND_NM: i32 = 1_000_000;

/// The longest landing the board takes, nm ([`pneubench_core::move_profile::MAX_LANDING_M`]).
pub const MAX_LANDING_NM: i32 = 100_000_000;

impl WireLanding {
    /// A predictor's landing in wire units.
    pub fn from_predictor(p: &Predictor) -> Self {
        Self {
            speed_um_s: to_micro(p.move_profile.landing_speed_mps),
            landing_nm: crate::units::round_i32(p.move_profile.landing_m * 1e9),
            hold_us: to_micro(p.move_profile.hold_s),
            hold_band_nm: crate::units::round_i32(p.move_profile.hold_band_m * 1e9),
        }
    }

    /// Sets it on a predictor, or `None` (the predictor unchanged) where a value is outside
    /// what the config accepts: speed `0..=` [`MAX_MOVE_SPEED_UM_S`] and at most the
    /// predictor's move speed (`mvpf` first), distance `0..=` [`MAX_LANDING_NM`], both 0 or
    /// both above 0; the hold `0..=` [`MAX_HOLD_US`], its band `0..=` [`MAX_HOLD_BAND_NM`].
    pub fn apply(self, p: &mut Predictor) -> Option<()> {
        let speed_mps = from_micro(self.speed_um_s);
        let usable = (0..=MAX_MOVE_SPEED_UM_S).contains(&self.speed_um_s)
            && (0..=MAX_LANDING_NM).contains(&self.landing_nm)
            && (self.speed_um_s > 0) == (self.landing_nm > 0)
            && (self.speed_um_s == 0 || speed_mps <= p.move_profile.speed_mps)
            && (0..=MAX_HOLD_US).contains(&self.hold_us)
            && (0..=MAX_HOLD_BAND_NM).contains(&self.hold_band_nm);
        if !usable {
            return None;
        }
        p.move_profile.landing_speed_mps = speed_mps;
        p.move_profile.landing_m = f64::from(self.landing_nm) / 1e9;
        p.move_profile.hold_s = from_micro(self.hold_us);
        p.move_profile.hold_band_m = f64::from(self.hold_band_nm) / 1e9;
        Some(())
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        w.i32(self.speed_um_s)?
            .i32(self.landing_nm)?
            .i32(self.hold_us)?
            .i32(self.hold_band_nm)?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        Ok(Self {
            speed_um_s: r.i32()?,
            landing_nm: r.i32()?,
            hold_us: r.i32()?,
            hold_band_nm: r.i32()?,
        })
    }
}

/// The discrete-time scheme's friction estimate and the predicting schemes' dead-time estimate
/// in wire units (`estm`): whether the Coulomb friction is estimated beside the mass (needs the
/// mass estimate, `mvpf` first), whether the dead time is estimated on line, its shortest and
/// longest candidate (us) and its memory (us), then whether the friction's correction is
/// linear in the position and the friction regression's memory over travel (um, 0: none).
/// Every value the config accepts fits (the range 0 to 1 s, 1e6 us; the memory up to 100 s,
/// 1e8 us; the travel up to 10 m, 1e7 um); finer than a microsecond or a micrometre is
/// rounded (to the nearest, ties away from zero). The board rounds the range to its control
/// periods as [`DeadTimeEstimate::from_times`] does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct WireEstimates {
    /// Whether the discrete-time scheme estimates the Coulomb friction.
    pub friction: bool,
    /// Whether the predicting schemes estimate the dead time.
    pub dead_time: bool,
    /// Shortest candidate dead time, us.
    pub dead_time_min_us: i32,
    /// Longest candidate dead time, us (at least the shortest).
    pub dead_time_max_us: i32,
    /// Memory of the dead-time estimate's costs, us (> 0).
    pub memory_us: i32,
    /// Whether the friction estimate's Coulomb correction is linear in the position.
    pub friction_slope: bool,
    /// The friction regression's memory over travel, um (0: none; at most
    /// [`MAX_FRICTION_TRAVEL_UM`]).
    pub friction_travel_um: i32,
}

/// The longest memory over travel of the friction estimate the board takes, um (the config's
/// 10 m).
pub const MAX_FRICTION_TRAVEL_UM: i32 = 10_000_000;

/// The longest candidate dead time the board takes, us (the config's 1 s).
pub const MAX_DEAD_TIME_ESTIMATE_US: i32 = 1_000_000;
/// The longest memory of the dead-time estimate the board takes, us (the config's 100 s).
pub const MAX_DEAD_TIME_MEMORY_US: i32 = 100_000_000;

impl Default for WireEstimates {
    /// What `pred` puts back: both off, the config's default range (0 to 60 ms) and memory
    /// ([`pneubench_core::dead_time_estimate::DEFAULT_MEMORY_S`]), the friction's slope on and
    /// its memory over travel [`pneubench_core::mass_estimate::DEFAULT_TRAVEL_M`].
    fn default() -> Self {
        Self {
            friction: false,
            dead_time: false,
            dead_time_min_us: 0,
            dead_time_max_us: to_micro(pneubench_core::dead_time_estimate::DEFAULT_MAX_S),
            memory_us: to_micro(pneubench_core::dead_time_estimate::DEFAULT_MEMORY_S),
            friction_slope: true,
            friction_travel_um: to_micro(pneubench_core::mass_estimate::DEFAULT_TRAVEL_M),
        }
    }
}

impl WireEstimates {
    /// A predictor's friction switch and a dead-time estimate at a control period in wire
    /// units: the range as its periods times the period, the memory as `T / (1 - lambda)`
    /// (saturated at [`MAX_DEAD_TIME_MEMORY_US`] for a forgetting factor of 1).
    pub fn from_settings(p: &Predictor, dead_time: &DeadTimeEstimate, period_s: f64) -> Self {
        let memory_s = dead_time.memory_s(period_s);
        Self {
            friction: p.mass.friction,
            dead_time: dead_time.enabled,
            dead_time_min_us: to_micro(dead_time.min_ticks as f64 * period_s),
            dead_time_max_us: to_micro(dead_time.max_ticks as f64 * period_s),
            memory_us: if memory_s.is_finite() {
                to_micro(memory_s).min(MAX_DEAD_TIME_MEMORY_US)
            } else {
                MAX_DEAD_TIME_MEMORY_US
            },
            friction_slope: p.mass.slope,
            friction_travel_um: if p.mass.travel_m.is_finite() && p.mass.travel_m > 0.0 {
                to_micro(p.mass.travel_m).min(MAX_FRICTION_TRAVEL_UM)
            } else {
                0
            },
        }
    }

    /// The dead-time estimate at a control period, or `None` where a value is outside what the
    /// config accepts: the range `0..=` [`MAX_DEAD_TIME_ESTIMATE_US`] with the longest at least
    /// the shortest, the memory `1..=` [`MAX_DEAD_TIME_MEMORY_US`], and, with the estimate on,
    /// the longest at most [`pneubench_core::dead_time_estimate::MAX_TICKS`] periods and the
    /// range at most [`pneubench_core::dead_time_estimate::MAX_CANDIDATES`] periods (both
    /// rounded to the period first).
    pub fn to_dead_time(self, period_s: f64) -> Option<DeadTimeEstimate> {
        let (min_s, max_s) = (
            from_micro(self.dead_time_min_us),
            from_micro(self.dead_time_max_us),
        );
        let usable = (0..=MAX_DEAD_TIME_ESTIMATE_US).contains(&self.dead_time_min_us)
            && (self.dead_time_min_us..=MAX_DEAD_TIME_ESTIMATE_US).contains(&self.dead_time_max_us)
            && (1..=MAX_DEAD_TIME_MEMORY_US).contains(&self.memory_us)
            && (!self.dead_time || DeadTimeEstimate::range_error(min_s, max_s, period_s).is_none());
        usable.then(|| {
            DeadTimeEstimate::from_times(
                self.dead_time,
                min_s,
                max_s,
                from_micro(self.memory_us),
                period_s,
            )
        })
    }

    /// Sets them on a predictor and a dead-time estimate at a control period, or `None` (both
    /// unchanged) where [`WireEstimates::to_dead_time`] refuses them, the memory over travel is
    /// outside `0..=` [`MAX_FRICTION_TRAVEL_UM`], or the friction estimate is asked without the
    /// predictor's mass estimate. The estimate's vent level is kept.
    pub fn apply(
        self,
        p: &mut Predictor,
        dead_time: &mut DeadTimeEstimate,
        period_s: f64,
    ) -> Option<()> {
        let mut estimate = self.to_dead_time(period_s)?;
        if (self.friction && !p.mass.enabled)
            || !(0..=MAX_FRICTION_TRAVEL_UM).contains(&self.friction_travel_um)
        {
            return None;
        }
        p.mass.friction = self.friction;
        p.mass.slope = self.friction_slope;
        p.mass.travel_m = from_micro(self.friction_travel_um);
        estimate.vent_pa = dead_time.vent_pa;
        *dead_time = estimate;
        Some(())
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        w.u8(u8::from(self.friction))?
            .u8(u8::from(self.dead_time))?
            .i32(self.dead_time_min_us)?
            .i32(self.dead_time_max_us)?
            .i32(self.memory_us)?
            .u8(u8::from(self.friction_slope))?
            .i32(self.friction_travel_um)?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        Ok(Self {
            friction: r.bool()?,
            dead_time: r.bool()?,
            dead_time_min_us: r.i32()?,
            dead_time_max_us: r.i32()?,
            memory_us: r.i32()?,
            friction_slope: r.bool()?,
            friction_travel_um: r.i32()?,
        })
    }
}

/// The linear baselines' gains (PID, PVA) in milli-units (`lgan`): `kp` (mN/m), `ki`
/// (mN/(m s)), `kd` (mN s/m), `ka` (mN s^2/m), integral limit (mN), integral zone (um),
/// acceleration cut-off (mHz). Every value the config accepts fits (gains up to 1e6, the
/// zone up to 1e6 mm, the cut-off up to 1e6 Hz); finer than a thousandth is rounded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct WireLinearGains {
    /// Position gain, mN/m.
    pub kp: i32,
    /// Integral gain, mN/(m s).
    pub ki: i32,
    /// Velocity gain, mN s/m.
    pub kd: i32,
    /// Acceleration gain, mN s^2/m.
    pub ka: i32,
    /// Integral limit, mN.
    pub integral_limit_mn: i32,
    /// Integral zone, um.
    pub integral_zone_um: i32,
    /// Acceleration low-pass cut-off, mHz.
    pub acceleration_cutoff_mhz: i32,
}

/// The largest linear gain the board takes, milli-units (the config's 1e6; the integral
/// zone's 1e6 mm is 1e9 um too).
pub const MAX_LINEAR_GAIN_MILLI: i32 = 1_000_000_000;

impl WireLinearGains {
    /// The core's gains in wire units.
    pub fn from_gains(g: &LinearGains) -> Self {
        Self {
            kp: to_milli(g.kp),
            ki: to_milli(g.ki),
            kd: to_milli(g.kd),
            ka: to_milli(g.ka),
            integral_limit_mn: to_milli(g.integral_limit_n),
            integral_zone_um: to_micro(g.integral_zone_m),
            acceleration_cutoff_mhz: to_milli(g.acceleration_cutoff_hz),
        }
    }

    /// The core's gains, or `None` where one is outside what the config accepts (each
    /// `0..=` [`MAX_LINEAR_GAIN_MILLI`], the cut-off above 0).
    pub fn to_gains(self) -> Option<LinearGains> {
        let all = [
            self.kp,
            self.ki,
            self.kd,
            self.ka,
            self.integral_limit_mn,
            self.integral_zone_um,
            self.acceleration_cutoff_mhz,
        ];
        if all.iter().any(|v| !(0..=MAX_LINEAR_GAIN_MILLI).contains(v))
            || self.acceleration_cutoff_mhz == 0
        {
            return None;
        }
        let gains = LinearGains {
            kp: scaled(self.kp, 1e3),
            ki: scaled(self.ki, 1e3),
            kd: scaled(self.kd, 1e3),
            ka: scaled(self.ka, 1e3),
            integral_limit_n: scaled(self.integral_limit_mn, 1e3),
            integral_zone_m: scaled(self.integral_zone_um, 1e6),
            acceleration_cutoff_hz: scaled(self.acceleration_cutoff_mhz, 1e3),
        };
        gains.validate().ok().map(|()| gains)
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        w.i32(self.kp)?
            .i32(self.ki)?
            .i32(self.kd)?
            .i32(self.ka)?
            .i32(self.integral_limit_mn)?
            .i32(self.integral_zone_um)?
            .i32(self.acceleration_cutoff_mhz)?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        Ok(Self {
            kp: r.i32()?,
            ki: r.i32()?,
            kd: r.i32()?,
            ka: r.i32()?,
            integral_limit_mn: r.i32()?,
            integral_zone_um: r.i32()?,
            acceleration_cutoff_mhz: r.i32()?,
        })
    }
}

/// A velocity estimator (`vest`): I08 kind, I32 parameter (the cut-off in mHz for the
/// filtered difference, the Lipschitz constant in mm/s^3 for Levant's differentiator, the
/// bandwidth in mrad/s for the observer, the timeout in us for edge timing; 0 for the
/// difference).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WireEstimator {
    /// One-period backward difference.
    Difference,
    /// Filtered difference with a cut-off, mHz.
    Filtered {
        /// Cut-off, mHz.
        cutoff_mhz: i32,
    },
    /// Levant's differentiator with a Lipschitz constant, mm/s^3.
    Levant {
        /// Lipschitz constant of the acceleration, mm/s^3 (> 0).
        lipschitz_mm_per_s3: i32,
    },
    /// The model-based observer with a bandwidth, mrad/s.
    Observer {
        /// Bandwidth, mrad/s (> 0).
        bandwidth_mrad_s: i32,
    },
    /// Edge timing (the M/T method on the encoder's capture timer) with a timeout, us.
    EdgeTiming {
        /// No edge for this long reads as rest, us (> 0).
        timeout_us: i32,
    },
}

impl WireEstimator {
    /// A filtered estimator of a cut-off in Hz.
    pub fn filtered_hz(cutoff_hz: f64) -> Self {
        Self::Filtered {
            cutoff_mhz: to_milli(cutoff_hz),
        }
    }

    /// The core's estimator in wire units: a filtered one by its cut-off
    /// `f_c = -ln(1 - alpha) / (2 pi T)`, the inverse of
    /// [`VelocityEstimator::filtered`]; the differentiator by its `L`, the observer by its
    /// bandwidth.
    pub fn from_estimator(estimator: &VelocityEstimator) -> Self {
        match *estimator {
            VelocityEstimator::Difference { .. } => WireEstimator::Difference,
            VelocityEstimator::Filtered {
                period_s, alpha, ..
            } => Self::filtered_hz(
                -libm::log(1.0 - alpha) / (2.0 * core::f64::consts::PI * period_s),
            ),
            VelocityEstimator::Levant(d) => WireEstimator::Levant {
                lipschitz_mm_per_s3: to_milli(d.lipschitz_m_per_s3),
            },
            VelocityEstimator::Observer {
                bandwidth_rad_s, ..
            } => WireEstimator::Observer {
                bandwidth_mrad_s: to_milli(bandwidth_rad_s),
            },
            VelocityEstimator::EdgeTiming(e) => WireEstimator::EdgeTiming {
                timeout_us: to_micro(e.timeout_s),
            },
        }
    }

    /// The core's estimator at a control period (`None` for a parameter that is not positive).
    pub fn to_estimator(self, period_s: f64) -> Option<VelocityEstimator> {
        Some(match self {
            WireEstimator::Difference => VelocityEstimator::difference(period_s),
            WireEstimator::Filtered { cutoff_mhz } if cutoff_mhz > 0 => {
                VelocityEstimator::filtered(period_s, from_milli(cutoff_mhz))
            }
            WireEstimator::Levant {
                lipschitz_mm_per_s3,
            } if lipschitz_mm_per_s3 > 0 => {
                VelocityEstimator::levant(period_s, from_milli(lipschitz_mm_per_s3))
            }
            WireEstimator::Observer { bandwidth_mrad_s } if bandwidth_mrad_s > 0 => {
                VelocityEstimator::observer(period_s, from_milli(bandwidth_mrad_s))
            }
            WireEstimator::EdgeTiming { timeout_us } if timeout_us > 0 => {
                // Divided, not multiplied by 1e-6: a timeout of whole microseconds comes back
                // as the config wrote it (0.05, not 0.049999999999999996).
                VelocityEstimator::edge_timing(period_s, f64::from(timeout_us) / 1e6)
            }
            _ => return None,
        })
    }

    /// The cut-off, Hz (filtered only).
    pub fn cutoff_hz(self) -> Option<f64> {
        match self {
            WireEstimator::Filtered { cutoff_mhz } => Some(from_milli(cutoff_mhz)),
            _ => None,
        }
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        let (kind, parameter) = match *self {
            WireEstimator::Difference => (EstimatorKind::Difference, 0),
            WireEstimator::Filtered { cutoff_mhz } => (EstimatorKind::Filtered, cutoff_mhz),
            WireEstimator::Levant {
                lipschitz_mm_per_s3,
            } => (EstimatorKind::Levant, lipschitz_mm_per_s3),
            WireEstimator::Observer { bandwidth_mrad_s } => {
                (EstimatorKind::Observer, bandwidth_mrad_s)
            }
            WireEstimator::EdgeTiming { timeout_us } => (EstimatorKind::EdgeTiming, timeout_us),
        };
        w.u8(kind.code())?.i32(parameter)?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        let kind: EstimatorKind = r.code()?;
        let parameter = r.i32()?;
        Ok(match kind {
            EstimatorKind::Difference if parameter != 0 => return Err(WireError::BadValue),
            EstimatorKind::Difference => WireEstimator::Difference,
            EstimatorKind::Filtered => WireEstimator::Filtered {
                cutoff_mhz: parameter,
            },
            EstimatorKind::Levant => WireEstimator::Levant {
                lipschitz_mm_per_s3: parameter,
            },
            EstimatorKind::Observer => WireEstimator::Observer {
                bandwidth_mrad_s: parameter,
            },
            EstimatorKind::EdgeTiming => WireEstimator::EdgeTiming {
                timeout_us: parameter,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A predictor with values a config writes (no finer than the units) comes back bit for
    /// bit, its dead time in the same periods; values outside the config's limits are refused.
    #[test]
    fn the_predictor_survives_the_wire() {
        let mut p = Predictor::new(0.05, 0.04, 1e-3);
        p.observer_bandwidth_rad_s = 80.5;
        p.static_friction_n = 1.25;
        p.extended = true;
        let wire = WirePredictor::from_predictor(&p);
        assert_eq!(
            wire,
            WirePredictor {
                valve_time_constant_us: 50_000,
                dead_time_us: 40_000,
                observer_bandwidth_mrad_s: 80_500,
                static_friction_mn: 1_250,
                extended: true,
            }
        );
        assert_eq!(wire.to_predictor(1e-3), Some(p));
        let limits = [
            WirePredictor {
                valve_time_constant_us: MAX_VALVE_TIME_CONSTANT_US + 1,
                ..wire
            },
            WirePredictor {
                dead_time_us: -1,
                ..wire
            },
            WirePredictor {
                dead_time_us: MAX_DEAD_TIME_US + 1,
                ..wire
            },
            WirePredictor {
                observer_bandwidth_mrad_s: 0,
                ..wire
            },
            WirePredictor {
                static_friction_mn: -1,
                ..wire
            },
        ];
        for bad in limits {
            assert_eq!(bad.to_predictor(1e-3), None, "{bad:?}");
        }
    }

    /// A config's landing and estimates come back bit for bit at the period they were built
    /// at (the range in periods, the forgetting factor); the defaults are what `pred` puts
    /// back; values the config refuses are refused and change nothing.
    #[test]
    fn the_landing_and_the_estimates_survive_the_wire() {
        let mut p = Predictor::new(0.02, 0.03, 1e-3);
        p.move_profile.speed_mps = 0.3;
        p.move_profile.landing_speed_mps = 0.02;
        p.move_profile.landing_m = 0.003;
        p.move_profile.hold_s = 0.05;
        p.move_profile.hold_band_m = 2.54e-5;
        p.mass.enabled = true;
        p.mass.friction = true;
        p.mass.slope = false;
        p.mass.travel_m = 0.015;
        let landing = WireLanding::from_predictor(&p);
        assert_eq!(
            landing,
            WireLanding {
                speed_um_s: 20_000,
                landing_nm: 3_000_000,
                hold_us: 50_000,
                hold_band_nm: 25_400,
            }
        );
        let mut back = Predictor::new(0.02, 0.03, 1e-3);
        back.move_profile.speed_mps = 0.3;
        back.mass.enabled = true;
        landing.apply(&mut back).unwrap();
        assert_eq!(back.move_profile, p.move_profile);
        for period_s in [1e-3, 1.0 / 700.0, 2e-4] {
            let dead_time = DeadTimeEstimate::from_times(true, 0.004, 0.011, 0.35, period_s);
            let wire = WireEstimates::from_settings(&p, &dead_time, period_s);
            assert_eq!(wire.to_dead_time(period_s), Some(dead_time), "{period_s}");
            let mut q = back;
            q.mass.friction = false;
            q.mass.slope = true;
            q.mass.travel_m = 0.0;
            let mut d = DeadTimeEstimate::default();
            wire.apply(&mut q, &mut d, period_s).unwrap();
            assert_eq!((q, d), (p, dead_time));
        }
        // No forgetting (not a config's): the longest memory the board takes.
        let forever = DeadTimeEstimate::new(false, 0, 0, 1.0);
        assert_eq!(
            WireEstimates::from_settings(&p, &forever, 1e-3).memory_us,
            MAX_DEAD_TIME_MEMORY_US
        );
        // The config's defaults.
        let fresh = Predictor::new(0.02, 0.03, 1e-3);
        assert_eq!(WireLanding::from_predictor(&fresh), WireLanding::default());
        let config_default = DeadTimeEstimate::from_times(
            false,
            0.0,
            pneubench_core::dead_time_estimate::DEFAULT_MAX_S,
            pneubench_core::dead_time_estimate::DEFAULT_MEMORY_S,
            1e-3,
        );
        assert_eq!(
            WireEstimates::from_settings(&fresh, &config_default, 1e-3),
            WireEstimates::default()
        );
        // Refused, nothing changed: the friction estimate without the mass estimate, a landing
        // without a move profile.
        let (mut q, mut d) = (fresh, config_default);
        let wire = WireEstimates::from_settings(&p, &config_default, 1e-3);
        assert_eq!(wire.apply(&mut q, &mut d, 1e-3), None);
        assert_eq!(landing.apply(&mut q), None);
        assert_eq!((q, d), (fresh, config_default));
        // A memory over travel the config refuses (negative, over 10 m), nothing changed.
        let mut with_mass = fresh;
        with_mass.mass.enabled = true;
        for travel in [-1, MAX_FRICTION_TRAVEL_UM + 1] {
            let (mut q, mut d) = (with_mass, config_default);
            let wire = WireEstimates {
                friction_travel_um: travel,
                ..WireEstimates::default()
            };
            assert_eq!(wire.apply(&mut q, &mut d, 1e-3), None, "{travel}");
            assert_eq!((q, d), (with_mass, config_default));
        }
    }

    /// The linear gains come back bit for bit; a negative gain or a zero cut-off is refused.
    #[test]
    fn the_linear_gains_survive_the_wire() {
        let g = LinearGains {
            kp: 2500.5,
            kd: 75.25,
            integral_zone_m: 0.0015,
            ..LinearGains::PVA
        };
        assert_eq!(WireLinearGains::from_gains(&g).to_gains(), Some(g));
        let wire = WireLinearGains::from_gains(&g);
        for bad in [
            WireLinearGains { kd: -1, ..wire },
            WireLinearGains {
                acceleration_cutoff_mhz: 0,
                ..wire
            },
            WireLinearGains {
                integral_limit_mn: MAX_LINEAR_GAIN_MILLI + 1,
                ..wire
            },
        ] {
            assert_eq!(bad.to_gains(), None, "{bad:?}");
        }
    }

    proptest! {
        /// Every value in the config's range with no more decimals than the unit keeps
        /// survives bit for bit (`n / 1000` and `n / 1e6` are correctly rounded both ways).
        #[test]
        fn config_values_survive_bit_for_bit(
            gain in 0..=MAX_LINEAR_GAIN_MILLI,
            lag in 0..=MAX_VALVE_TIME_CONSTANT_US,
            dead_ms in 0..=127_i32,
            bandwidth in 1..=MAX_OBSERVER_BANDWIDTH_MRAD_S,
            friction in 0..=MAX_STATIC_FRICTION_MN,
        ) {
            let g = LinearGains {
                kp: f64::from(gain) / 1e3,
                acceleration_cutoff_hz: f64::from(gain.max(1)) / 1e3,
                ..LinearGains::DEFAULT
            };
            prop_assert_eq!(WireLinearGains::from_gains(&g).to_gains(), Some(g));
            let mut p = Predictor::new(f64::from(lag) / 1e6, f64::from(dead_ms) / 1e3, 1e-3);
            p.observer_bandwidth_rad_s = f64::from(bandwidth) / 1e3;
            p.static_friction_n = f64::from(friction) / 1e3;
            let back = WirePredictor::from_predictor(&p).to_predictor(1e-3);
            prop_assert_eq!(back, Some(p));
        }
    }
}
