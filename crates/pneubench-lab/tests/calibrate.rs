//! `pneubench calibrate`'s library: the fit recovers a known parameter from "thesis" numbers
//! that a simulated candidate made (identifiability, physics-free), the held-out tables never
//! enter the fit, reruns are bit-identical, and bad candidate files get errors naming the file,
//! the row and the key.

use pneubench_lab::calibrate::candidates::{BUILTIN_CANDIDATES, Candidate, parse};
use pneubench_lab::calibrate::loss::LossWeights;
use pneubench_lab::calibrate::targets::Setup;
use pneubench_lab::calibrate::{
    Settings, calibrate, calibrate_one, evaluate, load_candidates, output,
};
use std::sync::atomic::AtomicBool;

static NO_CANCEL: AtomicBool = AtomicBool::new(false);

fn thesis_text() -> String {
    pneubench_lab::campaign::builtin("thesis")
        .unwrap()
        .to_string()
}

fn settings(budget: usize, threads: usize) -> Settings {
    Settings {
        budget,
        seed: 1,
        threads,
        weights: LossWeights::default(),
    }
}

/// A small target set: Tables 5.1 and 5.3 fitted, 5.7 and the sine held out.
const SMALL_TARGETS: &str = r#"
fitted = ["5.1", "5.3"]
held_out = ["5.7", "5.14"]
"#;

const LAG_CANDIDATE: &str = r#"
[[candidates]]
name = "lag"
description = "fopdt with the lag free"
plant = { valve = "fopdt", valve_dead_time_s = 0.0 }
[[candidates.free]]
key = "plant.valve_time_constant_s"
lower = 0.005
upper = 0.08
scale = "log"
start = 0.008
"#;

fn one(text: &str, setup: &Setup) -> Candidate {
    let mut all = parse(text, "test", &setup.reserved).unwrap();
    all.remove(0)
}

/// The thesis campaign's text with every fitted table's numbers replaced by what `plant` gives.
fn synthetic_thesis(setup: &Setup, plant: &toml::Table) -> String {
    let set = setup.run_set(&setup.targets.fitted, plant).unwrap();
    let modelled = evaluate::evaluate(&set, 2, &NO_CANCEL).unwrap();
    let mut doc: toml::Table = toml::from_str(&thesis_text()).unwrap();
    let toml::Value::Array(tables) = doc.get_mut("tables").unwrap() else {
        panic!()
    };
    for ((o, _), m) in set.observations.iter().zip(&modelled) {
        let table = tables
            .iter_mut()
            .find(|t| t.get("id").and_then(|v| v.as_str()) == Some(o.table.as_str()))
            .unwrap();
        let table = table.as_table_mut().unwrap();
        table.remove("time_to_band_s");
        let scheme = pneubench_sim::config::name_of(&o.scheme);
        for (key, value) in [
            ("ss_inch", m.ss_inch.unwrap()),
            ("first_time_in_band_s", m.first_time_in_band_s.unwrap()),
        ] {
            let entry = table
                .entry(key)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            entry
                .as_table_mut()
                .unwrap()
                .insert(scheme.clone(), toml::Value::Float(value));
        }
    }
    toml::to_string(&doc).unwrap()
}

#[test]
fn the_fit_recovers_a_known_lag_from_numbers_a_simulated_candidate_made() {
    let setup = Setup::new(&thesis_text(), "thesis", SMALL_TARGETS, "targets").unwrap();
    let candidate = one(LAG_CANDIDATE, &setup);
    let truth = 0.03;
    let text = synthetic_thesis(&setup, &candidate.plant_with(&[truth]));
    let synthetic = Setup::new(&text, "synthetic", SMALL_TARGETS, "targets").unwrap();
    let result =
        calibrate_one(&synthetic, &candidate, &settings(30, 2), &NO_CANCEL, &|| {}).unwrap();
    let fitted = result.fitted[0].value;
    assert!(
        (fitted / truth - 1.0).abs() < 0.1,
        "fitted lag {fitted} s, truth {truth} s (started at 0.008 s)"
    );
    assert!(
        result.fit_loss.total < 2.0,
        "loss at the fit {:?}",
        result.fit_loss
    );
    assert_eq!(result.fit_loss.band_mismatches, 0);
    // The truth itself scores zero: the loss is a distance.
    let mut at_truth = candidate.clone();
    at_truth.free[0].start = truth;
    let zero = calibrate_one(&synthetic, &at_truth, &settings(1, 2), &NO_CANCEL, &|| {}).unwrap();
    assert_eq!(zero.fit_loss.total, 0.0, "{:?}", zero.fit_loss);
    // Bounds that leave the truth out: the fit ends on the bound nearest it, and says so.
    let mut narrow = candidate.clone();
    narrow.free[0].upper = 0.012;
    let bound = calibrate_one(&synthetic, &narrow, &settings(16, 2), &NO_CANCEL, &|| {}).unwrap();
    assert!(bound.fitted[0].on_bound, "{:?}", bound.fitted);
    assert_eq!(bound.fitted[0].value, 0.012);
    assert!(
        bound.warnings[0].contains("plant.valve_time_constant_s")
            && bound.warnings[0].contains("bound"),
        "{:?}",
        bound.warnings
    );
    // And the start was far from it.
    let start = calibrate_one(&synthetic, &candidate, &settings(1, 2), &NO_CANCEL, &|| {}).unwrap();
    assert!(
        start.fit_loss.total > 10.0 * result.fit_loss.total.max(0.5),
        "{:?}",
        start.fit_loss
    );
}

#[test]
fn held_out_tables_never_enter_the_fit() {
    let text = thesis_text();
    let setup = Setup::new(&text, "thesis", SMALL_TARGETS, "targets").unwrap();
    let candidate = one(LAG_CANDIDATE, &setup);
    // Table 5.7 and 5.14 (held out) changed beyond recognition.
    let changed = text
        .replace(
            "ss_inch = { smc1 = 0.2465, smc2 = 0.248, smc3 = 0.2465 }",
            "ss_inch = { smc1 = 0.2, smc2 = 0.3, smc3 = 0.21 }",
        )
        .replace(
            "time_to_band_s = { smc1 = 0.18, smc2 = 0.24, smc3 = 0.48 }",
            "time_to_band_s = { smc1 = 1.8, smc2 = 2.4, smc3 = 0.01 }",
        )
        .replace(
            "rms_error_mm = { smc1 = 0.38, smc2 = 0.334, smc3 = 0.356 }",
            "rms_error_mm = { smc1 = 3.8, smc2 = 0.0334, smc3 = 35.6 }",
        );
    assert_ne!(changed, text);
    let other = Setup::new(&changed, "changed", SMALL_TARGETS, "targets").unwrap();
    let a = calibrate_one(&setup, &candidate, &settings(8, 2), &NO_CANCEL, &|| {}).unwrap();
    let b = calibrate_one(&other, &candidate, &settings(8, 2), &NO_CANCEL, &|| {}).unwrap();
    assert_eq!(a.fitted, b.fitted);
    assert_eq!(a.fit_loss, b.fit_loss);
    assert_eq!(a.evaluations, b.evaluations);
    assert_ne!(
        a.held_out_loss, b.held_out_loss,
        "the change reached the held-out score"
    );
    // Changing a fitted table does change the fit's loss (the test can fail).
    let fitted_changed = text.replace(
        "ss_inch = { smc1 = 0.248, smc2 = 0.251, smc3 = 0.2505 }",
        "ss_inch = { smc1 = 0.2, smc2 = 0.3, smc3 = 0.21 }",
    );
    let third = Setup::new(&fitted_changed, "changed", SMALL_TARGETS, "targets").unwrap();
    let c = calibrate_one(&third, &candidate, &settings(8, 2), &NO_CANCEL, &|| {}).unwrap();
    assert_ne!(a.fit_loss, c.fit_loss);
}

#[test]
fn reruns_are_bit_identical_whatever_the_threads() {
    let setup = Setup::new(&thesis_text(), "thesis", SMALL_TARGETS, "targets").unwrap();
    let text = format!(
        "{LAG_CANDIDATE}\n{}",
        r#"
[[candidates]]
name = "as_is"
description = "the chapter 5 rig"
"#
    );
    let (candidates, skipped) = load_candidates(&setup, &text, "test", None).unwrap();
    assert!(skipped.is_empty());
    let run = |threads| {
        let cal = calibrate(
            &setup,
            &candidates,
            Vec::new(),
            &settings(6, threads),
            &NO_CANCEL,
            &|| {},
        )
        .unwrap();
        (
            output::to_json(&cal).unwrap(),
            output::to_csv(&cal).unwrap(),
            output::fitted_toml(&cal.candidates[0]),
        )
    };
    let first = run(2);
    assert_eq!(first, run(2));
    assert_eq!(first, run(1));
    // The fitted config is a config simulate takes.
    let config = pneubench_sim::Config::from_toml_str(&first.2, "fitted").unwrap();
    pneubench_sim::Experiment::from_config(&config, "fitted").unwrap();
}

fn error_of(text: &str) -> String {
    let setup = Setup::thesis().unwrap();
    load_candidates(&setup, text, "my_candidates.toml", None)
        .map(|_| ())
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_candidate_files_are_refused_naming_file_row_and_key() {
    let cases = [
        (
            LAG_CANDIDATE.replace("upper = 0.08", "upper = 0.001"),
            vec![
                "my_candidates.toml",
                "candidate 1 (`lag`)",
                "plant.valve_time_constant_s",
                "lower",
            ],
        ),
        (
            LAG_CANDIDATE.replace("lower = 0.005", "lower = 0.0"),
            vec!["candidate 1", "plant.valve_time_constant_s", "log"],
        ),
        (
            LAG_CANDIDATE.replace("start = 0.008", "start = 0.5"),
            vec!["candidate 1", "start"],
        ),
        (
            LAG_CANDIDATE.replace("plant.valve_time_constant_s", "controller.lambda"),
            vec!["candidate 1", "controller.lambda", "[plant] key"],
        ),
        (
            LAG_CANDIDATE.replace("plant.valve_time_constant_s", "plant.damper_ns_per_m"),
            vec!["candidate 1", "plant.damper_ns_per_m", "thesis's cases"],
        ),
        (
            LAG_CANDIDATE.replace("scale = \"log\"", "scale = \"cubic\""),
            vec!["my_candidates.toml", "cubic"],
        ),
        (
            LAG_CANDIDATE.replace("start = 0.008", "start = 0.008\nstep = 2"),
            vec!["my_candidates.toml", "step"],
        ),
        (
            LAG_CANDIDATE.replace(
                "valve_dead_time_s = 0.0",
                "valve_dead_time_s = 0.0, valve_colour = 3",
            ),
            vec!["my_candidates.toml", "candidate 1 (`lag`)", "valve_colour"],
        ),
        (
            LAG_CANDIDATE.replace("valve = \"fopdt\"", "valve = \"warp\""),
            vec!["candidate 1 (`lag`)", "warp"],
        ),
        (
            format!("{LAG_CANDIDATE}\n{LAG_CANDIDATE}"),
            vec!["candidate 2 (`lag`)", "second candidate"],
        ),
        (
            String::new(),
            vec!["my_candidates.toml", "no [[candidates]]"],
        ),
    ];
    for (text, wanted) in cases {
        let message = error_of(&text);
        for word in wanted {
            assert!(message.contains(word), "`{word}` not in: {message}");
        }
    }
}

#[test]
fn an_optional_row_the_plant_does_not_know_is_skipped_naming_the_key() {
    let setup = Setup::thesis().unwrap();
    let text = LAG_CANDIDATE.replace(
        "description",
        "optional = true\nplant_note = 0\ndescription",
    );
    // An unknown field of the row itself stays an error, optional or not.
    assert!(load_candidates(&setup, &text, "f.toml", None).is_err());
    let text = LAG_CANDIDATE
        .replace("description", "optional = true\ndescription")
        .replace(
            "valve_dead_time_s = 0.0",
            "valve_dead_time_s = 0.0, future_key_m = 3.0",
        );
    let (run, skipped) = load_candidates(&setup, &text, "f.toml", None).unwrap();
    assert!(run.is_empty());
    assert_eq!(skipped.len(), 1);
    assert!(
        skipped[0].reason.contains("future_key_m"),
        "{:?}",
        skipped[0]
    );
    // Asked for by name, it is an error.
    let only = vec!["lag".to_string()];
    let message = load_candidates(&setup, &text, "f.toml", Some(&only))
        .unwrap_err()
        .to_string();
    assert!(message.contains("future_key_m"), "{message}");
}

#[test]
fn the_built_in_candidates_load_and_the_sets_split_as_the_issue_says() {
    let setup = Setup::thesis().unwrap();
    let (run, _skipped) = load_candidates(&setup, BUILTIN_CANDIDATES, "built-in", None).unwrap();
    let names: Vec<&str> = run.iter().map(|c| c.name.as_str()).collect();
    for name in ["fopdt_20ms", "fopdt_30ms_dead_time", "second_order_30ms"] {
        assert!(names.contains(&name), "{names:?}");
    }
    let t = &setup.targets;
    for id in ["5.12", "5.2.1.3-g", "5.2.1.3-h"] {
        assert!(!t.fitted.contains(&id.to_string()) && !t.held_out.contains(&id.to_string()));
    }
    for id in ["5.7", "5.8", "5.9", "5.10", "5.11", "5.14"] {
        assert!(t.held_out.contains(&id.to_string()) && !t.fitted.contains(&id.to_string()));
    }
    assert_eq!(t.fitted.len(), 12);
    // No 1 kg run is in either set, and every fitted observation has a final position.
    let plant = toml::Table::new();
    let fitted = setup.run_set(&t.fitted, &plant).unwrap();
    assert_eq!(fitted.observations.len(), 36);
    assert_eq!(fitted.campaign.runs.len(), 36);
    let held = setup.run_set(&t.held_out, &plant).unwrap();
    assert_eq!(held.observations.len(), 18);
    for run in fitted.campaign.runs.iter().chain(&held.campaign.runs) {
        assert!(run.config.plant.added_mass_kg < 0.99, "{}", run.id);
    }
}
