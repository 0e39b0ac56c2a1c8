//! Gain tuning: a small swarm on a small case set never does worse than Table 4.1 there, stays
//! within its bounds, and repeats itself for the same seed.

use pneubench_lab::tune::{Budget, Tuner};
use pneubench_sim::config::SchemeName;

const RIG: &str = "[run]\nduration_s = 1.5\n";
const CASES: &str = "name = \"small\"\n[[cases]]\nname = \"steps\"\n[cases.matrix]\n\"trajectory.target_mm\" = [6.35, 38.1]\n";

#[test]
fn tuning_improves_on_table_4_1_reproducibly() {
    for scheme in [SchemeName::Smc1, SchemeName::Smc3] {
        let tuner = Tuner::new(RIG, "rig.toml", CASES, "cases.toml", scheme, &|| {}).unwrap();
        let budget = Budget {
            particles: 6,
            iterations: 3,
            seed: 9,
        };
        let a = tuner.tune(budget).unwrap();
        assert!(
            a.tuned_cost <= a.baseline_cost + 1e-12,
            "{scheme:?}: {} worse than {}",
            a.tuned_cost,
            a.baseline_cost
        );
        assert!(
            (2.0..=60.0).contains(&a.tuned.lambda) && (0.002..=0.1).contains(&a.tuned.boundary),
            "{scheme:?}: {:?}",
            a.tuned
        );
        let b = tuner.tune(budget).unwrap();
        assert_eq!(a.tuned, b.tuned, "same seed, different gains");
        assert_eq!(a.tuned_cases.len(), 2);
        // The written section is a valid [controller] for a config.
        let config = format!("{}{}", a.to_controller_toml(), RIG);
        pneubench_sim::Experiment::from_config(
            &pneubench_sim::Config::from_toml_str(&config, "gains").unwrap(),
            "gains",
        )
        .unwrap();
    }
}

#[test]
fn bad_inputs_are_refused() {
    let message =
        |r: Result<Tuner, pneubench_lab::CampaignError>| r.err().expect("refused").to_string();
    assert!(
        message(Tuner::new(
            "[plant]\nmass = 1\n",
            "rig.toml",
            CASES,
            "cases.toml",
            SchemeName::Smc2,
            &|| {}
        ))
        .contains("rig.toml")
    );
    assert!(
        message(Tuner::new(
            RIG,
            "rig.toml",
            "name = \"x\"\n",
            "cases.toml",
            SchemeName::Smc2,
            &|| {}
        ))
        .contains("no [[cases]]")
    );
}
