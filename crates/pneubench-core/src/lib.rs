//! # pneubench-core
//!
//! The part of pneubench that would run on the servo board: `#![no_std]`, no heap, no
//! `unsafe`. It holds
//!
//! - [`units`]: the few non-SI units the thesis speaks in (inch, psi), converted at the edges;
//! - [`rig`]: the rig's parameters with the thesis's defaults (Table 4.1, section 2.3) and the
//!   piston areas of eqs. 3.6 and 3.7;
//! - [`trajectory`]: tracking functions (step, sine, point list) with analytic derivatives;
//! - [`control`]: the three sliding-mode schemes of chapter 4 (eqs. 4.7 to 4.18) and their gain
//!   presets (Tables 4.1 and 5.13);
//! - [`discrete`]: the discrete-time sliding-mode scheme (Gao's reaching law on the sampled
//!   model with the valve lag);
//! - [`bias`]: the bias-pressure mapping of a law's force (both chambers pressurised);
//! - [`linear`]: the linear baselines (PID, PVA with feedforward) and their state;
//! - [`law_parameters`]: the one validation of the laws' gains and model (accepted ranges,
//!   typed errors);
//! - [`law_memo`]: a one-entry memo of the law for the board loop (the same output, bit for
//!   bit, without evaluating it again on the same arguments);
//! - [`estimator`]: velocity from encoder counts (the one-period difference, its low-pass,
//!   Levant's robust exact differentiator; the board's model-based observer by name; edge
//!   timing);
//! - [`edge_timing`]: velocity from the encoder's edge times (the M/T method on a capture
//!   timer);
//! - [`predictor`]: the observer (two-state, or extended with a disturbance force) and state
//!   predictor of the predictor scheme (a dead time always in the loop);
//! - [`program`]: open-loop pressure programs for identification;
//! - [`code`]: the wire codes of the core's enums (`TryFrom<u8>`);
//! - [`rng`]: the portable seeded random number generator everything seeded uses;
//! - [`bound`]: the time-optimal bound of a set-point move (rest to rest, bang-bang, friction,
//!   valve lag and dead time);
//! - [`board`], [`supervisor`], [`braking`]: the servo board's loop, its safety supervisor and
//!   stopping-distance bound (the RPC server is the `pneubench-firmware` crate);
//! - [`signal_chain`]: force to chamber pressure, to valve current, to board voltage, and the
//!   sensors' volts back to SI;
//! - [`math`]: `pow`, `exp`, `ln` of the hot path, from the platform with the `std` feature,
//!   from `libm` without it (the default: the core stays `no_std`).
//!
//! Everything here is plain `f64` arithmetic on values passed in: time enters as an argument,
//! so a run is reproducible from its inputs alone.
#![no_std]
#![forbid(unsafe_code)]

#[cfg(feature = "std")]
extern crate std;

pub mod bias;
pub mod board;
pub mod bound;
pub mod braking;
pub mod code;
pub mod control;
pub mod dead_time_estimate;
pub mod discrete;
pub mod edge_timing;
pub mod estimator;
pub mod expected_pressure;
pub mod law_memo;
pub mod law_parameters;
pub mod linear;
pub mod mass_estimate;
pub mod math;
pub mod move_profile;
pub mod predictor;
pub mod pressure_loop;
pub mod program;
pub mod rig;
pub mod rng;
pub mod signal_chain;
pub mod supervisor;
pub mod trajectory;
pub mod units;

pub use control::{
    GainPreset, LawModel, LawOutput, MeasuredState, Scheme, SlidingModeGains, SlidingModeLaw,
};
pub use estimator::VelocityEstimator;
pub use law_parameters::{LawParameter, ParameterError, ParameterRange};
pub use rig::RigParameters;
pub use signal_chain::{ChamberCommand, SignalChain};
pub use trajectory::{ReferenceState, Trajectory, TrajectoryPoint};
