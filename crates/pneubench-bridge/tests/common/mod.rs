//! What the stage tests share: a simulated stage from an example config, a message sent to
//! the bridge as bytes, and the distance from a straight line.

#![allow(dead_code)] // each test uses its own part

use pneubench_bridge::sim_stage::SIM_FRAMING;
use pneubench_bridge::{Bridge, BridgeConfig, HostStage, Reply, SimLink, SimStage};
use pneubench_host::Client;
use pneubench_igtl::{Envelope, Message, Parser, Transform, encode};
use std::path::Path;

/// `examples/NAME` with `extra` appended, as a bridge config.
pub fn example(name: &str, extra: &str) -> BridgeConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples")
        .join(name);
    let text = std::fs::read_to_string(path).unwrap() + extra;
    BridgeConfig::from_toml_str(&text, name).unwrap().0
}

/// The config's axes on simulated boards, each behind a host client, and the bridge.
pub fn stage(config: BridgeConfig) -> (SimStage, Bridge<HostStage<SimLink>>) {
    let experiments: Vec<_> = config.axes.iter().map(|a| &a.experiment).collect();
    let sim = SimStage::new(&experiments).unwrap();
    let axes = (0..config.axes.len())
        .map(|i| HostStage::connect(Client::new(sim.link(i), SIM_FRAMING)).unwrap())
        .collect();
    (sim, Bridge::with_axes(axes, config).unwrap())
}

/// `message` encoded, parsed back and handled by the bridge: its replies.
pub fn send(bridge: &mut Bridge<HostStage<SimLink>>, message: &Message<'_>) -> Vec<Reply> {
    let mut out = vec![0u8; 512];
    let n = encode(&mut out, &Envelope::v1("Target").unwrap(), message).unwrap();
    let mut parser: Parser<1024> = Parser::new(512);
    let mut rest = &out[..n];
    let mut replies = vec![];
    while !rest.is_empty() {
        let (taken, event) = parser.feed(rest);
        rest = &rest[taken..];
        if let Some(event) = event {
            replies.extend(bridge.handle(&event));
        }
    }
    replies
}

/// The first reply's STATUS code and text.
pub fn status(replies: &[Reply]) -> (u16, String) {
    match &replies[0] {
        Reply::Status { code, text, .. } => (*code, text.clone()),
        other => panic!("{other:?}"),
    }
}

/// A TRANSFORM to the point `p` (mm).
pub fn transform(p: [f64; 3]) -> Message<'static> {
    Message::Transform(Transform::translation(p.map(|v| v as f32)))
}

/// Distance of `p` from the line through `a` and `b`, in as many dimensions as they have.
pub fn off_line(p: &[f64], a: &[f64], b: &[f64]) -> f64 {
    let d: Vec<f64> = b.iter().zip(a).map(|(b, a)| b - a).collect();
    let r: Vec<f64> = p.iter().zip(a).map(|(p, a)| p - a).collect();
    let len2: f64 = d.iter().map(|v| v * v).sum();
    let along: f64 = r.iter().zip(&d).map(|(x, y)| x * y).sum::<f64>() / len2;
    r.iter()
        .zip(&d)
        .map(|(r, d)| (r - along * d).powi(2))
        .sum::<f64>()
        .sqrt()
}
