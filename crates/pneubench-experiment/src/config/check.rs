//! The checks every config key goes through: finiteness and a closed or half-open range, with
//! an error that names the file, the section, the key, the value and what is accepted.

use super::ConfigError;

/// Names the file in every error it builds.
#[derive(Debug, Clone, Copy)]
pub struct Check<'a> {
    /// The file (or `"<inline>"`).
    pub origin: &'a str,
}

impl Check<'_> {
    /// An [`ConfigError::Invalid`] for `[section] key = value`.
    pub fn fail(
        &self,
        section: &'static str,
        key: &str,
        value: impl ToString,
        accepted: &str,
    ) -> ConfigError {
        ConfigError::Invalid {
            origin: self.origin.to_string(),
            section,
            key: key.to_string(),
            value: compact_number(value.to_string()),
            accepted: accepted.to_string(),
        }
    }

    /// `Ok(value)` where `ok`, else the error that `value` is not what `accepted` describes.
    fn accept(
        &self,
        section: &'static str,
        key: &str,
        value: f64,
        ok: bool,
        accepted: impl FnOnce() -> String,
    ) -> Result<f64, ConfigError> {
        if ok {
            Ok(value)
        } else {
            Err(self.fail(section, key, value, &accepted()))
        }
    }

    /// `value` finite, `> 0` and at most `max`.
    pub fn positive(
        &self,
        section: &'static str,
        key: &str,
        value: f64,
        max: f64,
    ) -> Result<f64, ConfigError> {
        let ok = value.is_finite() && value > 0.0 && value <= max;
        self.accept(section, key, value, ok, || {
            format!("a finite number > 0 and at most {max}")
        })
    }

    /// `value` finite, `>= 0` and at most `max`.
    pub fn non_negative(
        &self,
        section: &'static str,
        key: &str,
        value: f64,
        max: f64,
    ) -> Result<f64, ConfigError> {
        let ok = value.is_finite() && (0.0..=max).contains(&value);
        self.accept(section, key, value, ok, || {
            format!("a finite number >= 0 and at most {max}")
        })
    }

    /// `value` 0, or finite from `min` to `max` (a time constant: 0 for none, and none so
    /// short that its rate `1 / value` leaves the floating-point range of the integrators).
    pub fn zero_or_between(
        &self,
        section: &'static str,
        key: &str,
        value: f64,
        min: f64,
        max: f64,
    ) -> Result<f64, ConfigError> {
        let ok = value == 0.0 || (value.is_finite() && (min..=max).contains(&value));
        self.accept(section, key, value, ok, || {
            format!("0, or a finite number of at least {min:e} and at most {max}")
        })
    }

    /// `value` finite with `|value| <= max`.
    pub fn finite(
        &self,
        section: &'static str,
        key: &str,
        value: f64,
        max: f64,
    ) -> Result<f64, ConfigError> {
        let ok = value.is_finite() && value.abs() <= max;
        self.accept(section, key, value, ok, || {
            format!("a finite number from -{max} to {max}")
        })
    }

    /// An optional key: checked with `rule` when given.
    pub fn optional(
        &self,
        value: Option<f64>,
        rule: impl FnOnce(f64) -> Result<f64, ConfigError>,
    ) -> Result<Option<f64>, ConfigError> {
        value.map(rule).transpose()
    }

    /// A position in mm within the stroke; returns metres.
    pub fn in_stroke(
        &self,
        section: &'static str,
        key: &str,
        mm: f64,
        stroke_m: f64,
    ) -> Result<f64, ConfigError> {
        let stroke_mm = stroke_m * 1000.0;
        if mm.is_finite() && (0.0..=stroke_mm).contains(&mm) {
            Ok(mm / 1000.0)
        } else {
            Err(self.fail(
                section,
                key,
                mm,
                &format!("a position within the stroke, 0 to {stroke_mm} mm"),
            ))
        }
    }
}

/// A number as an error shows it: Rust writes an `f64` with every digit of its integer part
/// (`1e300` as 301 digits), so a number written in more than 16 characters whose exponent
/// form is shorter is written in it (`1e300`, `1e-15`; `0.001` and `1500` stay); any other
/// text is kept as it is.
pub fn compact_number(text: String) -> String {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => {
            let short = format!("{v:e}");
            if text.len() > 16 && short.len() < text.len() {
                short
            } else {
                text
            }
        }
        _ => text,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_and_tiny_numbers_are_written_short() {
        assert_eq!(compact_number(1e300.to_string()), "1e300");
        assert_eq!(compact_number((-2.5e-15f64).to_string()), "-2.5e-15");
        assert_eq!(compact_number(0.25.to_string()), "0.25");
        assert_eq!(compact_number(1500.0.to_string()), "1500");
        assert_eq!(compact_number(0.001.to_string()), "0.001");
        assert_eq!(compact_number(1e15.to_string()), "1000000000000000");
        assert_eq!(compact_number("\"orifice\"".into()), "\"orifice\"");
        let e = Check { origin: "c.toml" }.fail("plant", "stroke_m", 1e300, "0.001 to 10");
        assert_eq!(
            e.to_string(),
            "invalid config c.toml: [plant] stroke_m = 1e300: expected 0.001 to 10"
        );
    }
}
