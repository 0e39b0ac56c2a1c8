//! The bridge's logic, free of sockets: what each received message does to the stage and what
//! goes back. [`crate::server`] puts it on TCP.
//!
//! - TRANSFORM or POSITION (any device name): its translation or position is a target in the
//!   image frame (RAS, mm); the registration maps it to the stage frame and the stage frame
//!   ([`crate::frame`]) to one position per axis (the one-axis stage: the first component).
//!   A target outside the workspace of any axis, not finite, one that an axis's stroke-limit
//!   rule refuses, while a fault is latched or while locked: refused as a whole with a STATUS
//!   error under the request's device name that names the axis and why, no axis touched.
//!   Otherwise a coordinated move ([`crate::stage::plan_coordinated`]: every axis on the
//!   slowest axis's duration) is loaded on every axis, then started on every axis, and a
//!   STATUS OK answers.
//! - STRING `stop`, `lock`, `release`, `home`, `clear` (clear a latched fault), any case:
//!   done on every axis, answered with STATUS OK; anything else: STATUS 12 (unknown
//!   instruction).
//! - GET_TRANS / GET_TRANSFORM: one pose TRANSFORM; GET_POSITION: the pose as the
//!   documented 28-byte POSITION (the quaternion of the registration's inverse linear part,
//!   which is a rotation when the registration is rigid); GET_STATUS: the state STATUS;
//!   STT_TRANS / STP_TRANS: pose streaming on / off (on at connection).
//! - Other types: STATUS 12. Rejected messages (bad CRC 9, unknown version 17, body too
//!   large 11, malformed content 2): a STATUS error; none touches the stage.
//!
//! The pose goes out as TRANSFORM `StagePose`: the stage's combined point (every axis's
//! position along its direction) through the inverse registration. The state goes out as
//! STATUS `StageState` (code 1 with error name `idle`, `moving`, `reached`, `stopped` or
//! `locked` and sub-code 0 to 4; code 3, error name `fault`, sub-code the fault code, when a
//! supervisor has latched a fault, the text naming the axis). A stage is `reached` when every
//! axis has passed the move's duration and is within its band; the STATUS then gives each
//! axis's error and its arrival time (the first poll since which it stayed in its band,
//! measured from its own move start, so at the poll's resolution). When an axis faults, the
//! bridge stops every other axis and engages its lock at its next poll (simulated boards do
//! it in the same control period, [`crate::sim_stage`]); `clear` clears every axis and
//! releases those locks.

use crate::config::BridgeConfig;
use crate::reply::{as_position, device, error, ok, type_text};
use crate::stage::{Stage, StageError, StageSample, plan_coordinated};
use pneubench_core::supervisor::FaultCode;
use pneubench_igtl::{DeviceName, Error, Event, Message, QueryKind, Transform, status_code};

pub use crate::reply::{Reply, StageState};
pub(crate) use crate::reply::{busy_status, link_lost_status};

/// Device name of the pose TRANSFORM.
pub const POSE_DEVICE: &str = "StagePose";
/// Device name of the state STATUS.
pub const STATE_DEVICE: &str = "StageState";

/// The bridge: the stage's axes, its config, and what it was told.
pub struct Bridge<S: Stage> {
    axes: Vec<S>,
    config: BridgeConfig,
    state: StageState,
    target_mm: Option<Vec<f64>>,
    duration_s: f64,
    last: Vec<Option<StageSample>>,
    arrived_s: Vec<Option<f64>>,
    fault_axis: Option<usize>,
    stopped_axis: Option<usize>,
    moves: u64,
    /// Whether pose TRANSFORMs are streamed (STT_/STP_TRANS).
    pub streaming: bool,
}

fn mm(values: &[f64]) -> String {
    let inner: Vec<String> = values.iter().map(|v| format!("{v:.3}")).collect();
    match inner.len() {
        1 => inner[0].clone(),
        _ => format!("({})", inner.join(", ")),
    }
}

impl<S: Stage> Bridge<S> {
    /// A bridge over a one-axis stage; a config of more axes drives only its first.
    pub fn new(stage: S, mut config: BridgeConfig) -> Self {
        if config.axes.len() > 1 {
            config.axes.truncate(1);
            let direction = config.axes[0].direction;
            config.frame = crate::frame::StageFrame::new(&[direction])
                .unwrap_or_else(|_| crate::frame::StageFrame::one_axis());
        }
        Self::build(vec![stage], config)
    }

    /// A bridge over one stage per axis of `config`, axis 1 first.
    pub fn with_axes(axes: Vec<S>, config: BridgeConfig) -> Result<Self, StageError> {
        if axes.len() != config.axes.len() {
            return Err(StageError(format!(
                "{} boards for a stage of {} axes",
                axes.len(),
                config.axes.len()
            )));
        }
        Ok(Self::build(axes, config))
    }

    fn build(axes: Vec<S>, config: BridgeConfig) -> Self {
        let n = axes.len();
        Self {
            axes,
            config,
            state: StageState::Idle,
            target_mm: None,
            duration_s: 0.0,
            last: vec![None; n],
            arrived_s: vec![None; n],
            fault_axis: None,
            stopped_axis: None,
            moves: 0,
            streaming: true,
        }
    }

    /// The config.
    pub fn config(&self) -> &BridgeConfig {
        &self.config
    }

    /// Axis 1's stage.
    pub fn stage(&self) -> &S {
        &self.axes[0]
    }

    /// Every axis's stage.
    pub fn stages(&self) -> &[S] {
        &self.axes
    }

    /// The state.
    pub fn state(&self) -> StageState {
        self.state
    }

    /// The axis (0-based) whose fault is latched, while the state is a fault.
    pub fn fault_axis(&self) -> Option<usize> {
        self.fault_axis
    }

    /// Axis 1's current target, m.
    pub fn target_m(&self) -> Option<f64> {
        self.target_mm.as_ref().map(|t| t[0] * 1e-3)
    }

    /// The current target per axis, axis mm.
    pub fn targets_mm(&self) -> Option<&[f64]> {
        self.target_mm.as_deref()
    }

    /// Each axis's arrival in the current move: its move time at the first poll since which it
    /// stayed within its band, s.
    pub fn arrivals_s(&self) -> &[Option<f64>] {
        &self.arrived_s
    }

    /// Moves started so far.
    pub fn moves(&self) -> u64 {
        self.moves
    }

    /// The latest sample of each axis.
    pub fn samples(&self) -> &[Option<StageSample>] {
        &self.last
    }

    fn name(&self, axis: usize) -> &str {
        &self.config.axes[axis].name
    }

    /// Polls every axis and updates the state; returns the state STATUS when it changed.
    pub fn poll(&mut self) -> Result<Option<Reply>, StageError> {
        let mut samples = Vec::with_capacity(self.axes.len());
        for (i, axis) in self.axes.iter_mut().enumerate() {
            let sample = axis
                .poll()
                .map_err(|e| StageError(format!("{}: {e}", self.config.axes[i].name)))?;
            samples.push(sample);
        }
        for (last, sample) in self.last.iter_mut().zip(&samples) {
            *last = Some(*sample);
        }
        let before = self.state;
        match samples.iter().position(|s| s.fault != FaultCode::None) {
            Some(axis) if !matches!(self.state, StageState::Fault(_)) => {
                self.state = StageState::Fault(samples[axis].fault);
                self.fault_axis = Some(axis);
                // The stage's supervisor: every other axis stopped and locked (best effort: a
                // board that does not answer keeps its own supervisor and watchdog).
                for (i, stage) in self.axes.iter_mut().enumerate() {
                    if i != axis {
                        let _ = stage.set_lock(true);
                    }
                }
            }
            Some(_) => {}
            None if matches!(self.state, StageState::Fault(_)) => {
                self.state = StageState::Idle;
                self.fault_axis = None;
            }
            None => {}
        }
        if self.state == StageState::Moving {
            self.track(&samples);
        }
        Ok((self.state != before).then(|| self.state_status()))
    }

    /// Arrival and the end of a move, from one poll of every axis.
    fn track(&mut self, samples: &[StageSample]) {
        let Some(target) = self.target_mm.clone() else {
            return;
        };
        if let Some(axis) = samples.iter().position(|s| !s.running) {
            self.state = StageState::Stopped;
            self.stopped_axis = Some(axis);
            return;
        }
        let mut reached = true;
        for (i, s) in samples.iter().enumerate() {
            let within = (s.position_m - target[i] * 1e-3).abs() <= self.config.axes[i].band_m;
            self.arrived_s[i] = match (within, self.arrived_s[i]) {
                (false, _) => None,
                (true, Some(at)) => Some(at),
                (true, None) => Some(s.move_time_s),
            };
            reached &= within && s.move_time_s >= self.duration_s;
        }
        if reached {
            self.state = StageState::Reached;
        }
    }

    /// The positions of the latest poll, axis mm (0 for an axis not polled yet).
    fn positions_mm(&self) -> Vec<f64> {
        self.last
            .iter()
            .map(|s| s.map_or(0.0, |s| s.position_m * 1e3))
            .collect()
    }

    /// The state as a STATUS.
    pub fn state_status(&self) -> Reply {
        let (code, subcode, text) = match self.state {
            StageState::Fault(fault) => {
                let axis = self.fault_axis.unwrap_or(0);
                let others = if self.axes.len() > 1 {
                    "; the other axes stopped and locked"
                } else {
                    ""
                };
                (
                    status_code::PANIC,
                    fault as i64,
                    format!(
                        "fault {} on {}: valves vented, lock engaged{others}; STRING clear to go on",
                        fault.name(),
                        self.name(axis)
                    ),
                )
            }
            state => {
                let subcode = match state {
                    StageState::Idle => 0,
                    StageState::Moving => 1,
                    StageState::Reached => 2,
                    StageState::Stopped => 3,
                    _ => 4,
                };
                let at = if self.last.iter().all(Option::is_some) {
                    format!(" at {} mm", mm(&self.positions_mm()))
                } else {
                    String::new()
                };
                let target = self
                    .target_mm
                    .as_ref()
                    .map_or(String::new(), |t| format!(", target {} mm", mm(t)));
                let detail = match (state, self.stopped_axis) {
                    (StageState::Reached, _) => self.arrival_text(),
                    (StageState::Stopped, Some(axis)) if self.axes.len() > 1 => {
                        format!("; {}'s law stopped during the move", self.name(axis))
                    }
                    _ => String::new(),
                };
                (
                    status_code::OK,
                    subcode,
                    format!("{}{at}{target}{detail}", state.word()),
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

    /// Each axis's error and arrival time, for the `reached` STATUS.
    fn arrival_text(&self) -> String {
        let (Some(target), true) = (&self.target_mm, self.axes.len() > 1) else {
            return String::new();
        };
        let errors: Vec<f64> = self
            .positions_mm()
            .iter()
            .zip(target)
            .map(|(p, t)| (p - t).abs())
            .collect();
        let arrivals: Vec<f64> = self
            .arrived_s
            .iter()
            .map(|a| a.unwrap_or(f64::NAN))
            .collect();
        let spread = arrivals.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - arrivals.iter().copied().fold(f64::INFINITY, f64::min);
        format!(
            "; errors {} mm; arrived at {} s, spread {:.0} ms (at the poll rate)",
            mm(&errors),
            mm(&arrivals),
            spread * 1e3
        )
    }

    /// The pose TRANSFORM (image frame), once every axis has been polled.
    pub fn pose(&self) -> Option<Reply> {
        if self.last.iter().any(Option::is_none) {
            return None;
        }
        let stage_mm = self.config.frame.to_stage(&self.positions_mm());
        let pose = self.config.registration.stage_pose_in_image(stage_mm);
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
        let axes_mm = self.config.frame.to_axes(stage_mm);
        for (i, (&q, axis)) in axes_mm.iter().zip(&self.config.axes).enumerate() {
            let (low, high) = (axis.workspace_min_mm, axis.workspace_max_mm);
            if !q.is_finite() || q < low || q > high {
                let on = if self.axes.len() == 1 {
                    format!("axis {}", i + 1)
                } else {
                    axis.name.clone()
                };
                return vec![error(
                    from,
                    status_code::OVERFLOW,
                    format!(
                        "target ({:.3}, {:.3}, {:.3}) mm in the image is {q:.3} mm on {on}, outside the workspace {low} to {high} mm: not moved",
                        image_mm[0], image_mm[1], image_mm[2]
                    ),
                )];
            }
        }
        vec![self.move_to(from, axes_mm)]
    }

    fn move_to(&mut self, from: DeviceName, target_mm: Vec<f64>) -> Reply {
        match self.state {
            StageState::Fault(fault) => {
                let on = self.name(self.fault_axis.unwrap_or(0)).to_string();
                return error(
                    from,
                    status_code::NOT_READY,
                    format!(
                        "fault {} latched on {on}: STRING clear first; not moved",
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
        let mut from_m = Vec::with_capacity(self.axes.len());
        for i in 0..self.axes.len() {
            match self.axes[i].poll() {
                Ok(sample) => {
                    self.last[i] = Some(sample);
                    from_m.push(sample.position_m);
                }
                Err(e) => {
                    let text = format!("stage: {}: {e}; not moved", self.name(i));
                    return error(from, status_code::UNKNOWN_ERROR, text);
                }
            }
        }
        let to_m: Vec<f64> = target_mm.iter().map(|t| t * 1e-3).collect();
        let limits: Vec<(f64, &_)> = self
            .config
            .axes
            .iter()
            .map(|a| (a.max_speed_mm_s * 1e-3, &a.supervisor))
            .collect();
        let plans = match plan_coordinated(&from_m, &to_m, &limits) {
            Ok(plans) => plans,
            Err((axis, e)) => {
                let on = if self.axes.len() == 1 {
                    String::new()
                } else {
                    format!("{}: ", self.name(axis))
                };
                return error(from, status_code::OVERFLOW, format!("{on}{e}; not moved"));
            }
        };
        // Every axis loaded first, then every axis started: the starts follow each other as
        // closely as the links allow.
        let started = (0..self.axes.len())
            .try_for_each(|i| self.axes[i].load_move(&plans[i]).map_err(|e| (i, e)))
            .and_then(|()| {
                (0..self.axes.len())
                    .try_for_each(|i| self.axes[i].start_loaded(&plans[i]).map_err(|e| (i, e)))
            });
        if let Err((axis, e)) = started {
            // Whatever started stops: no axis is left moving alone.
            for stage in &mut self.axes {
                let _ = stage.stop();
            }
            self.state = StageState::Stopped;
            let text = format!("stage: {}: {e}; every axis stopped", self.name(axis));
            return error(from, status_code::UNKNOWN_ERROR, text);
        }
        let duration_s = plans[0].duration_s;
        self.target_mm = Some(target_mm.clone());
        self.duration_s = duration_s;
        self.arrived_s = vec![None; self.axes.len()];
        self.stopped_axis = None;
        self.moves += 1;
        self.state = StageState::Moving;
        let from_mm: Vec<f64> = from_m.iter().map(|x| x * 1e3).collect();
        ok(
            from,
            &format!(
                "moving from {} to {} mm in {duration_s:.2} s",
                mm(&from_mm),
                mm(&target_mm)
            ),
        )
    }

    fn command(&mut self, from: DeviceName, command: &str) -> Reply {
        let every = |axes: &mut Vec<S>, f: &dyn Fn(&mut S) -> Result<(), StageError>| {
            axes.iter_mut().try_for_each(f)
        };
        let done = match command {
            "stop" => every(&mut self.axes, &|s| s.stop()).map(|()| StageState::Stopped),
            "lock" => every(&mut self.axes, &|s| s.set_lock(true)).map(|()| StageState::Locked),
            "release" => {
                every(&mut self.axes, &|s| s.set_lock(false)).map(|()| StageState::Stopped)
            }
            "clear" => {
                let faulted = self.fault_axis;
                let mut result = every(&mut self.axes, &|s| s.clear_fault());
                // The locks the stage's supervisor engaged on the other axes are released.
                if faulted.is_some() && result.is_ok() {
                    result = self
                        .axes
                        .iter_mut()
                        .enumerate()
                        .filter(|(i, _)| Some(*i) != faulted)
                        .try_for_each(|(_, s)| s.set_lock(false));
                }
                result.map(|()| StageState::Idle)
            }
            "home" => return self.move_to(from, self.config.home_mm()),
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
                    if command == "clear" {
                        self.fault_axis = None;
                    }
                }
                ok(from, command)
            }
            Err(e) => error(from, status_code::UNKNOWN_ERROR, format!("stage: {e}")),
        }
    }
}
