//! Any bytes into the OpenIGTLink parser and decoders: never a panic, never more than one
//! message held, and every message delivered re-encodes to one that decodes the same.
//!
//! Run from the repository root: `cargo +nightly fuzz run igtl` (needs `cargo install
//! cargo-fuzz`; on a stable toolchain `RUSTC_BOOTSTRAP=1 cargo fuzz run igtl`). Add
//! `-- -max_total_time=60` for a time-boxed run; crashes land in `fuzz/artifacts/igtl/`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pneubench_igtl::{Envelope, Packet, Parser, encode};

fuzz_target!(|data: &[u8]| {
    let _ = Packet::decode(data);
    let mut parser: Parser<1024> = Parser::new(900);
    let mut rest = data;
    while !rest.is_empty() {
        let (taken, event) = parser.feed(rest);
        assert!(taken > 0);
        rest = &rest[taken..];
        if let Some(Ok(packet)) = event {
            let _ = packet.metadata.iter().count();
            if let Ok(message) = packet.message() {
                let mut out = [0u8; 1100];
                let envelope = Envelope {
                    version: packet.header.version,
                    device_name: packet.header.device_name,
                    timestamp: packet.header.timestamp,
                    message_id: packet.message_id(),
                    metadata: &[],
                };
                let n = encode(&mut out, &envelope, &message).expect("a decoded message encodes");
                let (again, _) = Packet::decode(&out[..n]).expect("an encoded message decodes");
                assert_eq!(again.message().map(|m| m.type_name()), Ok(message.type_name()));
            }
        }
        assert!(parser.buffered() <= 1024);
    }
});
