//! What can go wrong reading or writing OpenIGTLink.

use core::fmt;

/// A message that could not be decoded or encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// Fewer bytes than a fixed-size part needs.
    Truncated {
        /// What was being read ("header", "extended header", ...).
        part: &'static str,
        /// Bytes it needs.
        needed: usize,
        /// Bytes there were.
        available: usize,
    },
    /// A header version other than 1 or 2.
    UnsupportedVersion {
        /// The version field.
        version: u16,
    },
    /// The body size exceeds what this receiver accepts.
    BodyTooLarge {
        /// The header's body size, bytes.
        body_size: u64,
        /// The limit, bytes.
        limit: usize,
    },
    /// The body's CRC-64 differs from the header's.
    BadCrc {
        /// CRC in the header.
        expected: u64,
        /// CRC of the body received.
        computed: u64,
    },
    /// A version 2 extended header that does not fit the body.
    BadExtendedHeader {
        /// What is wrong.
        why: &'static str,
    },
    /// Metadata that does not fit its declared sizes.
    BadMetadata {
        /// What is wrong.
        why: &'static str,
    },
    /// A content whose length is not one the message type allows.
    BadContentLength {
        /// The message type.
        message_type: &'static str,
        /// The content length, bytes.
        length: usize,
        /// The lengths accepted.
        accepted: &'static str,
    },
    /// A text field longer than its slot (type name 12, device name 20, error name 20 bytes).
    NameTooLong {
        /// The field.
        field: &'static str,
        /// Its length, bytes.
        length: usize,
        /// Its slot, bytes.
        max: usize,
    },
    /// The output buffer is too small for the message.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
        /// Bytes available.
        available: usize,
    },
    /// A value that does not fit its wire field (a STRING over 65535 bytes, ...).
    ValueTooLarge {
        /// The field.
        field: &'static str,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::Truncated {
                part,
                needed,
                available,
            } => write!(f, "truncated {part}: {available} bytes of {needed}"),
            Error::UnsupportedVersion { version } => {
                write!(f, "header version {version} is not supported (1 and 2 are)")
            }
            Error::BodyTooLarge { body_size, limit } => write!(
                f,
                "body of {body_size} bytes exceeds the limit of {limit} bytes"
            ),
            Error::BadCrc { expected, computed } => write!(
                f,
                "body CRC-64 is {computed:#018x}, the header says {expected:#018x}"
            ),
            Error::BadExtendedHeader { why } => write!(f, "bad extended header: {why}"),
            Error::BadMetadata { why } => write!(f, "bad metadata: {why}"),
            Error::BadContentLength {
                message_type,
                length,
                accepted,
            } => write!(
                f,
                "{message_type} content of {length} bytes (accepted: {accepted})"
            ),
            Error::NameTooLong { field, length, max } => {
                write!(f, "{field} of {length} bytes is longer than {max}")
            }
            Error::BufferTooSmall { needed, available } => write!(
                f,
                "output buffer of {available} bytes is too small ({needed} needed)"
            ),
            Error::ValueTooLarge { field } => write!(f, "{field} does not fit its wire field"),
        }
    }
}

impl core::error::Error for Error {}
