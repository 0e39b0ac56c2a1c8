//! The thesis's three sliding-mode schemes (chapter 4), evaluated once per call.
//!
//! Error and sliding surface (eqs. 4.1, 4.2), with `x_d` the reference and `x` the measured
//! position:
//!
//! ```text
//! e = x_d - x,   e' = x_d' - x',   s = lambda e + e'
//! ```
//!
//! The laws use the rig model of eq. 3.8, `m x'' + mu_v x' + mu_c sign(x') = u`, with the
//! law's own `m`, `mu_v`, `mu_c` ([`LawModel`]), kept apart from the plant's so that model
//! error can be tested.
//!
//! - Scheme 1, eqs. 4.7 and 4.9, with the doubled switching term of eq. 4.10 removed
//!   (SPEC-NOTES erratum):
//!   `u = m (x_d'' + lambda x_d') + x' (mu_v - lambda m) + mu_c sign(x') + k sat(s / d)`
//! - Scheme 2, eq. 4.14 (reaching law eq. 4.11):
//!   `u = m [x_d'' + lambda x_d' - lambda x' + k |s|^a sat(s / d)] + mu_v x' + mu_c sign(x')`
//! - Scheme 3, eq. 4.18 (reaching law eq. 4.17):
//!   `u = m [x_d'' + lambda x_d' - lambda x' + k s + zeta sat(s / d)] + mu_v x' + mu_c sign(x')`
//!
//! - Predictor scheme (`psmc`, not in the thesis): scheme 1's law evaluated on the state
//!   predicted one valve dead time ahead ([`crate::predictor`]) against the reference one dead
//!   time ahead, for a dead time always in the loop (SPEC-NOTES section 3: the thesis's laws
//!   cannot tolerate even 2 ms of it). The law itself is stateless; the board loop keeps the
//!   predictor and hands the law the predicted state.
//!
//! - Linear baselines (`pid`, `pva`, not in the thesis): PID and PVA with model feedforward,
//!   stateful, evaluated by [`crate::linear::LinearController`] in the board loop (sampled
//!   mode only). [`SlidingModeLaw::update`] does not evaluate them: it returns `u = 0` with
//!   [`LawOutput::invalid_input`] set.
//!
//! - Discrete-time scheme (`dsmc`, not in the thesis): Gao's discrete reaching law on the
//!   sampled model with the valve lag, on the predicted state ([`crate::discrete`]); stateful
//!   through its predictor, evaluated by the board loop (sampled mode only), so
//!   [`SlidingModeLaw::update`] returns `u = 0` with [`LawOutput::invalid_input`] for it.
//!
//! `sign(0) = 0` and `sign(s) = +1` for `s > 0` (eq. 4.8 says 0 there: a typo).
//! `sat(y) = y` for `|y| < 1`, else `sign(y)` (eq. 4.9). Scheme 1's `k` is a force (N);
//! schemes 2 and 3 multiply their reaching law by `m`, so their `k` and `zeta` are
//! accelerations per unit of `s`. Gains are SI with `s` in m/s: only that reading reproduces
//! the thesis's curves.
//!
//! `u` is a force, N. The law neither clamps it nor panics: non-finite inputs give `u = 0`
//! with [`LawOutput::invalid_input`] set, and the signal chain decides what is reachable.

/// Which of the thesis's sliding-mode schemes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Scheme {
    /// Scheme 1: proportional switching, eqs. 4.7 to 4.10.
    Smc1,
    /// Scheme 2: power-rate reaching law, eqs. 4.11 to 4.14.
    Smc2,
    /// Scheme 3: exponential plus constant-rate reaching law, eqs. 4.15 to 4.18.
    Smc3,
    /// Predictor scheme (not in the thesis): scheme 1 on the state predicted one dead time
    /// ahead ([`crate::predictor`]).
    Psmc,
    /// Baseline PID with model feedforward ([`crate::linear`]).
    Pid,
    /// Baseline PVA (position, velocity, acceleration feedback) with model feedforward
    /// ([`crate::linear`]).
    Pva,
    /// Discrete-time sliding mode (not in the thesis): Gao's discrete reaching law on the
    /// sampled model with the valve lag, on the predicted state ([`crate::discrete`]).
    Dsmc,
}

impl Scheme {
    /// The thesis's three schemes, in its order.
    pub const ALL: [Scheme; 3] = [Scheme::Smc1, Scheme::Smc2, Scheme::Smc3];

    /// Every scheme: the thesis's three, then the ones added here.
    pub const EVERY: [Scheme; 7] = [
        Scheme::Smc1,
        Scheme::Smc2,
        Scheme::Smc3,
        Scheme::Psmc,
        Scheme::Pid,
        Scheme::Pva,
        Scheme::Dsmc,
    ];

    /// The config name: `smc1`, `smc2`, `smc3`, `psmc`, `pid`, `pva`, `dsmc`.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Smc1 => "smc1",
            Scheme::Smc2 => "smc2",
            Scheme::Smc3 => "smc3",
            Scheme::Psmc => "psmc",
            Scheme::Pid => "pid",
            Scheme::Pva => "pva",
            Scheme::Dsmc => "dsmc",
        }
    }

    /// The scheme of a config name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::EVERY.into_iter().find(|s| s.name() == name)
    }

    /// The wire number: the thesis's 1, 2, 3; 4 for the predictor scheme; 5 PID, 6 PVA; 7
    /// the discrete-time scheme.
    pub fn number(self) -> u8 {
        match self {
            Scheme::Smc1 => 1,
            Scheme::Smc2 => 2,
            Scheme::Smc3 => 3,
            Scheme::Psmc => 4,
            Scheme::Pid => 5,
            Scheme::Pva => 6,
            Scheme::Dsmc => 7,
        }
    }

    /// Whether it is a linear baseline, run by [`crate::linear::LinearController`].
    pub fn is_linear(self) -> bool {
        matches!(self, Scheme::Pid | Scheme::Pva)
    }

    /// Whether the board loop feeds the law the predicted state ([`crate::predictor`]).
    pub fn predicts(self) -> bool {
        matches!(self, Scheme::Psmc | Scheme::Dsmc)
    }

    /// Whether it is the discrete-time scheme, evaluated by [`crate::discrete::update`] in the
    /// board loop (sampled mode only).
    pub fn is_discrete(self) -> bool {
        self == Scheme::Dsmc
    }
}

/// Gains of one scheme. Unused fields are ignored by the schemes that do not use them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlidingModeGains {
    /// Slope of the sliding line `lambda`, 1/s.
    pub lambda: f64,
    /// Switching gain `k`: N for scheme 1; (m/s²) per (m/s)^a for scheme 2; 1/s for scheme 3.
    pub k: f64,
    /// Boundary-layer width `d` of `sat(s/d)`, m/s.
    pub boundary: f64,
    /// Exponent `a` of scheme 2.
    pub exponent: f64,
    /// Constant-rate term `zeta` of scheme 3, m/s².
    pub zeta: f64,
}

/// Named gain sets from the thesis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum GainPreset {
    /// Table 4.1: hand-tuned for point-to-point moves (chapters 4 and 5).
    #[cfg_attr(feature = "serde", serde(rename = "table_4_1"))]
    Table4_1,
    /// Table 5.13: re-tuned for the sine.
    #[cfg_attr(feature = "serde", serde(rename = "table_5_13"))]
    Table5_13,
    /// Table 4.1 with scheme 3's `k = 100`, `d = 0.015`, as used in the chapter 5 weight tests
    /// (section 5.2.1.3).
    #[cfg_attr(feature = "serde", serde(rename = "chapter_5_weights"))]
    Chapter5Weights,
}

impl GainPreset {
    /// All presets.
    pub const ALL: [GainPreset; 3] = [
        GainPreset::Table4_1,
        GainPreset::Table5_13,
        GainPreset::Chapter5Weights,
    ];

    /// The config name: `table_4_1`, `table_5_13`, `chapter_5_weights`.
    pub fn name(self) -> &'static str {
        match self {
            GainPreset::Table4_1 => "table_4_1",
            GainPreset::Table5_13 => "table_5_13",
            GainPreset::Chapter5Weights => "chapter_5_weights",
        }
    }

    /// The preset of a config name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The preset's gains for `scheme`.
    pub fn gains(self, scheme: Scheme) -> SlidingModeGains {
        let gains = |lambda, k, boundary, exponent, zeta| SlidingModeGains {
            lambda,
            k,
            boundary,
            exponent,
            zeta,
        };
        match (self, scheme) {
            (GainPreset::Table4_1, Scheme::Smc1) => gains(12.0, 32.0, 0.02, 0.1, 88.0),
            (GainPreset::Table4_1, Scheme::Smc2) => gains(16.0, 108.0, 0.01, 0.1, 88.0),
            (GainPreset::Table4_1, Scheme::Smc3) => gains(12.0, 110.0, 0.01, 0.1, 88.0),
            (GainPreset::Table5_13, Scheme::Smc1) => gains(8.5, 29.0, 0.013, 0.1, 75.0),
            (GainPreset::Table5_13, Scheme::Smc2) => gains(16.0, 112.0, 0.01, 0.1, 75.0),
            (GainPreset::Table5_13, Scheme::Smc3) => gains(12.0, 95.0, 0.01, 0.1, 75.0),
            (GainPreset::Chapter5Weights, Scheme::Smc3) => gains(12.0, 100.0, 0.015, 0.1, 88.0),
            // Not in the thesis: scheme 1's k on a predicted state with a slower sliding line
            // and a narrower boundary layer (stiction dead band 0.9 d / (k lambda) = 0.04 mm),
            // chosen on the always-on 30 ms dead-time rig so that loads up to 1 kg the law
            // does not know end without overshoot (tests/dead_time_laws.rs of pneubench-sim).
            (_, Scheme::Psmc) => gains(6.0, 32.0, 0.008, 0.1, 88.0),
            // The linear baselines take their gains from `crate::linear::LinearGains`; `lambda`
            // only scales the sliding variable they report (scheme 1's Table 4.1 values).
            (_, Scheme::Pid | Scheme::Pva) => gains(12.0, 32.0, 0.02, 0.1, 88.0),
            // Not in the thesis: the discrete-time scheme's surface bandwidth lambda, reaching
            // rate q (k), layer phi (boundary), damping ratio (exponent) and constant rate eps
            // (zeta), chosen on the always-on 30 ms dead-time rig (tests/dead_time_laws.rs of
            // pneubench-sim).
            (_, Scheme::Dsmc) => gains(
                DSMC_GAINS[0],
                DSMC_GAINS[1],
                DSMC_GAINS[2],
                DSMC_GAINS[3],
                DSMC_GAINS[4],
            ),
            (GainPreset::Chapter5Weights, other) => GainPreset::Table4_1.gains(other),
        }
    }
}

/// The discrete-time scheme's default gains: lambda 1/s, q 1/s, phi m/s, damping ratio,
/// eps m/s^2.
const DSMC_GAINS: [f64; 5] = [25.0, 100.0, 0.01, 2.8, 0.5];

/// What the law believes about the plant (eq. 3.8): mass, viscous and Coulomb friction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawModel {
    /// Moving mass m, kg. Thesis: 0.268 kg.
    pub mass_kg: f64,
    /// Viscous friction mu_v, N s/m. Thesis: 22.8 N s/m.
    pub viscous_friction_ns_per_m: f64,
    /// Coulomb friction mu_c, N. Thesis: 0.8 N.
    pub coulomb_friction_n: f64,
}

impl LawModel {
    /// The thesis's identified model (Table 4.1).
    pub const THESIS: Self = Self {
        mass_kg: 0.268,
        viscous_friction_ns_per_m: 22.8,
        coulomb_friction_n: 0.8,
    };
}

impl Default for LawModel {
    fn default() -> Self {
        Self::THESIS
    }
}

/// The state the law is fed: measured position and (estimated) velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeasuredState {
    /// Position x, m.
    pub position_m: f64,
    /// Velocity x', m/s.
    pub velocity_mps: f64,
}

/// One evaluation of a law.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LawOutput {
    /// Commanded force u, N (positive extends, driving chamber 1).
    pub force_n: f64,
    /// Sliding variable s = lambda e + e', m/s.
    pub sliding_variable: f64,
    /// Position error e = x_d - x, m.
    pub error_m: f64,
    /// The equivalent-control part of u, N.
    pub equivalent_force_n: f64,
    /// The switching (reaching) part of u, N.
    pub switching_force_n: f64,
    /// `|s| < d`: inside the boundary layer.
    pub in_boundary_layer: bool,
    /// An input was not finite; `force_n` is 0.
    pub invalid_input: bool,
}

/// A sliding-mode law: scheme, gains and the law's model of the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlidingModeLaw {
    /// Which scheme.
    pub scheme: Scheme,
    /// Its gains.
    pub gains: SlidingModeGains,
    /// What it believes about the plant.
    pub model: LawModel,
}

pub use crate::law_parameters::LawParameterError;

/// `sign(y)` with `sign(0) = 0`.
#[inline]
pub fn sign(y: f64) -> f64 {
    if y > 0.0 {
        1.0
    } else if y < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// `sat(y)`: `y` inside `[-1, 1]`, `sign(y)` outside (eq. 4.9).
#[inline]
pub fn sat(y: f64) -> f64 {
    y.clamp(-1.0, 1.0)
}

impl SlidingModeLaw {
    /// A law with the given scheme, gains and model.
    pub fn new(scheme: Scheme, gains: SlidingModeGains, model: LawModel) -> Self {
        Self {
            scheme,
            gains,
            model,
        }
    }

    /// Evaluates the law for a reference and a measured state.
    ///
    /// Scheme 2's `|s|^a` is [`crate::math::pow`] (the portable `libm` on every build of the
    /// workspace), so the board loop, the simulator and the firmware agree bit for bit.
    #[inline]
    pub fn update(
        &self,
        reference: &crate::trajectory::ReferenceState,
        measured: &MeasuredState,
    ) -> LawOutput {
        self.update_with_pow(reference, measured, crate::math::pow)
    }

    /// [`Self::update`] with scheme 2's `|s|^a` computed by `pow(|s|, a)`: for a host that
    /// wants the platform's `f64::powf` (continuous mode, whose runs no firmware reproduces)
    /// where the board loop keeps [`crate::math::pow`].
    #[inline]
    pub fn update_with_pow(
        &self,
        reference: &crate::trajectory::ReferenceState,
        measured: &MeasuredState,
        pow: impl Fn(f64, f64) -> f64,
    ) -> LawOutput {
        let inputs = [
            reference.position_m,
            reference.velocity_mps,
            reference.acceleration_mps2,
            measured.position_m,
            measured.velocity_mps,
        ];
        if inputs.iter().any(|v| !v.is_finite()) {
            return LawOutput {
                invalid_input: true,
                ..LawOutput::default()
            };
        }
        let SlidingModeGains {
            lambda,
            k,
            boundary,
            exponent,
            zeta,
        } = self.gains;
        let LawModel {
            mass_kg: m,
            viscous_friction_ns_per_m: mu_v,
            coulomb_friction_n: mu_c,
        } = self.model;
        let x_dot = measured.velocity_mps;
        let error_m = reference.position_m - measured.position_m; // eq. 4.1
        let error_rate = reference.velocity_mps - x_dot;
        let s = lambda * error_m + error_rate; // eq. 4.2
        let saturated = sat(s / boundary);

        // Equivalent control (the same in all three schemes, written as eq. 4.7 or 4.14).
        let equivalent_force_n = m
            * (reference.acceleration_mps2 + lambda * reference.velocity_mps - lambda * x_dot)
            + mu_v * x_dot
            + mu_c * sign(x_dot);
        let switching_force_n = match self.scheme {
            // Stateful: evaluated by the board loop's LinearController or the discrete-time
            // law on the predicted state, never here.
            Scheme::Pid | Scheme::Pva | Scheme::Dsmc => {
                return LawOutput {
                    sliding_variable: s,
                    error_m,
                    invalid_input: true,
                    ..LawOutput::default()
                };
            }
            Scheme::Smc1 | Scheme::Psmc => k * saturated, // eq. 4.9
            Scheme::Smc2 => m * k * pow(libm::fabs(s), exponent) * saturated, // eq. 4.14
            Scheme::Smc3 => m * (k * s + zeta * saturated), // eq. 4.18
        };
        let force_n = equivalent_force_n + switching_force_n;
        if !force_n.is_finite() {
            return LawOutput {
                sliding_variable: s,
                error_m,
                invalid_input: true,
                ..LawOutput::default()
            };
        }
        LawOutput {
            force_n,
            sliding_variable: s,
            error_m,
            equivalent_force_n,
            switching_force_n,
            in_boundary_layer: libm::fabs(s) < boundary,
            invalid_input: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::ReferenceState;

    fn law(scheme: Scheme) -> SlidingModeLaw {
        SlidingModeLaw::new(scheme, GainPreset::Table4_1.gains(scheme), LawModel::THESIS)
    }

    fn at_rest(error_m: f64) -> (ReferenceState, MeasuredState) {
        (
            ReferenceState {
                position_m: error_m,
                ..ReferenceState::default()
            },
            MeasuredState::default(),
        )
    }

    /// Eq. 4.10 with the erratum: far from the surface, at rest, scheme 1 pushes with k1.
    #[test]
    fn scheme_1_outside_the_band_pushes_with_k() {
        let (reference, measured) = at_rest(0.0381);
        let out = law(Scheme::Smc1).update(&reference, &measured);
        assert_eq!(out.force_n, 32.0);
        assert!((out.sliding_variable - 12.0 * 0.0381).abs() < 1e-15);
    }

    /// Each law imposes its reaching law on its own model (eq. 3.8 / 4.13): with
    /// `x'' = (u - mu_v x' - mu_c sign(x')) / m` and `s' = lambda (x_d' - x') + (x_d'' - x'')`,
    ///
    /// - scheme 1: `s' = -(k / m) sat(s / d)` (eq. 4.7 with eq. 4.9);
    /// - scheme 2: `s' = -k |s|^a sat(s / d)` (eq. 4.11);
    /// - scheme 3: `s' = -k s - zeta sat(s / d)` (eq. 4.17);
    ///
    /// so that `s s' < 0` off the surface. Checked over states inside and outside the boundary
    /// layer, on both sides, moving or not.
    #[test]
    fn each_law_imposes_its_reaching_law_on_its_model() {
        for scheme in Scheme::ALL {
            let law = law(scheme);
            let SlidingModeGains {
                lambda,
                k,
                boundary,
                exponent,
                zeta,
            } = law.gains;
            let LawModel {
                mass_kg: m,
                viscous_friction_ns_per_m: mu_v,
                coulomb_friction_n: mu_c,
            } = law.model;
            for (error, velocity, reference_velocity, reference_acceleration) in [
                (0.0381, 0.0, 0.0, 0.0),
                (-0.02, 0.1, 0.0, 0.0),
                (1e-4, -0.01, 0.02, 0.5),
                (-3e-4, 0.003, -0.01, -1.0),
                (0.005, -0.2, 0.1, 2.0),
            ] {
                let reference = ReferenceState {
                    position_m: 0.05,
                    velocity_mps: reference_velocity,
                    acceleration_mps2: reference_acceleration,
                };
                let measured = MeasuredState {
                    position_m: 0.05 - error,
                    velocity_mps: velocity,
                };
                let out = law.update(&reference, &measured);
                let acceleration = (out.force_n - mu_v * velocity - mu_c * sign(velocity)) / m;
                let s = out.sliding_variable;
                let s_rate = lambda * (reference_velocity - velocity) + reference_acceleration
                    - acceleration;
                let reaching = match scheme {
                    Scheme::Smc1 | Scheme::Psmc | Scheme::Pid | Scheme::Pva | Scheme::Dsmc => {
                        -(k / m) * sat(s / boundary)
                    }
                    Scheme::Smc2 => -k * libm::pow(libm::fabs(s), exponent) * sat(s / boundary),
                    Scheme::Smc3 => -k * s - zeta * sat(s / boundary),
                };
                assert!(
                    (s_rate - reaching).abs() < 1e-9 * (1.0 + reaching.abs()),
                    "{scheme:?} e = {error}: s' = {s_rate}, reaching law {reaching}"
                );
                assert!(s * s_rate < 0.0, "{scheme:?}: s s' >= 0");
            }
        }
    }

    /// On the sliding surface (s = 0) the switching term vanishes and u is the equivalent
    /// control, which makes s' = 0 on the law's own model (eq. 4.12 with eq. 4.13).
    #[test]
    fn equivalent_control_keeps_s_constant_on_the_model() {
        for scheme in Scheme::ALL {
            let law = law(scheme);
            let lambda = law.gains.lambda;
            let reference = ReferenceState {
                position_m: 0.02,
                velocity_mps: 0.01,
                acceleration_mps2: -0.3,
            };
            let velocity = 0.05;
            // Choose x so that s = lambda (x_d - x) + (x_d' - x') = 0.
            let position = reference.position_m + (reference.velocity_mps - velocity) / lambda;
            let measured = MeasuredState {
                position_m: position,
                velocity_mps: velocity,
            };
            let out = law.update(&reference, &measured);
            assert!(out.sliding_variable.abs() < 1e-15);
            let m = law.model;
            let x_ddot =
                (out.force_n - m.viscous_friction_ns_per_m * velocity - m.coulomb_friction_n)
                    / m.mass_kg;
            let s_dot = lambda * (reference.velocity_mps - velocity)
                + (reference.acceleration_mps2 - x_ddot);
            assert!(s_dot.abs() < 1e-12, "{scheme:?}: s' = {s_dot}");
        }
    }

    /// SPEC-NOTES section 4: the error below which the commanded force at rest falls under
    /// 0.9 N of static friction is about 0.047, 0.040, 0.031 mm for Table 4.1.
    #[test]
    fn stiction_dead_band_matches_spec_notes() {
        let expected_mm = [0.047, 0.040, 0.031];
        for (scheme, expected) in Scheme::ALL.into_iter().zip(expected_mm) {
            let law = law(scheme);
            let (mut lo, mut hi) = (0.0, 1e-3);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                let (reference, measured) = at_rest(mid);
                if law.update(&reference, &measured).force_n < 0.9 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let band_mm = lo * 1000.0;
            assert!(
                (band_mm - expected).abs() < 0.0015,
                "{scheme:?}: {band_mm} mm"
            );
        }
    }

    #[test]
    fn non_finite_input_gives_zero_force_and_a_flag() {
        let reference = ReferenceState {
            position_m: f64::NAN,
            ..ReferenceState::default()
        };
        for scheme in Scheme::ALL {
            let out = law(scheme).update(&reference, &MeasuredState::default());
            assert!(out.invalid_input);
            assert_eq!(out.force_n, 0.0);
        }
    }

    #[test]
    fn validation_names_the_bad_gain() {
        let mut bad = law(Scheme::Smc3);
        bad.gains.zeta = 0.0;
        assert_eq!(bad.validate(), Err(LawParameterError::Zeta));
        bad.gains.zeta = 1.0;
        bad.model.mass_kg = -1.0;
        assert_eq!(bad.validate(), Err(LawParameterError::ModelMass));
        assert!(law(Scheme::Smc1).validate().is_ok());
    }

    #[test]
    fn preset_names_round_trip() {
        for preset in GainPreset::ALL {
            assert_eq!(GainPreset::from_name(preset.name()), Some(preset));
        }
        for scheme in Scheme::EVERY {
            assert_eq!(Scheme::from_name(scheme.name()), Some(scheme));
        }
        assert_eq!(GainPreset::Chapter5Weights.gains(Scheme::Smc3).k, 100.0);
        assert_eq!(
            GainPreset::Chapter5Weights.gains(Scheme::Smc3).boundary,
            0.015
        );
    }
}
