//! The one validation of a sliding-mode law's parameters: which values each gain of
//! [`SlidingModeGains`] and each value of [`LawModel`] accepts, as a [`ParameterRange`], and
//! the typed error ([`ParameterError`]) that names the parameter, its value and that range.
//!
//! Accepted (thesis chapter 4; a law outside these is undefined or unstable):
//!
//! | parameter | key | accepted | unit | used by |
//! | --- | --- | --- | --- | --- |
//! | `lambda` | `lambda` | finite, > 0 (eq. 4.4: the sliding line must be stable) | 1/s | all |
//! | `k` | `k` | finite, > 0 (eqs. 4.9, 4.11, 4.17) | N (scheme 1); (m/s^2)/(m/s)^a (2); 1/s (3; `dsmc`'s rate q) | all |
//! | `boundary` | `boundary` | finite, > 0 (the width `d` divides `s`) | m/s | all |
//! | `exponent` | `exponent` | finite, > 0 (eq. 4.11: "a > 0") | 1 | scheme 2; `dsmc` (its surface's damping ratio) |
//! | `zeta` | `zeta` | finite, > 0 (eq. 4.17) | m/s^2 | scheme 3; `dsmc` (its constant rate eps) |
//! | model mass | `model_mass_kg` | finite, > 0 | kg | all |
//! | model viscous friction | `model_viscous_friction_ns_per_m` | finite, >= 0 | N s/m | all |
//! | model Coulomb friction | `model_coulomb_friction_n` | finite, >= 0 | N | all |
//!
//! Where to use it: [`SlidingModeGains::validate`] for the gains a scheme uses,
//! [`SlidingModeGains::validate_every_gain`] where the scheme may change after the gains are set
//! (a board that takes gains and scheme in separate requests), [`LawModel::validate`] for the
//! model, [`SlidingModeLaw::validate_parameters`] for both. A narrower range (a tuner's search
//! bounds) is a [`ParameterRange`] too, and [`ParameterRange::is_within`] says whether it stays
//! inside the accepted one.

use crate::control::{LawModel, Scheme, SlidingModeGains, SlidingModeLaw};
use core::fmt;
use core::ops::Bound;

/// One parameter of a sliding-mode law: a gain of [`SlidingModeGains`] or a value of
/// [`LawModel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LawParameter {
    /// The sliding-line slope `lambda`, 1/s.
    Lambda,
    /// The switching gain `k`.
    K,
    /// The boundary-layer width `d`, m/s.
    Boundary,
    /// Scheme 2's exponent `a`.
    Exponent,
    /// Scheme 3's constant-rate term `zeta`, m/s^2.
    Zeta,
    /// The model's moving mass `m`, kg.
    ModelMass,
    /// The model's viscous friction `mu_v`, N s/m.
    ModelViscousFriction,
    /// The model's Coulomb friction `mu_c`, N.
    ModelCoulombFriction,
}

impl LawParameter {
    /// The gains, in the order of [`SlidingModeGains`]'s fields.
    pub const GAINS: [LawParameter; 5] = [
        LawParameter::Lambda,
        LawParameter::K,
        LawParameter::Boundary,
        LawParameter::Exponent,
        LawParameter::Zeta,
    ];

    /// The model's values, in the order of [`LawModel`]'s fields.
    pub const MODEL: [LawParameter; 3] = [
        LawParameter::ModelMass,
        LawParameter::ModelViscousFriction,
        LawParameter::ModelCoulombFriction,
    ];

    /// Its `[controller]` config key.
    pub fn key(self) -> &'static str {
        match self {
            Self::Lambda => "lambda",
            Self::K => "k",
            Self::Boundary => "boundary",
            Self::Exponent => "exponent",
            Self::Zeta => "zeta",
            Self::ModelMass => "model_mass_kg",
            Self::ModelViscousFriction => "model_viscous_friction_ns_per_m",
            Self::ModelCoulombFriction => "model_coulomb_friction_n",
        }
    }

    /// Its unit for `scheme` (only `k`'s depends on it); `""` for the dimensionless exponent.
    pub fn unit(self, scheme: Scheme) -> &'static str {
        match (self, scheme) {
            (Self::Lambda, _) => "1/s",
            (Self::K, Scheme::Smc1 | Scheme::Psmc | Scheme::Pid | Scheme::Pva) => "N",
            (Self::K, Scheme::Smc2) => "(m/s^2)/(m/s)^a",
            (Self::K, Scheme::Smc3 | Scheme::Dsmc) => "1/s",
            (Self::Boundary, _) => "m/s",
            (Self::Exponent, _) => "",
            (Self::Zeta, _) => "m/s^2",
            (Self::ModelMass, _) => "kg",
            (Self::ModelViscousFriction, _) => "N s/m",
            (Self::ModelCoulombFriction, _) => "N",
        }
    }

    /// Whether `scheme` uses it (the exponent only scheme 2 and `dsmc`, zeta only scheme 3 and
    /// `dsmc`).
    pub fn used_by(self, scheme: Scheme) -> bool {
        match self {
            Self::Exponent => matches!(scheme, Scheme::Smc2 | Scheme::Dsmc),
            Self::Zeta => matches!(scheme, Scheme::Smc3 | Scheme::Dsmc),
            _ => true,
        }
    }

    /// The values it accepts (the table of the module's documentation).
    pub fn accepted(self) -> ParameterRange {
        match self {
            Self::ModelViscousFriction | Self::ModelCoulombFriction => ParameterRange::NON_NEGATIVE,
            _ => ParameterRange::POSITIVE,
        }
    }

    /// Its value in `gains` (`None` for a model parameter).
    pub fn of_gains(self, gains: &SlidingModeGains) -> Option<f64> {
        match self {
            Self::Lambda => Some(gains.lambda),
            Self::K => Some(gains.k),
            Self::Boundary => Some(gains.boundary),
            Self::Exponent => Some(gains.exponent),
            Self::Zeta => Some(gains.zeta),
            _ => None,
        }
    }

    /// Its value in `model` (`None` for a gain).
    pub fn of_model(self, model: &LawModel) -> Option<f64> {
        match self {
            Self::ModelMass => Some(model.mass_kg),
            Self::ModelViscousFriction => Some(model.viscous_friction_ns_per_m),
            Self::ModelCoulombFriction => Some(model.coulomb_friction_n),
            _ => None,
        }
    }

    /// `Ok` if `value` is accepted, else the error naming it (with its unit for `scheme`).
    pub fn check(self, value: f64, scheme: Scheme) -> Result<(), ParameterError> {
        let accepted = self.accepted();
        if accepted.contains(value) {
            Ok(())
        } else {
            Err(ParameterError {
                parameter: self,
                value,
                accepted,
                unit: self.unit(scheme),
            })
        }
    }
}

impl fmt::Display for LawParameter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.key())
    }
}

/// A range of accepted values: finite numbers between two bounds (`Unbounded` for none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParameterRange {
    /// Lower bound.
    pub low: Bound<f64>,
    /// Upper bound.
    pub high: Bound<f64>,
}

impl ParameterRange {
    /// Finite and > 0.
    pub const POSITIVE: Self = Self {
        low: Bound::Excluded(0.0),
        high: Bound::Unbounded,
    };

    /// Finite and >= 0.
    pub const NON_NEGATIVE: Self = Self {
        low: Bound::Included(0.0),
        high: Bound::Unbounded,
    };

    /// `[low, high]`.
    pub const fn closed(low: f64, high: f64) -> Self {
        Self {
            low: Bound::Included(low),
            high: Bound::Included(high),
        }
    }

    /// Whether `value` is finite and within the bounds.
    pub fn contains(&self, value: f64) -> bool {
        let above = match self.low {
            Bound::Included(low) => value >= low,
            Bound::Excluded(low) => value > low,
            Bound::Unbounded => true,
        };
        let below = match self.high {
            Bound::Included(high) => value <= high,
            Bound::Excluded(high) => value < high,
            Bound::Unbounded => true,
        };
        value.is_finite() && above && below
    }

    /// Whether every value of `self` is in `other` (a search range inside the accepted one).
    pub fn is_within(&self, other: &ParameterRange) -> bool {
        let low_ok = match (self.low, other.low) {
            (_, Bound::Unbounded) => true,
            (Bound::Unbounded, _) => false,
            (Bound::Included(a), Bound::Included(b)) => a >= b,
            (Bound::Included(a), Bound::Excluded(b)) => a > b,
            (Bound::Excluded(a), Bound::Included(b) | Bound::Excluded(b)) => a >= b,
        };
        let high_ok = match (self.high, other.high) {
            (_, Bound::Unbounded) => true,
            (Bound::Unbounded, _) => false,
            (Bound::Included(a), Bound::Included(b)) => a <= b,
            (Bound::Included(a), Bound::Excluded(b)) => a < b,
            (Bound::Excluded(a), Bound::Included(b) | Bound::Excluded(b)) => a <= b,
        };
        low_ok && high_ok
    }

    /// The finite end points, `(low, high)`, where both bounds are finite (excluded or not).
    pub fn finite_ends(&self) -> Option<(f64, f64)> {
        let end = |b: Bound<f64>| match b {
            Bound::Included(v) | Bound::Excluded(v) if v.is_finite() => Some(v),
            _ => None,
        };
        Some((end(self.low)?, end(self.high)?))
    }

    /// `value` clamped into a closed range (`None` if either bound is not included).
    pub fn clamp(&self, value: f64) -> Option<f64> {
        match (self.low, self.high) {
            (Bound::Included(low), Bound::Included(high)) if low <= high => {
                Some(value.clamp(low, high))
            }
            _ => None,
        }
    }
}

impl fmt::Display for ParameterRange {
    /// `a finite number > 0`, `a finite number in [2, 60]`, ...
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a finite number")?;
        match (self.low, self.high) {
            (Bound::Unbounded, Bound::Unbounded) => Ok(()),
            (Bound::Included(low), Bound::Unbounded) => write!(f, " >= {low}"),
            (Bound::Excluded(low), Bound::Unbounded) => write!(f, " > {low}"),
            (Bound::Unbounded, Bound::Included(high)) => write!(f, " <= {high}"),
            (Bound::Unbounded, Bound::Excluded(high)) => write!(f, " < {high}"),
            (
                Bound::Included(low) | Bound::Excluded(low),
                Bound::Included(high) | Bound::Excluded(high),
            ) => {
                let open = if matches!(self.low, Bound::Included(_)) {
                    '['
                } else {
                    '('
                };
                let close = if matches!(self.high, Bound::Included(_)) {
                    ']'
                } else {
                    ')'
                };
                write!(f, " in {open}{low}, {high}{close}")
            }
        }
    }
}

/// A law parameter outside the values it accepts: which, its value, what it accepts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParameterError {
    /// The parameter.
    pub parameter: LawParameter,
    /// Its value.
    pub value: f64,
    /// What it accepts.
    pub accepted: ParameterRange,
    /// Its unit (`""` for none).
    pub unit: &'static str,
}

impl fmt::Display for ParameterError {
    /// `` `k` = -1 is not accepted: a finite number > 0 (N) ``
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "`{}` = {} is not accepted: {}",
            self.parameter, self.value, self.accepted
        )?;
        if !self.unit.is_empty() {
            write!(f, " ({})", self.unit)?;
        }
        Ok(())
    }
}

impl core::error::Error for ParameterError {}

impl SlidingModeGains {
    /// Checks the gains `scheme` uses (in the order lambda, k, boundary, then scheme 2's
    /// exponent or scheme 3's zeta); the first outside its accepted range is the error.
    pub fn validate(&self, scheme: Scheme) -> Result<(), ParameterError> {
        for parameter in LawParameter::GAINS {
            if parameter.used_by(scheme) {
                let value = parameter.of_gains(self).unwrap_or(f64::NAN);
                parameter.check(value, scheme)?;
            }
        }
        Ok(())
    }

    /// Checks all five gains, also those `scheme` does not use (for a board, whose scheme may
    /// change after its gains are set). `scheme` only chooses the unit of `k` in the error.
    pub fn validate_every_gain(&self, scheme: Scheme) -> Result<(), ParameterError> {
        for parameter in LawParameter::GAINS {
            let value = parameter.of_gains(self).unwrap_or(f64::NAN);
            parameter.check(value, scheme)?;
        }
        Ok(())
    }
}

impl LawModel {
    /// Checks the model: mass, then viscous, then Coulomb friction.
    pub fn validate(&self) -> Result<(), ParameterError> {
        for parameter in LawParameter::MODEL {
            let value = parameter.of_model(self).unwrap_or(f64::NAN);
            parameter.check(value, Scheme::Smc1)?;
        }
        Ok(())
    }
}

impl SlidingModeLaw {
    /// Checks the gains its scheme uses, then its model ([`SlidingModeGains::validate`],
    /// [`LawModel::validate`]).
    pub fn validate_parameters(&self) -> Result<(), ParameterError> {
        self.gains.validate(self.scheme)?;
        self.model.validate()
    }

    /// The same check as [`SlidingModeLaw::validate_parameters`], with the older error that
    /// names only the parameter (kept while the config still matches on it).
    pub fn validate(&self) -> Result<(), LawParameterError> {
        self.validate_parameters()
            .map_err(|e| LawParameterError::from(e.parameter))
    }
}

/// Why a set of gains or a model cannot be used: the parameter only. [`ParameterError`] also
/// carries the value and the accepted range; this one remains for the config's match on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawParameterError {
    /// `lambda` must be finite and > 0 (eq. 4.4).
    Lambda,
    /// `k` must be finite and > 0.
    Gain,
    /// `boundary` must be finite and > 0.
    Boundary,
    /// `exponent` must be finite and > 0 (scheme 2).
    Exponent,
    /// `zeta` must be finite and > 0 (scheme 3).
    Zeta,
    /// The model mass must be finite and > 0.
    ModelMass,
    /// The model friction must be finite and >= 0.
    ModelFriction,
}

impl LawParameterError {
    /// The config key at fault and what it accepts.
    pub fn describe(self) -> (&'static str, &'static str) {
        match self {
            Self::Lambda => ("lambda", "a finite number > 0 (1/s)"),
            Self::Gain => ("k", "a finite number > 0"),
            Self::Boundary => ("boundary", "a finite number > 0 (m/s)"),
            Self::Exponent => ("exponent", "a finite number > 0"),
            Self::Zeta => ("zeta", "a finite number > 0 (m/s^2)"),
            Self::ModelMass => ("model_mass_kg", "a finite number > 0 (kg)"),
            Self::ModelFriction => (
                "model_viscous_friction_ns_per_m / model_coulomb_friction_n",
                "finite numbers >= 0",
            ),
        }
    }
}

impl From<LawParameter> for LawParameterError {
    fn from(parameter: LawParameter) -> Self {
        match parameter {
            LawParameter::Lambda => Self::Lambda,
            LawParameter::K => Self::Gain,
            LawParameter::Boundary => Self::Boundary,
            LawParameter::Exponent => Self::Exponent,
            LawParameter::Zeta => Self::Zeta,
            LawParameter::ModelMass => Self::ModelMass,
            LawParameter::ModelViscousFriction | LawParameter::ModelCoulombFriction => {
                Self::ModelFriction
            }
        }
    }
}

impl fmt::Display for LawParameterError {
    /// `` `lambda`: a finite number > 0 (1/s) ``
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (key, accepted) = self.describe();
        write!(f, "`{key}` must be {accepted}")
    }
}

impl core::error::Error for LawParameterError {}

impl From<ParameterError> for LawParameterError {
    fn from(error: ParameterError) -> Self {
        error.parameter.into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::GainPreset;
    extern crate std;
    use std::string::ToString;

    fn thesis(scheme: Scheme) -> SlidingModeLaw {
        SlidingModeLaw::new(scheme, GainPreset::Table4_1.gains(scheme), LawModel::THESIS)
    }

    #[test]
    fn the_presets_are_accepted() {
        for preset in GainPreset::ALL {
            for scheme in Scheme::ALL {
                let law = SlidingModeLaw::new(scheme, preset.gains(scheme), LawModel::THESIS);
                assert_eq!(law.validate_parameters(), Ok(()));
                assert_eq!(preset.gains(scheme).validate_every_gain(scheme), Ok(()));
            }
        }
    }

    /// The error names the parameter, its value and the accepted range; its text says all three
    /// with the unit of the scheme.
    #[test]
    fn the_error_names_the_gain_its_value_and_the_range() {
        let mut law = thesis(Scheme::Smc1);
        law.gains.k = -1.5;
        let error = law.validate_parameters().unwrap_err();
        assert_eq!(error.parameter, LawParameter::K);
        assert_eq!(error.value, -1.5);
        assert_eq!(error.accepted, ParameterRange::POSITIVE);
        assert_eq!(
            error.to_string(),
            "`k` = -1.5 is not accepted: a finite number > 0 (N)"
        );
        law.scheme = Scheme::Smc3;
        assert_eq!(
            law.validate_parameters().unwrap_err().to_string(),
            "`k` = -1.5 is not accepted: a finite number > 0 (1/s)"
        );
        let mut model = LawModel::THESIS;
        model.coulomb_friction_n = f64::NAN;
        let error = model.validate().unwrap_err();
        assert_eq!(error.parameter, LawParameter::ModelCoulombFriction);
        assert_eq!(
            error.to_string(),
            "`model_coulomb_friction_n` = NaN is not accepted: a finite number >= 0 (N)"
        );
    }

    /// Each gain and model value at the edge of its range: 0 is refused where > 0 is asked for
    /// and accepted where >= 0 is; infinities and NaN are refused everywhere.
    #[test]
    fn edges_of_each_range() {
        for parameter in LawParameter::GAINS.into_iter().chain(LawParameter::MODEL) {
            let accepted = parameter.accepted();
            let zero_ok = parameter == LawParameter::ModelViscousFriction
                || parameter == LawParameter::ModelCoulombFriction;
            assert_eq!(accepted.contains(0.0), zero_ok, "{parameter}");
            assert!(
                accepted.contains(1e-300) && accepted.contains(1e300),
                "{parameter}"
            );
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1e-300] {
                assert!(!accepted.contains(bad), "{parameter} {bad}");
                assert!(parameter.check(bad, Scheme::Smc2).is_err());
            }
        }
    }

    /// A scheme is not refused for a gain it does not use; a board checking every gain is.
    #[test]
    fn unused_gains_are_checked_only_when_asked() {
        let mut gains = GainPreset::Table4_1.gains(Scheme::Smc1);
        gains.exponent = 0.0;
        gains.zeta = -3.0;
        assert_eq!(gains.validate(Scheme::Smc1), Ok(()));
        assert_eq!(
            gains.validate(Scheme::Smc2).unwrap_err().parameter,
            LawParameter::Exponent
        );
        assert_eq!(
            gains.validate(Scheme::Smc3).unwrap_err().parameter,
            LawParameter::Zeta
        );
        assert_eq!(
            gains
                .validate_every_gain(Scheme::Smc1)
                .unwrap_err()
                .parameter,
            LawParameter::Exponent
        );
    }

    /// The order of the checks: the first bad parameter is named.
    #[test]
    fn the_first_bad_parameter_is_named() {
        let mut law = thesis(Scheme::Smc3);
        law.gains.boundary = 0.0;
        law.gains.zeta = 0.0;
        law.model.mass_kg = 0.0;
        assert_eq!(
            law.validate_parameters().unwrap_err().parameter,
            LawParameter::Boundary
        );
        assert_eq!(law.validate(), Err(LawParameterError::Boundary));
        law.gains.boundary = 0.01;
        assert_eq!(law.validate(), Err(LawParameterError::Zeta));
        law.gains.zeta = 1.0;
        assert_eq!(law.validate(), Err(LawParameterError::ModelMass));
        law.model.mass_kg = 1.0;
        law.model.viscous_friction_ns_per_m = -1.0;
        assert_eq!(law.validate(), Err(LawParameterError::ModelFriction));
        assert!(
            law.validate()
                .unwrap_err()
                .to_string()
                .contains("finite numbers >= 0")
        );
    }

    #[test]
    fn ranges_nest_and_print() {
        let search = ParameterRange::closed(2.0, 60.0);
        assert!(search.is_within(&ParameterRange::POSITIVE));
        assert!(!ParameterRange::closed(0.0, 1.0).is_within(&ParameterRange::POSITIVE));
        assert!(ParameterRange::closed(0.0, 1.0).is_within(&ParameterRange::NON_NEGATIVE));
        assert!(!ParameterRange::POSITIVE.is_within(&search));
        assert!(ParameterRange::POSITIVE.is_within(&ParameterRange::NON_NEGATIVE));
        let half_open = ParameterRange {
            low: Bound::Excluded(0.0),
            high: Bound::Excluded(1.0),
        };
        assert!(half_open.is_within(&ParameterRange::closed(0.0, 1.0)));
        assert!(!ParameterRange::closed(0.0, 1.0).is_within(&half_open));
        assert_eq!(search.to_string(), "a finite number in [2, 60]");
        assert_eq!(half_open.to_string(), "a finite number in (0, 1)");
        assert_eq!(ParameterRange::POSITIVE.to_string(), "a finite number > 0");
        assert_eq!(search.clamp(0.10000000000000002), Some(2.0));
        assert_eq!(search.clamp(61.0), Some(60.0));
        assert_eq!(ParameterRange::POSITIVE.clamp(1.0), None);
        assert_eq!(search.finite_ends(), Some((2.0, 60.0)));
        assert_eq!(ParameterRange::POSITIVE.finite_ends(), None);
    }
}
