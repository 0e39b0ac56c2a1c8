//! One control step of each scheme, through the signal chain, and one request through the
//! firmware's dispatcher, with no std and no heap.
#![no_std]

use pneubench_core::{
    GainPreset, LawModel, MeasuredState, RigParameters, Scheme, SignalChain, SlidingModeLaw,
    Trajectory, VelocityEstimator,
};

/// Returns the chamber-1 valve voltage for one tick of `scheme_number` (1 to 3).
pub fn pneubench_tick(scheme_number: u8, t_s: f64, position_m: f64) -> f64 {
    let scheme = match scheme_number {
        1 => Scheme::Smc1,
        2 => Scheme::Smc2,
        _ => Scheme::Smc3,
    };
    let law = SlidingModeLaw::new(scheme, GainPreset::Table4_1.gains(scheme), LawModel::THESIS);
    let mut estimator = VelocityEstimator::difference(0.001);
    let velocity_mps = estimator.update(position_m);
    let reference = Trajectory::Sine {
        amplitude_m: 0.0254,
        frequency_hz: 0.05,
        offset_m: 0.02921,
    }
    .sample(t_s);
    let out = law.update(&reference, &MeasuredState { position_m, velocity_mps });
    let chain = SignalChain::new(&RigParameters::THESIS);
    chain.pressure_to_voltage_v(chain.force_to_pressures(out.force_n).chamber1_pa)
}

/// Answers one `_png` request frame through the firmware's dispatcher and the protocol's
/// codec; returns the reply's encoded length (0 if none).
pub fn pneubench_ping(out: &mut [u8; pneubench_protocol::MAX_FRAME_LEN]) -> usize {
    use pneubench_protocol::{BROADCAST, Framing, Parser, Request};
    let law = SlidingModeLaw::new(
        Scheme::Smc1,
        GainPreset::Table4_1.gains(Scheme::Smc1),
        LawModel::THESIS,
    );
    let chain = SignalChain::new(&RigParameters::THESIS);
    let board = pneubench_core::board::BoardLoop::new(
        law,
        VelocityEstimator::difference(0.001),
        chain,
        0.001,
        0.0,
    );
    let mut firmware = pneubench_firmware::Firmware::new([1; 6], board, 1_000_000);
    let Ok(request) = Request::Ping.encode(BROADCAST) else {
        return 0;
    };
    let mut bytes = [0u8; pneubench_protocol::MAX_FRAME_LEN];
    let Ok(n) = request.encode(Framing::WithDataChecksum, &mut bytes) else {
        return 0;
    };
    let mut parser = Parser::new(Framing::WithDataChecksum);
    let frame = bytes[..n].iter().filter_map(|&b| parser.push(b)).last();
    frame
        .and_then(|f| firmware.handle(&f))
        .and_then(|reply| reply.encode(Framing::WithDataChecksum, out).ok())
        .unwrap_or(0)
}

/// Encodes a target TRANSFORM and reads it back through the OpenIGTLink parser, with no std
/// and no heap; returns its x translation, mm (NaN on failure).
pub fn pneubench_igtl_round_trip(x_mm: f32) -> f32 {
    use pneubench_igtl::{Envelope, Message, Parser, Transform, encode};
    let mut out = [0u8; 128];
    let message = Message::Transform(Transform::translation([x_mm, 0.0, 0.0]));
    let Ok(envelope) = Envelope::v1("Target") else { return f32::NAN };
    let Ok(n) = encode(&mut out, &envelope, &message) else { return f32::NAN };
    let mut parser: Parser<256> = Parser::new(128);
    let mut rest = &out[..n];
    while !rest.is_empty() {
        let (taken, event) = parser.feed(rest);
        rest = &rest[taken..];
        if let Some(Ok(packet)) = event {
            if let Ok(Message::Transform(t)) = packet.message() {
                return t.translation_mm()[0];
            }
        }
    }
    f32::NAN
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
