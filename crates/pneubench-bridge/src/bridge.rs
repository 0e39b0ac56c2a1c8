//! The bridge's logic, free of sockets: what each received message does to the stage and what
//! goes back. [`crate::server`] puts it on TCP.
//!
//! - TRANSFORM or POSITION (any device name): its translation or position is a target in the
//!   image frame (RAS, mm); the registration maps it to the stage; axis 1 takes the first
//!   component. Outside the workspace, not finite, while a fault is latched or while locked:
//!   refused with a STATUS error under the request's device name, the stage untouched.
//!   Otherwise a planned move ([`crate::stage::plan_move`]) starts and a STATUS OK answers.
//! - STRING `stop`, `lock`, `release`, `home`, `clear` (clear a latched fault), any case:
//!   done, answered with STATUS OK; anything else: STATUS 12 (unknown instruction).
//! - GET_TRANS / GET_TRANSFORM: one pose TRANSFORM; GET_POSITION: the pose as the
//!   documented 28-byte POSITION (the quaternion of the registration's inverse linear part,
//!   which is a rotation when the registration is rigid); GET_STATUS: the state STATUS; STT_TRANS / STP_TRANS: pose streaming on / off (on at connection).
//! - Other types: STATUS 12. Rejected messages (bad CRC 9, unknown version 17, body too
//!   large 11, malformed content 2): a STATUS error; none touches the stage.
//!
//! The pose goes out as TRANSFORM `StagePose`, the state as STATUS `StageState` (code 1 with
//! error name `idle`, `moving`, `reached`, `stopped` or `locked` and sub-code 0 to 4; code 3,
//! error name `fault`, sub-code the fault code, when the supervisor has latched a fault).

use crate::config::BridgeConfig;
use crate::stage::{Stage, StageError, StageSample, plan_move};
use pneubench_core::supervisor::FaultCode;
use pneubench_igtl::{
    DeviceName, Envelope, Error, Event, Message, Name, Position, QueryKind, Status, Timestamp,
    Transform, encode, status_code,
};

/// Device name of the pose TRANSFORM.
pub const POSE_DEVICE: &str = "StagePose";
/// Device name of the state STATUS.
pub const STATE_DEVICE: &str = "StageState";

/// What the stage is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageState {
    /// Not driven, no target yet.
    Idle,
    /// Moving to a target.
    Moving,
    /// At the target, within the band, held by the law.
    Reached,
    /// Stopped by command (valves vented).
    Stopped,
    /// Locked by command.
    Locked,
    /// The supervisor latched a fault: valves vented, lock engaged.
    Fault(FaultCode),
}

impl StageState {
    fn word(self) -> &'static str {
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

fn device(name: &str) -> DeviceName {
    Name::new(name, "device name").unwrap_or(Name::EMPTY)
}

/// The bridge: a stage, its config, and what it was told.
pub struct Bridge<S: Stage> {
    stage: S,
    config: BridgeConfig,
    state: StageState,
    target_m: Option<f64>,
    duration_s: f64,
    last: Option<StageSample>,
    /// Whether pose TRANSFORMs are streamed (STT_/STP_TRANS).
    pub streaming: bool,
}

impl<S: Stage> Bridge<S> {
    /// A bridge over `stage`.
    pub fn new(stage: S, config: BridgeConfig) -> Self {
        Self {
            stage,
            config,
            state: StageState::Idle,
            target_m: None,
            duration_s: 0.0,
            last: None,
            streaming: true,
        }
    }

    /// The config.
    pub fn config(&self) -> &BridgeConfig {
        &self.config
    }

    /// The stage.
    pub fn stage(&self) -> &S {
        &self.stage
    }

    /// The state.
    pub fn state(&self) -> StageState {
        self.state
    }

    /// The current target, m.
    pub fn target_m(&self) -> Option<f64> {
        self.target_m
    }

    /// Polls the stage and updates the state; returns the state STATUS when it changed.
    pub fn poll(&mut self) -> Result<Option<Reply>, StageError> {
        let sample = self.stage.poll()?;
        self.last = Some(sample);
        let before = self.state;
        self.state = match (self.state, sample.fault) {
            (_, FaultCode::None) if matches!(self.state, StageState::Fault(_)) => StageState::Idle,
            (_, FaultCode::None) => self.state,
            (_, fault) => StageState::Fault(fault),
        };
        if self.state == StageState::Moving {
            if !sample.running {
                self.state = StageState::Stopped;
            } else if let Some(target) = self.target_m {
                if sample.move_time_s >= self.duration_s
                    && (sample.position_m - target).abs() <= self.config.band_m
                {
                    self.state = StageState::Reached;
                }
            }
        }
        Ok((self.state != before).then(|| self.state_status()))
    }

    /// The state as a STATUS.
    pub fn state_status(&self) -> Reply {
        let (code, subcode, text) = match self.state {
            StageState::Fault(fault) => (
                status_code::PANIC,
                fault as i64,
                format!(
                    "fault {}: valves vented, lock engaged; STRING clear to go on",
                    fault.name()
                ),
            ),
            state => {
                let subcode = match state {
                    StageState::Idle => 0,
                    StageState::Moving => 1,
                    StageState::Reached => 2,
                    StageState::Stopped => 3,
                    _ => 4,
                };
                let at = self.last.map_or(String::new(), |s| {
                    format!(" at {:.3} mm", s.position_m * 1e3)
                });
                let target = self
                    .target_m
                    .map_or(String::new(), |t| format!(", target {:.3} mm", t * 1e3));
                (
                    status_code::OK,
                    subcode,
                    format!("{}{at}{target}", state.word()),
                )
            }
        };
        Reply::Status {
            device: device(STATE_DEVICE),
            code,
            subcode,
            name: self.state.word(),
            text,
        }
    }

    /// The pose TRANSFORM (image frame), once the stage has been polled.
    pub fn pose(&self) -> Option<Reply> {
        let sample = self.last?;
        let pose =
            self.config
                .registration
                .stage_pose_in_image([sample.position_m * 1e3, 0.0, 0.0]);
        Some(Reply::Transform {
            device: device(POSE_DEVICE),
            transform: Transform {
                matrix: pose.map(|row| row.map(|v| v as f32)),
            },
        })
    }

    /// What a received message or rejection does; returns the replies.
    pub fn handle(&mut self, event: &Event<'_>) -> Vec<Reply> {
        let packet = match event {
            Ok(packet) => packet,
            Err(rejected) => {
                let code = match rejected.error {
                    Error::BadCrc { .. } => status_code::CHECKSUM_ERROR,
                    Error::UnsupportedVersion { .. } => status_code::UNKNOWN_VERSION,
                    Error::BodyTooLarge { .. } => status_code::RESOURCE_ERROR,
                    _ => status_code::UNKNOWN_ERROR,
                };
                let text = format!(
                    "{} refused: {}",
                    type_text(&rejected.header.type_name),
                    rejected.error
                );
                return vec![error(rejected.header.device_name, code, text)];
            }
        };
        let from = packet.header.device_name;
        let message = match packet.message() {
            Ok(message) => message,
            Err(e) => {
                let text = format!("{} refused: {e}", type_text(&packet.header.type_name));
                return vec![error(from, status_code::UNKNOWN_ERROR, text)];
            }
        };
        match message {
            Message::Transform(t) => {
                let [x, y, z] = t.translation_mm();
                self.target(from, [f64::from(x), f64::from(y), f64::from(z)])
            }
            Message::Position(p) => {
                let [x, y, z] = p.position_mm;
                self.target(from, [f64::from(x), f64::from(y), f64::from(z)])
            }
            Message::String(text) => {
                let command = String::from_utf8_lossy(text.bytes)
                    .trim()
                    .to_ascii_lowercase();
                vec![self.command(from, &command)]
            }
            Message::Query(q) => match (q.kind, q.data_type.as_bytes()) {
                (QueryKind::Get, b"TRANS" | b"TRANSFORM") => self.pose().into_iter().collect(),
                (QueryKind::Get, b"POSITION") => self.pose().map(as_position).into_iter().collect(),
                (QueryKind::Get, b"STATUS") => vec![self.state_status()],
                (QueryKind::Start, b"TRANS" | b"TRANSFORM") => {
                    self.streaming = true;
                    vec![ok(from, "pose streaming on")]
                }
                (QueryKind::Stop, b"TRANS" | b"TRANSFORM") => {
                    self.streaming = false;
                    vec![ok(from, "pose streaming off")]
                }
                (QueryKind::Reply, _) => vec![],
                _ => vec![error(
                    from,
                    status_code::ILLEGAL_INSTRUCTION,
                    format!("{} is not supported", type_text(&packet.header.type_name)),
                )],
            },
            Message::Status(_) => vec![],
            _ => vec![error(
                from,
                status_code::ILLEGAL_INSTRUCTION,
                format!(
                    "message type {} is not supported (TRANSFORM, POSITION, STRING, GET_/STT_/STP_ are)",
                    type_text(&packet.header.type_name)
                ),
            )],
        }
    }

    fn target(&mut self, from: DeviceName, image_mm: [f64; 3]) -> Vec<Reply> {
        let stage_mm = self.config.registration.image_to_stage(image_mm);
        let x_mm = stage_mm[0];
        let (low, high) = (
            self.config.workspace_min_mm[0],
            self.config.workspace_max_mm[0],
        );
        if !x_mm.is_finite() || x_mm < low || x_mm > high {
            return vec![error(
                from,
                status_code::OVERFLOW,
                format!(
                    "target ({:.3}, {:.3}, {:.3}) mm in the image is {x_mm:.3} mm on axis 1, outside the workspace {low} to {high} mm: not moved",
                    image_mm[0], image_mm[1], image_mm[2]
                ),
            )];
        }
        vec![self.move_to(from, x_mm * 1e-3)]
    }

    fn move_to(&mut self, from: DeviceName, target_m: f64) -> Reply {
        match self.state {
            StageState::Fault(fault) => {
                return error(
                    from,
                    status_code::NOT_READY,
                    format!(
                        "fault {} latched: STRING clear first; not moved",
                        fault.name()
                    ),
                );
            }
            StageState::Locked => {
                return error(
                    from,
                    status_code::NOT_READY,
                    "locked: STRING release first; not moved".into(),
                );
            }
            _ => {}
        }
        let from_m = match self.stage.poll() {
            Ok(sample) => {
                self.last = Some(sample);
                sample.position_m
            }
            Err(e) => return error(from, status_code::UNKNOWN_ERROR, format!("stage: {e}")),
        };
        let plan = match plan_move(
            from_m,
            target_m,
            self.config.max_speed_mm_s * 1e-3,
            &self.config.supervisor,
        ) {
            Ok(plan) => plan,
            Err(e) => return error(from, status_code::OVERFLOW, format!("{e}; not moved")),
        };
        if let Err(e) = self.stage.start_move(&plan) {
            return error(from, status_code::UNKNOWN_ERROR, format!("stage: {e}"));
        }
        self.target_m = Some(target_m);
        self.duration_s = plan.duration_s;
        self.state = StageState::Moving;
        ok(
            from,
            &format!(
                "moving from {:.3} to {:.3} mm in {:.2} s",
                from_m * 1e3,
                target_m * 1e3,
                plan.duration_s
            ),
        )
    }

    fn command(&mut self, from: DeviceName, command: &str) -> Reply {
        let done = match command {
            "stop" => self.stage.stop().map(|()| StageState::Stopped),
            "lock" => self.stage.set_lock(true).map(|()| StageState::Locked),
            "release" => self.stage.set_lock(false).map(|()| StageState::Stopped),
            "clear" => self.stage.clear_fault().map(|()| StageState::Idle),
            "home" => return self.move_to(from, self.config.home_mm[0] * 1e-3),
            _ => {
                return error(
                    from,
                    status_code::ILLEGAL_INSTRUCTION,
                    format!("unknown command {command:?} (stop, lock, release, home, clear)"),
                );
            }
        };
        match done {
            Ok(state) => {
                if !matches!(self.state, StageState::Fault(_)) || command == "clear" {
                    self.state = state;
                }
                ok(from, command)
            }
            Err(e) => error(from, status_code::UNKNOWN_ERROR, format!("stage: {e}")),
        }
    }
}

/// A pose TRANSFORM as a POSITION: the translation and the quaternion (OX, OY, OZ, W) of the
/// 3x3 part, by Shepperd's method (the largest of the four squared components first).
fn as_position(pose: Reply) -> Reply {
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

fn type_text(name: &pneubench_igtl::TypeName) -> String {
    format!("{}", name.as_bytes().escape_ascii())
}

fn ok(device: DeviceName, text: &str) -> Reply {
    Reply::Status {
        device,
        code: status_code::OK,
        subcode: 0,
        name: "OK",
        text: text.to_string(),
    }
}

fn error(device: DeviceName, code: u16, text: String) -> Reply {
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
        device(STATE_DEVICE),
        status_code::BUSY,
        "another peer is connected".into(),
    )
}

/// The state STATUS while the board does not answer.
pub(crate) fn link_lost_status(text: &str) -> Reply {
    error(
        device(STATE_DEVICE),
        status_code::TIME_OUT,
        text.to_string(),
    )
}
