//! Every use of the core's firmware and Bowler API, in one place: the RPC server the emulator
//! runs (`pneubench_firmware::Firmware`), its frame parser and encoder
//! (`pneubench_protocol`). The rest of the firmware talks to [`Server`] only.

use pneubench_core::board::{BoardLoop, Devices};
use pneubench_firmware::Firmware;
use pneubench_protocol::{Framing, MAX_FRAME_LEN, Parser};

/// The board's MAC: the emulator's default (the reference stack's default address).
pub const MAC: [u8; 6] = [0x74, 0xf7, 0x26, 0x01, 0x01, 0x01];

/// The longest Bowler frame on the wire.
pub const FRAME_BYTES: usize = MAX_FRAME_LEN;

/// The RPC server: the core's firmware and a parser of the host's bytes.
pub struct Server {
    firmware: Firmware,
    parser: Parser,
}

impl Server {
    /// A server around a stopped loop.
    pub fn new(board: BoardLoop, pm_per_count: i32) -> Self {
        Self {
            firmware: Firmware::new(MAC, board, pm_per_count),
            parser: Parser::new(Framing::WithDataChecksum),
        }
    }

    /// Replaces the loop and the encoder resolution (in place: no copy of the buffers).
    pub fn configure(&mut self, board: BoardLoop, pm_per_count: i32) {
        self.firmware.board = board;
        self.firmware.pm_per_count = pm_per_count;
    }

    /// Takes one byte from the host; when it completes a request for this board, encodes the
    /// reply into `out` and returns its length.
    pub fn push(&mut self, byte: u8, out: &mut [u8; FRAME_BYTES]) -> Option<usize> {
        let request = self.parser.push(byte)?;
        let reply = self.firmware.handle(&request)?;
        reply.encode(Framing::WithDataChecksum, out).ok()
    }

    /// One control period on `devices`; returns the length of the ASYNC sample to send, if
    /// streaming asynchronously and due.
    pub fn tick<D: Devices>(
        &mut self,
        devices: &mut D,
        out: &mut [u8; FRAME_BYTES],
    ) -> Option<usize> {
        let frame = self.firmware.tick(devices)?;
        frame.encode(Framing::WithDataChecksum, out).ok()
    }

    /// The loop.
    pub fn board(&self) -> &BoardLoop {
        &self.firmware.board
    }

    /// Bowler frames parsed, and those dropped (bad headers or data checksums).
    pub fn parser_counts(&self) -> (u32, u32) {
        let stats = self.parser.stats();
        let small = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
        (
            small(stats.frames),
            small(stats.bad_headers + stats.bad_data_checksums),
        )
    }
}
