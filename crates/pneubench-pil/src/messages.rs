//! The messages of the PIL link and their payloads.

use crate::frame::{Reader, Writer};
use pneubench_core::board::{BoardLoop, EdgeCapture};
use pneubench_core::control::{LawModel, Scheme, SlidingModeGains, SlidingModeLaw};
use pneubench_core::supervisor::{Supervisor, SupervisorConfig};
use pneubench_core::{RigParameters, SignalChain, VelocityEstimator};

/// The board's settings that are not set over Bowler: what the emulator takes from the
/// experiment when it is built (the rig's geometry, the encoder's resolution, the supervisor,
/// the control period) and the law and estimator it starts with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardConfig {
    /// Control period, s.
    pub period_s: f64,
    /// Encoder counts per metre.
    pub counts_per_m: f64,
    /// Band of the IN_BAND status bit, m.
    pub band_m: f64,
    /// Encoder resolution the board reports (`info`), picometres per count.
    pub pm_per_count: i32,
    /// The cylinder (for the signal chain).
    pub rig: RigParameters,
    /// The law the board starts with.
    pub law: SlidingModeLaw,
    /// The velocity estimator's low-pass gain alpha (0: the plain difference).
    pub estimator_alpha: f64,
    /// The supervisor.
    pub supervisor: SupervisorConfig,
}

fn scheme_byte(scheme: Scheme) -> u8 {
    scheme.number()
}

fn scheme_of(byte: u8) -> Option<Scheme> {
    Scheme::EVERY.into_iter().find(|s| s.number() == byte)
}

impl BoardConfig {
    /// The stopped board loop of these settings: the loop `Experiment::board_loop` builds.
    pub fn board_loop(&self) -> BoardLoop {
        let estimator = if self.estimator_alpha > 0.0 {
            VelocityEstimator::Filtered {
                period_s: self.period_s,
                alpha: self.estimator_alpha,
                previous_m: None,
                velocity_mps: 0.0,
            }
        } else {
            VelocityEstimator::difference(self.period_s)
        };
        let mut board = BoardLoop::new(
            self.law,
            estimator,
            SignalChain::new(&self.rig),
            self.period_s,
            self.counts_per_m,
        );
        board.band_m = self.band_m;
        board.supervisor = Supervisor::new(self.supervisor);
        board
    }

    /// Writes the payload.
    pub fn write(&self, w: &mut Writer<'_>) {
        w.f64(self.period_s)
            .f64(self.counts_per_m)
            .f64(self.band_m)
            .i32(self.pm_per_count);
        let r = &self.rig;
        w.f64(r.bore_diameter_m)
            .f64(r.rod_diameter_m)
            .f64(r.stroke_m)
            .f64(r.max_pressure_pa);
        let (g, m) = (&self.law.gains, &self.law.model);
        w.u8(scheme_byte(self.law.scheme))
            .f64(g.lambda)
            .f64(g.k)
            .f64(g.boundary)
            .f64(g.exponent)
            .f64(g.zeta)
            .f64(m.mass_kg)
            .f64(m.viscous_friction_ns_per_m)
            .f64(m.coulomb_friction_n)
            .f64(self.estimator_alpha);
        write_supervisor(w, &self.supervisor);
    }

    /// Reads the payload; `None` if it is short, has bytes left over or a bad value.
    pub fn read(payload: &[u8]) -> Option<Self> {
        let mut r = Reader::new(payload);
        let (period_s, counts_per_m, band_m, pm_per_count) =
            (r.f64()?, r.f64()?, r.f64()?, r.i32()?);
        let rig = RigParameters {
            bore_diameter_m: r.f64()?,
            rod_diameter_m: r.f64()?,
            stroke_m: r.f64()?,
            max_pressure_pa: r.f64()?,
        };
        let scheme = scheme_of(r.u8()?)?;
        let gains = SlidingModeGains {
            lambda: r.f64()?,
            k: r.f64()?,
            boundary: r.f64()?,
            exponent: r.f64()?,
            zeta: r.f64()?,
        };
        let model = LawModel {
            mass_kg: r.f64()?,
            viscous_friction_ns_per_m: r.f64()?,
            coulomb_friction_n: r.f64()?,
        };
        let estimator_alpha = r.f64()?;
        let supervisor = read_supervisor(&mut r)?;
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let valid = positive(period_s)
            && positive(counts_per_m)
            && pm_per_count > 0
            && (0.0..1.0).contains(&estimator_alpha)
            && r.remaining() == 0;
        valid.then_some(Self {
            period_s,
            counts_per_m,
            band_m,
            pm_per_count,
            rig,
            law: SlidingModeLaw::new(scheme, gains, model),
            estimator_alpha,
            supervisor,
        })
    }
}

fn write_supervisor(w: &mut Writer<'_>, s: &SupervisorConfig) {
    w.f64(s.max_pressure_pa)
        .f64(s.stroke_m)
        .f64(s.braking_margin_m)
        .f64(s.lock_holding_force_n)
        .f64(s.external_force_n)
        .f64(s.bore_area_m2)
        .f64(s.rod_side_area_m2)
        .f64(s.model_mass_kg)
        .f64(s.model_viscous_ns_per_m)
        .f64(s.model_coulomb_n)
        .f64(s.braking_min_speed_mps)
        .f64(s.overshoot_guard_m)
        .u32(s.watchdog_ticks)
        .i64(s.encoder_max_step_counts)
        .u32(s.encoder_lost_ticks)
        .f64(s.static_friction_n)
        .f64(s.pressure_sensor_range_pa)
        .f64(s.load_cell_range_n)
        .u32(s.sensor_window_ticks)
        .f64(s.pressure_residual_pa)
        .u32(s.pressure_residual_ticks)
        .f64(s.valve_time_constant_s)
        .u32(s.valve_dead_time_ticks)
        .f64(s.period_s)
        .bool(s.engage_on_settle)
        .bool(s.lock_present)
        .f64(s.settle_threshold_m)
        .u32(s.settle_window_ticks)
        .u32(s.lock_engage_ticks)
        .u32(s.lock_release_ticks)
        .f64(s.count_m)
        .f64(s.band_m)
        .bool(s.valve_vent_model)
        .f64(s.valve_exhaust_time_constant_s)
        .u32(s.valve_vent_dead_time_ticks)
        .f64(s.valve_vent_pressure_pa)
        .bool(s.idle_trapped);
}

fn read_supervisor(r: &mut Reader<'_>) -> Option<SupervisorConfig> {
    Some(SupervisorConfig {
        max_pressure_pa: r.f64()?,
        stroke_m: r.f64()?,
        braking_margin_m: r.f64()?,
        lock_holding_force_n: r.f64()?,
        external_force_n: r.f64()?,
        bore_area_m2: r.f64()?,
        rod_side_area_m2: r.f64()?,
        model_mass_kg: r.f64()?,
        model_viscous_ns_per_m: r.f64()?,
        model_coulomb_n: r.f64()?,
        braking_min_speed_mps: r.f64()?,
        overshoot_guard_m: r.f64()?,
        watchdog_ticks: r.u32()?,
        encoder_max_step_counts: r.i64()?,
        encoder_lost_ticks: r.u32()?,
        static_friction_n: r.f64()?,
        pressure_sensor_range_pa: r.f64()?,
        load_cell_range_n: r.f64()?,
        sensor_window_ticks: r.u32()?,
        pressure_residual_pa: r.f64()?,
        pressure_residual_ticks: r.u32()?,
        valve_time_constant_s: r.f64()?,
        valve_dead_time_ticks: r.u32()?,
        period_s: r.f64()?,
        engage_on_settle: r.bool()?,
        lock_present: r.bool()?,
        settle_threshold_m: r.f64()?,
        settle_window_ticks: r.u32()?,
        lock_engage_ticks: r.u32()?,
        lock_release_ticks: r.u32()?,
        count_m: r.f64()?,
        band_m: r.f64()?,
        valve_vent_model: r.bool()?,
        valve_exhaust_time_constant_s: r.f64()?,
        valve_vent_dead_time_ticks: r.u32()?,
        valve_vent_pressure_pa: r.f64()?,
        idle_trapped: r.bool()?,
    })
}

/// One tick's readings, as the board's encoder interface and ADCs deliver them (engineering
/// units: the PIL link stands in for the front end and the conversions of the device traits).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorFrame {
    /// The plant's tick number (the firmware checks it against its own).
    pub tick: u32,
    /// Encoder count.
    pub counts: i64,
    /// Chamber 1 and 2 pressure sensors, Pa gauge.
    pub pressures_pa: [f64; 2],
    /// Load cell, N.
    pub load_cell_n: f64,
    /// What the encoder's capture timer latched since the previous tick (`None`: no timer).
    pub capture: Option<EdgeCapture>,
}

impl SensorFrame {
    /// Payload length: tick, count, pressures, load cell; then the capture: present (u8),
    /// edges (u32), the latest edge's age (f64, s) and direction (u8, 1 up), zeros without.
    pub const LEN: usize = 4 + 8 + 24 + 1 + 4 + 8 + 1;

    /// Writes the payload.
    pub fn write(&self, w: &mut Writer<'_>) {
        w.u32(self.tick)
            .i64(self.counts)
            .f64(self.pressures_pa[0])
            .f64(self.pressures_pa[1])
            .f64(self.load_cell_n);
        let c = self.capture.unwrap_or_default();
        w.bool(self.capture.is_some())
            .u32(c.edges)
            .f64(c.latest_age_s)
            .bool(c.latest_up);
    }

    /// Reads the payload.
    pub fn read(payload: &[u8]) -> Option<Self> {
        let mut r = Reader::new(payload);
        let mut frame = Self {
            tick: r.u32()?,
            counts: r.i64()?,
            pressures_pa: [r.f64()?, r.f64()?],
            load_cell_n: r.f64()?,
            capture: None,
        };
        let present = r.bool()?;
        let capture = EdgeCapture {
            edges: r.u32()?,
            latest_age_s: r.f64()?,
            latest_up: r.bool()?,
        };
        frame.capture = present.then_some(capture);
        (r.remaining() == 0).then_some(frame)
    }
}

/// One tick's outputs and what the firmware measured doing it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorFrame {
    /// The tick of the readings these outputs answer.
    pub tick: u32,
    /// Valve voltages, V.
    pub volts: [f64; 2],
    /// The lock valve's pin: engaged.
    pub lock_engaged: bool,
    /// The law is running after this tick.
    pub running: bool,
    /// The latched fault code (0 none).
    pub fault: u8,
    /// Timer counts the tick took on the firmware (see [`Report::timer_hz`]).
    pub cost_counts: u32,
}

impl ActuatorFrame {
    /// Payload length.
    pub const LEN: usize = 4 + 16 + 3 + 4;

    /// Writes the payload.
    pub fn write(&self, w: &mut Writer<'_>) {
        w.u32(self.tick)
            .f64(self.volts[0])
            .f64(self.volts[1])
            .bool(self.lock_engaged)
            .bool(self.running)
            .u8(self.fault)
            .u32(self.cost_counts);
    }

    /// Reads the payload.
    pub fn read(payload: &[u8]) -> Option<Self> {
        let mut r = Reader::new(payload);
        let frame = Self {
            tick: r.u32()?,
            volts: [r.f64()?, r.f64()?],
            lock_engaged: r.bool()?,
            running: r.bool()?,
            fault: r.u8()?,
            cost_counts: r.u32()?,
        };
        (r.remaining() == 0).then_some(frame)
    }
}

/// What the firmware measured on itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Report {
    /// Frequency of the timer the costs are counted in, Hz.
    pub timer_hz: u32,
    /// Ticks run.
    pub ticks: u32,
    /// Sum of the ticks' costs, timer counts.
    pub cost_sum_counts: u64,
    /// The dearest tick, timer counts.
    pub cost_max_counts: u32,
    /// Ticks whose sensor frame arrived after the next period was due.
    pub late_ticks: u32,
    /// Deepest stack use in operation (since the end of start-up), bytes (stack painting).
    pub stack_used_bytes: u32,
    /// Deepest stack use during start-up (building the firmware's state), bytes.
    pub stack_boot_bytes: u32,
    /// Stack reserved, bytes.
    pub stack_size_bytes: u32,
    /// Statics (.data + .bss), bytes.
    pub static_ram_bytes: u32,
    /// Bowler frames answered.
    pub bowler_frames: u32,
    /// Link frames dropped (either link's parser).
    pub link_errors: u32,
}

impl Report {
    /// Writes the payload.
    pub fn write(&self, w: &mut Writer<'_>) {
        w.u32(self.timer_hz)
            .u32(self.ticks)
            .u64(self.cost_sum_counts)
            .u32(self.cost_max_counts)
            .u32(self.late_ticks)
            .u32(self.stack_used_bytes)
            .u32(self.stack_boot_bytes)
            .u32(self.stack_size_bytes)
            .u32(self.static_ram_bytes)
            .u32(self.bowler_frames)
            .u32(self.link_errors);
    }

    /// Reads the payload.
    pub fn read(payload: &[u8]) -> Option<Self> {
        let mut r = Reader::new(payload);
        let report = Self {
            timer_hz: r.u32()?,
            ticks: r.u32()?,
            cost_sum_counts: r.u64()?,
            cost_max_counts: r.u32()?,
            late_ticks: r.u32()?,
            stack_used_bytes: r.u32()?,
            stack_boot_bytes: r.u32()?,
            stack_size_bytes: r.u32()?,
            static_ram_bytes: r.u32()?,
            bowler_frames: r.u32()?,
            link_errors: r.u32()?,
        };
        (r.remaining() == 0).then_some(report)
    }
}

/// The computation a [`BenchRequest`] times.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BenchKind {
    /// The core's law, f64 (as the board runs it).
    LawF64,
    /// The same law through [`crate::numeric`] in f64.
    GenericF64,
    /// The same law through [`crate::numeric`] in f32 (the M4F's FPU).
    GenericF32,
    /// Nothing: the cost of the timing harness, to subtract.
    Empty,
    /// A loop of exactly two instructions per iteration (`subs`, `bne`), `iterations` x 1000
    /// times: checks the timer-count-to-instruction conversion.
    Calibrate,
}

impl BenchKind {
    /// All kinds, in wire order.
    pub const ALL: [BenchKind; 5] = [
        BenchKind::LawF64,
        BenchKind::GenericF64,
        BenchKind::GenericF32,
        BenchKind::Empty,
        BenchKind::Calibrate,
    ];

    /// Its byte.
    pub fn to_byte(self) -> u8 {
        match self {
            BenchKind::LawF64 => 1,
            BenchKind::GenericF64 => 2,
            BenchKind::GenericF32 => 3,
            BenchKind::Empty => 4,
            BenchKind::Calibrate => 5,
        }
    }

    /// The kind of a byte.
    pub fn from_byte(byte: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.to_byte() == byte)
    }
}

/// Plant to firmware: time `iterations` evaluations of one law and signal chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BenchRequest {
    /// What to time.
    pub kind: BenchKind,
    /// The scheme (1 to 3).
    pub scheme: u8,
    /// Evaluations.
    pub iterations: u16,
}

impl BenchRequest {
    /// Writes the payload.
    pub fn write(&self, w: &mut Writer<'_>) {
        w.u8(self.kind.to_byte())
            .u8(self.scheme)
            .u16(self.iterations);
    }

    /// Reads the payload.
    pub fn read(payload: &[u8]) -> Option<Self> {
        let mut r = Reader::new(payload);
        let request = Self {
            kind: BenchKind::from_byte(r.u8()?)?,
            scheme: r.u8()?,
            iterations: r.u16()?,
        };
        (r.remaining() == 0 && (1..=3).contains(&request.scheme)).then_some(request)
    }
}

/// Firmware to plant: what a [`BenchRequest`] cost.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BenchResult {
    /// Timer counts for all the iterations.
    pub counts: u32,
    /// The last force computed, N (so the work cannot be optimized away, and to compare).
    pub force_n: f64,
}

impl BenchResult {
    /// Writes the payload.
    pub fn write(&self, w: &mut Writer<'_>) {
        w.u32(self.counts).f64(self.force_n);
    }

    /// Reads the payload.
    pub fn read(payload: &[u8]) -> Option<Self> {
        let mut r = Reader::new(payload);
        let result = Self {
            counts: r.u32()?,
            force_n: r.f64()?,
        };
        (r.remaining() == 0).then_some(result)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pneubench_core::control::GainPreset;

    fn config() -> BoardConfig {
        let law = SlidingModeLaw::new(
            Scheme::Smc3,
            GainPreset::Table4_1.gains(Scheme::Smc3),
            LawModel::THESIS,
        );
        let mut supervisor = SupervisorConfig::permissive(689_476.0, 0.114, 0.001);
        supervisor.watchdog_ticks = 100;
        supervisor.lock_present = true;
        supervisor.encoder_max_step_counts = -3;
        BoardConfig {
            period_s: 0.001,
            counts_per_m: 2000.0 / 0.0254,
            band_m: 1e-4,
            pm_per_count: 12_700_000,
            rig: RigParameters::THESIS,
            law,
            estimator_alpha: 0.25,
            supervisor,
        }
    }

    #[test]
    fn board_config_round_trips_exactly_and_builds_its_loop() {
        let config = config();
        let mut buf = [0u8; crate::MAX_PAYLOAD];
        let mut w = Writer::new(&mut buf);
        config.write(&mut w);
        let n = w.finish().expect("fits one frame");
        assert_eq!(BoardConfig::read(&buf[..n]), Some(config));
        let board = config.board_loop();
        assert_eq!(board.supervisor.config, config.supervisor);
        assert_eq!(board.law, config.law);
        assert!(matches!(
            board.estimator,
            VelocityEstimator::Filtered { alpha, .. } if alpha == 0.25
        ));
    }

    #[test]
    fn short_long_and_out_of_range_payloads_are_refused() {
        let mut buf = [0u8; crate::MAX_PAYLOAD];
        let mut w = Writer::new(&mut buf);
        config().write(&mut w);
        let n = w.finish().unwrap();
        assert_eq!(BoardConfig::read(&buf[..n - 1]), None, "short");
        assert_eq!(BoardConfig::read(&buf[..n + 1]), None, "a byte left over");
        let mut bad = buf;
        bad[..8].copy_from_slice(&(-1.0f64).to_le_bytes());
        assert_eq!(BoardConfig::read(&bad[..n]), None, "negative period");
        assert_eq!(SensorFrame::read(&[0; SensorFrame::LEN - 1]), None);
        let mut actuators = [0u8; ActuatorFrame::LEN];
        ActuatorFrame::default().write(&mut Writer::new(&mut actuators));
        actuators[20] = 2;
        assert_eq!(ActuatorFrame::read(&actuators), None, "a lock byte of 2");
        let request = [4u8, 9, 1, 0];
        assert_eq!(BenchRequest::read(&request), None, "scheme 9");
    }

    #[test]
    fn tick_frames_round_trip() {
        let mut sensors = SensorFrame {
            tick: 7,
            counts: -12,
            pressures_pa: [1.5, f64::MIN_POSITIVE],
            load_cell_n: -0.25,
            capture: None,
        };
        let mut buf = [0u8; SensorFrame::LEN];
        sensors.write(&mut Writer::new(&mut buf));
        assert_eq!(SensorFrame::read(&buf), Some(sensors));
        sensors.capture = Some(EdgeCapture {
            edges: 3,
            latest_age_s: 4.2e-4,
            latest_up: false,
        });
        sensors.write(&mut Writer::new(&mut buf));
        assert_eq!(SensorFrame::read(&buf), Some(sensors));
        let outputs = ActuatorFrame {
            tick: 7,
            volts: [2.0, 9.75],
            lock_engaged: true,
            running: false,
            fault: 3,
            cost_counts: 4000,
        };
        let mut buf = [0u8; ActuatorFrame::LEN];
        outputs.write(&mut Writer::new(&mut buf));
        assert_eq!(ActuatorFrame::read(&buf), Some(outputs));
    }
}
