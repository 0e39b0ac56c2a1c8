//! One tick's sample as it crosses the wire (`smpl`, 47 bytes): I08 axis, I32 tick (the
//! sequence number), I32 time (us), I32 encoder count, I32 chamber 1 and 2 pressures (Pa), I32
//! load cell (mN), I32 valve 1 and 2 outputs (uV), I32 sliding variable s (u m/s), I32 force u
//! (uN), I32 velocity estimate (um/s), I08 status bits ([`pneubench_core::board::status`]),
//! I08 latched fault code.

use crate::error::WireError;
use crate::frame::{ArgWriter, Frame, FrameError, Method};
use crate::units::{round_i32, to_micro};
use crate::wire::Args;
use pneubench_core::board::{Sample, status};
use pneubench_core::supervisor::FaultCode;

/// Argument bytes of a sample.
pub const SAMPLE_LEN: usize = 1 + 11 * 4 + 2;

/// A sample in wire units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct WireSample {
    /// The axis sampled.
    pub axis: u8,
    /// Tick number (the sequence number).
    pub tick: u32,
    /// Time, us.
    pub t_us: i32,
    /// Encoder count.
    pub encoder_counts: i32,
    /// Chamber pressures, Pa.
    pub pressures_pa: [i32; 2],
    /// Load cell, mN.
    pub load_cell_mn: i32,
    /// Valve outputs, uV.
    pub valve_uv: [i32; 2],
    /// Sliding variable, u m/s.
    pub s_micro: i32,
    /// Force, uN.
    pub force_micro: i32,
    /// Velocity estimate, um/s.
    pub velocity_micro: i32,
    /// Status bits ([`status`]).
    pub status: u8,
    /// Latched fault.
    pub fault: FaultCode,
}

impl Default for WireSample {
    fn default() -> Self {
        Self::from_sample(0, &Sample::default())
    }
}

impl WireSample {
    /// A board loop's sample in wire units (rounded, saturating).
    pub fn from_sample(axis: u8, sample: &Sample) -> Self {
        Self {
            axis,
            tick: sample.tick.min(u64::from(u32::MAX)) as u32,
            t_us: to_micro(sample.t_s),
            encoder_counts: sample
                .encoder_counts
                .clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
            pressures_pa: sample.pressures_pa.map(round_i32),
            load_cell_mn: round_i32(sample.load_cell_n * 1e3),
            valve_uv: sample.valve_volts.map(to_micro),
            s_micro: to_micro(sample.law.sliding_variable),
            force_micro: to_micro(sample.law.force_n),
            velocity_micro: to_micro(sample.velocity_mps),
            status: sample.status,
            fault: sample.fault,
        }
    }

    /// Whether the axis was running (the law or a program) at this tick.
    pub fn is_running(&self) -> bool {
        self.status & status::RUNNING != 0
    }

    /// Whether a fault is latched at this tick.
    pub fn is_faulted(&self) -> bool {
        self.fault != FaultCode::None
    }

    /// The ASYNC frame the board streams it in (upstream, byte 8 = the bench namespace).
    pub fn async_frame(&self, mac: [u8; 6]) -> Result<Frame, FrameError> {
        let mut frame = Frame::new(mac, Method::Async, *b"smpl");
        frame.upstream = true;
        frame.id = crate::namespace::BENCH_NAMESPACE;
        self.write(&mut frame.writer())?;
        Ok(frame)
    }

    /// Decodes the sample of a `smpl` frame (POST reply or ASYNC), exactly 47 bytes.
    pub fn decode(frame: &Frame) -> Result<Self, WireError> {
        if &frame.rpc != b"smpl" {
            return Err(WireError::NoSuchRpc);
        }
        let mut r = Args(frame.reader());
        let sample = Self::read(&mut r)?;
        r.finish()?;
        Ok(sample)
    }

    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        w.u8(self.axis)?
            .i32(self.tick as i32)?
            .i32(self.t_us)?
            .i32(self.encoder_counts)?
            .i32(self.pressures_pa[0])?
            .i32(self.pressures_pa[1])?
            .i32(self.load_cell_mn)?
            .i32(self.valve_uv[0])?
            .i32(self.valve_uv[1])?
            .i32(self.s_micro)?
            .i32(self.force_micro)?
            .i32(self.velocity_micro)?
            .u8(self.status)?
            .u8(self.fault as u8)?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        Ok(Self {
            axis: r.u8()?,
            tick: r.u32()?,
            t_us: r.i32()?,
            encoder_counts: r.i32()?,
            pressures_pa: [r.i32()?, r.i32()?],
            load_cell_mn: r.i32()?,
            valve_uv: [r.i32()?, r.i32()?],
            s_micro: r.i32()?,
            force_micro: r.i32()?,
            velocity_micro: r.i32()?,
            status: r.u8()?,
            fault: r.code()?,
        })
    }
}
