//! `identify` tells the two valve models apart on simulated rigs it did not see (sensor noise
//! on): an always-on dead time (fopdt) shows in the step from vent and in the pressurised PRBS
//! alike; a dead time only on reopening from vent (vent_dead_time) only in the step. Each dead
//! time within one sample, and the model named.

use pneubench_lab::identify::{fit, run_experiments};
use pneubench_sim::{Config, Experiment};

fn identify(plant: &str, seed: u64) -> pneubench_lab::identify::Estimates {
    let text = format!("[plant]\n{plant}\npressure_sensor_noise_pa = 400\n[run]\nseed = {seed}\n");
    let experiment =
        Experiment::from_config(&Config::from_toml_str(&text, "<test>").unwrap(), "<test>")
            .unwrap();
    let (manifest, logs) = run_experiments(&experiment);
    fit(&manifest, &logs).unwrap()
}

fn within_a_sample(name: &str, got: f64, truth: f64) {
    assert!(
        (got - truth).abs() <= 0.001 + 1e-9,
        "{name}: {got} vs {truth}"
    );
}

#[test]
fn the_valve_model_and_both_dead_times_are_identified() {
    let cases = [
        (
            "valve = \"fopdt\"\nvalve_dead_time_s = 0.025",
            "fopdt",
            0.025,
            0.025,
        ),
        (
            "valve = \"fopdt\"\nvalve_dead_time_s = 0.0",
            "fopdt",
            0.0,
            0.0,
        ),
        (
            "valve = \"vent_dead_time\"\nvalve_dead_time_s = 0.03\nvalve_time_constant_s = 0.018",
            "vent_dead_time",
            0.03,
            0.0,
        ),
        (
            "valve = \"vent_dead_time\"\nvalve_dead_time_s = 0.022\nvalve_line_delay_s = 0.004\n\
             valve_exhaust_time_constant_s = 0.025",
            "vent_dead_time",
            0.026,
            0.004,
        ),
    ];
    for (seed, (plant, model, from_vent, from_pressure)) in cases.into_iter().enumerate() {
        let e = identify(plant, seed as u64 + 1);
        assert_eq!(e.valve_model, model, "{plant}");
        within_a_sample(plant, e.valve_dead_time_s.value, from_vent);
        let p = e.valve_dead_time_from_pressure_s.expect("a PRBS log");
        within_a_sample(plant, p.value, from_pressure);
        assert!(p.ci95_low <= p.value && p.value <= p.ci95_high);
        let toml = e.to_plant_toml();
        assert_eq!(
            toml.contains("valve = \"vent_dead_time\""),
            model == "vent_dead_time"
        );
        let json = serde_json::to_string(&e).unwrap();
        assert!(
            json.contains(&format!("\"valve_model\":\"{model}\"")),
            "{json}"
        );
        assert!(
            json.contains("\"valve_dead_time_from_pressure_s\":{\"value\""),
            "{json}"
        );
    }
}
