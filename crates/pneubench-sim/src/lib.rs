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
pub use pneubench_experiment::{config, metrics, trace};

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
    /// Runs the experiment and computes its metrics, with the time-optimal bound of the move
    /// on this plant and the air the run let in ([`pneubench_experiment::effort`]).
    pub fn simulate(&self) -> Outcome {
        let trace = self.run();
        let mut metrics = metrics::compute(
            &trace.rows,
            &self.trajectory,
            self.initial_position_m,
            &self.metrics,
        );
        metrics.air_used_l = Some(pneubench_experiment::effort::air_used_l(
            &trace.rows,
            &self.plant.rig,
            pneubench_experiment::effort::DEAD_VOLUME_M3,
        ));
        if self.trajectory.is_set_point() {
            let target = self
                .trajectory
                .as_core()
                .final_position_m(self.duration_s());
            metrics.time_optimal_bound_s = self
                .bound_plant()
                .time_optimal_s(self.initial_position_m, target);
        }
        Outcome { trace, metrics }
    }

    /// The plant's numbers for the time-optimal bound (the back-cap extra friction left out:
    /// it is position-dependent).
    pub fn bound_plant(&self) -> pneubench_experiment::effort::BoundPlant {
        let p = &self.plant;
        let f = &p.friction;
        pneubench_experiment::effort::BoundPlant {
            rig: p.rig,
            mass_kg: p.total_mass_kg(),
            viscous_ns_per_m: [
                f.viscous_forward_ns_per_m + p.damper_ns_per_m,
                f.viscous_backward_ns_per_m + p.damper_ns_per_m,
            ],
            coulomb_n: [f.coulomb_forward_n, f.coulomb_backward_n],
            static_n: [f.static_forward_n, f.static_backward_n],
            spring_force_n: p.spring_force_n,
            valve: p.valve.kind,
            valve_gain: p.valve.gain,
            valve_time_constant_s: p.valve.time_constant_s,
            valve_dead_time_s: p.valve.dead_time_s,
        }
    }
}
