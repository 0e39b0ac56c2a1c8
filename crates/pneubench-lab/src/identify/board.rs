//! The identification experiments on a board, through the host: the [`plans`] run as open-loop
//! pressure programs (`olrn`) while the board streams its samples.
//!
//! This runner speaks the board's RPCs (`olrn`, `strm`, `stop`, `rate`, `clrf`) through the
//! host's raw call; it shares the plans, the end-of-run rule and the log types with the
//! simulator runner.

use super::log::manifest_of;
use super::plan::plan_done;
use super::{Log, LogRow, Manifest, Plan, Start, plans};
use pneubench_core::firmware::OpenLoopProgram;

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
    use pneubench_core::bowler::Method;
    let max = rig.max_pressure_pa;
    let stroke = rig.stroke_m;
    let i32s = pneubench_host::arg_i32s;
    client.ping()?;
    let counts_per_m = client.info()?.counts_per_m();
    let olrn = |client: &mut pneubench_host::Client<L>, p: &OpenLoopProgram| {
        let mut args = vec![p.chamber, p.kind];
        args.extend(i32s(&[
            p.from_pa.round() as i32,
            p.to_pa.round() as i32,
            (p.change_s * 1e6).round() as i32,
            (p.duration_s * 1e6).round() as i32,
        ]));
        client.call(Method::Post, b"olrn", &args)
    };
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
        client.call(Method::Post, b"strm", &[2, 0, 1])?;
        while let Some(frame) = client.next_async(std::time::Duration::from_secs(2))? {
            let Some(sample) = pneubench_core::firmware::WireSample::read(&frame) else {
                continue;
            };
            if sample.status & pneubench_core::board::status::RUNNING == 0 && sample.fault == 0 {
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
            faulted |= sample.fault != 0;
            if finished || (stop_on_fault && sample.fault != 0) || t_s >= duration_s {
                break;
            }
        }
        client.call(Method::Post, b"stop", &[])?;
        client.call(Method::Post, b"strm", &[0, 0, 1])?;
        if client.status()?.fault_code != 0 {
            client.call(Method::Post, b"clrf", &[])?;
        }
        Ok((rows, faulted))
    };
    // Both chambers vented for 0.3 s, until one such rest passes without a fault: the piston
    // comes to rest (a run may end in the supervisor's safe state with the piston still moving).
    let settle = |client: &mut pneubench_host::Client<L>| -> Result<(), pneubench_host::HostError> {
        for _ in 0..5 {
            olrn(
                client,
                &OpenLoopProgram {
                    chamber: 1,
                    kind: 1,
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
                   chamber: u8|
     -> Result<(), pneubench_host::HostError> {
        let p = (0.05 * max).round();
        olrn(
            client,
            &OpenLoopProgram {
                chamber,
                kind: 1,
                from_pa: p,
                to_pa: p,
                change_s: 0.0,
                duration_s: 1.5,
            },
        )?;
        collect(client, None, 1.5, false)?;
        settle(client)
    };
    client.call(Method::Post, b"stop", &[])?;
    client.call(
        Method::Post,
        b"rate",
        &i32s(&[(1e3 / period_s).round() as i32]),
    )?;
    let mut logs = Vec::new();
    for plan in plans(rig) {
        match plan.start {
            Start::BackStop => push_to(client, 2)?,
            Start::FrontStop => push_to(client, 1)?,
            Start::Middle => {
                // From the back stop, a gentle open-loop push forward, then rest.
                push_to(client, 2)?;
                let p = (0.05 * max).round();
                olrn(
                    client,
                    &OpenLoopProgram {
                        chamber: 1,
                        kind: 1,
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
        if client.status()?.fault_code != 0 {
            client.call(Method::Post, b"clrf", &[])?;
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
