//! Whole messages: header, version 2 extended header, content and metadata, checked against
//! each other and the CRC; and their encoding.

use crate::crc::crc64;
use crate::error::Error;
use crate::header::{
    DeviceName, EXTENDED_HEADER_SIZE, ExtendedHeader, HEADER_SIZE, Header, Name, Timestamp,
};
use crate::message::Message;
use crate::metadata::{self, Metadata, MetadataEntry};

/// A received message: its header and its body split into parts, borrowed from the buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packet<'a> {
    /// The header.
    pub header: Header,
    /// The extended header (version 2 only).
    pub extended: Option<ExtendedHeader>,
    /// The content.
    pub content: &'a [u8],
    /// The metadata (empty in version 1).
    pub metadata: Metadata<'a>,
}

impl<'a> Packet<'a> {
    /// Checks a body against its header (version, size, CRC) and splits it.
    pub fn from_body(header: Header, body: &'a [u8]) -> Result<Self, Error> {
        if !matches!(header.version, 1 | 2) {
            return Err(Error::UnsupportedVersion {
                version: header.version,
            });
        }
        if header.body_size != body.len() as u64 {
            return Err(Error::Truncated {
                part: "body",
                needed: usize::try_from(header.body_size).unwrap_or(usize::MAX),
                available: body.len(),
            });
        }
        let computed = crc64(body);
        if computed != header.crc {
            return Err(Error::BadCrc {
                expected: header.crc,
                computed,
            });
        }
        if header.version == 1 {
            return Ok(Self {
                header,
                extended: None,
                content: body,
                metadata: Metadata::default(),
            });
        }
        let extended = ExtendedHeader::decode(body)?;
        let start = usize::from(extended.size);
        if start < EXTENDED_HEADER_SIZE {
            return Err(Error::BadExtendedHeader {
                why: "its size field is below 12",
            });
        }
        let meta_header = usize::from(extended.metadata_header_size);
        let meta = extended.metadata_size as usize;
        let end = body
            .len()
            .checked_sub(meta_header)
            .and_then(|e| e.checked_sub(meta))
            .filter(|end| *end >= start)
            .ok_or(Error::BadExtendedHeader {
                why: "extended header and metadata sizes exceed the body size",
            })?;
        let metadata = Metadata::decode(&body[end..end + meta_header], &body[end + meta_header..])?;
        Ok(Self {
            header,
            extended: Some(extended),
            content: &body[start..end],
            metadata,
        })
    }

    /// Decodes one whole message at the start of `bytes`; returns it and its length.
    pub fn decode(bytes: &'a [u8]) -> Result<(Self, usize), Error> {
        let header = Header::decode(bytes)?;
        let total = usize::try_from(header.body_size)
            .ok()
            .and_then(|b| b.checked_add(HEADER_SIZE))
            .ok_or(Error::BodyTooLarge {
                body_size: header.body_size,
                limit: usize::MAX - HEADER_SIZE,
            })?;
        let body = bytes.get(HEADER_SIZE..total).ok_or(Error::Truncated {
            part: "body",
            needed: total - HEADER_SIZE,
            available: bytes.len() - HEADER_SIZE,
        })?;
        Ok((Self::from_body(header, body)?, total))
    }

    /// The content decoded by the header's type name.
    pub fn message(&self) -> Result<Message<'a>, Error> {
        Message::decode(&self.header.type_name, self.content)
    }

    /// The message id (0 in version 1).
    pub fn message_id(&self) -> u32 {
        self.extended.map_or(0, |e| e.message_id)
    }
}

/// What goes around an outgoing message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Envelope<'a> {
    /// Header version, 1 or 2.
    pub version: u16,
    /// Device name.
    pub device_name: DeviceName,
    /// Timestamp.
    pub timestamp: Timestamp,
    /// Message id (version 2).
    pub message_id: u32,
    /// Metadata (version 2; must be empty in version 1).
    pub metadata: &'a [MetadataEntry<'a>],
}

impl<'a> Envelope<'a> {
    /// Version 1, no timestamp, for `device_name` (at most 20 bytes).
    pub fn v1(device_name: &str) -> Result<Self, Error> {
        Ok(Self {
            version: 1,
            device_name: Name::new(device_name, "device name")?,
            timestamp: Timestamp::default(),
            message_id: 0,
            metadata: &[],
        })
    }
}

/// Size of `message` encoded in `envelope`, bytes.
pub fn encoded_size(envelope: &Envelope<'_>, message: &Message<'_>) -> Result<usize, Error> {
    let (meta_header, meta) = metadata::encoded_sizes(envelope.metadata)?;
    Ok(HEADER_SIZE
        + message.content_size()
        + if envelope.version >= 2 {
            EXTENDED_HEADER_SIZE + usize::from(meta_header) + meta as usize
        } else {
            0
        })
}

/// Encodes `message` into `out`; returns the bytes written.
pub fn encode(
    out: &mut [u8],
    envelope: &Envelope<'_>,
    message: &Message<'_>,
) -> Result<usize, Error> {
    if !matches!(envelope.version, 1 | 2) {
        return Err(Error::UnsupportedVersion {
            version: envelope.version,
        });
    }
    if envelope.version == 1 && !envelope.metadata.is_empty() {
        return Err(Error::BadMetadata {
            why: "version 1 messages carry no metadata",
        });
    }
    let total = encoded_size(envelope, message)?;
    if out.len() < total {
        return Err(Error::BufferTooSmall {
            needed: total,
            available: out.len(),
        });
    }
    let body = &mut out[HEADER_SIZE..total];
    let content_size = message.content_size();
    if envelope.version == 2 {
        let (meta_header, meta) = metadata::encoded_sizes(envelope.metadata)?;
        ExtendedHeader {
            size: EXTENDED_HEADER_SIZE as u16,
            metadata_header_size: meta_header,
            metadata_size: meta,
            message_id: envelope.message_id,
        }
        .encode(body);
        let content_end = EXTENDED_HEADER_SIZE + content_size;
        message.encode_content(&mut body[EXTENDED_HEADER_SIZE..content_end])?;
        metadata::encode(envelope.metadata, &mut body[content_end..]);
    } else {
        message.encode_content(body)?;
    }
    let header = Header {
        version: envelope.version,
        type_name: message.type_name()?,
        device_name: envelope.device_name,
        timestamp: envelope.timestamp,
        body_size: (total - HEADER_SIZE) as u64,
        crc: crc64(body),
    };
    header.encode(out)?;
    Ok(total)
}
