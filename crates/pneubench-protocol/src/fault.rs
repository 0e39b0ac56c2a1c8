//! Fault codes in words: what each means and what the supervisor does about it.

use pneubench_core::supervisor::FaultCode;

/// What the supervisor does on every fault: the safe state.
pub const SAFE_STATE: &str = "the supervisor stopped the run, vented both valves and engaged the rod lock (clear the fault with `clrf`)";

/// What a fault code means.
pub fn meaning(code: FaultCode) -> &'static str {
    match code {
        FaultCode::None => "no fault",
        FaultCode::Aborted => "the host sent `abrt`",
        FaultCode::StrokeLimit => "the stopping distance would reach a software stroke limit",
        FaultCode::Overshoot => "the position passed the reference by more than the guard",
        FaultCode::Watchdog => "the host link was silent longer than the watchdog allows",
        FaultCode::EncoderJump => "the encoder jumped faster than the piston can move",
        FaultCode::EncoderLost => "the encoder stopped counting while the piston was driven",
        FaultCode::PressureSensor => "a pressure sensor reads at its rail or out of range",
        FaultCode::LoadCellSaturated => "the load cell is saturated",
        FaultCode::SupplyLoss => "a chamber pressure is far below what its valve delivers",
        FaultCode::StuckValve => "a chamber pressure is far above what its valve delivers",
        FaultCode::LockSlip => "the rod slipped while locked",
        FaultCode::PlantFailure => {
            "the emulated rig's integration gave up (a simulator fault: the board's log says why)"
        }
    }
}

/// A fault in words: `stroke_limit (2): the stopping distance ...`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Described(pub FaultCode);

impl core::fmt::Display for Described {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} ({}): {}",
            self.0.name(),
            self.0 as u8,
            meaning(self.0)
        )
    }
}
