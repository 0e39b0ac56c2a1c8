//! What the bridge sends: [`Reply`], and the STATUS and POSITION helpers.

use pneubench_igtl::{
    DeviceName, Envelope, Message, Name, Position, Status, Timestamp, Transform, encode,
    status_code,
};

use pneubench_core::supervisor::FaultCode;

/// What the stage is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageState {
    /// Not driven, no target yet.
    Idle,
    /// Moving to a target.
    Moving,
    /// At the target, every axis within its band, held by its law.
    Reached,
    /// Stopped by command (valves vented), or an axis's law stopped during a move.
    Stopped,
    /// Locked by command.
    Locked,
    /// A supervisor latched a fault ([`crate::Bridge::fault_axis`] says which axis): its valves
    /// vented, its lock engaged; every other axis stopped and locked.
    Fault(FaultCode),
}

impl StageState {
    pub(crate) fn word(self) -> &'static str {
        match self {
            StageState::Idle => "idle",
            StageState::Moving => "moving",
            StageState::Reached => "reached",
            StageState::Stopped => "stopped",
            StageState::Locked => "locked",
            StageState::Fault(_) => "fault",
        }
    }
}

/// An outgoing message.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// A STATUS.
    Status {
        /// Device name.
        device: DeviceName,
        /// Status code.
        code: u16,
        /// Sub-code.
        subcode: i64,
        /// Error name (at most 20 bytes).
        name: &'static str,
        /// Description.
        text: String,
    },
    /// A POSITION.
    Position {
        /// Device name.
        device: DeviceName,
        /// The position and orientation.
        position: Position,
    },
    /// A TRANSFORM.
    Transform {
        /// Device name.
        device: DeviceName,
        /// The transform.
        transform: Transform,
    },
}

impl Reply {
    /// Encodes it in header `version` at `timestamp`.
    pub fn encode(&self, version: u16, timestamp: Timestamp) -> Vec<u8> {
        let (device, message) = match self {
            Reply::Status {
                device,
                code,
                subcode,
                name,
                text,
            } => (
                *device,
                Message::Status(Status {
                    code: *code,
                    subcode: *subcode,
                    error_name: Name::new(name, "error name").unwrap_or(Name::EMPTY),
                    message: text.as_bytes(),
                }),
            ),
            Reply::Transform { device, transform } => (*device, Message::Transform(*transform)),
            Reply::Position { device, position } => (*device, Message::Position(*position)),
        };
        let envelope = Envelope {
            version,
            device_name: device,
            timestamp,
            message_id: 0,
            metadata: &[],
        };
        let mut out = vec![0u8; 512 + message.content_size()];
        match encode(&mut out, &envelope, &message) {
            Ok(n) => out.truncate(n),
            Err(_) => out.clear(), // not reached: the buffer is sized above
        }
        out
    }
}

pub(crate) fn device(name: &str) -> DeviceName {
    Name::new(name, "device name").unwrap_or(Name::EMPTY)
}

/// A pose TRANSFORM as a POSITION: the translation and the quaternion (OX, OY, OZ, W) of the
/// 3x3 part, by Shepperd's method (the largest of the four squared components first).
pub(crate) fn as_position(pose: Reply) -> Reply {
    let Reply::Transform { device, transform } = pose else {
        return pose;
    };
    let m = transform.matrix.map(|row| row.map(f64::from));
    let trace = m[0][0] + m[1][1] + m[2][2];
    let (x, y, z, w) = if trace > 0.0 {
        let s = 2.0 * (1.0 + trace).sqrt();
        (
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
            s / 4.0,
        )
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = 2.0 * (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt();
        (
            s / 4.0,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[2][1] - m[1][2]) / s,
        )
    } else if m[1][1] > m[2][2] {
        let s = 2.0 * (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt();
        (
            (m[0][1] + m[1][0]) / s,
            s / 4.0,
            (m[1][2] + m[2][1]) / s,
            (m[0][2] - m[2][0]) / s,
        )
    } else {
        let s = 2.0 * (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt();
        (
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            s / 4.0,
            (m[1][0] - m[0][1]) / s,
        )
    };
    Reply::Position {
        device,
        position: Position {
            position_mm: transform.translation_mm(),
            quaternion: [x, y, z, w].map(|v| v as f32),
        },
    }
}

pub(crate) fn type_text(name: &pneubench_igtl::TypeName) -> String {
    format!("{}", name.as_bytes().escape_ascii())
}

pub(crate) fn ok(device: DeviceName, text: &str) -> Reply {
    Reply::Status {
        device,
        code: status_code::OK,
        subcode: 0,
        name: "OK",
        text: text.to_string(),
    }
}

pub(crate) fn error(device: DeviceName, code: u16, text: String) -> Reply {
    Reply::Status {
        device,
        code,
        subcode: 0,
        name: "Error",
        text,
    }
}

/// The STATUS a second peer gets before it is closed.
pub(crate) fn busy_status() -> Reply {
    error(
        device(crate::bridge::STATE_DEVICE),
        status_code::BUSY,
        "another peer is connected".into(),
    )
}

/// The state STATUS while the board does not answer.
pub(crate) fn link_lost_status(text: &str) -> Reply {
    error(
        device(crate::bridge::STATE_DEVICE),
        status_code::TIME_OUT,
        text.to_string(),
    )
}
