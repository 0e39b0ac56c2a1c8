//! The few transcendental functions of the hot path, from the platform's math library where
//! `std` is available (feature `std`: `f64::powf`, `f64::exp`, `f64::ln`), from the portable
//! `libm` crate otherwise (the `no_std` build, the firmware).
//!
//! Both are accurate to under one unit in the last place; they may round a rare argument
//! differently, so a run is reproducible bit for bit within one build, and across builds with
//! the same feature set.
//!
//! No crate of the workspace turns `std` on, on purpose (decision restated in
//! `docs/PERFORMANCE.md`, "The platform's pow"): the simulator, the emulated board and the
//! firmware on the microcontroller then compute the laws with the same `libm` code, bit for
//! bit, on every platform (the platform's `powf` differs between C libraries, and from
//! `libm` in the last place for some arguments). Tests hold the project to it:
//! `crates/pneubench-cli/tests/pil.rs` (in CI) runs the firmware built for
//! thumbv7em-none-eabihf (no `std`: `libm`) in QEMU against `simulate` and requires the same
//! encoder count on all 2001 ticks and the valve voltages to 1 uV, and
//! `crates/pneubench-pil/tests/numeric.rs` requires its f64 copy of the law (`libm::pow`) to
//! equal the core's bit for bit. Cargo unifies features across a build, so turning `std` on in
//! any host crate turns it on for the emulated board and the simulator alike, and the
//! firmware's `libm` then differs from them: with `--features pneubench-core/std` the
//! numeric test's bit-for-bit comparison fails (its count-for-count run still passes). The cost is small since the board loop memoizes the law
//! ([`crate::law_memo`]): settled ticks do not evaluate `pow` again, and `libm::pow` is about
//! 4 % of the realistic sampled run. The feature stays for a user who wants the platform's
//! speed and accepts runs that differ from the firmware's in the last bits.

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
