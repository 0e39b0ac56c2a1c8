//! The servo board's fixed-period control loop (thesis section 5.1) over device traits.
//!
//! Each tick, in order: read the encoder, the pressure sensors and the load cell; estimate the
//! velocity; evaluate the law on the reference at this tick's time; turn the force into chamber
//! pressures, valve currents and board voltages; write the valve outputs. Time is the tick
//! count times the control period: it comes in as ticks, never from a wall clock, so a late
//! wake-up changes when the outputs are written, never what they are.
//!
//! A tick does no allocation and cannot fail: bad inputs give a zero force and a status flag.

use crate::control::{LawOutput, MeasuredState, SlidingModeLaw};
use crate::estimator::VelocityEstimator;
use crate::signal_chain::SignalChain;
use crate::trajectory::Trajectory;

/// The quadrature encoder.
pub trait Encoder {
    /// The current count. Called once per tick, first.
    fn read_counts(&mut self) -> i64;
}

/// The two chamber pressure sensors.
pub trait PressureSensors {
    /// Chamber 1 and 2 pressures, Pa gauge. Called once per tick, after the encoder.
    fn read_pa(&mut self) -> [f64; 2];
}

/// The load cell between rod and carriage.
pub trait LoadCell {
    /// Force, N. Called once per tick, after the pressure sensors.
    fn read_n(&mut self) -> f64;
}

/// The two analog outputs driving the valves through the voltage-to-current converter.
pub trait ValveOutputs {
    /// Sets both outputs, V (0 to 10). Called once per tick, last; never blocks.
    fn write_volts(&mut self, volts: [f64; 2]);
}

/// The on-off valve of the rod lock.
pub trait LockValve {
    /// Engages (true) or releases the lock. Never blocks; the lock takes time to act.
    fn set_engaged(&mut self, engaged: bool);
}

/// Everything a tick touches.
pub trait Devices: Encoder + PressureSensors + LoadCell + ValveOutputs + LockValve {}
impl<T: Encoder + PressureSensors + LoadCell + ValveOutputs + LockValve> Devices for T {}

/// A monotonic tick source for pacing the loop (the firmware's timer; the emulator's clock).
pub trait Clock {
    /// Control periods elapsed since the clock started.
    fn now_ticks(&self) -> u64;
}

/// Status bits of a [`Sample`].
pub mod status {
    /// The loop is running the law.
    pub const RUNNING: u8 = 1 << 0;
    /// |error| is within the band.
    pub const IN_BAND: u8 = 1 << 1;
    /// The force asked for more than the maximum pressure.
    pub const SATURATED: u8 = 1 << 2;
    /// The lock valve is commanded engaged.
    pub const LOCKED: u8 = 1 << 3;
    /// A fault is latched (outputs in the safe state).
    pub const FAULT: u8 = 1 << 4;
    /// A law input was not finite.
    pub const INVALID_INPUT: u8 = 1 << 5;
}

/// What one tick read and wrote.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Tick number since the start.
    pub tick: u64,
    /// Time of the tick, s.
    pub t_s: f64,
    /// Encoder count.
    pub encoder_counts: i64,
    /// Position from the count, m.
    pub position_m: f64,
    /// Estimated velocity, m/s.
    pub velocity_mps: f64,
    /// Reference position, m.
    pub reference_m: f64,
    /// Reference velocity, m/s.
    pub reference_velocity_mps: f64,
    /// Chamber pressures read, Pa.
    pub pressures_pa: [f64; 2],
    /// Load cell, N.
    pub load_cell_n: f64,
    /// Law output.
    pub law: LawOutput,
    /// Commanded chamber pressures, Pa.
    pub commanded_pa: [f64; 2],
    /// Valve output voltages, V.
    pub valve_volts: [f64; 2],
    /// [`status`] bits.
    pub status: u8,
}

/// The loop's settings and state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardLoop {
    /// The law.
    pub law: SlidingModeLaw,
    /// Its velocity estimator (reset at start).
    pub estimator: VelocityEstimator,
    /// The signal chain of the rig.
    pub chain: SignalChain,
    /// Control period, s.
    pub period_s: f64,
    /// Encoder counts per metre (0: the encoder reports micrometres).
    pub counts_per_m: f64,
    /// Band of the IN_BAND bit, m.
    pub band_m: f64,
    running: bool,
    lock_engaged: bool,
    fault: bool,
    tick: u64,
}

impl BoardLoop {
    /// A stopped loop.
    pub fn new(
        law: SlidingModeLaw,
        estimator: VelocityEstimator,
        chain: SignalChain,
        period_s: f64,
        counts_per_m: f64,
    ) -> Self {
        Self {
            law,
            estimator,
            chain,
            period_s,
            counts_per_m,
            band_m: 1e-4,
            running: false,
            lock_engaged: false,
            fault: false,
            tick: 0,
        }
    }

    /// Starts the law from tick 0 with a fresh velocity estimate.
    pub fn start(&mut self) {
        self.estimator.reset();
        self.tick = 0;
        self.running = true;
    }

    /// Stops the law; the valves vent from the next tick.
    pub fn stop(&mut self) {
        self.running = false;
    }

    /// Latches a fault: valves vented, lock engaged, until [`BoardLoop::clear_fault`].
    pub fn latch_fault(&mut self) {
        self.fault = true;
        self.running = false;
        self.lock_engaged = true;
    }

    /// Clears a latched fault (the lock stays as it is).
    pub fn clear_fault(&mut self) {
        self.fault = false;
    }

    /// Commands the lock.
    pub fn set_lock(&mut self, engaged: bool) {
        self.lock_engaged = engaged;
    }

    /// Whether the law is running.
    pub fn is_running(&self) -> bool {
        self.running
    }

    /// Whether a fault is latched.
    pub fn has_fault(&self) -> bool {
        self.fault
    }

    /// Ticks since the start.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// Position of an encoder count, m.
    pub fn counts_to_m(&self, counts: i64) -> f64 {
        if self.counts_per_m > 0.0 {
            counts as f64 / self.counts_per_m
        } else {
            counts as f64 * 1e-6
        }
    }

    /// One control period: read, compute, write. Returns what it did.
    pub fn tick<D: Devices>(&mut self, trajectory: &Trajectory<'_>, devices: &mut D) -> Sample {
        let encoder_counts = devices.read_counts();
        let pressures_pa = devices.read_pa();
        let load_cell_n = devices.read_n();
        let position_m = self.counts_to_m(encoder_counts);
        let t_s = self.tick as f64 * self.period_s;
        let velocity_mps = self.estimator.update(position_m);
        let reference = trajectory.sample(t_s);
        let mut status = 0;
        let (law, wanted) = if self.running && !self.fault {
            status |= status::RUNNING;
            let law = self.law.update(
                &reference,
                &MeasuredState {
                    position_m,
                    velocity_mps,
                },
            );
            if law.invalid_input {
                status |= status::INVALID_INPUT;
            }
            (law, self.chain.force_to_pressures(law.force_n))
        } else {
            (LawOutput::default(), Default::default())
        };
        if wanted.saturated {
            status |= status::SATURATED;
        }
        if libm::fabs(reference.position_m - position_m) <= self.band_m {
            status |= status::IN_BAND;
        }
        if self.fault {
            status |= status::FAULT;
        }
        if self.lock_engaged {
            status |= status::LOCKED;
        }
        let commanded_pa = [wanted.chamber1_pa, wanted.chamber2_pa];
        let valve_volts = [
            self.chain.pressure_to_voltage_v(commanded_pa[0]),
            self.chain.pressure_to_voltage_v(commanded_pa[1]),
        ];
        devices.set_engaged(self.lock_engaged);
        devices.write_volts(valve_volts);
        let sample = Sample {
            tick: self.tick,
            t_s,
            encoder_counts,
            position_m,
            velocity_mps,
            reference_m: reference.position_m,
            reference_velocity_mps: reference.velocity_mps,
            pressures_pa,
            load_cell_n,
            law,
            commanded_pa,
            valve_volts,
            status,
        };
        self.tick += 1;
        sample
    }
}
