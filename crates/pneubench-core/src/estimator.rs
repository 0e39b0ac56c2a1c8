//! Velocity from encoder position, once per control period.
//!
//! - [`VelocityEstimator::Difference`]: the one-period backward difference the thesis implies
//!   (section 5.1: the board reads the encoder each 1 ms loop):
//!   `v_k = (x_k - x_{k-1}) / T`. With 2000 counts/in and T = 1 ms one count is 12.7 mm/s.
//! - [`VelocityEstimator::Filtered`]: the same difference through a first-order low-pass,
//!   `v_k = v_{k-1} + alpha (d_k - v_{k-1})`, `alpha = 1 - exp(-2 pi f_c T)`: the exact
//!   discretisation of `1 / (s / (2 pi f_c) + 1)` for a difference held over the period.
//! - [`VelocityEstimator::Levant`]: Levant's robust exact differentiator of second order
//!   ([`Differentiator`]): velocity and acceleration of the quantized position, exact for a
//!   signal whose acceleration is Lipschitz with constant `L` in the absence of noise, within
//!   a bound that grows as `L^{1/3} eps^{2/3}` with the quantization `eps`.
//! - [`VelocityEstimator::Observer`]: the model-based observer of the board's
//!   [`crate::predictor::Predictor`], extended with a lumped disturbance force: position,
//!   velocity and disturbance from the encoder and the force the law commanded through the
//!   valve's dead time and lag (the observer lives in the predictor, which holds the command
//!   queue and the lag; see [`crate::predictor`] and [`crate::board`]). Alone, outside the
//!   board loop, [`VelocityEstimator::update`] gives it the backward difference.
//! - [`VelocityEstimator::EdgeTiming`]: the M/T method on the times of the encoder's count
//!   edges that a capture timer latches ([`crate::edge_timing`]): counts moved over the time
//!   between edges, exact boundary positions, within one timer period per edge. The board
//!   loop reads the capture from its encoder ([`crate::board::Encoder::read_edge_capture`]);
//!   alone, or from an encoder without the timer, it is the backward difference.
//!
//! The first call has no previous sample and returns 0 (the rig starts at rest).
//!
//! # The differentiator
//!
//! Levant's arbitrary-order robust exact differentiator (A. Levant, "Higher-order sliding
//! modes, differentiation and output-feedback control", Int. J. Control 76(9/10), 2003,
//! pp. 924-941; the first-order one: A. Levant, "Robust exact differentiation via sliding mode
//! technique", Automatica 34(3), 1998, pp. 379-384), of order n = 2, on the position `f`:
//!
//! ```text
//! z0' = v0,  v0 = -lambda2 L^{1/3} |z0 - f|^{2/3} sign(z0 - f) + z1
//! z1' = v1,  v1 = -lambda1 L^{1/2} |z1 - v0|^{1/2} sign(z1 - v0) + z2
//! z2' = -lambda0 L sign(z2 - v1)
//! ```
//!
//! with the parameters of Levant (2003), `lambda0 = 1.1`, `lambda1 = 1.5`, `lambda2 = 2`, and
//! `L >= sup |f'''|` (the Lipschitz constant of the acceleration), m/s^3. `z0` estimates `f`,
//! `z1` the velocity `f'`, `z2` the acceleration `f''`. Sampled at the control period `T` it
//! is discretised as Livne and Levant propose (M. Livne, A. Levant, "Proper discretization of
//! homogeneity-based differentiators", Automatica 50(8), 2014, pp. 2007-2014): one explicit
//! step with the Taylor term of the highest derivative in the position,
//!
//! ```text
//! z0_{k+1} = z0_k + T v0_k + T^2 / 2 z2_k
//! z1_{k+1} = z1_k + T v1_k
//! z2_{k+1} = z2_k - T lambda0 L sign(z2_k - v1_k)
//! ```
//!
//! which keeps the continuous differentiator's asymptotic accuracy (the plain Euler step
//! loses it). [`Differentiator::update`] takes the sample `f_k` and returns `z1_{k+1}`.
//!
//! **Accuracy.** With the input known within `eps` (`|f_k - f(t_k)| <= eps`) and the sample
//! step `T`, Levant (2003, Theorem 5) bounds, after a finite transient,
//! `|z_i - f^(i)| <= mu_i L^{i/3} eps^{(3-i)/3} + nu_i L T^{3-i}`, constants depending on the
//! lambdas only (the paper proves their existence without values). An encoder of count `q`
//! rounds down: its reading is the true position less `q/2`, within `eps = q/2`; a constant
//! offset does not reach the derivatives. For the chapter 5 rig (`q` = 12.7 um, `eps` = 6.35
//! um, `T` = 1 ms) the quantization term dominates for `L` up to `eps / T^3` = 6350 m/s^3.
//! This crate states the constants it holds its tests to (measured on quantized ramps of 1
//! and 50 mm/s and sines of 2 Hz, 10 mm and 0.05 Hz, 25.4 mm, after 1 s, for `L` from 100
//! to 10 000 m/s^3, not Levant's): **`|z1 - f'| <= 3 L^{1/3} eps^{2/3} + 5 L T^2`**. At
//! `L` = 100 m/s^3 that is 5.3 mm/s (3.8 observed), at 1000 m/s^3 15 mm/s (10.5 observed).
//! The one-period difference has an error of up to one count per period, `q / T` = 12.7
//! mm/s, whatever the signal; the differentiator's shrinks with `L`, at the price of a slower
//! transient when the real `|f'''|` exceeds `L` (then it is not exact, and lags).

use crate::control::{MeasuredState, sign};
use crate::edge_timing::EdgeTimer;

/// Levant's parameters for the second-order differentiator (2003): `lambda0`, `lambda1`,
/// `lambda2`.
pub const LEVANT_LAMBDAS: [f64; 3] = [1.1, 1.5, 2.0];

/// Default Lipschitz constant `L` of the acceleration the differentiator assumes, m/s^3.
pub const DEFAULT_LIPSCHITZ_M_PER_S3: f64 = 1000.0;

/// Levant's second-order robust exact differentiator (module documentation), with its state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Differentiator {
    /// Control period T, s.
    pub period_s: f64,
    /// Lipschitz constant `L` of the acceleration, m/s^3.
    pub lipschitz_m_per_s3: f64,
    /// `z0, z1, z2`: position (m), velocity (m/s), acceleration (m/s^2).
    pub z: [f64; 3],
    /// Whether a first sample has been taken.
    pub initialised: bool,
}

impl Differentiator {
    /// A differentiator at a period with a Lipschitz constant.
    pub fn new(period_s: f64, lipschitz_m_per_s3: f64) -> Self {
        Self {
            period_s,
            lipschitz_m_per_s3,
            z: [0.0; 3],
            initialised: false,
        }
    }

    /// Takes the sample `f_k` (m) and returns the estimate at the next sample: position,
    /// velocity. The first sample starts it at rest there. Non-finite samples leave the state
    /// as it was.
    pub fn update(&mut self, position_m: f64) -> MeasuredState {
        if !position_m.is_finite() {
            return self.estimate();
        }
        if !self.initialised {
            self.z = [position_m, 0.0, 0.0];
            self.initialised = true;
            return self.estimate();
        }
        let [l0, l1, l2] = LEVANT_LAMBDAS;
        let l = self.lipschitz_m_per_s3;
        let t = self.period_s;
        let [z0, z1, z2] = self.z;
        let e0 = z0 - position_m;
        let v0 = -l2 * libm::cbrt(l) * libm::pow(libm::fabs(e0), 2.0 / 3.0) * sign(e0) + z1;
        let e1 = z1 - v0;
        let v1 = -l1 * libm::sqrt(l) * libm::sqrt(libm::fabs(e1)) * sign(e1) + z2;
        let v2 = -l0 * l * sign(z2 - v1);
        self.z = [z0 + t * v0 + 0.5 * t * t * z2, z1 + t * v1, z2 + t * v2];
        self.estimate()
    }

    /// The estimate: position `z0`, m, and velocity `z1`, m/s.
    pub fn estimate(&self) -> MeasuredState {
        MeasuredState {
            position_m: self.z[0],
            velocity_mps: self.z[1],
        }
    }

    /// The acceleration estimate `z2`, m/s^2.
    pub fn acceleration_mps2(&self) -> f64 {
        self.z[2]
    }

    /// Forgets the state.
    pub fn reset(&mut self) {
        self.z = [0.0; 3];
        self.initialised = false;
    }
}

/// A velocity estimator with its state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VelocityEstimator {
    /// One-period backward difference.
    Difference {
        /// Control period T, s.
        period_s: f64,
        /// The previous position, m (`None` before the first sample).
        previous_m: Option<f64>,
    },
    /// Backward difference through a first-order low-pass.
    Filtered {
        /// Control period T, s.
        period_s: f64,
        /// Low-pass gain `alpha = 1 - exp(-2 pi f_c T)`.
        alpha: f64,
        /// The previous position, m.
        previous_m: Option<f64>,
        /// The filtered velocity, m/s.
        velocity_mps: f64,
    },
    /// Levant's second-order robust exact differentiator.
    Levant(Differentiator),
    /// The board's model-based observer with a disturbance state (in the board's predictor);
    /// alone, the backward difference.
    Observer {
        /// Control period T, s.
        period_s: f64,
        /// Observer bandwidth w, rad/s.
        bandwidth_rad_s: f64,
        /// The previous position, m (for the difference given alone).
        previous_m: Option<f64>,
    },
    /// The M/T method on the encoder's edge times ([`crate::edge_timing`]).
    EdgeTiming(EdgeTimer),
}

impl VelocityEstimator {
    /// A backward difference over `period_s`.
    pub fn difference(period_s: f64) -> Self {
        Self::Difference {
            period_s,
            previous_m: None,
        }
    }

    /// A filtered backward difference with cut-off `cutoff_hz`.
    pub fn filtered(period_s: f64, cutoff_hz: f64) -> Self {
        let alpha = 1.0 - libm::exp(-2.0 * core::f64::consts::PI * cutoff_hz * period_s);
        Self::Filtered {
            period_s,
            alpha,
            previous_m: None,
            velocity_mps: 0.0,
        }
    }

    /// Levant's differentiator with Lipschitz constant `lipschitz_m_per_s3`.
    pub fn levant(period_s: f64, lipschitz_m_per_s3: f64) -> Self {
        Self::Levant(Differentiator::new(period_s, lipschitz_m_per_s3))
    }

    /// The board's model-based observer of bandwidth `bandwidth_rad_s`.
    pub fn observer(period_s: f64, bandwidth_rad_s: f64) -> Self {
        Self::Observer {
            period_s,
            bandwidth_rad_s,
            previous_m: None,
        }
    }

    /// The edge-timing (M/T) estimator, rest after `timeout_s` without an edge.
    pub fn edge_timing(period_s: f64, timeout_s: f64) -> Self {
        Self::EdgeTiming(EdgeTimer::new(period_s, timeout_s))
    }

    /// Takes this period's position and returns the velocity estimate, m/s.
    pub fn update(&mut self, position_m: f64) -> f64 {
        match self {
            Self::EdgeTiming(e) => e.update(position_m, 0.0, None).velocity_mps,
            Self::Levant(d) => d.update(position_m).velocity_mps,
            Self::Difference {
                period_s,
                previous_m,
            }
            | Self::Observer {
                period_s,
                previous_m,
                ..
            } => {
                let velocity = previous_m.map_or(0.0, |p| (position_m - p) / *period_s);
                *previous_m = Some(position_m);
                velocity
            }
            Self::Filtered {
                period_s,
                alpha,
                previous_m,
                velocity_mps,
            } => {
                let raw = previous_m.map_or(0.0, |p| (position_m - p) / *period_s);
                *previous_m = Some(position_m);
                *velocity_mps += *alpha * (raw - *velocity_mps);
                *velocity_mps
            }
        }
    }

    /// Forgets the history (as at power-up).
    pub fn reset(&mut self) {
        match self {
            Self::Levant(d) => d.reset(),
            Self::EdgeTiming(e) => e.reset(),
            Self::Difference { previous_m, .. } | Self::Observer { previous_m, .. } => {
                *previous_m = None
            }
            Self::Filtered {
                previous_m,
                velocity_mps,
                ..
            } => {
                *previous_m = None;
                *velocity_mps = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn difference_of_a_ramp_is_its_slope() {
        let mut estimator = VelocityEstimator::difference(0.001);
        assert_eq!(estimator.update(0.0), 0.0);
        for k in 1..10 {
            let v = estimator.update(0.02 * k as f64 * 0.001);
            assert!((v - 0.02).abs() < 1e-12);
        }
    }

    /// One encoder count (0.0127 mm) over 1 ms is 12.7 mm/s: SPEC-NOTES section 4.
    #[test]
    fn one_count_per_period_is_12_7_mm_per_s() {
        let mut estimator = VelocityEstimator::difference(0.001);
        estimator.update(0.0);
        assert!((estimator.update(0.0254 / 2000.0) - 0.0127).abs() < 1e-12);
    }

    #[test]
    fn filtered_converges_to_the_slope_and_resets() {
        let mut estimator = VelocityEstimator::filtered(0.001, 50.0);
        let mut v = 0.0;
        for k in 0..1000 {
            v = estimator.update(0.01 * k as f64 * 0.001);
        }
        assert!((v - 0.01).abs() < 1e-9);
        estimator.reset();
        assert_eq!(estimator.update(5.0), 0.0);
    }

    const COUNT_M: f64 = 0.0254 / 2000.0;

    /// The encoder's reading of a true position: the count below it.
    fn quantized(x: f64) -> f64 {
        libm::floor(x / COUNT_M) * COUNT_M
    }

    type Signal = (fn(f64) -> f64, fn(f64) -> f64);

    fn signals() -> [(&'static str, Signal); 3] {
        use core::f64::consts::PI;
        [
            ("ramp 1 mm/s", (|t| 0.01 + 0.001 * t, |_| 0.001)),
            ("ramp 50 mm/s", (|t| 0.01 + 0.05 * t, |_| 0.05)),
            (
                "sine 2 Hz, 10 mm",
                (
                    |t| 0.05 + 0.01 * libm::sin(4.0 * PI * t),
                    |t| 0.04 * PI * libm::cos(4.0 * PI * t),
                ),
            ),
        ]
    }

    /// The largest velocity error from 1 s to 5 s of a differentiator on a signal.
    fn worst_error(l: f64, (f, df): Signal, quantize: bool) -> f64 {
        let t = 1e-3;
        let mut d = Differentiator::new(t, l);
        let mut worst = 0.0f64;
        for k in 0..5000 {
            let tk = k as f64 * t;
            let x = if quantize { quantized(f(tk)) } else { f(tk) };
            let v = d.update(x).velocity_mps;
            if k >= 1000 {
                worst = worst.max((v - df(tk)).abs());
            }
        }
        worst
    }

    /// On positions quantized to 2000 counts/in at 1 kHz the differentiator's velocity stays
    /// within the module's bound `3 L^{1/3} eps^{2/3} + 5 L T^2` (eps = half a count), and
    /// for `L` up to 1000 m/s^3 within the one-period difference's own error of one count
    /// per period; for small `L` well within it.
    #[test]
    fn differentiator_error_on_quantized_signals_is_within_its_bound() {
        let eps = COUNT_M / 2.0;
        let t = 1e-3;
        for l in [100.0, 1000.0, 10_000.0] {
            let bound = 3.0 * libm::cbrt(l) * libm::pow(eps, 2.0 / 3.0) + 5.0 * l * t * t;
            for (name, signal) in signals() {
                let worst = worst_error(l, signal, true);
                assert!(
                    worst <= bound,
                    "L {l}, {name}: {:.2} mm/s over the bound {:.2} mm/s",
                    worst * 1e3,
                    bound * 1e3
                );
                if l <= 1000.0 {
                    assert!(worst < COUNT_M / t, "L {l}, {name}: {worst}");
                }
                if l <= 100.0 {
                    assert!(worst < 0.4 * COUNT_M / t, "L {l}, {name}: {worst}");
                }
            }
        }
    }

    /// Without quantization only the sampling term is left: on a ramp (acceleration 0, so
    /// any `L` bounds its derivative) the error stays within `5 L T^2`, and well below the
    /// quantized signal's.
    #[test]
    fn differentiator_on_an_unquantized_ramp_has_only_the_sampling_error() {
        let (_, ramp) = signals()[1];
        for l in [100.0, 1000.0] {
            let exact = worst_error(l, ramp, false);
            assert!(exact <= 5.0 * l * 1e-6, "L {l}: {exact}");
            assert!(exact < 0.5 * worst_error(l, ramp, true), "L {l}: {exact}");
        }
    }

    /// The acceleration estimate of a quantized parabola (2 m/s^2) stays within the second
    /// derivative's bound of the same form, `2 L^{2/3} eps^{1/3} + 5 L T` (this crate's
    /// constants, measured as the velocity's).
    #[test]
    fn differentiator_acceleration_of_a_parabola() {
        let t = 1e-3;
        let l = 100.0;
        let mut d = Differentiator::new(t, l);
        let mut worst = 0.0f64;
        for k in 0..3000 {
            let tk = k as f64 * t;
            d.update(quantized(0.01 + tk * tk));
            if k >= 1000 {
                worst = worst.max((d.acceleration_mps2() - 2.0).abs());
            }
        }
        let bound = 2.0 * libm::pow(l, 2.0 / 3.0) * libm::cbrt(COUNT_M / 2.0) + 5.0 * l * t;
        assert!(worst <= bound, "{worst} over {bound}");
    }

    #[test]
    fn differentiator_resets_and_ignores_non_finite_samples() {
        let mut estimator = VelocityEstimator::levant(1e-3, 1000.0);
        for k in 0..100 {
            estimator.update(0.001 * k as f64 * 1e-3);
        }
        let before = estimator;
        estimator.update(f64::NAN);
        assert_eq!(estimator, before);
        estimator.reset();
        assert_eq!(estimator.update(0.5), 0.0);
    }
}
