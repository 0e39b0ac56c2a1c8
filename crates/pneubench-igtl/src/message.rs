//! The message contents a robot needs, as `Documents/Protocol/*.md` and `Source/igtlutil`
//! define them (all big-endian):
//!
//! - TRANSFORM (48 bytes): the upper 3x4 of a homogeneous transform as 12 float32, column by
//!   column: R11 R21 R31 R12 R22 R32 R13 R23 R33 TX TY TZ (translation in mm).
//! - POSITION (28 bytes): X Y Z (mm) then the quaternion OX OY OZ W. `igtl_position.h` also
//!   allows 12 bytes (position only: identity orientation) and 24 (OX OY OZ: W recovered as
//!   `sqrt(1 - |v|^2)`). pyigtl 0.3.4 sends none of these: its POSITION is a POINT-like record
//!   of 152 bytes per item (name 64, group 32, RGBA 4, XYZ 12, quaternion 16, diameter 4, owner
//!   20), which no OpenIGTLink document describes. It is accepted when the content is a
//!   whole number of such items (never a size the documented forms use), reading the first
//!   item's XYZ and quaternion; it is never written (POSITION encodes as the 28 bytes).
//! - STRING: u16 encoding (IANA MIBenum, 3 = US-ASCII), u16 length, the bytes.
//! - STATUS: u16 code, i64 sub-code, `char[20]` error name, then a message to the end of the
//!   content (the reference library sends it NUL terminated; a trailing NUL is dropped on
//!   decoding and added on encoding).
//! - GET_x, STT_x, STP_x, RTS_x: queries about data type `x` (`GET_TRANS`, `STT_TDATA`, ...);
//!   GET_, STT_ and STP_ of TRANSFORM, POSITION and STATUS have an empty body, RTS_ one status
//!   byte. The content is kept as received for types whose queries carry more.

use crate::error::Error;
use crate::header::{Name, TypeName};

/// Status codes of STATUS (`igtl_status.h`).
pub mod status_code {
    /// Invalid packet (0 is not used).
    pub const INVALID: u16 = 0;
    /// OK.
    pub const OK: u16 = 1;
    /// Unknown error.
    pub const UNKNOWN_ERROR: u16 = 2;
    /// Panic mode (emergency).
    pub const PANIC: u16 = 3;
    /// Not found (file, configuration, device).
    pub const NOT_FOUND: u16 = 4;
    /// Access denied.
    pub const ACCESS_DENIED: u16 = 5;
    /// Busy.
    pub const BUSY: u16 = 6;
    /// Time out / connection lost.
    pub const TIME_OUT: u16 = 7;
    /// Overflow / can't be reached.
    pub const OVERFLOW: u16 = 8;
    /// Checksum error.
    pub const CHECKSUM_ERROR: u16 = 9;
    /// Configuration error.
    pub const CONFIG_ERROR: u16 = 10;
    /// Not enough resource (memory, storage).
    pub const RESOURCE_ERROR: u16 = 11;
    /// Illegal or unknown instruction.
    pub const ILLEGAL_INSTRUCTION: u16 = 12;
    /// Device not ready (starting up).
    pub const NOT_READY: u16 = 13;
    /// Manual mode (device does not accept commands).
    pub const MANUAL_MODE: u16 = 14;
    /// Device disabled.
    pub const DISABLED: u16 = 15;
    /// Device not present.
    pub const NOT_PRESENT: u16 = 16;
    /// Device version not known.
    pub const UNKNOWN_VERSION: u16 = 17;
    /// Hardware failure.
    pub const HARDWARE_FAILURE: u16 = 18;
    /// Exiting / shut down in progress.
    pub const SHUT_DOWN: u16 = 19;
}

/// Content size of TRANSFORM, bytes.
pub const TRANSFORM_SIZE: usize = 48;
/// Content size of the documented POSITION, bytes.
pub const POSITION_SIZE: usize = 28;
/// Size of one item of pyigtl's POSITION, bytes.
pub const PYIGTL_POSITION_ITEM_SIZE: usize = 152;
/// Fixed part of STATUS before its message, bytes.
pub const STATUS_HEADER_SIZE: usize = 30;
/// Slot of STATUS's error name, bytes.
pub const ERROR_NAME_SIZE: usize = 20;

/// A TRANSFORM: the upper three rows of a 4x4 homogeneous transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Rows 1 to 3 of the matrix, `matrix[row][column]`; column 4 is the translation, mm.
    pub matrix: [[f32; 4]; 3],
}

impl Transform {
    /// The identity with translation `translation_mm`.
    pub fn translation(translation_mm: [f32; 3]) -> Self {
        let [x, y, z] = translation_mm;
        Self {
            matrix: [[1.0, 0.0, 0.0, x], [0.0, 1.0, 0.0, y], [0.0, 0.0, 1.0, z]],
        }
    }

    /// The translation (column 4), mm.
    pub fn translation_mm(&self) -> [f32; 3] {
        [self.matrix[0][3], self.matrix[1][3], self.matrix[2][3]]
    }

    fn decode(content: &[u8]) -> Result<Self, Error> {
        if content.len() != TRANSFORM_SIZE {
            return Err(Error::BadContentLength {
                message_type: "TRANSFORM",
                length: content.len(),
                accepted: "48",
            });
        }
        let mut matrix = [[0.0; 4]; 3];
        for (i, value) in floats(content).enumerate() {
            matrix[i % 3][i / 3] = value;
        }
        Ok(Self { matrix })
    }

    fn encode(&self, out: &mut [u8]) {
        for i in 0..12 {
            put_f32(out, 4 * i, self.matrix[i % 3][i / 3]);
        }
    }
}

/// A POSITION: a point and an orientation quaternion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Position {
    /// X, Y, Z, mm.
    pub position_mm: [f32; 3],
    /// OX, OY, OZ, W.
    pub quaternion: [f32; 4],
}

impl Position {
    fn decode(content: &[u8]) -> Result<Self, Error> {
        let mut values = [0.0f32; 7];
        let item = PYIGTL_POSITION_ITEM_SIZE;
        let fields = match content.len() {
            12 | 24 | 28 => content,
            n if n >= item && n % item == 0 => &content[100..128],
            n => {
                return Err(Error::BadContentLength {
                    message_type: "POSITION",
                    length: n,
                    accepted: "28 (position and quaternion), 24 (three-element quaternion), 12 (position only), or pyigtl's 152 per item",
                });
            }
        };
        for (slot, value) in values.iter_mut().zip(floats(fields)) {
            *slot = value;
        }
        let quaternion = match fields.len() {
            12 => [0.0, 0.0, 0.0, 1.0],
            24 => {
                let [x, y, z] = [values[3], values[4], values[5]];
                let w2 = 1.0 - (x * x + y * y + z * z);
                [x, y, z, if w2 > 0.0 { sqrt_f32(w2) } else { 0.0 }]
            }
            _ => [values[3], values[4], values[5], values[6]],
        };
        Ok(Self {
            position_mm: [values[0], values[1], values[2]],
            quaternion,
        })
    }

    fn encode(&self, out: &mut [u8]) {
        let [x, y, z] = self.position_mm;
        let [ox, oy, oz, w] = self.quaternion;
        for (i, v) in [x, y, z, ox, oy, oz, w].into_iter().enumerate() {
            put_f32(out, 4 * i, v);
        }
    }
}

/// A STRING.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Text<'a> {
    /// Encoding, IANA MIBenum (3: US-ASCII).
    pub encoding: u16,
    /// The bytes.
    pub bytes: &'a [u8],
}

/// A STATUS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Status<'a> {
    /// Code ([`status_code`]).
    pub code: u16,
    /// Device-specific sub-code.
    pub subcode: i64,
    /// Error name ("OK", "Error", ...; nothing to rely on, says the specification).
    pub error_name: Name<ERROR_NAME_SIZE>,
    /// Description, without the trailing NUL.
    pub message: &'a [u8],
}

/// Which query a `GET_`, `STT_`, `STP_` or `RTS_` message is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum QueryKind {
    /// `GET_`: send one message of the type.
    Get,
    /// `STT_`: start streaming the type.
    Start,
    /// `STP_`: stop streaming it.
    Stop,
    /// `RTS_`: a reply to one of those.
    Reply,
}

impl QueryKind {
    /// The type-name prefix.
    pub fn prefix(self) -> &'static str {
        match self {
            QueryKind::Get => "GET_",
            QueryKind::Start => "STT_",
            QueryKind::Stop => "STP_",
            QueryKind::Reply => "RTS_",
        }
    }
}

/// A query about a data type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Query<'a> {
    /// Which query.
    pub kind: QueryKind,
    /// The data type after the prefix, as in the type name (`TRANS`, `POSITION`, `STATUS`).
    pub data_type: Name<8>,
    /// The content (empty for TRANSFORM, POSITION and STATUS queries).
    pub content: &'a [u8],
}

/// A message content, borrowed from the buffer it was read from.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Message<'a> {
    /// TRANSFORM.
    Transform(Transform),
    /// POSITION.
    Position(Position),
    /// STRING.
    String(Text<'a>),
    /// STATUS.
    Status(Status<'a>),
    /// GET_, STT_, STP_ or RTS_ of a data type.
    Query(Query<'a>),
    /// A type this codec does not decode: its name and content as received.
    Other {
        /// Type name.
        type_name: TypeName,
        /// Content.
        content: &'a [u8],
    },
}

impl<'a> Message<'a> {
    /// Decodes the content of a message of `type_name`.
    pub fn decode(type_name: &TypeName, content: &'a [u8]) -> Result<Self, Error> {
        let name = type_name.as_bytes();
        Ok(match name {
            b"TRANSFORM" => Message::Transform(Transform::decode(content)?),
            b"POSITION" => Message::Position(Position::decode(content)?),
            b"STRING" => {
                let bad = |length| Error::BadContentLength {
                    message_type: "STRING",
                    length,
                    accepted: "4 + the LENGTH field",
                };
                let [e0, e1, l0, l1, rest @ ..] = content else {
                    return Err(bad(content.len()));
                };
                let length = usize::from(u16::from_be_bytes([*l0, *l1]));
                let bytes = rest.get(..length).ok_or(bad(content.len()))?;
                Message::String(Text {
                    encoding: u16::from_be_bytes([*e0, *e1]),
                    bytes,
                })
            }
            b"STATUS" => {
                if content.len() < STATUS_HEADER_SIZE {
                    return Err(Error::BadContentLength {
                        message_type: "STATUS",
                        length: content.len(),
                        accepted: "30 or more",
                    });
                }
                let mut subcode = [0; 8];
                subcode.copy_from_slice(&content[2..10]);
                let message = &content[STATUS_HEADER_SIZE..];
                let message = message.strip_suffix(&[0]).unwrap_or(message);
                Message::Status(Status {
                    code: u16::from_be_bytes([content[0], content[1]]),
                    subcode: i64::from_be_bytes(subcode),
                    error_name: Name::from_bytes(&content[10..30], "error name")?,
                    message,
                })
            }
            _ => {
                let kind = match name.get(..4) {
                    Some(b"GET_") => Some(QueryKind::Get),
                    Some(b"STT_") => Some(QueryKind::Start),
                    Some(b"STP_") => Some(QueryKind::Stop),
                    Some(b"RTS_") => Some(QueryKind::Reply),
                    _ => None,
                };
                match kind {
                    Some(kind) => Message::Query(Query {
                        kind,
                        data_type: Name::from_bytes(&name[4..], "query data type")?,
                        content,
                    }),
                    None => Message::Other {
                        type_name: *type_name,
                        content,
                    },
                }
            }
        })
    }

    /// The type name this message is sent under.
    pub fn type_name(&self) -> Result<TypeName, Error> {
        match self {
            Message::Transform(_) => Name::new("TRANSFORM", "type name"),
            Message::Position(_) => Name::new("POSITION", "type name"),
            Message::String(_) => Name::new("STRING", "type name"),
            Message::Status(_) => Name::new("STATUS", "type name"),
            Message::Query(q) => {
                let mut name = [0u8; 12];
                name[..4].copy_from_slice(q.kind.prefix().as_bytes());
                let data = q.data_type.as_bytes();
                name[4..4 + data.len()].copy_from_slice(data);
                Name::from_bytes(&name[..4 + data.len()], "type name")
            }
            Message::Other { type_name, .. } => Ok(*type_name),
        }
    }

    /// Size of the encoded content, bytes.
    pub fn content_size(&self) -> usize {
        match self {
            Message::Transform(_) => TRANSFORM_SIZE,
            Message::Position(_) => POSITION_SIZE,
            Message::String(t) => 4 + t.bytes.len(),
            Message::Status(s) => STATUS_HEADER_SIZE + s.message.len() + 1,
            Message::Query(q) => q.content.len(),
            Message::Other { content, .. } => content.len(),
        }
    }

    /// Writes the content into `out`, which is exactly [`Message::content_size`] long.
    pub fn encode_content(&self, out: &mut [u8]) -> Result<(), Error> {
        match self {
            Message::Transform(t) => t.encode(out),
            Message::Position(p) => p.encode(out),
            Message::String(t) => {
                let length = u16::try_from(t.bytes.len()).map_err(|_| Error::ValueTooLarge {
                    field: "STRING length",
                })?;
                out[0..2].copy_from_slice(&t.encoding.to_be_bytes());
                out[2..4].copy_from_slice(&length.to_be_bytes());
                out[4..].copy_from_slice(t.bytes);
            }
            Message::Status(s) => {
                out[0..2].copy_from_slice(&s.code.to_be_bytes());
                out[2..10].copy_from_slice(&s.subcode.to_be_bytes());
                out[10..30].copy_from_slice(s.error_name.raw());
                let end = out.len() - 1;
                out[30..end].copy_from_slice(s.message);
                out[end] = 0;
            }
            Message::Query(q) => out.copy_from_slice(q.content),
            Message::Other { content, .. } => out.copy_from_slice(content),
        }
        Ok(())
    }
}

fn floats(bytes: &[u8]) -> impl Iterator<Item = f32> + '_ {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_be_bytes([c[0], c[1], c[2], c[3]]))
}

fn put_f32(out: &mut [u8], at: usize, value: f32) {
    out[at..at + 4].copy_from_slice(&value.to_be_bytes());
}

/// Square root by Newton's method (no libm in this crate); `x` > 0.
fn sqrt_f32(x: f32) -> f32 {
    let mut r = if x > 1.0 { x } else { 1.0 };
    for _ in 0..30 {
        r = 0.5 * (r + x / r);
    }
    r
}
