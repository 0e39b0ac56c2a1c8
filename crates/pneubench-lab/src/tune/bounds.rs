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
//!
//! **Move-profile keys (opt-in).** For the predicting schemes (psmc, dsmc) a bound may also name
//! a key of the move profile ([`MoveKey`]: `move_acceleration_mps2`, `move_speed_mps`,
//! `move_landing_speed_mps`, `move_landing_m`; `pneubench_core::move_profile`). They have no
//! default bounds: none is searched unless a `--bound` or a `[bounds]` entry names it, so a
//! tuning that names none searches exactly the gains it did before (the same swarm, the same
//! bits). A searched key is searched in log space like a gain, within `(0, max]` of what the
//! config accepts, after the gains in the order of [`MoveKey::ALL`] whatever the order of the
//! bounds. Its partner (the acceleration and the speed; the landing speed and distance) must
//! be searched too or above 0 in every case, a landing needs the move profile on, and the
//! landing speed's upper bound must be at most the move speed's lower bound (or the case's fixed
//! move speed), so that every candidate of the box passes the config's own rules
//! ([`check_move_bounds`]); a box that does not is refused, not clamped.

use crate::campaign::CampaignError;
use pneubench_core::move_profile::{
    MAX_ACCELERATION_MPS2, MAX_LANDING_M, MAX_SPEED_MPS, MoveProfile,
};
use pneubench_core::{LawParameter, ParameterRange};
use pneubench_sim::config::SchemeName;
use serde::Serialize;
use std::ops::Bound;

/// A gain within this fraction of its log-space range from an end counts as on that bound.
pub const ON_BOUND_FRACTION: f64 = 0.005;
/// ... or within this relative distance of it (so that a range pinned narrower than this flags
/// the gain on both ends).
pub const ON_BOUND_RELATIVE: f64 = 1e-3;

/// A key of the predicting schemes' move profile the tuner can search (opt-in: only where a
/// bound names it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum MoveKey {
    /// `move_acceleration_mps2`, m/s^2.
    Acceleration,
    /// `move_speed_mps`, m/s.
    Speed,
    /// `move_landing_speed_mps`, m/s.
    LandingSpeed,
    /// `move_landing_m`, m.
    Landing,
}

impl MoveKey {
    /// Every move key, in the order the swarm searches them (after the gains).
    pub const ALL: [MoveKey; 4] = [
        MoveKey::Acceleration,
        MoveKey::Speed,
        MoveKey::LandingSpeed,
        MoveKey::Landing,
    ];

    /// The `[controller]` key.
    pub fn key(self) -> &'static str {
        match self {
            MoveKey::Acceleration => "move_acceleration_mps2",
            MoveKey::Speed => "move_speed_mps",
            MoveKey::LandingSpeed => "move_landing_speed_mps",
            MoveKey::Landing => "move_landing_m",
        }
    }

    /// The key of `name`, if it is a move key.
    pub fn of_key(name: &str) -> Option<MoveKey> {
        MoveKey::ALL.into_iter().find(|m| m.key() == name)
    }

    /// What a search range of the key must lie in: above 0 (0 turns the profile or the
    /// landing off, which a log-space search cannot reach) and at most what the config takes.
    pub fn accepted(self) -> ParameterRange {
        let max = match self {
            MoveKey::Acceleration => MAX_ACCELERATION_MPS2,
            MoveKey::Speed | MoveKey::LandingSpeed => MAX_SPEED_MPS,
            MoveKey::Landing => MAX_LANDING_M,
        };
        ParameterRange {
            low: Bound::Excluded(0.0),
            high: Bound::Included(max),
        }
    }

    /// The other key of its pair (a move profile needs both the acceleration and the speed, a
    /// landing both its speed and its distance).
    pub fn partner(self) -> MoveKey {
        match self {
            MoveKey::Acceleration => MoveKey::Speed,
            MoveKey::Speed => MoveKey::Acceleration,
            MoveKey::LandingSpeed => MoveKey::Landing,
            MoveKey::Landing => MoveKey::LandingSpeed,
        }
    }

    /// Whether the key belongs to the landing.
    pub fn is_landing(self) -> bool {
        matches!(self, MoveKey::LandingSpeed | MoveKey::Landing)
    }

    /// The key's value in `profile`.
    pub fn of(self, profile: &MoveProfile) -> f64 {
        match self {
            MoveKey::Acceleration => profile.acceleration_mps2,
            MoveKey::Speed => profile.speed_mps,
            MoveKey::LandingSpeed => profile.landing_speed_mps,
            MoveKey::Landing => profile.landing_m,
        }
    }

    /// Sets the key's value in `profile`.
    pub fn set(self, profile: &mut MoveProfile, value: f64) {
        match self {
            MoveKey::Acceleration => profile.acceleration_mps2 = value,
            MoveKey::Speed => profile.speed_mps = value,
            MoveKey::LandingSpeed => profile.landing_speed_mps = value,
            MoveKey::Landing => profile.landing_m = value,
        }
    }
}

/// What a search bound ranges over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Knob {
    /// One of the law's gains.
    Gain(LawParameter),
    /// One of the move profile's keys (psmc, dsmc; opt-in).
    Move(MoveKey),
}

impl Knob {
    /// The range the config (and the law) accepts for it.
    fn accepted(self) -> ParameterRange {
        match self {
            Knob::Gain(p) => p.accepted(),
            Knob::Move(m) => m.accepted(),
        }
    }
}

/// The search range of one gain or move key.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SearchBound {
    /// The gain's or move key's `[controller]` key.
    pub gain: &'static str,
    /// Lowest value searched.
    pub low: f64,
    /// Highest value searched.
    pub high: f64,
    /// Where the range came from: `default`, the case set's `[bounds]` or `--bound`.
    pub origin: &'static str,
    /// What it ranges over.
    #[serde(skip)]
    pub knob: Knob,
}

/// A tuned gain or move key that ended on a search bound.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OnBound {
    /// The gain's or move key's `[controller]` key.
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
        knob: Knob::Gain(parameter),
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

/// Sets the range of `gain` (a gain, or for the predicting schemes a [`MoveKey`], which it adds
/// to the search in [`MoveKey::ALL`]'s place after the gains) to `[low, high]`: refused, naming
/// `where_` and the key, unless `scheme` tunes that gain or follows a move profile, `0 < low <
/// high`, both finite and inside the accepted range.
pub fn set_bound(
    bounds: &mut Vec<SearchBound>,
    scheme: SchemeName,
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
    if let Some(key) = MoveKey::of_key(gain)
        && scheme.predicts()
        && !bounds.iter().any(|b| b.knob == Knob::Move(key))
    {
        // A move key joins the search in its fixed place, whatever the order of the bounds.
        let at = bounds
            .iter()
            .position(|b| matches!(b.knob, Knob::Move(other) if other > key))
            .unwrap_or(bounds.len());
        bounds.insert(
            at,
            SearchBound {
                gain: key.key(),
                low: f64::NAN,
                high: f64::NAN,
                origin,
                knob: Knob::Move(key),
            },
        );
        let result = set_bound(bounds, scheme, gain, low, high, origin, where_);
        if result.is_err() {
            bounds.remove(at);
        }
        return result;
    }
    let tuned: Vec<&str> = bounds.iter().map(|b| b.gain).collect();
    let Some(entry) = bounds.iter_mut().find(|b| b.gain == gain) else {
        let moves = if scheme.predicts() {
            format!(
                ", or a move key: {}",
                MoveKey::ALL.map(MoveKey::key).join(", ")
            )
        } else {
            " (the move keys only for psmc and dsmc, which follow a move profile)".to_string()
        };
        return Err(invalid(format!(
            "bound `{gain}`: not a gain this scheme tunes (expected one of {}{moves})",
            tuned.join(", ")
        )));
    };
    if !(low.is_finite() && high.is_finite() && low > 0.0 && low < high) {
        return Err(invalid(format!(
            "bound `{gain}` = [{low}, {high}]: expected finite 0 < LOW < HIGH (the swarm \
             searches the key's logarithm)"
        )));
    }
    let accepted = entry.knob.accepted();
    if !ParameterRange::closed(low, high).is_within(&accepted) {
        let who = match entry.knob {
            Knob::Gain(_) => "the law",
            Knob::Move(_) => "the config",
        };
        return Err(invalid(format!(
            "bound `{gain}` = [{low}, {high}]: {who} accepts only {accepted}"
        )));
    }
    (entry.low, entry.high, entry.origin) = (low, high, origin);
    Ok(())
}

/// Checks the searched move keys against every case's move profile (`cases`: run id and
/// profile), so that every candidate of the box passes the config's rules: a searched key's
/// partner ([`MoveKey::partner`]) searched too or above 0 in the case; a searched landing key
/// with the move profile on (both its keys searched or above 0); and the landing speed at most
/// the move speed: the landing speed's upper bound (or the case's landing speed) at most the
/// move speed's lower bound (or the case's speed). Refused, naming the key, its bound's origin
/// and the case, otherwise; nothing to check when no move key is searched.
pub fn check_move_bounds<'c>(
    bounds: &[SearchBound],
    cases: impl IntoIterator<Item = (&'c str, &'c MoveProfile)>,
) -> Result<(), CampaignError> {
    let searched = |key: MoveKey| bounds.iter().find(|b| b.knob == Knob::Move(key));
    if !MoveKey::ALL.into_iter().any(|k| searched(k).is_some()) {
        return Ok(());
    }
    // The lowest and highest value a key takes over the box in a case.
    let range = |key: MoveKey, profile: &MoveProfile| match searched(key) {
        Some(b) => (b.low, b.high),
        None => (key.of(profile), key.of(profile)),
    };
    for (case, profile) in cases {
        for b in bounds {
            let Knob::Move(key) = b.knob else { continue };
            let refuse = |message: String| CampaignError::Invalid {
                origin: b.origin.to_string(),
                message: format!(
                    "bound `{}` = [{}, {}], case `{case}`: {message}",
                    b.gain, b.low, b.high
                ),
            };
            let mut needed = vec![key.partner()];
            if key.is_landing() {
                needed.extend([MoveKey::Acceleration, MoveKey::Speed]);
            }
            for other in needed {
                if range(other, profile).0 <= 0.0 {
                    return Err(refuse(format!(
                        "{} is 0 there and not searched, so the candidates would {}; set it \
                         above 0 in CONFIG's [controller] or search it too (--bound {}=LOW:HIGH)",
                        other.key(),
                        if other.is_landing() {
                            "have half a landing (a landing needs both move_landing_speed_mps \
                             and move_landing_m)"
                        } else {
                            "have no move profile to land or shape (a move profile needs both \
                             move_acceleration_mps2 and move_speed_mps)"
                        },
                        other.key()
                    )));
                }
            }
            if matches!(key, MoveKey::LandingSpeed | MoveKey::Speed) {
                let landing_high = range(MoveKey::LandingSpeed, profile).1;
                let speed_low = range(MoveKey::Speed, profile).0;
                if landing_high > speed_low {
                    return Err(refuse(format!(
                        "the landing speed reaches {landing_high} m/s, above the lowest move \
                         speed {speed_low} m/s: every candidate's move_landing_speed_mps must be \
                         at most its move_speed_mps, so the landing speed's upper bound must be at \
                         most the move speed's lower bound (or the case's move_speed_mps)"
                    )));
                }
            }
        }
    }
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
    bounds: &mut Vec<SearchBound>,
    scheme: SchemeName,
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
        set_bound(bounds, scheme, gain, low, high, "[bounds]", where_)?;
    }
    Ok(())
}

fn number(value: &toml::Value) -> Option<f64> {
    value
        .as_float()
        .or_else(|| value.as_integer().map(|i| i as f64))
}

/// The tuned gains and move keys (by key) that sit on a bound: within [`ON_BOUND_FRACTION`] of
/// the range's logarithmic width, or [`ON_BOUND_RELATIVE`] of the bound, from one end.
pub fn on_bounds(bounds: &[SearchBound], value_of: impl Fn(Knob) -> f64) -> Vec<OnBound> {
    let mut out = Vec::new();
    for b in bounds {
        let value = value_of(b.knob);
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
        set_bound(
            &mut b,
            SchemeName::Smc2,
            "k",
            5.0,
            200.0,
            "--bound",
            "--bound",
        )
        .unwrap();
        let k = b.iter().find(|b| b.gain == "k").unwrap();
        assert_eq!((k.low, k.high, k.origin), (5.0, 200.0, "--bound"));
        let err = |r: Result<(), CampaignError>| r.unwrap_err().to_string();
        assert!(
            err(set_bound(
                &mut b,
                SchemeName::Smc2,
                "zeta",
                1.0,
                2.0,
                "--bound",
                "--bound"
            ))
            .contains("`zeta`")
        );
        assert!(
            err(set_bound(
                &mut b,
                SchemeName::Smc2,
                "k",
                5.0,
                2.0,
                "--bound",
                "--bound"
            ))
            .contains("LOW < HIGH")
        );
        assert!(
            err(set_bound(
                &mut b,
                SchemeName::Smc2,
                "k",
                0.0,
                2.0,
                "--bound",
                "--bound"
            ))
            .contains("`k`")
        );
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
        apply_table(&mut b, SchemeName::Smc2, &table, "cases.toml").unwrap();
        assert_eq!(b[2].low, 0.001);
        let table: toml::Table = toml::from_str("k = 3").unwrap();
        assert!(
            err(apply_table(&mut b, SchemeName::Smc2, &table, "cases.toml"))
                .contains("[bounds] k: expected [LOW, HIGH]")
        );
    }

    /// The move keys: opt-in for the predicting schemes, in their fixed place after the gains
    /// whatever the order they are named in, refused outside what the config takes (naming the
    /// key) and for the schemes without a move profile.
    #[test]
    fn move_keys_join_the_search_only_when_named() {
        let err = |r: Result<(), CampaignError>| r.unwrap_err().to_string();
        let gains = default_bounds(SchemeName::Dsmc);
        assert!(gains.iter().all(|b| matches!(b.knob, Knob::Gain(_))));
        let mut b = gains.clone();
        let set = |b: &mut Vec<SearchBound>, key, low, high| {
            set_bound(b, SchemeName::Dsmc, key, low, high, "--bound", "--bound")
        };
        set(&mut b, "move_landing_m", 0.0005, 0.005).unwrap();
        set(&mut b, "move_acceleration_mps2", 5.0, 40.0).unwrap();
        set(&mut b, "move_landing_speed_mps", 0.01, 0.1).unwrap();
        let keys: Vec<&str> = b[gains.len()..].iter().map(|b| b.gain).collect();
        assert_eq!(
            keys,
            [
                "move_acceleration_mps2",
                "move_landing_speed_mps",
                "move_landing_m"
            ]
        );
        assert_eq!(b[..gains.len()], gains[..], "the gains' bounds untouched");
        // Set again: the range changes, the key is not added twice.
        set(&mut b, "move_landing_m", 0.001, 0.004).unwrap();
        assert_eq!(b.len(), gains.len() + 3);
        let refused = err(set(&mut b, "move_landing_m", 0.001, 0.2));
        assert!(
            refused.contains("`move_landing_m`") && refused.contains("the config accepts only"),
            "{refused}"
        );
        let refused = err(set(&mut b, "move_speed_mps", 0.0, 0.5));
        assert!(refused.contains("`move_speed_mps`"), "{refused}");
        assert_eq!(b.len(), gains.len() + 3, "a refused key is not added");
        let mut smc = default_bounds(SchemeName::Smc1);
        let refused = err(set_bound(
            &mut smc,
            SchemeName::Smc1,
            "move_landing_m",
            0.001,
            0.004,
            "--bound",
            "--bound",
        ));
        assert!(
            refused.contains("`move_landing_m`") && refused.contains("only for psmc and dsmc"),
            "{refused}"
        );
    }

    /// The cross-checks against a case's move profile: partners, the profile on under a
    /// landing, the landing speed at most the move speed over the whole box.
    #[test]
    fn move_bounds_are_checked_against_the_cases() {
        let recipe = MoveProfile {
            acceleration_mps2: 20.0,
            speed_mps: 0.3,
            approach_m: 1.27e-5,
            landing_speed_mps: 0.02,
            landing_m: 0.003,
            hold_s: 0.0,
            hold_band_m: 0.0,
        };
        let no_landing = MoveProfile {
            landing_speed_mps: 0.0,
            landing_m: 0.0,
            ..recipe
        };
        let check = |keys: &[(&str, f64, f64)], profile: &MoveProfile| {
            let mut b = default_bounds(SchemeName::Dsmc);
            for (key, low, high) in keys {
                set_bound(&mut b, SchemeName::Dsmc, key, *low, *high, "--bound", "-").unwrap();
            }
            check_move_bounds(&b, [("case_a", profile)]).map_err(|e| e.to_string())
        };
        assert_eq!(check(&[], &MoveProfile::OFF), Ok(()));
        assert_eq!(check(&[("move_landing_m", 0.001, 0.005)], &recipe), Ok(()));
        let landing = [
            ("move_landing_m", 0.0005, 0.005),
            ("move_landing_speed_mps", 0.01, 0.1),
        ];
        assert_eq!(check(&landing, &recipe), Ok(()));
        assert_eq!(check(&landing, &no_landing), Ok(()));
        // Half a landing.
        let e = check(&[("move_landing_m", 0.001, 0.005)], &no_landing).unwrap_err();
        assert!(
            e.contains("`move_landing_m`")
                && e.contains("case `case_a`")
                && e.contains("move_landing_speed_mps is 0"),
            "{e}"
        );
        // A landing without a profile.
        let e = check(&landing, &MoveProfile::OFF).unwrap_err();
        assert!(e.contains("move_acceleration_mps2 is 0"), "{e}");
        // The landing speed above the speed somewhere in the box.
        let e = check(&[("move_landing_speed_mps", 0.01, 0.4)], &recipe).unwrap_err();
        assert!(
            e.contains("`move_landing_speed_mps`") && e.contains("at most its move_speed_mps"),
            "{e}"
        );
        let e = check(&[("move_speed_mps", 0.01, 0.5)], &recipe).unwrap_err();
        assert!(e.contains("`move_speed_mps`") && e.contains("0.02"), "{e}");
        let both = [
            ("move_speed_mps", 0.1, 0.5),
            ("move_landing_speed_mps", 0.01, 0.1),
        ];
        assert_eq!(check(&both, &recipe), Ok(()));
    }

    #[test]
    fn a_gain_on_a_bound_is_flagged() {
        let b = default_bounds(SchemeName::Smc1);
        let flagged = on_bounds(&b, |p| match p {
            Knob::Gain(LawParameter::Lambda) => 60.0,
            Knob::Gain(LawParameter::K) => 10.0,
            _ => 0.002 * 1.001,
        });
        let keys: Vec<_> = flagged.iter().map(|o| (o.gain, o.side)).collect();
        assert_eq!(keys, [("lambda", "upper"), ("boundary", "lower")]);
        assert!(flagged[0].warning().contains("--bound lambda=LOW:HIGH"));
    }
}
