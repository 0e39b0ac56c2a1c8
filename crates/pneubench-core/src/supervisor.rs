//! The safety supervisor of the board loop: limits, plausibility checks, the rod lock, and the
//! safe state.
//!
//! Each tick, after the sensors are read and before the valves are written, the supervisor
//! checks, in order (the first that fires latches its [`FaultCode`]):
//!
//! - encoder jump: more than `encoder_max_step_counts` in one tick (faster than the piston can
//!   move);
//! - encoder lost: while the measured chamber pressures push with more than twice the static
//!   friction, no count change for `encoder_lost_ticks` (counts lost to strip clearance, a cut
//!   cable);
//! - pressure sensor disconnected or out of range: a reading at or beyond the sensor's rail
//!   while the valve model expects less than 90 % of it, for `sensor_window_ticks`;
//! - load cell saturated: |reading| at 99.9 % of its range for `sensor_window_ticks`;
//! - supply loss / stuck valve: for `pressure_residual_ticks`, the measured chamber pressure
//!   stays below / above what the valve model (the configured lag and dead time, fed with the
//!   commands) expects by more than [`starved_margin_pa`] / `pressure_residual_pa`;
//! - watchdog: no word from the host for `watchdog_ticks` (0: off);
//! - stroke limit: toward an end faster than `braking_min_speed_mps`, the position plus the
//!   stopping distance ([`crate::braking`]) would pass `braking_margin_m` from that end;
//! - overshoot guard: the position passes the reference by more than `overshoot_guard_m` in the
//!   direction of the move (0: off);
//! - lock slip: locked, the rod moved by more than one count.
//!
//! Safe state: both valves vented, the lock engaged, the fault latched and streamed; only an
//! explicit clear (`clrf`) releases it. Commanded pressures are clamped to `max_pressure_pa`.
//!
//! The lock (thesis 2.4.2, chapter 6): with `engage_on_settle`, once the position has changed
//! by less than `settle_threshold_m` over `settle_window_ticks` and the error is within the
//! band, the supervisor engages the lock and, after `lock_engage_ticks`, stops driving (valves
//! vented, the rod held). When the reference moves away by more than the band it releases the
//! lock and waits `lock_release_ticks`, valves vented, before driving again. Open-loop
//! operation (identification) releases the lock the same way before it drives.

use crate::braking::stroke_limit_reached;
use crate::control::sign;
use crate::expected_pressure::ExpectedPressure;

/// Why the board went to the safe state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum FaultCode {
    /// No fault.
    None = 0,
    /// The host sent `abrt`.
    Aborted = 1,
    /// The stopping distance would reach a software stroke limit.
    StrokeLimit = 2,
    /// The position passed the reference by more than the guard.
    Overshoot = 3,
    /// The host link was silent too long.
    Watchdog = 4,
    /// The encoder jumped.
    EncoderJump = 5,
    /// The encoder stopped counting while the piston was driven.
    EncoderLost = 6,
    /// A pressure sensor reads at its rail (disconnected) or out of range.
    PressureSensor = 7,
    /// The load cell is saturated.
    LoadCellSaturated = 8,
    /// Chamber pressure far below what the valve should deliver: supply lost.
    SupplyLoss = 9,
    /// Chamber pressure far above what the valve should deliver: valve stuck.
    StuckValve = 10,
    /// The rod slipped while locked.
    LockSlip = 11,
    /// The emulated rig's integration gave up (its step budget ran out): latched by an
    /// emulated board, never by the supervisor of a real one.
    PlantFailure = 12,
}

impl FaultCode {
    /// All codes but `None`.
    pub const ALL: [FaultCode; 12] = [
        FaultCode::Aborted,
        FaultCode::StrokeLimit,
        FaultCode::Overshoot,
        FaultCode::Watchdog,
        FaultCode::EncoderJump,
        FaultCode::EncoderLost,
        FaultCode::PressureSensor,
        FaultCode::LoadCellSaturated,
        FaultCode::SupplyLoss,
        FaultCode::StuckValve,
        FaultCode::LockSlip,
        FaultCode::PlantFailure,
    ];

    /// The code's name (`stroke_limit`, ...).
    pub fn name(self) -> &'static str {
        match self {
            FaultCode::None => "none",
            FaultCode::Aborted => "aborted",
            FaultCode::StrokeLimit => "stroke_limit",
            FaultCode::Overshoot => "overshoot",
            FaultCode::Watchdog => "watchdog",
            FaultCode::EncoderJump => "encoder_jump",
            FaultCode::EncoderLost => "encoder_lost",
            FaultCode::PressureSensor => "pressure_sensor",
            FaultCode::LoadCellSaturated => "load_cell_saturated",
            FaultCode::SupplyLoss => "supply_loss",
            FaultCode::StuckValve => "stuck_valve",
            FaultCode::LockSlip => "lock_slip",
            FaultCode::PlantFailure => "plant_failure",
        }
    }
}

/// Supervisor settings, in ticks of the control period where they are durations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorConfig {
    /// Highest commanded chamber pressure, Pa.
    pub max_pressure_pa: f64,
    /// Stroke, m.
    pub stroke_m: f64,
    /// Distance kept from each end, m.
    pub braking_margin_m: f64,
    /// Holding force of the lock when closed, N (0 without a lock).
    pub lock_holding_force_n: f64,
    /// Largest outside force (spring, gravity, push) toward an end the stop assumes, N.
    pub external_force_n: f64,
    /// Bore-side piston area, m² (the stopping distance's pressure force).
    pub bore_area_m2: f64,
    /// Rod-side piston area, m² (likewise).
    pub rod_side_area_m2: f64,
    /// Moving mass the stopping distance assumes, kg (the law's model).
    pub model_mass_kg: f64,
    /// Viscous friction it assumes, N s/m.
    pub model_viscous_ns_per_m: f64,
    /// Coulomb friction it assumes, N.
    pub model_coulomb_n: f64,
    /// Slower than this toward an end is no hazard (the stops are cushioned), m/s.
    pub braking_min_speed_mps: f64,
    /// Overshoot guard, m (0: off).
    pub overshoot_guard_m: f64,
    /// Host silence that trips the watchdog, ticks (0: off).
    pub watchdog_ticks: u32,
    /// Largest plausible count change in one tick.
    pub encoder_max_step_counts: i64,
    /// Driven without a count change this long: encoder lost, ticks (0: off).
    pub encoder_lost_ticks: u32,
    /// Static friction the lost-encoder check compares the force with, N.
    pub static_friction_n: f64,
    /// Pressure sensor range (its rail), Pa.
    pub pressure_sensor_range_pa: f64,
    /// Load cell range, N.
    pub load_cell_range_n: f64,
    /// Persistence of a sensor at its rail, ticks.
    pub sensor_window_ticks: u32,
    /// Pressure residual that counts, Pa.
    pub pressure_residual_pa: f64,
    /// Persistence of a pressure residual, ticks (0: off).
    pub pressure_residual_ticks: u32,
    /// Valve model: first-order lag, s.
    pub valve_time_constant_s: f64,
    /// Valve model: dead time, ticks (at most 127): the delay always in the loop.
    pub valve_dead_time_ticks: u32,
    /// Valve model: the dead time applies only on reopening from vent (the plant's
    /// `vent_dead_time` valve; see [`crate::expected_pressure`]).
    pub valve_vent_model: bool,
    /// Vent model: its exhausting lag, s (venting in the safe state too).
    pub valve_exhaust_time_constant_s: f64,
    /// Vent model: the dead time from vent, ticks.
    pub valve_vent_dead_time_ticks: u32,
    /// Vent model: a command at or below it vents; a chamber below it is vented, Pa.
    pub valve_vent_pressure_pa: f64,
    /// A shut valve's chamber holds its air (the plant's `idle_chamber = "trapped"`): its
    /// pressure follows the piston, which the valve model does not know, so the residual
    /// checks skip it and the model takes the reading while it is shut.
    pub idle_trapped: bool,
    /// Control period, s.
    pub period_s: f64,
    /// Engage the lock once settled.
    pub engage_on_settle: bool,
    /// A lock is fitted.
    pub lock_present: bool,
    /// Settling: position change below this over the window, m.
    pub settle_threshold_m: f64,
    /// Settling window, ticks.
    pub settle_window_ticks: u32,
    /// Lock engage time, ticks.
    pub lock_engage_ticks: u32,
    /// Lock release time, ticks.
    pub lock_release_ticks: u32,
    /// One encoder count, m (lock slip).
    pub count_m: f64,
    /// Accuracy band, m.
    pub band_m: f64,
}

impl SupervisorConfig {
    /// Checks off, no lock: the supervisor only clamps pressures. For a rig of `stroke_m`.
    pub fn permissive(max_pressure_pa: f64, stroke_m: f64, period_s: f64) -> Self {
        Self {
            max_pressure_pa,
            stroke_m,
            braking_margin_m: f64::NEG_INFINITY,
            lock_holding_force_n: 0.0,
            external_force_n: 0.0,
            bore_area_m2: 0.0,
            rod_side_area_m2: 0.0,
            model_mass_kg: 0.268,
            model_viscous_ns_per_m: 22.8,
            model_coulomb_n: 0.8,
            braking_min_speed_mps: 0.02,
            overshoot_guard_m: 0.0,
            watchdog_ticks: 0,
            encoder_max_step_counts: i64::MAX,
            encoder_lost_ticks: 0,
            static_friction_n: 0.9,
            pressure_sensor_range_pa: f64::INFINITY,
            load_cell_range_n: f64::INFINITY,
            sensor_window_ticks: 5,
            pressure_residual_pa: f64::INFINITY,
            pressure_residual_ticks: 0,
            valve_time_constant_s: 0.02,
            valve_dead_time_ticks: 0,
            valve_vent_model: false,
            valve_exhaust_time_constant_s: 0.02,
            valve_vent_dead_time_ticks: 0,
            valve_vent_pressure_pa: 2000.0,
            idle_trapped: false,
            period_s,
            engage_on_settle: false,
            lock_present: false,
            settle_threshold_m: 1.27e-5,
            settle_window_ticks: 200,
            lock_engage_ticks: 20,
            lock_release_ticks: 20,
            count_m: 1.27e-5,
            band_m: 1e-4,
        }
    }
}

/// The lock as the supervisor drives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LockState {
    /// Open: the law drives.
    Open,
    /// Engaging: commanded closed, waiting `ticks` more.
    Engaging(u32),
    /// Holding the rod at a count.
    Locked,
    /// Releasing: commanded open, waiting `ticks` more before driving.
    Releasing(u32),
}

pub(crate) const DELAY_LEN: usize = 128;

/// What the supervisor decided for this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// The law may drive the valves.
    pub drive: bool,
    /// The lock valve command.
    pub lock_engaged: bool,
    /// The latched fault.
    pub fault: FaultCode,
}

/// The supervisor's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Supervisor {
    /// Settings.
    pub config: SupervisorConfig,
    fault: FaultCode,
    lock: LockState,
    locked_counts: i64,
    last_counts: Option<i64>,
    still_counts: i64,
    still_ticks: u32,
    unmoved_ticks: u32,
    rail_ticks: [u32; 2],
    load_cell_ticks: u32,
    low_ticks: [u32; 2],
    high_ticks: [u32; 2],
    expected: [ExpectedPressure; 2],
    delay: [[f64; DELAY_LEN]; 2],
    delay_head: usize,
    silent_ticks: u32,
    move_origin_m: f64,
    open_loop: bool,
    /// Per-tick gains of the valve model's fill and exhaust lags, 1 - exp(-T / tau).
    valve_alphas: (f64, f64),
}

/// How far below `expected_pa` a chamber must read to be starved: `pressure_residual_pa`, or
/// half of `expected_pa` if less, never under a tenth of `pressure_residual_pa` (noise).
pub fn starved_margin_pa(pressure_residual_pa: f64, expected_pa: f64) -> f64 {
    (0.5 * expected_pa).clamp(0.1 * pressure_residual_pa, pressure_residual_pa)
}

/// What a tick measured and the law asked for, as the supervisor sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    /// Encoder count.
    pub counts: i64,
    /// Position, m.
    pub position_m: f64,
    /// Estimated velocity, m/s.
    pub velocity_mps: f64,
    /// Reference position, m.
    pub reference_m: f64,
    /// Chamber pressures read, Pa.
    pub pressures_pa: [f64; 2],
    /// Load cell, N.
    pub load_cell_n: f64,
    /// The law's force, N (0 when not driving).
    pub force_n: f64,
    /// The force the measured chamber pressures put on the piston, N.
    pub pressure_force_n: f64,
}

impl Supervisor {
    /// A supervisor with nothing latched, the lock open.
    pub fn new(config: SupervisorConfig) -> Self {
        Self {
            config,
            fault: FaultCode::None,
            lock: LockState::Open,
            locked_counts: 0,
            last_counts: None,
            still_counts: 0,
            still_ticks: 0,
            unmoved_ticks: 0,
            rail_ticks: [0; 2],
            load_cell_ticks: 0,
            low_ticks: [0; 2],
            high_ticks: [0; 2],
            expected: [ExpectedPressure::default(); 2],
            delay: [[0.0; DELAY_LEN]; 2],
            delay_head: 0,
            silent_ticks: 0,
            move_origin_m: 0.0,
            open_loop: false,
            valve_alphas: crate::expected_pressure::alphas(&config),
        }
    }

    /// The latched fault.
    pub fn fault(&self) -> FaultCode {
        self.fault
    }

    /// The lock state.
    pub fn lock_state(&self) -> LockState {
        self.lock
    }

    /// Latches a fault (the first one stays).
    pub fn latch(&mut self, code: FaultCode) {
        if self.fault == FaultCode::None {
            self.fault = code;
        }
    }

    /// Clears the latched fault; the lock stays engaged until the next move releases it.
    pub fn clear(&mut self) {
        self.fault = FaultCode::None;
        self.rail_ticks = [0; 2];
        self.low_ticks = [0; 2];
        self.high_ticks = [0; 2];
        self.load_cell_ticks = 0;
        self.unmoved_ticks = 0;
        self.silent_ticks = 0;
        if self.lock != LockState::Open {
            self.lock = LockState::Locked;
        }
    }

    /// Open-loop operation: no lock on settle, no overshoot guard, no lost-encoder check.
    pub fn set_open_loop(&mut self, open_loop: bool) {
        self.open_loop = open_loop;
    }

    /// The host spoke: resets the watchdog.
    pub fn heartbeat(&mut self) {
        self.silent_ticks = 0;
    }

    /// A new run starts at `position_m`, encoder count `counts` (a held lock holds it here).
    pub fn start(&mut self, position_m: f64, counts: i64) {
        self.locked_counts = counts;
        self.move_origin_m = position_m;
        self.still_ticks = 0;
        self.unmoved_ticks = 0;
        self.silent_ticks = 0;
    }

    /// Clamps a commanded pressure to the configured maximum.
    pub fn clamp_pa(&self, pressure_pa: f64) -> f64 {
        pressure_pa.clamp(0.0, self.config.max_pressure_pa)
    }

    fn run_checks(&mut self, input: &Inputs, running: bool) {
        let c = self.config;
        if let Some(last) = self.last_counts {
            if (input.counts - last).abs() > c.encoder_max_step_counts {
                self.latch(FaultCode::EncoderJump);
            }
            if running
                && !self.open_loop
                && c.encoder_lost_ticks > 0
                && libm::fabs(input.pressure_force_n) > 2.0 * c.static_friction_n
                && input.counts == last
            {
                self.unmoved_ticks += 1;
                if self.unmoved_ticks >= c.encoder_lost_ticks {
                    self.latch(FaultCode::EncoderLost);
                }
            } else {
                self.unmoved_ticks = 0;
            }
        }
        for chamber in 0..2 {
            let at_rail = input.pressures_pa[chamber] >= 0.999 * c.pressure_sensor_range_pa
                || input.pressures_pa[chamber] < -0.02 * c.pressure_sensor_range_pa;
            if at_rail && self.expected[chamber].pa < 0.9 * c.pressure_sensor_range_pa {
                self.rail_ticks[chamber] += 1;
                if self.rail_ticks[chamber] >= c.sensor_window_ticks {
                    self.latch(FaultCode::PressureSensor);
                }
            } else {
                self.rail_ticks[chamber] = 0;
            }
        }
        if libm::fabs(input.load_cell_n) >= 0.999 * c.load_cell_range_n {
            self.load_cell_ticks += 1;
            if self.load_cell_ticks >= c.sensor_window_ticks {
                self.latch(FaultCode::LoadCellSaturated);
            }
        } else {
            self.load_cell_ticks = 0;
        }
        if c.pressure_residual_ticks > 0 {
            for chamber in 0..2 {
                if self.expected[chamber].shut {
                    self.expected[chamber].pa = input.pressures_pa[chamber];
                    self.low_ticks[chamber] = 0;
                    self.high_ticks[chamber] = 0;
                    continue;
                }
                let residual = input.pressures_pa[chamber] - self.expected[chamber].pa;
                let count = |ticks: &mut u32, outside: bool| {
                    *ticks = if outside { *ticks + 1 } else { 0 };
                    *ticks >= c.pressure_residual_ticks
                };
                if count(
                    &mut self.low_ticks[chamber],
                    residual
                        < -starved_margin_pa(c.pressure_residual_pa, self.expected[chamber].pa),
                ) {
                    self.latch(FaultCode::SupplyLoss);
                }
                if count(
                    &mut self.high_ticks[chamber],
                    residual > c.pressure_residual_pa,
                ) {
                    self.latch(FaultCode::StuckValve);
                }
            }
        }
        if running && c.watchdog_ticks > 0 {
            self.silent_ticks += 1;
            if self.silent_ticks > c.watchdog_ticks {
                self.latch(FaultCode::Watchdog);
            }
        }
        if running && libm::fabs(input.velocity_mps) > c.braking_min_speed_mps {
            let delay = (&self.delay, self.delay_head);
            if stroke_limit_reached(&c, input, self.last_counts, delay) {
                self.latch(FaultCode::StrokeLimit);
            }
        }
        if running && !self.open_loop && c.overshoot_guard_m > 0.0 {
            let dir = sign(input.reference_m - self.move_origin_m);
            if dir * (input.position_m - input.reference_m) > c.overshoot_guard_m {
                self.latch(FaultCode::Overshoot);
            }
        }
        if self.lock == LockState::Locked && (input.counts - self.locked_counts).abs() > 1 {
            self.latch(FaultCode::LockSlip);
        }
    }

    fn lock_logic(&mut self, input: &Inputs) {
        let c = self.config;
        if (input.counts - self.still_counts) as f64 * c.count_m > c.settle_threshold_m
            || (self.still_counts - input.counts) as f64 * c.count_m > c.settle_threshold_m
        {
            self.still_counts = input.counts;
            self.still_ticks = 0;
        } else {
            self.still_ticks = self.still_ticks.saturating_add(1);
        }
        let off_target = libm::fabs(input.reference_m - input.position_m) > c.band_m;
        self.lock = match self.lock {
            LockState::Open
                if c.lock_present
                    && c.engage_on_settle
                    && !off_target
                    && self.still_ticks >= c.settle_window_ticks =>
            {
                LockState::Engaging(c.lock_engage_ticks)
            }
            LockState::Engaging(0) => {
                self.locked_counts = input.counts;
                LockState::Locked
            }
            LockState::Engaging(n) => LockState::Engaging(n - 1),
            LockState::Locked if off_target => {
                self.move_origin_m = input.position_m;
                LockState::Releasing(c.lock_release_ticks)
            }
            LockState::Releasing(0) => {
                self.still_ticks = 0;
                LockState::Open
            }
            LockState::Releasing(n) => LockState::Releasing(n - 1),
            other => other,
        };
    }

    /// Feeds the valve model with this tick's commanded pressures (after the verdict).
    pub fn commanded(&mut self, commanded_pa: [f64; 2]) {
        let c = self.config;
        let alphas = self.valve_alphas;
        let delay = (c.valve_dead_time_ticks as usize).min(DELAY_LEN - 1);
        let head = self.delay_head;
        for ((line, expected), command) in self
            .delay
            .iter_mut()
            .zip(&mut self.expected)
            .zip(commanded_pa)
        {
            line[head] = command;
            let delayed = line[(head + DELAY_LEN - delay) % DELAY_LEN];
            // The pressure read next tick is the valve's after one more period.
            expected.step(&c, alphas, delayed);
        }
        self.delay_head = (self.delay_head + 1) % DELAY_LEN;
    }

    /// Decides this tick: checks, lock, and whether the law may drive.
    pub fn tick(&mut self, input: &Inputs, running: bool) -> Verdict {
        self.run_checks(input, running);
        self.last_counts = Some(input.counts);
        if self.fault != FaultCode::None {
            // Safe state: vented, and the lock engaged (held once its engage time has passed).
            if self.config.lock_present {
                self.lock = match self.lock {
                    LockState::Open | LockState::Releasing(_) => {
                        LockState::Engaging(self.config.lock_engage_ticks)
                    }
                    LockState::Engaging(0) => {
                        self.locked_counts = input.counts;
                        LockState::Locked
                    }
                    LockState::Engaging(n) => LockState::Engaging(n - 1),
                    LockState::Locked => LockState::Locked,
                };
            }
            return Verdict {
                drive: false,
                lock_engaged: true,
                fault: self.fault,
            };
        }
        if running && self.open_loop {
            // Open loop needs the rod free: release the lock and wait for it.
            self.lock = match self.lock {
                LockState::Locked | LockState::Engaging(_) => {
                    LockState::Releasing(self.config.lock_release_ticks)
                }
                LockState::Releasing(0) => LockState::Open,
                LockState::Releasing(n) => LockState::Releasing(n - 1),
                LockState::Open => LockState::Open,
            };
        } else if running {
            self.lock_logic(input);
        }
        let drive = running && self.lock == LockState::Open;
        let lock_engaged = matches!(self.lock, LockState::Engaging(_) | LockState::Locked);
        Verdict {
            drive,
            lock_engaged,
            fault: self.fault,
        }
    }
}
