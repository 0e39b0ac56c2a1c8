//! `[run]` (duration, execution mode, rates, seed) and `[metrics]` (the band and the windows).

use super::ConfigError;
use super::check::Check;
use crate::metrics::MetricSettings;
use serde::{Deserialize, Serialize};

/// Most trace rows one experiment may produce (duration times control rate).
pub const MAX_ROWS: f64 = 2.0e6;

/// Highest control rate, Hz.
pub const MAX_CONTROL_RATE_HZ: f64 = 1.0e5;

/// Most integrator steps per control period.
pub const MAX_SUBSTEPS: u32 = 10_000;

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

/// How continuous mode integrates the closed loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContinuousIntegratorName {
    /// Adaptive linearly implicit Rosenbrock-W method (ROS34PW2, order 3) with the analytic
    /// Jacobian and dense output, error control at `continuous_tolerance` and event location
    /// at every kink of the right-hand side (ideal, fopdt and second-order valves without
    /// faults or lock; other rigs take the fixed step).
    Rosenbrock,
    /// The former explicit fixed step, `integrator_substeps` steps per period (a reference).
    FixedStep,
}

/// Tightest and loosest `continuous_tolerance` accepted (the third-order Rosenbrock step
/// takes about 5000 steps per 2 s run at 1e-10, ten times more per three decades tighter).
pub const CONTINUOUS_TOLERANCE: (f64, f64) = (1e-10, 1e-3);

/// Tightest and loosest `integrator_tolerance` accepted.
pub const INTEGRATOR_TOLERANCE: (f64, f64) = (1e-14, 1e-3);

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
    /// Continuous mode's integrator.
    pub continuous_integrator: ContinuousIntegratorName,
    /// Relative local-error tolerance of continuous mode's Rosenbrock integrator (error
    /// weights `tol * (|x| + 0.01 m)` and `tol * (|v| + 0.1 m/s)`).
    pub continuous_tolerance: f64,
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
            continuous_integrator: ContinuousIntegratorName::Rosenbrock,
            continuous_tolerance: 1e-6,
            seed: 1,
        }
    }
}

const RUN: &str = "run";

impl RunConfig {
    /// The control period, s.
    pub fn period_s(&self) -> f64 {
        1.0 / self.control_rate_hz
    }

    /// The number of control periods (of a validated config).
    pub fn periods(&self) -> u64 {
        (self.duration_s * self.control_rate_hz).round() as u64
    }

    /// Checks every key and the number of rows.
    pub fn validate(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        let duration_s = check.positive(RUN, "duration_s", self.duration_s, 1.0e9)?;
        let rate = check.positive(
            RUN,
            "control_rate_hz",
            self.control_rate_hz,
            MAX_CONTROL_RATE_HZ,
        )?;
        if self.integrator_substeps == 0 || self.integrator_substeps > MAX_SUBSTEPS {
            return Err(check.fail(
                RUN,
                "integrator_substeps",
                self.integrator_substeps,
                &format!("an integer from 1 to {MAX_SUBSTEPS}"),
            ));
        }
        let (tightest, loosest) = INTEGRATOR_TOLERANCE;
        let tolerance = self.integrator_tolerance;
        if !(tolerance.is_finite() && (tightest..=loosest).contains(&tolerance)) {
            return Err(check.fail(
                RUN,
                "integrator_tolerance",
                tolerance,
                &format!("a relative tolerance from {tightest:e} to {loosest:e}"),
            ));
        }
        let (tightest, loosest) = CONTINUOUS_TOLERANCE;
        let tolerance = self.continuous_tolerance;
        if !(tolerance.is_finite() && (tightest..=loosest).contains(&tolerance)) {
            return Err(check.fail(
                RUN,
                "continuous_tolerance",
                tolerance,
                &format!("a relative tolerance from {tightest:e} to {loosest:e}"),
            ));
        }
        let rows = duration_s * rate;
        if rows > MAX_ROWS {
            return Err(check.fail(
                RUN,
                "duration_s",
                duration_s,
                &format!(
                    "a duration with duration_s * control_rate_hz at most {MAX_ROWS} rows \
                     (got {rows})"
                ),
            ));
        }
        if rows < 1.0 {
            return Err(check.fail(
                RUN,
                "duration_s",
                duration_s,
                "at least one control period (1 / control_rate_hz)",
            ));
        }
        Ok(())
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

const METRICS: &str = "metrics";

impl MetricsConfig {
    /// The start of the RMS window for a run of `duration_s`, s.
    pub fn rms_window_start_s(&self, duration_s: f64) -> f64 {
        self.rms_window_start_s
            .unwrap_or((0.5 * duration_s).min(1.0))
    }

    /// The settings in SI (of a validated config).
    pub fn settings(&self, duration_s: f64) -> MetricSettings {
        MetricSettings {
            band_m: self.band_mm / 1000.0,
            rms_window_start_s: self.rms_window_start_s(duration_s),
            settle_window_s: self.settle_window_s,
        }
    }

    /// Checks every key for a run of `duration_s`.
    pub fn validate(&self, check: &Check<'_>, duration_s: f64) -> Result<(), ConfigError> {
        check.positive(METRICS, "band_mm", self.band_mm, 1.0e4)?;
        check.positive(METRICS, "settle_window_s", self.settle_window_s, 1.0e9)?;
        let start = check.non_negative(
            METRICS,
            "rms_window_start_s",
            self.rms_window_start_s(duration_s),
            1.0e9,
        )?;
        if start >= duration_s {
            return Err(check.fail(
                METRICS,
                "rms_window_start_s",
                start,
                &format!("a time before the end of the run ([run] duration_s = {duration_s})"),
            ));
        }
        Ok(())
    }
}
