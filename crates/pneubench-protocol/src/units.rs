//! The fixed-point units of the wire. Reals cross as I32 (big-endian, signed):
//!
//! | unit | scale | used for |
//! | --- | --- | --- |
//! | micro-SI ("u") | value x 1e6 | um, us, uHz, um/s, uN, uV, u kg, u N s/m, gains |
//! | milli-SI ("m") | value x 1e3 | mHz (control rate, cut-off), mN (load cell) |
//! | Pa | x 1 | pressures |
//! | pm per count | x 1 | encoder resolution |
//!
//! Encoding rounds to the nearest integer (ties away from zero) and saturates at the I32
//! range; NaN encodes as 0. Decoding is exact (`f64` holds every I32).

/// Rounds to the nearest i32, saturating; NaN gives 0.
pub fn round_i32(value: f64) -> i32 {
    if value.is_nan() {
        0
    } else {
        libm::round(value).clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
    }
}

/// An SI value to micro-units (rounded, saturating).
pub fn to_micro(value: f64) -> i32 {
    round_i32(value * 1e6)
}

/// Micro-units to SI: the division, correctly rounded, so that a value written with at most
/// six decimals (`0.0381`, `0.1`) arrives as the very `f64` its decimal parses to (a product
/// with `1e-6` misses it by an ulp for about 30 % of the integers).
pub fn from_micro(value: i32) -> f64 {
    f64::from(value) / 1e6
}

/// An SI value to milli-units (rounded, saturating).
pub fn to_milli(value: f64) -> i32 {
    round_i32(value * 1e3)
}

/// Milli-units to SI (the division, as [`from_micro`]).
pub fn from_milli(value: i32) -> f64 {
    f64::from(value) / 1e3
}

/// A value as it survives the wire in micro-units (for a host's own copy of what it sent).
pub fn micro_rounded(value: f64) -> f64 {
    from_micro(to_micro(value))
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use std::format;

    /// Every value of at most six decimals survives the wire as the `f64` its decimal parses
    /// to, bit for bit (what the config holds is what the board runs).
    #[test]
    fn decimals_survive_the_wire_bit_for_bit() {
        for us in (-2_000_000i32..=2_000_000)
            .step_by(7)
            .chain([1, 100_000, 38_100, 69_850])
        {
            let decimal = format!(
                "{}{}.{:06}",
                if us < 0 { "-" } else { "" },
                us.abs() / 1_000_000,
                us.abs() % 1_000_000
            );
            let parsed: f64 = decimal.parse().unwrap();
            assert_eq!(to_micro(parsed), us, "{decimal}");
            assert_eq!(from_micro(us).to_bits(), parsed.to_bits(), "{decimal}");
            assert_eq!(
                micro_rounded(parsed).to_bits(),
                parsed.to_bits(),
                "{decimal}"
            );
        }
        for ms in -100_000i32..=100_000 {
            let sign = if ms < 0 { "-" } else { "" };
            let decimal = format!("{sign}{}.{:03}", ms.abs() / 1000, ms.abs() % 1000);
            let parsed: f64 = decimal.parse().unwrap();
            assert_eq!(
                from_milli(to_milli(parsed)).to_bits(),
                parsed.to_bits(),
                "{decimal}"
            );
        }
    }

    #[test]
    fn rounding_saturation_and_nan() {
        assert_eq!(to_micro(0.0381), 38_100);
        assert_eq!(to_micro(-1.5e-6), -2);
        assert_eq!(to_micro(1e300), i32::MAX);
        assert_eq!(to_micro(-1e300), i32::MIN);
        assert_eq!(to_micro(f64::NAN), 0);
        assert_eq!(to_milli(1000.0), 1_000_000);
        assert!((from_milli(1_000_000) - 1000.0).abs() < 1e-12);
        assert!((micro_rounded(0.123_456_7) - 0.123_457).abs() < 1e-12);
    }
}
