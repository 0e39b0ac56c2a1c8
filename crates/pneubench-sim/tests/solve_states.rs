//! `Experiment::solve_states`: continuous mode's Rosenbrock integration to every control
//! period with nothing else computed (`pneubench.solve` of the Python package) gives the
//! same bits as the position and velocity columns of the full run, for the ideal valve, the
//! fopdt valve with and without dead time, the second-order valve, the vent-dead-time valve, a trapped idle chamber and orifice chambers; configurations off the
//! Rosenbrock path get `None`.

use pneubench_sim::{Config, Experiment};

fn experiment(text: &str) -> Experiment {
    let config = Config::from_toml_str(text, "<test>").expect("config parses");
    Experiment::from_config(&config, "<test>").expect("config is valid")
}

fn continuous(plant: &str, scheme: &str, run: &str) -> String {
    format!(
        "[plant]\n{plant}\n[controller]\nscheme = \"{scheme}\"\n[trajectory]\ntarget_mm = 38.1\n\
         [run]\ncontrol = \"continuous\"\nduration_s = 1.0\n{run}\n"
    )
}

#[test]
fn the_states_are_the_runs_position_and_velocity_bit_for_bit() {
    let plants = [
        "rig = \"thesis_chapter_4\"",
        "valve = \"fopdt\"\nvalve_time_constant_s = 0.02\nvalve_dead_time_s = 0.0",
        "valve = \"fopdt\"\nvalve_time_constant_s = 0.02\nvalve_dead_time_s = 0.01",
        "valve = \"second_order\"\nvalve_time_constant_s = 0.02\nvalve_dead_time_s = 0.03",
        "rig = \"thesis_chapter_5_vent_dead_time\"\nvalve_line_delay_s = 0.005",
        "rig = \"thesis_chapter_5\"\nidle_chamber = \"trapped\"",
        "rig = \"thesis_chapter_5\"\nchamber_model = \"orifice\"",
    ];
    for plant in plants {
        for scheme in ["smc1", "smc2", "smc3"] {
            let e = experiment(&continuous(plant, scheme, ""));
            let grid = e
                .solve_states()
                .unwrap_or_else(|| panic!("{plant} {scheme}: on the Rosenbrock path"));
            let rows = e.run().rows;
            assert_eq!(grid.x_m.len(), rows.len(), "{plant} {scheme}");
            for (k, row) in rows.iter().enumerate() {
                assert_eq!(
                    grid.t_s[k].to_bits(),
                    row.t_s.to_bits(),
                    "{plant} {scheme} t {k}"
                );
                assert_eq!(
                    grid.x_m[k].to_bits(),
                    row.x_m.to_bits(),
                    "{plant} {scheme} x {k}"
                );
                assert_eq!(
                    grid.v_mps[k].to_bits(),
                    row.v_mps.to_bits(),
                    "{plant} {scheme} v {k}"
                );
            }
            // It moved: a run standing still would pass the comparison trivially.
            assert!(
                grid.x_m.last().copied().unwrap_or(0.0) > 0.03,
                "{plant} {scheme}"
            );
        }
    }
}

#[test]
fn configurations_off_the_rosenbrock_path_have_no_state_grid() {
    let sampled = "[plant]\nrig = \"thesis_chapter_5\"\n[run]\nduration_s = 0.1\n";
    assert!(experiment(sampled).solve_states().is_none(), "sampled mode");
    let fixed = continuous(
        "rig = \"thesis_chapter_4\"",
        "smc1",
        "continuous_integrator = \"fixed_step\"",
    );
    assert!(experiment(&fixed).solve_states().is_none(), "fixed step");
    let short = continuous(
        "rig = \"thesis_chapter_5\"\nvalve_dead_time_s = 0.000005",
        "smc2",
        "",
    );
    assert!(
        experiment(&short).solve_states().is_none(),
        "a dead time below a hundredth of the period"
    );
}
