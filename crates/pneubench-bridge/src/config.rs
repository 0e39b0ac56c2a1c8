//! The `[igtl]` section of a config, beside the experiment sections the board shares:
//!
//! ```toml
//! [igtl]
//! # Image (RAS, mm) to stage (mm), row by row; the last row is 0 0 0 1. Default: identity.
//! registration = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
//! # Reachable targets per axis, stage mm. Default: the stroke less the braking margin at
//! # each end ([plant] stroke_m, [supervisor] braking_margin_mm).
//! workspace_min_mm = [2.0]
//! workspace_max_mm = [112.0]
//! # Where STRING "home" goes, stage mm. Default: workspace_min_mm.
//! home_mm = [2.0]
//! # TRANSFORM pose messages per second (STATUS on every change and once a second).
//! pose_rate_hz = 20.0
//! # Fastest planned speed of a move, mm/s.
//! max_speed_mm_s = 40.0
//! # Largest body accepted, bytes (larger: a STATUS error and the link closed).
//! max_body_bytes = 4096
//! ```
//!
//! One axis today: the arrays have one element, the stage's axis 1 is stage x, and only the
//! first component of a mapped target moves it.

use pneubench_core::supervisor::SupervisorConfig;
use pneubench_sim::Experiment;
use pneubench_sim::config::{Config, ConfigError};
use serde::Deserialize;
use std::path::Path;

/// Axes of the stage this bridge drives.
pub const AXES: usize = 1;

/// `[igtl]` as written.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct IgtlSection {
    registration: Option<[[f64; 4]; 4]>,
    workspace_min_mm: Option<Vec<f64>>,
    workspace_max_mm: Option<Vec<f64>>,
    home_mm: Option<Vec<f64>>,
    pose_rate_hz: Option<f64>,
    max_speed_mm_s: Option<f64>,
    max_body_bytes: Option<u64>,
}

/// A validated bridge config.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeConfig {
    /// Image to stage, mm.
    pub registration: crate::Registration,
    /// Lowest reachable target per axis, stage mm.
    pub workspace_min_mm: [f64; AXES],
    /// Highest reachable target per axis, stage mm.
    pub workspace_max_mm: [f64; AXES],
    /// STRING "home" target, stage mm.
    pub home_mm: [f64; AXES],
    /// Pose messages per second.
    pub pose_rate_hz: f64,
    /// Fastest planned speed, mm/s.
    pub max_speed_mm_s: f64,
    /// Largest body accepted, bytes.
    pub max_body_bytes: usize,
    /// The board's supervisor settings (stroke, margins, stopping distance), from the same
    /// config as the board's.
    pub supervisor: SupervisorConfig,
    /// Band within which a target counts as reached, m (`[metrics] band_mm`).
    pub band_m: f64,
}

const SECTION: &str = "igtl";

fn invalid(origin: &str, key: &str, value: impl std::fmt::Debug, accepted: &str) -> ConfigError {
    ConfigError::Invalid {
        origin: origin.to_string(),
        section: SECTION,
        key: key.to_string(),
        value: format!("{value:?}"),
        accepted: accepted.to_string(),
    }
}

impl BridgeConfig {
    /// The defaults for the default experiment.
    pub fn default_config() -> Result<Self, ConfigError> {
        Self::from_toml_str("", "<defaults>").map(|(config, _)| config)
    }

    /// Reads a config file: `[igtl]` and the experiment sections.
    pub fn from_path(path: &Path) -> Result<(Self, Experiment), ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Read {
            path: path.to_path_buf(),
            cause,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses config text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<(Self, Experiment), ConfigError> {
        let parse = |message: String| ConfigError::Parse {
            origin: origin.to_string(),
            message,
        };
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| parse(e.to_string()))?;
        let section: IgtlSection = match table.remove(SECTION) {
            Some(value) => value
                .try_into()
                .map_err(|e: toml::de::Error| parse(format!("[igtl]: {e}")))?,
            None => IgtlSection::default(),
        };
        let config: Config = if table.is_empty() {
            Config::default()
        } else {
            // The other sections, as the board reads them (no line numbers past this point).
            toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| parse(e.to_string()))?
        };
        let experiment = Experiment::from_config(&config, origin)?;
        Ok((Self::validate(section, &experiment, origin)?, experiment))
    }

    fn validate(
        s: IgtlSection,
        experiment: &Experiment,
        origin: &str,
    ) -> Result<Self, ConfigError> {
        let supervisor = experiment.supervisor;
        let (low_mm, high_mm) = (
            supervisor.braking_margin_m.max(0.0) * 1e3,
            (supervisor.stroke_m - supervisor.braking_margin_m.max(0.0)) * 1e3,
        );
        let limits = format!(
            "{AXES} value(s) within the stroke less the braking margin, {low_mm} to {high_mm} mm"
        );
        let axes = |key: &str,
                    value: Option<Vec<f64>>,
                    default: f64|
         -> Result<[f64; AXES], ConfigError> {
            match value {
                None => Ok([default; AXES]),
                Some(v)
                    if v.len() == AXES
                        && v.iter()
                            .all(|x| x.is_finite() && (low_mm..=high_mm).contains(x)) =>
                {
                    let mut out = [0.0; AXES];
                    out.copy_from_slice(&v);
                    Ok(out)
                }
                Some(v) => Err(invalid(origin, key, v, &limits)),
            }
        };
        let workspace_min_mm = axes("workspace_min_mm", s.workspace_min_mm, low_mm)?;
        let workspace_max_mm = axes("workspace_max_mm", s.workspace_max_mm, high_mm)?;
        if workspace_min_mm
            .iter()
            .zip(&workspace_max_mm)
            .any(|(a, b)| a > b)
        {
            return Err(invalid(
                origin,
                "workspace_max_mm",
                workspace_max_mm,
                "values at or above workspace_min_mm",
            ));
        }
        let home_mm = axes("home_mm", s.home_mm, workspace_min_mm[0])?;
        if home_mm
            .iter()
            .zip(workspace_min_mm.iter().zip(&workspace_max_mm))
            .any(|(h, (a, b))| h < a || h > b)
        {
            return Err(invalid(
                origin,
                "home_mm",
                home_mm,
                "a point within the workspace",
            ));
        }
        let registration = match s.registration {
            None => crate::Registration::IDENTITY,
            Some(m) => crate::Registration::new(m).map_err(|why| {
                invalid(
                    origin,
                    "registration",
                    m,
                    &format!("a 4x4 rigid or affine transform, rows, last row 0 0 0 1 ({why})"),
                )
            })?,
        };
        let positive = |key: &str, value: f64, max: f64| {
            if value.is_finite() && value > 0.0 && value <= max {
                Ok(value)
            } else {
                Err(invalid(
                    origin,
                    key,
                    value,
                    &format!("a number > 0 and at most {max}"),
                ))
            }
        };
        let pose_rate_hz = positive("pose_rate_hz", s.pose_rate_hz.unwrap_or(20.0), 1000.0)?;
        let watchdog_s = f64::from(supervisor.watchdog_ticks) * supervisor.period_s;
        if supervisor.watchdog_ticks > 0 && 2.0 / pose_rate_hz > watchdog_s {
            return Err(invalid(
                origin,
                "pose_rate_hz",
                pose_rate_hz,
                &format!(
                    "at least {} Hz: the bridge polls the board at this rate, twice within [supervisor] watchdog_s = {watchdog_s}",
                    2.0 / watchdog_s
                ),
            ));
        }
        let max_speed_mm_s = positive("max_speed_mm_s", s.max_speed_mm_s.unwrap_or(40.0), 1000.0)?;
        let max_body = s.max_body_bytes.unwrap_or(4096);
        if !(64..=1 << 20).contains(&max_body) {
            return Err(invalid(
                origin,
                "max_body_bytes",
                max_body,
                "64 to 1048576 bytes",
            ));
        }
        Ok(Self {
            registration,
            workspace_min_mm,
            workspace_max_mm,
            home_mm,
            pose_rate_hz,
            max_speed_mm_s,
            max_body_bytes: max_body as usize,
            supervisor,
            band_m: experiment.metrics.band_m,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_follow_the_stroke_and_the_braking_margin() {
        let c = BridgeConfig::default_config().unwrap();
        assert_eq!(c.registration, crate::Registration::IDENTITY);
        assert!((c.workspace_min_mm[0] - 2.0).abs() < 1e-9);
        assert!((c.workspace_max_mm[0] - 112.0).abs() < 1e-9);
        assert_eq!(c.home_mm, c.workspace_min_mm);
    }

    #[test]
    fn bad_keys_are_named() {
        let error = |text: &str| {
            BridgeConfig::from_toml_str(text, "t.toml")
                .unwrap_err()
                .to_string()
        };
        let e = error("[igtl]\nworkspace_max_mm = [200.0]\n");
        assert!(e.contains("workspace_max_mm") && e.contains("112"), "{e}");
        let e = error("[igtl]\nregistration = [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]\n");
        assert!(e.contains("registration") && e.contains("last row"), "{e}");
        let e = error("[igtl]\nregistration = [[0,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n");
        assert!(e.contains("singular"), "{e}");
        let e = error("[igtl]\nspeed = 3\n");
        assert!(e.contains("unknown field") && e.contains("speed"), "{e}");
        let e = error("[igtl]\npose_rate_hz = 0\n");
        assert!(e.contains("pose_rate_hz"), "{e}");
        let e = error("[supervisor]\nwatchdog_s = 0.05\n[igtl]\npose_rate_hz = 20\n");
        assert!(
            e.contains("pose_rate_hz") && e.contains("at least 40 Hz"),
            "{e}"
        );
        let e = error("[plant]\nstroke_m = -1\n");
        assert!(e.contains("stroke_m"), "{e}");
    }

    #[test]
    fn the_experiment_sections_still_apply() {
        let (c, experiment) =
            BridgeConfig::from_toml_str("[plant]\nstroke_m = 0.2\n[igtl]\nhome_mm = [50]\n", "t")
                .unwrap();
        assert!((experiment.plant.rig.stroke_m - 0.2).abs() < 1e-12);
        assert!((c.workspace_max_mm[0] - 198.0).abs() < 1e-9);
        assert_eq!(c.home_mm, [50.0]);
    }
}
