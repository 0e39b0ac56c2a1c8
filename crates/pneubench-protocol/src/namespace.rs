//! The board's namespaces and RPCs: one definition each, used by the request and reply codecs,
//! by the board's introspection (`_nms`, `_rpc`, `args`), and for the tables of
//! `docs/PROTOCOL.md` ([`write_rpc_table`], [`write_error_table`]).
//!
//! Namespaces, in index order (as the reference C stack registers them):
//!
//! 0. `bcs.core.*;0.3;;`: `_png` (ping), `_nms` (namespace count and names);
//! 1. `bcs.rpc.*;0.3;;`: `_rpc` (RPC names), `args` (RPC argument types);
//! 2. `pnb.bench.*;0.3;;`: the test system's own RPCs.

use crate::error::WireError;
use crate::frame::Method;
use core::fmt::{self, Write};

/// Argument type codes, for introspection (`args`).
pub mod types {
    /// 1 byte.
    pub const I08: u8 = 8;
    /// 2 bytes big-endian.
    pub const I16: u8 = 16;
    /// 4 bytes big-endian, signed.
    pub const I32: u8 = 32;
    /// Count byte and bytes.
    pub const STR: u8 = 37;
    /// Count byte and 4-byte integers.
    pub const I32STR: u8 = 38;
    /// Bytes up to a 0x00.
    pub const ASCII: u8 = 39;
    /// 4-byte value times 1000.
    pub const FIXED1K: u8 = 42;
    /// 1 byte, 0 or 1.
    pub const BOOL: u8 = 43;
}

use types::{ASCII, I08, I16, I32, STR};

/// The index of the `pnb.bench` namespace.
pub const BENCH_NAMESPACE: u8 = 2;

/// One RPC: name, request method and argument types, reply method and types, and its
/// documentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RpcInfo {
    /// Name.
    pub name: [u8; 4],
    /// Request method.
    pub down: Method,
    /// Request argument types.
    pub down_types: &'static [u8],
    /// Reply method.
    pub up: Method,
    /// Reply argument types.
    pub up_types: &'static [u8],
    /// The request's arguments, in words.
    pub request: &'static str,
    /// The reply's arguments, in words.
    pub reply: &'static str,
    /// What it does.
    pub what: &'static str,
}

impl RpcInfo {
    /// The name as text (`????` if it is not UTF-8, which no name here is).
    pub fn name_str(&self) -> &str {
        core::str::from_utf8(&self.name).unwrap_or("????")
    }
}

/// A namespace: its name string and RPCs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Namespace {
    /// `name.*;version;;`.
    pub name: &'static str,
    /// RPCs.
    pub rpcs: &'static [RpcInfo],
}

/// The 4 bytes of an RPC name (a compile error unless exactly 4).
const fn name4(name: &str) -> [u8; 4] {
    let b = name.as_bytes();
    assert!(b.len() == 4, "an RPC name is 4 bytes");
    [b[0], b[1], b[2], b[3]]
}

macro_rules! rpcs {
    ($($id:ident = $name:literal $down:ident [$($dt:ident),*] -> $up:ident [$($ut:ident),*], $req:literal, $rep:literal, $what:literal;)+) => {
        /// Every RPC, by name (see [`NAMESPACES`] for the order).
        pub mod rpc {
            use super::*;
            $(
                #[doc = concat!("`", $name, "`: ", $what)]
                pub const $id: RpcInfo = RpcInfo {
                    name: name4($name),
                    down: Method::$down,
                    down_types: &[$($dt),*],
                    up: Method::$up,
                    up_types: &[$($ut),*],
                    request: $req,
                    reply: $rep,
                    what: $what,
                };
            )+
        }
    };
}

rpcs! {
    PING = "_png" Get [] -> Post [], "none", "none", "ping";
    NMS = "_nms" Get [I08] -> Post [ASCII, I08], "[] or [I08 index]", "[count]; or [name, 0x00, count]", "namespace count and names";
    RPC = "_rpc" Get [I08, I08] -> Post [I08, I08, I08, ASCII], "I08 namespace, I08 index", "I08 namespace, I08 index, I08 count, 4 name bytes", "RPC names";
    ARGS = "args" Get [I08, I08] -> Post [I08, I08, I08, STR, I08, STR], "I08 namespace, I08 index", "I08 namespace, I08 index, I08 down method, STR down types, I08 up method, STR up types", "RPC argument types";
    INFO = "info" Get [I08] -> Post [I08, I08, I32, I32, I32, I16], "I08 axis", "I08 axis, I08 axes, I32 rate (mHz), I32 encoder resolution (pm per count), I32 max pressure (Pa), I16 trajectory buffer (points)", "what the board and the axis are";
    RATE = "rate" Post [I32] -> Post [I32], "I32 rate (mHz, > 0)", "echo", "control rate of the board; every axis idle";
    STRM = "strm" Post [I08, I16] -> Post [I08, I16], "I08 mode (0 off, 1 synchronous, 2 asynchronous), I16 decimation (ticks per sample, >= 1)", "echo", "streaming, for every axis";
    SCHM = "schm" Post [I08, I08] -> Post [I08, I08], "I08 axis, I08 scheme (1, 2, 3; 4 predictor; 5 PID, 6 PVA; 7 discrete-time)", "echo", "control scheme; idle only (PID and PVA with their default gains until `lgan`)";
    GAIN = "gain" Post [I08, I32, I32, I32, I32, I32] -> Post [I08, I32, I32, I32, I32, I32], "I08 axis, I32 lambda, k, boundary, exponent, zeta (u)", "echo", "gains, checked as the config checks them; idle only";
    MODL = "modl" Post [I08, I32, I32, I32] -> Post [I08, I32, I32, I32], "I08 axis, I32 mass (u kg), viscous (u N s/m), Coulomb (u N)", "echo", "the law's model, checked as the config checks it; idle only";
    VEST = "vest" Post [I08, I08, I32] -> Post [I08, I08, I32], "I08 axis, I08 estimator (1 difference, 2 filtered, 3 Levant differentiator, 4 observer, 5 edge timing), I32 parameter (2: cut-off, mHz; 3: Lipschitz constant of the acceleration, mm/s^3; 4: bandwidth, mrad/s; 5: timeout, us; 1: 0)", "echo", "velocity estimator; idle only";
    TRAJ = "traj" Post [I08, I08, I32, I32, I32] -> Post [I08, I08, I32, I32, I32], "I08 axis, I08 kind, I32 a, b, c: 1 step (a initial um, b target um, c step time us); 2 sine (a amplitude um, b frequency uHz, c offset um); 3 point list (a points used, b = c = 0)", "echo", "trajectory; idle only";
    TPTS = "tpts" Post [I08, I16, I08, STR] -> Post [I08, I16], "I08 axis, I16 first index, I08 count (<= 30), count x (I32 t (us), I32 position (um))", "I08 axis, I16 points loaded", "load point-list chunks, in order, into the 256-point buffer; idle only";
    STRT = "strt" Post [I08] -> Post [I08], "I08 axis (255: every axis)", "I08 axis", "start the law at tick 0 (refused while a fault is latched, or if the law's parameters are not usable); axis 255 starts every axis of the board in the same period, or none (the first refusal is the reply)";
    STOP = "stop" Post [I08] -> Post [I08], "I08 axis", "I08 axis", "stop; the valves vent from the next tick";
    ABRT = "abrt" Critical [] -> Post [], "none", "none", "abort every axis: valves vented, lock engaged, fault 1 latched";
    SMPL = "smpl" Get [I08] -> Post [I08, I32, I32, I32, I32, I32, I32, I32, I32, I32, I32, I32, I08, I08], "I08 axis", "sample (below)", "the latest tick's sample (synchronous streaming; in lockstep it runs the tick); also sent by the board as ASYNC frames (byte 8 = 0x82) every `decimation` ticks while running";
    LOCK = "lock" Post [I08, I08] -> Post [I08, I08], "I08 axis, I08 engage (0, 1)", "echo", "rod lock valve";
    STAT = "stat" Get [I08] -> Post [I08, I08, I32, I08, I32, I32, I32, I32, I32, I32], "I08 axis", "I08 axis, I08 state (0 idle, 1 running, 2 fault), I32 tick, I08 fault code, I32 fault tick (-1 none), I32 lateness p50, p99, max (us), I32 overruns, I32 samples streamed", "status, faults and loop timing";
    CLRF = "clrf" Post [I08] -> Post [I08], "I08 axis", "I08 axis", "clear a latched fault";
    OLRN = "olrn" Post [I08, I08, I08, I32, I32, I32, I32] -> Post [I08, I08, I08, I32, I32, I32, I32], "I08 axis, I08 chamber (1, 2), I08 kind (1 step, 2 ramp, 3 PRBS-9 with one bit per step time), I32 from (Pa), I32 to (Pa), I32 step time (us), I32 duration (us)", "echo", "open-loop pressure program for identification: the chamber follows the program, the other is vented, samples stream as while running; the supervisor's limits stay on (no lock on settle, overshoot guard or lost-encoder check); ends by itself after the duration; idle only";
    DMDL = "dmdl" Get [I08] -> Post [I08, I32, I32, I32], "I08 axis", "I08 axis, I32 mass (u kg), viscous (u N s/m), Coulomb (u N)", "the law's default model: what the board was built with, whatever `modl` set since";
    BIAS = "bias" Post [I08, I32, I32] -> Post [I08, I32, I32], "I08 axis, I32 bias (Pa gauge; 0: off, one chamber driven and the other vented), I32 least pressure (Pa gauge; 0 with the bias off; 0 < least <= bias <= max pressure)", "echo", "bias-pressure mapping of the law's force (both chambers pressurised); idle only";
    PRED = "pred" Post [I08, I32, I32, I32, I32, I08] -> Post [I08, I32, I32, I32, I32, I08], "I08 axis, I32 valve lag (us, 0 to 1e7), I32 dead time (us, 0 to 1e6; rounded to control periods, at most 127), I32 observer bandwidth (mrad/s, 1 to 1e7), I32 static friction (mN, 0 to 1e9), I08 extended observer (0, 1)", "echo", "the predictor of schemes 4 and 7 (reset at start), checked as the config checks it; idle only";
    LGAN = "lgan" Post [I08, I32, I32, I32, I32, I32, I32, I32] -> Post [I08, I32, I32, I32, I32, I32, I32, I32], "I08 axis, I32 kp (mN/m), ki (mN/(m s)), kd (mN s/m), ka (mN s^2/m), integral limit (mN), integral zone (um), acceleration cut-off (mHz; > 0); each 0 to 1e9", "echo", "the linear baselines' gains (schemes 5 and 6), checked as the config checks them; idle only; `schm` puts the scheme's defaults back";
    PRVW = "prvw" Post [I08, I32] -> Post [I08, I32], "I08 axis, I32 reference preview half-width (us, 0 to 1e6; 0: off)", "echo", "the reference preview of schemes 4 and 7: the mean of the reference over this half-width about the time one dead time ahead; checked as the config checks it; idle only; `pred` puts the default (20 ms) back";
    MVPF = "mvpf" Post [I08, I32, I32, I32, I08, I08] -> Post [I08, I32, I32, I32, I08, I08], "I08 axis, I32 move acceleration (mm/s^2, 0 to 1e7; 0: off), I32 move speed (um/s, 0 to 1e7; 0: off; both 0 or both above 0), I32 approach margin (nm, 0 to 1e6), I08 mass estimate (0, 1), I08 measured force (0, 1)", "echo", "the move profile of schemes 4 and 7 (a step tracked as a path of bounded acceleration and speed, ending the margin short of the target), and scheme 7's on-line mass estimate and force state from the pressure sensors; checked as the config checks it; idle only; `pred` puts the defaults (off, 12 700 nm, off, off) back";
    MVLD = "mvld" Post [I08, I32, I32, I32, I32] -> Post [I08, I32, I32, I32, I32], "I08 axis, I32 landing speed (um/s, 0 to 1e7; 0: no landing; at most the move speed of `mvpf`), I32 landing distance (nm, 0 to 1e8; both 0 or both above 0), I32 hold stillness (us, 0 to 1e7; 0: no hold), I32 hold band (nm, 0 to 1e6)", "echo", "the end of the move profile of schemes 4 and 7: the landing (the path brakes to the landing speed and covers the landing distance at a constant, gentler deceleration) and the in-position hold (once the count has stood still this long within the band of a resting reference, the board holds the measured force, less half the static friction toward the target, until the count or the reference moves); checked as the config checks it; idle only; after `mvpf`; `pred` puts the defaults (no landing, no hold, band 0) back";
    ESTM = "estm" Post [I08, I08, I08, I32, I32, I32, I08, I32] -> Post [I08, I08, I08, I32, I32, I32, I08, I32], "I08 axis, I08 friction estimate (0, 1; 1 needs the mass estimate of `mvpf`), I08 dead-time estimate (0, 1), I32 shortest dead time (us, 0 to 1e6), I32 longest dead time (us, shortest to 1e6), I32 memory (us, 1 to 1e8), I08 friction slope along the stroke (0, 1), I32 friction memory over travel (um, 0 to 1e7; 0: none); with the estimate on, the longest at most 127 control periods and at most 64 candidates (longest - shortest + 1; both rounded to control periods)", "echo", "scheme 7's Coulomb friction estimate beside its mass estimate (linear in the position with the slope on, forgetting over the travel), and the on-line dead-time estimate of schemes 4 and 7 (the predictor's dead time taken from the candidate whose valve model best explains the pressure force); checked as the config checks it at the board's rate; idle only; after `rate` and `mvpf`; `pred` puts the defaults (off, off, 0, 60 000 us, 500 000 us, on, 20 000 um) back";
    PRLP = "prlp" Post [I08, I32, I32] -> Post [I08, I32, I32], "I08 axis, I32 gain (thousandths, 0 to 100 000), I32 integral rate (thousandths of 1/s, 0 to 1e7); both 0: off", "echo", "the cascaded pressure loop under the law's chamber commands (an inner PI loop per chamber on the pressure sensors; its sums reset at start), checked as the config checks it; idle only; `pred` leaves it as it is";
    RSET = "rset" Post [I08] -> Post [I08], "I08 axis", "I08 axis", "reset: stop any run, clear the run state (tick, program, sample, lock command) and put the rig back to its initial state (a homing step on a real board; the emulator restores its rig); refused while a fault is latched";
}

/// The board's namespaces.
pub const NAMESPACES: [Namespace; 3] = [
    Namespace {
        name: "bcs.core.*;0.3;;",
        rpcs: &[rpc::PING, rpc::NMS],
    },
    Namespace {
        name: "bcs.rpc.*;0.3;;",
        rpcs: &[rpc::RPC, rpc::ARGS],
    },
    Namespace {
        name: "pnb.bench.*;0.3;;",
        rpcs: &[
            rpc::INFO,
            rpc::RATE,
            rpc::STRM,
            rpc::SCHM,
            rpc::GAIN,
            rpc::MODL,
            rpc::VEST,
            rpc::TRAJ,
            rpc::TPTS,
            rpc::STRT,
            rpc::STOP,
            rpc::ABRT,
            rpc::SMPL,
            rpc::LOCK,
            rpc::STAT,
            rpc::CLRF,
            rpc::OLRN,
            rpc::DMDL,
            rpc::RSET,
            rpc::BIAS,
            rpc::PRED,
            rpc::LGAN,
            rpc::PRVW,
            rpc::MVPF,
            rpc::MVLD,
            rpc::ESTM,
            rpc::PRLP,
        ],
    },
];

/// The namespace index and definition of a request's (name, method).
///
/// A STATUS request is [`WireError::NoSuchRpc`] and an ASYNC or unknown method
/// [`WireError::InvalidMethod`], as the reference stack answers them.
pub fn lookup(name: &[u8; 4], method: Method) -> Result<(u8, &'static RpcInfo), WireError> {
    match method {
        Method::Get | Method::Post | Method::Critical => {}
        Method::Status => return Err(WireError::NoSuchRpc),
        Method::Async | Method::Other(_) => return Err(WireError::InvalidMethod),
    }
    NAMESPACES
        .iter()
        .enumerate()
        .find_map(|(ns, namespace)| {
            namespace
                .rpcs
                .iter()
                .find(|r| r.name == *name && r.down == method)
                .map(|info| (ns as u8, info))
        })
        .ok_or(WireError::NoSuchRpc)
}

/// The namespace index of a reply's RPC name (the first namespace that has it).
pub fn namespace_of(name: &[u8; 4]) -> Option<u8> {
    NAMESPACES
        .iter()
        .position(|ns| ns.rpcs.iter().any(|r| r.name == *name))
        .map(|i| i as u8)
}

fn method_name(method: Method) -> &'static str {
    match method {
        Method::Status => "STATUS",
        Method::Get => "GET",
        Method::Post => "POST",
        Method::Critical => "CRITICAL",
        Method::Async => "ASYNC",
        Method::Other(_) => "?",
    }
}

/// Writes the table of namespaces (index, name, RPCs with their request methods) as markdown.
pub fn write_namespace_index(out: &mut impl Write) -> fmt::Result {
    writeln!(out, "| index | namespace | RPCs |")?;
    writeln!(out, "| --- | --- | --- |")?;
    for (index, namespace) in NAMESPACES.iter().enumerate() {
        write!(out, "| {index} | `{}` |", namespace.name)?;
        for (i, info) in namespace.rpcs.iter().enumerate() {
            let sep = if i == 0 { " " } else { ", " };
            write!(out, "{sep}`{}` {}", info.name_str(), method_name(info.down))?;
        }
        writeln!(out, " |")?;
    }
    Ok(())
}

/// A writer of one generated section of `docs/PROTOCOL.md`.
pub type SectionWriter = fn(&mut dyn Write) -> fmt::Result;

/// Every generated section of `docs/PROTOCOL.md`: (marker name, writer).
pub const DOC_SECTIONS: [(&str, SectionWriter); 5] = [
    ("namespaces", |out| write_namespace_index(&mut Dyn(out))),
    ("core", |out| {
        write_rpc_table(&mut Dyn(&mut *out), &NAMESPACES[0])?;
        writeln!(out)?;
        write_rpc_table(&mut Dyn(out), &NAMESPACES[1])
    }),
    ("bench", |out| {
        write_rpc_table(&mut Dyn(out), &NAMESPACES[2])
    }),
    ("errors", |out| write_error_table(&mut Dyn(out))),
    ("faults", |out| write_fault_table(&mut Dyn(out))),
];

/// A `dyn Write` as an `impl Write`.
struct Dyn<'a>(&'a mut dyn Write);

impl Write for Dyn<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.0.write_str(s)
    }
}

/// Writes the RPC table of a namespace as markdown (the tables of `docs/PROTOCOL.md`).
pub fn write_rpc_table(out: &mut impl Write, namespace: &Namespace) -> fmt::Result {
    writeln!(out, "| RPC | request | reply | what |")?;
    writeln!(out, "| --- | --- | --- | --- |")?;
    for info in namespace.rpcs {
        let request = match info.request {
            "none" => "",
            args => args,
        };
        let sep = if request.is_empty() { "" } else { " " };
        writeln!(
            out,
            "| `{}` | {}{sep}{request} | {} {} | {} |",
            info.name_str(),
            method_name(info.down),
            method_name(info.up),
            info.reply,
            info.what
        )?;
    }
    Ok(())
}

/// Writes the table of every defined wire error as markdown.
pub fn write_error_table(out: &mut impl Write) -> fmt::Result {
    writeln!(out, "| zone | section | meaning |")?;
    writeln!(out, "| --- | --- | --- |")?;
    for e in WireError::ALL {
        writeln!(
            out,
            "| {:#04x} | {:#04x} | {} |",
            e.zone(),
            e.section(),
            e.meaning()
        )?;
    }
    Ok(())
}

/// Writes the table of fault codes (the sample's and `stat`'s fault byte) as markdown.
pub fn write_fault_table(out: &mut impl Write) -> fmt::Result {
    writeln!(out, "| code | name | meaning |")?;
    writeln!(out, "| --- | --- | --- |")?;
    let none = pneubench_core::supervisor::FaultCode::None;
    for code in core::iter::once(none).chain(pneubench_core::supervisor::FaultCode::ALL) {
        writeln!(
            out,
            "| {} | `{}` | {} |",
            code as u8,
            code.name(),
            crate::fault::meaning(code)
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_per_method_and_ascii() {
        for ns in &NAMESPACES {
            for (i, a) in ns.rpcs.iter().enumerate() {
                assert!(a.name.is_ascii() && a.name_str() != "????");
                assert!(
                    ns.rpcs[i + 1..]
                        .iter()
                        .all(|b| (b.name, b.down) != (a.name, a.down))
                );
            }
        }
        assert_eq!(
            lookup(b"info", Method::Get).map(|(ns, _)| ns),
            Ok(BENCH_NAMESPACE)
        );
        assert_eq!(lookup(b"info", Method::Post), Err(WireError::NoSuchRpc));
        assert_eq!(lookup(b"_png", Method::Status), Err(WireError::NoSuchRpc));
        assert_eq!(
            lookup(b"_png", Method::Async),
            Err(WireError::InvalidMethod)
        );
    }
}
