//! Velocity from encoder position, once per control period.
//!
//! - [`VelocityEstimator::Difference`]: the one-period backward difference the thesis implies
//!   (section 5.1: the board reads the encoder each 1 ms loop):
//!   `v_k = (x_k - x_{k-1}) / T`. With 2000 counts/in and T = 1 ms one count is 12.7 mm/s.
//! - [`VelocityEstimator::Filtered`]: the same difference through a first-order low-pass,
//!   `v_k = v_{k-1} + alpha (d_k - v_{k-1})`, `alpha = 1 - exp(-2 pi f_c T)`: the exact
//!   discretisation of `1 / (s / (2 pi f_c) + 1)` for a difference held over the period.
//!
//! The first call has no previous sample and returns 0 (the rig starts at rest).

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

    /// Takes this period's position and returns the velocity estimate, m/s.
    pub fn update(&mut self, position_m: f64) -> f64 {
        match self {
            Self::Difference {
                period_s,
                previous_m,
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
            Self::Difference { previous_m, .. } => *previous_m = None,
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
}
