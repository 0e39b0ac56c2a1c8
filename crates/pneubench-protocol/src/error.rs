//! The wire error: what an `_err` STATUS reply carries, as (zone, section).
//!
//! Zone 0 follows the reference stack (`protocol/BOWLER.md` section 4); zone 0x50 is the
//! `pnb.bench` namespace's own.

/// The zone of the `pnb.bench` namespace's errors.
pub const BENCH_ZONE: u8 = 0x50;

/// Why the board refused a request (an `_err` reply), with its Bowler (zone, section).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum WireError {
    /// (0, 0x00): no RPC of that name with that method (also any STATUS-method request).
    NoSuchRpc,
    /// (0, 0x01): the RPC is in several namespaces and byte 8 picks none.
    Ambiguous,
    /// (0, 0x04): more argument bytes than a core-namespace RPC takes.
    TooLong,
    /// (0, 0x05): `_nms` index out of range.
    NoSuchNamespace,
    /// (0, 0x09): `_rpc`/`args` namespace index missing or out of range.
    RpcNamespace,
    /// (0, 0x0a): `_rpc`/`args` RPC index missing or out of range.
    RpcIndex,
    /// (0, 0x7f): invalid method byte (ASYNC or an unknown value, sent to the board).
    InvalidMethod,
    /// (0x50, 1): arguments of the wrong length.
    BadArguments,
    /// (0x50, 2): a value out of range, or a byte that is no code of its kind.
    BadValue,
    /// (0x50, 3): not while the axis runs.
    Busy,
    /// (0x50, 4): a fault is latched; clear it first.
    FaultLatched,
    /// (0x50, 5): trajectory buffer index out of range.
    Buffer,
    /// (0x50, 6): no such axis on this board.
    NoSuchAxis,
    /// A (zone, section) this protocol does not define (a newer or foreign board).
    Other {
        /// Zone.
        zone: u8,
        /// Section.
        section: u8,
    },
}

impl WireError {
    /// Every defined error, for tables and tests.
    pub const ALL: [WireError; 13] = [
        WireError::NoSuchRpc,
        WireError::Ambiguous,
        WireError::TooLong,
        WireError::NoSuchNamespace,
        WireError::RpcNamespace,
        WireError::RpcIndex,
        WireError::InvalidMethod,
        WireError::BadArguments,
        WireError::BadValue,
        WireError::Busy,
        WireError::FaultLatched,
        WireError::Buffer,
        WireError::NoSuchAxis,
    ];

    /// The (zone, section) of the `_err` reply.
    pub fn code(self) -> (u8, u8) {
        match self {
            WireError::NoSuchRpc => (0, 0x00),
            WireError::Ambiguous => (0, 0x01),
            WireError::TooLong => (0, 0x04),
            WireError::NoSuchNamespace => (0, 0x05),
            WireError::RpcNamespace => (0, 0x09),
            WireError::RpcIndex => (0, 0x0a),
            WireError::InvalidMethod => (0, 0x7f),
            WireError::BadArguments => (BENCH_ZONE, 1),
            WireError::BadValue => (BENCH_ZONE, 2),
            WireError::Busy => (BENCH_ZONE, 3),
            WireError::FaultLatched => (BENCH_ZONE, 4),
            WireError::Buffer => (BENCH_ZONE, 5),
            WireError::NoSuchAxis => (BENCH_ZONE, 6),
            WireError::Other { zone, section } => (zone, section),
        }
    }

    /// The zone (the Bowler error section's namespace part).
    pub fn zone(self) -> u8 {
        self.code().0
    }

    /// The section within the zone.
    pub fn section(self) -> u8 {
        self.code().1
    }

    /// The error of a (zone, section); codes not defined here are [`WireError::Other`].
    pub fn from_code(zone: u8, section: u8) -> Self {
        Self::ALL
            .into_iter()
            .find(|e| e.code() == (zone, section))
            .unwrap_or(WireError::Other { zone, section })
    }

    /// What it means, in words.
    pub fn meaning(self) -> &'static str {
        match self {
            WireError::NoSuchRpc => "no RPC of that name with that method",
            WireError::Ambiguous => "RPC in several namespaces and none picked",
            WireError::TooLong => "more argument bytes than the RPC takes",
            WireError::NoSuchNamespace => "namespace index out of range",
            WireError::RpcNamespace => "namespace index missing or out of range",
            WireError::RpcIndex => "RPC index missing or out of range",
            WireError::InvalidMethod => "invalid method",
            WireError::BadArguments => "arguments of the wrong length",
            WireError::BadValue => "a value out of range or an unknown code",
            WireError::Busy => "not while running",
            WireError::FaultLatched => "a fault is latched (clear it first)",
            WireError::Buffer => "trajectory buffer index out of range",
            WireError::NoSuchAxis => "no such axis on this board",
            WireError::Other { .. } => "an error code this host does not know",
        }
    }
}

impl core::fmt::Display for WireError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let (zone, section) = self.code();
        write!(
            f,
            "_err(zone {zone:#04x}, section {section:#04x}): {}",
            self.meaning()
        )
    }
}

impl core::error::Error for WireError {}

impl From<pneubench_core::code::UnknownCode> for WireError {
    fn from(_: pneubench_core::code::UnknownCode) -> Self {
        WireError::BadValue
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_distinct_and_round_trip() {
        for (i, a) in WireError::ALL.iter().enumerate() {
            assert_eq!(WireError::from_code(a.zone(), a.section()), *a);
            for b in &WireError::ALL[i + 1..] {
                assert_ne!(a.code(), b.code());
            }
        }
        assert_eq!(
            WireError::from_code(0x55, 1),
            WireError::Other {
                zone: 0x55,
                section: 1
            }
        );
    }
}
