//! The few transcendental functions of the hot path, from the platform's math library where
//! `std` is available (feature `std`: `f64::powf`, `f64::exp`, `f64::ln`), from the portable
//! `libm` crate otherwise (the `no_std` build, the firmware).
//!
//! Both are accurate to under one unit in the last place; they may round a rare argument
//! differently, so a run is reproducible bit for bit within one build, and across builds with
//! the same feature set.
//!
//! No crate of the workspace turns `std` on: the simulator, the emulated board and the
//! firmware on the microcontroller then compute the laws with the same `libm` code, bit for
//! bit, on every platform (the platform's `powf` differs between C libraries), which the
//! processor-in-the-loop test and the golden digests rely on. The feature stays for a user
//! who wants the platform's speed and accepts that.

/// `x` to the power `y`.
#[inline]
pub fn pow(x: f64, y: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.powf(y)
    }
    #[cfg(not(feature = "std"))]
    {
        libm::pow(x, y)
    }
}

/// `e` to the power `x`.
#[inline]
pub fn exp(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.exp()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::exp(x)
    }
}

/// The natural logarithm.
#[inline]
pub fn ln(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.ln()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::log(x)
    }
}

#[cfg(test)]
mod tests {
    /// Either library agrees with the other to a few units in the last place.
    #[test]
    fn agrees_with_libm() {
        for &(x, y) in &[(0.5f64, 0.1f64), (1e-4, 0.9), (3.0, 2.5), (0.0123, 0.5)] {
            let (a, b) = (super::pow(x, y), libm::pow(x, y));
            assert!((a - b).abs() <= 4.0 * f64::EPSILON * b.abs(), "{x}^{y}");
            let (a, b) = (super::exp(-x * y), libm::exp(-x * y));
            assert!((a - b).abs() <= 4.0 * f64::EPSILON * b.abs());
            let (a, b) = (super::ln(x), libm::log(x));
            assert!((a - b).abs() <= 4.0 * f64::EPSILON * b.abs());
        }
    }
}
