//! `pneubench board` with a config of `[[axes]]` (a board of several axes) and `pneubench host
//! run` of that config: every axis logged under `axis-N/`, the stage's metrics in
//! `stage.json`, each axis's encoder trace equal to `simulate`'s of its own experiment.

mod common;

use common::{Killed, pneubench, scratch, spawn};

const STAGE: &str = "[run]\nduration_s = 0.8\n[trajectory]\ninitial_position_mm = 20.0\n\
    [[axes]]\n[axes.trajectory]\ntarget_mm = 44.0\n\
    [[axes]]\n[axes.trajectory]\ntarget_mm = 52.0\n[axes.plant]\nadded_mass_kg = 0.05\n\
    [[axes]]\n[axes.trajectory]\ntarget_mm = 36.0\n[axes.plant]\nadded_mass_kg = 0.1\n";

fn column(csv: &str, name: &str) -> Vec<String> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(at).unwrap().to_string())
        .collect()
}

#[test]
fn host_run_logs_every_axis_of_a_board_of_three() {
    let dir = scratch("board-axes");
    let config = dir.join("stage.toml");
    std::fs::write(&config, STAGE).unwrap();
    let config_arg = config.to_str().unwrap();
    let (board, lines): (Killed, _) = spawn(
        &[
            "board",
            "--config",
            config_arg,
            "--listen",
            "127.0.0.1:0",
            "--pace",
            "lockstep",
        ],
        1,
    );
    let url = lines[0].strip_prefix("listening on ").unwrap().to_string();
    let out = dir.join("out");
    let run = pneubench(&[
        "host",
        "--connect",
        &url,
        "--timeout-ms",
        "5000",
        "run",
        config_arg,
        "--out",
        out.to_str().unwrap(),
        "--stream",
        "sync",
    ]);
    drop(board);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    println!("{stdout}");
    assert!(!out.join("trace.csv").exists());
    let experiments = pneubench_board::config::board_experiments(STAGE, "stage").unwrap();
    for (axis, experiment) in experiments.iter().enumerate() {
        let csv = std::fs::read_to_string(out.join(format!("axis-{axis}/trace.csv"))).unwrap();
        let metrics = std::fs::read_to_string(out.join(format!("axis-{axis}/metrics.json")));
        assert!(metrics.unwrap().contains("final_abs_error_mm"));
        let simulated = experiment.simulate();
        let ours = column(&csv, "encoder_counts");
        let theirs: Vec<String> = simulated
            .trace
            .rows
            .iter()
            .map(|r| r.encoder_counts.to_string())
            .collect();
        assert_eq!(ours, theirs, "axis {axis}");
    }
    let stage: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stage.json")).unwrap()).unwrap();
    assert_eq!(stage["axes"], 3);
    assert!(stage["fault_axis"].is_null());
    for axis in 0..3 {
        assert_eq!(stage["per_axis"][axis]["lost"], 0);
    }
    let worst = stage["stage"]["worst_final_error_mm"].as_f64().unwrap();
    assert!(worst < 0.1, "{stage}");
    // Steps that all start at t = 0 from one point: a straight line in axis space.
    let deviation = stage["stage"]["max_path_deviation_mm"].as_f64().unwrap();
    println!("worst final error {worst} mm, largest distance from the line {deviation} mm");
    assert!(deviation > 0.0);
    assert!(
        stage["stage"]["arrival_spread_s"].as_f64().is_some(),
        "{stage}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_board_config_of_five_axes_is_refused() {
    let dir = scratch("board-five-axes");
    let config = dir.join("five.toml");
    std::fs::write(
        &config,
        "[[axes]]\n[[axes]]\n[[axes]]\n[[axes]]\n[[axes]]\n",
    )
    .unwrap();
    let run = pneubench(&[
        "board",
        "--config",
        config.to_str().unwrap(),
        "--listen",
        "127.0.0.1:0",
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        stderr.contains("five.toml") && stderr.contains("1 to 4 axes"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
