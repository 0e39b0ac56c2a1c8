//! The values requests and replies carry, in wire units (see [`crate::units`]), with their
//! conversions to and from the core's types. Every code byte is read with `TryFrom<u8>`: an
//! unknown byte is [`WireError::BadValue`], never a default.

use crate::error::WireError;
use crate::frame::{ArgReader, ArgWriter, FrameError};
use pneubench_core::code::UnknownCode;
use pneubench_core::supervisor::FaultCode;

mod law;
mod motion;

pub use law::{
    MAX_APPROACH_NM, MAX_DEAD_TIME_ESTIMATE_US, MAX_DEAD_TIME_MEMORY_US, MAX_DEAD_TIME_US,
    MAX_FRICTION_TRAVEL_UM, MAX_HOLD_BAND_NM, MAX_HOLD_US, MAX_LANDING_NM, MAX_LINEAR_GAIN_MILLI,
    MAX_MOVE_ACCELERATION_MM_S2, MAX_MOVE_SPEED_UM_S, MAX_OBSERVER_BANDWIDTH_MRAD_S,
    MAX_PREVIEW_US, MAX_STATIC_FRICTION_MN, MAX_VALVE_TIME_CONSTANT_US, WireEstimates,
    WireEstimator, WireGains, WireLanding, WireLinearGains, WireModel, WireMoveProfile,
    WirePredictor,
};
pub use motion::{PointChunk, WirePoint, WireProgram, WireTrajectory};

/// Points in one `tpts` frame: (251 - 4) / 8.
pub const POINTS_PER_FRAME: usize = 30;
/// Points the board's trajectory buffer holds.
pub const MAX_POINTS: usize = 256;

/// Reads arguments in order; every read past the end is [`WireError::BadArguments`].
pub(crate) struct Args<'a>(pub(crate) ArgReader<'a>);

impl Args<'_> {
    pub(crate) fn u8(&mut self) -> Result<u8, WireError> {
        self.0.u8().ok_or(WireError::BadArguments)
    }
    pub(crate) fn u16(&mut self) -> Result<u16, WireError> {
        self.0.u16().ok_or(WireError::BadArguments)
    }
    pub(crate) fn i32(&mut self) -> Result<i32, WireError> {
        self.0.i32().ok_or(WireError::BadArguments)
    }
    /// An I32 read as the unsigned value of its bits (counters, ticks).
    pub(crate) fn u32(&mut self) -> Result<u32, WireError> {
        self.i32().map(|v| v as u32)
    }
    pub(crate) fn code<T: TryFrom<u8, Error = UnknownCode>>(&mut self) -> Result<T, WireError> {
        Ok(T::try_from(self.u8()?)?)
    }
    /// 0 or 1.
    pub(crate) fn bool(&mut self) -> Result<bool, WireError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(WireError::BadValue),
        }
    }
    /// Every byte must have been read (arguments are checked to their exact length).
    pub(crate) fn finish(&self) -> Result<(), WireError> {
        if self.0.is_empty() {
            Ok(())
        } else {
            Err(WireError::BadArguments)
        }
    }
}

/// Up to `N` bytes held in place (names and type lists in replies).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Bytes<const N: usize> {
    bytes: [u8; N],
    len: u8,
}

impl<const N: usize> Bytes<N> {
    /// The bytes, or `None` when more than `N` (or 255).
    pub fn new(bytes: &[u8]) -> Option<Self> {
        if bytes.len() > N || bytes.len() > 255 {
            return None;
        }
        let mut out = [0; N];
        out[..bytes.len()].copy_from_slice(bytes);
        Some(Self {
            bytes: out,
            len: bytes.len() as u8,
        })
    }

    /// The bytes held.
    pub fn as_slice(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }
}

impl<const N: usize> core::fmt::Debug for Bytes<N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match core::str::from_utf8(self.as_slice()) {
            Ok(text) => write!(f, "{text:?}"),
            Err(_) => write!(f, "{:?}", self.as_slice()),
        }
    }
}

macro_rules! wire_code {
    ($(#[$doc:meta])* $name:ident, $what:literal, { $($(#[$vdoc:meta])* $variant:ident = $code:literal),+ $(,)? }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vdoc])* $variant),+
        }

        impl $name {
            /// Every value, in code order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The wire code.
            pub fn code(self) -> u8 {
                match self {
                    $($name::$variant => $code),+
                }
            }
        }

        impl TryFrom<u8> for $name {
            type Error = UnknownCode;

            fn try_from(code: u8) -> Result<Self, UnknownCode> {
                match code {
                    $($code => Ok($name::$variant),)+
                    _ => Err(UnknownCode::new($what, code)),
                }
            }
        }
    };
}

wire_code!(
    /// How samples reach the host (`strm`).
    StreamMode, "stream mode", {
        /// Not at all.
        Off = 0,
        /// When the host asks (`smpl` GET), each period.
        Synchronous = 1,
        /// By the board on its own: ASYNC `smpl` frames every `decimation` ticks.
        Asynchronous = 2,
    }
);

wire_code!(
    /// An axis's state (`stat`).
    AxisState, "axis state", {
        /// Stopped, no fault latched.
        Idle = 0,
        /// Running the law or an open-loop program.
        Running = 1,
        /// A fault is latched: valves vented, lock engaged.
        Fault = 2,
    }
);

wire_code!(
    /// The kind byte of a trajectory (`traj`).
    TrajectoryKind, "trajectory kind", {
        /// Step.
        Step = 1,
        /// Sine.
        Sine = 2,
        /// The point list loaded by `tpts`.
        Points = 3,
    }
);

wire_code!(
    /// The kind byte of a velocity estimator (`vest`).
    EstimatorKind, "velocity estimator", {
        /// One-period backward difference.
        Difference = 1,
        /// Backward difference through a first-order low-pass.
        Filtered = 2,
        /// Levant's second-order robust exact differentiator.
        Levant = 3,
        /// The model-based observer with a disturbance state.
        Observer = 4,
        /// Edge timing: the M/T method on the encoder's capture timer.
        EdgeTiming = 5,
    }
);

/// What an axis of the board is (`info`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BoardInfo {
    /// The axis described.
    pub axis: u8,
    /// Axes on the board.
    pub axes: u8,
    /// Control rate, mHz.
    pub rate_mhz: i32,
    /// Encoder resolution, picometres per count.
    pub pm_per_count: i32,
    /// Maximum chamber pressure, Pa.
    pub max_pressure_pa: i32,
    /// Trajectory buffer, points.
    pub buffer_points: u16,
}

impl BoardInfo {
    /// Encoder counts per metre (`None` unless the resolution is positive).
    pub fn counts_per_m(&self) -> Option<f64> {
        (self.pm_per_count > 0).then(|| 1e12 / f64::from(self.pm_per_count))
    }

    /// The control period, s (`None` unless the rate is positive).
    pub fn period_s(&self) -> Option<f64> {
        (self.rate_mhz > 0).then(|| 1e3 / f64::from(self.rate_mhz))
    }
}

/// An axis's state, faults and the loop's timing (`stat`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BoardStatus {
    /// The axis described.
    pub axis: u8,
    /// Its state.
    pub state: AxisState,
    /// Ticks since the start (of the run).
    pub tick: u32,
    /// The latched fault ([`FaultCode::None`] if none).
    pub fault: FaultCode,
    /// The tick at which the latched fault was first seen (`None` if none).
    pub fault_tick: Option<u32>,
    /// Median wake-up lateness, us.
    pub lateness_p50_us: u32,
    /// 99th percentile lateness, us.
    pub lateness_p99_us: u32,
    /// Worst lateness, us.
    pub lateness_max_us: u32,
    /// Periods that started after the next one was due.
    pub overruns: u32,
    /// Asynchronous samples sent.
    pub samples_sent: u32,
}

impl BoardStatus {
    pub(crate) fn write(&self, w: &mut ArgWriter<'_>) -> Result<(), FrameError> {
        let fault_tick = self
            .fault_tick
            .map_or(-1, |t| t.min(i32::MAX as u32) as i32);
        w.u8(self.axis)?
            .u8(self.state.code())?
            .i32(self.tick as i32)?
            .u8(self.fault as u8)?
            .i32(fault_tick)?
            .i32(self.lateness_p50_us as i32)?
            .i32(self.lateness_p99_us as i32)?
            .i32(self.lateness_max_us as i32)?
            .i32(self.overruns as i32)?
            .i32(self.samples_sent as i32)?;
        Ok(())
    }

    pub(crate) fn read(r: &mut Args<'_>) -> Result<Self, WireError> {
        Ok(Self {
            axis: r.u8()?,
            state: r.code()?,
            tick: r.u32()?,
            fault: r.code()?,
            fault_tick: match r.i32()? {
                -1 => None,
                t if t >= 0 => Some(t as u32),
                _ => return Err(WireError::BadValue),
            },
            lateness_p50_us: r.u32()?,
            lateness_p99_us: r.u32()?,
            lateness_max_us: r.u32()?,
            overruns: r.u32()?,
            samples_sent: r.u32()?,
        })
    }
}
