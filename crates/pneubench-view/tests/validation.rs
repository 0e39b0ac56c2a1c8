//! A start or gain change from the page is validated as a config file is: the same values
//! give the same error as the same keys in TOML, and a valid patch gives the experiment the
//! file gives. Review finds runs and names what is missing.

use pneubench_sim::{Config, Experiment};
use pneubench_view::{Review, patched};
use serde_json::{Value, json};

fn from_toml(text: &str) -> Result<Experiment, String> {
    let config: Config = toml::from_str(text).map_err(|e| e.to_string())?;
    Experiment::from_config(&config, "<request>").map_err(|e| e.to_string())
}

fn from_patch(patch: Value) -> Result<Experiment, String> {
    let Value::Object(map) = patch else {
        panic!("a patch is an object")
    };
    patched(&Config::default(), &map).map(|(_, e)| e)
}

#[test]
fn bad_gains_and_trajectories_get_the_config_files_errors() {
    let cases = [
        (
            "[controller]\nlambda = -1.0\n",
            json!({"controller": {"lambda": -1.0}}),
        ),
        (
            "[controller]\nboundary = 0.0\n",
            json!({"controller": {"boundary": 0.0}}),
        ),
        (
            "[controller]\nk = 1e300\n",
            json!({"controller": {"k": 1e300}}),
        ),
        (
            "[controller]\nscheme = \"smc3\"\nzeta = -5.0\n",
            json!({"controller": {"scheme": "smc3", "zeta": -5.0}}),
        ),
        (
            "[run]\nduration_s = -1.0\n",
            json!({"run": {"duration_s": -1.0}}),
        ),
        (
            "[trajectory]\nkind = \"points\"\n[[trajectory.points]]\nt_s = 1.0\nposition_mm = 0.0\n[[trajectory.points]]\nt_s = 0.5\nposition_mm = 1.0\n",
            json!({"trajectory": {"kind": "points", "points": [
                {"t_s": 1.0, "position_mm": 0.0}, {"t_s": 0.5, "position_mm": 1.0}]}}),
        ),
    ];
    for (text, patch) in cases {
        let file = from_toml(text).expect_err(text);
        let page = from_patch(patch).expect_err(text);
        assert_eq!(page, file, "{text}");
    }
}

#[test]
fn a_valid_patch_is_the_files_experiment() {
    let text = "[controller]\nlambda = 20.0\nk = 90.0\n[trajectory]\nkind = \"sine\"\namplitude_mm = 5.0\nfrequency_hz = 0.5\noffset_mm = 10.0\n[run]\nduration_s = 3.0\n";
    let patch = json!({
        "controller": {"lambda": 20.0, "k": 90.0},
        "trajectory": {"kind": "sine", "amplitude_mm": 5.0, "frequency_hz": 0.5, "offset_mm": 10.0},
        "run": {"duration_s": 3.0},
    });
    let file = from_toml(text).unwrap();
    let page = from_patch(patch).unwrap();
    assert_eq!(page.law, file.law);
    assert_eq!(page.trajectory, file.trajectory);
    assert_eq!(page.periods, file.periods);
}

#[test]
fn other_sections_and_unknown_keys_are_refused() {
    let e = from_patch(json!({"plant": {"mass_kg": 1.0}})).unwrap_err();
    assert!(e.contains("unknown section `plant`"), "{e}");
    let e = from_patch(json!({"controller": {"lamda": 1.0}})).unwrap_err();
    assert!(e.contains("lamda"), "{e}");
    let e = from_patch(json!({"controller": 3})).unwrap_err();
    assert!(e.contains("must be an object"), "{e}");
}

#[test]
fn review_names_what_is_missing() {
    let dir = std::env::temp_dir().join(format!("pneubench-view-review-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("runs")).unwrap();
    let e = Review::open(&dir.join("nothing")).unwrap_err();
    assert!(e.contains("no such file"), "{e}");
    let e = Review::open(&dir).unwrap_err();
    assert!(e.contains("no trace.csv"), "{e}");
    std::fs::write(
        dir.join("runs/a.csv"),
        "t_s,x_m,x_ref_m\n0,0.001,0.002\n0.001,oops,0\n",
    )
    .unwrap();
    let review = Review::open(&dir).unwrap();
    assert_eq!(review.names(), ["a.csv"]);
    let e = review.load("a.csv").unwrap_err();
    assert!(e.contains("line 3") && e.contains("`oops` in x_m"), "{e}");
    std::fs::write(dir.join("runs/a.csv"), "t_s,x_m,x_ref_m\n0,0.001,0.002\n").unwrap();
    let t = review.load("").unwrap();
    assert_eq!(t["points"]["x_mm"][0], 1.0);
    assert_eq!(t["points"]["ref_mm"][0], 2.0);
    assert!(
        t["points"]["p1_kpa"][0].is_null(),
        "a missing column is null"
    );
    assert!(review.load("b.csv").is_err());
}
