//! `--trace npy`: `simulate` writes `trace.npy` and a campaign `runs/<id>.npy`, each holding
//! the same rows, bit for bit, as the CSV trace of the same run; shards written with it merge,
//! and a shard mixing trace kinds is refused.

mod common;
use common::{pneubench, scratch};
use pneubench_sim::Trace;
use std::path::Path;

fn ok(args: &[&str]) {
    let output = pneubench(args);
    assert!(
        output.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
}

fn s(path: &Path) -> &str {
    path.to_str().unwrap()
}

fn same_rows(csv: &Path, npy: &Path) {
    let a = Trace::read_csv(csv).unwrap();
    let b = Trace::from_npy_bytes(&std::fs::read(npy).unwrap()).unwrap();
    assert_eq!(a.rows.len(), b.rows.len(), "{}", npy.display());
    for (x, y) in a.rows.iter().zip(&b.rows) {
        assert_eq!(x, y, "{}", npy.display());
        assert_eq!(x.x_m.to_bits(), y.x_m.to_bits());
    }
}

const CONFIG: &str = "[controller]\nscheme = \"smc2\"\n[trajectory]\ntarget_mm = 38.1\n\
[plant]\nvalve = \"fopdt\"\nstatic_friction_n = 0.9\n[run]\ncontrol = \"sampled\"\n\
duration_s = 1.0\n";

#[test]
fn simulate_writes_the_csv_rows_as_npy() {
    let dir = scratch("npy-simulate");
    let config = dir.join("step.toml");
    std::fs::write(&config, CONFIG).unwrap();
    ok(&["simulate", s(&config), "--out", s(&dir.join("csv"))]);
    ok(&[
        "simulate",
        s(&config),
        "--trace",
        "npy",
        "--out",
        s(&dir.join("npy")),
    ]);
    assert!(!dir.join("npy/trace.csv").exists());
    same_rows(&dir.join("csv/trace.csv"), &dir.join("npy/trace.npy"));
    let metrics = |d: &str| std::fs::read(dir.join(d).join("metrics.json")).unwrap();
    assert_eq!(metrics("csv"), metrics("npy"));
}

const CAMPAIGN: &str = r#"
name = "npy"
seed = 5
[defaults]
run = { duration_s = 0.3 }
trajectory = { target_mm = 6.35 }
[[cases]]
name = "schemes"
[cases.matrix]
"controller.scheme" = ["smc1", "smc2", "smc3"]
"#;

#[test]
fn campaign_and_shards_write_npy_traces() {
    let dir = scratch("npy-campaign");
    let file = dir.join("c.toml");
    std::fs::write(&file, CAMPAIGN).unwrap();
    ok(&["campaign", s(&file), "--out", s(&dir.join("csv"))]);
    ok(&[
        "campaign",
        s(&file),
        "--trace",
        "npy",
        "--out",
        s(&dir.join("npy")),
    ]);
    let mut names: Vec<String> = std::fs::read_dir(dir.join("npy/runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names.len(), 3, "{names:?}");
    for name in &names {
        let id = name.strip_suffix(".npy").expect("an .npy trace");
        same_rows(
            &dir.join("csv/runs").join(format!("{id}.csv")),
            &dir.join("npy/runs").join(name),
        );
    }
    for name in ["results.csv", "results.json"] {
        let a = std::fs::read(dir.join("csv").join(name)).unwrap();
        let b = std::fs::read(dir.join("npy").join(name)).unwrap();
        assert!(a == b, "{name} depends on the trace format");
    }
    // Two shards with npy traces merge into the unsharded output's results.
    for k in 1..=2 {
        ok(&[
            "campaign",
            s(&file),
            "--shard",
            &format!("{k}/2"),
            "--trace",
            "npy",
            "--out",
            s(&dir.join(format!("shard-{k}"))),
        ]);
    }
    let merged = dir.join("merged");
    ok(&[
        "campaign",
        "merge",
        s(&dir.join("shard-1")),
        s(&dir.join("shard-2")),
        "--out",
        s(&merged),
    ]);
    assert_eq!(std::fs::read_dir(merged.join("runs")).unwrap().count(), 3);
    assert!(
        std::fs::read(merged.join("results.csv")).unwrap()
            == std::fs::read(dir.join("npy/results.csv")).unwrap()
    );
    // A csv shard beside an npy one is refused.
    ok(&[
        "campaign",
        s(&file),
        "--shard",
        "2/2",
        "--trace",
        "csv",
        "--out",
        s(&dir.join("csv-2")),
    ]);
    let output = pneubench(&[
        "campaign",
        "merge",
        s(&dir.join("shard-1")),
        s(&dir.join("csv-2")),
        "--out",
        s(&dir.join("mixed")),
    ]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("write every shard with the same --trace"),
        "{stderr}"
    );
}
