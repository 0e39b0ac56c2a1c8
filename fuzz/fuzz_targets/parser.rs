//! Any bytes into the Bowler parser, both framings: never a panic, never more than one frame
//! held, every frame delivered decodes to itself, and its request decoding (the board's
//! first step) never panics and re-encodes to the same arguments.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pneubench_protocol::{Frame, Framing, MAX_FRAME_LEN, Parser, Request};

fuzz_target!(|data: &[u8]| {
    for framing in [Framing::Legacy, Framing::WithDataChecksum] {
        let mut parser = Parser::new(framing);
        for &byte in data {
            if let Some(frame) = parser.push(byte) {
                let mut out = [0u8; MAX_FRAME_LEN];
                let n = frame.encode(framing, &mut out).expect("a parsed frame encodes");
                assert_eq!(Frame::decode(&out[..n], framing), Ok(frame));
                if let Ok(request) = Request::decode(&frame) {
                    let again = request.encode(frame.mac).expect("a decoded request encodes");
                    assert_eq!(again.args(), frame.args());
                }
            }
            assert!(parser.buffered() < MAX_FRAME_LEN);
        }
        let _ = Frame::decode(data, framing);
    }
});
