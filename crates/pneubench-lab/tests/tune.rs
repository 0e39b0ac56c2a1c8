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

/// A search boxed into gains far slower than Table 4.1 (a sliding line of 2 to 2.01 1/s never
/// reaches the band within the run) returns Table 4.1, and says so, rather than worse gains.
#[test]
fn a_search_that_finds_nothing_better_keeps_the_baseline() {
    let mut tuner = Tuner::new(
        RIG,
        "rig.toml",
        CASES,
        "cases.toml",
        SchemeName::Smc1,
        &|| {},
    )
    .unwrap();
    tuner.set_bound("lambda", 2.0, 2.01).unwrap();
    let result = tuner
        .tune(Budget {
            particles: 2,
            iterations: 1,
            seed: 1,
        })
        .unwrap();
    assert!(result.kept_baseline, "{}", result.table());
    assert_eq!(result.tuned, result.baseline);
    assert_eq!(result.tuned_cost, result.baseline_cost);
    // The search's best sat on its box, which is why it lost: still a warning.
    assert!(
        result.on_bounds.iter().any(|o| o.gain == "lambda"),
        "{:?}",
        result.on_bounds
    );
    let warnings = result.warnings();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("no gains better than Table 4.1")),
        "{warnings:?}"
    );
    // An open search keeps what it found.
    let open = Tuner::new(
        RIG,
        "rig.toml",
        CASES,
        "cases.toml",
        SchemeName::Smc1,
        &|| {},
    )
    .unwrap()
    .tune(Budget {
        particles: 6,
        iterations: 3,
        seed: 9,
    })
    .unwrap();
    assert_eq!(open.kept_baseline, open.tuned == open.baseline);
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

/// The always-on 30 ms dead-time rig of the control issue, 3 s runs.
const DEAD_TIME_RIG: &str =
    "[plant]\nrig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.03\n[run]\nduration_s = 3.0\n";

/// A case built to overshoot: the 69.85 mm step with the second-order valve and 1 kg the law
/// does not know, where dsmc with lambda 25, q 100, phi 0.01, damping ratio 2.8 and eps 0.5
/// overshoots by about five counts, faster than the same with more damping (4.0), which does
/// not overshoot.
const OVERSHOOT_CASE: &str = "name = \"overshoot\"\n[[cases]]\nname = \"step\"\n\
    config = { plant = { valve = \"second_order\", added_mass_kg = 1.0 }, \
    controller = { model_mass_kg = 0.268 }, trajectory = { target_mm = 69.85 } }\n";

#[test]
fn infeasible_candidates_rank_behind_every_feasible_one() {
    use pneubench_lab::tune::{INFEASIBLE, case_violation, feasible, objective};
    let tuner = Tuner::new(
        DEAD_TIME_RIG,
        "rig.toml",
        OVERSHOOT_CASE,
        "overshoot.toml",
        SchemeName::Dsmc,
        &|| {},
    )
    .unwrap();
    let fast = pneubench_lab::tune::Gains {
        lambda: 25.0,
        k: 100.0,
        boundary: 0.01,
        exponent: 2.8,
        zeta: 0.5,
    };
    let damped = pneubench_lab::tune::Gains {
        exponent: 4.0,
        ..fast
    };
    let (fast_cases, damped_cases) = (tuner.evaluate(&fast), tuner.evaluate(&damped));
    let (f, d) = (&fast_cases[0], &damped_cases[0]);
    let count_mm = 25.4 / 2000.0;
    // The case as built: the fast candidate overshoots beyond one count but is faster.
    assert!(
        f.metrics.overshoot_mm.unwrap() > 2.0 * count_mm,
        "{:?}",
        f.metrics
    );
    assert!(
        d.metrics.overshoot_mm.unwrap() <= count_mm,
        "{:?}",
        d.metrics
    );
    assert!(f.metrics.time_to_band_s.unwrap() < d.metrics.time_to_band_s.unwrap());
    assert!(f.merit < d.merit);
    // The overshoot is a hard constraint: the faster candidate is infeasible and ranks behind.
    assert!(f.violation > 0.0 && d.violation == 0.0);
    assert!(!feasible(&fast_cases) && feasible(&damped_cases));
    assert!(objective(&fast_cases) >= INFEASIBLE);
    assert!(objective(&damped_cases) < INFEASIBLE);
    assert_eq!(objective(&damped_cases), d.merit);
    // Among the infeasible, by the violation: less overshoot ranks ahead.
    assert!(
        (f.violation - (f.metrics.overshoot_mm.unwrap() - count_mm)).abs() < 1e-12,
        "{}",
        f.violation
    );
    // One count of overshoot and 0.1 mm of error are allowed; more is not.
    let mut m = d.metrics.clone();
    (m.overshoot_mm, m.sse_mm) = (Some(count_mm), Some(0.1));
    assert_eq!(case_violation(&m, count_mm), 0.0);
    m.sse_mm = Some(0.1001);
    assert!(case_violation(&m, count_mm) > 0.0);
    m.sse_mm = Some(0.0);
    m.time_to_band_s = None;
    assert_eq!(case_violation(&m, count_mm), 1.0);
    // The swarm, whose box holds both damping ratios, returns a feasible candidate.
    let mut tuner = tuner;
    tuner.set_bound("lambda", 24.99, 25.0).unwrap();
    tuner.set_bound("exponent", 2.8, 4.0).unwrap();
    let result = tuner
        .tune(Budget {
            particles: 4,
            iterations: 2,
            seed: 3,
        })
        .unwrap();
    assert!(result.tuned_feasible, "{}", result.table());
    assert!(result.tuned_cost < INFEASIBLE);
    assert_eq!(result.baseline_feasible, result.baseline_cost < INFEASIBLE);
}

/// The default case set loads on a rig and covers what its documentation says: loads known and
/// unknown up to 1 kg, dead times of 20 to 40 ms, friction 40 % either side of nominal, the
/// twin's candidate plants, seeded random rigs; the held-out set shares no run with it.
#[test]
fn the_robust_case_set_covers_what_it_says() {
    use pneubench_lab::campaign::Campaign;
    use pneubench_lab::tune::{HELD_OUT, ROBUST};
    Tuner::new(
        DEAD_TIME_RIG,
        "rig.toml",
        ROBUST,
        "tune_robust",
        SchemeName::Psmc,
        &|| {},
    )
    .unwrap()
    .with_held_out(HELD_OUT, "tune_held_out")
    .unwrap();
    let set = Campaign::from_toml_str(ROBUST, "tune_robust").unwrap();
    assert_eq!(set.runs.len(), 40);
    assert_eq!(
        Campaign::load("tune_robust").unwrap().runs.len(),
        40,
        "built in"
    );
    let configs: Vec<_> = set.runs.iter().map(|r| &r.config).collect();
    let known = |c: &&pneubench_sim::Config| c.controller.model_mass_kg.is_none();
    let load = |c: &&pneubench_sim::Config| c.plant.added_mass_kg;
    assert!(configs.iter().any(|c| known(c) && load(c) == 1.0));
    assert!(configs.iter().any(|c| !known(c) && load(c) == 1.0));
    assert!(configs.iter().all(|c| (0.0..=1.0).contains(&load(c))));
    assert!(
        configs
            .iter()
            .filter(|c| !known(c))
            .all(|c| c.controller.model_mass_kg == Some(0.268))
    );
    let dead: Vec<f64> = configs.iter().map(|c| c.plant.valve_dead_time_s).collect();
    let (low, high) = dead
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), &d| (l.min(d), h.max(d)));
    assert_eq!((low, high), (0.02, 0.04));
    for (scale, coulomb, viscous) in [(0.6, 0.48, 13.68), (1.4, 1.12, 31.92)] {
        assert!(
            configs.iter().any(|c| c.plant.coulomb_friction_n == coulomb
                && c.plant.viscous_friction_ns_per_m == viscous
                && (c.plant.static_friction_n - 0.9 * scale).abs() < 1e-12),
            "friction x{scale}"
        );
    }
    let frictions_in_range = configs.iter().all(|c| {
        (0.48..=1.12).contains(&c.plant.coulomb_friction_n)
            && (0.54..=1.26).contains(&c.plant.static_friction_n)
            && (13.68..=31.92).contains(&c.plant.viscous_friction_ns_per_m)
    });
    assert!(frictions_in_range);
    // Wherever the plant's friction is not the nominal 22.8 N s/m, 0.8 N, 0.9 N, the law keeps
    // the nominal model (without the keys it would take the plant's own friction).
    let nominal_model = |c: &&pneubench_sim::Config| {
        c.controller.model_viscous_friction_ns_per_m == Some(22.8)
            && c.controller.model_coulomb_friction_n == Some(0.8)
            && c.controller.model_static_friction_n == Some(0.9)
    };
    let moved = |c: &&pneubench_sim::Config| {
        c.plant.coulomb_friction_n != 0.8
            || c.plant.static_friction_n != 0.9
            || c.plant.viscous_friction_ns_per_m != 22.8
    };
    let held_out = Campaign::from_toml_str(HELD_OUT, "tune_held_out").unwrap();
    for c in configs
        .iter()
        .copied()
        .chain(held_out.runs.iter().map(|r| &r.config))
    {
        assert!(!moved(&c) || nominal_model(&c), "{:?}", c.plant);
    }
    let valve = |c: &&pneubench_sim::Config| format!("{:?}", c.plant.valve);
    for kind in ["VentDeadTime", "SecondOrder", "Fopdt"] {
        assert!(configs.iter().any(|c| valve(c) == kind), "{kind}");
    }
    assert!(
        configs
            .iter()
            .any(|c| valve(c) == "VentDeadTime" && known(c) && load(c) == 1.0)
    );
    assert!(configs.iter().any(|c| c.plant.line_length_m == Some(5.0)));
    assert!(configs.iter().any(
        |c| c.plant.idle_chamber.is_some() && c.controller.bias_pressure_pa == Some(100_000.0)
    ));
    let random: Vec<_> = set
        .runs
        .iter()
        .filter(|r| r.case_name == "random")
        .collect();
    assert_eq!(random.len(), 8);
    let drawn: std::collections::HashSet<u64> = random
        .iter()
        .map(|r| r.config.plant.valve_dead_time_s.to_bits())
        .collect();
    assert_eq!(drawn.len(), 8, "every random rig its own dead time");
    // The held-out set: none of its runs is a run of the tuning set.
    let held = Campaign::from_toml_str(HELD_OUT, "tune_held_out").unwrap();
    assert_eq!(held.runs.len(), 29);
    for run in &held.runs {
        assert!(
            !set.runs.iter().any(|r| r.config == run.config),
            "{} is in the tuning set",
            run.id
        );
    }
}

/// A tiny tune on the robust set is reproducible bit for bit: the same gains, costs and every
/// case's metrics, tuned and held out.
#[test]
fn a_tiny_robust_tune_repeats_bit_for_bit() {
    use pneubench_lab::tune::{HELD_OUT, ROBUST};
    let tune = || {
        Tuner::new(
            DEAD_TIME_RIG,
            "rig.toml",
            ROBUST,
            "tune_robust",
            SchemeName::Dsmc,
            &|| {},
        )
        .unwrap()
        .with_held_out(HELD_OUT, "tune_held_out")
        .unwrap()
        .tune(Budget {
            particles: 2,
            iterations: 1,
            seed: 5,
        })
        .unwrap()
    };
    let (a, b) = (tune(), tune());
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
    assert_eq!(a.tuned_cases.len(), 40);
    assert_eq!(a.held_out_cases.len(), 29);
}

/// The robust recipe's move profile and estimates (README "A robust recipe") on the dead-time
/// rig, 3 s runs: a landing of 3 mm from 20 mm/s.
const RECIPE_RIG: &str = "[plant]\nrig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.03\n\
    [controller]\nscheme = \"dsmc\"\nmove_acceleration_mps2 = 20.0\nmove_speed_mps = 0.3\n\
    move_landing_speed_mps = 0.02\nmove_landing_m = 0.003\nmass_estimate = true\n\
    friction_estimate = true\nmeasured_force = true\ndead_time_estimate = true\n\
    bias_pressure_pa = 100000.0\n[run]\nduration_s = 3.0\n";

/// One 6.35 mm step.
const ONE_STEP: &str = "name = \"one\"\n[[cases]]\nname = \"step\"\n\
    config = { trajectory = { target_mm = 6.35 } }\n";

fn no_progress() {}

/// dsmc on [`RECIPE_RIG`] over [`ONE_STEP`].
fn recipe_tuner() -> Tuner<'static> {
    Tuner::new(
        RECIPE_RIG,
        "rig.toml",
        ONE_STEP,
        "one.toml",
        SchemeName::Dsmc,
        &no_progress,
    )
    .unwrap()
}

/// A search over the landing keys with the gains moves them within their bounds, runs every
/// case with the candidate's landing (not CONFIG's), reports the keys in the table and the
/// written section, and the section with CONFIG's other keys is a valid config.
#[test]
fn a_search_moves_the_landing_keys() {
    let mut tuner = recipe_tuner();
    tuner.set_bound("move_landing_m", 0.0005, 0.005).unwrap();
    tuner
        .set_bound("move_landing_speed_mps", 0.01, 0.1)
        .unwrap();
    let budget = Budget {
        particles: 4,
        iterations: 2,
        seed: 2,
    };
    let result = tuner.tune(budget).unwrap();
    let keys: Vec<&str> = result.tuned_move.iter().map(|m| m.key).collect();
    assert_eq!(keys, ["move_landing_speed_mps", "move_landing_m"]);
    let config: Vec<f64> = result.baseline_move.iter().map(|m| m.value).collect();
    assert_eq!(config, [0.02, 0.003]);
    assert!(!result.kept_baseline, "{}", result.table());
    let (speed, landing) = (result.tuned_move[0].value, result.tuned_move[1].value);
    assert!((0.01..=0.1).contains(&speed) && (0.0005..=0.005).contains(&landing));
    assert_ne!((speed, landing), (0.02, 0.003), "the landing moved");
    assert!(result.tuned_cost <= result.baseline_cost);
    // The tuned cases ran the tuned landing: the same gains on CONFIG's landing run otherwise.
    let on_config = tuner.evaluate(&result.tuned);
    assert_ne!(on_config[0].metrics, result.tuned_cases[0].metrics);
    // Reported: in the search bounds, the table and the written section.
    let section = result.to_controller_toml();
    assert!(
        section.contains("move_landing_m 0.0005..0.005 (--bound)"),
        "{section}"
    );
    assert!(
        section.contains(&format!("move_landing_m = {landing:.6}")),
        "{section}"
    );
    assert!(
        result
            .table()
            .contains("move keys searched: move_landing_speed_mps")
    );
    let json = serde_json::to_value(&result).unwrap();
    assert_eq!(json["tuned_move"][1]["key"], "move_landing_m");
    // The section over CONFIG's [controller] is a config the CLI takes, with the tuned landing.
    let mut rig: toml::Table = toml::from_str(RECIPE_RIG).unwrap();
    let tuned: toml::Table = toml::from_str(&section).unwrap();
    let controller = rig["controller"].as_table_mut().unwrap();
    for (key, value) in tuned["controller"].as_table().unwrap() {
        controller.insert(key.clone(), value.clone());
    }
    let merged =
        pneubench_sim::Config::from_toml_str(&toml::to_string(&rig).unwrap(), "tuned").unwrap();
    assert!((merged.controller.move_landing_m - landing).abs() < 1e-6);
    // The same seed, the same search.
    let again = tuner.tune(budget).unwrap();
    assert_eq!(again.tuned_move, result.tuned_move);
    assert_eq!(again.tuned, result.tuned);
}

/// A move-key bound the tuner cannot search is refused with an error naming the key: outside
/// what the config takes, for a scheme without a move profile, half a landing, a landing
/// faster than the move, and the same from a case set's `[bounds]`.
#[test]
fn a_bad_move_bound_is_refused_naming_it() {
    let tuner = |rig: &str, cases: &str, scheme| {
        Tuner::new(rig, "rig.toml", cases, "cases.toml", scheme, &|| {}).unwrap()
    };
    let budget = Budget {
        particles: 2,
        iterations: 0,
        seed: 1,
    };
    let message = |e: pneubench_lab::CampaignError| e.to_string();
    let mut t = tuner(RECIPE_RIG, ONE_STEP, SchemeName::Dsmc);
    let e = message(t.set_bound("move_landing_m", 0.001, 0.5).unwrap_err());
    assert!(e.contains("`move_landing_m`") && e.contains("0.1"), "{e}");
    let mut t = tuner(RIG, CASES, SchemeName::Smc2);
    let e = message(t.set_bound("move_landing_m", 0.001, 0.004).unwrap_err());
    assert!(
        e.contains("`move_landing_m`") && e.contains("psmc and dsmc"),
        "{e}"
    );
    // CONFIG without a landing: searching its distance alone is half a landing.
    let no_landing = RECIPE_RIG
        .replace("move_landing_speed_mps = 0.02\n", "")
        .replace("move_landing_m = 0.003\n", "");
    let mut t = tuner(&no_landing, ONE_STEP, SchemeName::Dsmc);
    t.set_bound("move_landing_m", 0.001, 0.004).unwrap();
    let e = message(t.tune(budget).unwrap_err());
    assert!(
        e.contains("`move_landing_m`")
            && e.contains("case `step")
            && e.contains("move_landing_speed_mps is 0"),
        "{e}"
    );
    // Both landing keys searched: accepted on the same CONFIG.
    t.set_bound("move_landing_speed_mps", 0.01, 0.1).unwrap();
    assert_eq!(t.check_bounds().map_err(message), Ok(()));
    // A landing speed that can exceed the move speed (0.3 m/s).
    let mut t = tuner(RECIPE_RIG, ONE_STEP, SchemeName::Dsmc);
    t.set_bound("move_landing_speed_mps", 0.01, 0.5).unwrap();
    let e = message(t.check_bounds().unwrap_err());
    assert!(
        e.contains("`move_landing_speed_mps`") && e.contains("move_speed_mps"),
        "{e}"
    );
    // From the case set's [bounds].
    let cases = format!("{ONE_STEP}[bounds]\nmove_landing_m = [0.0, 0.004]\n");
    let e = Tuner::new(
        RECIPE_RIG,
        "rig.toml",
        &cases,
        "cases.toml",
        SchemeName::Dsmc,
        &|| {},
    )
    .err()
    .map(message)
    .expect("refused");
    assert!(
        e.contains("cases.toml") && e.contains("`move_landing_m`"),
        "{e}"
    );
}

/// Without a move-key bound nothing of the move profile is searched: the bounds are the
/// gains' defaults, the result has no move keys (nor the JSON, nor the written section), and
/// every case ran CONFIG's own move profile (the tuned cases are those of the tuned gains
/// alone).
#[test]
fn without_a_move_bound_the_search_is_the_gains_alone() {
    let tuner = recipe_tuner();
    let result = tuner
        .tune(Budget {
            particles: 3,
            iterations: 1,
            seed: 4,
        })
        .unwrap();
    assert_eq!(
        result.bounds,
        pneubench_lab::tune::bounds::default_bounds(SchemeName::Dsmc)
    );
    assert!(result.tuned_move.is_empty() && result.baseline_move.is_empty());
    let json = serde_json::to_value(&result).unwrap();
    assert!(json.get("tuned_move").is_none() && json.get("baseline_move").is_none());
    assert!(!result.to_controller_toml().contains("move_"));
    assert!(!result.table().contains("move keys"));
    assert_eq!(tuner.evaluate(&result.tuned), result.tuned_cases);
}
