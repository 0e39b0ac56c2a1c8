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
pub mod rosenbrock_lag;
pub use pneubench_experiment::{config, metrics, trace};

pub use config::{Config, ConfigError};
pub use experiment::{Experiment, OwnedTrajectory, RigRun, StateGrid};
pub use metrics::Metrics;
pub use trace::{Trace, TraceRow};

/// The name of a latched fault code of the trace (`none`, `stroke_limit`, ...).
///
/// The trace keeps the code as the byte the supervisor latched; it is named through the core's
/// `TryFrom<u8>`. A byte that is no fault code (not one the supervisor writes: a trace edited or
/// written elsewhere) is named `unknown`, never taken for `none`.
pub fn fault_name(code: u8) -> &'static str {
    pneubench_core::supervisor::FaultCode::try_from(code)
        .map_or("unknown", pneubench_core::supervisor::FaultCode::name)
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
        "plant_failure" => "the emulated rig's integration gave up (see `plant_failure`)",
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
    /// Runs the experiment and computes its metrics, with the time-optimal bound of the move
    /// on this plant and the air the run let in ([`pneubench_experiment::effort`]).
    pub fn simulate(&self) -> Outcome {
        let run = self.run_on_rig();
        let (trace, integrator) = (run.trace, run.integrator);
        let mut metrics = metrics::compute(
            &trace.rows,
            &self.trajectory,
            self.initial_position_m,
            &self.metrics,
        );
        metrics.plant_integrator = integrator.to_string();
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
        metrics.plant_failure = run.rig.plant().integration_failure().map(|f| f.to_string());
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
            valve_exhaust_time_constant_s: p.valve.exhaust_time_constant_s,
            valve_line_delay_s: p.valve.line_delay_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::fault_name;
    use pneubench_core::supervisor::FaultCode;

    #[test]
    fn every_fault_code_has_its_name_and_an_unknown_byte_is_not_none() {
        assert_eq!(fault_name(0), "none");
        for code in FaultCode::ALL {
            assert_eq!(fault_name(code as u8), code.name());
            assert_ne!(fault_name(code as u8), "unknown");
        }
        let known: Vec<u8> = FaultCode::ALL.iter().map(|c| *c as u8).collect();
        for byte in (1..=u8::MAX).filter(|b| !known.contains(b)) {
            assert_eq!(fault_name(byte), "unknown", "byte {byte}");
        }
    }
}
