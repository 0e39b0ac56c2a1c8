//! Requests, host to board: one variant per RPC and argument shape, each with its encoding and
//! decoding. Decoding checks the arguments to their exact length and every code byte; value
//! ranges with a physical meaning are the board's to check.

use crate::error::WireError;
use crate::frame::{Frame, FrameError};
use crate::namespace::{RpcInfo, lookup, rpc};
use crate::wire::{
    Args, PointChunk, StreamMode, WireEstimates, WireEstimator, WireGains, WireLanding,
    WireLinearGains, WireModel, WireMoveProfile, WirePredictor, WireProgram, WireTrajectory,
};
use pneubench_core::control::Scheme;

/// A request to the board.
///
/// A `tpts` chunk (240 bytes) is held in place, as everything here (no heap), so the enum is
/// as large as that variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[allow(clippy::large_enum_variant)]
pub enum Request {
    /// `_png`: ping.
    Ping,
    /// `_nms` with no argument: how many namespaces.
    NamespaceCount,
    /// `_nms` with an index: a namespace's name.
    NamespaceName {
        /// Namespace index.
        index: u8,
    },
    /// `_rpc`: the name of an RPC.
    RpcName {
        /// Namespace index.
        namespace: u8,
        /// RPC index within it.
        index: u8,
    },
    /// `args`: the argument types of an RPC.
    RpcArgs {
        /// Namespace index.
        namespace: u8,
        /// RPC index within it.
        index: u8,
    },
    /// `info`: what the board and an axis are.
    Info {
        /// Axis.
        axis: u8,
    },
    /// `rate`: the control rate.
    SetRate {
        /// Rate, mHz.
        rate_mhz: i32,
    },
    /// `strm`: streaming.
    SetStream {
        /// Mode.
        mode: StreamMode,
        /// Ticks per sample (>= 1).
        decimation: u16,
    },
    /// `schm`: the scheme.
    SetScheme {
        /// Axis.
        axis: u8,
        /// Scheme.
        scheme: Scheme,
    },
    /// `gain`: the gains.
    SetGains {
        /// Axis.
        axis: u8,
        /// Gains.
        gains: WireGains,
    },
    /// `modl`: the law's model.
    SetModel {
        /// Axis.
        axis: u8,
        /// Model.
        model: WireModel,
    },
    /// `dmdl`: the law's default model.
    DefaultModel {
        /// Axis.
        axis: u8,
    },
    /// `vest`: the velocity estimator.
    SetEstimator {
        /// Axis.
        axis: u8,
        /// Estimator.
        estimator: WireEstimator,
    },
    /// `bias`: the bias-pressure mapping of the law's force.
    SetBias {
        /// Axis.
        axis: u8,
        /// Bias of both chambers, Pa gauge (0: off, one chamber driven and one vented).
        bias_pa: i32,
        /// Least pressure of either chamber under the bias, Pa gauge (0 with the bias off).
        min_pa: i32,
    },
    /// `prlp`: the cascaded pressure loop under the law's chamber commands.
    SetPressureLoop {
        /// Axis.
        axis: u8,
        /// Proportional gain, thousandths (0 with the integral rate 0: off).
        gain_milli: i32,
        /// Integral rate, thousandths of 1/s.
        integral_milli_per_s: i32,
    },
    /// `pred`: the predictor of the predicting schemes (4 and 7).
    SetPredictor {
        /// Axis.
        axis: u8,
        /// Predictor.
        predictor: WirePredictor,
    },
    /// `prvw`: the reference preview of the predicting schemes (4 and 7).
    SetPreview {
        /// Axis.
        axis: u8,
        /// Half-width of the preview's window, us (0: off).
        preview_us: i32,
    },
    /// `mvpf`: the move profile of the predicting schemes and the discrete-time scheme's mass
    /// estimate.
    SetMoveProfile {
        /// Axis.
        axis: u8,
        /// Move profile, mass estimate and measured force.
        profile: WireMoveProfile,
    },
    /// `mvld`: the landing at the end of the move profile.
    SetLanding {
        /// Axis.
        axis: u8,
        /// Landing speed and distance.
        landing: WireLanding,
    },
    /// `estm`: the discrete-time scheme's friction estimate and the predicting schemes'
    /// dead-time estimate.
    SetEstimates {
        /// Axis.
        axis: u8,
        /// Friction switch, dead-time switch, range and memory.
        estimates: WireEstimates,
    },
    /// `lgan`: the linear baselines' gains (PID and PVA).
    SetLinearGains {
        /// Axis.
        axis: u8,
        /// Gains.
        gains: WireLinearGains,
    },
    /// `tpts`: a chunk of the point list.
    LoadPoints {
        /// Axis.
        axis: u8,
        /// Buffer index of the first point.
        first: u16,
        /// The points.
        points: PointChunk,
    },
    /// `traj`: the trajectory.
    SetTrajectory {
        /// Axis.
        axis: u8,
        /// Trajectory.
        trajectory: WireTrajectory,
    },
    /// `strt`: start the law.
    Start {
        /// Axis.
        axis: u8,
    },
    /// `stop`: stop.
    Stop {
        /// Axis.
        axis: u8,
    },
    /// `abrt`: abort every axis.
    Abort,
    /// `smpl` GET: the latest sample.
    Sample {
        /// Axis.
        axis: u8,
    },
    /// `lock`: the rod lock.
    SetLock {
        /// Axis.
        axis: u8,
        /// Engaged.
        engaged: bool,
    },
    /// `stat`: state, faults and timing.
    Status {
        /// Axis.
        axis: u8,
    },
    /// `clrf`: clear a latched fault.
    ClearFault {
        /// Axis.
        axis: u8,
    },
    /// `olrn`: an open-loop program.
    OpenLoop {
        /// Axis.
        axis: u8,
        /// The program.
        program: WireProgram,
    },
    /// `rset`: reset the axis and its rig to the initial state.
    Reset {
        /// Axis.
        axis: u8,
    },
}

impl Request {
    /// The RPC it is.
    pub fn rpc(&self) -> &'static RpcInfo {
        match self {
            Request::Ping => &rpc::PING,
            Request::NamespaceCount | Request::NamespaceName { .. } => &rpc::NMS,
            Request::RpcName { .. } => &rpc::RPC,
            Request::RpcArgs { .. } => &rpc::ARGS,
            Request::Info { .. } => &rpc::INFO,
            Request::SetRate { .. } => &rpc::RATE,
            Request::SetStream { .. } => &rpc::STRM,
            Request::SetScheme { .. } => &rpc::SCHM,
            Request::SetGains { .. } => &rpc::GAIN,
            Request::SetModel { .. } => &rpc::MODL,
            Request::DefaultModel { .. } => &rpc::DMDL,
            Request::SetEstimator { .. } => &rpc::VEST,
            Request::SetBias { .. } => &rpc::BIAS,
            Request::SetPressureLoop { .. } => &rpc::PRLP,
            Request::SetPredictor { .. } => &rpc::PRED,
            Request::SetLinearGains { .. } => &rpc::LGAN,
            Request::SetPreview { .. } => &rpc::PRVW,
            Request::SetMoveProfile { .. } => &rpc::MVPF,
            Request::SetLanding { .. } => &rpc::MVLD,
            Request::SetEstimates { .. } => &rpc::ESTM,
            Request::LoadPoints { .. } => &rpc::TPTS,
            Request::SetTrajectory { .. } => &rpc::TRAJ,
            Request::Start { .. } => &rpc::STRT,
            Request::Stop { .. } => &rpc::STOP,
            Request::Abort => &rpc::ABRT,
            Request::Sample { .. } => &rpc::SMPL,
            Request::SetLock { .. } => &rpc::LOCK,
            Request::Status { .. } => &rpc::STAT,
            Request::ClearFault { .. } => &rpc::CLRF,
            Request::OpenLoop { .. } => &rpc::OLRN,
            Request::Reset { .. } => &rpc::RSET,
        }
    }

    /// The axis it concerns (`None`: the board as a whole).
    pub fn axis(&self) -> Option<u8> {
        match *self {
            Request::Info { axis }
            | Request::SetScheme { axis, .. }
            | Request::SetGains { axis, .. }
            | Request::SetModel { axis, .. }
            | Request::DefaultModel { axis }
            | Request::SetEstimator { axis, .. }
            | Request::SetBias { axis, .. }
            | Request::SetPressureLoop { axis, .. }
            | Request::SetPredictor { axis, .. }
            | Request::SetLinearGains { axis, .. }
            | Request::SetPreview { axis, .. }
            | Request::SetMoveProfile { axis, .. }
            | Request::SetLanding { axis, .. }
            | Request::SetEstimates { axis, .. }
            | Request::LoadPoints { axis, .. }
            | Request::SetTrajectory { axis, .. }
            | Request::Start { axis }
            | Request::Stop { axis }
            | Request::Sample { axis }
            | Request::SetLock { axis, .. }
            | Request::Status { axis }
            | Request::ClearFault { axis }
            | Request::OpenLoop { axis, .. }
            | Request::Reset { axis } => Some(axis),
            Request::Ping
            | Request::NamespaceCount
            | Request::NamespaceName { .. }
            | Request::RpcName { .. }
            | Request::RpcArgs { .. }
            | Request::SetRate { .. }
            | Request::SetStream { .. }
            | Request::Abort => None,
        }
    }

    /// The request frame to `mac` (downstream, byte 8 = 0).
    pub fn encode(&self, mac: [u8; 6]) -> Result<Frame, FrameError> {
        let info = self.rpc();
        let mut frame = Frame::new(mac, info.down, info.name);
        let mut w = frame.writer();
        if let Some(axis) = self.axis() {
            w.u8(axis)?;
        }
        match *self {
            Request::Ping
            | Request::NamespaceCount
            | Request::Abort
            | Request::Info { .. }
            | Request::DefaultModel { .. }
            | Request::Start { .. }
            | Request::Stop { .. }
            | Request::Sample { .. }
            | Request::Status { .. }
            | Request::ClearFault { .. }
            | Request::Reset { .. } => {}
            Request::NamespaceName { index } => {
                w.u8(index)?;
            }
            Request::RpcName { namespace, index } | Request::RpcArgs { namespace, index } => {
                w.u8(namespace)?.u8(index)?;
            }
            Request::SetRate { rate_mhz } => {
                w.i32(rate_mhz)?;
            }
            Request::SetStream { mode, decimation } => {
                w.u8(mode.code())?.u16(decimation)?;
            }
            Request::SetScheme { scheme, .. } => {
                w.u8(scheme.number())?;
            }
            Request::SetGains { gains, .. } => gains.write(&mut w)?,
            Request::SetModel { model, .. } => model.write(&mut w)?,
            Request::SetEstimator { estimator, .. } => estimator.write(&mut w)?,
            Request::SetPredictor { predictor, .. } => predictor.write(&mut w)?,
            Request::SetLinearGains { gains, .. } => gains.write(&mut w)?,
            Request::SetPreview { preview_us, .. } => {
                w.i32(preview_us)?;
            }
            Request::SetMoveProfile { profile, .. } => profile.write(&mut w)?,
            Request::SetLanding { landing, .. } => landing.write(&mut w)?,
            Request::SetEstimates { estimates, .. } => estimates.write(&mut w)?,
            Request::SetBias {
                bias_pa, min_pa, ..
            } => {
                w.i32(bias_pa)?.i32(min_pa)?;
            }
            Request::SetPressureLoop {
                gain_milli,
                integral_milli_per_s,
                ..
            } => {
                w.i32(gain_milli)?.i32(integral_milli_per_s)?;
            }
            Request::LoadPoints { first, points, .. } => {
                w.u16(first)?;
                points.write(&mut w)?;
            }
            Request::SetTrajectory { trajectory, .. } => trajectory.write(&mut w)?,
            Request::SetLock { engaged, .. } => {
                w.u8(u8::from(engaged))?;
            }
            Request::OpenLoop { program, .. } => program.write(&mut w)?,
        }
        Ok(frame)
    }

    /// The request a frame holds. The error is what the board answers with.
    pub fn decode(frame: &Frame) -> Result<Self, WireError> {
        let (_, info) = lookup(&frame.rpc, frame.method)?;
        let args = frame.args();
        // The core namespaces, with the reference stack's codes.
        match &info.name {
            b"_png" => {
                return if args.is_empty() {
                    Ok(Request::Ping)
                } else {
                    Err(WireError::TooLong)
                };
            }
            b"_nms" => {
                return match *args {
                    [] => Ok(Request::NamespaceCount),
                    [index] => Ok(Request::NamespaceName { index }),
                    _ => Err(WireError::TooLong),
                };
            }
            b"_rpc" | b"args" => {
                let (namespace, index) = match *args {
                    [] => return Err(WireError::RpcNamespace),
                    [_] => return Err(WireError::RpcIndex),
                    [namespace, index] => (namespace, index),
                    _ => return Err(WireError::TooLong),
                };
                return Ok(if &info.name == b"_rpc" {
                    Request::RpcName { namespace, index }
                } else {
                    Request::RpcArgs { namespace, index }
                });
            }
            _ => {}
        }
        let mut r = Args(frame.reader());
        let request = match &info.name {
            b"rate" => Request::SetRate { rate_mhz: r.i32()? },
            b"strm" => Request::SetStream {
                mode: r.code()?,
                decimation: r.u16()?,
            },
            b"abrt" => Request::Abort,
            name => decode_axis_request(name, r.u8()?, &mut r)?,
        };
        r.finish()?;
        Ok(request)
    }
}

fn decode_axis_request(name: &[u8; 4], axis: u8, r: &mut Args<'_>) -> Result<Request, WireError> {
    Ok(match name {
        b"info" => Request::Info { axis },
        b"schm" => Request::SetScheme {
            axis,
            scheme: r.code()?,
        },
        b"gain" => Request::SetGains {
            axis,
            gains: WireGains::read(r)?,
        },
        b"modl" => Request::SetModel {
            axis,
            model: WireModel::read(r)?,
        },
        b"dmdl" => Request::DefaultModel { axis },
        b"vest" => Request::SetEstimator {
            axis,
            estimator: WireEstimator::read(r)?,
        },
        b"pred" => Request::SetPredictor {
            axis,
            predictor: WirePredictor::read(r)?,
        },
        b"lgan" => Request::SetLinearGains {
            axis,
            gains: WireLinearGains::read(r)?,
        },
        b"prvw" => Request::SetPreview {
            axis,
            preview_us: r.i32()?,
        },
        b"mvpf" => Request::SetMoveProfile {
            axis,
            profile: WireMoveProfile::read(r)?,
        },
        b"mvld" => Request::SetLanding {
            axis,
            landing: WireLanding::read(r)?,
        },
        b"estm" => Request::SetEstimates {
            axis,
            estimates: WireEstimates::read(r)?,
        },
        b"bias" => Request::SetBias {
            axis,
            bias_pa: r.i32()?,
            min_pa: r.i32()?,
        },
        b"prlp" => Request::SetPressureLoop {
            axis,
            gain_milli: r.i32()?,
            integral_milli_per_s: r.i32()?,
        },
        b"tpts" => Request::LoadPoints {
            axis,
            first: r.u16()?,
            points: PointChunk::read(r)?,
        },
        b"traj" => Request::SetTrajectory {
            axis,
            trajectory: WireTrajectory::read(r)?,
        },
        b"strt" => Request::Start { axis },
        b"stop" => Request::Stop { axis },
        b"smpl" => Request::Sample { axis },
        b"lock" => Request::SetLock {
            axis,
            engaged: r.bool()?,
        },
        b"stat" => Request::Status { axis },
        b"clrf" => Request::ClearFault { axis },
        b"olrn" => Request::OpenLoop {
            axis,
            program: WireProgram::read(r)?,
        },
        b"rset" => Request::Reset { axis },
        _ => return Err(WireError::NoSuchRpc),
    })
}
