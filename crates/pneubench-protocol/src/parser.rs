//! A byte-stream parser of Bowler frames on a fixed buffer of one frame (267 bytes), no heap.
//!
//! It hunts for 0x03, checks the header once 11 bytes are in and on a bad revision, checksum
//! or length (L < 4) drops one byte and rescans what it holds; a frame with a bad data checksum
//! is dropped whole, as the reference C stack does. Every rejection is counted.

use crate::frame::{Frame, Framing, HEADER_LEN, MAX_FRAME_LEN, REVISION, check_header};

/// Counts of what the parser rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ParserStats {
    /// Frames delivered.
    pub frames: u64,
    /// Bytes skipped while hunting for a frame start.
    pub skipped_bytes: u64,
    /// Candidate headers rejected (bad checksum, revision or length).
    pub bad_headers: u64,
    /// Whole frames dropped for a bad data checksum.
    pub bad_data_checksums: u64,
}

/// A byte-stream parser on a fixed buffer of one frame.
#[derive(Clone)]
pub struct Parser {
    framing: Framing,
    buffer: [u8; MAX_FRAME_LEN],
    len: usize,
    stats: ParserStats,
}

impl core::fmt::Debug for Parser {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Parser")
            .field("framing", &self.framing)
            .field("buffered", &self.len)
            .field("stats", &self.stats)
            .finish()
    }
}

impl Parser {
    /// An empty parser for a link's framing.
    pub fn new(framing: Framing) -> Self {
        Self {
            framing,
            buffer: [0; MAX_FRAME_LEN],
            len: 0,
            stats: ParserStats::default(),
        }
    }

    /// The link's framing.
    pub fn framing(&self) -> Framing {
        self.framing
    }

    /// Bytes held (never more than one frame).
    pub fn buffered(&self) -> usize {
        self.len
    }

    /// What was delivered and rejected so far.
    pub fn stats(&self) -> ParserStats {
        self.stats
    }

    /// Drops the first held byte, then everything before the next 0x03.
    fn shift(&mut self) {
        let mut start = 1;
        while start < self.len && self.buffer[start] != REVISION {
            start += 1;
        }
        self.stats.skipped_bytes += (start - 1) as u64;
        self.buffer.copy_within(start..self.len, 0);
        self.len -= start;
    }

    /// Feeds one byte; returns a frame when one is complete and valid.
    pub fn push(&mut self, byte: u8) -> Option<Frame> {
        if self.len == 0 && byte != REVISION {
            self.stats.skipped_bytes += 1;
            return None;
        }
        self.buffer[self.len] = byte;
        self.len += 1;
        loop {
            if self.len < HEADER_LEN {
                return None;
            }
            let total = match check_header(&self.buffer[..HEADER_LEN], self.framing) {
                Ok(total) => total,
                Err(_) => {
                    self.stats.bad_headers += 1;
                    self.shift();
                    continue;
                }
            };
            if self.len < total {
                return None;
            }
            let result = Frame::decode(&self.buffer[..total], self.framing);
            // `total` is at most MAX_FRAME_LEN, so nothing is held beyond this frame.
            self.len = 0;
            return match result {
                Ok(frame) => {
                    self.stats.frames += 1;
                    Some(frame)
                }
                Err(_) => {
                    self.stats.bad_data_checksums += 1;
                    None
                }
            };
        }
    }
}
