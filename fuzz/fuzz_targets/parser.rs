//! Any bytes into the Bowler parser, both framings: never a panic, never more than one frame
//! held, and every frame delivered decodes to itself.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pneubench_protocol::{Frame, Framing, MAX_FRAME_LEN, Parser};

fuzz_target!(|data: &[u8]| {
    for framing in [Framing::Legacy, Framing::WithDataChecksum] {
        let mut parser = Parser::new(framing);
        for &byte in data {
            if let Some(frame) = parser.push(byte) {
                let mut out = [0u8; MAX_FRAME_LEN];
                let n = frame.encode(framing, &mut out).expect("a parsed frame encodes");
                assert_eq!(Frame::decode(&out[..n], framing), Ok(frame));
            }
            assert!(parser.buffered() < MAX_FRAME_LEN);
        }
        let _ = Frame::decode(data, framing);
    }
});
