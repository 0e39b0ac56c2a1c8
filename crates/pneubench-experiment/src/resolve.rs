//! Resolution of a validated config into what a run needs wherever it runs (the simulated rig
//! or a real board): the law with its gains and model, the velocity estimator, the tracking
//! function, the run settings, the metric settings and the supervisor's settings. The
//! simulated rig itself (the plant's parameters, the injected faults) is built by
//! `pneubench-sim`.

use crate::config::safety::SupervisorContext;
use crate::config::{Config, ConfigError, ControlMode};
use crate::metrics::MetricSettings;
use crate::trajectory::OwnedTrajectory;
use pneubench_core::VelocityEstimator;
use pneubench_core::control::SlidingModeLaw;
use pneubench_core::supervisor::SupervisorConfig;

/// A validated config, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Resolved {
    /// The law.
    pub law: SlidingModeLaw,
    /// Velocity estimator (sampled mode).
    pub estimator: VelocityEstimator,
    /// The predictor scheme's observer and state predictor (sampled mode).
    pub predictor: pneubench_core::predictor::Predictor,
    /// The linear baselines' gains and state (sampled mode).
    pub linear: pneubench_core::linear::LinearController,
    /// The bias-pressure mapping of the law's force, where `[controller] bias_pressure_pa`
    /// is set (sampled mode).
    pub bias: Option<pneubench_core::bias::BiasPressure>,
    /// The cascaded pressure loop, where `[controller] pressure_loop_gain` or
    /// `pressure_loop_integral_per_s` is above 0 (sampled mode).
    pub pressure_loop: Option<pneubench_core::pressure_loop::PressureLoop>,
    /// The predicting schemes' on-line dead-time estimate, where `[controller]
    /// dead_time_estimate` is on (sampled mode).
    pub dead_time: pneubench_core::dead_time_estimate::DeadTimeEstimate,
    /// The tracking function.
    pub trajectory: OwnedTrajectory,
    /// Start position, m.
    pub initial_position_m: f64,
    /// Execution mode.
    pub mode: ControlMode,
    /// Control period, s.
    pub period_s: f64,
    /// Number of control periods.
    pub periods: u64,
    /// Integrator steps per period.
    pub substeps: u32,
    /// Sensor-noise seed.
    pub seed: u64,
    /// Metric settings.
    pub metrics: MetricSettings,
    /// The supervisor's settings.
    pub supervisor: SupervisorConfig,
}

impl Resolved {
    /// Validates a config ([`Config::validate`]) and resolves it; `origin` names it in errors.
    pub fn from_config(config: &Config, origin: &str) -> Result<Self, ConfigError> {
        config.validate(origin)?;
        let (c, r) = (&config.controller, &config.run);
        let period_s = r.period_s();
        // The lines folded into the valve's keys: what the supervisor and predictor model.
        let plant = config.plant.with_lines_folded();
        let law = c.law(&plant);
        let supervisor = config.supervisor.supervisor(&SupervisorContext {
            plant: &plant,
            lock: &config.lock,
            model: law.model,
            period_s,
            band_mm: config.metrics.band_mm,
        });
        Ok(Self {
            law,
            estimator: c.estimator(period_s),
            predictor: c.predictor(&plant, period_s),
            linear: pneubench_core::linear::LinearController::new(c.linear_gains(), period_s),
            bias: c.bias(),
            pressure_loop: c.pressure_loop(),
            dead_time: c.dead_time_estimate(period_s),
            trajectory: config.trajectory.trajectory(),
            initial_position_m: config.trajectory.initial_position_mm / 1000.0,
            mode: r.control,
            period_s,
            periods: r.periods(),
            substeps: r.integrator_substeps,
            seed: r.seed,
            metrics: config.metrics.settings(r.duration_s),
            supervisor,
        })
    }
}
