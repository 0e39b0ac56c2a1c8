//! Version 2 metadata: after the content, a metadata header (u16 index count, then per entry
//! u16 key size, u16 value encoding as an IANA MIBenum, u32 value size), then the keys and
//! values back to back (key 0, value 0, key 1, ...). US-ASCII is MIBenum 3, UTF-8 106.

use crate::error::Error;

/// IANA MIBenum of US-ASCII.
pub const ENCODING_US_ASCII: u16 = 3;
/// IANA MIBenum of UTF-8.
pub const ENCODING_UTF8: u16 = 106;

/// One key and value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MetadataEntry<'a> {
    /// Key bytes (ASCII by the specification).
    pub key: &'a [u8],
    /// Value encoding, IANA MIBenum.
    pub encoding: u16,
    /// Value bytes.
    pub value: &'a [u8],
}

/// The metadata of a received message, checked against its declared sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Metadata<'a> {
    header: &'a [u8],
    data: &'a [u8],
}

impl<'a> Metadata<'a> {
    /// Checks the metadata header and the data it describes.
    pub fn decode(header: &'a [u8], data: &'a [u8]) -> Result<Self, Error> {
        if header.is_empty() {
            return if data.is_empty() {
                Ok(Self::default())
            } else {
                Err(Error::BadMetadata {
                    why: "metadata bytes without a metadata header",
                })
            };
        }
        if header.len() < 2 {
            return Err(Error::BadMetadata {
                why: "metadata header shorter than its index count",
            });
        }
        let count = usize::from(u16::from_be_bytes([header[0], header[1]]));
        if 2 + 8 * count > header.len() {
            return Err(Error::BadMetadata {
                why: "more entries than the metadata header holds",
            });
        }
        let mut total = 0usize;
        for i in 0..count {
            let e = &header[2 + 8 * i..10 + 8 * i];
            let key = usize::from(u16::from_be_bytes([e[0], e[1]]));
            let value = u32::from_be_bytes([e[4], e[5], e[6], e[7]]) as usize;
            total = total.saturating_add(key).saturating_add(value);
        }
        if total > data.len() {
            return Err(Error::BadMetadata {
                why: "keys and values longer than the metadata size",
            });
        }
        Ok(Self { header, data })
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        match self.header {
            [a, b, ..] => usize::from(u16::from_be_bytes([*a, *b])),
            _ => 0,
        }
    }

    /// Whether there are no entries.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The entries in order.
    pub fn iter(&self) -> impl Iterator<Item = MetadataEntry<'a>> + 'a {
        let (header, data) = (self.header, self.data);
        let mut offset = 0usize;
        (0..self.len()).map(move |i| {
            let e = &header[2 + 8 * i..10 + 8 * i];
            let key_size = usize::from(u16::from_be_bytes([e[0], e[1]]));
            let encoding = u16::from_be_bytes([e[2], e[3]]);
            let value_size = u32::from_be_bytes([e[4], e[5], e[6], e[7]]) as usize;
            // decode() checked that the sizes fit the data.
            let key = &data[offset..offset + key_size];
            let value = &data[offset + key_size..offset + key_size + value_size];
            offset += key_size + value_size;
            MetadataEntry {
                key,
                encoding,
                value,
            }
        })
    }

    /// The first value of `key`.
    pub fn get(&self, key: &[u8]) -> Option<MetadataEntry<'a>> {
        self.iter().find(|e| e.key == key)
    }
}

/// Sizes of the metadata header and data that `entries` encode to.
pub fn encoded_sizes(entries: &[MetadataEntry<'_>]) -> Result<(u16, u32), Error> {
    let header = u16::try_from(2 + 8 * entries.len()).map_err(|_| Error::ValueTooLarge {
        field: "metadata index count",
    })?;
    let mut data = 0u32;
    for e in entries {
        if u16::try_from(e.key.len()).is_err() {
            return Err(Error::ValueTooLarge {
                field: "metadata key",
            });
        }
        let value = u32::try_from(e.value.len()).map_err(|_| Error::ValueTooLarge {
            field: "metadata value",
        })?;
        data = data
            .checked_add(e.key.len() as u32)
            .and_then(|d| d.checked_add(value))
            .ok_or(Error::ValueTooLarge {
                field: "metadata size",
            })?;
    }
    Ok((header, data))
}

/// Writes the metadata header and data of `entries` into `out` (sized by [`encoded_sizes`]).
pub(crate) fn encode(entries: &[MetadataEntry<'_>], out: &mut [u8]) {
    out[0..2].copy_from_slice(&(entries.len() as u16).to_be_bytes());
    let mut data = 2 + 8 * entries.len();
    for (i, e) in entries.iter().enumerate() {
        let h = &mut out[2 + 8 * i..10 + 8 * i];
        h[0..2].copy_from_slice(&(e.key.len() as u16).to_be_bytes());
        h[2..4].copy_from_slice(&e.encoding.to_be_bytes());
        h[4..8].copy_from_slice(&(e.value.len() as u32).to_be_bytes());
        out[data..data + e.key.len()].copy_from_slice(e.key);
        data += e.key.len();
        out[data..data + e.value.len()].copy_from_slice(e.value);
        data += e.value.len();
    }
}
