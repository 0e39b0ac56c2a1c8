//! # pneubench-igtl
//!
//! The OpenIGTLink half of pneubench's protocol layer (the Bowler half serves the servo board):
//! the codec a robot needs to be driven from 3D Slicer or any OpenIGTLink peer. `no_std`, no
//! allocation, no `unsafe`; every decoder borrows from the caller's bytes and every encoder
//! writes into the caller's buffer.
//!
//! - [`header`]: the 58-byte header (versions 1 and 2) and version 2's extended header;
//! - [`crc`]: CRC-64 ECMA-182 of the body;
//! - [`metadata`]: version 2 metadata;
//! - [`message`]: TRANSFORM, POSITION, STRING, STATUS and the GET_/STT_/STP_/RTS_ queries;
//! - [`packet`]: whole messages checked (version, size, CRC, extended header), and encoding;
//! - [`parser`]: a streaming parser over a fixed buffer with a body-size limit.
//!
//! Sources: the openigtlink/OpenIGTLink repository (`Documents/Protocol/*.md`,
//! `Source/igtlutil/igtl_{header,transform,position,status,string}.h`,
//! `Source/igtlMessageBase.cxx` for the extended header and metadata), checked against pyigtl
//! 0.3.4 (fixtures in `tests/fixtures`, made by `tests/fixtures/make_fixtures.py`).
//!
//! ```
//! use pneubench_igtl::{Envelope, Message, Packet, Transform, encode};
//! let mut out = [0u8; 128];
//! let target = Message::Transform(Transform::translation([12.5, 0.0, 0.0]));
//! let n = encode(&mut out, &Envelope::v1("Target").unwrap(), &target).unwrap();
//! let (packet, used) = Packet::decode(&out[..n]).unwrap();
//! assert_eq!(used, n);
//! assert_eq!(packet.message().unwrap(), target);
//! ```
#![no_std]

pub mod crc;
pub mod error;
pub mod header;
pub mod message;
pub mod metadata;
pub mod packet;
pub mod parser;

pub use error::Error;
pub use header::{DeviceName, ExtendedHeader, HEADER_SIZE, Header, Name, Timestamp, TypeName};
pub use message::{Message, Position, Query, QueryKind, Status, Text, Transform, status_code};
pub use metadata::{Metadata, MetadataEntry};
pub use packet::{Envelope, Packet, encode, encoded_size};
pub use parser::{Event, Parser, ParserStats, Rejected};
