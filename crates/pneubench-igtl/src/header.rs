//! The 58-byte header and the 12-byte extended header of version 2 (`igtl_header.h`), all
//! big-endian:
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 2 | header version (1: protocol 1 and 2; 2: protocol 3, with extended header) |
//! | 2 | 12 | type name, ASCII, NUL padded |
//! | 14 | 20 | device name, ASCII, NUL padded |
//! | 34 | 8 | timestamp: u32 seconds since 1970, u32 fraction of a second (1/2^32 s) |
//! | 42 | 8 | body size, bytes |
//! | 50 | 8 | CRC-64 ECMA-182 of the body |
//!
//! Version 2's body starts with the extended header: u16 its own size (12), u16 metadata
//! header size, u32 metadata size, u32 message id; then the content, then the metadata header
//! and the metadata (see [`crate::metadata`]). The content size is the body size less those
//! three. This is what `igtlMessageBase.cxx` and pyigtl write and read (the v3 proposal document
//! draws it differently; the code is what peers run).

use crate::error::Error;

/// Size of the header, bytes.
pub const HEADER_SIZE: usize = 58;
/// Size of the version 2 extended header, bytes.
pub const EXTENDED_HEADER_SIZE: usize = 12;
/// Slot of the type name, bytes.
pub const TYPE_NAME_SIZE: usize = 12;
/// Slot of the device name, bytes.
pub const DEVICE_NAME_SIZE: usize = 20;

/// A fixed slot of ASCII text padded with NULs (type, device and error names).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Name<const N: usize> {
    bytes: [u8; N],
}

impl<const N: usize> Name<N> {
    /// The empty name.
    pub const EMPTY: Self = Self { bytes: [0; N] };

    /// A name from text of at most `N` bytes; `field` names it in the error.
    pub fn new(text: &str, field: &'static str) -> Result<Self, Error> {
        Self::from_bytes(text.as_bytes(), field)
    }

    /// A name from bytes of at most `N`.
    pub fn from_bytes(text: &[u8], field: &'static str) -> Result<Self, Error> {
        if text.len() > N {
            return Err(Error::NameTooLong {
                field,
                length: text.len(),
                max: N,
            });
        }
        let mut bytes = [0; N];
        bytes[..text.len()].copy_from_slice(text);
        Ok(Self { bytes })
    }

    /// The slot as received, padding included.
    pub fn raw(&self) -> &[u8; N] {
        &self.bytes
    }

    /// The name's bytes, up to the first NUL.
    pub fn as_bytes(&self) -> &[u8] {
        let end = self.bytes.iter().position(|b| *b == 0).unwrap_or(N);
        &self.bytes[..end]
    }

    /// The name as text, if it is UTF-8 (`None` for other bytes).
    pub fn as_str(&self) -> Option<&str> {
        core::str::from_utf8(self.as_bytes()).ok()
    }
}

impl<const N: usize> core::fmt::Debug for Name<N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "\"{}\"", self.as_bytes().escape_ascii())
    }
}

/// A type name (`TRANSFORM`, `GET_STATUS`, ...).
pub type TypeName = Name<TYPE_NAME_SIZE>;
/// A device name.
pub type DeviceName = Name<DEVICE_NAME_SIZE>;

/// The 64-bit timestamp: seconds since 1970 and a binary fraction of a second.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Timestamp {
    /// Whole seconds since 1970-01-01 UTC.
    pub seconds: u32,
    /// Fraction of a second, units of 2^-32 s.
    pub fraction: u32,
}

impl Timestamp {
    /// From seconds since 1970 (clamped to the u32 range; not finite gives 0).
    pub fn from_secs_f64(seconds: f64) -> Self {
        if !seconds.is_finite() || seconds <= 0.0 {
            return Self::default();
        }
        if seconds >= f64::from(u32::MAX) {
            return Self {
                seconds: u32::MAX,
                fraction: 0,
            };
        }
        let whole = seconds as u32;
        let fraction = ((seconds - f64::from(whole)) * 4_294_967_296.0) as u64;
        Self {
            seconds: whole,
            fraction: fraction.min(u64::from(u32::MAX)) as u32,
        }
    }

    /// Seconds since 1970.
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.seconds) + f64::from(self.fraction) / 4_294_967_296.0
    }
}

/// The message header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// Header version (1 or 2 are understood).
    pub version: u16,
    /// Type name.
    pub type_name: TypeName,
    /// Device name.
    pub device_name: DeviceName,
    /// When the data was made (zero: unused).
    pub timestamp: Timestamp,
    /// Body size, bytes (extended header, content and metadata in version 2).
    pub body_size: u64,
    /// CRC-64 of the body.
    pub crc: u64,
}

impl Header {
    /// Reads a header from the first 58 bytes; any version is read (checked by the parser).
    pub fn decode(bytes: &[u8]) -> Result<Self, Error> {
        let bytes: &[u8; HEADER_SIZE] = bytes
            .get(..HEADER_SIZE)
            .and_then(|b| b.try_into().ok())
            .ok_or(Error::Truncated {
                part: "header",
                needed: HEADER_SIZE,
                available: bytes.len(),
            })?;
        let u32_at =
            |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        let u64_at = |i: usize| (u64::from(u32_at(i)) << 32) | u64::from(u32_at(i + 4));
        let mut type_name = [0; TYPE_NAME_SIZE];
        type_name.copy_from_slice(&bytes[2..14]);
        let mut device_name = [0; DEVICE_NAME_SIZE];
        device_name.copy_from_slice(&bytes[14..34]);
        Ok(Self {
            version: u16::from_be_bytes([bytes[0], bytes[1]]),
            type_name: Name { bytes: type_name },
            device_name: Name { bytes: device_name },
            timestamp: Timestamp {
                seconds: u32_at(34),
                fraction: u32_at(38),
            },
            body_size: u64_at(42),
            crc: u64_at(50),
        })
    }

    /// Writes the header into the first 58 bytes of `out`.
    pub fn encode(&self, out: &mut [u8]) -> Result<(), Error> {
        let available = out.len();
        let out = out.get_mut(..HEADER_SIZE).ok_or(Error::BufferTooSmall {
            needed: HEADER_SIZE,
            available,
        })?;
        out[0..2].copy_from_slice(&self.version.to_be_bytes());
        out[2..14].copy_from_slice(self.type_name.raw());
        out[14..34].copy_from_slice(self.device_name.raw());
        out[34..38].copy_from_slice(&self.timestamp.seconds.to_be_bytes());
        out[38..42].copy_from_slice(&self.timestamp.fraction.to_be_bytes());
        out[42..50].copy_from_slice(&self.body_size.to_be_bytes());
        out[50..58].copy_from_slice(&self.crc.to_be_bytes());
        Ok(())
    }
}

/// The version 2 extended header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExtendedHeader {
    /// Its own size as sent, bytes (12; a larger value skips unknown fields, as the
    /// reference library does).
    pub size: u16,
    /// Size of the metadata header (index count and entries), bytes.
    pub metadata_header_size: u16,
    /// Size of the metadata keys and values, bytes.
    pub metadata_size: u32,
    /// Message id.
    pub message_id: u32,
}

impl ExtendedHeader {
    /// Reads it from the start of a body.
    pub fn decode(body: &[u8]) -> Result<Self, Error> {
        let b = body.get(..EXTENDED_HEADER_SIZE).ok_or(Error::Truncated {
            part: "extended header",
            needed: EXTENDED_HEADER_SIZE,
            available: body.len(),
        })?;
        Ok(Self {
            size: u16::from_be_bytes([b[0], b[1]]),
            metadata_header_size: u16::from_be_bytes([b[2], b[3]]),
            metadata_size: u32::from_be_bytes([b[4], b[5], b[6], b[7]]),
            message_id: u32::from_be_bytes([b[8], b[9], b[10], b[11]]),
        })
    }

    /// Writes it into the first 12 bytes of `out`.
    pub fn encode(&self, out: &mut [u8]) {
        out[0..2].copy_from_slice(&self.size.to_be_bytes());
        out[2..4].copy_from_slice(&self.metadata_header_size.to_be_bytes());
        out[4..8].copy_from_slice(&self.metadata_size.to_be_bytes());
        out[8..12].copy_from_slice(&self.message_id.to_be_bytes());
    }
}
