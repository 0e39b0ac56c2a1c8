//! Campaign files: matrix expansion, seeds, and every kind of bad file refused up front.

use pneubench_lab::Campaign;

const SMALL: &str = r#"
name = "small"
seed = 5
[profiles.quick]
run = { duration_s = 0.6 }
[[cases]]
name = "steps"
profile = "quick"
config = { plant = { valve = "fopdt" } }
[cases.matrix]
"trajectory.target_mm" = [6.35, 38.1]
"controller.scheme" = ["smc1", "smc2", "smc3"]
[[cases]]
name = "fixed_seed"
config = { run = { duration_s = 0.3, seed = 42 } }
[[tables]]
id = "t1"
title = "A table"
case = "steps"
where = { "trajectory.target_mm" = 38.1 }
time_to_band_s = { smc1 = 0.5, smc2 = 0.4 }
"#;

#[test]
fn matrix_expands_in_order_with_stable_seeds() {
    let campaign = Campaign::from_toml_str(SMALL, "small.toml").unwrap();
    let ids: Vec<&str> = campaign.runs.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "steps__6.35_smc1",
            "steps__6.35_smc2",
            "steps__6.35_smc3",
            "steps__38.1_smc1",
            "steps__38.1_smc2",
            "steps__38.1_smc3",
            "fixed_seed"
        ]
    );
    let run = &campaign.runs[4];
    assert_eq!(run.config.trajectory.target_mm, 38.1);
    assert_eq!(run.config.run.duration_s, 0.6);
    assert_eq!(campaign.runs[6].seed(), 42);
    // Seeds depend on the campaign seed and the run id only, not on the other cases.
    let alone = SMALL.replace(
        "[[cases]]\nname = \"fixed_seed\"",
        "[[cases]]\nname = \"other\"",
    );
    let other = Campaign::from_toml_str(&alone, "small.toml").unwrap();
    assert_eq!(other.runs[4].seed(), run.seed());
    let reseeded = Campaign::from_toml_str(&SMALL.replace("seed = 5", "seed = 6"), "x").unwrap();
    assert_ne!(reseeded.runs[4].seed(), run.seed());
}

#[test]
fn campaign_runs_are_reproducible() {
    let campaign = Campaign::from_toml_str(SMALL, "small.toml").unwrap();
    let a = campaign.run(None, &|| {}).unwrap();
    let b = campaign.run(None, &|| {}).unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.outcome, y.outcome, "{}", x.spec.id);
    }
}

fn refused(text: &str, expected: &str) {
    match Campaign::from_toml_str(text, "bad.toml") {
        Ok(_) => panic!("accepted a campaign that should fail with {expected:?}"),
        Err(e) => {
            let message = e.to_string();
            assert!(message.contains("bad.toml"), "{message}");
            assert!(
                message.contains(expected),
                "wanted {expected:?} in {message:?}"
            );
        }
    }
}

#[test]
fn bad_campaigns_are_refused_before_running() {
    refused("name = \"x\"\n", "no [[cases]]");
    refused(
        "name = \"x\"\ncolour = 1\n[[cases]]\nname = \"a\"\n",
        "unknown field `colour`",
    );
    refused(
        "name = \"x\"\n[[cases]]\nname = \"a\"\n[cases.matrix]\n\"controller.scheme\" = []\n",
        "empty list",
    );
    refused(
        "name = \"x\"\n[[cases]]\nname = \"a\"\n[cases.matrix]\n\"controller.scheme\" = [\"smc1\", \"smc7\"]\n",
        "unknown variant `smc7`",
    );
    refused(
        "name = \"x\"\n[[cases]]\nname = \"a\"\nconfig = { controller = { gains = \"table_9\" } }\n",
        "table_4_1",
    );
    refused(
        "name = \"x\"\n[[cases]]\nname = \"a\"\nprofile = \"nope\"\n",
        "unknown profile `nope`",
    );
    refused(
        "name = \"x\"\n[[cases]]\nname = \"a\"\nconfig = { plant = { moving_mass_kg = -1 } }\n",
        "[plant] moving_mass_kg = -1",
    );
    refused(
        "name = \"x\"\n[[cases]]\nname = \"a\"\nconfig = { plant = { moving_mas_kg = 1 } }\n",
        "unknown field `moving_mas_kg`",
    );
    refused(
        "name = \"x\"\n[[cases]]\nname = \"a\"\n[cases.matrix]\n\"scheme\" = [\"smc1\"]\n",
        "SECTION.KEY",
    );
    refused(
        "name = \"x\"\n[[cases]]\nname = \"a\"\n[[cases]]\nname = \"a\"\n",
        "a second case",
    );
    refused(
        "name = \"x\"\n[[cases]]\nname = \"a\"\n[[tables]]\nid = \"t\"\ntitle = \"t\"\ncase = \"b\"\n",
        "no case `b`",
    );
    refused(
        "name = \"x\"\n[[cases]]\nname = \"a\"\n[cases.matrix]\n\"trajectory.target_mm\" = [1, 2]\n\
         [[tables]]\nid = \"t\"\ntitle = \"t\"\ncase = \"a\"\ntime_to_band_s = { smc2 = 1 }\n",
        "picks 2 runs",
    );
    refused("thesis-that-does-not-exist", "");
    assert!(
        Campaign::load("no-such-campaign")
            .unwrap_err()
            .to_string()
            .contains("built-in: thesis")
    );
}
