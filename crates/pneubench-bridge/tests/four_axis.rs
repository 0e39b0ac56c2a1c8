//! The four-axis stage of `examples/stage_four_axis.toml` (an x, y, z gantry and a needle
//! insertion axis along z, redundant with the gantry's z) on its simulated boards, stepped one
//! control period at a time and polled by the bridge at every period:
//!
//! - a target 40 mm away on a diagonal maps to four axis positions (the gantry's x and y, and
//!   z shared half and half between the gantry's z and the insertion axis, by their shares),
//!   and the coordinated move ends within the band (0.1 mm) on every axis, none past its target
//!   by one encoder count or more, the four arriving within 20 ms of each other, the stage's
//!   point never further than 0.5 mm from the straight line in the stage frame, nor the axis
//!   positions from the straight line in axis space;
//! - a fault on the insertion axis stops and locks the three others in the same period.
//!
//! `cargo test --release -p pneubench-bridge --test four_axis -- --nocapture` prints the
//! figures.

mod common;
use common::{off_line, send, stage, status, transform};
use pneubench_bridge::sim_stage::SIM_FRAMING;
use pneubench_bridge::{Bridge, BridgeConfig, HostStage, Reply, SimStage, StageState};
use pneubench_core::supervisor::FaultCode;
use pneubench_host::Client;
use pneubench_igtl::status_code;
use std::path::Path;

const AXES: usize = 4;
/// Every rig starts at 20 mm: x, y at 20, z at 20 + 20.
const START_MM: [f64; 3] = [20.0, 20.0, 40.0];
/// 40 mm on a diagonal whose components all differ: (16, 24, sqrt(768)) mm.
fn target_mm() -> [f64; 3] {
    [36.0, 44.0, 40.0 + 768f64.sqrt()]
}

fn true_mm(sim: &SimStage) -> Vec<f64> {
    (0..AXES)
        .map(|i| sim.with_board(i, |b| b.rig.plant().state().position_m * 1e3))
        .collect()
}

#[test]
fn a_diagonal_move_of_four_axes_arrives_together_within_the_band_on_the_line() {
    let (sim, mut bridge) = stage(common::example("stage_four_axis.toml", ""));
    sim.tick();
    bridge.poll().unwrap();
    let target = target_mm();
    let q_start = true_mm(&sim);
    let q_target = bridge.config().frame.to_axes(target);
    // The split of z: half each, to rounding.
    let half = (target[2]) / 2.0;
    assert!(
        (q_target[2] - half).abs() < 1e-9 && (q_target[3] - half).abs() < 1e-9,
        "{q_target:?}"
    );
    let (code, text) = status(&send(&mut bridge, &transform(target)));
    assert_eq!(code, status_code::OK, "{text}");
    let duration_s: f64 = text
        .rsplit_once(" in ")
        .and_then(|(_, s)| s.trim_end_matches(" s").parse().ok())
        .unwrap();
    let period_s = sim.period_s();
    let (mut worst_line, mut worst_axis_line) = (0.0f64, 0.0f64);
    let mut overshoot = [f64::NEG_INFINITY; AXES];
    let mut in_band_since: [Option<f64>; AXES] = [None; AXES];
    let ticks = ((duration_s + 4.0) / period_s) as usize;
    for tick in 1..=ticks {
        sim.tick();
        bridge.poll().unwrap();
        let t_s = tick as f64 * period_s;
        let q = true_mm(&sim);
        let p = bridge.config().frame.to_stage(&q);
        worst_line = worst_line.max(off_line(&p, &START_MM, &target));
        worst_axis_line = worst_axis_line.max(off_line(&q, &q_start, &q_target));
        for i in 0..AXES {
            let toward = (q_target[i] - q_start[i]).signum();
            overshoot[i] = overshoot[i].max((q[i] - q_target[i]) * toward);
            let band = bridge.config().axes[i].band_m * 1e3;
            in_band_since[i] = match ((q[i] - q_target[i]).abs() <= band, in_band_since[i]) {
                (false, _) => None,
                (true, Some(at)) => Some(at),
                (true, None) => Some(t_s),
            };
        }
    }
    assert_eq!(
        bridge.state(),
        StageState::Reached,
        "{:?}",
        bridge.state_status()
    );
    let arrivals: Vec<f64> = in_band_since.iter().map(|a| a.unwrap()).collect();
    let spread = arrivals.iter().copied().fold(f64::MIN, f64::max)
        - arrivals.iter().copied().fold(f64::MAX, f64::min);
    let errors: Vec<f64> = true_mm(&sim)
        .iter()
        .zip(&q_target)
        .map(|(q, t)| (q - t).abs())
        .collect();
    let read_errors: Vec<f64> = bridge
        .samples()
        .iter()
        .zip(&q_target)
        .map(|(s, t)| (s.unwrap().position_m * 1e3 - t).abs())
        .collect();
    let p_end = bridge.config().frame.to_stage(&true_mm(&sim));
    let stage_error = (0..3)
        .map(|k| (p_end[k] - target[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    println!(
        "4-axis diagonal move, 40 mm from {START_MM:?} to {target:?} mm (axes {q_start:?} to {q_target:?}), planned {duration_s} s"
    );
    println!("arrival (last entry into the 0.1 mm band, s after the start): {arrivals:?}");
    println!("arrival spread {:.1} ms", spread * 1e3);
    println!("final errors, pistons (mm, 4 s after the planned end): {errors:?}");
    println!("final errors, encoder readings (mm): {read_errors:?}");
    println!("final distance of the stage's point from the target: {stage_error:.4} mm");
    println!("overshoot past the target, pistons (mm, <= 0: none): {overshoot:?}");
    println!(
        "largest distance from the straight line: {worst_line:.4} mm (stage frame), {worst_axis_line:.4} mm (axis space)"
    );
    if let Reply::Status { text, .. } = bridge.state_status() {
        println!("StageState: {text}");
    }
    assert!(spread <= 0.020, "arrivals {arrivals:?}: spread {spread} s");
    assert!(errors.iter().all(|e| *e <= 0.1), "{errors:?}");
    assert!(read_errors.iter().all(|e| *e <= 0.1), "{read_errors:?}");
    let count_mm = 1e3 / bridge.stages()[0].counts_per_m();
    assert!(
        overshoot.iter().all(|o| *o < count_mm),
        "overshoot {overshoot:?} (one count {count_mm} mm)"
    );
    assert!(worst_line <= 0.5, "{worst_line} mm from the line");
    assert!(worst_axis_line <= 0.5, "{worst_axis_line} mm from the line");
    // The reached STATUS names all four axes' errors and arrivals.
    let Reply::Status { text, .. } = bridge.state_status() else {
        panic!()
    };
    assert!(
        text.starts_with("reached") && text.contains("spread"),
        "{text}"
    );
    assert!(
        text.contains("errors (") && text.matches(", ").count() >= 9,
        "{text}"
    );
    assert!(stage_error <= 0.1, "{stage_error} mm from the target");
}

#[test]
fn a_fault_on_the_insertion_axis_stops_and_locks_the_gantry() {
    let (sim, mut bridge) = stage(common::example(
        "stage_four_axis.toml",
        "[[axes.faults]]\nkind = \"supply_loss\"\nstart_s = 0.4\n",
    ));
    assert_eq!(bridge.config().axes[3].experiment.faults.len(), 1);
    sim.tick();
    bridge.poll().unwrap();
    let (code, text) = status(&send(&mut bridge, &transform(target_mm())));
    assert_eq!(code, status_code::OK, "{text}");
    let mut stopped_in = None;
    let mut last = String::new();
    for tick in 1..=1000 {
        sim.tick();
        let faulted = sim.with_board(3, |b| b.firmware.board.has_fault());
        let others = |sim: &SimStage| -> Vec<(bool, bool)> {
            (0..3)
                .map(|i| {
                    sim.with_board(i, |b| {
                        let locked = b.firmware.last_sample().status
                            & pneubench_core::board::status::LOCKED
                            != 0;
                        (b.firmware.board.is_running(), locked)
                    })
                })
                .collect()
        };
        if faulted && stopped_in.is_none() {
            let running = others(&sim);
            sim.tick();
            stopped_in = Some((tick, running, others(&sim)));
        }
        if let Some(Reply::Status { text, .. }) = bridge.poll().unwrap() {
            last = text;
        }
    }
    let (tick, same, next) = stopped_in.expect("the fault latched");
    println!("fault latched at tick {tick}; x, y, z (running, locked): {same:?}, then {next:?}");
    assert!(same.iter().all(|(running, _)| !running), "{same:?}");
    assert!(
        next.iter().all(|&(running, locked)| !running && locked),
        "{next:?}"
    );
    assert_eq!(bridge.state(), StageState::Fault(FaultCode::SupplyLoss));
    assert_eq!(bridge.fault_axis(), Some(3));
    assert!(
        last.contains("supply_loss on insertion") && last.contains("other axes stopped"),
        "{last}"
    );
}

#[test]
fn a_target_the_insertion_axis_cannot_share_is_refused_naming_it() {
    let (_sim, mut bridge) = stage(common::example("stage_four_axis.toml", ""));
    bridge.poll().unwrap();
    // z = 230 mm: 115 mm each, past both strokes (z's workspace ends at 100 mm, insertion's
    // at 112 mm): the first axis out of its workspace is named.
    let (code, text) = status(&send(&mut bridge, &transform([30.0, 30.0, 230.0])));
    assert_eq!(code, status_code::OVERFLOW);
    assert!(text.contains("on z") && text.contains("100"), "{text}");
    assert_eq!(bridge.moves(), 0);
}

/// The example with its four axes on one simulated board of four axes (`board_axis` 0 to 3).
fn on_one_board() -> BridgeConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/stage_four_axis.toml");
    let mut text = String::new();
    let mut k = 0;
    for line in std::fs::read_to_string(path).unwrap().lines() {
        text += line;
        text += "\n";
        if line == "board = \"sim\"" {
            text += &format!("board_axis = {k}\n");
            k += 1;
        }
    }
    assert_eq!(k, 4);
    BridgeConfig::from_toml_str(&text, "one board").unwrap().0
}

#[test]
fn four_axes_of_one_board_move_as_four_boards_do() {
    let config = on_one_board();
    let (sim, places) = SimStage::for_config(&config).unwrap();
    assert_eq!(places, (0..4).map(|k| Some((0, k))).collect::<Vec<_>>());
    let client = Client::new(sim.link(0), SIM_FRAMING);
    let axes = HostStage::connect_axes(client, &[0, 1, 2, 3]).unwrap();
    let mut one = Bridge::with_axes(axes, config).unwrap();
    let (four, mut bridge) = stage(common::example("stage_four_axis.toml", ""));
    for (sim, bridge) in [(&sim, &mut one), (&four, &mut bridge)] {
        sim.tick();
        bridge.poll().unwrap();
        let (code, text) = status(&send(bridge, &transform(target_mm())));
        assert_eq!(code, status_code::OK, "{text}");
    }
    let on_one = |sim: &SimStage| -> Vec<f64> {
        (0..AXES)
            .map(|k| sim.with_board(0, |b| b.axis(k).unwrap().1.plant().state().position_m * 1e3))
            .collect()
    };
    for tick in 0..3000 {
        sim.tick();
        four.tick();
        one.poll().unwrap();
        bridge.poll().unwrap();
        assert_eq!(on_one(&sim), true_mm(&four), "tick {tick}");
    }
    assert_eq!(one.state(), StageState::Reached);
    assert_eq!(one.samples(), bridge.samples());
}
