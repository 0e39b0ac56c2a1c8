//! # pneubench-experiment
//!
//! What describes and records an experiment, independent of where it runs (the simulated rig
//! of `pneubench-sim`, or a real board driven by a host): the config format ([`config`]), the
//! tracking function ([`trajectory`]), the resolution of a config into what a run needs
//! ([`resolve`]: the law, the trajectory, the run and supervisor settings), the per-period trace ([`trace`], written as
//! `trace.csv`) and the metrics ([`metrics`], written as `metrics.json`).
//!
//! It depends on `pneubench-core` only, so a host talking to a real board can use it without
//! linking the simulator.

pub mod config;
pub mod metrics;
pub mod resolve;
pub mod trace;
pub mod trajectory;

pub use config::{Config, ConfigError};
pub use metrics::{MetricSettings, Metrics};
pub use resolve::Resolved;
pub use trace::{Trace, TraceRow};
pub use trajectory::OwnedTrajectory;
