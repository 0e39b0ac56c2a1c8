//! Round trips under proptest, and hostile bytes: never a panic, never a message that was not
//! sent whole.

use pneubench_igtl::crc::crc64;
use pneubench_igtl::{
    Envelope, Error, Message, MetadataEntry, Name, Packet, Parser, Position, Query, QueryKind,
    Status, Text, Timestamp, Transform, encode,
};
use proptest::prelude::*;

fn finite() -> impl Strategy<Value = f32> {
    -1e6f32..1e6f32
}

#[derive(Debug, Clone)]
enum Kind {
    Transform([[f32; 4]; 3]),
    Position([f32; 3], [f32; 4]),
    String(u16, Vec<u8>),
    Status(u16, i64, Vec<u8>, Vec<u8>),
    Query(QueryKind, Vec<u8>),
}

fn kind() -> impl Strategy<Value = Kind> {
    let ascii = |max| prop::collection::vec(0x20u8..0x7f, 0..max);
    prop_oneof![
        prop::array::uniform3(prop::array::uniform4(finite())).prop_map(Kind::Transform),
        (
            prop::array::uniform3(finite()),
            prop::array::uniform4(finite())
        )
            .prop_map(|(p, q)| Kind::Position(p, q)),
        (any::<u16>(), prop::collection::vec(any::<u8>(), 0..300))
            .prop_map(|(e, b)| Kind::String(e, b)),
        (0u16..20, any::<i64>(), ascii(20), ascii(200))
            .prop_map(|(c, s, n, m)| Kind::Status(c, s, n, m)),
        (
            prop_oneof![
                Just(QueryKind::Get),
                Just(QueryKind::Start),
                Just(QueryKind::Stop)
            ],
            prop_oneof![
                Just(b"TRANS".to_vec()),
                Just(b"POSITION".to_vec()),
                Just(b"STATUS".to_vec())
            ]
        )
            .prop_map(|(k, t)| Kind::Query(k, t)),
    ]
}

fn message(kind: &Kind) -> Message<'_> {
    match kind {
        Kind::Transform(matrix) => Message::Transform(Transform { matrix: *matrix }),
        Kind::Position(position_mm, quaternion) => Message::Position(Position {
            position_mm: *position_mm,
            quaternion: *quaternion,
        }),
        Kind::String(encoding, bytes) => Message::String(Text {
            encoding: *encoding,
            bytes,
        }),
        Kind::Status(code, subcode, name, text) => Message::Status(Status {
            code: *code,
            subcode: *subcode,
            error_name: Name::from_bytes(name, "error name").unwrap(),
            message: text,
        }),
        Kind::Query(kind, data_type) => Message::Query(Query {
            kind: *kind,
            data_type: Name::from_bytes(data_type, "data type").unwrap(),
            content: &[],
        }),
    }
}

type Meta = Vec<(Vec<u8>, u16, Vec<u8>)>;

fn metadata() -> impl Strategy<Value = Meta> {
    prop::collection::vec(
        (
            prop::collection::vec(any::<u8>(), 0..16),
            any::<u16>(),
            prop::collection::vec(any::<u8>(), 0..40),
        ),
        0..5,
    )
}

proptest! {
    #[test]
    fn messages_round_trip_in_both_versions(
        kind in kind(),
        version in 1u16..=2,
        device in prop::collection::vec(0x21u8..0x7f, 0..=20),
        seconds in any::<u32>(),
        fraction in any::<u32>(),
        message_id in any::<u32>(),
        meta in metadata(),
    ) {
        let entries: Vec<MetadataEntry<'_>> = if version == 2 {
            meta.iter().map(|(k, e, v)| MetadataEntry { key: k, encoding: *e, value: v }).collect()
        } else {
            vec![]
        };
        let envelope = Envelope {
            version,
            device_name: Name::from_bytes(&device, "device name").unwrap(),
            timestamp: Timestamp { seconds, fraction },
            message_id: if version == 2 { message_id } else { 0 },
            metadata: &entries,
        };
        let sent = message(&kind);
        let mut out = vec![0u8; 2048];
        let n = encode(&mut out, &envelope, &sent).unwrap();
        let (packet, used) = Packet::decode(&out[..n]).unwrap();
        prop_assert_eq!(used, n);
        prop_assert_eq!(packet.message().unwrap(), sent);
        prop_assert_eq!(packet.header.device_name, envelope.device_name);
        prop_assert_eq!(packet.header.timestamp, envelope.timestamp);
        prop_assert_eq!(packet.message_id(), envelope.message_id);
        prop_assert_eq!(packet.metadata.iter().collect::<Vec<_>>(), entries);

        // The same bytes through the streaming parser, in chunks of any size.
        let mut parser: Parser<4096> = Parser::new(4096);
        let mut delivered = 0;
        for chunk in out[..n].chunks(7) {
            let mut rest = chunk;
            while !rest.is_empty() {
                let (taken, event) = parser.feed(rest);
                rest = &rest[taken..];
                if let Some(event) = event {
                    prop_assert_eq!(event.unwrap().message().unwrap(), sent);
                    delivered += 1;
                }
            }
        }
        prop_assert_eq!(delivered, 1);
    }

    #[test]
    fn a_flipped_body_bit_is_a_crc_error(kind in kind(), bit in any::<prop::sample::Index>()) {
        let mut out = vec![0u8; 2048];
        let n = encode(&mut out, &Envelope::v1("x").unwrap(), &message(&kind)).unwrap();
        let body_bits = (n - 58) * 8;
        prop_assume!(body_bits > 0);
        let bit = bit.index(body_bits);
        out[58 + bit / 8] ^= 1 << (bit % 8);
        let is_crc = matches!(Packet::decode(&out[..n]), Err(Error::BadCrc { .. }));
        prop_assert!(is_crc);
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let _ = Packet::decode(&bytes);
        let mut parser: Parser<256> = Parser::new(200);
        let mut rest = &bytes[..];
        while !rest.is_empty() {
            let (taken, event) = parser.feed(rest);
            prop_assert!(taken > 0);
            rest = &rest[taken..];
            if let Some(Ok(packet)) = event {
                let _ = packet.message();
                let _ = packet.metadata.iter().count();
            }
            prop_assert!(parser.buffered() <= 256);
        }
    }

    #[test]
    fn valid_headers_with_random_bodies_never_panic(
        version in 0u16..4,
        type_name in prop_oneof![Just("TRANSFORM"), Just("POSITION"), Just("STRING"), Just("STATUS"), Just("GET_STATUS"), Just("IMAGE")],
        body in prop::collection::vec(any::<u8>(), 0..200),
    ) {
        // A correct CRC, so that the decoders behind it see the hostile content.
        let mut bytes = vec![0u8; 58];
        bytes[0..2].copy_from_slice(&version.to_be_bytes());
        bytes[2..2 + type_name.len()].copy_from_slice(type_name.as_bytes());
        bytes[42..50].copy_from_slice(&(body.len() as u64).to_be_bytes());
        bytes[50..58].copy_from_slice(&crc64(&body).to_be_bytes());
        bytes.extend_from_slice(&body);
        if let Ok((packet, _)) = Packet::decode(&bytes) {
            if let Ok(message) = packet.message() {
                let mut out = vec![0u8; 512];
                let envelope = Envelope::v1("x").unwrap();
                let n = encode(&mut out, &envelope, &message).unwrap();
                let (again, _) = Packet::decode(&out[..n]).unwrap();
                prop_assert_eq!(again.message().unwrap().type_name(), message.type_name());
            }
        }
    }
}

#[test]
fn hostile_headers_are_rejected_and_the_stream_stays_framed() {
    let mut out = vec![0u8; 256];
    let good = Message::String(Text {
        encoding: 3,
        bytes: b"stop",
    });
    let n = encode(&mut out, &Envelope::v1("Command").unwrap(), &good).unwrap();
    let good_bytes = out[..n].to_vec();

    // Version 3, with a 5-byte body: skipped, then the good message.
    let mut stream = good_bytes.clone();
    stream[0..2].copy_from_slice(&3u16.to_be_bytes());
    stream.truncate(58);
    stream[42..50].copy_from_slice(&5u64.to_be_bytes());
    stream.extend_from_slice(&[1, 2, 3, 4, 5]);
    // A bad CRC.
    let mut bad_crc = good_bytes.clone();
    bad_crc[50] ^= 0xff;
    stream.extend_from_slice(&bad_crc);
    stream.extend_from_slice(&good_bytes);
    // A huge body size.
    let mut huge = good_bytes.clone();
    huge[42..50].copy_from_slice(&(1u64 << 62).to_be_bytes());
    stream.extend_from_slice(&huge[..58]);

    let mut parser: Parser<1024> = Parser::new(512);
    let mut events = vec![];
    let mut rest = &stream[..];
    while !rest.is_empty() {
        let (taken, event) = parser.feed(rest);
        rest = &rest[taken..];
        if let Some(event) = event {
            events.push(
                event
                    .map(|p| p.message().unwrap() == good)
                    .map_err(|r| r.error),
            );
        }
    }
    assert!(matches!(
        events[0],
        Err(Error::UnsupportedVersion { version: 3 })
    ));
    assert!(matches!(events[1], Err(Error::BadCrc { .. })));
    assert_eq!(events[2], Ok(true));
    assert!(matches!(
        events[3],
        Err(Error::BodyTooLarge { body_size, limit: 512 }) if body_size == 1 << 62
    ));
    assert_eq!(events.len(), 4);
    assert_eq!(parser.skipping(), 1 << 62);
}

#[test]
fn position_forms_of_the_reference_library() {
    let floats = |v: &[f32]| v.iter().flat_map(|x| x.to_be_bytes()).collect::<Vec<u8>>();
    let name = Name::new("POSITION", "").unwrap();
    let only = floats(&[1.0, 2.0, 3.0]);
    let Message::Position(p) = Message::decode(&name, &only).unwrap() else {
        panic!()
    };
    assert_eq!(
        (p.position_mm, p.quaternion),
        ([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0])
    );
    let three = floats(&[1.0, 2.0, 3.0, 0.6, 0.0, 0.0]);
    let Message::Position(p) = Message::decode(&name, &three).unwrap() else {
        panic!()
    };
    assert!((p.quaternion[3] - 0.8).abs() < 1e-6);
    assert!(matches!(
        Message::decode(&name, &[0; 27]),
        Err(Error::BadContentLength { length: 27, .. })
    ));
}

#[test]
fn errors_say_what_was_wrong() {
    let text = Error::BodyTooLarge {
        body_size: 1 << 40,
        limit: 65536,
    }
    .to_string();
    assert_eq!(
        text,
        "body of 1099511627776 bytes exceeds the limit of 65536 bytes"
    );
    let text = Error::UnsupportedVersion { version: 3 }.to_string();
    assert!(text.contains("version 3"), "{text}");
    let _: &dyn core::error::Error = &Error::BadMetadata { why: "x" };
}
