//! # pneubench-protocol
//!
//! The servo board's protocol, one definition shared by the firmware and the host (in the
//! manner of postcard-rpc's shared interface crates): `#![no_std]`, no heap, no `unsafe`.
//!
//! - [`frame`]: the Bowler revision 3 frame codec, in either framing ([`Framing`]);
//! - [`parser`]: the byte-stream parser on a fixed one-frame buffer;
//! - [`namespace`]: the namespaces and RPCs, their argument types and documentation, and the
//!   tables of `docs/PROTOCOL.md` generated from them;
//! - [`request`] and [`reply`]: typed [`Request`] and [`Reply`] enums, with `encode`/`decode`;
//! - [`error`]: the [`WireError`] of `_err` replies, with its Bowler (zone, section);
//! - [`sample`]: the [`WireSample`] a tick streams;
//! - [`wire`]: the values requests carry (gains, model, trajectory, program, ...), in
//!   [`units`], the fixed-point units of the wire;
//! - [`fault`]: fault codes in words.
//!
//! Every request that concerns one axis carries an axis index (I08, first), for a multi-axis
//! stage; today's board has one axis, 0, and answers any other with
//! [`WireError::NoSuchAxis`].
#![no_std]
#![forbid(unsafe_code)]

pub mod error;
pub mod fault;
pub mod frame;
pub mod namespace;
pub mod parser;
pub mod reply;
pub mod request;
pub mod sample;
pub mod units;
pub mod wire;

pub use error::WireError;

/// The axis index of a `strt` that starts every axis of the board in the same control period
/// (a board of one axis takes it as its axis 0). Starting axes one request at a time lets
/// the loop tick between them, so their runs would begin on different ticks.
pub const EVERY_AXIS: u8 = 255;
pub use frame::{BROADCAST, Frame, FrameError, Framing, MAX_ARGS_LEN, MAX_FRAME_LEN, Method};
pub use parser::{Parser, ParserStats};
pub use reply::Reply;
pub use request::Request;
pub use sample::WireSample;
pub use wire::{
    AxisState, BoardInfo, BoardStatus, PointChunk, StreamMode, WireEstimator, WireGains,
    WireLinearGains, WireModel, WirePoint, WirePredictor, WireProgram, WireTrajectory,
};
