//! The experiment config (TOML), as `DESIGN.md` specifies it: `[plant]`, `[controller]`,
//! `[trajectory]`, `[run]`, `[metrics]`, `[lock]`, `[supervisor]` and `[[faults]]`. Every key is
//! optional and has the default shown in the README; unknown keys, wrong types and values out
//! of range are refused with the file, the key and what is accepted.
//!
//! One validation layer: [`Config::validate`] checks every key of every section (one module
//! per section, each with its own rules), used or not by the chosen scheme, valve, trajectory
//! kind or supervisor setting, for finiteness and a bounded range, and every count and size
//! against a limit, before anything runs. Files are read with a size limit
//! ([`MAX_CONFIG_BYTES`]).
//!
//! Composition: several files (or tables) merge key by key, later ones over earlier ones
//! (sections merge, every other value, lists included, is replaced); `[plant] rig = "NAME"`
//! puts a built-in rig ([`rigs`]) under the `[plant]` keys given.
//!
//! Decisions where the thesis is silent (all configurable):
//! - the law's model (`model_*`) defaults to the plant's own values (moving plus added mass,
//!   viscous friction plus damper, forward Coulomb friction): a perfect model unless a key
//!   says otherwise;
//! - gains come from the `gains` preset for the chosen `scheme`; single keys override them;
//! - `[metrics] rms_window_start_s` defaults to 1 s (half the run if shorter): RMS and maximum
//!   error exclude the convergence from the initial error (the thesis does not state its
//!   window).

pub mod check;
pub mod controller;
pub mod plant;
pub mod plant_models;
pub mod plant_orifice;
pub mod rigs;
pub mod run;
pub mod safety;
pub mod trajectory;

pub use check::Check;
pub use controller::{ControllerConfig, EstimatorName};
pub use plant::PlantConfig;
pub use pneubench_core::control::{GainPreset, Scheme};
pub use pneubench_core::rig::ValveKind;
pub use run::{
    ContinuousIntegratorName, ControlMode, MAX_ROWS, MetricsConfig, PlantIntegratorName, RunConfig,
};
pub use safety::{FaultConfig, FaultName, LockConfig, SupervisorSection};
pub use trajectory::{PointConfig, TrajectoryConfig, TrajectoryKind};

/// The core's [`Scheme`] under its former config name.
pub type SchemeName = Scheme;
/// The core's [`GainPreset`] under its former config name.
pub type PresetName = GainPreset;
/// The core's [`ValveKind`] under its former config name.
pub type ValveName = ValveKind;

use serde::{Deserialize, Serialize};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Largest config file, bytes: a config is a few kilobytes of text; anything much larger (a
/// device, a log given by mistake) is refused before it is parsed.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// A config could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}: {cause}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        cause: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key or a value of the wrong type.
    #[error("invalid config {origin}: {message}")]
    Parse {
        /// The file (or `"<inline>"`).
        origin: String,
        /// toml's message, with line, column and the accepted keys or values.
        message: String,
    },
    /// A value is out of range.
    #[error("invalid config {origin}: [{section}] {key} = {value}: expected {accepted}")]
    Invalid {
        /// The file (or `"<inline>"`).
        origin: String,
        /// Section name.
        section: &'static str,
        /// Key name.
        key: String,
        /// The value given.
        value: String,
        /// What would be accepted.
        accepted: String,
    },
}

/// Reads a text file of at most `limit` bytes, refusing a larger one (or an endless one such
/// as `/dev/zero`) after reading `limit + 1` bytes, and one that is not UTF-8.
pub fn read_bounded(path: &Path, limit: u64) -> std::io::Result<String> {
    let file = std::fs::File::open(path)?;
    // Room for the whole file (as its size says) from the start: one read takes it, one more
    // sees its end (without the size, the buffer grows read by read).
    let size = file.metadata().map_or(0, |m| m.len()).min(limit);
    let mut bytes = Vec::with_capacity(usize::try_from(size).unwrap_or(0).saturating_add(1));
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(std::io::Error::new(
            std::io::ErrorKind::FileTooLarge,
            format!("larger than the limit of {limit} bytes"),
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        )
    })
}

/// Merges `over` into `base` key by key: tables merge, every other value is replaced.
pub fn merge_tables(base: &mut toml::Table, over: &toml::Table) {
    for (key, value) in over {
        match (base.get_mut(key), value) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(over_inner)) => {
                merge_tables(inner, over_inner)
            }
            _ => {
                base.insert(key.clone(), value.clone());
            }
        }
    }
}

/// A whole experiment config.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// The rig.
    pub plant: PlantConfig,
    /// The law.
    pub controller: ControllerConfig,
    /// The tracking function.
    pub trajectory: TrajectoryConfig,
    /// The run.
    pub run: RunConfig,
    /// The metrics.
    pub metrics: MetricsConfig,
    /// The rod lock.
    pub lock: LockConfig,
    /// The supervisor.
    pub supervisor: SupervisorSection,
    /// Faults to inject.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultConfig>,
}

/// The config name of an enum value (`smc2`, `table_4_1`, `fopdt`, ...).
pub fn name_of<T: Serialize>(value: &T) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(name)) => name,
        _ => String::from("?"),
    }
}

fn parse_error(origin: &str, message: String) -> ConfigError {
    ConfigError::Parse {
        origin: origin.to_string(),
        message,
    }
}

impl Config {
    /// Parses TOML text; `origin` names it in errors (a path or `"<inline>"`). A `[plant] rig`
    /// is resolved.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        // The way of a good config: one parse, to a table, then the typed config from it. Any
        // error, of any kind, takes the checked way below, whose messages carry toml's line
        // and column: a config accepted here is one that way accepts too (the typed config of
        // the table equals that of the text, and a rig only adds `[plant]` keys the text does
        // not give), so only the time differs.
        if let Ok(table) = toml::from_str::<toml::Table>(text) {
            if let Ok(config) = Self::from_table(table, origin) {
                return Ok(config);
            }
        }
        Self::from_toml_str_checked(text, origin)
    }

    /// [`Config::from_toml_str`] the way that names the line and column of an error.
    fn from_toml_str_checked(text: &str, origin: &str) -> Result<Self, ConfigError> {
        // Parsed as a config first, so that errors carry toml's line and column.
        let config: Self = toml::from_str(text).map_err(|e| parse_error(origin, e.to_string()))?;
        if config.plant.rig.is_none() {
            return Ok(config);
        }
        let table: toml::Table =
            toml::from_str(text).map_err(|e| parse_error(origin, e.to_string()))?;
        Self::from_table(table, origin)
    }

    /// A config from a TOML table (a merge of files, a campaign run); resolves `[plant] rig`.
    pub fn from_table(mut table: toml::Table, origin: &str) -> Result<Self, ConfigError> {
        rigs::resolve(&mut table, origin)?;
        // A table built in memory (a campaign's run, a Python dict) has no line to point at:
        // the error names the key instead (`plant.valve: invalid type ...`).
        serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(
            |e: serde_path_to_error::Error<toml::de::Error>| {
                let path = e.path().to_string();
                let message = e.into_inner().message().to_string();
                if path == "." || message.starts_with(&path) {
                    parse_error(origin, message)
                } else {
                    parse_error(origin, format!("{path}: {message}"))
                }
            },
        )
    }

    /// Reads and parses a TOML file (at most [`MAX_CONFIG_BYTES`]).
    pub fn from_path(path: &Path) -> Result<Self, ConfigError> {
        Self::from_toml_str(&read_config(path)?, &path.display().to_string())
    }

    /// Reads several files and merges them key by key, later ones over earlier ones; each file
    /// must be a valid config on its own (so that errors carry its line and column). Errors of
    /// the merged config name every file (`a.toml + b.toml`).
    pub fn from_paths(paths: &[PathBuf]) -> Result<Self, ConfigError> {
        if let [path] = paths {
            // One file: what from_toml_str gives for its text (the same config and errors).
            return Self::from_toml_str(&read_config(path)?, &origin_of(paths));
        }
        let mut merged = toml::Table::new();
        for path in paths {
            let origin = path.display().to_string();
            let text = read_config(path)?;
            toml::from_str::<Self>(&text).map_err(|e| parse_error(&origin, e.to_string()))?;
            let table: toml::Table =
                toml::from_str(&text).map_err(|e| parse_error(&origin, e.to_string()))?;
            merge_tables(&mut merged, &table);
        }
        Self::from_table(merged, &origin_of(paths))
    }

    /// The config as TOML (every key, defaults filled in).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }

    /// Checks every key of every section, used or not, and the limits on counts and sizes.
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let check = Check { origin };
        self.plant.validate(&check)?;
        self.lock.validate(&check)?;
        self.controller.validate(&check, &self.plant)?;
        self.run.validate(&check)?;
        self.trajectory
            .validate(&check, self.plant.stroke_m, self.run.control_rate_hz)?;
        self.metrics.validate(&check, self.run.duration_s)?;
        self.supervisor.validate(&check, &self.plant)?;
        if self.faults.len() > safety::MAX_FAULTS {
            return Err(check.fail(
                "faults",
                "faults",
                format!("{} entries", self.faults.len()),
                &format!("at most {} [[faults]] entries", safety::MAX_FAULTS),
            ));
        }
        for (i, fault) in self.faults.iter().enumerate() {
            fault.validate(&check, i)?;
        }
        self.validate_across(&check)
    }

    /// Rules that join sections.
    fn validate_across(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        // The lines (line_length_m) add to the delays: checked as the plant will use them.
        let plant = self.plant.with_lines_folded();
        let (_, model_dead_s) = self.controller.model_valve(&plant);
        let ticks = (model_dead_s * self.run.control_rate_hz).round();
        if self.controller.scheme.predicts()
            && ticks > (pneubench_core::predictor::MAX_DELAY_TICKS - 1) as f64
        {
            return Err(check.fail(
                "controller",
                "model_valve_dead_time_s",
                model_dead_s,
                &format!(
                    "a dead time of at most {} control periods for the predictor scheme \
                     (model_valve_dead_time_s * [run] control_rate_hz; got {ticks})",
                    pneubench_core::predictor::MAX_DELAY_TICKS - 1
                ),
            ));
        }
        let c = &self.controller;
        if c.dead_time_estimate {
            use pneubench_core::dead_time_estimate::{DeadTimeEstimate, RangeError};
            let most = pneubench_core::dead_time_estimate::MAX_TICKS as f64;
            let span = pneubench_core::dead_time_estimate::MAX_CANDIDATES as f64;
            // Rounded to periods as the board rounds them.
            match DeadTimeEstimate::range_error(
                c.dead_time_estimate_min_s,
                c.dead_time_estimate_max_s,
                self.run.period_s(),
            ) {
                Some(RangeError::TooLong { ticks: hi }) => {
                    return Err(check.fail(
                        "controller",
                        "dead_time_estimate_max_s",
                        c.dead_time_estimate_max_s,
                        &format!(
                            "at most {most} control periods (dead_time_estimate_max_s * [run] \
                             control_rate_hz, rounded; got {hi})"
                        ),
                    ));
                }
                Some(RangeError::TooWide { span: got }) => {
                    return Err(check.fail(
                        "controller",
                        "dead_time_estimate_max_s",
                        c.dead_time_estimate_max_s,
                        &format!(
                            "at most {} control periods above dead_time_estimate_min_s ({span} \
                             candidate dead times; got {got})",
                            span - 1.0,
                        ),
                    ));
                }
                None => {}
            }
        }
        for (key, delay_s) in [
            ("valve_dead_time_s", plant.valve_dead_time_s),
            ("valve_line_delay_s", plant.line_delay_s()),
        ] {
            let steps =
                delay_s * self.run.control_rate_hz * f64::from(self.run.integrator_substeps);
            if steps > plant::MAX_DEAD_TIME_STEPS {
                return Err(check.fail(
                    "plant",
                    key,
                    delay_s,
                    &format!(
                        "a dead time of at most {} integrator steps ({key} * [run] \
                         control_rate_hz * integrator_substeps; got {steps})",
                        plant::MAX_DEAD_TIME_STEPS
                    ),
                ));
            }
        }
        if self.run.control == ControlMode::Continuous && self.controller.scheme.is_linear() {
            return Err(check.fail(
                "controller",
                "scheme",
                format!("\"{}\"", self.controller.scheme.name()),
                "a sliding-mode scheme in [run] control = \"continuous\" (the linear baselines \
                 pid and pva keep state from period to period: they run in \"sampled\" mode)",
            ));
        }
        if self.run.control == ControlMode::Continuous && self.controller.scheme.is_discrete() {
            return Err(check.fail(
                "controller",
                "scheme",
                "\"dsmc\"",
                "a continuous-time scheme in [run] control = \"continuous\" (the discrete-time \
                 scheme dsmc is designed for the sampled loop: it runs in \"sampled\" mode)",
            ));
        }
        if self.run.control == ControlMode::Continuous
            && self.controller.scheme == pneubench_core::Scheme::Psmc
        {
            return Err(check.fail(
                "controller",
                "scheme",
                "\"psmc\"",
                "a scheme without a predictor in [run] control = \"continuous\" (psmc predicts \
                 over the commands the board sent: it runs in \"sampled\" mode; continuous \
                 mode ran scheme 1 with psmc's gains)",
            ));
        }
        if let (ControlMode::Continuous, Some(bias_pa)) =
            (self.run.control, self.controller.bias_pressure_pa)
        {
            return Err(check.fail(
                "controller",
                "bias_pressure_pa",
                bias_pa,
                "absent in [run] control = \"continuous\" (the bias maps the board's command: \
                 it runs in \"sampled\" mode)",
            ));
        }
        if self.run.control == ControlMode::Continuous && self.controller.pressure_loop().is_some()
        {
            let c = &self.controller;
            let (key, value) = if c.pressure_loop_gain > 0.0 {
                ("pressure_loop_gain", c.pressure_loop_gain)
            } else {
                (
                    "pressure_loop_integral_per_s",
                    c.pressure_loop_integral_per_s,
                )
            };
            return Err(check.fail(
                "controller",
                key,
                value,
                "0 in [run] control = \"continuous\" (the pressure loop reads the board's \
                 sensors every period: it runs in \"sampled\" mode)",
            ));
        }
        if self.run.control == ControlMode::Continuous
            && (!self.faults.is_empty() || self.lock.present)
        {
            return Err(check.fail(
                "run",
                "control",
                "\"continuous\"",
                "\"sampled\": faults, the lock and the supervisor act in the board's loop",
            ));
        }
        Ok(())
    }

    /// The effective config: every value the run uses written out (the gains of the preset,
    /// the law's model, the backward friction, the RMS window, the supervisor's pressure), so
    /// that reading it back gives the same run and shows every gain.
    pub fn effective(&self) -> Self {
        let mut c = self.clone();
        let gains = c.controller.gains();
        let model = c.controller.model(&c.plant);
        let ctl = &mut c.controller;
        ctl.lambda = Some(gains.lambda);
        ctl.k = Some(gains.k);
        ctl.boundary = Some(gains.boundary);
        ctl.exponent = Some(gains.exponent);
        ctl.zeta = Some(gains.zeta);
        ctl.model_mass_kg = Some(model.mass_kg);
        ctl.model_viscous_friction_ns_per_m = Some(model.viscous_friction_ns_per_m);
        ctl.model_coulomb_friction_n = Some(model.coulomb_friction_n);
        if ctl.scheme.is_discrete() {
            ctl.model_static_friction_n = Some(ctl.model_static_friction(&c.plant));
        }
        if let Some(bias) = ctl.bias() {
            ctl.bias_min_pressure_pa = Some(bias.min_pa);
        }
        if ctl.scheme.is_linear() {
            let g = ctl.linear_gains();
            ctl.kp = Some(g.kp);
            ctl.ki = Some(g.ki);
            ctl.kd = Some(g.kd);
            ctl.ka = Some(g.ka);
            ctl.integral_limit_n = Some(g.integral_limit_n);
            ctl.integral_zone_mm = Some(g.integral_zone_m * 1000.0);
            ctl.acceleration_cutoff_hz = Some(g.acceleration_cutoff_hz);
        }
        let p = &mut c.plant;
        p.viscous_friction_backward_ns_per_m = Some(p.viscous_backward_ns_per_m());
        p.coulomb_friction_backward_n = Some(p.coulomb_backward_n());
        p.static_friction_backward_n = Some(p.static_backward_n());
        c.metrics.rms_window_start_s = Some(c.metrics.rms_window_start_s(c.run.duration_s));
        c.supervisor.max_pressure_pa = Some(c.supervisor.max_pressure_pa(&c.plant));
        c
    }
}

/// The origin of a merge of files in errors: `a.toml + b.toml`.
pub fn origin_of(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(" + ")
}

fn read_config(path: &Path) -> Result<String, ConfigError> {
    read_bounded(path, MAX_CONFIG_BYTES).map_err(|cause| ConfigError::Read {
        path: path.to_path_buf(),
        cause,
    })
}
