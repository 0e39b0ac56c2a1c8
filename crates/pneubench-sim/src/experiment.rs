//! A validated experiment and its closed loop.
//!
//! Each control period `T = 1 / control_rate_hz` is split into `integrator_substeps` plant
//! steps. At the start of period k (t_k = k T) the sensors are read and one trace row is
//! written. Then:
//!
//! - `sampled`: the law runs once on the encoder position and the estimated velocity, its
//!   force goes through the signal chain (force, chamber pressure, valve current, board
//!   voltage, back to the pressure each valve regulates to) and is held for the whole period
//!   (zero-order hold), as the servo board does (thesis section 5.1);
//! - `continuous`: the law runs at every integrator step on the true position and velocity,
//!   as the thesis's Matlab simulation of the continuous law did (section 4.6).

use crate::config::{
    Config, ConfigError, ContinuousIntegratorName, ControlMode, FaultConfig, FaultName,
    PlantConfig, ValveKind,
};
use crate::trace::{Trace, TraceRow};
use pneubench_core::board::BoardLoop;
use pneubench_core::control::{LawOutput, SlidingModeGains, SlidingModeLaw};
use pneubench_core::signal_chain::{LinearSensor, SignalChain};
use pneubench_core::supervisor::{Supervisor, SupervisorConfig};
use pneubench_core::{MeasuredState, RigParameters, Trajectory, VelocityEstimator};
use pneubench_experiment::Resolved;
pub use pneubench_experiment::config::MAX_ROWS;
pub use pneubench_experiment::metrics::MetricSettings;
pub use pneubench_experiment::trajectory::OwnedTrajectory;
use pneubench_plant::{
    ChamberParameters, FrictionParameters, IdleChamber, Plant, PlantParameters, SensorParameters,
    SimulatedRig, ValveParameters,
};
use pneubench_plant::{Fault, FaultKind, LockParameters, PlantIntegrator};

/// A validated experiment, ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// The rig.
    pub plant: PlantParameters,
    /// The law.
    pub law: SlidingModeLaw,
    /// Velocity estimator (sampled mode).
    pub estimator: VelocityEstimator,
    /// The predictor scheme's observer and state predictor (sampled mode).
    pub predictor: pneubench_core::predictor::Predictor,
    /// The linear baselines' gains and state (sampled mode).
    pub linear: pneubench_core::linear::LinearController,
    /// The bias-pressure mapping of the law's force (sampled mode; `None`: one chamber
    /// vented).
    pub bias: Option<pneubench_core::bias::BiasPressure>,
    /// The cascaded pressure loop under the law's chamber commands (sampled mode; `None`:
    /// none).
    pub pressure_loop: Option<pneubench_core::pressure_loop::PressureLoop>,
    /// The predicting schemes' on-line dead-time estimate (sampled mode; default off).
    pub dead_time: pneubench_core::dead_time_estimate::DeadTimeEstimate,
    /// The tracking function.
    pub trajectory: OwnedTrajectory,
    /// Start position, m.
    pub initial_position_m: f64,
    /// Execution mode.
    pub mode: ControlMode,
    /// Control period, s.
    pub period_s: f64,
    /// Number of control periods.
    pub periods: u64,
    /// Integrator steps per period.
    pub substeps: u32,
    /// How the plant is advanced between ticks in sampled mode.
    pub plant_integrator: PlantIntegrator,
    /// Continuous mode's integrator and its tolerance ([`crate::rosenbrock`],
    /// [`crate::rosenbrock_lag`]).
    pub continuous: (ContinuousIntegratorName, f64),
    /// Sensor-noise seed.
    pub seed: u64,
    /// Metric settings.
    pub metrics: MetricSettings,
    /// The supervisor's settings.
    pub supervisor: SupervisorConfig,
    /// Faults injected into the rig.
    pub faults: Vec<Fault>,
}

/// The gains of a preset for a scheme.
pub fn preset_gains(
    preset: crate::config::GainPreset,
    scheme: crate::config::Scheme,
) -> SlidingModeGains {
    preset.gains(scheme)
}

/// The simulated rig's parameters of a validated `[plant]` and `[lock]`.
/// (the lines, `line_length_m`, folded into the valve and chamber values:
/// [`PlantConfig::with_lines_folded`]).
pub fn plant_parameters(p: &PlantConfig, lock: &crate::config::LockConfig) -> PlantParameters {
    let folded = p.with_lines_folded();
    let p = &folded;
    let rig = RigParameters {
        bore_diameter_m: p.bore_diameter_m,
        rod_diameter_m: p.rod_diameter_m,
        stroke_m: p.stroke_m,
        max_pressure_pa: p.max_pressure_pa,
    };
    PlantParameters {
        rig,
        moving_mass_kg: p.moving_mass_kg,
        added_mass_kg: p.added_mass_kg,
        friction: FrictionParameters {
            viscous_forward_ns_per_m: p.viscous_friction_ns_per_m,
            viscous_backward_ns_per_m: p.viscous_backward_ns_per_m(),
            coulomb_forward_n: p.coulomb_friction_n,
            coulomb_backward_n: p.coulomb_backward_n(),
            static_forward_n: p.static_friction_n,
            static_backward_n: p.static_backward_n(),
            back_cap_extra_n: p.back_cap_extra_friction_n,
            back_cap_zone_m: p.back_cap_zone_m,
            position_slope_n_per_m: p.friction_grade_n_per_m(),
        },
        damper_ns_per_m: p.damper_ns_per_m,
        spring_force_n: p.spring_force_n,
        end_stop_stiffness_n_per_m: p.end_stop_stiffness_n_per_m,
        end_stop_damping_ns_per_m: p.end_stop_damping_ns_per_m,
        valve: ValveParameters {
            kind: p.valve,
            gain: p.valve_gain,
            time_constant_s: p.valve_time_constant_s,
            dead_time_s: p.valve_dead_time_s,
            max_pressure_pa: p.max_pressure_pa,
            exhaust_time_constant_s: p.exhaust_time_constant_s(),
            vent_pressure_pa: p.vent_pressure_pa(),
            line_delay_s: p.line_delay_s(),
        },
        chambers: ChamberParameters {
            idle: if p.trapped() {
                IdleChamber::Trapped
            } else {
                IdleChamber::Vented
            },
            dead_volume_m3: p.dead_volume_m3(),
            polytropic_index: p.polytropic(),
            orifice: p.orifice_chambers().then(|| {
                pneubench_plant::OrificeParameters::richer_hurmuzlu(
                    p.orifice_fill_area(),
                    p.orifice_exhaust_area(),
                    p.orifice_supply_pa(),
                    p.orifice_band_pa(),
                )
            }),
        },
        sensors: SensorParameters {
            encoder_counts_per_m: p.encoder_counts_per_inch / 0.0254,
            encoder_edge_timer_hz: p.encoder_edge_timer_hz,
            pressure_sensor: LinearSensor {
                range: p.pressure_sensor_range_pa,
                full_scale_v: p.pressure_sensor_full_scale_v,
                bipolar: false,
            },
            pressure_noise_pa: p.pressure_sensor_noise_pa,
            load_cell: LinearSensor {
                range: p.load_cell_range_n,
                full_scale_v: p.load_cell_full_scale_v,
                bipolar: true,
            },
            load_cell_noise_n: p.load_cell_noise_n,
            adc_bits: p.adc_bits,
        },
        lock: lock.present.then_some(LockParameters {
            holding_force_n: lock.holding_force_n,
            engage_delay_s: lock.engage_delay_s,
            release_delay_s: lock.release_delay_s,
        }),
    }
}

/// The rig fault of a validated `[[faults]]` entry.
pub fn fault(f: &FaultConfig) -> Fault {
    let chamber = f.chamber();
    let kind = match f.kind {
        FaultName::EncoderJump => FaultKind::EncoderJump {
            counts: f.counts.unwrap_or(500),
        },
        FaultName::EncoderLost => FaultKind::EncoderLost,
        FaultName::PressureSensorDisconnected => FaultKind::PressureSensorDisconnected { chamber },
        FaultName::LoadCellSaturated => FaultKind::LoadCellSaturated,
        FaultName::ExternalForce => FaultKind::ExternalForce {
            force_n: f.force_n.unwrap_or(0.0),
        },
        FaultName::SupplyLoss => FaultKind::SupplyLoss {
            supply_pa: f.supply_pa.unwrap_or(0.0),
        },
        FaultName::StuckValve => FaultKind::StuckValve { chamber },
        FaultName::HostSilent => FaultKind::HostSilent,
    };
    Fault {
        kind,
        start_s: f.start_s,
    }
}

/// The plant integrator of `[run]` (of a validated config).
fn plant_integrator(r: &pneubench_experiment::config::RunConfig) -> PlantIntegrator {
    use pneubench_experiment::config::PlantIntegratorName;
    let tolerance = r.integrator_tolerance;
    match r.plant_integrator {
        PlantIntegratorName::Exact => PlantIntegrator::Exact { tolerance },
        PlantIntegratorName::Adaptive => PlantIntegrator::Adaptive { tolerance },
        PlantIntegratorName::FixedStep => PlantIntegrator::FixedStep {
            substeps: r.integrator_substeps,
        },
    }
}

/// A run with the rig as it left it ([`Experiment::run_on_rig`]).
pub struct RigRun {
    /// The trace.
    pub trace: Trace,
    /// Which plant integrator ran (as [`Experiment::run_reporting`] names it).
    pub integrator: &'static str,
    /// The rig at the run's end.
    pub rig: SimulatedRig,
}

impl Experiment {
    /// Validates a config (every key, [`Config::validate`]), resolves it and builds the
    /// simulated rig's parameters; `origin` names it in errors.
    pub fn from_config(config: &Config, origin: &str) -> Result<Self, ConfigError> {
        let resolved = Resolved::from_config(config, origin)?;
        Ok(Self::from_resolved(config, resolved))
    }

    /// The experiment of a config already validated and resolved.
    pub fn from_resolved(config: &Config, r: Resolved) -> Self {
        Self {
            plant: plant_parameters(&config.plant, &config.lock),
            faults: config.faults.iter().map(fault).collect(),
            law: r.law,
            estimator: r.estimator,
            predictor: r.predictor,
            linear: r.linear,
            bias: r.bias,
            pressure_loop: r.pressure_loop,
            dead_time: r.dead_time,
            trajectory: r.trajectory,
            initial_position_m: r.initial_position_m,
            mode: r.mode,
            period_s: r.period_s,
            periods: r.periods,
            substeps: r.substeps,
            plant_integrator: plant_integrator(&config.run),
            continuous: (
                config.run.continuous_integrator,
                config.run.continuous_tolerance,
            ),
            seed: r.seed,
            metrics: r.metrics,
            supervisor: r.supervisor,
        }
    }

    /// What a board run needs of this experiment (everything but the simulated rig's
    /// parameters and its injected faults), as `pneubench_host::run` takes it.
    pub fn resolved(&self) -> Resolved {
        Resolved {
            law: self.law,
            predictor: self.predictor,
            linear: self.linear,
            bias: self.bias,
            pressure_loop: self.pressure_loop,
            dead_time: self.dead_time,
            estimator: self.estimator,
            trajectory: self.trajectory.clone(),
            initial_position_m: self.initial_position_m,
            mode: self.mode,
            period_s: self.period_s,
            periods: self.periods,
            substeps: self.substeps,
            seed: self.seed,
            metrics: self.metrics,
            supervisor: self.supervisor,
        }
    }

    /// Parses, validates and returns the experiment of a TOML file.
    pub fn from_path(path: &std::path::Path) -> Result<Self, ConfigError> {
        let config = Config::from_path(path)?;
        Self::from_config(&config, &path.display().to_string())
    }

    /// The simulated duration, s.
    pub fn duration_s(&self) -> f64 {
        self.periods as f64 * self.period_s
    }

    /// The simulated rig of this experiment, at rest at the initial position.
    pub fn rig(&self) -> SimulatedRig {
        SimulatedRig::new(
            self.plant,
            self.period_s,
            self.substeps as usize,
            self.initial_position_m,
            self.seed,
        )
        .with_integrator(self.plant_integrator)
        .with_faults(self.faults.clone())
    }

    /// The board loop of this experiment (stopped) for a rig's encoder resolution.
    pub fn board_loop(&self, counts_per_m: f64) -> BoardLoop {
        let mut board = BoardLoop::new(
            self.law,
            self.estimator,
            SignalChain::new(&self.plant.rig),
            self.period_s,
            counts_per_m,
        );
        board.band_m = self.metrics.band_m;
        board.predictor = self.predictor;
        board.linear = self.linear;
        board.bias = self.bias;
        board.pressure_loop = self.pressure_loop;
        board.dead_time = self.dead_time;
        board.supervisor = Supervisor::new(self.supervisor);
        board
    }

    /// Runs the experiment: one trace row per control period, from t = 0 to the duration.
    ///
    /// In `sampled` mode this is the board's own loop ([`BoardLoop`]) ticking on the simulated
    /// rig, exactly as the emulated board runs it.
    pub fn run(&self) -> Trace {
        self.run_reporting().0
    }

    /// [`Self::run`], and which plant integrator ran (the `plant_integrator` of
    /// `metrics.json`: `exact`, `exact+adaptive`, `adaptive`, `fixed_step`, or in continuous
    /// mode `rosenbrock` or `fixed_step_continuous`).
    pub fn run_reporting(&self) -> (Trace, &'static str) {
        let run = self.run_on_rig();
        (run.trace, run.integrator)
    }

    /// [`Self::run_reporting`] with the rig as the run left it (the plant's integrator's
    /// work, [`pneubench_plant::Plant::orifice_steps`], and its failure if any). A sampled
    /// run whose plant gives up ([`pneubench_plant::Plant::integration_failure`]) stops at
    /// that period.
    pub fn run_on_rig(&self) -> RigRun {
        let mut rig = self.rig();
        let trajectory = self.trajectory.as_core();
        let mut rows = Vec::with_capacity(self.periods as usize + 1);
        match self.mode {
            ControlMode::Sampled => {
                let mut board = self.board_loop(rig.counts_per_m());
                board.start();
                for k in 0..=self.periods {
                    let state = *rig.plant().state();
                    if !rig.host_silent() {
                        board.supervisor.heartbeat();
                    }
                    let sample = board.tick(&trajectory, &mut rig);
                    rows.push(trace_row(&state, rig.reading(), &sample));
                    if k < self.periods {
                        rig.advance();
                        if rig.plant().integration_failure().is_some() {
                            break;
                        }
                    }
                }
            }
            ControlMode::Continuous => self.run_continuous(&mut rig, &trajectory, &mut rows),
        }
        let integrator = match self.mode {
            ControlMode::Sampled => rig.integrator_used(),
            ControlMode::Continuous if self.uses_rosenbrock() => "rosenbrock",
            ControlMode::Continuous => "fixed_step_continuous",
        };
        RigRun {
            trace: Trace { rows },
            integrator,
            rig,
        }
    }

    /// Whether continuous mode takes the Rosenbrock integrator: asked for, with a valve that
    /// delivers its target at once (the ideal valve, or a lag valve whose time constants are
    /// all zero) with vented idle chambers, or one whose states the loop carries
    /// ([`Self::uses_valve_lag`]) with vented or trapped idle chambers, regulated or (behind
    /// the fopdt or vent valve) orifice chambers; no faults and no lock (other rigs keep the
    /// fixed step).
    pub fn uses_rosenbrock(&self) -> bool {
        self.continuous.0 == ContinuousIntegratorName::Rosenbrock
            && self.off_rosenbrock_path().is_none()
    }

    /// What keeps this rig off continuous mode's Rosenbrock path (whichever integrator is
    /// asked for), or `None` where the path integrates it: the one rule of
    /// [`Self::uses_rosenbrock`] and of the fixed step's warning.
    fn off_rosenbrock_path(&self) -> Option<&'static str> {
        let valve = &self.plant.valve;
        let trapped = self.plant.chambers.idle != IdleChamber::Vented;
        if self.plant.chambers.orifice.is_some()
            && (self.ideal_valve() || valve.kind == ValveKind::SecondOrder)
        {
            // The orifice loop's pilots are a first-order valve's.
            Some(
                "orifice chambers behind the ideal or the second-order valve (chamber_model = \"orifice\")",
            )
        } else if !self.faults.is_empty() {
            Some("faults ([[faults]])")
        } else if self.plant.lock.is_some() {
            Some("the lock ([lock])")
        } else if trapped && valve.kind == ValveKind::SecondOrder {
            // (The config refuses it; the loop's trapped row is a first-order valve's.)
            Some(
                "a trapped idle chamber behind the second-order valve (idle_chamber = \"trapped\")",
            )
        } else if self.ideal_valve() {
            // The ideal loop has no chamber states to trap air in.
            trapped.then_some(
                "a trapped idle chamber behind a valve without a lag (idle_chamber = \"trapped\")",
            )
        } else if self.uses_valve_lag() {
            None
        } else if valve.kind == ValveKind::VentDeadTime {
            if valve.time_constant_s == 0.0 || valve.exhaust_time_constant_s == 0.0 {
                Some("a vent-dead-time valve with a filling or exhausting time constant of 0")
            } else {
                Some("a vent-dead-time valve's line delay below a hundredth of the control period")
            }
        } else if valve.time_constant_s == 0.0 {
            Some("a fopdt valve with a dead time but no lag")
        } else {
            Some("a fopdt dead time below a hundredth of the control period")
        }
    }

    /// Why continuous mode integrates this configuration with the fixed step although the
    /// Rosenbrock integrator is asked for (the default), or `None`: sampled mode, a config on
    /// the Rosenbrock path, or `continuous_integrator = "fixed_step"` asked for. The fixed
    /// step is first order and not error-controlled.
    pub fn continuous_fixed_step_reason(&self) -> Option<&'static str> {
        if self.mode != ControlMode::Continuous
            || self.continuous.0 != ContinuousIntegratorName::Rosenbrock
        {
            return None;
        }
        self.off_rosenbrock_path()
    }

    /// The warning `pneubench simulate` (on stderr) and the Python package's `simulate` (a
    /// `RuntimeWarning`) give where [`Self::continuous_fixed_step_reason`] has a reason.
    pub fn continuous_fixed_step_warning(&self) -> Option<String> {
        self.continuous_fixed_step_reason().map(|reason| {
            format!(
                "continuous mode integrates {reason} with the fixed step, {} sub-steps a \
                 control period (integrator_substeps): first order and not error-controlled \
                 (README \"How the plant is integrated\"); a run at ten times the sub-steps \
                 shows how far it is from converged",
                self.substeps
            )
        })
    }

    /// Whether continuous mode's Rosenbrock path carries the valves' states in its own
    /// ([`crate::rosenbrock_lag`]): the fopdt valve with a time constant above zero, without
    /// dead time or with one of at least a hundredth of the control period (its steps are at
    /// most the dead time long: a shorter one keeps the fixed step, which bounds the work),
    /// the second-order valve with a time constant above zero (with both, two stages a
    /// chamber; with one, the first-order lag of that one), and the vent-dead-time valve with
    /// both its lags above zero and its line delay, as the fopdt valve's dead time, 0 or at
    /// least a hundredth of the period (its delay from vent, any).
    pub fn uses_valve_lag(&self) -> bool {
        let valve = &self.plant.valve;
        let delay_ok = |delay_s: f64| delay_s == 0.0 || delay_s >= self.period_s / 100.0;
        match valve.kind {
            ValveKind::Fopdt => valve.time_constant_s > 0.0 && delay_ok(valve.dead_time_s),
            // Either time constant zero: the first-order lag of the other.
            ValveKind::SecondOrder => valve.time_constant_s > 0.0 || valve.dead_time_s > 0.0,
            ValveKind::VentDeadTime => {
                valve.time_constant_s > 0.0
                    && valve.exhaust_time_constant_s > 0.0
                    && delay_ok(valve.line_delay_s)
            }
            ValveKind::Ideal => false,
        }
    }

    /// Whether the valve delivers its target at once: the ideal valve, the fopdt valve with
    /// neither lag nor dead time, the second-order valve with both time constants zero.
    fn ideal_valve(&self) -> bool {
        let valve = &self.plant.valve;
        let zero = |s: f64| s <= 0.0;
        match valve.kind {
            ValveKind::Ideal => true,
            ValveKind::Fopdt | ValveKind::SecondOrder => {
                zero(valve.time_constant_s) && zero(valve.dead_time_s)
            }
            ValveKind::VentDeadTime => false,
        }
    }

    /// Continuous mode's Rosenbrock loop for this experiment's law, tolerance and valve, from
    /// `plant` at rest (the caller checks [`Self::uses_rosenbrock`]).
    fn rosenbrock<'a>(&self, trajectory: &'a Trajectory<'a>, plant: &'a Plant) -> Rosenbrock<'a> {
        let first_step_s = self.period_s / 20.0;
        if self.uses_valve_lag() {
            Rosenbrock::Lag(crate::rosenbrock_lag::ValveLoop::new(
                self.law,
                trajectory,
                plant,
                self.continuous.1,
                first_step_s,
            ))
        } else {
            Rosenbrock::Ideal(
                crate::rosenbrock::ClosedLoop::new(self.law, trajectory, plant, self.continuous.1),
                crate::rosenbrock::LoopState::at_rest(self.initial_position_m, first_step_s),
            )
        }
    }

    /// The closed loop's true position and velocity at every control period, and nothing
    /// else: continuous mode's Rosenbrock integration to each sample, with no trace row, no
    /// sensor reading, no law output per sample and no metrics (the work a general ODE
    /// solver's call does on the same grid; `pneubench.solve` of the Python package). The same
    /// bits as the `x_m` and `v_mps` columns of [`Self::run`]. `None` for a config that does
    /// not take the Rosenbrock path ([`Self::uses_rosenbrock`]: sampled mode, or a continuous
    /// configuration on the fixed step).
    pub fn solve_states(&self) -> Option<StateGrid> {
        if self.mode != ControlMode::Continuous || !self.uses_rosenbrock() {
            return None;
        }
        let trajectory = self.trajectory.as_core();
        let plant = self.rig().plant().clone();
        let mut rosenbrock = self.rosenbrock(&trajectory, &plant);
        let rows = self.periods as usize + 1;
        let mut grid = StateGrid {
            t_s: Vec::with_capacity(rows),
            x_m: Vec::with_capacity(rows),
            v_mps: Vec::with_capacity(rows),
        };
        let start = plant.state();
        grid.push(0.0, start.position_m, start.velocity_mps);
        for k in 1..=self.periods {
            let t_s = k as f64 * self.period_s;
            let (x, v) = rosenbrock.advance_state(t_s);
            grid.push(t_s, x, v);
        }
        Some(grid)
    }

    fn run_continuous(
        &self,
        rig: &mut SimulatedRig,
        trajectory: &Trajectory<'_>,
        rows: &mut Vec<TraceRow>,
    ) {
        let chain = SignalChain::new(&self.plant.rig);
        let substeps = self.substeps as usize;
        let dt_s = self.period_s / substeps as f64;
        let mut estimator = self.estimator;
        let reference_plant = rig.plant().clone();
        let mut rosenbrock = self
            .uses_rosenbrock()
            .then(|| self.rosenbrock(trajectory, &reference_plant));
        // The law on the true state; force to the pressure each valve regulates to.
        let evaluate = |plant: &Plant, t_s: f64| {
            let state = plant.state();
            let reference = trajectory.sample(t_s);
            let measured = MeasuredState {
                position_m: state.position_m,
                velocity_mps: state.velocity_mps,
            };
            let law = self.law.update(&reference, &measured);
            let wanted = chain.force_to_pressures(law.force_n);
            let volts = [
                chain.pressure_to_voltage_v(wanted.chamber1_pa),
                chain.pressure_to_voltage_v(wanted.chamber2_pa),
            ];
            let regulated = [
                chain.voltage_to_pressure_pa(volts[0]),
                chain.voltage_to_pressure_pa(volts[1]),
            ];
            (reference, law, wanted, volts, regulated)
        };
        // The Rosenbrock path's law at the next sample, computed with the plant state there.
        let mut next_law = None;
        for k in 0..=self.periods {
            let t_s = k as f64 * self.period_s;
            let state = *rig.plant().state();
            let reading = *rig.read_sensors();
            let estimated_velocity = estimator.update(reading.position_m);
            let (reference, law, wanted, volts, regulated) = match (&rosenbrock, next_law.take()) {
                // The law evaluated once per sample (with the integrator's own `pow`).
                (Some(rosenbrock), law) => {
                    let law = law.unwrap_or_else(|| {
                        rosenbrock.law_output(t_s, state.position_m, state.velocity_mps)
                    });
                    let wanted = chain.force_to_pressures(law.force_n);
                    let volts = [
                        chain.pressure_to_voltage_v(wanted.chamber1_pa),
                        chain.pressure_to_voltage_v(wanted.chamber2_pa),
                    ];
                    // (No regulated pressures: the integrator regulates them itself.)
                    (trajectory.sample(t_s), law, wanted, volts, [0.0; 2])
                }
                (None, _) => evaluate(rig.plant(), t_s),
            };
            rows.push(TraceRow {
                t_s,
                x_ref_m: reference.position_m,
                v_ref_mps: reference.velocity_mps,
                x_m: state.position_m,
                x_encoder_m: reading.position_m,
                encoder_counts: reading.encoder_counts,
                v_mps: state.velocity_mps,
                v_est_mps: estimated_velocity,
                error_m: reference.position_m - reading.position_m,
                s: law.sliding_variable,
                u_n: law.force_n,
                p1_cmd_pa: wanted.chamber1_pa,
                p2_cmd_pa: wanted.chamber2_pa,
                p1_pa: state.chamber1_pa,
                p2_pa: state.chamber2_pa,
                p1_sensor_pa: reading.chamber1_pa,
                p2_sensor_pa: reading.chamber2_pa,
                load_cell_n: reading.load_cell_n,
                valve1_v: volts[0],
                valve2_v: volts[1],
                stuck: state.stuck,
                saturated: wanted.saturated,
                lock_engaged: false,
                fault_code: 0,
            });
            if k == self.periods {
                break;
            }
            let plant = rig.plant_mut();
            if let Some(rosenbrock) = rosenbrock.as_mut() {
                let (next, law) =
                    rosenbrock.advance_to((k + 1) as f64 * self.period_s, &state, self.period_s);
                plant.set_state(next);
                next_law = Some(law);
                continue;
            }
            plant.step(regulated);
            for j in 1..substeps {
                let (.., regulated) = evaluate(plant, t_s + j as f64 * dt_s);
                plant.step(regulated);
            }
        }
    }
}

/// Continuous mode's Rosenbrock loop: the ideal valve's, with its loop state apart
/// ([`crate::rosenbrock`]), or the one that carries the valves' states
/// ([`crate::rosenbrock_lag`]).
#[allow(clippy::large_enum_variant)] // one value on the stack per run: no allocation
enum Rosenbrock<'a> {
    Ideal(
        crate::rosenbrock::ClosedLoop<'a>,
        crate::rosenbrock::LoopState,
    ),
    Lag(crate::rosenbrock_lag::ValveLoop<'a>),
}

/// The true position and velocity of the closed loop on the control grid
/// ([`Experiment::solve_states`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StateGrid {
    /// Sample times, s (every control period from 0 to the duration).
    pub t_s: Vec<f64>,
    /// Piston position at each sample, m.
    pub x_m: Vec<f64>,
    /// Piston velocity at each sample, m/s.
    pub v_mps: Vec<f64>,
}

impl StateGrid {
    fn push(&mut self, t_s: f64, x_m: f64, v_mps: f64) {
        self.t_s.push(t_s);
        self.x_m.push(x_m);
        self.v_mps.push(v_mps);
    }
}

impl Rosenbrock<'_> {
    /// Integrates to `t_end`: the position and velocity there, nothing else computed.
    fn advance_state(&mut self, t_end: f64) -> (f64, f64) {
        match self {
            Self::Ideal(integrator, state) => {
                integrator.advance_to(state, t_end);
                (state.x_m, state.v_mps)
            }
            Self::Lag(lag) => {
                lag.advance_to(t_end);
                lag.position_velocity()
            }
        }
    }

    /// The law's output on the state `(x, v)` at `t`, with the loop's own `pow`.
    fn law_output(&self, t: f64, x: f64, v: f64) -> LawOutput {
        match self {
            Self::Ideal(integrator, _) => integrator.law_output(t, x, v),
            Self::Lag(lag) => lag.law_output(t, x, v),
        }
    }

    /// Integrates to `t_end`, then the plant's state there (from `before`, the state a period
    /// earlier) and the law's output on it.
    fn advance_to(
        &mut self,
        t_end: f64,
        before: &pneubench_plant::PlantState,
        period_s: f64,
    ) -> (pneubench_plant::PlantState, LawOutput) {
        match self {
            Self::Ideal(integrator, state) => {
                integrator.advance_to(state, t_end);
                integrator.plant_state(state, before, period_s)
            }
            Self::Lag(lag) => {
                lag.advance_to(t_end);
                lag.plant_state(before, period_s)
            }
        }
    }
}

/// The row of one board tick on the simulated rig: the plant's true state at the tick,
/// the sensor reading, and what the board computed.
pub fn trace_row(
    state: &pneubench_plant::PlantState,
    reading: &pneubench_plant::SensorReading,
    sample: &pneubench_core::board::Sample,
) -> TraceRow {
    TraceRow {
        t_s: sample.t_s,
        x_ref_m: sample.reference_m,
        v_ref_mps: sample.reference_velocity_mps,
        x_m: state.position_m,
        x_encoder_m: sample.position_m,
        encoder_counts: sample.encoder_counts,
        v_mps: state.velocity_mps,
        v_est_mps: sample.velocity_mps,
        error_m: sample.reference_m - sample.position_m,
        s: sample.law.sliding_variable,
        u_n: sample.law.force_n,
        p1_cmd_pa: sample.commanded_pa[0],
        p2_cmd_pa: sample.commanded_pa[1],
        p1_pa: state.chamber1_pa,
        p2_pa: state.chamber2_pa,
        p1_sensor_pa: reading.chamber1_pa,
        p2_sensor_pa: reading.chamber2_pa,
        load_cell_n: reading.load_cell_n,
        valve1_v: sample.valve_volts[0],
        valve2_v: sample.valve_volts[1],
        stuck: state.stuck,
        saturated: sample.status & pneubench_core::board::status::SATURATED != 0,
        lock_engaged: state.lock_engaged,
        fault_code: sample.fault as u8,
    }
}
