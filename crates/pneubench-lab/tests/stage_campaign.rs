//! The stage campaign of `examples/stage_campaign.toml`: a coordinated 40 mm diagonal of three
//! axes on one emulated board, the same target by uncoordinated steps, and the diagonal with a
//! supply loss on z. `cargo test --release -p pneubench-lab --test stage_campaign --
//! --nocapture` prints the table.

use pneubench_lab::stage_campaign::{StageCampaign, results_csv, stage_table_html};
use std::path::Path;

fn example() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/stage_campaign.toml");
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn the_coordinated_move_keeps_to_the_line_and_the_steps_do_not() {
    let campaign = StageCampaign::from_toml_str(&example(), "stage_campaign.toml").unwrap();
    let results = campaign.run().unwrap();
    println!("{}", results_csv(&results));
    println!("{}", stage_table_html(&results));
    let [coordinated, steps, fault] = results.as_slice() else {
        panic!("{} cases", results.len())
    };
    let line =
        |r: &pneubench_lab::stage_campaign::StageCaseResult| r.stage.max_path_deviation_mm.unwrap();
    // The coordinated move: every axis within the band, arriving together, on the line.
    assert!(
        coordinated.stage.worst_final_error_mm <= 0.1,
        "{coordinated:?}"
    );
    assert!(
        coordinated.stage.arrival_spread_s.unwrap() <= 0.020,
        "{coordinated:?}"
    );
    assert!(line(coordinated) <= 0.5, "{coordinated:?}");
    assert!(coordinated.planned_s.unwrap() > 1.0);
    // The steps reach the same point, but neither together nor along the line.
    assert!(steps.stage.worst_final_error_mm <= 0.1, "{steps:?}");
    assert!(line(steps) > 2.0 * line(coordinated), "{steps:?}");
    assert!(steps.stage.arrival_spread_s.unwrap() > coordinated.stage.arrival_spread_s.unwrap());
    // The fault on z ends the run for the whole stage: z faulted, x and y stopped.
    assert_eq!(fault.fault_axis, Some(2));
    assert_eq!(fault.axes[2].fault, "supply_loss");
    assert!(fault.axes[..2].iter().all(|m| m.fault == "none"));
    assert!(fault.stage.arrival_spread_s.is_none());
    // Same file, same results.
    let again = StageCampaign::from_toml_str(&example(), "stage_campaign.toml")
        .unwrap()
        .run()
        .unwrap();
    assert_eq!(results_csv(&again), results_csv(&results));
}

#[test]
fn bad_stage_campaigns_are_named() {
    let error = |text: &str| {
        StageCampaign::from_toml_str(text, "s.toml")
            .unwrap_err()
            .to_string()
    };
    let stage =
        "name = \"s\"\n[stage]\nrun = { duration_s = 0.5 }\n[[stage.axes]]\n[[stage.axes]]\n";
    let e = error(&format!(
        "{stage}[[cases]]\nname = \"a\"\ntarget_mm = [30.0]\n"
    ));
    assert!(
        e.contains("case \"a\"") && e.contains("one finite value per axis"),
        "{e}"
    );
    let e = error(&format!(
        "{stage}[[cases]]\nname = \"b\"\ntarget_mm = [30.0, 100.0]\n"
    ));
    assert!(e.contains("case \"b\"") && e.contains("duration_s"), "{e}");
    let e = error(&format!(
        "{stage}[[cases]]\nname = \"c\"\naxes = [{{}}, {{}}, {{}}]\n"
    ));
    assert!(e.contains("3 tables for a stage of 2 axes"), "{e}");
    let e = error("name = \"s\"\n[stage]\n[[cases]]\nname = \"d\"\n");
    assert!(e.contains("no [[stage.axes]]"), "{e}");
    let e = error(&format!("{stage}[[cases]]\nname = \"e\"\nspeed = 3\n"));
    assert!(e.contains("unknown field") && e.contains("speed"), "{e}");
    let e = error(&format!(
        "{stage}[[cases]]\nname = \"f\"\naxes = [{{ plant = {{ stroke = 1 }} }}]\n"
    ));
    assert!(e.contains("axis 0") && e.contains("stroke"), "{e}");
    // A coordinated target outside an axis's stroke, either side.
    for (name, target) in [("g", "[-50.0, 30.0]"), ("h", "[30.0, 1e300]")] {
        let e = error(&format!(
            "{stage}[[cases]]\nname = \"{name}\"\ntarget_mm = {target}\n"
        ));
        assert!(
            e.contains(&format!("case \"{name}\"")) && e.contains("within its stroke, 0 to"),
            "{e}"
        );
    }
    // Two cases of one name would share their rows in results.csv.
    let e = error(&format!(
        "{stage}[[cases]]\nname = \"i\"\n[[cases]]\nname = \"i\"\n"
    ));
    assert!(
        e.contains("case \"i\"") && e.contains("a second case has this name"),
        "{e}"
    );
}
