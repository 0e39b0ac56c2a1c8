//! The ranking the thesis campaign's report shows (`calibrate/ranking.json`, written by
//! `pneubench calibrate --out DIR` as `DIR/ranking.json`) is what its fitted values give: every
//! candidate is re-run at its shipped fitted values (read bit for bit from `fitted_bits`) on the
//! fitted and the held-out tables, and each figure (losses, criterion, the fitted and held-out
//! scores) must equal the shipped one to 1e-13 relative (the figures are computed bit for bit
//! alike; a JSON number may parse back an ulp off); the file holds every candidate of the built-in `candidates.toml` that this
//! plant runs, and nothing else. When a model or a candidate changes, regenerate it:
//!
//! ```sh
//! pneubench calibrate --out /tmp/cal && cp /tmp/cal/ranking.json crates/pneubench-lab/calibrate/
//! ```

use pneubench_lab::calibrate::candidates::BUILTIN_CANDIDATES;
use pneubench_lab::calibrate::loss::LossWeights;
use pneubench_lab::calibrate::targets::Setup;
use pneubench_lab::calibrate::{Settings, load_candidates, score_at};
use serde_json::Value;
use std::sync::atomic::AtomicBool;

static NO_CANCEL: AtomicBool = AtomicBool::new(false);

const SHIPPED: &str = include_str!("../calibrate/ranking.json");

/// Equal JSON values, numbers to 1e-13 relative.
fn close(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            x == y || (x - y).abs() <= 1e-13 * x.abs().max(y.abs())
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| close(p, q))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| close(v, w)))
        }
        _ => a == b,
    }
}

#[test]
fn shipped_ranking_is_what_its_fitted_values_give() {
    let shipped: Value = serde_json::from_str(SHIPPED).expect("ranking.json parses");
    let setup = Setup::thesis().expect("the thesis setup");
    let (candidates, _) = load_candidates(&setup, BUILTIN_CANDIDATES, "built-in", None).unwrap();
    let listed = shipped["candidates"].as_array().expect("candidates");
    let mut names: Vec<&str> = listed.iter().map(|c| c["name"].as_str().unwrap()).collect();
    names.sort_unstable();
    let mut expected: Vec<&str> = candidates.iter().map(|c| c.name.as_str()).collect();
    expected.sort_unstable();
    assert_eq!(
        names, expected,
        "ranking.json is out of date: regenerate it"
    );
    let settings = Settings {
        budget: shipped["settings"]["budget"].as_u64().unwrap() as usize,
        seed: shipped["settings"]["seed"].as_u64().unwrap(),
        threads: 2,
        weights: serde_json::from_value::<LossWeights>(shipped["settings"]["weights"].clone())
            .expect("weights"),
    };
    assert_eq!(
        settings.weights,
        LossWeights::default(),
        "shipped with the default loss"
    );
    for entry in listed {
        let name = entry["name"].as_str().unwrap();
        let candidate = candidates.iter().find(|c| c.name == name).unwrap();
        let fitted = entry["fitted"].as_array().unwrap();
        assert_eq!(fitted.len(), candidate.free.len(), "{name}");
        let bits = entry["fitted_bits"].as_array().unwrap();
        let values: Vec<f64> = candidate
            .free
            .iter()
            .zip(fitted)
            .zip(bits)
            .map(|((p, f), b)| {
                assert_eq!(f["key"].as_str().unwrap(), p.key, "{name}");
                let value = f64::from_bits(u64::from_str_radix(b.as_str().unwrap(), 16).unwrap());
                assert!(close(&serde_json::json!(value), &f["value"]), "{name}");
                value
            })
            .collect();
        let scored = score_at(&setup, candidate, &values, &settings, &NO_CANCEL).unwrap();
        let check = |what: &str, got: Value| {
            assert!(
                close(&got, &entry[what]),
                "{name}: {what} differs from ranking.json: {got} vs {}",
                entry[what]
            );
        };
        check("fit_loss", serde_json::json!(scored.fit_loss.total));
        check(
            "criterion",
            serde_json::json!(2.0 * scored.held_out_loss.total),
        );
        check(
            "aic_fit",
            serde_json::json!(2.0 * scored.fit_loss.total + 2.0 * values.len() as f64),
        );
        check(
            "fitted_score",
            serde_json::to_value(&scored.fitted_score).unwrap(),
        );
        check("held_out", serde_json::to_value(&scored.held_out).unwrap());
    }
}
