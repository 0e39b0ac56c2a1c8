//! # pneubench-bridge
//!
//! `pneubench igtl`: an OpenIGTLink server (the side a robot plays for 3D Slicer) in front of
//! the servo board. Targets arrive as TRANSFORM or POSITION in the image frame (RAS, mm), go
//! through the registration of `[igtl]` ([`config`]) to the stage, are checked against the
//! workspace and each board's stroke-limit rule ([`stage`]), and move the stage's one to four
//! axes (a board each, or several axes of one board; [`frame`] for their directions, a
//! redundant fourth axis included) through the Bowler host ([`host_stage`], the one file that
//! talks to a board; [`sim_stage`] simulates boards in this process). A move of
//! several axes is coordinated: every axis on the slowest one's duration, started together.
//! The pose streams back as TRANSFORM and the state as STATUS ([`bridge`], [`server`]).
//!
//! The codec is `pneubench-igtl`; this crate adds everything that needs std.

pub mod bridge;
pub mod config;
mod config_board;
pub mod frame;
pub mod host_stage;
pub mod registration;
mod reply;
pub mod server;
pub mod sim_stage;
pub mod stage;

pub use bridge::{Bridge, POSE_DEVICE, Reply, STATE_DEVICE, StageState};
pub use config::{AxisConfig, BoardSpec, BridgeConfig};
pub use frame::StageFrame;
pub use host_stage::HostStage;
pub use registration::Registration;
pub use sim_stage::{SimLink, SimStage};
pub use stage::{MovePlan, Stage, StageError, StageSample, plan_coordinated};
