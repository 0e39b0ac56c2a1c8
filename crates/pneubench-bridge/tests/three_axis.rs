//! The three-axis stage of `examples/stage_three_axis.toml` on its simulated boards, stepped
//! one control period at a time (so every run is the same) and polled by the bridge at every
//! period (so arrival times are known to the period, 1 ms):
//!
//! - a coordinated move to a point 40 mm away on a diagonal ends within the band (0.1 mm) on
//!   every axis with no overshoot (none past the target by one encoder count or more, the
//!   resolution the laws see), the axes arriving within 20 ms of each other (each piston's last
//!   entry into its band, to the period), the path never further than 0.5 mm from the straight
//!   line;
//! - a target outside one axis's workspace is refused as a whole, naming the axis;
//! - a fault on one axis stops and locks the others in the same period and is reported with the
//!   axis's name, until cleared.
//!
//! `cargo test --release -p pneubench-bridge --test three_axis -- --nocapture` prints the
//! figures (arrival times and their spread, final errors, overshoot, distance from the line).

mod common;
use common::{off_line, send, stage, status, transform};
use pneubench_bridge::{Reply, SimStage, StageState};
use pneubench_core::supervisor::FaultCode;
use pneubench_igtl::{Message, Text, status_code};

const START_MM: [f64; 3] = [20.0, 20.0, 20.0];
/// 40 mm on a diagonal whose components all differ: (16, 24, sqrt(768)) mm.
fn target_mm() -> [f64; 3] {
    [36.0, 44.0, 20.0 + 768f64.sqrt()]
}

#[test]
fn a_diagonal_move_arrives_together_within_the_band_on_the_line() {
    let (sim, mut bridge) = stage(common::example("stage_three_axis.toml", ""));
    sim.tick();
    bridge.poll().unwrap();
    let pose = bridge.pose().unwrap();
    let Reply::Transform { transform: t, .. } = pose else {
        panic!()
    };
    // At the start, to an encoder count (floor quantization).
    let at = t.translation_mm();
    assert!(
        (0..3).all(|k| (f64::from(at[k]) - START_MM[k]).abs() < 0.02),
        "{at:?}"
    );
    let target = target_mm();
    let (code, text) = status(&send(&mut bridge, &transform(target)));
    assert_eq!(code, status_code::OK, "{text}");
    let duration_s: f64 = text
        .rsplit_once(" in ")
        .and_then(|(_, s)| s.trim_end_matches(" s").parse().ok())
        .unwrap();
    let period_s = sim.period_s();
    // Measured on the pistons' true positions (the plant's state), and on the encoder readings
    // the bridge works with (floor-quantized to 0.0127 mm).
    let (mut worst_line, mut overshoot) = (0.0f64, [f64::NEG_INFINITY; 3]);
    let mut in_band_since: [Option<f64>; 3] = [None; 3];
    let mut reached_at = None;
    let ticks = ((duration_s + 4.0) / period_s) as usize;
    let true_mm = |sim: &SimStage| -> Vec<f64> {
        (0..3)
            .map(|i| sim.with_board(i, |b| b.rig.plant().state().position_m * 1e3))
            .collect()
    };
    for tick in 1..=ticks {
        sim.tick();
        bridge.poll().unwrap();
        let t_s = tick as f64 * period_s;
        let q = true_mm(&sim);
        let p = bridge.config().frame.to_stage(&q);
        worst_line = worst_line.max(off_line(&p, &START_MM, &target));
        for i in 0..3 {
            let toward = (target[i] - START_MM[i]).signum();
            overshoot[i] = overshoot[i].max((q[i] - target[i]) * toward);
            let band = bridge.config().axes[i].band_m * 1e3;
            in_band_since[i] = match ((q[i] - target[i]).abs() <= band, in_band_since[i]) {
                (false, _) => None,
                (true, Some(at)) => Some(at),
                (true, None) => Some(t_s),
            };
        }
        if reached_at.is_none() && bridge.state() == StageState::Reached {
            reached_at = Some(t_s);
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
        .zip(target)
        .map(|(q, t)| (q - t).abs())
        .collect();
    let read_errors: Vec<f64> = bridge
        .samples()
        .iter()
        .zip(target)
        .map(|(s, t)| (s.unwrap().position_m * 1e3 - t).abs())
        .collect();
    println!(
        "3-axis diagonal move, 40 mm from {START_MM:?} to {target:?} mm, planned {duration_s} s"
    );
    println!(
        "arrival (last entry of the piston into the 0.1 mm band, s after the start): {arrivals:?}"
    );
    println!(
        "arrival spread {:.1} ms; 'reached' (bridge) at {reached_at:?} s",
        spread * 1e3
    );
    println!("final errors, pistons (mm, 4 s after the planned end): {errors:?}");
    println!("final errors, encoder readings (mm): {read_errors:?}");
    println!("overshoot past the target, pistons (mm, <= 0: none): {overshoot:?}");
    println!("largest distance of the pistons' point from the straight line: {worst_line:.4} mm");
    if let Reply::Status { text, .. } = bridge.state_status() {
        println!("StageState: {text}");
    }
    // The bridge's own arrival times (encoder readings, polled every period, up to 'reached')
    // agree with the pistons' to a few periods (the readings are quantized).
    for (own, ours) in bridge.arrivals_s().iter().zip(&arrivals) {
        assert!((own.unwrap() - ours).abs() <= 0.010, "{own:?} vs {ours}");
    }
    assert!(spread <= 0.020, "arrivals {arrivals:?}: spread {spread} s");
    assert!(errors.iter().all(|e| *e <= 0.1), "{errors:?}");
    assert!(read_errors.iter().all(|e| *e <= 0.1), "{read_errors:?}");
    // No overshoot at the resolution of the only sensor the laws have: the target is not on the
    // encoder's grid, and a law that settles on the count nearest it may leave the piston up
    // to one count (0.0127 mm) past it.
    let count_mm = 1e3 / bridge.stages()[0].counts_per_m();
    assert!(
        overshoot.iter().all(|o| *o < count_mm),
        "overshoot {overshoot:?} (one count {count_mm} mm)"
    );
    assert!(worst_line <= 0.5, "{worst_line} mm from the line");
}

#[test]
fn a_target_outside_one_axis_is_refused_as_a_whole() {
    let (sim, mut bridge) = stage(common::example("stage_three_axis.toml", ""));
    bridge.poll().unwrap();
    // z's workspace ends at 100 mm.
    let (code, text) = status(&send(&mut bridge, &transform([40.0, 40.0, 105.0])));
    assert_eq!(code, status_code::OVERFLOW);
    assert!(text.contains("on z") && text.contains("100"), "{text}");
    for _ in 0..200 {
        sim.tick();
    }
    bridge.poll().unwrap();
    assert_eq!(bridge.state(), StageState::Idle);
    for s in bridge.samples() {
        let s = s.unwrap();
        assert!(!s.running && (s.position_m - 0.02).abs() < 1e-4, "{s:?}");
    }
}

#[test]
fn a_fault_on_one_axis_stops_the_stage_and_names_the_axis() {
    // z loses its supply 0.4 s into the rigs' time, during the move.
    let (sim, mut bridge) = stage(common::example(
        "stage_three_axis.toml",
        "[[axes.faults]]\nkind = \"supply_loss\"\nstart_s = 0.4\n",
    ));
    // The fault table belongs to the last axis (z) as written: check that, then use it.
    assert_eq!(bridge.config().axes[2].experiment.faults.len(), 1);
    sim.tick();
    bridge.poll().unwrap();
    let (code, text) = status(&send(&mut bridge, &transform(target_mm())));
    assert_eq!(code, status_code::OK, "{text}");
    let mut changes = vec![];
    let mut stopped_in = None;
    for tick in 1..=1000 {
        sim.tick();
        let faulted = sim.with_board(2, |b| b.firmware.board.has_fault());
        let others = |sim: &SimStage| -> Vec<(bool, bool)> {
            (0..2)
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
            // In the same period, the other boards' laws are stopped (running: false) and
            // their locks commanded (the sample of the next period shows it).
            let running = others(&sim);
            sim.tick();
            stopped_in = Some((tick, running, others(&sim)));
        }
        if let Some(Reply::Status { text, .. }) = bridge.poll().unwrap() {
            changes.push(text);
        }
    }
    let (tick, same, next) = stopped_in.expect("the fault latched");
    println!(
        "fault latched at tick {tick}; axes x, y (running, locked) in that period {same:?}, in the next {next:?}"
    );
    assert!(same.iter().all(|(running, _)| !running), "{same:?}");
    assert!(
        next.iter().all(|&(running, locked)| !running && locked),
        "{next:?}"
    );
    assert_eq!(bridge.state(), StageState::Fault(FaultCode::SupplyLoss));
    assert_eq!(bridge.fault_axis(), Some(2));
    let last = changes.last().unwrap();
    assert!(
        last.contains("supply_loss on z") && last.contains("other axes stopped and locked"),
        "{changes:?}"
    );
    // A target is refused while it is latched; `clear` clears it.
    let (code, text) = status(&send(&mut bridge, &transform(target_mm())));
    assert_eq!(code, status_code::NOT_READY);
    assert!(text.contains("on z"), "{text}");
    let (code, _) = status(&send(
        &mut bridge,
        &Message::String(Text {
            encoding: 3,
            bytes: b"clear",
        }),
    ));
    assert_eq!(code, status_code::OK);
    for _ in 0..5 {
        sim.tick();
        bridge.poll().unwrap();
    }
    assert_eq!(bridge.state(), StageState::Idle);
    assert_eq!(bridge.fault_axis(), None);
}
