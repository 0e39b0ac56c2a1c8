//! # pneubench-sim
//!
//! Experiments on the simulated rig: the config format ([`config`]), validation and the closed
//! loop in `sampled` or `continuous` mode ([`experiment`]), the per-period trace
//! ([`trace`], written as `trace.csv`) and the metrics ([`metrics`], written as
//! `metrics.json`).
//!
//! ```
//! use pneubench_sim::{Config, Experiment};
//! let config = Config::from_toml_str("[run]\nduration_s = 0.5", "<inline>").unwrap();
//! let experiment = Experiment::from_config(&config, "<inline>").unwrap();
//! let outcome = experiment.simulate();
//! assert_eq!(outcome.trace.rows.len(), 501);
//! ```

pub mod config;
pub mod experiment;
pub mod metrics;
pub mod trace;

pub use config::{Config, ConfigError};
pub use experiment::{Experiment, OwnedTrajectory};
pub use metrics::Metrics;
pub use trace::{Trace, TraceRow};

/// The name of a latched fault code of the trace (`none`, `stroke_limit`, ...).
pub fn fault_name(code: u8) -> &'static str {
    pneubench_core::supervisor::FaultCode::from_u8(code).name()
}

/// A run's trace and metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The trace.
    pub trace: Trace,
    /// Its metrics.
    pub metrics: Metrics,
}

impl Experiment {
    /// Runs the experiment and computes its metrics.
    pub fn simulate(&self) -> Outcome {
        let (trace, integrator) = self.run_reporting();
        let mut metrics = metrics::compute(
            &trace.rows,
            &self.trajectory,
            self.initial_position_m,
            &self.metrics,
        );
        metrics.plant_integrator = integrator.to_string();
        Outcome { trace, metrics }
    }
}
