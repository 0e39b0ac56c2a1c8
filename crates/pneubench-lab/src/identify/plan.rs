//! The experiment plans: where each identification experiment starts, its open-loop pressure
//! program, and when its run ends. Both runners (the simulated rig, the board) run these.

use super::{LogKind, LogRow, LogSpec};
use pneubench_core::program::{Chamber, OpenLoopProgram, ProgramKind};

/// Pascals per psi.
const PA_PER_PSI: f64 = 6_894.757_293_168_361;
/// The constant pressures of section 4.5, psi.
pub const CONSTANT_PRESSURES_PSI: [f64; 5] = [15.0, 20.0, 25.0, 30.0, 35.0];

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

/// The experiments of [`run_experiments`](super::run_experiments), for a rig.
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
    // Short pulses from vent, one chamber at a time, the piston held at the stop it pushes
    // toward (see `pulse`).
    for (chamber, start) in [(2u8, Start::BackStop), (1u8, Start::FrontStop)] {
        for length_s in super::PULSE_LENGTHS_S {
            plans.push(Plan {
                spec: LogSpec {
                    file: format!("vent_pulse_chamber{chamber}_{:.0}ms.csv", length_s * 1e3),
                    kind: LogKind::VentPulse,
                    chamber,
                    step_time_s: 0.0,
                },
                start,
                program: OpenLoopProgram {
                    chamber: program_chamber(chamber),
                    kind: ProgramKind::Step,
                    from_pa: (0.5 * max).round(),
                    to_pa: 0.0,
                    // A microsecond short, so that rounding on the sample grid cannot add one.
                    change_s: length_s - 1e-6,
                    duration_s: 0.25,
                },
                stop_near_end: false,
                stop_after_motion_s: None,
            });
        }
    }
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
pub(super) fn plan_done(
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
