//! The bridge's logic over a recording stage: what each message does to the stage, and what
//! it answers.

use pneubench_bridge::{
    Bridge, BridgeConfig, MovePlan, Reply, Stage, StageError, StageSample, StageState,
};
use pneubench_core::supervisor::FaultCode;
use pneubench_igtl::{Envelope, Message, Packet, Parser, Text, Transform, encode, status_code};

#[derive(Default)]
struct Recorder {
    calls: Vec<String>,
    sample: Option<StageSample>,
}

impl Recorder {
    fn sample(&self) -> StageSample {
        self.sample.unwrap_or(StageSample {
            position_m: 0.01,
            move_time_s: 0.0,
            running: false,
            locked: false,
            fault: FaultCode::None,
        })
    }
}

impl Stage for Recorder {
    fn poll(&mut self) -> Result<StageSample, StageError> {
        Ok(self.sample())
    }
    fn start_move(&mut self, plan: &MovePlan) -> Result<(), StageError> {
        self.calls.push(format!("move {:.4}", plan.target_m));
        Ok(())
    }
    fn stop(&mut self) -> Result<(), StageError> {
        self.calls.push("stop".into());
        Ok(())
    }
    fn set_lock(&mut self, engaged: bool) -> Result<(), StageError> {
        self.calls.push(format!("lock {engaged}"));
        Ok(())
    }
    fn clear_fault(&mut self) -> Result<(), StageError> {
        self.calls.push("clear".into());
        Ok(())
    }
}

fn bridge(igtl: &str) -> Bridge<Recorder> {
    let (config, _) = BridgeConfig::from_toml_str(&format!("[igtl]\n{igtl}"), "t").unwrap();
    Bridge::new(Recorder::default(), config)
}

/// Feeds encoded bytes through a parser into the bridge; returns the replies' (code, text).
fn send(bridge: &mut Bridge<Recorder>, bytes: &[u8]) -> Vec<(u16, String)> {
    let mut parser: Parser<2048> = Parser::new(1024);
    let mut replies = vec![];
    let mut rest = bytes;
    while !rest.is_empty() {
        let (taken, event) = parser.feed(rest);
        rest = &rest[taken..];
        if let Some(event) = event {
            replies.extend(bridge.handle(&event));
        }
    }
    replies
        .into_iter()
        .map(|r| match r {
            Reply::Status { code, text, .. } => (code, text),
            Reply::Transform { .. } => (0, "pose".into()),
            Reply::Position { position, .. } => (0, format!("{:?}", position.quaternion)),
        })
        .collect()
}

fn bytes(message: &Message<'_>) -> Vec<u8> {
    let mut out = vec![0u8; 512];
    let n = encode(&mut out, &Envelope::v1("Target").unwrap(), message).unwrap();
    out.truncate(n);
    out
}

fn target(image_mm: [f32; 3]) -> Vec<u8> {
    bytes(&Message::Transform(Transform::translation(image_mm)))
}

fn command(text: &str) -> Vec<u8> {
    bytes(&Message::String(Text {
        encoding: 3,
        bytes: text.as_bytes(),
    }))
}

#[test]
fn the_registration_maps_targets_and_the_pose_back() {
    // Stage x is image -y, offset 100 mm: image y = 40 mm is stage 60 mm.
    let mut b =
        bridge("registration = [[0, -1, 0, 100], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]");
    let replies = send(&mut b, &target([3.0, 40.0, 9.0]));
    assert_eq!(replies[0].0, status_code::OK, "{replies:?}");
    assert_eq!(b.stage().calls, ["move 0.0600"]);
    assert_eq!(b.state(), StageState::Moving);
    // The pose of the stage at 10 mm is image y = 90 mm.
    let Some(Reply::Transform { transform, .. }) = b.pose() else {
        panic!()
    };
    let t = transform.translation_mm();
    assert!((t[1] - 90.0).abs() < 1e-4 && t[0].abs() < 1e-4, "{t:?}");
}

#[test]
fn refused_and_malformed_messages_never_touch_the_stage() {
    let mut b = bridge("");
    let mut corrupt = target([50.0, 0.0, 0.0]);
    corrupt[60] ^= 0x10;
    let mut wrong_version = target([50.0, 0.0, 0.0]);
    wrong_version[1] = 9;
    let cases: Vec<(Vec<u8>, u16)> = vec![
        (target([150.0, 0.0, 0.0]), status_code::OVERFLOW),
        (target([1.0, 0.0, 0.0]), status_code::OVERFLOW),
        (target([f32::INFINITY, 0.0, 0.0]), status_code::OVERFLOW),
        (corrupt, status_code::CHECKSUM_ERROR),
        (wrong_version, status_code::UNKNOWN_VERSION),
        (command("launch"), status_code::ILLEGAL_INSTRUCTION),
        (
            bytes(&Message::Other {
                type_name: pneubench_igtl::Name::new("IMGMETA", "").unwrap(),
                content: b"x",
            }),
            status_code::ILLEGAL_INSTRUCTION,
        ),
    ];
    for (message, code) in cases {
        let replies = send(&mut b, &message);
        assert_eq!(replies.len(), 1);
        assert_eq!(replies[0].0, code, "{:?}", replies[0].1);
    }
    assert!(b.stage().calls.is_empty(), "{:?}", b.stage().calls);
    assert_eq!(b.state(), StageState::Idle);
}

#[test]
fn commands_and_the_states_they_lead_to() {
    let mut b = bridge("home_mm = [30]");
    assert_eq!(send(&mut b, &command(" LOCK\n"))[0].0, status_code::OK);
    assert_eq!(b.state(), StageState::Locked);
    // Locked: a target is refused until released.
    assert_eq!(
        send(&mut b, &target([50.0, 0.0, 0.0]))[0].0,
        status_code::NOT_READY
    );
    send(&mut b, &command("release"));
    send(&mut b, &command("home"));
    assert_eq!(b.stage().calls, ["lock true", "lock false", "move 0.0300"]);
    assert_eq!(b.state(), StageState::Moving);
    // A stage whose law no longer runs mid-move has been stopped (by its supervisor or a host).
    b.poll().unwrap();
    assert_eq!(b.state(), StageState::Stopped);
    let mut stage_sample = b.stage().sample();
    stage_sample.position_m = 0.03 + 5e-5;
    stage_sample.move_time_s = 10.0;
    stage_sample.running = true;
    // A stage in the band after the move's duration: reached, and a state STATUS goes out.
    let (config, _) = BridgeConfig::from_toml_str("[igtl]\nhome_mm = [30]", "t").unwrap();
    let mut b = Bridge::new(
        Recorder {
            calls: vec![],
            sample: Some(stage_sample),
        },
        config,
    );
    send(&mut b, &command("home"));
    let changed = b.poll().unwrap();
    assert_eq!(b.state(), StageState::Reached);
    assert!(matches!(
        changed,
        Some(Reply::Status {
            name: "reached",
            ..
        })
    ));
    assert_eq!(b.poll().unwrap(), None, "no STATUS without a change");
}

#[test]
fn a_latched_fault_refuses_moves_until_cleared() {
    let (config, _) = BridgeConfig::from_toml_str("", "t").unwrap();
    let mut sample = Recorder::default().sample();
    sample.fault = FaultCode::StrokeLimit;
    let mut b = Bridge::new(
        Recorder {
            calls: vec![],
            sample: Some(sample),
        },
        config,
    );
    let changed = b.poll().unwrap();
    assert_eq!(b.state(), StageState::Fault(FaultCode::StrokeLimit));
    let Some(Reply::Status {
        code,
        subcode,
        text,
        ..
    }) = changed
    else {
        panic!()
    };
    assert_eq!(
        (code, subcode),
        (status_code::PANIC, FaultCode::StrokeLimit as i64)
    );
    assert!(text.contains("stroke_limit"), "{text}");
    let replies = send(&mut b, &target([50.0, 0.0, 0.0]));
    assert_eq!(replies[0].0, status_code::NOT_READY, "{replies:?}");
    assert!(b.stage().calls.is_empty());
    send(&mut b, &command("clear"));
    assert_eq!(b.stage().calls, ["clear"]);
}

#[test]
fn pose_and_state_queries() {
    let mut b = bridge("");
    b.poll().unwrap();
    let get = |name: &str| {
        let mut out = vec![0u8; 128];
        let message = Message::decode(&pneubench_igtl::Name::new(name, "").unwrap(), &[]).unwrap();
        let n = encode(&mut out, &Envelope::v1("Q").unwrap(), &message).unwrap();
        out.truncate(n);
        out
    };
    assert_eq!(send(&mut b, &get("GET_TRANS")), [(0, "pose".to_string())]);
    assert_eq!(
        send(&mut b, &get("GET_POSITION")),
        [(0, "[0.0, 0.0, 0.0, 1.0]".to_string())]
    );
    // Stage x along image y: the pose is a quarter turn about z.
    let mut turned =
        bridge("registration = [[0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]");
    turned.poll().unwrap();
    let [(_, q)] = &send(&mut turned, &get("GET_POSITION"))[..] else {
        panic!()
    };
    assert_eq!(q, "[0.0, 0.0, 0.70710677, 0.70710677]");
    assert_eq!(send(&mut b, &get("GET_STATUS"))[0].0, status_code::OK);
    send(&mut b, &get("STP_TRANS"));
    assert!(!b.streaming);
    send(&mut b, &get("STT_TRANS"));
    assert!(b.streaming);
    // Replies encode and decode (version 2 when the peer speaks it).
    let reply = b.state_status().encode(2, Default::default());
    let (packet, _) = Packet::decode(&reply).unwrap();
    assert_eq!(packet.header.version, 2);
    assert!(
        matches!(packet.message().unwrap(), Message::Status(s) if s.error_name.as_str() == Some("idle"))
    );
}
