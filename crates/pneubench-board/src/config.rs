//! The emulated board's config: an experiment file (its `[plant]`, `[run]` rate, law and
//! supervisor), and for a board of several axes one `[[axes]]` table per axis, each holding
//! that axis's own experiment sections merged key by key over the file's shared ones:
//!
//! ```toml
//! [trajectory]
//! initial_position_mm = 20.0   # shared by every axis
//!
//! [[axes]]                     # axis 0: the shared sections alone
//! [[axes]]                     # axis 1
//! [axes.plant]
//! added_mass_kg = 0.1
//! [[axes.faults]]              # this axis's faults
//! kind = "supply_loss"
//! start_s = 0.4
//! ```
//!
//! 1 to 4 tables (the converter board's 8 valve channels, two per axis); every axis must run
//! at the same `[run] control_rate_hz` (one loop ticks them all). Without `[[axes]]` the file is the
//! one-axis board it always was, read exactly as before.

use crate::MAX_AXES;
use pneubench_sim::Experiment;
use pneubench_sim::config::{Config, ConfigError, MAX_CONFIG_BYTES, merge_tables, read_bounded};
use std::path::Path;

fn parse_error(origin: &str, message: String) -> ConfigError {
    ConfigError::Parse {
        origin: origin.to_string(),
        message,
    }
}

/// The experiment of every axis of the board that `text` describes, axis 0 first; `origin`
/// names it in errors (an axis's errors name it: `FILE, axis 1`).
pub fn board_experiments(text: &str, origin: &str) -> Result<Vec<Experiment>, ConfigError> {
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| parse_error(origin, e.to_string()))?;
    let list = match table.remove("axes") {
        None => {
            let config = Config::from_toml_str(text, origin)?;
            return Ok(vec![Experiment::from_config(&config, origin)?]);
        }
        Some(toml::Value::Array(list)) => list,
        Some(other) => {
            return Err(parse_error(
                origin,
                format!(
                    "`axes` must be an array of tables ([[axes]]), not a {}",
                    other.type_str()
                ),
            ));
        }
    };
    if list.is_empty() || list.len() > MAX_AXES {
        return Err(parse_error(
            origin,
            format!(
                "[[axes]]: {} tables; a board has 1 to {MAX_AXES} axes (8 valve channels, two per axis)",
                list.len()
            ),
        ));
    }
    let mut experiments: Vec<Experiment> = Vec::with_capacity(list.len());
    for (i, value) in list.into_iter().enumerate() {
        let here = format!("{origin}, axis {i}");
        let toml::Value::Table(entry) = value else {
            return Err(parse_error(&here, "[[axes]] entries must be tables".into()));
        };
        if let Some((key, _)) = entry
            .iter()
            .find(|(k, v)| !v.is_table() && k.as_str() != "faults")
        {
            return Err(parse_error(
                &here,
                format!(
                    "[[axes]]: unknown key `{key}` (a board's axis takes experiment sections only, such as [axes.plant] or [[axes.faults]])"
                ),
            ));
        }
        let mut merged = table.clone();
        merge_tables(&mut merged, &entry);
        let config = Config::from_table(merged, &here)?;
        let experiment = Experiment::from_config(&config, &here)?;
        if let Some(first) = experiments.first()
            && first.period_s != experiment.period_s
        {
            return Err(ConfigError::Invalid {
                origin: here,
                section: "run",
                key: "control_rate_hz".into(),
                value: format!("{}", 1.0 / experiment.period_s),
                accepted: format!(
                    "axis 0's rate, {} Hz: one loop ticks every axis of a board",
                    1.0 / first.period_s
                ),
            });
        }
        experiments.push(experiment);
    }
    Ok(experiments)
}

/// [`board_experiments`] of a file (at most `MAX_CONFIG_BYTES`); a file without `[[axes]]`
/// (or that is not TOML) is read by [`Experiment::from_path`], as a board of one axis always
/// read it, errors included.
pub fn board_experiments_from_path(path: &Path) -> Result<Vec<Experiment>, ConfigError> {
    let text = read_bounded(path, MAX_CONFIG_BYTES).map_err(|cause| ConfigError::Read {
        path: path.to_path_buf(),
        cause,
    })?;
    let several = text
        .parse::<toml::Table>()
        .is_ok_and(|t| t.contains_key("axes"));
    if !several {
        return Ok(vec![Experiment::from_path(path)?]);
    }
    board_experiments(&text, &path.display().to_string())
}
