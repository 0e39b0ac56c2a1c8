//! The identification experiments on a board, through the host: the [`plans`] run as open-loop
//! pressure programs (`olrn`) while the board streams its samples.
//!
//! This runner speaks to the board through the host's typed client (`open_loop`, `set_stream`,
//! `next_sample`, `stop`, `set_rate_hz`, `clear_fault`); it shares the plans, the end-of-run rule and the log types with the
//! simulator runner.

use super::log::manifest_of;
use super::plan::plan_done;
use super::{Log, LogRow, Manifest, Plan, Start, plans};
use pneubench_core::program::{Chamber, OpenLoopProgram, ProgramKind};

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
