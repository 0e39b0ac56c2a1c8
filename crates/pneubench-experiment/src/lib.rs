//! # pneubench-experiment
//!
//! What describes and records an experiment, independent of where it runs (the simulated rig
//! of `pneubench-sim`, or a real board driven by a host): the config format ([`config`]), the
//! tracking function ([`trajectory`]), the resolution of a config into what a run needs
//! ([`resolve`]: the law, the trajectory, the run and supervisor settings), the per-period trace ([`trace`], written as
//! `trace.csv`), the metrics ([`metrics`], written as `metrics.json`) and the air a run used and
//! the time-optimal bound of its move ([`effort`]).
//!
//! It depends on `pneubench-core` only, so a host talking to a real board can use it without
//! linking the simulator.
//!
//! ```
//! use pneubench_experiment::{Config, Resolved};
//! let config = Config::from_toml_str(
//!     "[plant]\nrig = \"thesis_chapter_5\"\n[controller]\nscheme = \"smc3\"\n",
//!     "<inline>",
//! )
//! .unwrap();
//! let run = Resolved::from_config(&config, "<inline>").unwrap();
//! assert_eq!(run.law.gains.k, 110.0); // Table 4.1, scheme 3
//! assert_eq!(run.periods, 2000);
//! let bad = Config::from_toml_str("[controller]\nscheme = \"smc1\"\nexponent = nan\n", "x");
//! assert!(Resolved::from_config(&bad.unwrap(), "x").is_err()); // unused by smc1, still checked
//! ```

pub mod config;
pub mod effort;
pub mod metrics;
pub mod resolve;
pub mod trace;
pub mod trajectory;

pub use config::{Config, ConfigError};
pub use metrics::{MetricSettings, Metrics};
pub use resolve::Resolved;
pub use trace::{Trace, TraceRow};
pub use trajectory::OwnedTrajectory;
