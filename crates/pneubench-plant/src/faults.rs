//! Faults injected into the simulated rig, each from its start time on.

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// The encoder count jumps by `counts` (a glitch, a miscount).
    EncoderJump {
        /// Counts added.
        counts: i64,
    },
    /// The encoder stops counting (strip clearance, cable).
    EncoderLost,
    /// A pressure sensor's wire comes off: it reads its rail.
    PressureSensorDisconnected {
        /// Chamber 1 or 2.
        chamber: usize,
    },
    /// The load cell (or its amplifier) fails to its positive rail.
    LoadCellSaturated,
    /// An external force on the carriage, N (positive extends).
    ExternalForce {
        /// Force, N.
        force_n: f64,
    },
    /// The supply drops to `supply_pa`: no valve can deliver more.
    SupplyLoss {
        /// Remaining supply, Pa.
        supply_pa: f64,
    },
    /// A valve's output freezes where it is.
    StuckValve {
        /// Chamber 1 or 2.
        chamber: usize,
    },
    /// The host stops talking to the board (the board's watchdog).
    HostSilent,
}

impl FaultKind {
    /// The config name.
    pub fn name(&self) -> &'static str {
        match self {
            FaultKind::EncoderJump { .. } => "encoder_jump",
            FaultKind::EncoderLost => "encoder_lost",
            FaultKind::PressureSensorDisconnected { .. } => "pressure_sensor_disconnected",
            FaultKind::LoadCellSaturated => "load_cell_saturated",
            FaultKind::ExternalForce { .. } => "external_force",
            FaultKind::SupplyLoss { .. } => "supply_loss",
            FaultKind::StuckValve { .. } => "stuck_valve",
            FaultKind::HostSilent => "host_silent",
        }
    }
}

/// A fault and when it starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// What.
    pub kind: FaultKind,
    /// When, s.
    pub start_s: f64,
}
