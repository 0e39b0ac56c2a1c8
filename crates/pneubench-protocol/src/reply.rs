//! Replies, board to host: one variant per request shape, each with its encoding, and decoding
//! against the request it answers (Bowler replies carry the request's RPC name and nothing that
//! tells `_nms`'s two shapes apart).
//!
//! The `pnb.bench` replies are decoded to their exact length. The core namespaces' replies are
//! read by position with trailing bytes ignored, as `protocol/BOWLER.md` (Q3, Q4) asks of a host
//! that may meet a reference stack.

use crate::error::WireError;
use crate::frame::{Frame, FrameError, Method};
use crate::namespace::namespace_of;
use crate::request::Request;
use crate::sample::WireSample;
use crate::wire::{
    Args, BoardInfo, BoardStatus, Bytes, StreamMode, WireEstimates, WireEstimator, WireGains,
    WireLanding, WireLinearGains, WireModel, WireMoveProfile, WirePredictor, WireProgram,
    WireTrajectory,
};
use pneubench_core::control::Scheme;

/// Longest namespace name a reply holds.
pub const MAX_NAME_LEN: usize = 64;
/// Longest argument type list a reply holds.
pub const MAX_TYPES_LEN: usize = 32;

/// A reply from the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reply {
    /// `_png`.
    Pong,
    /// `_nms` with no argument: the namespace count.
    NamespaceCount {
        /// Namespaces.
        count: u8,
    },
    /// `_nms` with an index: a namespace's name.
    NamespaceName {
        /// `name.*;version;;`.
        name: Bytes<MAX_NAME_LEN>,
        /// Namespaces.
        count: u8,
    },
    /// `_rpc`.
    RpcName {
        /// Namespace index.
        namespace: u8,
        /// RPC index.
        index: u8,
        /// RPCs in the namespace.
        count: u8,
        /// The RPC's name.
        name: [u8; 4],
    },
    /// `args`.
    RpcArgs {
        /// Namespace index.
        namespace: u8,
        /// RPC index.
        index: u8,
        /// Request method.
        down: Method,
        /// Request argument types.
        down_types: Bytes<MAX_TYPES_LEN>,
        /// Reply method.
        up: Method,
        /// Reply argument types.
        up_types: Bytes<MAX_TYPES_LEN>,
    },
    /// `info`.
    Info(BoardInfo),
    /// `rate` (echo).
    Rate {
        /// Rate, mHz.
        rate_mhz: i32,
    },
    /// `strm` (echo).
    Stream {
        /// Mode.
        mode: StreamMode,
        /// Decimation.
        decimation: u16,
    },
    /// `schm` (echo).
    Scheme {
        /// Axis.
        axis: u8,
        /// Scheme.
        scheme: Scheme,
    },
    /// `gain` (echo).
    Gains {
        /// Axis.
        axis: u8,
        /// Gains.
        gains: WireGains,
    },
    /// `modl` (echo).
    Model {
        /// Axis.
        axis: u8,
        /// Model.
        model: WireModel,
    },
    /// `dmdl`: the default model.
    DefaultModel {
        /// Axis.
        axis: u8,
        /// Model.
        model: WireModel,
    },
    /// `vest` (echo).
    Estimator {
        /// Axis.
        axis: u8,
        /// Estimator.
        estimator: WireEstimator,
    },
    /// `pred` (echo).
    Predictor {
        /// Axis.
        axis: u8,
        /// Predictor.
        predictor: WirePredictor,
    },
    /// `lgan` (echo).
    LinearGains {
        /// Axis.
        axis: u8,
        /// Gains.
        gains: WireLinearGains,
    },
    /// `prvw` (echo).
    Preview {
        /// Axis.
        axis: u8,
        /// Half-width of the preview's window, us.
        preview_us: i32,
    },
    /// `mvpf` (echo).
    MoveProfile {
        /// Axis.
        axis: u8,
        /// Move profile, mass estimate and measured force.
        profile: WireMoveProfile,
    },
    /// `mvld` (echo).
    Landing {
        /// Axis.
        axis: u8,
        /// Landing speed and distance.
        landing: WireLanding,
    },
    /// `estm` (echo).
    Estimates {
        /// Axis.
        axis: u8,
        /// Friction switch, dead-time switch, range and memory.
        estimates: WireEstimates,
    },
    /// `bias` (echo).
    Bias {
        /// Axis.
        axis: u8,
        /// Bias, Pa gauge (0: off).
        bias_pa: i32,
        /// Least pressure, Pa gauge.
        min_pa: i32,
    },
    /// `prlp` (echo).
    PressureLoop {
        /// Axis.
        axis: u8,
        /// Proportional gain, thousandths (0 with the integral rate 0: off).
        gain_milli: i32,
        /// Integral rate, thousandths of 1/s.
        integral_milli_per_s: i32,
    },
    /// `tpts`: points now loaded.
    PointsLoaded {
        /// Axis.
        axis: u8,
        /// Points loaded.
        loaded: u16,
    },
    /// `traj` (echo).
    Trajectory {
        /// Axis.
        axis: u8,
        /// Trajectory.
        trajectory: WireTrajectory,
    },
    /// `strt`.
    Started {
        /// Axis.
        axis: u8,
    },
    /// `stop`.
    Stopped {
        /// Axis.
        axis: u8,
    },
    /// `abrt`.
    Aborted,
    /// `smpl`.
    Sample(WireSample),
    /// `lock` (echo).
    Lock {
        /// Axis.
        axis: u8,
        /// Engaged.
        engaged: bool,
    },
    /// `stat`.
    Status(BoardStatus),
    /// `clrf`.
    FaultCleared {
        /// Axis.
        axis: u8,
    },
    /// `olrn` (echo).
    OpenLoop {
        /// Axis.
        axis: u8,
        /// Program.
        program: WireProgram,
    },
    /// `rset`.
    Reset {
        /// Axis.
        axis: u8,
    },
    /// `_err`: refused.
    Error(WireError),
}

impl Reply {
    /// The RPC name the reply carries.
    pub fn rpc_name(&self) -> [u8; 4] {
        *match self {
            Reply::Pong => b"_png",
            Reply::NamespaceCount { .. } | Reply::NamespaceName { .. } => b"_nms",
            Reply::RpcName { .. } => b"_rpc",
            Reply::RpcArgs { .. } => b"args",
            Reply::Info(_) => b"info",
            Reply::Rate { .. } => b"rate",
            Reply::Stream { .. } => b"strm",
            Reply::Scheme { .. } => b"schm",
            Reply::Gains { .. } => b"gain",
            Reply::Model { .. } => b"modl",
            Reply::DefaultModel { .. } => b"dmdl",
            Reply::Estimator { .. } => b"vest",
            Reply::Bias { .. } => b"bias",
            Reply::PressureLoop { .. } => b"prlp",
            Reply::Predictor { .. } => b"pred",
            Reply::LinearGains { .. } => b"lgan",
            Reply::Preview { .. } => b"prvw",
            Reply::MoveProfile { .. } => b"mvpf",
            Reply::Landing { .. } => b"mvld",
            Reply::Estimates { .. } => b"estm",
            Reply::PointsLoaded { .. } => b"tpts",
            Reply::Trajectory { .. } => b"traj",
            Reply::Started { .. } => b"strt",
            Reply::Stopped { .. } => b"stop",
            Reply::Aborted => b"abrt",
            Reply::Sample(_) => b"smpl",
            Reply::Lock { .. } => b"lock",
            Reply::Status(_) => b"stat",
            Reply::FaultCleared { .. } => b"clrf",
            Reply::OpenLoop { .. } => b"olrn",
            Reply::Reset { .. } => b"rset",
            Reply::Error(_) => b"_err",
        }
    }

    /// The reply frame from `mac`: upstream, POST (an error: STATUS `_err`), byte 8 = the
    /// RPC's namespace index (an error: 0; the board sets the handler's).
    pub fn encode(&self, mac: [u8; 6]) -> Result<Frame, FrameError> {
        let name = self.rpc_name();
        let method = match self {
            Reply::Error(_) => Method::Status,
            _ => Method::Post,
        };
        let mut frame = Frame::new(mac, method, name);
        frame.upstream = true;
        frame.id = namespace_of(&name).unwrap_or(0);
        let mut w = frame.writer();
        match *self {
            Reply::Pong | Reply::Aborted => {}
            Reply::NamespaceCount { count } => {
                w.u8(count)?;
            }
            Reply::NamespaceName { name, count } => {
                w.bytes(name.as_slice())?.u8(0)?.u8(count)?;
            }
            Reply::RpcName {
                namespace,
                index,
                count,
                name,
            } => {
                w.u8(namespace)?.u8(index)?.u8(count)?.bytes(&name)?;
            }
            Reply::RpcArgs {
                namespace,
                index,
                down,
                down_types,
                up,
                up_types,
            } => {
                w.u8(namespace)?
                    .u8(index)?
                    .u8(down.to_byte())?
                    .str(down_types.as_slice())?
                    .u8(up.to_byte())?
                    .str(up_types.as_slice())?;
            }
            Reply::Info(info) => {
                w.u8(info.axis)?
                    .u8(info.axes)?
                    .i32(info.rate_mhz)?
                    .i32(info.pm_per_count)?
                    .i32(info.max_pressure_pa)?
                    .u16(info.buffer_points)?;
            }
            Reply::Rate { rate_mhz } => {
                w.i32(rate_mhz)?;
            }
            Reply::Stream { mode, decimation } => {
                w.u8(mode.code())?.u16(decimation)?;
            }
            Reply::Scheme { axis, scheme } => {
                w.u8(axis)?.u8(scheme.number())?;
            }
            Reply::Gains { axis, gains } => {
                w.u8(axis)?;
                gains.write(&mut w)?;
            }
            Reply::Model { axis, model } | Reply::DefaultModel { axis, model } => {
                w.u8(axis)?;
                model.write(&mut w)?;
            }
            Reply::Estimator { axis, estimator } => {
                w.u8(axis)?;
                estimator.write(&mut w)?;
            }
            Reply::MoveProfile { axis, profile } => {
                w.u8(axis)?;
                profile.write(&mut w)?;
            }
            Reply::Landing { axis, landing } => {
                w.u8(axis)?;
                landing.write(&mut w)?;
            }
            Reply::Estimates { axis, estimates } => {
                w.u8(axis)?;
                estimates.write(&mut w)?;
            }
            Reply::Bias {
                axis,
                bias_pa,
                min_pa,
            } => {
                w.u8(axis)?.i32(bias_pa)?.i32(min_pa)?;
            }
            Reply::PressureLoop {
                axis,
                gain_milli,
                integral_milli_per_s,
            } => {
                w.u8(axis)?.i32(gain_milli)?.i32(integral_milli_per_s)?;
            }
            Reply::Preview { axis, preview_us } => {
                w.u8(axis)?.i32(preview_us)?;
            }
            Reply::Predictor { axis, predictor } => {
                w.u8(axis)?;
                predictor.write(&mut w)?;
            }
            Reply::LinearGains { axis, gains } => {
                w.u8(axis)?;
                gains.write(&mut w)?;
            }
            Reply::PointsLoaded { axis, loaded } => {
                w.u8(axis)?.u16(loaded)?;
            }
            Reply::Trajectory { axis, trajectory } => {
                w.u8(axis)?;
                trajectory.write(&mut w)?;
            }
            Reply::Started { axis }
            | Reply::Stopped { axis }
            | Reply::FaultCleared { axis }
            | Reply::Reset { axis } => {
                w.u8(axis)?;
            }
            Reply::Sample(sample) => sample.write(&mut w)?,
            Reply::Lock { axis, engaged } => {
                w.u8(axis)?.u8(u8::from(engaged))?;
            }
            Reply::Status(status) => status.write(&mut w)?,
            Reply::OpenLoop { axis, program } => {
                w.u8(axis)?;
                program.write(&mut w)?;
            }
            Reply::Error(e) => {
                w.u8(e.zone())?.u8(e.section())?;
            }
        }
        Ok(frame)
    }

    /// The reply a frame holds, as the answer to `request`: `_err` is [`Reply::Error`]; a frame
    /// of another RPC is [`WireError::NoSuchRpc`]; bad arguments or codes are
    /// [`WireError::BadArguments`] / [`WireError::BadValue`].
    pub fn decode(frame: &Frame, request: &Request) -> Result<Self, WireError> {
        let args = frame.args();
        if &frame.rpc == b"_err" {
            // Only the first two bytes count (BOWLER.md Q3).
            return match *args {
                [zone, section, ..] => Ok(Reply::Error(WireError::from_code(zone, section))),
                _ => Err(WireError::BadArguments),
            };
        }
        if frame.rpc != request.rpc().name {
            return Err(WireError::NoSuchRpc);
        }
        let mut r = Args(frame.reader());
        let reply = match *request {
            Request::Ping => return Ok(Reply::Pong),
            Request::NamespaceCount => {
                return Ok(Reply::NamespaceCount { count: r.u8()? });
            }
            Request::NamespaceName { .. } => {
                // name, NUL, count (legacy boards: the name alone).
                let end = args.iter().position(|b| *b == 0).unwrap_or(args.len());
                let name = Bytes::new(&args[..end]).ok_or(WireError::BadValue)?;
                let count = args.get(end + 1).copied().unwrap_or(0);
                return Ok(Reply::NamespaceName { name, count });
            }
            Request::RpcName { .. } => {
                let (namespace, index, count) = (r.u8()?, r.u8()?, r.u8()?);
                let name = r.0.bytes(4).ok_or(WireError::BadArguments)?;
                return Ok(Reply::RpcName {
                    namespace,
                    index,
                    count,
                    name: [name[0], name[1], name[2], name[3]],
                });
            }
            Request::RpcArgs { .. } => return decode_rpc_args(&mut r),
            Request::Info { .. } => Reply::Info(BoardInfo {
                axis: r.u8()?,
                axes: r.u8()?,
                rate_mhz: r.i32()?,
                pm_per_count: r.i32()?,
                max_pressure_pa: r.i32()?,
                buffer_points: r.u16()?,
            }),
            Request::SetRate { .. } => Reply::Rate { rate_mhz: r.i32()? },
            Request::SetStream { .. } => Reply::Stream {
                mode: r.code()?,
                decimation: r.u16()?,
            },
            Request::Abort => Reply::Aborted,
            Request::Sample { .. } => Reply::Sample(WireSample::read(&mut r)?),
            Request::Status { .. } => Reply::Status(BoardStatus::read(&mut r)?),
            _ => decode_axis_reply(request, r.u8()?, &mut r)?,
        };
        r.finish()?;
        Ok(reply)
    }
}

fn decode_rpc_args(r: &mut Args<'_>) -> Result<Reply, WireError> {
    let (namespace, index) = (r.u8()?, r.u8()?);
    let down = Method::from_byte(r.u8()?);
    let n = usize::from(r.u8()?);
    let down_types = r.0.bytes(n).ok_or(WireError::BadArguments)?;
    let up = Method::from_byte(r.u8()?);
    let n = usize::from(r.u8()?);
    let up_types = r.0.bytes(n).ok_or(WireError::BadArguments)?;
    Ok(Reply::RpcArgs {
        namespace,
        index,
        down,
        down_types: Bytes::new(down_types).ok_or(WireError::BadValue)?,
        up,
        up_types: Bytes::new(up_types).ok_or(WireError::BadValue)?,
    })
}

fn decode_axis_reply(request: &Request, axis: u8, r: &mut Args<'_>) -> Result<Reply, WireError> {
    Ok(match request {
        Request::SetScheme { .. } => Reply::Scheme {
            axis,
            scheme: r.code()?,
        },
        Request::SetGains { .. } => Reply::Gains {
            axis,
            gains: WireGains::read(r)?,
        },
        Request::SetModel { .. } => Reply::Model {
            axis,
            model: WireModel::read(r)?,
        },
        Request::DefaultModel { .. } => Reply::DefaultModel {
            axis,
            model: WireModel::read(r)?,
        },
        Request::SetEstimator { .. } => Reply::Estimator {
            axis,
            estimator: WireEstimator::read(r)?,
        },
        Request::SetPredictor { .. } => Reply::Predictor {
            axis,
            predictor: WirePredictor::read(r)?,
        },
        Request::SetLinearGains { .. } => Reply::LinearGains {
            axis,
            gains: WireLinearGains::read(r)?,
        },
        Request::SetPreview { .. } => Reply::Preview {
            axis,
            preview_us: r.i32()?,
        },
        Request::SetMoveProfile { .. } => Reply::MoveProfile {
            axis,
            profile: WireMoveProfile::read(r)?,
        },
        Request::SetLanding { .. } => Reply::Landing {
            axis,
            landing: WireLanding::read(r)?,
        },
        Request::SetEstimates { .. } => Reply::Estimates {
            axis,
            estimates: WireEstimates::read(r)?,
        },
        Request::SetBias { .. } => Reply::Bias {
            axis,
            bias_pa: r.i32()?,
            min_pa: r.i32()?,
        },
        Request::SetPressureLoop { .. } => Reply::PressureLoop {
            axis,
            gain_milli: r.i32()?,
            integral_milli_per_s: r.i32()?,
        },
        Request::LoadPoints { .. } => Reply::PointsLoaded {
            axis,
            loaded: r.u16()?,
        },
        Request::SetTrajectory { .. } => Reply::Trajectory {
            axis,
            trajectory: WireTrajectory::read(r)?,
        },
        Request::Start { .. } => Reply::Started { axis },
        Request::Stop { .. } => Reply::Stopped { axis },
        Request::SetLock { .. } => Reply::Lock {
            axis,
            engaged: r.bool()?,
        },
        Request::ClearFault { .. } => Reply::FaultCleared { axis },
        Request::OpenLoop { .. } => Reply::OpenLoop {
            axis,
            program: WireProgram::read(r)?,
        },
        Request::Reset { .. } => Reply::Reset { axis },
        _ => return Err(WireError::NoSuchRpc),
    })
}
