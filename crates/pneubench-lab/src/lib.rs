//! # pneubench-lab
//!
//! The lab bench around the simulated rig: campaigns (test matrices as data, the thesis's
//! among them) run in parallel ([`campaign`]), their results as CSV and JSON ([`results`]),
//! and a self-contained HTML report with the thesis's tables and figures ([`report`],
//! drawn by [`svg`]).

pub mod calibrate;
pub mod campaign;
pub mod faults;
pub mod identify;
pub mod report;
pub mod results;
pub mod runner;
pub mod shard;
pub mod stage;
pub mod stage_campaign;
pub mod stats;
pub mod svg;
pub mod tune;

pub use campaign::{Campaign, CampaignError, RunResult, RunSpec};
