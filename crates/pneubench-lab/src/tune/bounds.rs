//! The tuner's search bounds: the defaults, the `[bounds]` table of a case set and the
//! `--bound GAIN=LOW:HIGH` overrides of the command line, and the check that flags a tuned gain
//! left on a bound (the optimum may then lie outside the box).
//!
//! Defaults (the gain's own units): `lambda` 2 to 60 1/s; `k` 2 to 46 N (schemes 1 and psmc) or
//! 10 to 1000 (schemes 2 and 3), 5 to 900 1/s (dsmc's rate q); `boundary` 0.002 to 0.1 m/s;
//! `exponent` 0.02 to 0.9 (scheme 2), 0.7 to 6 (dsmc's damping ratio); `zeta` 5 to 1000 m/s^2
//! (scheme 3), 0.01 to 50 m/s^2 (dsmc's eps). The swarm searches the logarithms of the gains, so every
//! bound must be > 0; each must also lie inside the range the law accepts
//! ([`LawParameter::accepted`]).

use crate::campaign::CampaignError;
use pneubench_core::{LawParameter, ParameterRange};
use pneubench_sim::config::SchemeName;
use serde::Serialize;

/// A gain within this fraction of its log-space range from an end counts as on that bound.
pub const ON_BOUND_FRACTION: f64 = 0.005;
/// ... or within this relative distance of it (so that a range pinned narrower than this flags
/// the gain on both ends).
pub const ON_BOUND_RELATIVE: f64 = 1e-3;

/// The search range of one gain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SearchBound {
    /// The gain's `[controller]` key.
    pub gain: &'static str,
    /// Lowest value searched.
    pub low: f64,
    /// Highest value searched.
    pub high: f64,
    /// Where the range came from: `default`, the case set's `[bounds]` or `--bound`.
    pub origin: &'static str,
    #[serde(skip)]
    pub(crate) parameter: LawParameter,
}

/// A tuned gain that ended on a search bound.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OnBound {
    /// The gain's `[controller]` key.
    pub gain: &'static str,
    /// The tuned value.
    pub value: f64,
    /// The bound it sits on.
    pub bound: f64,
    /// `lower` or `upper`.
    pub side: &'static str,
}

impl OnBound {
    /// The warning line: `k = 10.0000 ended on its lower search bound 10; ...`.
    pub fn warning(&self) -> String {
        format!(
            "{} = {:.6} ended on its {} search bound {}: the best gain may lie outside the \
             range; widen it with --bound {}=LOW:HIGH or a [bounds] entry in the case set",
            self.gain, self.value, self.side, self.bound, self.gain
        )
    }
}

/// The default search bounds of the gains `scheme` uses, in the order the swarm searches them.
pub fn default_bounds(scheme: SchemeName) -> Vec<SearchBound> {
    let bound = |parameter: LawParameter, low, high| SearchBound {
        gain: parameter.key(),
        low,
        high,
        origin: "default",
        parameter,
    };
    let k = match scheme {
        SchemeName::Smc1 | SchemeName::Psmc => (2.0, 46.0),
        // The discrete-time scheme's rate q: q T < 1 at 1 kHz.
        SchemeName::Dsmc => (5.0, 900.0),
        _ => (10.0, 1000.0),
    };
    let mut bounds = vec![
        bound(LawParameter::Lambda, 2.0, 60.0),
        bound(LawParameter::K, k.0, k.1),
        bound(LawParameter::Boundary, 0.002, 0.1),
    ];
    match scheme {
        SchemeName::Smc2 => bounds.push(bound(LawParameter::Exponent, 0.02, 0.9)),
        SchemeName::Smc3 => bounds.push(bound(LawParameter::Zeta, 5.0, 1000.0)),
        SchemeName::Dsmc => {
            bounds.push(bound(LawParameter::Exponent, 0.7, 6.0));
            bounds.push(bound(LawParameter::Zeta, 0.01, 50.0));
        }
        _ => {}
    }
    bounds
}

/// Sets the range of `gain` to `[low, high]`: refused, naming `origin` and the gain, unless the
/// scheme tunes that gain, `0 < low < high`, both finite and inside the accepted range.
pub fn set_bound(
    bounds: &mut [SearchBound],
    gain: &str,
    low: f64,
    high: f64,
    origin: &'static str,
    where_: &str,
) -> Result<(), CampaignError> {
    let invalid = |message: String| CampaignError::Invalid {
        origin: where_.to_string(),
        message,
    };
    let tuned: Vec<&str> = bounds.iter().map(|b| b.gain).collect();
    let Some(entry) = bounds.iter_mut().find(|b| b.gain == gain) else {
        return Err(invalid(format!(
            "bound `{gain}`: not a gain this scheme tunes (expected one of {})",
            tuned.join(", ")
        )));
    };
    if !(low.is_finite() && high.is_finite() && low > 0.0 && low < high) {
        return Err(invalid(format!(
            "bound `{gain}` = [{low}, {high}]: expected finite 0 < LOW < HIGH (the swarm \
             searches the gain's logarithm)"
        )));
    }
    let accepted = entry.parameter.accepted();
    if !ParameterRange::closed(low, high).is_within(&accepted) {
        return Err(invalid(format!(
            "bound `{gain}` = [{low}, {high}]: the law accepts only {accepted}"
        )));
    }
    (entry.low, entry.high, entry.origin) = (low, high, origin);
    Ok(())
}

/// Parses `GAIN=LOW:HIGH` (a `--bound` value).
pub fn parse_bound_arg(text: &str) -> Result<(String, f64, f64), String> {
    let usage = || format!("--bound {text}: expected GAIN=LOW:HIGH, e.g. k=5:200");
    let (gain, range) = text.split_once('=').ok_or_else(usage)?;
    let (low, high) = range.split_once(':').ok_or_else(usage)?;
    let number = |s: &str| s.trim().parse::<f64>().map_err(|_| usage());
    Ok((gain.trim().to_string(), number(low)?, number(high)?))
}

/// Applies a case set's `[bounds]` table (`gain = [LOW, HIGH]`).
pub fn apply_table(
    bounds: &mut [SearchBound],
    table: &toml::Table,
    where_: &str,
) -> Result<(), CampaignError> {
    for (gain, value) in table {
        let pair = value.as_array().and_then(|a| match a.as_slice() {
            [low, high] => Some((number(low)?, number(high)?)),
            _ => None,
        });
        let Some((low, high)) = pair else {
            return Err(CampaignError::Invalid {
                origin: where_.to_string(),
                message: format!("[bounds] {gain}: expected [LOW, HIGH] (two numbers)"),
            });
        };
        set_bound(bounds, gain, low, high, "[bounds]", where_)?;
    }
    Ok(())
}

fn number(value: &toml::Value) -> Option<f64> {
    value
        .as_float()
        .or_else(|| value.as_integer().map(|i| i as f64))
}

/// The tuned gains (by key) that sit on a bound: within [`ON_BOUND_FRACTION`] of the range's
/// logarithmic width, or [`ON_BOUND_RELATIVE`] of the bound, from one end.
pub fn on_bounds(bounds: &[SearchBound], value_of: impl Fn(LawParameter) -> f64) -> Vec<OnBound> {
    let mut out = Vec::new();
    for b in bounds {
        let value = value_of(b.parameter);
        let width = (b.high / b.low).ln();
        for (bound, side) in [(b.low, "lower"), (b.high, "upper")] {
            if (value / bound).ln().abs() <= (ON_BOUND_FRACTION * width).max(ON_BOUND_RELATIVE) {
                out.push(OnBound {
                    gain: b.gain,
                    value,
                    bound,
                    side,
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_are_set_and_checked_by_name() {
        let mut b = default_bounds(SchemeName::Smc2);
        set_bound(&mut b, "k", 5.0, 200.0, "--bound", "--bound").unwrap();
        let k = b.iter().find(|b| b.gain == "k").unwrap();
        assert_eq!((k.low, k.high, k.origin), (5.0, 200.0, "--bound"));
        let err = |r: Result<(), CampaignError>| r.unwrap_err().to_string();
        assert!(err(set_bound(&mut b, "zeta", 1.0, 2.0, "--bound", "--bound")).contains("`zeta`"));
        assert!(err(set_bound(&mut b, "k", 5.0, 2.0, "--bound", "--bound")).contains("LOW < HIGH"));
        assert!(err(set_bound(&mut b, "k", 0.0, 2.0, "--bound", "--bound")).contains("`k`"));
        assert_eq!(
            parse_bound_arg("lambda=3:40"),
            Ok(("lambda".into(), 3.0, 40.0))
        );
        assert!(
            parse_bound_arg("lambda=3")
                .unwrap_err()
                .contains("GAIN=LOW:HIGH")
        );
        let table: toml::Table = toml::from_str("boundary = [0.001, 0.05]\nk = [20, 300]").unwrap();
        apply_table(&mut b, &table, "cases.toml").unwrap();
        assert_eq!(b[2].low, 0.001);
        let table: toml::Table = toml::from_str("k = 3").unwrap();
        assert!(
            err(apply_table(&mut b, &table, "cases.toml"))
                .contains("[bounds] k: expected [LOW, HIGH]")
        );
    }

    #[test]
    fn a_gain_on_a_bound_is_flagged() {
        let b = default_bounds(SchemeName::Smc1);
        let flagged = on_bounds(&b, |p| match p {
            LawParameter::Lambda => 60.0,
            LawParameter::K => 10.0,
            _ => 0.002 * 1.001,
        });
        let keys: Vec<_> = flagged.iter().map(|o| (o.gain, o.side)).collect();
        assert_eq!(keys, [("lambda", "upper"), ("boundary", "lower")]);
        assert!(flagged[0].warning().contains("--bound lambda=LOW:HIGH"));
    }
}
