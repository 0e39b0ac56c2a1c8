//! The Bowler wire format (revision 3), encoding and a byte-stream parser, with no heap.
//!
//! Frame layout (see `protocol/BOWLER.md` of the project's shared notes):
//!
//! ```text
//! offset size field
//! 0      1    revision = 0x03
//! 1      6    MAC address (device address; 00:00:00:00:00:00 = broadcast)
//! 7      1    method: STATUS 0x00, GET 0x10, POST 0x20, CRITICAL 0x30, ASYNC 0x40
//! 8      1    bit 7: upstream (device to host); bits 0-6: transaction id / namespace index
//! 9      1    L = 4 RPC bytes + argument bytes, 4 <= L <= 255
//! 10     1    header checksum = sum(bytes 0..10) mod 256
//! 11     4    RPC name, ASCII
//! 15     L-4  arguments, big-endian, packed
//! 11+L   1    data checksum = sum(bytes 11..11+L) mod 256   (current framing only)
//! ```
//!
//! The revision byte does not say whether the data checksum is present, so the framing is a
//! setting of each link ([`Framing`]).
//!
//! The parser ([`crate::Parser`]) holds at most one frame (267 bytes) in a fixed buffer. It hunts for
//! 0x03, checks the header once 11 bytes are in and on a bad revision, checksum or length
//! (L < 4) drops one byte and rescans what it holds; a frame with a bad data checksum is
//! dropped whole, as the reference C stack does. Every rejection is counted.

/// The protocol revision byte.
pub const REVISION: u8 = 0x03;
/// Bytes before the RPC name.
pub const HEADER_LEN: usize = 11;
/// Most argument bytes in a frame (255 - 4).
pub const MAX_ARGS_LEN: usize = 251;
/// Longest frame (with the data checksum).
pub const MAX_FRAME_LEN: usize = HEADER_LEN + 255 + 1;
/// The broadcast (link-local) address.
pub const BROADCAST: [u8; 6] = [0; 6];

/// Whether frames carry the trailing data checksum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Framing {
    /// Revision 3 as before December 2014: no data checksum (most likely the thesis's board).
    Legacy,
    /// Current revision 3: one trailing data-checksum byte.
    WithDataChecksum,
}

impl Framing {
    /// Bytes after the payload (0 or 1).
    pub fn trailer_len(self) -> usize {
        match self {
            Framing::Legacy => 0,
            Framing::WithDataChecksum => 1,
        }
    }
}

/// The method byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// 0x00: high priority, changes nothing (also error replies).
    Status,
    /// 0x10: a query.
    Get,
    /// 0x20: changes state (also most replies).
    Post,
    /// 0x30: high priority, changes state.
    Critical,
    /// 0x40: sent by the device on its own.
    Async,
    /// Any other value (answered with `_err(0, 0x7f)`).
    Other(u8),
}

impl Method {
    /// The wire byte.
    pub fn to_byte(self) -> u8 {
        match self {
            Method::Status => 0x00,
            Method::Get => 0x10,
            Method::Post => 0x20,
            Method::Critical => 0x30,
            Method::Async => 0x40,
            Method::Other(b) => b,
        }
    }

    /// The method of a wire byte.
    pub fn from_byte(byte: u8) -> Self {
        match byte {
            0x00 => Method::Status,
            0x10 => Method::Get,
            0x20 => Method::Post,
            0x30 => Method::Critical,
            0x40 => Method::Async,
            other => Method::Other(other),
        }
    }
}

/// Why bytes are not a frame, or a frame cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// Fewer bytes than the header and length say.
    Truncated,
    /// More bytes than the header and length say.
    TrailingBytes,
    /// Byte 0 is not 0x03.
    Revision,
    /// The header checksum does not match.
    HeaderChecksum,
    /// The data checksum does not match.
    DataChecksum,
    /// L is below 4.
    Length,
    /// More than 251 argument bytes.
    ArgsTooLong,
    /// The output buffer is too small.
    BufferTooSmall,
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            FrameError::Truncated => "fewer bytes than the frame's header and length say",
            FrameError::TrailingBytes => "more bytes than the frame's header and length say",
            FrameError::Revision => "byte 0 is not the Bowler revision 0x03",
            FrameError::HeaderChecksum => "the header checksum (byte 10) does not match",
            FrameError::DataChecksum => "the data checksum does not match",
            FrameError::Length => "the data length (byte 9) is below 4",
            FrameError::ArgsTooLong => "more than 251 argument bytes",
            FrameError::BufferTooSmall => "the output buffer is too small for the frame",
        })
    }
}

impl core::error::Error for FrameError {}

/// One frame, held in place (no heap).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// Device address.
    pub mac: [u8; 6],
    /// Method.
    pub method: Method,
    /// Bit 7 of byte 8: device to host.
    pub upstream: bool,
    /// Bits 0-6 of byte 8: transaction id (legacy) or namespace index.
    pub id: u8,
    /// RPC name.
    pub rpc: [u8; 4],
    args: [u8; MAX_ARGS_LEN],
    args_len: u8,
}

impl core::fmt::Debug for Frame {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Frame")
            .field("mac", &self.mac)
            .field("method", &self.method)
            .field("upstream", &self.upstream)
            .field("id", &self.id)
            .field("rpc", &core::str::from_utf8(&self.rpc).unwrap_or("????"))
            .field("args", &self.args())
            .finish()
    }
}

fn sum(bytes: &[u8]) -> u8 {
    bytes.iter().fold(0u8, |acc, b| acc.wrapping_add(*b))
}

impl Frame {
    /// A frame with no arguments.
    pub fn new(mac: [u8; 6], method: Method, rpc: [u8; 4]) -> Self {
        Self {
            mac,
            method,
            upstream: false,
            id: 0,
            rpc,
            args: [0; MAX_ARGS_LEN],
            args_len: 0,
        }
    }

    /// The argument bytes.
    pub fn args(&self) -> &[u8] {
        &self.args[..usize::from(self.args_len)]
    }

    /// Replaces the arguments.
    pub fn set_args(&mut self, args: &[u8]) -> Result<(), FrameError> {
        if args.len() > MAX_ARGS_LEN {
            return Err(FrameError::ArgsTooLong);
        }
        self.args[..args.len()].copy_from_slice(args);
        self.args_len = args.len() as u8;
        Ok(())
    }

    /// An argument writer appending to the arguments.
    pub fn writer(&mut self) -> ArgWriter<'_> {
        ArgWriter { frame: self }
    }

    /// An argument reader over the arguments.
    pub fn reader(&self) -> ArgReader<'_> {
        ArgReader {
            bytes: self.args(),
            at: 0,
        }
    }

    /// Length of the encoded frame.
    pub fn encoded_len(&self, framing: Framing) -> usize {
        HEADER_LEN + 4 + usize::from(self.args_len) + framing.trailer_len()
    }

    /// Encodes into `out`; returns the number of bytes written.
    pub fn encode(&self, framing: Framing, out: &mut [u8]) -> Result<usize, FrameError> {
        let len = self.encoded_len(framing);
        if out.len() < len {
            return Err(FrameError::BufferTooSmall);
        }
        let data_len = 4 + usize::from(self.args_len);
        out[0] = REVISION;
        out[1..7].copy_from_slice(&self.mac);
        out[7] = self.method.to_byte();
        out[8] = (self.id & 0x7f) | if self.upstream { 0x80 } else { 0 };
        out[9] = data_len as u8;
        out[10] = sum(&out[..10]);
        out[11..15].copy_from_slice(&self.rpc);
        out[15..15 + usize::from(self.args_len)].copy_from_slice(self.args());
        if framing == Framing::WithDataChecksum {
            out[HEADER_LEN + data_len] = sum(&out[HEADER_LEN..HEADER_LEN + data_len]);
        }
        Ok(len)
    }

    /// Decodes exactly one frame from `bytes`.
    pub fn decode(bytes: &[u8], framing: Framing) -> Result<Self, FrameError> {
        let total = check_header(bytes, framing)?;
        match bytes.len() {
            n if n < total => return Err(FrameError::Truncated),
            n if n > total => return Err(FrameError::TrailingBytes),
            _ => {}
        }
        let data_len = usize::from(bytes[9]);
        if framing == Framing::WithDataChecksum
            && bytes[HEADER_LEN + data_len] != sum(&bytes[HEADER_LEN..HEADER_LEN + data_len])
        {
            return Err(FrameError::DataChecksum);
        }
        let mut frame = Frame::new(
            [bytes[1], bytes[2], bytes[3], bytes[4], bytes[5], bytes[6]],
            Method::from_byte(bytes[7]),
            [bytes[11], bytes[12], bytes[13], bytes[14]],
        );
        frame.upstream = bytes[8] & 0x80 != 0;
        frame.id = bytes[8] & 0x7f;
        frame.set_args(&bytes[15..HEADER_LEN + data_len])?;
        Ok(frame)
    }
}

/// Checks the first 11 bytes; returns the whole frame's length.
pub(crate) fn check_header(bytes: &[u8], framing: Framing) -> Result<usize, FrameError> {
    if bytes.len() < HEADER_LEN {
        return Err(FrameError::Truncated);
    }
    if bytes[0] != REVISION {
        return Err(FrameError::Revision);
    }
    if bytes[10] != sum(&bytes[..10]) {
        return Err(FrameError::HeaderChecksum);
    }
    if bytes[9] < 4 {
        return Err(FrameError::Length);
    }
    Ok(HEADER_LEN + usize::from(bytes[9]) + framing.trailer_len())
}

/// Appends big-endian arguments to a frame.
pub struct ArgWriter<'a> {
    frame: &'a mut Frame,
}

impl ArgWriter<'_> {
    /// Appends raw bytes.
    pub fn bytes(&mut self, bytes: &[u8]) -> Result<&mut Self, FrameError> {
        let at = usize::from(self.frame.args_len);
        if at + bytes.len() > MAX_ARGS_LEN {
            return Err(FrameError::ArgsTooLong);
        }
        self.frame.args[at..at + bytes.len()].copy_from_slice(bytes);
        self.frame.args_len = (at + bytes.len()) as u8;
        Ok(self)
    }

    /// Appends an I08.
    pub fn u8(&mut self, value: u8) -> Result<&mut Self, FrameError> {
        self.bytes(&[value])
    }

    /// Appends an I16 (big-endian).
    pub fn u16(&mut self, value: u16) -> Result<&mut Self, FrameError> {
        self.bytes(&value.to_be_bytes())
    }

    /// Appends an I32 (big-endian, signed).
    pub fn i32(&mut self, value: i32) -> Result<&mut Self, FrameError> {
        self.bytes(&value.to_be_bytes())
    }

    /// Appends a STR: a count byte and the bytes.
    pub fn str(&mut self, bytes: &[u8]) -> Result<&mut Self, FrameError> {
        let count = u8::try_from(bytes.len()).map_err(|_| FrameError::ArgsTooLong)?;
        self.u8(count)?.bytes(bytes)
    }
}

/// Reads big-endian arguments in order; each read fails past the end.
pub struct ArgReader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> ArgReader<'a> {
    /// Reads `n` raw bytes.
    pub fn bytes(&mut self, n: usize) -> Option<&'a [u8]> {
        let slice = self.bytes.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(slice)
    }

    /// Reads an I08.
    pub fn u8(&mut self) -> Option<u8> {
        self.bytes(1).map(|b| b[0])
    }

    /// Reads an I16 as unsigned (as the reference C and Java decoders do).
    pub fn u16(&mut self) -> Option<u16> {
        self.bytes(2).map(|b| u16::from_be_bytes([b[0], b[1]]))
    }

    /// Reads an I32.
    pub fn i32(&mut self) -> Option<i32> {
        self.bytes(4)
            .map(|b| i32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// Bytes not yet read.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.at
    }

    /// Whether every byte was read.
    pub fn is_empty(&self) -> bool {
        self.remaining() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Parser;

    fn hex(text: &str) -> ([u8; 64], usize) {
        let mut out = [0u8; 64];
        let mut n = 0;
        let mut high = None;
        for c in text.chars().filter_map(|c| c.to_digit(16)) {
            match high.take() {
                None => high = Some(c as u8),
                Some(h) => {
                    out[n] = h << 4 | c as u8;
                    n += 1;
                }
            }
        }
        (out, n)
    }

    /// The reference vectors of the protocol notes (section 7).
    #[test]
    fn reference_ping_frames() {
        let vectors = [
            (
                Framing::WithDataChecksum,
                "03 000000000000 10 00 04 17 5f706e67 a4",
                BROADCAST,
                Method::Get,
                false,
            ),
            (
                Framing::WithDataChecksum,
                "03 74f726010101 20 80 04 3b 5f706e67 a4",
                [0x74, 0xf7, 0x26, 1, 1, 1],
                Method::Post,
                true,
            ),
            (
                Framing::Legacy,
                "03 000000000000 10 00 04 17 5f706e67",
                BROADCAST,
                Method::Get,
                false,
            ),
            (
                Framing::Legacy,
                "03 74f726010101 20 80 04 3b 5f706e67",
                [0x74, 0xf7, 0x26, 1, 1, 1],
                Method::Post,
                true,
            ),
        ];
        for (framing, text, mac, method, upstream) in vectors {
            let (bytes, n) = hex(text);
            let mut frame = Frame::new(mac, method, *b"_png");
            frame.upstream = upstream;
            let mut out = [0u8; MAX_FRAME_LEN];
            let len = frame.encode(framing, &mut out).unwrap();
            assert_eq!(&out[..len], &bytes[..n], "{text}");
            assert_eq!(Frame::decode(&bytes[..n], framing).unwrap(), frame);
        }
    }

    /// `ff 03 00 12 03 03` before a valid `_png`: recovered at once (protocol notes, section 6).
    #[test]
    fn parser_resyncs_after_garbage() {
        let (garbage, g) = hex("ff 03 00 12 03 03");
        let (ping, p) = hex("03 000000000000 10 00 04 17 5f706e67 a4");
        let mut parser = Parser::new(Framing::WithDataChecksum);
        let mut got = None;
        for &b in garbage[..g].iter().chain(&ping[..p]) {
            if let Some(frame) = parser.push(b) {
                got = Some(frame);
            }
        }
        assert_eq!(got.unwrap().rpc, *b"_png");
        assert_eq!(parser.buffered(), 0);
    }

    #[test]
    fn bad_data_checksum_drops_the_frame() {
        let (mut ping, p) = hex("03 000000000000 10 00 04 17 5f706e67 a4");
        ping[p - 1] ^= 0xff;
        let mut parser = Parser::new(Framing::WithDataChecksum);
        assert!(ping[..p].iter().all(|&b| parser.push(b).is_none()));
        assert_eq!(parser.stats().bad_data_checksums, 1);
        assert_eq!(parser.buffered(), 0);
    }

    #[test]
    fn args_round_trip_and_bounds() {
        let mut frame = Frame::new(BROADCAST, Method::Post, *b"gain");
        frame
            .writer()
            .i32(-5)
            .unwrap()
            .u16(513)
            .unwrap()
            .u8(7)
            .unwrap()
            .str(b"ab")
            .unwrap();
        let mut r = frame.reader();
        assert_eq!((r.i32(), r.u16(), r.u8()), (Some(-5), Some(513), Some(7)));
        assert_eq!(r.u8(), Some(2));
        assert_eq!(r.bytes(2), Some(&b"ab"[..]));
        assert_eq!(r.i32(), None);
        assert_eq!(frame.set_args(&[0; 252]), Err(FrameError::ArgsTooLong));
        assert!(frame.set_args(&[0; 251]).is_ok());
        let mut out = [0u8; MAX_FRAME_LEN];
        assert_eq!(
            frame.encode(Framing::WithDataChecksum, &mut out),
            Ok(MAX_FRAME_LEN)
        );
        assert_eq!(
            frame.encode(Framing::Legacy, &mut out[..100]),
            Err(FrameError::BufferTooSmall)
        );
    }

    #[test]
    fn header_errors() {
        let (ping, p) = hex("03 000000000000 10 00 04 17 5f706e67 a4");
        assert_eq!(
            Frame::decode(&ping[..p - 1], Framing::WithDataChecksum),
            Err(FrameError::Truncated)
        );
        assert_eq!(
            Frame::decode(&ping[..p], Framing::Legacy),
            Err(FrameError::TrailingBytes)
        );
        let mut bad = ping;
        bad[10] = 0;
        assert_eq!(
            Frame::decode(&bad[..p], Framing::WithDataChecksum),
            Err(FrameError::HeaderChecksum)
        );
        let mut short = ping;
        short[9] = 3;
        short[10] = sum(&short[..10]);
        assert_eq!(
            Frame::decode(&short[..p], Framing::WithDataChecksum),
            Err(FrameError::Length)
        );
    }
}
