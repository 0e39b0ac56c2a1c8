//! # pneubench-pil
//!
//! The processor-in-the-loop (PIL) link between the servo board's firmware, running on a
//! microcontroller (in `qemu-system-arm`, see `firmware/mcu`), and the plant, simulated on the
//! PC. It stands in for the board's analog front end and the rig's wiring: the encoder, the
//! ADC channels of the pressure sensors and the load cell, the DAC channels of the valves and
//! the lock valve's pin cross it as values, one exchange per control tick, in lockstep:
//!
//! 1. the plant sends a [`SensorFrame`] for tick k (what the encoder and the ADCs read);
//! 2. the firmware, at its next timer period, runs tick k on those readings and answers an
//!    [`ActuatorFrame`] (the valve voltages, the lock, the loop's state and the tick's cost);
//! 3. the plant applies the outputs and advances one control period.
//!
//! Before a run the plant sends the board's settings ([`BoardConfig`]: what the emulator gets
//! from the experiment's config when it is built; the law, gains, estimator and trajectory
//! still come from the host over Bowler). [`Report`] and [`BenchRequest`] read the figures
//! the firmware measures on itself.
//!
//! Frames: `0xA5, kind, length (u16 LE), payload, checksum` where the checksum is the
//! wrapping byte sum of kind, length and payload. Values are little endian; reals travel as
//! their IEEE 754 bits, so the link is exact.
#![no_std]

pub mod frame;
pub mod messages;
pub mod numeric;

pub use frame::{Kind, MAX_PAYLOAD, Parser, Reader, Writer, encode};
pub use messages::{
    ActuatorFrame, BenchKind, BenchRequest, BenchResult, BoardConfig, Report, SensorFrame,
};
