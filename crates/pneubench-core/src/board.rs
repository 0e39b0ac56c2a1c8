//! The servo board's fixed-period control loop (thesis section 5.1) over device traits.
//!
//! Each tick, in order: read the encoder, the pressure sensors and the load cell; estimate the
//! velocity; evaluate the law on the reference at this tick's time; turn the force into chamber
//! pressures, valve currents and board voltages; write the valve outputs. Time is the tick
//! count times the control period: it comes in as ticks, never from a wall clock, so a late
//! wake-up changes when the outputs are written, never what they are.
//!
//! A tick does no allocation and cannot fail: bad inputs give a zero force and a status flag.
//!
//! A scheme that predicts ([`crate::control::Scheme::predicts`]) is fed the state its
//! [`Predictor`] predicts one dead time ahead, against the reference one dead time ahead; every
//! tick the force the board actually commanded (the pressures written, `P1 A1 - P2 A2`) goes
//! into the predictor's queue, whatever the scheme. A linear baseline
//! ([`crate::control::Scheme::is_linear`]) is evaluated by the loop's [`LinearController`],
//! which keeps its integral and acceleration estimate across ticks. The discrete-time scheme
//! ([`crate::control::Scheme::is_discrete`]) takes the predictor's full state (position,
//! velocity and the valve's force one dead time ahead) into [`crate::discrete::update`].
//!
//! Both predicting schemes read the reference through the predictor's preview
//! ([`Predictor::preview_s`]): its mean over a window about the time one dead time ahead, the
//! predictor scheme's acceleration feedforward a valve lag further.
//!
//! The velocity estimator ([`VelocityEstimator`]) gives the thesis's schemes and the linear
//! baselines their velocity. Under the difference and the filtered difference the predicting
//! schemes keep the predictor's own two-state observer; under Levant's differentiator the
//! predictor starts each tick from the differentiator's position and velocity; under the
//! observer the predictor's observer runs extended with a disturbance state at the
//! estimator's bandwidth, and its velocity is what the other schemes get too. Under edge
//! timing the loop reads the encoder's capture ([`Encoder::read_edge_capture`]) and the
//! predictor starts each tick from the edge-timing position and velocity, as from the
//! differentiator's.

use crate::bias::BiasPressure;
use crate::control::{LawModel, LawOutput, MeasuredState, SlidingModeLaw};
use crate::dead_time_estimate::DeadTimeEstimate;
pub use crate::edge_timing::EdgeCapture;
use crate::estimator::VelocityEstimator;
use crate::law_memo::LawMemo;
use crate::linear::{LinearController, LinearGains};
use crate::predictor::Predictor;
use crate::pressure_loop::PressureLoop;
use crate::signal_chain::SignalChain;
use crate::supervisor::{FaultCode, Inputs, Supervisor, SupervisorConfig};
use crate::trajectory::Trajectory;

/// The quadrature encoder.
pub trait Encoder {
    /// The current count. Called once per tick, first.
    fn read_counts(&mut self) -> i64;

    /// What the decoder's capture timer latched since the previous tick: the number of count
    /// edges, the latest one's direction and its age at this read ([`EdgeCapture`]). `None`
    /// (the default): no capture timer. Called once per tick, right after
    /// [`Encoder::read_counts`], and only under the edge-timing estimator
    /// ([`VelocityEstimator::EdgeTiming`]).
    fn read_edge_capture(&mut self) -> Option<EdgeCapture> {
        None
    }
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
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// The latched fault.
    pub fault: FaultCode,
}

impl Default for Sample {
    fn default() -> Self {
        Self {
            tick: 0,
            t_s: 0.0,
            encoder_counts: 0,
            position_m: 0.0,
            velocity_mps: 0.0,
            reference_m: 0.0,
            reference_velocity_mps: 0.0,
            pressures_pa: [0.0; 2],
            load_cell_n: 0.0,
            law: LawOutput::default(),
            commanded_pa: [0.0; 2],
            valve_volts: [0.0; 2],
            status: 0,
            fault: FaultCode::None,
        }
    }
}

/// `config` for a control period of `period_s`: every duration kept in ticks converted to
/// the new period (rounded, at least one tick where it was at least one, the valve dead time
/// at most 127). The largest plausible encoder step stays per period, as the config states it.
pub fn rescaled(config: &SupervisorConfig, period_s: f64) -> SupervisorConfig {
    let ratio = config.period_s / period_s;
    let ticks = |n: u32| {
        let scaled = libm::round(f64::from(n) * ratio).min(f64::from(u32::MAX)) as u32;
        if n > 0 { scaled.max(1) } else { 0 }
    };
    let mut c = *config;
    c.period_s = period_s;
    c.watchdog_ticks = ticks(config.watchdog_ticks);
    c.encoder_lost_ticks = ticks(config.encoder_lost_ticks);
    c.sensor_window_ticks = ticks(config.sensor_window_ticks);
    c.pressure_residual_ticks = ticks(config.pressure_residual_ticks);
    c.valve_dead_time_ticks = ticks(config.valve_dead_time_ticks).min(127);
    c.valve_vent_dead_time_ticks = ticks(config.valve_vent_dead_time_ticks);
    c.settle_window_ticks = ticks(config.settle_window_ticks);
    c.lock_engage_ticks = ticks(config.lock_engage_ticks);
    c.lock_release_ticks = ticks(config.lock_release_ticks);
    c
}

/// The in-position hold's state ([`crate::move_profile`], "The hold").
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Hold {
    counts: i64,
    still_ticks: u64,
    /// The held force, N, and the reference it was taken at, m.
    held: Option<(f64, f64)>,
}

impl Hold {
    /// This tick's law output: the law's, or the held force in its place (for a profile that
    /// [`crate::move_profile::MoveProfile::holds`]).
    #[allow(clippy::too_many_arguments)]
    fn apply(
        &mut self,
        law: LawOutput,
        profile: &crate::move_profile::MoveProfile,
        counts: i64,
        position_m: f64,
        reference: &crate::trajectory::ReferenceState,
        ahead: &crate::trajectory::ReferenceState,
        measured_n: f64,
        static_n: f64,
        period_s: f64,
    ) -> LawOutput {
        if counts == self.counts {
            self.still_ticks = self.still_ticks.saturating_add(1);
        } else {
            self.counts = counts;
            self.still_ticks = 0;
            self.held = None;
        }
        // A nanometre of slack: a count's position, a multiple of 12.7 um, is not exact in
        // binary.
        let band = profile.hold_band_m + 1e-9;
        let near = libm::fabs(reference.position_m - position_m) <= band;
        // At rest now and as far ahead as the law looks (a move the law already sees coming
        // lets the hold go).
        let resting = reference.velocity_mps == 0.0
            && ahead.velocity_mps == 0.0
            && libm::fabs(ahead.position_m - reference.position_m) <= band;
        if let Some((_, at_m)) = self.held
            && (!near || !resting || libm::fabs(reference.position_m - at_m) > band)
        {
            self.held = None;
        }
        let still = self.still_ticks as f64 * period_s >= profile.hold_s;
        if self.held.is_none() && near && resting && still && measured_n.is_finite() {
            // Half the law's static friction back from the push toward the target: a piston
            // stuck at the edge of breaking free is held from the middle of its static band.
            let error = reference.position_m - position_m;
            let back = crate::control::sign(error) * 0.5 * static_n;
            self.held = Some((measured_n - back, reference.position_m));
        }
        match self.held {
            Some((force_n, _)) => LawOutput { force_n, ..law },
            None => law,
        }
    }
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
    /// The safety supervisor.
    pub supervisor: Supervisor,
    /// The predictor of a scheme that predicts (reset at start). Default: the thesis's valve
    /// (20 ms lag, 30 ms dead time) at the loop's period.
    pub predictor: Predictor,
    /// The linear baselines' gains and state (PID, PVA; reset at start). Default:
    /// [`LinearGains::DEFAULT`] at the loop's period.
    pub linear: LinearController,
    /// The bias-pressure mapping of the law's force ([`crate::bias`]); `None` (the default):
    /// one chamber driven, the other vented ([`SignalChain::force_to_pressures`]).
    pub bias: Option<BiasPressure>,
    /// The cascaded pressure loop under the law's chamber commands ([`crate::pressure_loop`]);
    /// `None` (the default): the commands go to the valves as the law's mapping gives them.
    /// Its sums are reset at start.
    pub pressure_loop: Option<PressureLoop>,
    /// The on-line dead-time estimate of the predicting schemes ([`crate::dead_time_estimate`];
    /// default off; reset at start).
    pub dead_time: DeadTimeEstimate,
    dead_time_rho: f64,
    hold: Hold,
    running: bool,
    starting: bool,
    lock_engaged: bool,
    tick: u64,
    open_loop_pa: Option<[f64; 2]>,
    memo: LawMemo,
}

impl BoardLoop {
    /// A stopped loop with a supervisor that only clamps pressures (see
    /// [`SupervisorConfig::permissive`]); replace `supervisor` for more.
    pub fn new(
        law: SlidingModeLaw,
        estimator: VelocityEstimator,
        chain: SignalChain,
        period_s: f64,
        counts_per_m: f64,
    ) -> Self {
        let supervisor = Supervisor::new(SupervisorConfig::permissive(
            chain.max_pressure_pa(),
            f64::INFINITY,
            period_s,
        ));
        Self {
            law,
            estimator,
            chain,
            period_s,
            counts_per_m,
            band_m: 1e-4,
            supervisor,
            predictor: Predictor::new(0.02, 0.03, period_s),
            linear: LinearController::new(LinearGains::DEFAULT, period_s),
            bias: None,
            pressure_loop: None,
            dead_time: DeadTimeEstimate::default(),
            dead_time_rho: 0.0,
            hold: Hold::default(),
            running: false,
            starting: false,
            lock_engaged: false,
            tick: 0,
            open_loop_pa: None,
            memo: LawMemo::new(),
        }
    }

    /// Changes the control period while stopped (a no-op while running): the supervisor's
    /// durations, kept in ticks, are converted to the new period (see [`rescaled`]) and its
    /// state restarted, the latched fault kept. The velocity estimator keeps its own period:
    /// set it again for the new rate.
    pub fn set_period_s(&mut self, period_s: f64) {
        if self.running || !(period_s.is_finite() && period_s > 0.0) {
            return;
        }
        self.period_s = period_s;
        self.sync_period();
    }

    /// Brings the supervisor to `period_s` after the field was changed directly (as the
    /// firmware's `rate` does); nothing when they agree.
    pub fn sync_period(&mut self) {
        let config = self.supervisor.config;
        if config.period_s == self.period_s {
            return;
        }
        let fault = self.supervisor.fault();
        self.supervisor = Supervisor::new(rescaled(&config, self.period_s));
        self.supervisor.latch(fault);
        // The predictor keeps its valve model in seconds and its queue in periods.
        let old = self.predictor;
        self.predictor =
            Predictor::new(old.valve_time_constant_s, old.dead_time_s(), self.period_s);
        self.predictor.observer_bandwidth_rad_s = old.observer_bandwidth_rad_s;
        self.predictor.static_friction_n = old.static_friction_n;
        self.predictor.preview_s = old.preview_s;
        self.predictor.extended = old.extended;
        self.predictor.move_profile = old.move_profile;
        self.predictor.measured_force = old.measured_force;
        // The estimates keep their windows, ranges and memories in seconds.
        self.predictor.mass = old.mass.at_period(old.period_s, self.period_s);
        self.dead_time = self.dead_time.at_period(old.period_s, self.period_s);
        self.linear = LinearController::new(self.linear.gains, self.period_s);
    }

    /// Starts the law from tick 0 with a fresh velocity estimate.
    pub fn start(&mut self) {
        self.estimator.reset();
        self.predictor.reset();
        self.dead_time.reset();
        self.dead_time.vent_pa = self.supervisor.config.valve_vent_pressure_pa;
        self.dead_time_rho =
            crate::predictor::lag_rho(self.period_s, self.predictor.valve_time_constant_s);
        self.linear.reset();
        if let Some(l) = self.pressure_loop.as_mut() {
            l.reset();
        }
        self.hold = Hold::default();
        self.tick = 0;
        self.running = true;
        self.starting = true;
    }

    /// Stops the law (or the open-loop command); the valves vent from the next tick.
    pub fn stop(&mut self) {
        self.running = false;
        self.open_loop_pa = None;
        self.supervisor.set_open_loop(false);
    }

    /// Clears the run state, as at power-up: stopped, tick 0, a fresh velocity estimate, the
    /// lock command released, and a fresh supervisor (its encoder history and lock state
    /// forgotten: the rig is about to be put back to its initial state) on the same limits.
    /// Settings (law, estimator kind, chain, period, supervisor limits) are kept. A latched
    /// fault is the caller's to refuse: this clears it with the rest.
    pub fn reset(&mut self) {
        self.stop();
        self.supervisor = Supervisor::new(self.supervisor.config);
        self.estimator.reset();
        self.predictor.reset();
        self.dead_time.reset();
        self.linear.reset();
        self.tick = 0;
        self.starting = false;
        self.lock_engaged = false;
    }

    /// Starts open-loop operation from tick 0: the chambers get `pressures_pa` (clamped by the
    /// supervisor) instead of the law's output, for identification experiments. The
    /// supervisor's checks stay on, but for the lock on settle, the overshoot guard and the
    /// lost-encoder check (a held piston under pressure is the point of some experiments).
    pub fn start_open_loop(&mut self, pressures_pa: [f64; 2]) {
        self.start();
        self.open_loop_pa = Some(pressures_pa);
        self.supervisor.set_open_loop(true);
    }

    /// Changes the open-loop command (no effect unless open loop is running).
    pub fn set_open_loop_pa(&mut self, pressures_pa: [f64; 2]) {
        if self.open_loop_pa.is_some() {
            self.open_loop_pa = Some(pressures_pa);
        }
    }

    /// Latches a fault: valves vented, lock engaged, until [`BoardLoop::clear_fault`].
    pub fn latch_fault(&mut self, code: FaultCode) {
        self.supervisor.latch(code);
        self.running = false;
    }

    /// Clears a latched fault (the lock stays engaged until the next move).
    pub fn clear_fault(&mut self) {
        self.supervisor.clear();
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
        self.supervisor.fault() != FaultCode::None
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

    /// This tick's velocity estimate, m/s, and whether the estimator has set the predictor's
    /// state now (the observer and the differentiator; the predictor's own two-state observer
    /// otherwise, in [`Predictor::predict`]).
    fn estimate(&mut self, position_m: f64, capture: Option<EdgeCapture>) -> (f64, bool) {
        let count_m = self.counts_to_m(1);
        match &mut self.estimator {
            VelocityEstimator::EdgeTiming(e) => {
                self.predictor.extended = false;
                let e = e.update(position_m, count_m, capture);
                self.predictor.set_estimate(&e);
                (e.velocity_mps, true)
            }
            VelocityEstimator::Observer {
                bandwidth_rad_s, ..
            } => {
                self.predictor.extended = true;
                self.predictor.observer_bandwidth_rad_s = *bandwidth_rad_s;
                let e = self.predictor.observe(position_m, &self.law.model);
                (e.velocity_mps, true)
            }
            VelocityEstimator::Levant(d) => {
                self.predictor.extended = false;
                let e = d.update(position_m);
                self.predictor.set_estimate(&e);
                (e.velocity_mps, true)
            }
            other => {
                self.predictor.extended = false;
                (other.update(position_m), false)
            }
        }
    }

    /// The model the law and its predictor use: the law's, with the on-line mass estimate's
    /// mass and friction where they are on ([`Predictor::mass`]).
    fn law_model(&self) -> LawModel {
        LawModel {
            mass_kg: self.predictor.mass.mass_kg(self.law.model.mass_kg),
            coulomb_friction_n: self
                .predictor
                .mass
                .coulomb_friction_n(self.law.model.coulomb_friction_n),
            viscous_friction_ns_per_m: self
                .predictor
                .mass
                .viscous_friction_ns_per_m(self.law.model.viscous_friction_ns_per_m),
        }
    }

    /// One control period: read, compute, write. Returns what it did.
    pub fn tick<D: Devices>(&mut self, trajectory: &Trajectory<'_>, devices: &mut D) -> Sample {
        let encoder_counts = devices.read_counts();
        let capture = match self.estimator {
            VelocityEstimator::EdgeTiming(_) => devices.read_edge_capture(),
            _ => None,
        };
        let pressures_pa = devices.read_pa();
        let pressure_force_n = self
            .chain
            .pressure_force_n(pressures_pa[0], pressures_pa[1]);
        let load_cell_n = devices.read_n();
        let position_m = self.counts_to_m(encoder_counts);
        let t_s = self.tick as f64 * self.period_s;
        let (velocity_mps, estimated) = self.estimate(position_m, capture);
        // The predictor starts from the estimator's state where it gave one.
        let estimated = estimated && position_m.is_finite();
        let reference = trajectory.sample(t_s);
        if self.starting {
            self.supervisor.start(position_m, encoder_counts);
            self.starting = false;
        }
        let mut status = 0;
        let closed_loop = self.running && self.open_loop_pa.is_none();
        if closed_loop && self.law.scheme.predicts() && self.dead_time.enabled {
            self.dead_time.measure(
                pressure_force_n,
                pressures_pa,
                self.predictor.dead_time_ticks,
            );
            self.predictor
                .set_estimated_dead_time(self.dead_time.ticks());
        }
        let law = if closed_loop {
            if self.law.scheme.is_discrete() {
                // The mass the law moves: its model's, or the on-line estimate.
                self.predictor.mass.update(
                    position_m,
                    pressure_force_n,
                    velocity_mps,
                    &self.law.model,
                    self.period_s,
                );
                let tau = self.predictor.valve_time_constant_s;
                let reaction = libm::round(
                    self.predictor.dead_time_s() / self.period_s + 2.0 * tau / self.period_s,
                ) as usize;
                self.predictor.mass.rest(
                    encoder_counts,
                    libm::fabs(reference.position_m - position_m) > self.band_m,
                    reaction,
                    self.period_s,
                );
                // Held still for longer than the observer's speed allows: at rest.
                let count_m = if self.counts_per_m > 0.0 {
                    1.0 / self.counts_per_m
                } else {
                    1e-6
                };
                let still_s = self.predictor.mass.rest_ticks() as f64 * self.period_s;
                if still_s * libm::fabs(self.predictor.velocity_mps()) > 2.0 * count_m {
                    self.predictor.settle(position_m);
                }
                let model = self.law_model();
                if self.predictor.measured_force {
                    self.predictor.set_force(pressure_force_n);
                }
                let predicted = if estimated {
                    self.predictor.hold_static();
                    self.predictor.roll_state(&model)
                } else {
                    self.predictor.predict_state(position_m, &model)
                };
                let ahead = t_s + self.predictor.dead_time_s();
                crate::discrete::update(
                    &self.law.gains,
                    &model,
                    &crate::discrete::DiscreteDesign {
                        valve_time_constant_s: self.predictor.valve_time_constant_s,
                        period_s: self.period_s,
                        static_friction_n: self.predictor.static_friction_in_use_n(),
                    },
                    &predicted,
                    &self.predictor.reference(trajectory, ahead),
                    &self.predictor.reference(trajectory, ahead + self.period_s),
                )
            } else if self.law.scheme.predicts() {
                let predicted = if estimated {
                    self.predictor.roll(&self.law.model)
                } else {
                    self.predictor.predict(position_m, &self.law.model)
                };
                let ahead = self.predictor.previewed(trajectory, t_s);
                self.memo.update(&self.law, &ahead, &predicted)
            } else if self.law.scheme.is_linear() {
                self.linear.update(
                    self.law.scheme,
                    &self.law.model,
                    self.law.gains.lambda,
                    &reference,
                    &MeasuredState {
                        position_m,
                        velocity_mps,
                    },
                )
            } else {
                self.memo.update(
                    &self.law,
                    &reference,
                    &MeasuredState {
                        position_m,
                        velocity_mps,
                    },
                )
            }
        } else {
            LawOutput::default()
        };
        let law = if closed_loop && self.predictor.move_profile.holds() {
            // The reference as far ahead as a predicting law reads it, and a period more.
            let ahead = trajectory.sample(
                t_s + self.predictor.dead_time_s() + self.predictor.preview_s + self.period_s,
            );
            self.hold.apply(
                law,
                &self.predictor.move_profile,
                encoder_counts,
                position_m,
                &reference,
                &ahead,
                pressure_force_n,
                self.predictor.static_friction_in_use_n(),
                self.period_s,
            )
        } else {
            law
        };
        let verdict = self.supervisor.tick(
            &Inputs {
                counts: encoder_counts,
                position_m,
                velocity_mps,
                reference_m: reference.position_m,
                pressures_pa,
                load_cell_n,
                force_n: law.force_n,
                pressure_force_n,
            },
            self.running,
        );
        if verdict.fault != FaultCode::None {
            self.running = false;
        }
        let (law, wanted) = if verdict.drive {
            status |= status::RUNNING;
            if law.invalid_input {
                status |= status::INVALID_INPUT;
            }
            match self.open_loop_pa {
                Some([p1, p2]) => (
                    law,
                    crate::signal_chain::ChamberCommand {
                        chamber1_pa: p1,
                        chamber2_pa: p2,
                        saturated: false,
                    },
                ),
                None => (
                    law,
                    match self.bias {
                        Some(bias) => bias.pressures(&self.chain, law.force_n),
                        None => self.chain.force_to_pressures(law.force_n),
                    },
                ),
            }
        } else {
            if self.running {
                status |= status::RUNNING;
            }
            (
                LawOutput {
                    force_n: 0.0,
                    ..law
                },
                Default::default(),
            )
        };
        // The inner pressure loop corrects the law's chamber commands (not an open-loop
        // command's, nor the vented ones of a stopped or faulted loop).
        let wanted = match self.pressure_loop.as_mut() {
            Some(l) if verdict.drive && self.open_loop_pa.is_none() => {
                let [chamber1_pa, chamber2_pa] = l.command(
                    [wanted.chamber1_pa, wanted.chamber2_pa],
                    pressures_pa,
                    self.period_s,
                    self.supervisor.config.max_pressure_pa,
                );
                crate::signal_chain::ChamberCommand {
                    chamber1_pa,
                    chamber2_pa,
                    ..wanted
                }
            }
            _ => wanted,
        };
        if wanted.saturated {
            status |= status::SATURATED;
        }
        if libm::fabs(reference.position_m - position_m) <= self.band_m {
            status |= status::IN_BAND;
        }
        if verdict.fault != FaultCode::None {
            status |= status::FAULT;
        }
        let lock = verdict.lock_engaged || self.lock_engaged;
        if lock {
            status |= status::LOCKED;
        }
        let commanded_pa = [
            self.supervisor.clamp_pa(wanted.chamber1_pa),
            self.supervisor.clamp_pa(wanted.chamber2_pa),
        ];
        self.supervisor.commanded(commanded_pa);
        let model = self.law_model();
        let commanded_n = self
            .chain
            .pressure_force_n(commanded_pa[0], commanded_pa[1]);
        self.predictor.push(commanded_n, &model);
        if closed_loop && self.law.scheme.predicts() {
            self.dead_time
                .command(commanded_n, commanded_pa, self.dead_time_rho);
        }
        let valve_volts = [
            self.chain.pressure_to_voltage_v(commanded_pa[0]),
            self.chain.pressure_to_voltage_v(commanded_pa[1]),
        ];
        devices.set_engaged(lock);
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
            fault: verdict.fault,
        };
        self.tick += 1;
        sample
    }
}
