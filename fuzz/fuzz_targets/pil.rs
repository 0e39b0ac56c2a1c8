//! Any bytes into the processor-in-the-loop frame parser (the link to the firmware in QEMU):
//! never a panic, and every frame delivered re-encodes to one the parser delivers again.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pneubench_pil::{MAX_PAYLOAD, Parser, encode};

fuzz_target!(|data: &[u8]| {
    let mut parser = Parser::new();
    for &byte in data {
        if let Some((kind, payload)) = parser.push(byte) {
            assert!(payload.len() <= MAX_PAYLOAD);
            let payload = payload.to_vec();
            let mut out = vec![0u8; MAX_PAYLOAD + 16];
            let n = encode(kind, &payload, &mut out).expect("a parsed frame encodes");
            let mut again = Parser::new();
            let mut delivered = None;
            for &b in &out[..n] {
                if let Some((k, p)) = again.push(b) {
                    delivered = Some((k, p.to_vec()));
                }
            }
            assert_eq!(delivered, Some((kind, payload)));
        }
    }
});
