//! A streaming parser over a fixed buffer of `N` bytes. OpenIGTLink has no start marker, so
//! the stream stays framed only by the headers' body sizes:
//!
//! - a header whose version is not 1 or 2, or whose body size exceeds the limit, is reported
//!   at once ([`Rejected`]) and its body is skipped without being stored (a peer that sends a
//!   body of 2^63 bytes keeps the parser skipping: a server should close such a link);
//! - a complete body with a bad CRC or a bad extended header is reported and dropped; the next
//!   message is read normally.
//!
//! The buffer holds one message; its body limit is `min(max_body, N - 58)`.

use crate::error::Error;
use crate::header::{HEADER_SIZE, Header};
use crate::packet::Packet;

/// A message the parser could not take, with the header it came under.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rejected {
    /// The header read.
    pub header: Header,
    /// Why.
    pub error: Error,
}

/// What one call of [`Parser::feed`] found.
pub type Event<'a> = Result<Packet<'a>, Rejected>;

/// Counts of what went past.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ParserStats {
    /// Messages delivered.
    pub messages: u64,
    /// Messages rejected.
    pub rejected: u64,
    /// Body bytes skipped unread.
    pub skipped_bytes: u64,
}

/// The streaming parser.
#[derive(Debug, Clone)]
pub struct Parser<const N: usize> {
    buf: [u8; N],
    filled: usize,
    header: Option<Header>,
    skip: u64,
    limit: usize,
    stats: ParserStats,
}

impl<const N: usize> Parser<N> {
    /// A parser that accepts bodies up to `max_body` bytes (and the buffer's room).
    pub fn new(max_body: usize) -> Self {
        Self {
            buf: [0; N],
            filled: 0,
            header: None,
            skip: 0,
            limit: max_body.min(N.saturating_sub(HEADER_SIZE)),
            stats: ParserStats::default(),
        }
    }

    /// The body limit in force, bytes.
    pub fn body_limit(&self) -> usize {
        self.limit
    }

    /// Counts so far.
    pub fn stats(&self) -> ParserStats {
        self.stats
    }

    /// Bytes of the current message held.
    pub fn buffered(&self) -> usize {
        self.filled
    }

    /// Body bytes still to skip from a rejected header.
    pub fn skipping(&self) -> u64 {
        self.skip
    }

    /// Takes bytes from `input` up to the end of the next message or rejection; returns how
    /// many it took and what it found. Call again with the rest of `input`.
    pub fn feed(&mut self, input: &[u8]) -> (usize, Option<Event<'_>>) {
        if self.skip > 0 {
            let n = usize::try_from(self.skip)
                .unwrap_or(usize::MAX)
                .min(input.len());
            self.skip -= n as u64;
            self.stats.skipped_bytes += n as u64;
            return (n, None);
        }
        let Some(header) = self.header else {
            let n = (HEADER_SIZE - self.filled).min(input.len());
            self.buf[self.filled..self.filled + n].copy_from_slice(&input[..n]);
            self.filled += n;
            if self.filled < HEADER_SIZE {
                return (n, None);
            }
            self.filled = 0;
            let header = match Header::decode(&self.buf[..HEADER_SIZE]) {
                Ok(header) => header,
                Err(_) => return (n, None), // 58 bytes always decode
            };
            let error = if !matches!(header.version, 1 | 2) {
                Some(Error::UnsupportedVersion {
                    version: header.version,
                })
            } else if header.body_size > self.limit as u64 {
                Some(Error::BodyTooLarge {
                    body_size: header.body_size,
                    limit: self.limit,
                })
            } else {
                None
            };
            if let Some(error) = error {
                self.skip = header.body_size;
                self.stats.rejected += 1;
                return (n, Some(Err(Rejected { header, error })));
            }
            if header.body_size == 0 {
                return (n, Some(self.finish(header, 0)));
            }
            self.header = Some(header);
            return (n, None);
        };
        let body = header.body_size as usize;
        let n = (body - self.filled).min(input.len());
        self.buf[HEADER_SIZE + self.filled..HEADER_SIZE + self.filled + n]
            .copy_from_slice(&input[..n]);
        self.filled += n;
        if self.filled < body {
            return (n, None);
        }
        self.filled = 0;
        self.header = None;
        (n, Some(self.finish(header, body)))
    }

    fn finish(&mut self, header: Header, body: usize) -> Event<'_> {
        match Packet::from_body(header, &self.buf[HEADER_SIZE..HEADER_SIZE + body]) {
            Ok(packet) => {
                self.stats.messages += 1;
                Ok(packet)
            }
            Err(error) => {
                self.stats.rejected += 1;
                Err(Rejected { header, error })
            }
        }
    }
}
