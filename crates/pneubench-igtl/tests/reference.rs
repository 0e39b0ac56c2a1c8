//! Bytes made by pyigtl 0.3.4 (`fixtures/make_fixtures.py`) decode to the values the script
//! wrote, and the codec's own encoding of the same message is byte for byte pyigtl's.

use pneubench_igtl::metadata::ENCODING_US_ASCII;
use pneubench_igtl::{
    Envelope, Message, MetadataEntry, Name, Packet, Text, Timestamp, Transform, encode,
};

const MATRIX: [[f32; 4]; 3] = [
    [0.0, -1.0, 0.0, 12.5],
    [1.0, 0.0, 0.0, -3.25],
    [0.0, 0.0, 1.0, 40.0],
];
const TIMESTAMP: Timestamp = Timestamp {
    seconds: 1_700_000_000,
    fraction: 0x4000_0000,
};

fn fixture(name: &str) -> Vec<u8> {
    let path = format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("cannot read {path}: {e}"))
}

fn decode(bytes: &[u8]) -> Packet<'_> {
    let (packet, used) = Packet::decode(bytes).expect("pyigtl's bytes decode");
    assert_eq!(used, bytes.len());
    packet
}

fn reencode(packet: &Packet<'_>, metadata: &[MetadataEntry<'_>]) -> Vec<u8> {
    let envelope = Envelope {
        version: packet.header.version,
        device_name: packet.header.device_name,
        timestamp: packet.header.timestamp,
        message_id: packet.message_id(),
        metadata,
    };
    let mut out = vec![0u8; 1024];
    let n = encode(&mut out, &envelope, &packet.message().unwrap()).unwrap();
    out.truncate(n);
    out
}

#[test]
fn transform_version_1() {
    let bytes = fixture("transform_v1.bin");
    let packet = decode(&bytes);
    assert_eq!(packet.header.version, 1);
    assert_eq!(packet.header.device_name.as_str(), Some("Target"));
    assert_eq!(packet.header.timestamp, TIMESTAMP);
    assert_eq!(
        packet.message().unwrap(),
        Message::Transform(Transform { matrix: MATRIX })
    );
    assert_eq!(reencode(&packet, &[]), bytes);
}

#[test]
fn transform_version_2_with_metadata() {
    let bytes = fixture("transform_v2_metadata.bin");
    let packet = decode(&bytes);
    assert_eq!(packet.header.version, 2);
    assert_eq!(packet.message_id(), 7);
    assert_eq!(
        packet.message().unwrap(),
        Message::Transform(Transform { matrix: MATRIX })
    );
    let entries: Vec<_> = packet.metadata.iter().collect();
    let ascii = |key: &'static [u8], value: &'static [u8]| MetadataEntry {
        key,
        encoding: ENCODING_US_ASCII,
        value,
    };
    assert_eq!(entries, [ascii(b"Units", b"mm"), ascii(b"Frame", b"RAS")]);
    assert_eq!(reencode(&packet, &entries), bytes);
}

#[test]
fn transform_version_2_without_metadata_entries() {
    let bytes = fixture("transform_v2_empty_metadata.bin");
    let packet = decode(&bytes);
    assert_eq!(packet.content.len(), 48);
    assert!(packet.metadata.is_empty());
    assert_eq!(reencode(&packet, &[]), bytes);
}

#[test]
fn strings() {
    let bytes = fixture("string_v1.bin");
    let packet = decode(&bytes);
    assert_eq!(
        packet.message().unwrap(),
        Message::String(Text {
            encoding: ENCODING_US_ASCII,
            bytes: b"home"
        })
    );
    assert_eq!(reencode(&packet, &[]), bytes);
    let bytes = fixture("string_v2.bin");
    let packet = decode(&bytes);
    assert_eq!(packet.header.device_name, Name::new("Command", "").unwrap());
    let Message::String(text) = packet.message().unwrap() else {
        panic!("not a STRING")
    };
    assert_eq!(text.bytes, b"release");
    let origin = packet.metadata.get(b"Origin").unwrap();
    assert_eq!(origin.value, b"pyigtl");
    assert_eq!(reencode(&packet, &[origin]), bytes);
}

#[test]
fn pyigtl_position_is_read_from_its_first_item() {
    let bytes = fixture("position_pyigtl.bin");
    let packet = decode(&bytes);
    assert_eq!(packet.content.len(), 152, "pyigtl's POSITION item");
    let Message::Position(position) = packet.message().unwrap() else {
        panic!("not a POSITION")
    };
    assert_eq!(position.position_mm, [10.0, 20.0, 30.0]);
    assert_eq!(position.quaternion, [0.0, 0.0, 0.70710677, 0.70710677]);
}
