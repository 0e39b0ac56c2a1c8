//! The experiment config (TOML), as `DESIGN.md` specifies it: `[plant]`, `[controller]`,
//! `[trajectory]`, `[run]` and `[metrics]`. Every key is optional and has the default shown in
//! the README; unknown keys, wrong types and values out of range are refused with the file,
//! the key and what is accepted.
//!
//! Decisions where the thesis is silent (all configurable):
//! - the law's model (`model_*`) defaults to the plant's own values (moving plus added mass,
//!   viscous friction plus damper, forward Coulomb friction): a perfect model unless a key
//!   says otherwise;
//! - gains come from the `gains` preset for the chosen `scheme`; single keys override them;
//! - `[metrics] rms_window_start_s` defaults to 1 s (half the run if shorter): RMS and maximum
//!   error exclude the convergence from the initial error (the thesis does not state its
//!   window).

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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
        /// The file (or "<inline>").
        origin: String,
        /// toml's message, with line, column and the accepted keys or values.
        message: String,
    },
    /// A value is out of range.
    #[error("invalid config {origin}: [{section}] {key} = {value}: expected {accepted}")]
    Invalid {
        /// The file (or "<inline>").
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

/// Valve model names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValveName {
    /// Chamber pressure equals the command.
    Ideal,
    /// First order plus dead time (eq. 3.9).
    Fopdt,
    /// Two first-order lags (eq. 3.11).
    SecondOrder,
}

/// Scheme names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SchemeName {
    /// Scheme 1.
    Smc1,
    /// Scheme 2.
    Smc2,
    /// Scheme 3.
    Smc3,
}

/// Gain preset names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PresetName {
    /// Table 4.1.
    #[serde(rename = "table_4_1")]
    Table4_1,
    /// Table 5.13.
    #[serde(rename = "table_5_13")]
    Table5_13,
    /// Table 4.1 with scheme 3 at k = 100, d = 0.015.
    #[serde(rename = "chapter_5_weights")]
    Chapter5Weights,
}

/// Velocity estimator names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorName {
    /// One-period backward difference.
    Difference,
    /// Backward difference through a first-order low-pass.
    Filtered,
}

/// Trajectory kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryKind {
    /// A step to `target_mm`.
    Step,
    /// `amplitude_mm sin(2 pi frequency_hz t) + offset_mm`.
    Sine,
    /// Piecewise linear through `[[trajectory.points]]`.
    Points,
}

/// Execution modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlMode {
    /// The law runs once per control period, zero-order hold: what the board does.
    Sampled,
    /// The law runs at every integrator step on the true state: what a variable-step
    /// simulation of the continuous law does (the thesis's Matlab model).
    Continuous,
}

/// How the plant is advanced between control ticks in sampled mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantIntegratorName {
    /// The exact per-tick solution (closed form, adaptive segments where not linear).
    Exact,
    /// Every sliding segment adaptive at `integrator_tolerance` (a reference).
    Adaptive,
    /// The former fixed-step integrator, `integrator_substeps` steps per period (a reference).
    FixedStep,
}

/// `[plant]`: the simulated rig.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Moving mass without weights, kg.
    pub moving_mass_kg: f64,
    /// Weights on the carriage, kg.
    pub added_mass_kg: f64,
    /// Viscous friction, N s/m (forward, and backward unless overridden).
    pub viscous_friction_ns_per_m: f64,
    /// Viscous friction moving backward, N s/m (default: as forward).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub viscous_friction_backward_ns_per_m: Option<f64>,
    /// Coulomb friction, N.
    pub coulomb_friction_n: f64,
    /// Coulomb friction moving backward, N (default: as forward).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coulomb_friction_backward_n: Option<f64>,
    /// Static (breakaway) friction, N; at least the Coulomb friction.
    pub static_friction_n: f64,
    /// Static friction pushing backward, N (default: as forward).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub static_friction_backward_n: Option<f64>,
    /// Extra Coulomb and static friction at the back cap, N (thesis 5.3).
    pub back_cap_extra_friction_n: f64,
    /// Length over which the back-cap extra falls to zero, m.
    pub back_cap_zone_m: f64,
    /// Damper in parallel, N s/m (adds to viscous friction).
    pub damper_ns_per_m: f64,
    /// Bore diameter, m.
    pub bore_diameter_m: f64,
    /// Rod diameter, m (an assumption: not in the thesis).
    pub rod_diameter_m: f64,
    /// Stroke, m.
    pub stroke_m: f64,
    /// Maximum chamber pressure, Pa gauge.
    pub max_pressure_pa: f64,
    /// Constant-force spring, N (positive pulls back).
    pub spring_force_n: f64,
    /// Valve model.
    pub valve: ValveName,
    /// Valve static gain.
    pub valve_gain: f64,
    /// Valve time constant, s.
    pub valve_time_constant_s: f64,
    /// Valve dead time, s (fopdt) or second time constant (second_order).
    pub valve_dead_time_s: f64,
    /// Encoder resolution, counts per inch (0 = perfect).
    pub encoder_counts_per_inch: f64,
    /// End-stop cushion stiffness, N/m.
    pub end_stop_stiffness_n_per_m: f64,
    /// End-stop cushion damping, N s/m.
    pub end_stop_damping_ns_per_m: f64,
    /// Pressure sensor range, Pa.
    pub pressure_sensor_range_pa: f64,
    /// Pressure sensor output at full range, V.
    pub pressure_sensor_full_scale_v: f64,
    /// Pressure sensor noise (standard deviation), Pa.
    pub pressure_sensor_noise_pa: f64,
    /// Load cell range (both ways), N.
    pub load_cell_range_n: f64,
    /// Load cell output at full range, V.
    pub load_cell_full_scale_v: f64,
    /// Load cell noise (standard deviation), N.
    pub load_cell_noise_n: f64,
    /// ADC resolution of the analog inputs, bits (0 = none).
    pub adc_bits: u32,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            moving_mass_kg: 0.268,
            added_mass_kg: 0.0,
            viscous_friction_ns_per_m: 22.8,
            viscous_friction_backward_ns_per_m: None,
            coulomb_friction_n: 0.8,
            coulomb_friction_backward_n: None,
            static_friction_n: 0.9,
            static_friction_backward_n: None,
            back_cap_extra_friction_n: 0.0,
            back_cap_zone_m: 0.02,
            damper_ns_per_m: 0.0,
            bore_diameter_m: 0.0093,
            rod_diameter_m: 0.003175,
            stroke_m: 0.114,
            max_pressure_pa: 689_476.0,
            spring_force_n: 0.0,
            valve: ValveName::Fopdt,
            valve_gain: 1.0,
            valve_time_constant_s: 0.02,
            valve_dead_time_s: 0.0,
            encoder_counts_per_inch: 2000.0,
            end_stop_stiffness_n_per_m: 1.0e5,
            end_stop_damping_ns_per_m: 50.0,
            pressure_sensor_range_pa: 689_476.0,
            pressure_sensor_full_scale_v: 5.0,
            pressure_sensor_noise_pa: 0.0,
            load_cell_range_n: 44.482_216,
            load_cell_full_scale_v: 10.0,
            load_cell_noise_n: 0.0,
            adc_bits: 10,
        }
    }
}

/// `[controller]`: the law, its gains and its model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Which scheme.
    pub scheme: SchemeName,
    /// Gain preset; the single gains below override it.
    pub gains: PresetName,
    /// Sliding-line slope, 1/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// Switching gain.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k: Option<f64>,
    /// Boundary-layer width, m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub boundary: Option<f64>,
    /// Scheme 2 exponent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exponent: Option<f64>,
    /// Scheme 3 constant-rate term, m/s².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub zeta: Option<f64>,
    /// Mass the law believes, kg (default: the plant's moving plus added mass).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_mass_kg: Option<f64>,
    /// Viscous friction the law believes, N s/m (default: the plant's, damper included).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_viscous_friction_ns_per_m: Option<f64>,
    /// Coulomb friction the law believes, N (default: the plant's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_coulomb_friction_n: Option<f64>,
    /// Velocity estimator (sampled mode).
    pub velocity_estimator: EstimatorName,
    /// Cut-off of the filtered estimator, Hz.
    pub velocity_filter_cutoff_hz: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            scheme: SchemeName::Smc2,
            gains: PresetName::Table4_1,
            lambda: None,
            k: None,
            boundary: None,
            exponent: None,
            zeta: None,
            model_mass_kg: None,
            model_viscous_friction_ns_per_m: None,
            model_coulomb_friction_n: None,
            velocity_estimator: EstimatorName::Difference,
            velocity_filter_cutoff_hz: 100.0,
        }
    }
}

/// One point of a point-list trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointConfig {
    /// Time, s.
    pub t_s: f64,
    /// Position, mm.
    pub position_mm: f64,
}

/// `[trajectory]`: the tracking function.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryConfig {
    /// Kind.
    pub kind: TrajectoryKind,
    /// Step target, mm.
    pub target_mm: f64,
    /// Step time, s.
    pub step_time_s: f64,
    /// Sine amplitude, mm.
    pub amplitude_mm: f64,
    /// Sine frequency, Hz.
    pub frequency_hz: f64,
    /// Sine offset, mm.
    pub offset_mm: f64,
    /// Where the piston starts, at rest, mm.
    pub initial_position_mm: f64,
    /// Points of a point list, in increasing time.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<PointConfig>,
}

impl Default for TrajectoryConfig {
    fn default() -> Self {
        Self {
            kind: TrajectoryKind::Step,
            target_mm: 38.1,
            step_time_s: 0.0,
            amplitude_mm: 25.4,
            frequency_hz: 0.05,
            offset_mm: 29.21,
            initial_position_mm: 0.0,
            points: Vec::new(),
        }
    }
}

/// `[run]`: duration, execution mode, rates, seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Simulated time, s.
    pub duration_s: f64,
    /// Execution mode.
    pub control: ControlMode,
    /// Control rate, Hz (also the trace's row rate).
    pub control_rate_hz: f64,
    /// Integrator steps per control period: continuous mode, and sampled mode with
    /// `plant_integrator = "fixed_step"` (the exact step ignores it).
    pub integrator_substeps: u32,
    /// Sampled mode's plant integrator.
    pub plant_integrator: PlantIntegratorName,
    /// Relative tolerance of the adaptive integration.
    pub integrator_tolerance: f64,
    /// Seed of the sensor noise.
    pub seed: u64,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            duration_s: 2.0,
            control: ControlMode::Sampled,
            control_rate_hz: 1000.0,
            integrator_substeps: 20,
            plant_integrator: PlantIntegratorName::Exact,
            integrator_tolerance: 1e-10,
            seed: 1,
        }
    }
}

/// `[metrics]`: the band and the windows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsConfig {
    /// Accuracy band of `time_to_band_s`, mm.
    pub band_mm: f64,
    /// Start of the RMS and maximum-error window, s (default: 1 s, or half the run if that
    /// is shorter).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rms_window_start_s: Option<f64>,
    /// Length of the final window over which the steady-state position is averaged, s.
    pub settle_window_s: f64,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self {
            band_mm: 0.1,
            rms_window_start_s: None,
            settle_window_s: 0.2,
        }
    }
}

/// `[lock]`: the rod lock (thesis chapter 6) and when the supervisor engages it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LockConfig {
    /// A lock is fitted.
    pub present: bool,
    /// Force it holds, N.
    pub holding_force_n: f64,
    /// From the command to holding, s.
    pub engage_delay_s: f64,
    /// From the command to open, s.
    pub release_delay_s: f64,
    /// Engage once the position has settled within the band.
    pub engage_on_settle: bool,
    /// The position must change by less than this ...
    pub settle_threshold_mm: f64,
    /// ... over this window, s.
    pub settle_window_s: f64,
}

impl Default for LockConfig {
    fn default() -> Self {
        Self {
            present: false,
            holding_force_n: 30.0,
            engage_delay_s: 0.02,
            release_delay_s: 0.02,
            engage_on_settle: true,
            settle_threshold_mm: 0.0127,
            settle_window_s: 0.2,
        }
    }
}

/// `[supervisor]`: the board's safety checks (sampled mode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorSection {
    /// Highest commanded pressure, Pa (default: the plant's maximum).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_pressure_pa: Option<f64>,
    /// Distance kept from each end of the stroke, mm.
    pub braking_margin_mm: f64,
    /// Slower than this toward an end is no hazard, m/s.
    pub braking_min_speed_mps: f64,
    /// Run the checks (false: only clamp the pressure, as a bare law).
    pub enabled: bool,
    /// Overshoot guard, mm (0: off).
    pub overshoot_guard_mm: f64,
    /// Host silence that trips the watchdog, s (0: off).
    pub watchdog_s: f64,
    /// Largest plausible encoder change in one period, mm (2.5 mm per 1 ms is 2.5 m/s).
    pub encoder_max_step_mm: f64,
    /// Driven with no count change this long: encoder lost, s (0: off).
    pub encoder_lost_s: f64,
    /// Persistence of a sensor at its rail, s.
    pub sensor_window_s: f64,
    /// Pressure residual against the valve model that counts, Pa.
    pub pressure_residual_pa: f64,
    /// Persistence of a pressure residual, s (0: off).
    pub pressure_residual_window_s: f64,
}

impl Default for SupervisorSection {
    fn default() -> Self {
        Self {
            max_pressure_pa: None,
            braking_margin_mm: 2.0,
            braking_min_speed_mps: 0.02,
            enabled: true,
            overshoot_guard_mm: 0.0,
            watchdog_s: 0.0,
            encoder_max_step_mm: 2.5,
            encoder_lost_s: 0.02,
            sensor_window_s: 0.005,
            pressure_residual_pa: 137_895.0,
            pressure_residual_window_s: 0.05,
        }
    }
}

/// Fault kinds of `[[faults]]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultName {
    /// The encoder count jumps by `counts`.
    EncoderJump,
    /// The encoder stops counting.
    EncoderLost,
    /// Pressure sensor `chamber` reads its rail.
    PressureSensorDisconnected,
    /// The load cell reads its rail.
    LoadCellSaturated,
    /// A force `force_n` on the carriage.
    ExternalForce,
    /// The supply drops to `supply_pa`.
    SupplyLoss,
    /// Valve `chamber` freezes.
    StuckValve,
    /// The host stops talking.
    HostSilent,
}

/// One `[[faults]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    /// What goes wrong.
    pub kind: FaultName,
    /// When, s.
    pub start_s: f64,
    /// encoder_jump: counts added (default 500).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counts: Option<i64>,
    /// pressure_sensor_disconnected, stuck_valve: chamber 1 or 2 (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chamber: Option<u8>,
    /// external_force: force, N (positive extends; required).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_n: Option<f64>,
    /// supply_loss: remaining supply, Pa (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supply_pa: Option<f64>,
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

impl Config {
    /// Parses TOML text; `origin` names it in errors (a path or "<inline>").
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })
    }

    /// Reads and parses a TOML file.
    pub fn from_path(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Read {
            path: path.to_path_buf(),
            cause,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// The config as TOML (every key, defaults filled in).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }
}
