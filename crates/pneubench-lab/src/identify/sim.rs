//! The identification experiments on the simulated rig: each [`Plan`](super::Plan) run open
//! loop, the commanded pressures converted to valve volts by the signal chain, one log row per
//! control period.

use super::log::manifest_of;
use super::plan::plan_done;
use super::{Log, LogRow, Manifest, Start, plans};
use pneubench_core::signal_chain::SignalChain;
use pneubench_sim::Experiment;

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
