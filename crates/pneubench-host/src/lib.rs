//! # pneubench-host
//!
//! The PC side of the test system (thesis sections 2.4.2 and 5.1): a typed Bowler [`Client`]
//! over `pneubench-protocol` and a byte link (synchronous calls with a timeout and retries, one
//! request in flight, replies matched as the next synchronous upstream frame, asynchronous
//! frames set aside in a bounded queue), and [`run`], which configures a board from an
//! experiment (a [`pneubench_experiment::Resolved`] config: law, estimator, trajectory, run
//! settings), sends the trajectory, runs it, receives the stream, and returns the same trace
//! and metrics as `simulate`, with counts of lost, duplicated and reordered samples and the
//! fault, if one ended the run.
//!
//! The host depends on the core, the protocol, the link and `pneubench-experiment` only: a host
//! for a real board links neither the plant model nor the simulator (`scripts/test.sh` checks
//! `cargo tree -p pneubench-host -e normal`).
//!
//! A board knows only what it measures: in the host's trace `x_m` is the encoder position,
//! `v_mps` the board's velocity estimate, `p1_pa`/`p2_pa` the pressure sensors, `p1_cmd_pa`/
//! `p2_cmd_pa` the pressures the valve voltages command (through the core's signal chain), and
//! `stuck` is false.
//!
//! [`run_axes`] runs several axes of one board together, each on its own experiment, and
//! returns one such run per axis.

mod client;
mod run;
mod stage_run;

pub use client::{Client, DEFAULT_ASYNC_CAPACITY};
pub use run::{
    FaultEvent, HostRun, ModelSource, Observer, Progress, RunOptions, Streaming, run, run_observed,
    run_with, trace_row, wire_trajectory,
};
pub use stage_run::{StageRun, configure, run_axes};

use pneubench_protocol::WireError;

/// What went wrong talking to a board.
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    /// The link failed.
    #[error("link error: {0}")]
    Io(#[from] std::io::Error),
    /// No reply within the timeout, after every retry.
    #[error(
        "no reply to `{rpc}` from the board after {attempts} attempts of {timeout_ms} ms (is a board connected, with the same framing?)"
    )]
    NoReply {
        /// RPC.
        rpc: String,
        /// Attempts made.
        attempts: u32,
        /// Timeout per attempt, ms.
        timeout_ms: u128,
    },
    /// The board answered with `_err`.
    #[error("the board refused `{rpc}`: {error}")]
    Refused {
        /// RPC.
        rpc: String,
        /// Error zone.
        zone: u8,
        /// Error section.
        section: u8,
        /// The error.
        error: WireError,
    },
    /// The board answered something that does not parse.
    #[error("garbled reply to `{rpc}`: {why}")]
    Garbled {
        /// RPC.
        rpc: String,
        /// What is wrong.
        why: String,
    },
    /// The board lacks what the run needs, or is in no state to run it.
    #[error("{0}")]
    Unsupported(String),
    /// Synchronous streaming: the board answered `smpl` but its samples brought no new tick
    /// for `waited_ms` while the run had more to go (a board that stopped ticking).
    #[error(
        "the board's samples stopped at tick {tick} for {waited_ms} ms before the run's end (tick {last_tick}): it no longer ticks"
    )]
    Stalled {
        /// The newest tick received.
        tick: u32,
        /// The run's last tick.
        last_tick: u64,
        /// How long no new tick came, ms.
        waited_ms: u128,
    },
    /// The run was asked to end early ([`RunOptions::cancel`]); the board was told to stop.
    #[error("the run was interrupted; the board was told to stop (valves vented)")]
    Cancelled,
}

fn rpc_name(rpc: &[u8; 4]) -> String {
    String::from_utf8_lossy(rpc).into_owned()
}
