//! # pneubench-sim
//!
//! Experiments on the simulated rig: the config format ([`config`], from
//! `pneubench-experiment`, re-exported here with the trace and the metrics), validation and the
//! closed loop in `sampled` or `continuous` mode ([`experiment`]), the per-period trace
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

pub mod experiment;
pub mod rosenbrock;
pub use pneubench_experiment::{config, metrics, trace};

pub use config::{Config, ConfigError};
pub use experiment::{Experiment, OwnedTrajectory};
pub use metrics::Metrics;
pub use trace::{Trace, TraceRow};

/// The name of a latched fault code of the trace (`none`, `stroke_limit`, ...).
pub fn fault_name(code: u8) -> &'static str {
    pneubench_core::supervisor::FaultCode::from_u8(code).name()
}

/// What a latched fault means, in words, by its name (as in `metrics.json`'s `fault`).
pub fn fault_meaning(name: &str) -> &'static str {
    match name {
        "none" => "no fault",
        "aborted" => "the host aborted the run",
        "stroke_limit" => "the stopping distance would have reached a stroke limit",
        "overshoot" => "the position passed the reference by more than the overshoot guard",
        "watchdog" => "the host link was silent too long",
        "encoder_jump" => "the encoder jumped faster than the piston can move",
        "encoder_lost" => "the encoder stopped counting while the piston was driven",
        "pressure_sensor" => "a pressure sensor read at its rail or out of range",
        "load_cell_saturated" => "the load cell was saturated",
        "supply_loss" => {
            "a chamber pressure stayed far below what its valve should deliver (supply lost)"
        }
        "stuck_valve" => {
            "a chamber pressure stayed far above what its valve should deliver (valve stuck)"
        }
        "lock_slip" => "the rod slipped while locked",
        _ => "an unknown fault code",
    }
}

/// What the supervisor does on any latched fault.
pub const SAFE_STATE: &str =
    "the supervisor vented both valves, engaged the lock (if fitted) and latched the fault";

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
