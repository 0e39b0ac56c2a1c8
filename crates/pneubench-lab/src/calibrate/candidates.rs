//! Candidate plants as data: a file of `[[candidates]]` rows (the built-in one is
//! `crates/pneubench-lab/calibrate/candidates.toml`), each a name, a description with its
//! sources, `[plant]` keys laid over the chapter 5 rig, and its free parameters.
//!
//! Every row is checked before any run: names (unique, usable as a file name), free parameters
//! (`plant.` keys, unique, not among the row's fixed keys nor the keys the thesis's cases set,
//! finite bounds with `lower < upper`, `lower > 0` on a log scale, `start` within them), and the
//! candidate's config at its start, its lower and its upper bounds (each must validate as an
//! experiment config). Errors name the file, the row and the key.

use serde::{Deserialize, Serialize};

/// The built-in candidates file.
pub const BUILTIN_CANDIDATES: &str = include_str!("../../calibrate/candidates.toml");

/// Most free parameters of one candidate (the data are about 60 single-shot numbers).
pub const MAX_FREE: usize = 6;

/// Most candidates of one file.
pub const MAX_CANDIDATES: usize = 64;

/// How the search steps a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    /// Uniform in the value.
    Linear,
    /// Uniform in the value's logarithm (needs `lower > 0`).
    Log,
}

/// One free parameter of a candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FreeParameter {
    /// Dotted config key, `plant.NAME`.
    pub key: String,
    /// Lower bound, in the key's units.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// Search scale.
    pub scale: Scale,
    /// Where the search starts.
    pub start: f64,
}

impl FreeParameter {
    /// The value at `u` in [0, 1] (0 the lower bound, 1 the upper), clamped to the bounds.
    pub fn value_at(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        // The ends exactly (exp(ln x) need not give x back).
        if u == 0.0 {
            return self.lower;
        }
        if u == 1.0 {
            return self.upper;
        }
        let value = match self.scale {
            Scale::Linear => self.lower + u * (self.upper - self.lower),
            Scale::Log => (self.lower.ln() + u * (self.upper.ln() - self.lower.ln())).exp(),
        };
        value.clamp(self.lower, self.upper)
    }

    /// Where `value` lies in [0, 1].
    pub fn unit_of(&self, value: f64) -> f64 {
        let u = match self.scale {
            Scale::Linear => (value - self.lower) / (self.upper - self.lower),
            Scale::Log => (value.ln() - self.lower.ln()) / (self.upper.ln() - self.lower.ln()),
        };
        u.clamp(0.0, 1.0)
    }

    /// The `[plant]` key's name (after `plant.`).
    pub fn plant_key(&self) -> &str {
        self.key.strip_prefix("plant.").unwrap_or(&self.key)
    }
}

/// One candidate plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Candidate {
    /// Identifier (letters, digits, `_`, `-`).
    pub name: String,
    /// The model in words, with its equations.
    pub description: String,
    /// Where each fixed value comes from.
    #[serde(default)]
    pub sources: Vec<String>,
    /// Skipped with a warning, not refused, when this build's plant does not know its keys.
    #[serde(default)]
    pub optional: bool,
    /// `[plant]` keys over the chapter 5 rig.
    #[serde(default)]
    pub plant: toml::Table,
    /// Free parameters.
    #[serde(default)]
    pub free: Vec<FreeParameter>,
}

impl Candidate {
    /// The candidate's `[plant]` table with the free parameters at `values`.
    pub fn plant_with(&self, values: &[f64]) -> toml::Table {
        let mut plant = self.plant.clone();
        for (parameter, value) in self.free.iter().zip(values) {
            plant.insert(
                parameter.plant_key().to_string(),
                toml::Value::Float(*value),
            );
        }
        plant
    }

    /// The start values.
    pub fn start(&self) -> Vec<f64> {
        self.free.iter().map(|p| p.start).collect()
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CandidatesFile {
    #[serde(default)]
    candidates: Vec<Candidate>,
}

/// A candidates file could not be used.
#[derive(Debug, thiserror::Error)]
#[error("invalid candidates file {origin}: {message}")]
pub struct CandidateError {
    /// The file (or `built-in`).
    pub origin: String,
    /// What is wrong, and where (row and key).
    pub message: String,
}

/// A candidate left out: an optional row whose keys this build's plant refused.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Skipped {
    /// Its name.
    pub name: String,
    /// Why (the config error, naming the key).
    pub reason: String,
}

/// Parses a candidates file and checks every row's form (names, bounds, keys); `reserved` are
/// the `plant.` keys the thesis's cases set (a candidate may not touch them).
pub fn parse(
    text: &str,
    origin: &str,
    reserved: &[String],
) -> Result<Vec<Candidate>, CandidateError> {
    let invalid = |message: String| CandidateError {
        origin: origin.to_string(),
        message,
    };
    let file: CandidatesFile = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
    if file.candidates.is_empty() {
        return Err(invalid("no [[candidates]] rows".into()));
    }
    if file.candidates.len() > MAX_CANDIDATES {
        return Err(invalid(format!(
            "{} candidates, more than the limit of {MAX_CANDIDATES}",
            file.candidates.len()
        )));
    }
    let mut names = std::collections::BTreeSet::new();
    for (index, candidate) in file.candidates.iter().enumerate() {
        let row = format!("candidate {} (`{}`)", index + 1, candidate.name);
        check_row(candidate, &row, reserved).map_err(&invalid)?;
        if !names.insert(candidate.name.clone()) {
            return Err(invalid(format!("{row}: a second candidate has this name")));
        }
    }
    Ok(file.candidates)
}

fn check_row(candidate: &Candidate, row: &str, reserved: &[String]) -> Result<(), String> {
    let name_ok = !candidate.name.is_empty()
        && candidate.name.len() <= 64
        && candidate
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if !name_ok {
        return Err(format!(
            "{row}: `name` must be 1 to 64 letters, digits, `_` or `-` (it names NAME.toml)"
        ));
    }
    if candidate.free.len() > MAX_FREE {
        return Err(format!(
            "{row}: {} free parameters, more than the limit of {MAX_FREE}",
            candidate.free.len()
        ));
    }
    for key in candidate.plant.keys() {
        if key == "rig" || reserved.iter().any(|r| r == &format!("plant.{key}")) {
            return Err(format!(
                "{row}: key `plant.{key}` is set by the thesis's cases (or names the rig); a \
                 candidate cannot change it"
            ));
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    for (number, p) in candidate.free.iter().enumerate() {
        let at = format!("{row}, free parameter {} (`{}`)", number + 1, p.key);
        let Some(name) = p.key.strip_prefix("plant.") else {
            return Err(format!("{at}: the key must be a [plant] key, `plant.NAME`"));
        };
        if name.is_empty() || name == "rig" || name.contains('.') {
            return Err(format!("{at}: not a [plant] key"));
        }
        if reserved.iter().any(|r| r == &p.key) {
            return Err(format!(
                "{at}: the thesis's cases set this key; a candidate cannot free it"
            ));
        }
        if candidate.plant.contains_key(name) {
            return Err(format!(
                "{at}: the row's `plant` also fixes this key; a key is fixed or free, not both"
            ));
        }
        if !seen.insert(p.key.clone()) {
            return Err(format!("{at}: freed twice"));
        }
        if !(p.lower.is_finite() && p.upper.is_finite() && p.lower < p.upper) {
            return Err(format!(
                "{at}: `lower` ({}) and `upper` ({}) must be finite with lower < upper",
                p.lower, p.upper
            ));
        }
        if p.scale == Scale::Log && p.lower <= 0.0 {
            return Err(format!(
                "{at}: a `log` scale needs `lower` > 0 (it is {})",
                p.lower
            ));
        }
        if !(p.start.is_finite() && p.start >= p.lower && p.start <= p.upper) {
            return Err(format!(
                "{at}: `start` ({}) must lie within [{}, {}]",
                p.start, p.lower, p.upper
            ));
        }
    }
    Ok(())
}
