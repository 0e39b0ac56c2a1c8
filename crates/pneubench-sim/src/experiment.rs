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

use crate::config::FaultName;
use crate::config::PlantIntegratorName;
use crate::config::{
    Config, ConfigError, ControlMode, EstimatorName, PresetName, SchemeName, TrajectoryKind,
    ValveName,
};
use crate::trace::{Trace, TraceRow};
use pneubench_core::board::BoardLoop;
use pneubench_core::control::{GainPreset, LawModel, Scheme, SlidingModeGains, SlidingModeLaw};
use pneubench_core::signal_chain::{LinearSensor, SignalChain};
use pneubench_core::supervisor::{Supervisor, SupervisorConfig};
use pneubench_core::{
    MeasuredState, RigParameters, Trajectory, TrajectoryPoint, VelocityEstimator,
};
use pneubench_plant::{Fault, FaultKind, LockParameters, PlantIntegrator};
use pneubench_plant::{
    FrictionParameters, Plant, PlantParameters, SensorParameters, SimulatedRig, ValveKind,
    ValveParameters,
};

/// Most trace rows one experiment may produce (duration times control rate).
pub const MAX_ROWS: f64 = 2.0e6;

/// A tracking function that owns its points.
#[derive(Debug, Clone, PartialEq)]
pub enum OwnedTrajectory {
    /// A step.
    Step {
        /// Start position, m.
        initial_m: f64,
        /// Target, m.
        target_m: f64,
        /// Step time, s.
        start_s: f64,
    },
    /// A sine.
    Sine {
        /// Amplitude, m.
        amplitude_m: f64,
        /// Frequency, Hz.
        frequency_hz: f64,
        /// Offset, m.
        offset_m: f64,
    },
    /// A point list.
    Points(Vec<TrajectoryPoint>),
}

impl OwnedTrajectory {
    /// The core's borrowed view.
    pub fn as_core(&self) -> Trajectory<'_> {
        match *self {
            OwnedTrajectory::Step {
                initial_m,
                target_m,
                start_s,
            } => Trajectory::Step {
                initial_m,
                target_m,
                start_s,
            },
            OwnedTrajectory::Sine {
                amplitude_m,
                frequency_hz,
                offset_m,
            } => Trajectory::Sine {
                amplitude_m,
                frequency_hz,
                offset_m,
            },
            OwnedTrajectory::Points(ref points) => Trajectory::Points(points),
        }
    }

    /// `step`, `sine` or `points`.
    pub fn kind_name(&self) -> &'static str {
        match self {
            OwnedTrajectory::Step { .. } => "step",
            OwnedTrajectory::Sine { .. } => "sine",
            OwnedTrajectory::Points(_) => "points",
        }
    }

    /// Whether it is a set-point move (step or point list), for which overshoot, steady state
    /// and the step-response metrics are defined.
    pub fn is_set_point(&self) -> bool {
        !matches!(self, OwnedTrajectory::Sine { .. })
    }
}

/// Metric settings, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricSettings {
    /// Band of `time_to_band_s`, m.
    pub band_m: f64,
    /// Start of the RMS window, s.
    pub rms_window_start_s: f64,
    /// Final window for the steady state, s.
    pub settle_window_s: f64,
}

/// A validated experiment, ready to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// The rig.
    pub plant: PlantParameters,
    /// The law.
    pub law: SlidingModeLaw,
    /// Velocity estimator (sampled mode).
    pub estimator: VelocityEstimator,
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
    /// Integrator steps per period (continuous mode, and the fixed-step plant integrator).
    pub substeps: u32,
    /// How the plant is advanced between ticks in sampled mode.
    pub plant_integrator: PlantIntegrator,
    /// Sensor-noise seed.
    pub seed: u64,
    /// Metric settings.
    pub metrics: MetricSettings,
    /// The supervisor's settings.
    pub supervisor: SupervisorConfig,
    /// Faults injected into the rig.
    pub faults: Vec<Fault>,
}

struct Check<'a> {
    origin: &'a str,
}

impl Check<'_> {
    fn fail(
        &self,
        section: &'static str,
        key: &str,
        value: impl ToString,
        accepted: &str,
    ) -> ConfigError {
        ConfigError::Invalid {
            origin: self.origin.to_string(),
            section,
            key: key.to_string(),
            value: value.to_string(),
            accepted: accepted.to_string(),
        }
    }

    fn positive(&self, section: &'static str, key: &str, value: f64) -> Result<f64, ConfigError> {
        if value.is_finite() && value > 0.0 {
            Ok(value)
        } else {
            Err(self.fail(section, key, value, "a finite number > 0"))
        }
    }

    fn non_negative(
        &self,
        section: &'static str,
        key: &str,
        value: f64,
    ) -> Result<f64, ConfigError> {
        if value.is_finite() && value >= 0.0 {
            Ok(value)
        } else {
            Err(self.fail(section, key, value, "a finite number >= 0"))
        }
    }

    fn finite(&self, section: &'static str, key: &str, value: f64) -> Result<f64, ConfigError> {
        if value.is_finite() {
            Ok(value)
        } else {
            Err(self.fail(section, key, value, "a finite number"))
        }
    }

    fn in_stroke(&self, key: &str, mm: f64, stroke_m: f64) -> Result<f64, ConfigError> {
        let stroke_mm = stroke_m * 1000.0;
        if mm.is_finite() && (0.0..=stroke_mm).contains(&mm) {
            Ok(mm / 1000.0)
        } else {
            Err(self.fail(
                "trajectory",
                key,
                mm,
                &format!("a position within the stroke, 0 to {stroke_mm} mm"),
            ))
        }
    }
}

fn scheme_of(name: SchemeName) -> Scheme {
    match name {
        SchemeName::Smc1 => Scheme::Smc1,
        SchemeName::Smc2 => Scheme::Smc2,
        SchemeName::Smc3 => Scheme::Smc3,
    }
}

/// The gains of a preset for a scheme.
pub fn preset_gains(preset: PresetName, scheme: SchemeName) -> SlidingModeGains {
    preset_of(preset).gains(scheme_of(scheme))
}

fn preset_of(name: PresetName) -> GainPreset {
    match name {
        PresetName::Table4_1 => GainPreset::Table4_1,
        PresetName::Table5_13 => GainPreset::Table5_13,
        PresetName::Chapter5Weights => GainPreset::Chapter5Weights,
    }
}

impl Experiment {
    /// Validates a config; `origin` names it in errors.
    pub fn from_config(config: &Config, origin: &str) -> Result<Self, ConfigError> {
        let check = Check { origin };
        let p = &config.plant;
        const PLANT: &str = "plant";
        check.positive(PLANT, "moving_mass_kg", p.moving_mass_kg)?;
        check.non_negative(PLANT, "added_mass_kg", p.added_mass_kg)?;
        check.non_negative(
            PLANT,
            "viscous_friction_ns_per_m",
            p.viscous_friction_ns_per_m,
        )?;
        check.non_negative(PLANT, "coulomb_friction_n", p.coulomb_friction_n)?;
        check.non_negative(PLANT, "damper_ns_per_m", p.damper_ns_per_m)?;
        check.non_negative(
            PLANT,
            "back_cap_extra_friction_n",
            p.back_cap_extra_friction_n,
        )?;
        check.positive(PLANT, "back_cap_zone_m", p.back_cap_zone_m)?;
        let viscous_backward = p
            .viscous_friction_backward_ns_per_m
            .unwrap_or(p.viscous_friction_ns_per_m);
        check.non_negative(
            PLANT,
            "viscous_friction_backward_ns_per_m",
            viscous_backward,
        )?;
        let coulomb_backward = p
            .coulomb_friction_backward_n
            .unwrap_or(p.coulomb_friction_n);
        check.non_negative(PLANT, "coulomb_friction_backward_n", coulomb_backward)?;
        let static_backward = p.static_friction_backward_n.unwrap_or(p.static_friction_n);
        if !(p.static_friction_n.is_finite() && p.static_friction_n >= p.coulomb_friction_n) {
            return Err(check.fail(
                PLANT,
                "static_friction_n",
                p.static_friction_n,
                &format!("a number >= coulomb_friction_n ({})", p.coulomb_friction_n),
            ));
        }
        if !(static_backward.is_finite() && static_backward >= coulomb_backward) {
            return Err(check.fail(
                PLANT,
                "static_friction_backward_n",
                static_backward,
                &format!("a number >= the backward Coulomb friction ({coulomb_backward})"),
            ));
        }
        let bore = check.positive(PLANT, "bore_diameter_m", p.bore_diameter_m)?;
        if !(p.rod_diameter_m.is_finite() && p.rod_diameter_m >= 0.0 && p.rod_diameter_m < bore) {
            return Err(check.fail(
                PLANT,
                "rod_diameter_m",
                p.rod_diameter_m,
                &format!("a number >= 0 and below bore_diameter_m ({bore})"),
            ));
        }
        check.positive(PLANT, "stroke_m", p.stroke_m)?;
        check.positive(PLANT, "max_pressure_pa", p.max_pressure_pa)?;
        check.finite(PLANT, "spring_force_n", p.spring_force_n)?;
        check.positive(PLANT, "valve_gain", p.valve_gain)?;
        check.non_negative(PLANT, "valve_time_constant_s", p.valve_time_constant_s)?;
        check.non_negative(PLANT, "valve_dead_time_s", p.valve_dead_time_s)?;
        check.non_negative(PLANT, "encoder_counts_per_inch", p.encoder_counts_per_inch)?;
        check.positive(
            PLANT,
            "end_stop_stiffness_n_per_m",
            p.end_stop_stiffness_n_per_m,
        )?;
        check.non_negative(
            PLANT,
            "end_stop_damping_ns_per_m",
            p.end_stop_damping_ns_per_m,
        )?;
        check.positive(
            PLANT,
            "pressure_sensor_range_pa",
            p.pressure_sensor_range_pa,
        )?;
        check.positive(
            PLANT,
            "pressure_sensor_full_scale_v",
            p.pressure_sensor_full_scale_v,
        )?;
        check.non_negative(
            PLANT,
            "pressure_sensor_noise_pa",
            p.pressure_sensor_noise_pa,
        )?;
        check.positive(PLANT, "load_cell_range_n", p.load_cell_range_n)?;
        check.positive(PLANT, "load_cell_full_scale_v", p.load_cell_full_scale_v)?;
        check.non_negative(PLANT, "load_cell_noise_n", p.load_cell_noise_n)?;
        if p.adc_bits > 24 {
            return Err(check.fail(
                PLANT,
                "adc_bits",
                p.adc_bits,
                "an integer from 0 (none) to 24",
            ));
        }

        let l = &config.lock;
        const LOCK: &str = "lock";
        let lock = if l.present {
            Some(LockParameters {
                holding_force_n: check.positive(LOCK, "holding_force_n", l.holding_force_n)?,
                engage_delay_s: check.non_negative(LOCK, "engage_delay_s", l.engage_delay_s)?,
                release_delay_s: check.non_negative(LOCK, "release_delay_s", l.release_delay_s)?,
            })
        } else {
            None
        };
        check.positive(LOCK, "settle_threshold_mm", l.settle_threshold_mm)?;
        check.positive(LOCK, "settle_window_s", l.settle_window_s)?;
        let rig = RigParameters {
            bore_diameter_m: p.bore_diameter_m,
            rod_diameter_m: p.rod_diameter_m,
            stroke_m: p.stroke_m,
            max_pressure_pa: p.max_pressure_pa,
        };
        let plant = PlantParameters {
            rig,
            moving_mass_kg: p.moving_mass_kg,
            added_mass_kg: p.added_mass_kg,
            friction: FrictionParameters {
                viscous_forward_ns_per_m: p.viscous_friction_ns_per_m,
                viscous_backward_ns_per_m: viscous_backward,
                coulomb_forward_n: p.coulomb_friction_n,
                coulomb_backward_n: coulomb_backward,
                static_forward_n: p.static_friction_n,
                static_backward_n: static_backward,
                back_cap_extra_n: p.back_cap_extra_friction_n,
                back_cap_zone_m: p.back_cap_zone_m,
            },
            damper_ns_per_m: p.damper_ns_per_m,
            spring_force_n: p.spring_force_n,
            end_stop_stiffness_n_per_m: p.end_stop_stiffness_n_per_m,
            end_stop_damping_ns_per_m: p.end_stop_damping_ns_per_m,
            valve: ValveParameters {
                kind: match p.valve {
                    ValveName::Ideal => ValveKind::Ideal,
                    ValveName::Fopdt => ValveKind::Fopdt,
                    ValveName::SecondOrder => ValveKind::SecondOrder,
                },
                gain: p.valve_gain,
                time_constant_s: p.valve_time_constant_s,
                dead_time_s: p.valve_dead_time_s,
                max_pressure_pa: p.max_pressure_pa,
            },
            sensors: SensorParameters {
                encoder_counts_per_m: p.encoder_counts_per_inch / 0.0254,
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
            lock,
        };

        let c = &config.controller;
        const CONTROLLER: &str = "controller";
        let scheme = scheme_of(c.scheme);
        let preset = preset_of(c.gains).gains(scheme);
        let gains = SlidingModeGains {
            lambda: c.lambda.unwrap_or(preset.lambda),
            k: c.k.unwrap_or(preset.k),
            boundary: c.boundary.unwrap_or(preset.boundary),
            exponent: c.exponent.unwrap_or(preset.exponent),
            zeta: c.zeta.unwrap_or(preset.zeta),
        };
        let model = LawModel {
            mass_kg: c.model_mass_kg.unwrap_or(plant.total_mass_kg()),
            viscous_friction_ns_per_m: c
                .model_viscous_friction_ns_per_m
                .unwrap_or(p.viscous_friction_ns_per_m + p.damper_ns_per_m),
            coulomb_friction_n: c.model_coulomb_friction_n.unwrap_or(p.coulomb_friction_n),
        };
        let law = SlidingModeLaw::new(scheme, gains, model);
        if let Err(e) = law.validate() {
            let (key, accepted) = e.describe();
            let value = match e {
                pneubench_core::control::LawParameterError::Lambda => gains.lambda,
                pneubench_core::control::LawParameterError::Gain => gains.k,
                pneubench_core::control::LawParameterError::Boundary => gains.boundary,
                pneubench_core::control::LawParameterError::Exponent => gains.exponent,
                pneubench_core::control::LawParameterError::Zeta => gains.zeta,
                pneubench_core::control::LawParameterError::ModelMass => model.mass_kg,
                pneubench_core::control::LawParameterError::ModelFriction => {
                    if model.viscous_friction_ns_per_m.is_finite()
                        && model.viscous_friction_ns_per_m >= 0.0
                    {
                        model.coulomb_friction_n
                    } else {
                        model.viscous_friction_ns_per_m
                    }
                }
            };
            return Err(check.fail(CONTROLLER, key, value, accepted));
        }

        let r = &config.run;
        const RUN: &str = "run";
        let duration_s = check.positive(RUN, "duration_s", r.duration_s)?;
        let rate = check.positive(RUN, "control_rate_hz", r.control_rate_hz)?;
        if r.integrator_substeps == 0 || r.integrator_substeps > 10_000 {
            return Err(check.fail(
                RUN,
                "integrator_substeps",
                r.integrator_substeps,
                "an integer from 1 to 10000",
            ));
        }
        let tolerance = r.integrator_tolerance;
        if !(1e-14..=1e-3).contains(&tolerance) {
            return Err(check.fail(
                RUN,
                "integrator_tolerance",
                tolerance,
                "a relative tolerance from 1e-14 to 1e-3",
            ));
        }
        let plant_integrator = match r.plant_integrator {
            PlantIntegratorName::Exact => PlantIntegrator::Exact { tolerance },
            PlantIntegratorName::Adaptive => PlantIntegrator::Adaptive { tolerance },
            PlantIntegratorName::FixedStep => PlantIntegrator::FixedStep {
                substeps: r.integrator_substeps,
            },
        };
        let rows = duration_s * rate;
        if rows > MAX_ROWS {
            return Err(check.fail(
                RUN,
                "duration_s",
                duration_s,
                &format!(
                    "a duration with duration_s * control_rate_hz at most {MAX_ROWS} rows \
                     (got {rows})"
                ),
            ));
        }
        if rows < 1.0 {
            return Err(check.fail(
                RUN,
                "duration_s",
                duration_s,
                "at least one control period (1 / control_rate_hz)",
            ));
        }
        let period_s = 1.0 / rate;
        let estimator = match c.velocity_estimator {
            EstimatorName::Difference => VelocityEstimator::difference(period_s),
            EstimatorName::Filtered => {
                let cutoff = check.positive(
                    CONTROLLER,
                    "velocity_filter_cutoff_hz",
                    c.velocity_filter_cutoff_hz,
                )?;
                VelocityEstimator::filtered(period_s, cutoff)
            }
        };

        let t = &config.trajectory;
        const TRAJECTORY: &str = "trajectory";
        let stroke = p.stroke_m;
        let initial_position_m =
            check.in_stroke("initial_position_mm", t.initial_position_mm, stroke)?;
        let trajectory = match t.kind {
            TrajectoryKind::Step => OwnedTrajectory::Step {
                initial_m: initial_position_m,
                target_m: check.in_stroke("target_mm", t.target_mm, stroke)?,
                start_s: check.non_negative(TRAJECTORY, "step_time_s", t.step_time_s)?,
            },
            TrajectoryKind::Sine => {
                let amplitude = check.non_negative(TRAJECTORY, "amplitude_mm", t.amplitude_mm)?;
                check.non_negative(TRAJECTORY, "frequency_hz", t.frequency_hz)?;
                let offset = check.finite(TRAJECTORY, "offset_mm", t.offset_mm)?;
                let stroke_mm = stroke * 1000.0;
                if offset - amplitude < 0.0 || offset + amplitude > stroke_mm {
                    return Err(check.fail(
                        TRAJECTORY,
                        "offset_mm",
                        offset,
                        &format!(
                            "offset_mm +- amplitude_mm ({amplitude}) within the stroke, \
                             0 to {stroke_mm} mm"
                        ),
                    ));
                }
                OwnedTrajectory::Sine {
                    amplitude_m: amplitude / 1000.0,
                    frequency_hz: t.frequency_hz,
                    offset_m: offset / 1000.0,
                }
            }
            TrajectoryKind::Points => {
                if t.points.is_empty() {
                    return Err(check.fail(
                        TRAJECTORY,
                        "points",
                        "[]",
                        "at least one [[trajectory.points]] entry with t_s and position_mm",
                    ));
                }
                let mut points = Vec::with_capacity(t.points.len());
                let mut last_t = f64::NEG_INFINITY;
                for (i, point) in t.points.iter().enumerate() {
                    let key = format!("points[{i}].t_s");
                    if !(point.t_s.is_finite() && point.t_s >= 0.0 && point.t_s > last_t) {
                        return Err(check.fail(
                            TRAJECTORY,
                            &key,
                            point.t_s,
                            "a finite time >= 0, later than the point before",
                        ));
                    }
                    last_t = point.t_s;
                    let position_m = check.in_stroke(
                        &format!("points[{i}].position_mm"),
                        point.position_mm,
                        stroke,
                    )?;
                    points.push(TrajectoryPoint {
                        t_s: point.t_s,
                        position_m,
                    });
                }
                OwnedTrajectory::Points(points)
            }
        };

        let m = &config.metrics;
        const METRICS: &str = "metrics";
        let metrics = MetricSettings {
            band_m: check.positive(METRICS, "band_mm", m.band_mm)? / 1000.0,
            rms_window_start_s: match m.rms_window_start_s {
                Some(start) => check.non_negative(METRICS, "rms_window_start_s", start)?,
                None => (0.5 * duration_s).min(1.0),
            },
            settle_window_s: check.positive(METRICS, "settle_window_s", m.settle_window_s)?,
        };
        if metrics.rms_window_start_s >= duration_s {
            return Err(check.fail(
                METRICS,
                "rms_window_start_s",
                metrics.rms_window_start_s,
                &format!("a time before the end of the run ([run] duration_s = {duration_s})"),
            ));
        }

        let v = &config.supervisor;
        const SUPERVISOR: &str = "supervisor";
        let ticks = |seconds: f64| (seconds / period_s).round().min(f64::from(u32::MAX)) as u32;
        let max_pressure_pa = match v.max_pressure_pa {
            Some(max) if max.is_finite() && max > 0.0 && max <= p.max_pressure_pa => max,
            Some(max) => {
                return Err(check.fail(
                    SUPERVISOR,
                    "max_pressure_pa",
                    max,
                    &format!(
                        "a pressure > 0 and at most [plant] max_pressure_pa ({})",
                        p.max_pressure_pa
                    ),
                ));
            }
            None => p.max_pressure_pa,
        };
        let count_m = if p.encoder_counts_per_inch > 0.0 {
            0.0254 / p.encoder_counts_per_inch
        } else {
            1.0 / pneubench_plant::rig::PERFECT_COUNTS_PER_M
        };
        let max_step_m =
            check.positive(SUPERVISOR, "encoder_max_step_mm", v.encoder_max_step_mm)? / 1000.0;
        let supervisor = SupervisorConfig {
            max_pressure_pa,
            stroke_m: p.stroke_m,
            braking_margin_m: check.non_negative(
                SUPERVISOR,
                "braking_margin_mm",
                v.braking_margin_mm,
            )? / 1000.0,
            lock_holding_force_n: lock.map_or(0.0, |l| l.holding_force_n),
            model_mass_kg: model.mass_kg,
            model_viscous_ns_per_m: model.viscous_friction_ns_per_m,
            model_coulomb_n: model.coulomb_friction_n,
            braking_min_speed_mps: check.non_negative(
                SUPERVISOR,
                "braking_min_speed_mps",
                v.braking_min_speed_mps,
            )?,
            overshoot_guard_m: check.non_negative(
                SUPERVISOR,
                "overshoot_guard_mm",
                v.overshoot_guard_mm,
            )? / 1000.0,
            watchdog_ticks: ticks(check.non_negative(SUPERVISOR, "watchdog_s", v.watchdog_s)?),
            encoder_max_step_counts: (max_step_m / count_m).ceil().min(1e15) as i64,
            encoder_lost_ticks: ticks(check.non_negative(
                SUPERVISOR,
                "encoder_lost_s",
                v.encoder_lost_s,
            )?),
            static_friction_n: p.static_friction_n,
            pressure_sensor_range_pa: p.pressure_sensor_range_pa,
            load_cell_range_n: p.load_cell_range_n,
            sensor_window_ticks: ticks(check.positive(
                SUPERVISOR,
                "sensor_window_s",
                v.sensor_window_s,
            )?)
            .max(1),
            pressure_residual_pa: check.positive(
                SUPERVISOR,
                "pressure_residual_pa",
                v.pressure_residual_pa,
            )?,
            pressure_residual_ticks: ticks(check.non_negative(
                SUPERVISOR,
                "pressure_residual_window_s",
                v.pressure_residual_window_s,
            )?),
            valve_time_constant_s: match p.valve {
                ValveName::Ideal => 0.0,
                ValveName::Fopdt | ValveName::SecondOrder => p.valve_time_constant_s,
            },
            valve_dead_time_ticks: match p.valve {
                ValveName::Fopdt => ticks(p.valve_dead_time_s).min(127),
                ValveName::Ideal | ValveName::SecondOrder => 0,
            },
            period_s,
            engage_on_settle: l.engage_on_settle,
            lock_present: l.present,
            settle_threshold_m: l.settle_threshold_mm / 1000.0,
            settle_window_ticks: ticks(l.settle_window_s),
            lock_engage_ticks: ticks(l.engage_delay_s),
            lock_release_ticks: ticks(l.release_delay_s),
            count_m,
            band_m: m.band_mm / 1000.0,
        };
        let supervisor = if v.enabled {
            supervisor
        } else {
            let mut bare = SupervisorConfig::permissive(max_pressure_pa, p.stroke_m, period_s);
            bare.lock_present = supervisor.lock_present;
            bare.engage_on_settle = supervisor.engage_on_settle;
            bare.settle_threshold_m = supervisor.settle_threshold_m;
            bare.settle_window_ticks = supervisor.settle_window_ticks;
            bare.lock_engage_ticks = supervisor.lock_engage_ticks;
            bare.lock_release_ticks = supervisor.lock_release_ticks;
            bare.count_m = supervisor.count_m;
            bare.band_m = supervisor.band_m;
            bare
        };
        let mut faults = Vec::with_capacity(config.faults.len());
        for (i, f) in config.faults.iter().enumerate() {
            let key = |name: &str| format!("faults[{i}].{name}");
            const FAULTS: &str = "faults";
            if !(f.start_s.is_finite() && f.start_s >= 0.0) {
                return Err(check.fail(FAULTS, &key("start_s"), f.start_s, "a finite time >= 0"));
            }
            let chamber = match f.chamber.unwrap_or(1) {
                c @ (1 | 2) => usize::from(c),
                c => {
                    return Err(check.fail(
                        FAULTS,
                        &key("chamber"),
                        c,
                        "1 (bore side) or 2 (rod side)",
                    ));
                }
            };
            let kind = match f.kind {
                FaultName::EncoderJump => FaultKind::EncoderJump {
                    counts: f.counts.unwrap_or(500),
                },
                FaultName::EncoderLost => FaultKind::EncoderLost,
                FaultName::PressureSensorDisconnected => {
                    FaultKind::PressureSensorDisconnected { chamber }
                }
                FaultName::LoadCellSaturated => FaultKind::LoadCellSaturated,
                FaultName::ExternalForce => {
                    let Some(force_n) = f.force_n.filter(|v| v.is_finite()) else {
                        return Err(check.fail(
                            FAULTS,
                            &key("force_n"),
                            f.force_n.map_or("missing".into(), |v| v.to_string()),
                            "a finite force, N (external_force needs it)",
                        ));
                    };
                    FaultKind::ExternalForce { force_n }
                }
                FaultName::SupplyLoss => FaultKind::SupplyLoss {
                    supply_pa: check.non_negative(
                        FAULTS,
                        &key("supply_pa"),
                        f.supply_pa.unwrap_or(0.0),
                    )?,
                },
                FaultName::StuckValve => FaultKind::StuckValve { chamber },
                FaultName::HostSilent => FaultKind::HostSilent,
            };
            faults.push(Fault {
                kind,
                start_s: f.start_s,
            });
        }
        if r.control == ControlMode::Continuous && (!faults.is_empty() || l.present) {
            return Err(check.fail(
                RUN,
                "control",
                "\"continuous\"",
                "\"sampled\": faults, the lock and the supervisor act in the board's loop",
            ));
        }

        Ok(Self {
            supervisor,
            faults,
            plant,
            law,
            estimator,
            trajectory,
            initial_position_m,
            mode: r.control,
            period_s,
            periods: rows.round() as u64,
            substeps: r.integrator_substeps,
            plant_integrator,
            seed: r.seed,
            metrics,
        })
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
    /// `metrics.json`: `exact`, `exact+adaptive`, `adaptive`, `fixed_step`, or
    /// `fixed_step_continuous` in continuous mode).
    pub fn run_reporting(&self) -> (Trace, &'static str) {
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
                    rows.push(TraceRow::from_tick(&state, rig.reading(), &sample));
                    if k < self.periods {
                        rig.advance();
                    }
                }
            }
            ControlMode::Continuous => self.run_continuous(&mut rig, &trajectory, &mut rows),
        }
        let integrator = match self.mode {
            ControlMode::Sampled => rig.integrator_used(),
            ControlMode::Continuous => "fixed_step_continuous",
        };
        (Trace { rows }, integrator)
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
        for k in 0..=self.periods {
            let t_s = k as f64 * self.period_s;
            let state = *rig.plant().state();
            let reading = *rig.read_sensors();
            let estimated_velocity = estimator.update(reading.position_m);
            let (reference, law, wanted, volts, regulated) = evaluate(rig.plant(), t_s);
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
            plant.step(regulated);
            for j in 1..substeps {
                let (.., regulated) = evaluate(plant, t_s + j as f64 * dt_s);
                plant.step(regulated);
            }
        }
    }
}
