//! # pneubench-bridge
//!
//! `pneubench igtl`: an OpenIGTLink server (the side a robot plays for 3D Slicer) in front of
//! the servo board. Targets arrive as TRANSFORM or POSITION in the image frame (RAS, mm), go
//! through the registration of `[igtl]` ([`config`]) to the stage, are checked against the
//! workspace and the board's stroke-limit rule ([`stage`]), and move the board's axis through
//! the Bowler host ([`host_stage`], the one file that talks to the board). The pose streams
//! back as TRANSFORM and the state as STATUS ([`bridge`], [`server`]).
//!
//! The codec is `pneubench-igtl`; this crate adds everything that needs std.

pub mod bridge;
pub mod config;
pub mod host_stage;
pub mod registration;
pub mod server;
pub mod stage;

pub use bridge::{Bridge, POSE_DEVICE, Reply, STATE_DEVICE, StageState};
pub use config::BridgeConfig;
pub use host_stage::HostStage;
pub use registration::Registration;
pub use stage::{MovePlan, Stage, StageError, StageSample};
