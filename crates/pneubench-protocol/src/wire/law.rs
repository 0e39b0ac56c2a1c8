//! The law's settings on the wire: gains, model, velocity estimator.

use super::{Args, EstimatorKind};
use crate::error::WireError;
use crate::frame::{ArgWriter, FrameError};
use crate::units::{from_micro, from_milli, to_micro, to_milli};
use pneubench_core::control::{LawModel, SlidingModeGains};
use pneubench_core::estimator::VelocityEstimator;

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

/// A velocity estimator (`vest`): I08 kind, I32 parameter (the cut-off in mHz for the
/// filtered difference, the Lipschitz constant in mm/s^3 for Levant's differentiator, the
/// bandwidth in mrad/s for the observer; 0 for the difference).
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
        })
    }
}
