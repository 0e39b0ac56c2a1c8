//! Identification of the rig from logs (thesis sections 3.2 and 4.5), done in software.
//!
//! Experiments ([`run_experiments`], open loop on the simulated rig; each writes one log):
//!
//! - `valve_step`: the piston held at the back stop, chamber 2's valve stepped from 0 to half
//!   the maximum pressure (section 3.2: the piston at the end so it cannot move);
//! - `constant_forward_Npsi`, `constant_backward_Npsi`: one chamber at a constant 15, 20, 25, 30,
//!   35 psi, the other vented, from rest at one end (section 4.5);
//! - `valve_prbs`: the same held piston, chamber 2 driven by a pseudo-random binary sequence
//!   (PRBS-9, 20 ms bits, 15 to 55 % of the maximum pressure) for a general fit of the valve;
//! - `ramp_forward`, `ramp_backward`: the pressure force raised slowly from zero until the piston
//!   breaks away.
//!
//! Fits ([`fit`]):
//!
//! - valve: first order plus dead time (eq. 3.9, MATLAB `procest` P1D): for each dead time on
//!   the sample grid, gain K in closed form and time constant tau by golden-section search on
//!   the squared error; the dead time of least error wins. 95 % intervals for K and tau from the
//!   Jacobian at the optimum (`s^2 (J'J)^-1`, t-quantile); for the dead time, +-1 sample;
//! - viscous and Coulomb friction per direction: eq. 3.5 with one chamber driven,
//!   `m x'' + mu_v x' + mu_c = F`, integrated twice from breakaway (v = 0) so that it is linear
//!   in (m, mu_v, mu_c) and needs no differentiation of the encoder; least squares over the five
//!   runs of a direction, F from the pressure sensor times the piston area. 95 % intervals from
//!   the regression (optimistic: the integrated residuals are correlated);
//! - static friction per direction: the pressure force at breakaway (the first encoder count
//!   change), from a line fitted to the force over the 0.3 s before it;
//! - the valve again from the PRBS run, by simulation error of the discrete model (a cross-check
//!   of the step fit, reported beside it).
//!
//! Logs are CSV with the columns `t_s, command1_pa, command2_pa, p1_sensor_pa, p2_sensor_pa,
//! encoder_counts, x_m`; `experiments.toml` beside them says what each is and the geometry.

use pneubench_core::program::{Chamber, OpenLoopProgram, ProgramKind};
use pneubench_core::signal_chain::SignalChain;
use pneubench_sim::Experiment;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Pascals per psi.
const PA_PER_PSI: f64 = 6_894.757_293_168_361;
/// The constant pressures of section 4.5, psi.
pub const CONSTANT_PRESSURES_PSI: [f64; 5] = [15.0, 20.0, 25.0, 30.0, 35.0];

/// What a log is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogKind {
    /// Valve step, piston held.
    ValveStep,
    /// Valve driven by a pseudo-random binary sequence, piston held.
    ValvePrbs,
    /// Constant pressure.
    ConstantPressure,
    /// Slow force ramp to breakaway.
    Ramp,
}

/// One log's description in `experiments.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogSpec {
    /// File name (CSV) beside `experiments.toml`.
    pub file: String,
    /// What it is.
    pub kind: LogKind,
    /// Chamber driven (1 forward, 2 backward).
    pub chamber: u8,
    /// Step time (valve step), s.
    #[serde(default)]
    pub step_time_s: f64,
}

/// `experiments.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Bore diameter, m.
    pub bore_diameter_m: f64,
    /// Rod diameter, m.
    pub rod_diameter_m: f64,
    /// Logs.
    pub logs: Vec<LogSpec>,
}

/// One row of a log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LogRow {
    /// Time, s.
    pub t_s: f64,
    /// Chamber 1 pressure command, Pa.
    pub command1_pa: f64,
    /// Chamber 2 pressure command, Pa.
    pub command2_pa: f64,
    /// Chamber 1 pressure sensor, Pa.
    pub p1_sensor_pa: f64,
    /// Chamber 2 pressure sensor, Pa.
    pub p2_sensor_pa: f64,
    /// Encoder count.
    pub encoder_counts: i64,
    /// Encoder position, m.
    pub x_m: f64,
}

/// A log and its description.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    /// Description.
    pub spec: LogSpec,
    /// Rows.
    pub rows: Vec<LogRow>,
}

/// Why identification failed.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    /// A file could not be read or written.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        cause: String,
    },
    /// A log cannot be fitted.
    #[error("{file}: {why}")]
    BadLog {
        /// The log.
        file: String,
        /// What is wrong and what the fit needs.
        why: String,
    },
}

/// A constant-pressure run ends this far from the end it moves toward, m.
pub const STOP_BEFORE_END_M: f64 = 0.045;

/// Where an experiment starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// At rest at the back stop (x = 0).
    BackStop,
    /// At rest at the front stop (x = stroke).
    FrontStop,
    /// At rest at mid-stroke.
    Middle,
}

/// One identification experiment: where it starts and the open-loop pressure program.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Its log.
    pub spec: LogSpec,
    /// Start.
    pub start: Start,
    /// The pressure program.
    pub program: OpenLoopProgram,
    /// End early once the piston is within [`STOP_BEFORE_END_M`] of the end it moves toward
    /// (so that it coasts to rest, vented, before the end, inside the supervisor's limits).
    pub stop_near_end: bool,
    /// End early this long after the first encoder change, s.
    pub stop_after_motion_s: Option<f64>,
}

/// The experiments of [`run_experiments`], for a rig.
pub fn plans(rig: &pneubench_core::RigParameters) -> Vec<Plan> {
    let max = rig.max_pressure_pa;
    let step_time_s = 0.05;
    let mut plans = vec![Plan {
        spec: LogSpec {
            file: "valve_step.csv".into(),
            kind: LogKind::ValveStep,
            chamber: 2,
            step_time_s,
        },
        start: Start::BackStop,
        program: OpenLoopProgram {
            chamber: Chamber::Two,
            kind: ProgramKind::Step,
            from_pa: 0.0,
            to_pa: (0.5 * max).round(),
            change_s: step_time_s,
            duration_s: 0.4,
        },
        stop_near_end: false,
        stop_after_motion_s: None,
    }];
    plans.push(Plan {
        spec: LogSpec {
            file: "valve_prbs.csv".into(),
            kind: LogKind::ValvePrbs,
            chamber: 2,
            step_time_s: 0.0,
        },
        start: Start::BackStop,
        program: OpenLoopProgram {
            chamber: Chamber::Two,
            kind: ProgramKind::Prbs,
            from_pa: (0.15 * max).round(),
            to_pa: (0.55 * max).round(),
            change_s: 0.02,
            duration_s: 2.0,
        },
        stop_near_end: false,
        stop_after_motion_s: None,
    });
    for (direction, chamber, start) in [
        ("forward", 1u8, Start::BackStop),
        ("backward", 2u8, Start::FrontStop),
    ] {
        for psi in CONSTANT_PRESSURES_PSI {
            let pressure = (psi * PA_PER_PSI).round();
            plans.push(Plan {
                spec: LogSpec {
                    file: format!("constant_{direction}_{psi:.0}psi.csv"),
                    kind: LogKind::ConstantPressure,
                    chamber,
                    step_time_s: 0.0,
                },
                start,
                program: OpenLoopProgram {
                    chamber: program_chamber(chamber),
                    kind: ProgramKind::Step,
                    from_pa: pressure,
                    to_pa: pressure,
                    change_s: 0.0,
                    duration_s: 1.0,
                },
                stop_near_end: true,
                stop_after_motion_s: None,
            });
        }
        // A slow ramp of the pressure force, 1 N/s, from mid-stroke.
        let area = if chamber == 1 {
            rig.bore_area_m2()
        } else {
            rig.rod_side_area_m2()
        };
        let duration_s = 6.0;
        plans.push(Plan {
            spec: LogSpec {
                file: format!("ramp_{direction}.csv"),
                kind: LogKind::Ramp,
                chamber,
                step_time_s: 0.0,
            },
            start: Start::Middle,
            program: OpenLoopProgram {
                chamber: program_chamber(chamber),
                kind: ProgramKind::Ramp,
                from_pa: 0.0,
                to_pa: (duration_s / area).round().min(max),
                change_s: 0.0,
                duration_s,
            },
            stop_near_end: false,
            stop_after_motion_s: Some(0.05),
        });
    }
    plans
}

/// The chamber of a log's chamber number (1, else 2).
fn program_chamber(chamber: u8) -> Chamber {
    if chamber == 1 {
        Chamber::One
    } else {
        Chamber::Two
    }
}

/// Whether a plan's run is over after `row` (given its first row).
fn plan_done(
    plan: &Plan,
    first: &LogRow,
    row: &LogRow,
    period_s: f64,
    moved_at: &mut Option<f64>,
    stroke_m: f64,
) -> bool {
    if row.t_s > plan.program.duration_s + 1e-9 {
        return true;
    }
    if plan.stop_near_end {
        let near = if plan.program.chamber == Chamber::One {
            row.x_m > stroke_m - STOP_BEFORE_END_M
        } else {
            row.x_m < STOP_BEFORE_END_M
        };
        if near && row.t_s > 10.0 * period_s {
            return true;
        }
    }
    if let Some(after) = plan.stop_after_motion_s {
        if moved_at.is_none() && row.encoder_counts != first.encoder_counts {
            *moved_at = Some(row.t_s);
        }
        if moved_at.is_some_and(|m| row.t_s > m + after) {
            return true;
        }
    }
    false
}

fn manifest_of(rig: &pneubench_core::RigParameters, logs: &[Log]) -> Manifest {
    Manifest {
        bore_diameter_m: rig.bore_diameter_m,
        rod_diameter_m: rig.rod_diameter_m,
        logs: logs.iter().map(|l| l.spec.clone()).collect(),
    }
}

/// Runs the identification experiments open loop on the simulated rig of `experiment`.
pub fn run_experiments(experiment: &Experiment) -> (Manifest, Vec<Log>) {
    let rig_parameters = experiment.plant.rig;
    let chain = SignalChain::new(&rig_parameters);
    let stroke = rig_parameters.stroke_m;
    let period = experiment.period_s;
    let mut logs = Vec::new();
    for plan in plans(&rig_parameters) {
        let mut e = experiment.clone();
        e.initial_position_m = match plan.start {
            Start::BackStop => 0.0,
            Start::FrontStop => stroke,
            Start::Middle => 0.5 * stroke,
        };
        e.faults.clear();
        let mut rig = e.rig();
        let mut rows: Vec<LogRow> = Vec::new();
        let mut moved_at = None;
        loop {
            let t_s = rig.t_s();
            let command = plan.program.pressures_at(t_s);
            let reading = *rig.read_sensors();
            pneubench_core::board::ValveOutputs::write_volts(
                &mut rig,
                [
                    chain.pressure_to_voltage_v(command[0]),
                    chain.pressure_to_voltage_v(command[1]),
                ],
            );
            rig.advance();
            let row = LogRow {
                t_s,
                command1_pa: command[0],
                command2_pa: command[1],
                p1_sensor_pa: reading.chamber1_pa,
                p2_sensor_pa: reading.chamber2_pa,
                encoder_counts: reading.encoder_counts,
                x_m: reading.position_m,
            };
            let done = rows
                .first()
                .is_some_and(|first| plan_done(&plan, first, &row, period, &mut moved_at, stroke));
            rows.push(row);
            if done {
                break;
            }
        }
        logs.push(Log {
            spec: plan.spec,
            rows,
        });
    }
    (manifest_of(&rig_parameters, &logs), logs)
}

/// Runs the identification experiments on a board through the host: each starts with the
/// piston brought to its start (pushed toward a stop open loop at 5 % of the maximum pressure
/// for 1.5 s, until it rests there or the supervisor's stroke limit stops it a few mm short;
/// for the ramps, from there pushed forward as gently for 0.45 s), then
/// runs its pressure program (`olrn`) while the board streams its samples. A fault the
/// supervisor latches on the way (the end of a constant-pressure run reaching the stroke
/// limit) ends that run's log and is cleared before the next.
/// `rig` is the board's cylinder (geometry and maximum pressure).
pub fn run_on_board<L: pneubench_link::Link>(
    client: &mut pneubench_host::Client<L>,
    rig: &pneubench_core::RigParameters,
    period_s: f64,
) -> Result<(Manifest, Vec<Log>), pneubench_host::HostError> {
    use pneubench_core::supervisor::FaultCode;
    use pneubench_protocol::StreamMode;
    const AXIS: u8 = 0;
    let max = rig.max_pressure_pa;
    let stroke = rig.stroke_m;
    client.ping()?;
    let counts_per_m = client.info(AXIS)?.counts_per_m().unwrap_or(1e6);
    let olrn =
        |client: &mut pneubench_host::Client<L>, p: &OpenLoopProgram| client.open_loop(AXIS, p);
    // Collects the samples of the running program until `done` says so or the board stops.
    let collect = |client: &mut pneubench_host::Client<L>,
                   plan: Option<&Plan>,
                   duration_s: f64,
                   stop_on_fault: bool|
     -> Result<(Vec<LogRow>, bool), pneubench_host::HostError> {
        let mut rows: Vec<LogRow> = Vec::new();
        let mut faulted = false;
        let mut moved_at = None;
        client.clear_async();
        client.set_stream(StreamMode::Asynchronous, 1)?;
        while let Some(sample) = client.next_sample(std::time::Duration::from_secs(2))? {
            if !sample.is_running() && !sample.is_faulted() {
                continue;
            }
            let t_s = f64::from(sample.tick) * period_s;
            let command = plan.map_or([0.0; 2], |p| p.program.pressures_at(t_s));
            let row = LogRow {
                t_s,
                command1_pa: command[0],
                command2_pa: command[1],
                p1_sensor_pa: f64::from(sample.pressures_pa[0]),
                p2_sensor_pa: f64::from(sample.pressures_pa[1]),
                encoder_counts: i64::from(sample.encoder_counts),
                x_m: f64::from(sample.encoder_counts) / counts_per_m,
            };
            let finished = match plan {
                Some(plan) => rows.first().is_some_and(|first| {
                    plan_done(plan, first, &row, period_s, &mut moved_at, stroke)
                }),
                None => false,
            };
            rows.push(row);
            faulted |= sample.is_faulted();
            if finished || (stop_on_fault && sample.is_faulted()) || t_s >= duration_s {
                break;
            }
        }
        client.stop(AXIS)?;
        client.set_stream(StreamMode::Off, 1)?;
        client.clear_latched_fault(AXIS)?;
        Ok((rows, faulted))
    };
    // Both chambers vented for 0.3 s, until one such rest passes without a fault: the piston
    // comes to rest (a run may end in the supervisor's safe state with the piston still moving).
    let settle = |client: &mut pneubench_host::Client<L>| -> Result<(), pneubench_host::HostError> {
        for _ in 0..5 {
            olrn(
                client,
                &OpenLoopProgram {
                    chamber: Chamber::One,
                    kind: ProgramKind::Step,
                    from_pa: 0.0,
                    to_pa: 0.0,
                    change_s: 0.0,
                    duration_s: 0.3,
                },
            )?;
            let (_, faulted) = collect(client, None, 0.3, false)?;
            if !faulted {
                return Ok(());
            }
        }
        Ok(())
    };
    let push_to = |client: &mut pneubench_host::Client<L>,
                   chamber: Chamber|
     -> Result<(), pneubench_host::HostError> {
        let p = (0.05 * max).round();
        olrn(
            client,
            &OpenLoopProgram {
                chamber,
                kind: ProgramKind::Step,
                from_pa: p,
                to_pa: p,
                change_s: 0.0,
                duration_s: 1.5,
            },
        )?;
        collect(client, None, 1.5, false)?;
        settle(client)
    };
    client.stop(AXIS)?;
    client.set_rate_hz(1.0 / period_s)?;
    let mut logs = Vec::new();
    for plan in plans(rig) {
        match plan.start {
            Start::BackStop => push_to(client, Chamber::Two)?,
            Start::FrontStop => push_to(client, Chamber::One)?,
            Start::Middle => {
                // From the back stop, a gentle open-loop push forward, then rest.
                push_to(client, Chamber::Two)?;
                let p = (0.05 * max).round();
                olrn(
                    client,
                    &OpenLoopProgram {
                        chamber: Chamber::One,
                        kind: ProgramKind::Step,
                        from_pa: p,
                        to_pa: p,
                        change_s: 0.0,
                        duration_s: 0.45,
                    },
                )?;
                collect(client, None, 0.45, false)?;
                settle(client)?;
            }
        }
        if client.status(AXIS)?.fault != FaultCode::None {
            client.clear_fault(AXIS)?;
        }
        olrn(client, &plan.program)?;
        let (rows, _) = collect(client, Some(&plan), plan.program.duration_s, true)?;
        settle(client)?;
        logs.push(Log {
            spec: plan.spec,
            rows,
        });
    }
    Ok((manifest_of(rig, &logs), logs))
}

fn io_error(path: &Path, cause: &dyn std::fmt::Display) -> IdentifyError {
    IdentifyError::Io {
        path: path.display().to_string(),
        cause: cause.to_string(),
    }
}

/// Writes the manifest and the logs into `dir`.
pub fn write(dir: &Path, manifest: &Manifest, logs: &[Log]) -> Result<(), IdentifyError> {
    let io = io_error;
    std::fs::create_dir_all(dir).map_err(|e| io(dir, &e))?;
    for log in logs {
        let path = dir.join(&log.spec.file);
        let mut writer = csv::Writer::from_path(&path).map_err(|e| io(&path, &e))?;
        for row in &log.rows {
            writer.serialize(row).map_err(|e| io(&path, &e))?;
        }
        writer.flush().map_err(|e| io(&path, &e))?;
    }
    let path = dir.join("experiments.toml");
    let text = toml::to_string(manifest).map_err(|e| io(&path, &e))?;
    std::fs::write(&path, text).map_err(|e| io(&path, &e))
}

/// Reads `dir/experiments.toml` and its logs.
pub fn read(dir: &Path) -> Result<(Manifest, Vec<Log>), IdentifyError> {
    let path = dir.join("experiments.toml");
    let io = io_error;
    let text = std::fs::read_to_string(&path).map_err(|e| io(&path, &e))?;
    let manifest: Manifest = toml::from_str(&text).map_err(|e| io(&path, &e))?;
    let mut logs = Vec::new();
    for spec in &manifest.logs {
        let path = dir.join(&spec.file);
        let bad = |why: String| IdentifyError::BadLog {
            file: path.display().to_string(),
            why,
        };
        let mut reader = csv::Reader::from_path(&path).map_err(|e| io(&path, &e))?;
        let headers = reader.headers().map_err(|e| io(&path, &e))?.clone();
        let needed = [
            "t_s",
            "command1_pa",
            "command2_pa",
            "p1_sensor_pa",
            "p2_sensor_pa",
            "encoder_counts",
            "x_m",
        ];
        let missing: Vec<&str> = needed
            .iter()
            .copied()
            .filter(|c| !headers.iter().any(|h| h == *c))
            .collect();
        if !missing.is_empty() {
            return Err(bad(format!(
                "missing column(s) {}; a log needs {}",
                missing.join(", "),
                needed.join(", ")
            )));
        }
        let mut rows = Vec::new();
        for (line, row) in reader.deserialize::<LogRow>().enumerate() {
            let row = row.map_err(|e| bad(format!("row {}: {e}", line + 2)))?;
            let values = [
                row.t_s,
                row.command1_pa,
                row.command2_pa,
                row.p1_sensor_pa,
                row.p2_sensor_pa,
                row.x_m,
            ];
            if values.iter().any(|v| !v.is_finite()) {
                return Err(bad(format!(
                    "row {}: a value is not a finite number (NaN or infinite); the fit needs finite samples",
                    line + 2
                )));
            }
            rows.push(row);
        }
        logs.push(Log {
            spec: spec.clone(),
            rows,
        });
    }
    Ok((manifest, logs))
}

/// An estimate with its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// Value.
    pub value: f64,
    /// Lower end of the 95 % interval.
    pub ci95_low: f64,
    /// Upper end.
    pub ci95_high: f64,
}

impl Estimate {
    fn pm(value: f64, half: f64) -> Self {
        Self {
            value,
            ci95_low: value - half,
            ci95_high: value + half,
        }
    }
}

/// The fitted parameters, keyed as `[plant]` keys, with residuals.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimates {
    /// `valve_gain`.
    pub valve_gain: Estimate,
    /// `valve_time_constant_s`.
    pub valve_time_constant_s: Estimate,
    /// `valve_dead_time_s`.
    pub valve_dead_time_s: Estimate,
    /// `viscous_friction_ns_per_m` (forward).
    pub viscous_friction_ns_per_m: Estimate,
    /// `viscous_friction_backward_ns_per_m`.
    pub viscous_friction_backward_ns_per_m: Estimate,
    /// `coulomb_friction_n` (forward).
    pub coulomb_friction_n: Estimate,
    /// `coulomb_friction_backward_n`.
    pub coulomb_friction_backward_n: Estimate,
    /// `static_friction_n` (forward).
    pub static_friction_n: Estimate,
    /// `static_friction_backward_n`.
    pub static_friction_backward_n: Estimate,
    /// RMS residual of the valve fit, Pa.
    pub valve_residual_rms_pa: f64,
    /// The valve from the PRBS run (a cross-check of the step fit): gain, time constant (s),
    /// dead time (s), RMS residual (Pa).
    pub prbs_valve: Option<[f64; 4]>,
    /// RMS residual of the friction fits (double-integrated force), N s^2 (forward, backward).
    pub friction_residual_rms_n: [f64; 2],
}

/// Two-sided 95 % Student t quantile for `dof` degrees of freedom.
fn t95(dof: usize) -> f64 {
    const TABLE: [f64; 10] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    ];
    if dof == 0 {
        f64::INFINITY
    } else if dof <= 10 {
        TABLE[dof - 1]
    } else {
        1.96 + 2.5 / dof as f64
    }
}

/// First order plus dead time: step of size `u` at `t0`: `K u (1 - exp(-(t - t0 - d) / tau))`.
fn fopdt(t: f64, step_s: f64, u: f64, gain: f64, tau: f64, dead: f64) -> f64 {
    let s = t - step_s - dead;
    if s <= 0.0 {
        0.0
    } else {
        gain * u * (1.0 - (-s / tau).exp())
    }
}

/// The driven chamber's commands and measured pressures of a valve log.
fn valve_series(log: &Log) -> (Vec<f64>, Vec<f64>) {
    log.rows
        .iter()
        .map(|r| {
            if log.spec.chamber == 1 {
                (r.command1_pa, r.p1_sensor_pa)
            } else {
                (r.command2_pa, r.p2_sensor_pa)
            }
        })
        .unzip()
}

/// The minimum of a unimodal `cost` over `[a, b]` by golden-section search (one new
/// evaluation per iteration).
fn golden_section(mut a: f64, mut b: f64, iterations: usize, cost: impl Fn(f64) -> f64) -> f64 {
    let golden = 0.618_033_988_749_894_9;
    let (mut c, mut d) = (b - golden * (b - a), a + golden * (b - a));
    let (mut fc, mut fd) = (cost(c), cost(d));
    for _ in 0..iterations {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - golden * (b - a);
            fc = cost(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + golden * (b - a);
            fd = cost(d);
        }
    }
    0.5 * (a + b)
}

struct ValveFit {
    gain: f64,
    tau: f64,
    dead: f64,
    sse: f64,
}

fn fit_valve(log: &Log) -> Result<(Estimate, Estimate, Estimate, f64), IdentifyError> {
    let bad = |why: &str| IdentifyError::BadLog {
        file: log.spec.file.clone(),
        why: why.to_string(),
    };
    let rows = &log.rows;
    if rows.len() < 50 {
        return Err(bad("too short: a valve step needs at least 50 samples"));
    }
    let (command, measured) = valve_series(log);
    let u = command.iter().copied().fold(0.0, f64::max);
    if u <= 0.0 {
        return Err(bad("no step: the command never rises above 0"));
    }
    let step_s = rows
        .iter()
        .zip(&command)
        .find(|(_, c)| **c > 0.5 * u)
        .map(|(r, _)| r.t_s)
        .unwrap_or(log.spec.step_time_s);
    let period = (rows[rows.len() - 1].t_s - rows[0].t_s) / (rows.len() - 1) as f64;
    let times: Vec<f64> = rows.iter().map(|r| r.t_s).collect();
    if measured.iter().copied().fold(0.0, f64::max) < 0.1 * u {
        return Err(bad(
            "the pressure never follows the command: the valve step needs a response",
        ));
    }
    let sse_for = |gain: f64, tau: f64, dead: f64| -> f64 {
        times
            .iter()
            .zip(&measured)
            .map(|(t, y)| (y - fopdt(*t, step_s, u, gain, tau, dead)).powi(2))
            .sum()
    };
    // For fixed tau and dead time, the best gain is linear least squares.
    let best_gain = |tau: f64, dead: f64| -> f64 {
        let (num, den) = times
            .iter()
            .zip(&measured)
            .fold((0.0, 0.0), |(n, d), (t, y)| {
                let basis = fopdt(*t, step_s, u, 1.0, tau, dead);
                (n + basis * y, d + basis * basis)
            });
        if den > 0.0 { num / den } else { 0.0 }
    };
    let fit_tau = |dead: f64| -> ValveFit {
        // Golden section on log(tau) over 0.1 ms .. 1 s.
        let cost = |log_tau: f64| {
            let tau = log_tau.exp();
            sse_for(best_gain(tau, dead), tau, dead)
        };
        let tau = golden_section((1e-4f64).ln(), (1.0f64).ln(), 80, cost).exp();
        let gain = best_gain(tau, dead);
        ValveFit {
            gain,
            tau,
            dead,
            sse: sse_for(gain, tau, dead),
        }
    };
    let max_dead_samples = ((times[times.len() - 1] - step_s) * 0.5 / period) as usize;
    let best = (0..=max_dead_samples.min(200))
        .map(|n| fit_tau(n as f64 * period))
        .min_by(|x, y| x.sse.total_cmp(&y.sse))
        .ok_or_else(|| bad("no dead time candidate"))?;
    // Intervals from the Jacobian of the model in (gain, tau).
    let (mut jtj, mut n) = ([[0.0f64; 2]; 2], 0usize);
    for t in &times {
        let h = 1e-6;
        let f0 = fopdt(*t, step_s, u, best.gain, best.tau, best.dead);
        let dg = (fopdt(*t, step_s, u, best.gain * (1.0 + h), best.tau, best.dead) - f0)
            / (best.gain * h);
        let dt = (fopdt(*t, step_s, u, best.gain, best.tau * (1.0 + h), best.dead) - f0)
            / (best.tau * h);
        jtj[0][0] += dg * dg;
        jtj[0][1] += dg * dt;
        jtj[1][1] += dt * dt;
        n += 1;
    }
    let dof = n.saturating_sub(3).max(1);
    let s2 = best.sse / dof as f64;
    let det = jtj[0][0] * jtj[1][1] - jtj[0][1] * jtj[0][1];
    let (var_gain, var_tau) = if det > 0.0 {
        (s2 * jtj[1][1] / det, s2 * jtj[0][0] / det)
    } else {
        (f64::INFINITY, f64::INFINITY)
    };
    let t = t95(dof);
    Ok((
        Estimate::pm(best.gain, t * var_gain.sqrt()),
        Estimate::pm(best.tau, t * var_tau.sqrt()),
        Estimate::pm(best.dead, period),
        (best.sse / n as f64).sqrt(),
    ))
}

/// The valve's first-order-plus-dead-time model fitted to any input (here the PRBS) by
/// simulation error: for a dead time of `d` samples and a time constant tau, the discrete
/// response to the held commands, `p[k+1] = K u[k-d] + (p[k] - K u[k-d]) exp(-T / tau)`, is
/// linear in K (closed form); tau by golden section, d on the grid. Exact for commands held
/// over each period.
fn fit_valve_general(log: &Log) -> Result<(f64, f64, f64, f64), IdentifyError> {
    let bad = |why: &str| IdentifyError::BadLog {
        file: log.spec.file.clone(),
        why: why.to_string(),
    };
    let rows = &log.rows;
    if rows.len() < 100 {
        return Err(bad("too short: a PRBS fit needs at least 100 samples"));
    }
    let (command, measured) = valve_series(log);
    let period = (rows[rows.len() - 1].t_s - rows[0].t_s) / (rows.len() - 1) as f64;
    let unit_response = |tau: f64, delay: usize| -> Vec<f64> {
        let retain = (-period / tau).exp();
        let mut p = measured[0];
        let mut out = Vec::with_capacity(command.len());
        for k in 0..command.len() {
            out.push(p);
            let u = if k >= delay { command[k - delay] } else { 0.0 };
            p = u + (p - u) * retain;
        }
        out
    };
    let sse_gain = |tau: f64, delay: usize| -> (f64, f64) {
        // Unit-gain response r with the initial pressure removed; K from least squares.
        let r = unit_response(tau, delay);
        let (num, den) = r
            .iter()
            .zip(&measured)
            .fold((0.0, 0.0), |(n, d), (ri, y)| (n + ri * y, d + ri * ri));
        let gain = if den > 0.0 { num / den } else { 0.0 };
        let sse = r
            .iter()
            .zip(&measured)
            .map(|(ri, y)| (y - gain * ri).powi(2))
            .sum();
        (sse, gain)
    };
    let mut best = (f64::INFINITY, 0.0, 0.0, 0usize);
    for delay in 0..=100usize.min(rows.len() / 4) {
        let cost = |log_tau: f64| sse_gain(log_tau.exp(), delay).0;
        let tau = golden_section((1e-4f64).ln(), (1.0f64).ln(), 60, cost).exp();
        let (sse, gain) = sse_gain(tau, delay);
        if sse < best.0 {
            best = (sse, gain, tau, delay);
        }
    }
    let (sse, gain, tau, delay) = best;
    Ok((
        gain,
        tau,
        delay as f64 * period,
        (sse / rows.len() as f64).sqrt(),
    ))
}

/// The regression rows of a constant-pressure log: from breakaway (the pressure force reaching
/// the static friction `static_n`, fitted from the ramps; v = 0) on, the motion integrated
/// twice,
///
/// ```text
/// G(t) = int int F dt dt = m (x - x0) + mu_v int (x - x0) dt + mu_c (t - t0)^2 / 2
/// ```
///
/// which is linear in (m, mu_v, mu_c) and needs no differentiation of the quantized encoder.
fn integrated_rows(
    log: &Log,
    area_m2: f64,
    static_n: f64,
) -> Result<Vec<([f64; 3], f64)>, IdentifyError> {
    let bad = |why: &str| IdentifyError::BadLog {
        file: log.spec.file.clone(),
        why: why.to_string(),
    };
    let rows = &log.rows;
    if rows.len() < 40 {
        return Err(bad(
            "too short: a constant-pressure run needs at least 40 samples",
        ));
    }
    let first = rows[0].encoder_counts;
    let Some(moving) = rows.iter().position(|r| r.encoder_counts != first) else {
        return Err(bad(
            "no motion: the encoder never changed; the friction fit needs the piston to move",
        ));
    };
    if (rows[rows.len() - 1].x_m - rows[0].x_m).abs() < 0.005 {
        return Err(bad(
            "no motion: the piston moved less than 5 mm; the friction fit needs a longer run",
        ));
    }
    // From the breakaway: the last sample before the pressure force passes the static
    // friction (the piston is at rest there, v = 0); the first count change comes later, once
    // it has already picked up speed.
    let force_of = |r: &LogRow| {
        (if log.spec.chamber == 1 {
            r.p1_sensor_pa
        } else {
            r.p2_sensor_pa
        }) * area_m2
    };
    // The crossing is taken on a 5-sample mean, so that sensor noise does not set it early.
    let smoothed = |i: usize| {
        let window = &rows[i.saturating_sub(2)..(i + 3).min(rows.len())];
        window.iter().map(force_of).sum::<f64>() / window.len() as f64
    };
    let start = (0..=moving)
        .find(|&i| smoothed(i) >= static_n)
        .unwrap_or(moving)
        .saturating_sub(1);
    let (t0, x0) = (rows[start].t_s, rows[start].x_m);
    let direction = if rows[rows.len() - 1].x_m >= x0 {
        1.0
    } else {
        -1.0
    };
    let force = |r: &LogRow| {
        (if log.spec.chamber == 1 {
            r.p1_sensor_pa
        } else {
            r.p2_sensor_pa
        }) * area_m2
    };
    let (mut inner, mut outer, mut x_integral) = (0.0, 0.0, 0.0);
    let mut out = Vec::new();
    for pair in rows[start..].windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let dt = b.t_s - a.t_s;
        let inner_before = inner;
        inner += 0.5 * (force(a) + force(b)) * dt;
        outer += 0.5 * (inner_before + inner) * dt;
        x_integral += 0.5 * ((a.x_m - x0) + (b.x_m - x0)) * dt * direction;
        let t = b.t_s - t0;
        out.push(([direction * (b.x_m - x0), x_integral, 0.5 * t * t], outer));
    }
    Ok(out)
}

/// Least squares of y on `N` regressors: coefficients, standard errors, residual RMS.
fn least_squares<const N: usize>(rows: &[([f64; N], f64)]) -> Option<([f64; N], [f64; N], f64)> {
    let mut a = [[0.0f64; N]; N];
    let mut b = [0.0f64; N];
    for (x, y) in rows {
        for i in 0..N {
            b[i] += x[i] * y;
            for j in 0..N {
                a[i][j] += x[i] * x[j];
            }
        }
    }
    // Scale for conditioning, then invert by Gauss-Jordan with partial pivoting.
    let scale: [f64; N] = std::array::from_fn(|i| a[i][i].sqrt().max(1e-300));
    let mut m = vec![vec![0.0f64; 2 * N]; N];
    for i in 0..N {
        for j in 0..N {
            m[i][j] = a[i][j] / (scale[i] * scale[j]);
        }
        m[i][N + i] = 1.0;
    }
    for col in 0..N {
        let pivot = (col..N).max_by(|&p, &q| m[p][col].abs().total_cmp(&m[q][col].abs()))?;
        if m[pivot][col].abs() < 1e-13 {
            return None;
        }
        m.swap(col, pivot);
        let d = m[col][col];
        for v in m[col].iter_mut() {
            *v /= d;
        }
        for row in 0..N {
            if row != col {
                let f = m[row][col];
                let pivot_row = m[col].clone();
                for (v, p) in m[row].iter_mut().zip(pivot_row) {
                    *v -= f * p;
                }
            }
        }
    }
    let inverse = |i: usize, j: usize| m[i][N + j] / (scale[i] * scale[j]);
    let coefficients: [f64; N] =
        std::array::from_fn(|i| (0..N).map(|j| inverse(i, j) * b[j]).sum());
    let sse: f64 = rows
        .iter()
        .map(|(x, y)| (y - (0..N).map(|i| coefficients[i] * x[i]).sum::<f64>()).powi(2))
        .sum();
    let dof = rows.len().saturating_sub(N).max(1) as f64;
    let s2 = sse / dof;
    let errors: [f64; N] = std::array::from_fn(|i| (s2 * inverse(i, i)).sqrt());
    Some((coefficients, errors, (sse / rows.len() as f64).sqrt()))
}

/// The pressure force at breakaway, from a ramp log.
fn breakaway_force(log: &Log, area_m2: f64) -> Result<(f64, f64), IdentifyError> {
    let bad = |why: &str| IdentifyError::BadLog {
        file: log.spec.file.clone(),
        why: why.to_string(),
    };
    let rows = &log.rows;
    let first = rows.first().ok_or_else(|| bad("empty"))?.encoder_counts;
    let at = rows.iter().position(|r| r.encoder_counts != first).ok_or_else(|| bad("no motion: the piston never broke away; the static-friction fit needs a ramp that moves it"))?;
    let t_break = rows[at].t_s;
    let window: Vec<&LogRow> = rows[..at]
        .iter()
        .filter(|r| r.t_s >= t_break - 0.3)
        .collect();
    if window.len() < 20 {
        return Err(bad(
            "too short: the static-friction fit needs 0.3 s of ramp before breakaway",
        ));
    }
    let pressure = |r: &LogRow| {
        if log.spec.chamber == 1 {
            r.p1_sensor_pa
        } else {
            r.p2_sensor_pa
        }
    };
    let nf = window.len() as f64;
    let tm = window.iter().map(|r| r.t_s).sum::<f64>() / nf;
    let pm = window.iter().map(|r| pressure(r)).sum::<f64>() / nf;
    let sxx = window.iter().map(|r| (r.t_s - tm).powi(2)).sum::<f64>();
    let slope = window
        .iter()
        .map(|r| (r.t_s - tm) * (pressure(r) - pm))
        .sum::<f64>()
        / sxx;
    let at_break = pm + slope * (t_break - tm);
    let residual = (window
        .iter()
        .map(|r| (pressure(r) - pm - slope * (r.t_s - tm)).powi(2))
        .sum::<f64>()
        / (nf - 2.0))
        .sqrt();
    let half = t95(window.len() - 2) * residual * (1.0 / nf + (t_break - tm).powi(2) / sxx).sqrt();
    // The force rises by slope * period while the first count is being crossed: half a period.
    Ok((at_break * area_m2, half * area_m2))
}

/// Fits every parameter the logs allow.
pub fn fit(manifest: &Manifest, logs: &[Log]) -> Result<Estimates, IdentifyError> {
    let a1 = std::f64::consts::FRAC_PI_4 * manifest.bore_diameter_m.powi(2);
    let a2 = std::f64::consts::FRAC_PI_4
        * (manifest.bore_diameter_m.powi(2) - manifest.rod_diameter_m.powi(2));
    let need = |what: &str| IdentifyError::BadLog {
        file: "experiments.toml".into(),
        why: format!("no {what} log: run `pneubench identify run` first"),
    };
    let step = logs
        .iter()
        .find(|l| l.spec.kind == LogKind::ValveStep)
        .ok_or_else(|| need("valve_step"))?;
    let (valve_gain, valve_time_constant_s, valve_dead_time_s, valve_residual_rms_pa) =
        fit_valve(step)?;
    let prbs_valve = match logs.iter().find(|l| l.spec.kind == LogKind::ValvePrbs) {
        Some(log) => {
            let (gain, tau, dead, rms) = fit_valve_general(log)?;
            Some([gain, tau, dead, rms])
        }
        None => None,
    };
    let mut friction = Vec::new();
    let mut residuals = [0.0; 2];
    for (index, chamber) in [1u8, 2].into_iter().enumerate() {
        let area = if chamber == 1 { a1 } else { a2 };
        let ramp = logs
            .iter()
            .find(|l| l.spec.kind == LogKind::Ramp && l.spec.chamber == chamber)
            .ok_or_else(|| need(&format!("ramp (chamber {chamber})")))?;
        let (static_n, static_ci) = breakaway_force(ramp, area)?;
        let runs: Vec<&Log> = logs
            .iter()
            .filter(|l| l.spec.kind == LogKind::ConstantPressure && l.spec.chamber == chamber)
            .collect();
        if runs.len() < 2 {
            return Err(need(&format!(
                "set of two or more constant-pressure (chamber {chamber})"
            )));
        }
        let mut rows = Vec::new();
        for run in runs {
            rows.extend(integrated_rows(run, area, static_n)?);
        }
        let Some(([_mass, viscous, coulomb], errors, rms)) = least_squares(&rows) else {
            return Err(IdentifyError::BadLog {
                file: "experiments.toml".into(),
                why: format!(
                    "the chamber {chamber} runs do not determine mass, viscous and Coulomb friction (too alike)"
                ),
            });
        };
        residuals[index] = rms;
        let t = 1.96;
        let (viscous_ci, coulomb_ci) = (t * errors[1], t * errors[2]);
        friction.push((
            Estimate::pm(viscous, viscous_ci),
            Estimate::pm(coulomb, coulomb_ci),
            Estimate::pm(static_n, static_ci),
        ));
    }
    Ok(Estimates {
        valve_gain,
        valve_time_constant_s,
        valve_dead_time_s,
        viscous_friction_ns_per_m: friction[0].0,
        viscous_friction_backward_ns_per_m: friction[1].0,
        coulomb_friction_n: friction[0].1,
        coulomb_friction_backward_n: friction[1].1,
        static_friction_n: friction[0].2,
        static_friction_backward_n: friction[1].2,
        valve_residual_rms_pa,
        prbs_valve,
        friction_residual_rms_n: residuals,
    })
}

impl Estimates {
    /// The estimates as a `[plant]` TOML section, intervals in comments.
    pub fn to_plant_toml(&self) -> String {
        let rows: [(&str, &Estimate); 9] = [
            ("valve_gain", &self.valve_gain),
            ("valve_time_constant_s", &self.valve_time_constant_s),
            ("valve_dead_time_s", &self.valve_dead_time_s),
            ("viscous_friction_ns_per_m", &self.viscous_friction_ns_per_m),
            (
                "viscous_friction_backward_ns_per_m",
                &self.viscous_friction_backward_ns_per_m,
            ),
            ("coulomb_friction_n", &self.coulomb_friction_n),
            (
                "coulomb_friction_backward_n",
                &self.coulomb_friction_backward_n,
            ),
            ("static_friction_n", &self.static_friction_n),
            (
                "static_friction_backward_n",
                &self.static_friction_backward_n,
            ),
        ];
        let mut out = String::from(
            "# Identified by pneubench identify fit; 95 % intervals in the comments.\n[plant]\n",
        );
        for (key, e) in rows {
            out += &format!(
                "{key} = {:.6}    # [{:.6}, {:.6}]\n",
                e.value, e.ci95_low, e.ci95_high
            );
        }
        out += &format!(
            "# residuals: valve {:.0} Pa RMS; friction fits {:.3e} N s^2 (forward), {:.3e} N s^2 (backward) RMS\n",
            self.valve_residual_rms_pa,
            self.friction_residual_rms_n[0],
            self.friction_residual_rms_n[1]
        );
        if let Some([gain, tau, dead, rms]) = self.prbs_valve {
            out += &format!(
                "# cross-check from the PRBS run: valve_gain {gain:.6}, valve_time_constant_s {tau:.6}, valve_dead_time_s {dead:.6} ({rms:.0} Pa RMS)\n"
            );
        }
        out
    }
}
