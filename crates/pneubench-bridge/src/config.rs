//! The stage config: `[igtl]` (the link and the registration), the experiment sections the
//! boards share, and for a stage of several axes one `[[axes]]` table per axis.
//!
//! ```toml
//! [igtl]
//! # Image (RAS, mm) to stage (mm), row by row; the last row is 0 0 0 1. Default: identity.
//! registration = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
//! # TRANSFORM pose messages per second (STATUS on every change and once a second); the
//! # bridge polls every axis at this rate.
//! pose_rate_hz = 20.0
//! # Fastest planned speed of a move on each axis, mm/s (an axis may set its own).
//! max_speed_mm_s = 40.0
//! # Largest body accepted, bytes (larger: a STATUS error and the link closed).
//! max_body_bytes = 4096
//! # One-axis stage only (without [[axes]]): its workspace and home, one value each.
//! workspace_min_mm = [2.0]
//! workspace_max_mm = [112.0]
//! home_mm = [2.0]
//!
//! [[axes]]                     # one table per axis, 1 to 4 of them
//! name = "x"                   # in STATUS texts, unique; default "axis N"
//! board = "sim"                # "sim" (simulated here), a board URL; default: --connect
//! board_axis = 0               # the axis of that board (a board of several axes); default 0
//! direction = [1, 0, 0]        # in the stage frame; default the N-th unit vector (axis 4: z)
//! share = 1.0                  # weight in a redundant motion (crate::frame); default 1
//! workspace_min_mm = 2.0       # default: the stroke less the braking margin at each end
//! workspace_max_mm = 112.0
//! home_mm = 2.0                # STRING "home"; default workspace_min_mm
//! max_speed_mm_s = 40.0        # default [igtl] max_speed_mm_s
//! [axes.plant]                 # this axis's experiment sections, over the shared ones
//! added_mass_kg = 0.2
//! ```
//!
//! Without `[[axes]]` the stage has one axis along stage x whose experiment is the file's own
//! sections (every config written before the stage had several axes means what it meant).
//! With `[[axes]]`, each axis's experiment is the shared sections merged key by key with its
//! own (`[axes.plant]`, `[axes.supervisor]`, ...): its rig, law and supervisor, and, for a
//! simulated board, the board itself; for a board URL they must be what that board was given
//! (stroke, braking margin, band), as for the one-axis stage.

pub use crate::frame::MAX_AXES;
use crate::frame::StageFrame;
use pneubench_core::supervisor::SupervisorConfig;
use pneubench_sim::Experiment;
use pneubench_sim::config::{Config, ConfigError, merge_tables};
use serde::Deserialize;
use std::path::Path;

/// The keys of an `[[axes]]` table besides its experiment sections.
const AXIS_KEYS: [&str; 9] = [
    "name",
    "board",
    "board_axis",
    "direction",
    "share",
    "workspace_min_mm",
    "workspace_max_mm",
    "home_mm",
    "max_speed_mm_s",
];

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

/// An `[[axes]]` table's own keys, as written.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisSection {
    name: Option<String>,
    board: Option<String>,
    board_axis: Option<u8>,
    direction: Option<[f64; 3]>,
    share: Option<f64>,
    workspace_min_mm: Option<f64>,
    workspace_max_mm: Option<f64>,
    home_mm: Option<f64>,
    max_speed_mm_s: Option<f64>,
}

/// Where an axis's board is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BoardSpec {
    /// Simulated in this process from the axis's experiment ([`crate::SimStage`]).
    Simulated,
    /// A board at a URL (`tcp://HOST:PORT`, `serial:///dev/ttyX?baud=N`).
    Url(String),
}

/// One validated axis.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisConfig {
    /// Its name in STATUS texts.
    pub name: String,
    /// Its board; `None`: the `--connect` URL.
    pub board: Option<BoardSpec>,
    /// Its axis on that board (0 unless the board has several axes). Simulated axes that set
    /// it make one simulated board of several axes together ([`crate::SimStage`]).
    pub board_axis: Option<u8>,
    /// Its unit direction in the stage frame.
    pub direction: [f64; 3],
    /// Its weight in a redundant motion ([`crate::frame`]).
    pub share: f64,
    /// Lowest reachable target, axis mm.
    pub workspace_min_mm: f64,
    /// Highest reachable target, axis mm.
    pub workspace_max_mm: f64,
    /// STRING "home" target, axis mm.
    pub home_mm: f64,
    /// Fastest planned speed, mm/s.
    pub max_speed_mm_s: f64,
    /// Its supervisor's settings (stroke, margins, stopping distance).
    pub supervisor: SupervisorConfig,
    /// Band within which its target counts as reached, m (`[metrics] band_mm`).
    pub band_m: f64,
    /// Its experiment (rig, law, supervisor), which a simulated board runs.
    pub experiment: Experiment,
}

/// A validated bridge config.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeConfig {
    /// Image to stage, mm.
    pub registration: crate::Registration,
    /// The axes' directions and the map of stage points to them.
    pub frame: StageFrame,
    /// The axes, axis 1 first.
    pub axes: Vec<AxisConfig>,
    /// Pose messages per second.
    pub pose_rate_hz: f64,
    /// Largest body accepted, bytes.
    pub max_body_bytes: usize,
}

const SECTION: &str = "igtl";

pub(crate) fn invalid(
    origin: &str,
    section: &'static str,
    key: &str,
    value: impl std::fmt::Debug,
    accepted: &str,
) -> ConfigError {
    ConfigError::Invalid {
        origin: origin.to_string(),
        section,
        key: key.to_string(),
        value: format!("{value:?}"),
        accepted: accepted.to_string(),
    }
}

fn parse_error(origin: &str, message: String) -> ConfigError {
    ConfigError::Parse {
        origin: origin.to_string(),
        message,
    }
}

fn positive(
    origin: &str,
    section: &'static str,
    key: &str,
    value: f64,
    max: f64,
) -> Result<f64, ConfigError> {
    if value.is_finite() && value > 0.0 && value <= max {
        Ok(value)
    } else {
        Err(invalid(
            origin,
            section,
            key,
            value,
            &format!("a number > 0 and at most {max}"),
        ))
    }
}

/// The reachable range of an axis by default: the stroke less the braking margin at each end, mm.
fn stroke_range_mm(s: &SupervisorConfig) -> (f64, f64) {
    let margin = s.braking_margin_m.max(0.0);
    (margin * 1e3, (s.stroke_m - margin) * 1e3)
}

/// An axis's workspace (min, max, home) from the values given, checked against its stroke.
fn workspace(
    given: [Option<f64>; 3],
    supervisor: &SupervisorConfig,
    origin: &str,
    section: &'static str,
    keys: [&str; 3],
    count: usize,
) -> Result<(f64, f64, f64), ConfigError> {
    let (low, high) = stroke_range_mm(supervisor);
    let limits =
        format!("{count} value(s) within the stroke less the braking margin, {low} to {high} mm");
    let within = |key: &str, v: Option<f64>, default: f64| match v {
        None => Ok(default),
        Some(x) if x.is_finite() && (low..=high).contains(&x) => Ok(x),
        Some(x) => Err(invalid(origin, section, key, x, &limits)),
    };
    let min = within(keys[0], given[0], low)?;
    let max = within(keys[1], given[1], high)?;
    if min > max {
        return Err(invalid(
            origin,
            section,
            keys[1],
            max,
            "a value at or above workspace_min_mm",
        ));
    }
    let home = within(keys[2], given[2], min)?;
    if !(min..=max).contains(&home) {
        return Err(invalid(
            origin,
            section,
            keys[2],
            home,
            "a point within the workspace",
        ));
    }
    Ok((min, max, home))
}

/// One `[igtl]` per-axis array of the one-axis stage: absent or one value.
fn one_value(
    origin: &str,
    key: &str,
    v: Option<Vec<f64>>,
    supervisor: &SupervisorConfig,
) -> Result<Option<f64>, ConfigError> {
    match v {
        None => Ok(None),
        Some(v) if v.len() == 1 => Ok(Some(v[0])),
        Some(v) => {
            let (low, high) = stroke_range_mm(supervisor);
            Err(invalid(
                origin,
                SECTION,
                key,
                v,
                &format!(
                    "1 value(s) within the stroke less the braking margin, {low} to {high} mm (a stage of several axes sets them in [[axes]])"
                ),
            ))
        }
    }
}

impl BridgeConfig {
    /// The defaults for the default experiment.
    pub fn default_config() -> Result<Self, ConfigError> {
        Self::from_toml_str("", "<defaults>").map(|(config, _)| config)
    }

    /// Reads a config file: `[igtl]`, the experiment sections, `[[axes]]`.
    pub fn from_path(path: &Path) -> Result<(Self, Experiment), ConfigError> {
        let text =
            pneubench_sim::config::read_bounded(path, pneubench_sim::config::MAX_CONFIG_BYTES)
                .map_err(|cause| ConfigError::Read {
                    path: path.to_path_buf(),
                    cause,
                })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses config text; `origin` names it in errors. Returns axis 1's experiment beside
    /// the config.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<(Self, Experiment), ConfigError> {
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| parse_error(origin, e.to_string()))?;
        let section: IgtlSection = match table.remove(SECTION) {
            Some(value) => value
                .try_into()
                .map_err(|e: toml::de::Error| parse_error(origin, format!("[igtl]: {e}")))?,
            None => IgtlSection::default(),
        };
        let axes = match table.remove("axes") {
            None => None,
            Some(toml::Value::Array(list)) => Some(list),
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
        let max_speed = section.max_speed_mm_s.unwrap_or(40.0);
        positive(origin, SECTION, "max_speed_mm_s", max_speed, 1000.0)?;
        let axes = match axes {
            None => vec![Self::single_axis(&section, table, origin, max_speed)?],
            Some(list) => Self::several_axes(&section, &table, list, origin, max_speed)?,
        };
        let config = Self::finish(section, axes, origin)?;
        let experiment = config.axes[0].experiment.clone();
        Ok((config, experiment))
    }

    /// The stage without `[[axes]]`: one axis along x, the file's own experiment.
    fn single_axis(
        s: &IgtlSection,
        table: toml::Table,
        origin: &str,
        max_speed: f64,
    ) -> Result<AxisConfig, ConfigError> {
        let config = Config::from_table(table, origin)?;
        let experiment = Experiment::from_config(&config, origin)?;
        let supervisor = experiment.supervisor;
        let given = [
            one_value(
                origin,
                "workspace_min_mm",
                s.workspace_min_mm.clone(),
                &supervisor,
            )?,
            one_value(
                origin,
                "workspace_max_mm",
                s.workspace_max_mm.clone(),
                &supervisor,
            )?,
            one_value(origin, "home_mm", s.home_mm.clone(), &supervisor)?,
        ];
        let (min, max, home) = workspace(
            given,
            &supervisor,
            origin,
            SECTION,
            ["workspace_min_mm", "workspace_max_mm", "home_mm"],
            1,
        )?;
        Ok(AxisConfig {
            name: "axis 1".into(),
            board: None,
            board_axis: None,
            direction: [1.0, 0.0, 0.0],
            share: 1.0,
            workspace_min_mm: min,
            workspace_max_mm: max,
            home_mm: home,
            max_speed_mm_s: max_speed,
            supervisor,
            band_m: experiment.metrics.band_m,
            experiment,
        })
    }

    /// The axes of `[[axes]]`, each over the shared sections `base`.
    fn several_axes(
        s: &IgtlSection,
        base: &toml::Table,
        list: Vec<toml::Value>,
        origin: &str,
        max_speed: f64,
    ) -> Result<Vec<AxisConfig>, ConfigError> {
        for (key, value) in [
            ("workspace_min_mm", &s.workspace_min_mm),
            ("workspace_max_mm", &s.workspace_max_mm),
            ("home_mm", &s.home_mm),
        ] {
            if let Some(v) = value {
                return Err(invalid(
                    origin,
                    SECTION,
                    key,
                    v,
                    "no value here with [[axes]]: each axis sets its own",
                ));
            }
        }
        if list.is_empty() || list.len() > MAX_AXES {
            return Err(parse_error(
                origin,
                format!(
                    "[[axes]]: {} tables; a stage has 1 to {MAX_AXES} axes",
                    list.len()
                ),
            ));
        }
        let mut axes = Vec::with_capacity(list.len());
        for (i, value) in list.into_iter().enumerate() {
            let n = i + 1;
            let here = format!("{origin}, axis {n}");
            let toml::Value::Table(mut entry) = value else {
                return Err(parse_error(&here, "[[axes]] entries must be tables".into()));
            };
            let mut own = toml::Table::new();
            for key in AXIS_KEYS {
                if let Some(v) = entry.remove(key) {
                    own.insert(key.to_string(), v);
                }
            }
            if let Some((key, _)) = entry
                .iter()
                .find(|(k, v)| !v.is_table() && k.as_str() != "faults")
            {
                return Err(parse_error(
                    &here,
                    format!(
                        "[[axes]]: unknown key `{key}` (accepted: {}, or an experiment section such as [axes.plant])",
                        AXIS_KEYS.join(", ")
                    ),
                ));
            }
            let a: AxisSection =
                toml::Value::Table(own)
                    .try_into()
                    .map_err(|e: toml::de::Error| {
                        parse_error(&here, format!("[[axes]]: {}", e.message()))
                    })?;
            let mut merged = base.clone();
            merge_tables(&mut merged, &entry);
            let config = Config::from_table(merged, &here)?;
            let experiment = Experiment::from_config(&config, &here)?;
            let supervisor = experiment.supervisor;
            let (min, max, home) = workspace(
                [a.workspace_min_mm, a.workspace_max_mm, a.home_mm],
                &supervisor,
                &here,
                "axes",
                ["workspace_min_mm", "workspace_max_mm", "home_mm"],
                1,
            )?;
            let board = match a.board.as_deref() {
                None => None,
                Some("sim") => Some(BoardSpec::Simulated),
                Some(url) if url.starts_with("tcp://") || url.starts_with("serial://") => {
                    Some(BoardSpec::Url(url.to_string()))
                }
                Some(other) => {
                    return Err(invalid(
                        &here,
                        "axes",
                        "board",
                        other,
                        "\"sim\", tcp://HOST:PORT or serial:///dev/ttyX?baud=N",
                    ));
                }
            };
            let mut direction = [0.0; 3];
            direction[i.min(2)] = 1.0;
            let share = positive(&here, "axes", "share", a.share.unwrap_or(1.0), 1e6)?;
            let name = a.name.unwrap_or_else(|| format!("axis {n}"));
            if let Some(first) = axes.iter().position(|b: &AxisConfig| b.name == name) {
                return Err(invalid(
                    &here,
                    "axes",
                    "name",
                    &name,
                    &format!("a name no other axis has (axis {} is {name:?})", first + 1),
                ));
            }
            let max_speed_mm_s = positive(
                &here,
                "axes",
                "max_speed_mm_s",
                a.max_speed_mm_s.unwrap_or(max_speed),
                1000.0,
            )?;
            axes.push(AxisConfig {
                name,
                board,
                board_axis: a.board_axis,
                direction: a.direction.unwrap_or(direction),
                share,
                workspace_min_mm: min,
                workspace_max_mm: max,
                home_mm: home,
                max_speed_mm_s,
                supervisor,
                band_m: experiment.metrics.band_m,
                experiment,
            });
        }
        Ok(axes)
    }

    /// The checks over the whole stage.
    fn finish(s: IgtlSection, axes: Vec<AxisConfig>, origin: &str) -> Result<Self, ConfigError> {
        crate::config_board::check_board_axes(&axes, origin)?;
        let directions: Vec<[f64; 3]> = axes.iter().map(|a| a.direction).collect();
        let shares: Vec<f64> = axes.iter().map(|a| a.share).collect();
        let frame = StageFrame::with_shares(&directions, &shares).map_err(|why| {
            invalid(
                origin,
                "axes",
                "direction",
                &directions,
                &format!(
                    "finite directions, linearly independent or spanning all three dimensions ({why})"
                ),
            )
        })?;
        let registration = match s.registration {
            None => crate::Registration::IDENTITY,
            Some(m) => crate::Registration::new(m).map_err(|why| {
                invalid(
                    origin,
                    SECTION,
                    "registration",
                    m,
                    &format!("a 4x4 rigid or affine transform, rows, last row 0 0 0 1 ({why})"),
                )
            })?,
        };
        let pose_rate_hz = positive(
            origin,
            SECTION,
            "pose_rate_hz",
            s.pose_rate_hz.unwrap_or(20.0),
            1000.0,
        )?;
        for axis in &axes {
            let supervisor = &axis.supervisor;
            let watchdog_s = f64::from(supervisor.watchdog_ticks) * supervisor.period_s;
            if supervisor.watchdog_ticks > 0 && 2.0 / pose_rate_hz > watchdog_s {
                return Err(invalid(
                    origin,
                    SECTION,
                    "pose_rate_hz",
                    pose_rate_hz,
                    &format!(
                        "at least {} Hz: the bridge polls the board at this rate, twice within [supervisor] watchdog_s = {watchdog_s} ({})",
                        2.0 / watchdog_s,
                        axis.name
                    ),
                ));
            }
        }
        let max_body = s.max_body_bytes.unwrap_or(4096);
        if !(64..=1 << 20).contains(&max_body) {
            return Err(invalid(
                origin,
                SECTION,
                "max_body_bytes",
                max_body,
                "64 to 1048576 bytes",
            ));
        }
        Ok(Self {
            registration,
            frame,
            axes,
            pose_rate_hz,
            max_body_bytes: max_body as usize,
        })
    }

    /// Lowest reachable target per axis, axis mm.
    pub fn workspace_min_mm(&self) -> Vec<f64> {
        self.axes.iter().map(|a| a.workspace_min_mm).collect()
    }

    /// Highest reachable target per axis, axis mm.
    pub fn workspace_max_mm(&self) -> Vec<f64> {
        self.axes.iter().map(|a| a.workspace_max_mm).collect()
    }

    /// The STRING "home" target per axis, axis mm.
    pub fn home_mm(&self) -> Vec<f64> {
        self.axes.iter().map(|a| a.home_mm).collect()
    }
}

#[cfg(test)]
#[path = "config_tests.rs"]
mod tests;
