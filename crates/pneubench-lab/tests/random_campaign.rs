//! Random cases: draws from named distributions, stable seeds, clear errors, and a plan that
//! builds every run on demand with the same specs as the held campaign.

use pneubench_lab::Campaign;
use pneubench_lab::campaign::{Plan, RunSet};

const BASE: &str = r#"
name = "mc"
seed = 9
[defaults]
run = { duration_s = 0.3 }
[[cases]]
name = "rigs"
[cases.matrix]
"controller.scheme" = ["smc2", "smc3"]
[cases.random]
draws = 50
"plant.static_friction_n" = { dist = "uniform", low = 0.9, high = 1.26 }
"plant.added_mass_kg" = { dist = "truncated_normal", mean = 0.2, std = 0.2, low = 0.0, high = 0.5 }
"plant.damper_ns_per_m" = { dist = "log_normal", mu = 1.0, sigma = 0.3 }
"plant.valve_dead_time_s" = { dist = "normal", mean = 0.0, std = 1e-9 }
"#;

fn value(campaign: &Campaign, run: usize, key: &str) -> f64 {
    campaign.runs[run]
        .point
        .iter()
        .find(|(k, _)| k == key)
        .and_then(|(_, v)| v.as_float())
        .unwrap()
}

#[test]
fn draws_cross_the_matrix_and_stay_in_their_bounds() {
    let campaign = Campaign::from_toml_str(
        &BASE
            .replace("std = 1e-9", "std = 0.001")
            .replace("mean = 0.0, std = 0.001", "mean = 0.01, std = 0.001"),
        "mc.toml",
    )
    .unwrap();
    assert_eq!(campaign.runs.len(), 100);
    assert_eq!(campaign.runs[0].id, "rigs__smc2__r0");
    assert_eq!(campaign.runs[99].id, "rigs__smc3__r49");
    for d in 0..50 {
        let f = value(&campaign, d, "plant.static_friction_n");
        assert!((0.9..1.26).contains(&f), "{f}");
        assert_eq!(campaign.runs[d].config.plant.static_friction_n, f);
        let m = value(&campaign, d, "plant.added_mass_kg");
        assert!((0.0..=0.5).contains(&m), "{m}");
        assert!(value(&campaign, d, "plant.damper_ns_per_m") > 0.0);
        // Common random numbers: draw d is the same rig at both matrix points.
        for key in ["plant.static_friction_n", "plant.added_mass_kg"] {
            assert_eq!(value(&campaign, d, key), value(&campaign, 50 + d, key));
        }
        assert_ne!(campaign.runs[d].seed(), campaign.runs[50 + d].seed());
    }
}

#[test]
fn draws_are_stable_under_adding_cases_keys_and_draws() {
    let base = BASE.replace("mean = 0.0, std = 1e-9", "mean = 0.01, std = 0.001");
    let one = Campaign::from_toml_str(&base, "a").unwrap();
    let more = base
        .replace("draws = 50", "draws = 80")
        .replace(
            "[cases.random]\n",
            "[cases.random]\n\"plant.coulomb_friction_n\" = { dist = \"uniform\", low = 0.5, high = 0.8 }\n",
        )
        .replace(
            "[[cases]]\nname = \"rigs\"",
            "[[cases]]\nname = \"first\"\n[[cases]]\nname = \"rigs\"",
        );
    let two = Campaign::from_toml_str(&more, "b").unwrap();
    let first = two
        .runs
        .iter()
        .position(|r| r.id == "rigs__smc2__r0")
        .unwrap();
    for d in 0..50 {
        let (a, b) = (&one.runs[d], &two.runs[first + d]);
        assert_eq!(a.id, b.id);
        assert_eq!(a.seed(), b.seed());
        assert_eq!(
            a.config.plant.static_friction_n,
            b.config.plant.static_friction_n
        );
        assert_eq!(a.config.plant.added_mass_kg, b.config.plant.added_mass_kg);
    }
}

#[test]
fn uniform_and_normal_draws_have_their_moments() {
    let text = BASE
        .replace("draws = 50", "draws = 4000")
        .replace("\"controller.scheme\" = [\"smc2\", \"smc3\"]", "")
        .replace("mean = 0.0, std = 1e-9", "mean = 0.01, std = 0.002");
    let plan = Plan::from_toml_str(&text, "m", 1_000_000).unwrap();
    let n = plan.len() as f64;
    let (mut sum_u, mut sum_n, mut sq_n) = (0.0, 0.0, 0.0);
    for i in 0..plan.len() {
        let (_, point, _, _) = plan.point(i);
        let get = |key: &str| {
            point
                .iter()
                .find(|(k, _)| k == key)
                .unwrap()
                .1
                .as_float()
                .unwrap()
        };
        sum_u += get("plant.static_friction_n");
        let x = get("plant.valve_dead_time_s");
        sum_n += x;
        sq_n += x * x;
    }
    // Uniform on [0.9, 1.26): mean 1.08, sd 0.104; 4 standard errors.
    assert!((sum_u / n - 1.08).abs() < 4.0 * 0.104 / n.sqrt());
    let mean = sum_n / n;
    let sd = (sq_n / n - mean * mean).sqrt();
    assert!((mean - 0.01).abs() < 4.0 * 0.002 / n.sqrt(), "{mean}");
    assert!((sd - 0.002).abs() < 0.0002, "{sd}");
}

#[test]
fn a_plan_builds_the_same_runs_as_the_held_campaign() {
    let text = BASE.replace("mean = 0.0, std = 1e-9", "mean = 0.01, std = 0.001");
    let held = Campaign::from_toml_str(&text, "x").unwrap();
    let plan = Plan::from_toml_str(&text, "x", 1000).unwrap();
    plan.check().unwrap();
    assert_eq!(plan.run_count(), held.runs.len());
    assert_eq!(plan.swept_keys(), held.swept_keys());
    for (i, run) in held.runs.iter().enumerate() {
        let built = plan.build(i).unwrap();
        assert_eq!(built.id, run.id);
        assert_eq!(built.point, run.point);
        assert_eq!(built.config, run.config);
    }
    // The reproducing config builds the same run.
    let toml = plan.reproduce(7).unwrap();
    let config = pneubench_sim::Config::from_toml_str(&toml, "r").unwrap();
    assert_eq!(config, held.runs[7].config);
}

#[test]
fn bad_distributions_are_explained() {
    let cases = [
        (
            "dist = \"uniform\", low = 0.9, high = 1.26",
            "dist = \"gamma\", low = 0.9, high = 1.26",
            "unknown distribution `gamma`",
        ),
        (
            "dist = \"uniform\", low = 0.9, high = 1.26",
            "dist = \"uniform\", low = 1.3, high = 1.26",
            "`low` (1.3) must be less than `high` (1.26)",
        ),
        (
            "dist = \"uniform\", low = 0.9, high = 1.26",
            "dist = \"uniform\", low = 0.9",
            "needs the parameter `high`",
        ),
        (
            "dist = \"uniform\", low = 0.9, high = 1.26",
            "dist = \"uniform\", low = 0.9, high = 1.26, std = 1",
            "`std` is not a parameter of `uniform`",
        ),
        (
            "dist = \"uniform\", low = 0.9, high = 1.26",
            "dist = \"uniform\", low = \"a\", high = 1.26",
            "parameter `low` must be a number",
        ),
        (
            "mu = 1.0, sigma = 0.3",
            "mu = 1.0, sigma = -0.3",
            "`sigma` must be greater than 0",
        ),
        (
            "mean = 0.2, std = 0.2, low = 0.0, high = 0.5",
            "mean = 0.2, std = 0.01, low = 5.0, high = 6.0",
            "of the normal's mass",
        ),
        (
            "draws = 50",
            "draws = 0",
            "`draws` must be a whole number of at least 1",
        ),
        ("draws = 50", "", "needs `draws = N`"),
        (
            "\"plant.damper_ns_per_m\" = { dist",
            "damper = { dist",
            "must be SECTION.KEY",
        ),
        (
            "\"plant.damper_ns_per_m\" = { dist",
            "\"controller.scheme\" = { dist",
            "both a matrix key and a random key",
        ),
        (
            "mean = 0.0, std = 1e-9",
            "mean = -1.0, std = 1e-9",
            "valve_dead_time_s",
        ),
        // A number drawn for a key that takes a name: the error names the key.
        (
            "\"plant.damper_ns_per_m\" = { dist",
            "\"plant.valve\" = { dist",
            "plant.valve: invalid type",
        ),
        (
            "\"plant.damper_ns_per_m\" = { dist",
            "\"run.control\" = { dist",
            "run.control: invalid type",
        ),
    ];
    for (from, to, expected) in cases {
        let text = BASE.replace(from, to);
        assert_ne!(text, BASE, "{from}");
        let message =
            match Plan::from_toml_str(&text, "bad.toml", 1_000_000).and_then(|p| p.check()) {
                Ok(()) => panic!("accepted: {to}"),
                Err(e) => e.to_string(),
            };
        assert!(message.contains("bad.toml"), "{message}");
        assert!(message.contains(expected), "{to}: {message}");
        if expected.contains("parameter") || expected.contains("distribution") {
            assert!(message.contains("plant."), "names the key: {message}");
        }
    }
}

#[test]
fn too_many_draws_are_refused_with_the_limit() {
    let text = BASE.replace("draws = 50", "draws = 600000");
    let message = Plan::from_toml_str(&text, "big.toml", 1_000_000)
        .unwrap_err()
        .to_string();
    assert!(message.contains("more than 1000000 runs"), "{message}");
    let eager = Campaign::from_toml_str(&text, "big.toml")
        .unwrap_err()
        .to_string();
    assert!(eager.contains("more than 100000 runs"), "{eager}");
}

#[test]
fn plans_of_the_built_in_campaigns_build_the_held_runs() {
    for (name, _) in pneubench_lab::campaign::BUILTIN {
        let held = Campaign::load(name).unwrap();
        let plan = Plan::load(name, 1_000_000).unwrap();
        assert_eq!(plan.len(), held.runs.len(), "{name}");
        assert_eq!(plan.swept_keys(), held.swept_keys(), "{name}");
        assert_eq!(plan.case_counts(), held.case_counts(), "{name}");
        for (i, run) in held.runs.iter().enumerate() {
            let built = plan.build(i).unwrap();
            assert_eq!((&built.id, &built.config), (&run.id, &run.config), "{name}");
        }
        for table in &held.tables {
            for scheme in [
                pneubench_sim::config::SchemeName::Smc1,
                pneubench_sim::config::SchemeName::Smc2,
                pneubench_sim::config::SchemeName::Smc3,
            ] {
                assert_eq!(
                    RunSet::table_run(&plan, table, scheme),
                    held.table_run(table, scheme),
                    "{name} {}",
                    table.id
                );
            }
        }
    }
}
