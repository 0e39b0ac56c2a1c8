//! Framing of the PIL link: sync byte, kind, length, payload, checksum.

/// The first byte of every frame.
pub const SYNC: u8 = 0xA5;
/// The longest payload.
pub const MAX_PAYLOAD: usize = 512;
/// Bytes around the payload: sync, kind, two of length, checksum.
pub const OVERHEAD: usize = 5;

/// What a frame carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Plant to firmware: the board's settings ([`crate::BoardConfig`]).
    Config,
    /// Firmware to plant: the settings are in force (empty payload).
    ConfigAck,
    /// Plant to firmware: this tick's readings ([`crate::SensorFrame`]).
    Sensors,
    /// Firmware to plant: this tick's outputs ([`crate::ActuatorFrame`]).
    Actuators,
    /// Plant to firmware: send the [`crate::Report`] (empty payload).
    Query,
    /// Firmware to plant: the figures measured so far ([`crate::Report`]).
    Report,
    /// Plant to firmware: time a computation ([`crate::BenchRequest`]).
    Bench,
    /// Firmware to plant: its cost ([`crate::BenchResult`]).
    BenchResult,
}

impl Kind {
    /// The byte on the wire.
    pub fn to_byte(self) -> u8 {
        match self {
            Kind::Config => b'C',
            Kind::ConfigAck => b'c',
            Kind::Sensors => b'S',
            Kind::Actuators => b'A',
            Kind::Query => b'Q',
            Kind::Report => b'R',
            Kind::Bench => b'B',
            Kind::BenchResult => b'b',
        }
    }

    /// The kind of a byte.
    pub fn from_byte(byte: u8) -> Option<Self> {
        Some(match byte {
            b'C' => Kind::Config,
            b'c' => Kind::ConfigAck,
            b'S' => Kind::Sensors,
            b'A' => Kind::Actuators,
            b'Q' => Kind::Query,
            b'R' => Kind::Report,
            b'B' => Kind::Bench,
            b'b' => Kind::BenchResult,
            _ => return None,
        })
    }
}

/// Encodes a frame into `out`; returns its length, or `None` if the payload is too long or
/// `out` too short.
pub fn encode(kind: Kind, payload: &[u8], out: &mut [u8]) -> Option<usize> {
    let n = payload.len();
    if n > MAX_PAYLOAD || out.len() < n + OVERHEAD {
        return None;
    }
    let length = (n as u16).to_le_bytes();
    out[0] = SYNC;
    out[1] = kind.to_byte();
    out[2..4].copy_from_slice(&length);
    out[4..4 + n].copy_from_slice(payload);
    let sum = checksum(kind.to_byte(), length, payload);
    out[4 + n] = sum;
    Some(n + OVERHEAD)
}

fn checksum(kind: u8, length: [u8; 2], payload: &[u8]) -> u8 {
    payload.iter().fold(
        kind.wrapping_add(length[0]).wrapping_add(length[1]),
        |a, b| a.wrapping_add(*b),
    )
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Sync,
    Kind,
    Length0,
    Length1,
    Payload,
    Checksum,
}

/// A byte-at-a-time frame parser. Bytes before a sync byte, unknown kinds, lengths over
/// [`MAX_PAYLOAD`] and bad checksums are dropped and counted in [`Parser::errors`].
#[derive(Debug, Clone)]
pub struct Parser {
    state: State,
    kind: u8,
    length: [u8; 2],
    expected: usize,
    filled: usize,
    buf: [u8; MAX_PAYLOAD],
    errors: u32,
}

impl Default for Parser {
    fn default() -> Self {
        Self::new()
    }
}

impl Parser {
    /// A parser waiting for a sync byte.
    pub const fn new() -> Self {
        Self {
            state: State::Sync,
            kind: 0,
            length: [0; 2],
            expected: 0,
            filled: 0,
            buf: [0; MAX_PAYLOAD],
            errors: 0,
        }
    }

    /// Frames dropped so far (garbage, bad length or checksum).
    pub fn errors(&self) -> u32 {
        self.errors
    }

    /// Takes one byte; returns a complete frame's kind and payload.
    pub fn push(&mut self, byte: u8) -> Option<(Kind, &[u8])> {
        match self.state {
            State::Sync => {
                if byte == SYNC {
                    self.state = State::Kind;
                } else {
                    self.errors = self.errors.saturating_add(1);
                }
            }
            State::Kind => {
                if Kind::from_byte(byte).is_some() {
                    self.kind = byte;
                    self.state = State::Length0;
                } else {
                    self.errors = self.errors.saturating_add(1);
                    self.state = if byte == SYNC {
                        State::Kind
                    } else {
                        State::Sync
                    };
                }
            }
            State::Length0 => {
                self.length[0] = byte;
                self.state = State::Length1;
            }
            State::Length1 => {
                self.length[1] = byte;
                self.expected = usize::from(u16::from_le_bytes(self.length));
                self.filled = 0;
                self.state = if self.expected > MAX_PAYLOAD {
                    self.errors = self.errors.saturating_add(1);
                    State::Sync
                } else if self.expected == 0 {
                    State::Checksum
                } else {
                    State::Payload
                };
            }
            State::Payload => {
                self.buf[self.filled] = byte;
                self.filled += 1;
                if self.filled == self.expected {
                    self.state = State::Checksum;
                }
            }
            State::Checksum => {
                self.state = State::Sync;
                let payload = &self.buf[..self.expected];
                if checksum(self.kind, self.length, payload) == byte {
                    return Kind::from_byte(self.kind).map(|k| (k, payload));
                }
                self.errors = self.errors.saturating_add(1);
            }
        }
        None
    }
}

/// Writes little-endian values into a buffer; writes past its end are dropped and make
/// [`Writer::finish`] return `None`.
#[derive(Debug)]
pub struct Writer<'a> {
    buf: &'a mut [u8],
    at: usize,
    overflow: bool,
}

impl<'a> Writer<'a> {
    /// A writer at the start of `buf`.
    pub fn new(buf: &'a mut [u8]) -> Self {
        Self {
            buf,
            at: 0,
            overflow: false,
        }
    }

    /// Appends bytes.
    pub fn bytes(&mut self, bytes: &[u8]) -> &mut Self {
        match self.buf.get_mut(self.at..self.at + bytes.len()) {
            Some(slot) => {
                slot.copy_from_slice(bytes);
                self.at += bytes.len();
            }
            None => self.overflow = true,
        }
        self
    }

    /// Appends a byte.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.bytes(&[v])
    }

    /// Appends a u16.
    pub fn u16(&mut self, v: u16) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }

    /// Appends a u32.
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }

    /// Appends an i32.
    pub fn i32(&mut self, v: i32) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }

    /// Appends a u64.
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }

    /// Appends an i64.
    pub fn i64(&mut self, v: i64) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }

    /// Appends an f64 as its bits.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.u64(v.to_bits())
    }

    /// Appends a bool as 0 or 1.
    pub fn bool(&mut self, v: bool) -> &mut Self {
        self.u8(u8::from(v))
    }

    /// The length written, or `None` if something did not fit.
    pub fn finish(&self) -> Option<usize> {
        (!self.overflow).then_some(self.at)
    }
}

/// Reads little-endian values; `None` past the end.
#[derive(Debug, Clone)]
pub struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, at: 0 }
    }

    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let bytes = self.buf.get(self.at..self.at + N)?;
        self.at += N;
        bytes.try_into().ok()
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.at
    }

    /// A byte.
    pub fn u8(&mut self) -> Option<u8> {
        self.take::<1>().map(|b| b[0])
    }

    /// A u16.
    pub fn u16(&mut self) -> Option<u16> {
        self.take().map(u16::from_le_bytes)
    }

    /// A u32.
    pub fn u32(&mut self) -> Option<u32> {
        self.take().map(u32::from_le_bytes)
    }

    /// An i32.
    pub fn i32(&mut self) -> Option<i32> {
        self.take().map(i32::from_le_bytes)
    }

    /// A u64.
    pub fn u64(&mut self) -> Option<u64> {
        self.take().map(u64::from_le_bytes)
    }

    /// An i64.
    pub fn i64(&mut self) -> Option<i64> {
        self.take().map(i64::from_le_bytes)
    }

    /// An f64 from its bits.
    pub fn f64(&mut self) -> Option<f64> {
        self.u64().map(f64::from_bits)
    }

    /// A bool: 0 false, 1 true, anything else `None`.
    pub fn bool(&mut self) -> Option<bool> {
        match self.u8()? {
            0 => Some(false),
            1 => Some(true),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_round_trips_after_garbage_and_a_corrupted_frame() {
        let mut out = [0u8; 64];
        let n = encode(Kind::Sensors, &[1, 2, 3], &mut out).unwrap();
        let mut bad = out;
        bad[5] ^= 0x40;
        let mut parser = Parser::new();
        let mut frames = 0;
        for &b in [0x00, 0xA5, 0x99].iter().chain(&bad[..n]).chain(&out[..n]) {
            if let Some((kind, payload)) = parser.push(b) {
                assert_eq!(kind, Kind::Sensors);
                assert_eq!(payload, &[1, 2, 3]);
                frames += 1;
            }
        }
        assert_eq!(frames, 1);
        assert_eq!(
            parser.errors(),
            3,
            "garbage byte, unknown kind, bad checksum"
        );
    }

    #[test]
    fn oversized_payloads_are_refused_both_ways() {
        let mut out = [0u8; MAX_PAYLOAD + 16];
        assert!(encode(Kind::Config, &[0; MAX_PAYLOAD + 1], &mut out).is_none());
        let mut parser = Parser::new();
        for b in [SYNC, b'C', 0xff, 0xff] {
            assert!(parser.push(b).is_none());
        }
        assert_eq!(parser.errors(), 1);
    }

    #[test]
    fn reader_stops_at_the_end_and_rejects_bad_bools() {
        let mut buf = [0u8; 16];
        let mut w = Writer::new(&mut buf);
        w.u32(7).bool(true).u8(2);
        assert_eq!(w.finish(), Some(6));
        let mut r = Reader::new(&buf[..6]);
        assert_eq!(r.u32(), Some(7));
        assert_eq!(r.bool(), Some(true));
        assert_eq!(r.bool(), None);
        assert_eq!(r.u8(), None);
        let mut small = [0u8; 2];
        assert_eq!(Writer::new(&mut small).u32(1).finish(), None);
    }
}
