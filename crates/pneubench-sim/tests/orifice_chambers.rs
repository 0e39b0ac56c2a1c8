//! The orifice chamber model through the config: its keys refused with the key and the
//! accepted range, a closed-loop step on the chapter 5 rig that runs on the exact path with
//! physical chamber pressures (below the supply, above atmosphere), and the same run again
//! bit for bit.

use pneubench_sim::{Config, Experiment, Outcome};

fn experiment(text: &str) -> Result<Experiment, String> {
    let config = Config::from_toml_str(text, "m.toml").map_err(|e| e.to_string())?;
    Experiment::from_config(&config, "m.toml").map_err(|e| e.to_string())
}

fn simulate(text: &str) -> Outcome {
    experiment(text).expect("valid").simulate()
}

fn assert_refused(text: &str, expected: &[&str]) {
    let message = match experiment(text) {
        Ok(_) => panic!("accepted: {text:?}"),
        Err(e) => e,
    };
    for part in expected {
        assert!(
            message.contains(part),
            "{text:?} gave {message:?}, wanted {part:?}"
        );
    }
}

#[test]
fn orifice_keys_are_checked() {
    assert_refused(
        "[plant]\nchamber_model = \"orifices\"\n",
        &["chamber_model"],
    );
    assert_refused(
        "[plant]\norifice_fill_area_m2 = 0\n",
        &["[plant] orifice_fill_area_m2 = 0", "> 0 and at most 0.0001"],
    );
    assert_refused(
        "[plant]\norifice_exhaust_area_m2 = -1e-7\n",
        &["[plant] orifice_exhaust_area_m2", "> 0"],
    );
    assert_refused(
        "[plant]\norifice_supply_pressure_pa = 1e9\n",
        &["[plant] orifice_supply_pressure_pa", "at most"],
    );
    assert_refused(
        "[plant]\norifice_proportional_band_pa = 0\n",
        &[
            "[plant] orifice_proportional_band_pa = 0",
            "from 10 to 1000000",
        ],
    );
    // A bang-bang regulator below any sensor's resolution.
    assert_refused(
        "[plant]\norifice_proportional_band_pa = 1e-3\n",
        &["orifice_proportional_band_pa = 0.001", "from 10", "on-off"],
    );
    // A dead volume the cushion would squeeze to a negative volume (orifice chambers only).
    assert_refused(
        "[plant]\nrig = \"thesis_chapter_5\"\nchamber_model = \"orifice\"\n\
         chamber_dead_volume_m3 = 1e-9\n",
        &[
            "chamber_dead_volume_m3 = 0.000000001",
            "at least 3.181e-8",
            "end_stop_stiffness_n_per_m",
            "negative volume",
        ],
    );
    assert!(
        experiment("[plant]\nrig = \"thesis_chapter_5\"\nchamber_dead_volume_m3 = 1e-9\n").is_ok()
    );
    assert!(
        experiment(
            "[plant]\nrig = \"thesis_chapter_5\"\nchamber_model = \"orifice\"\n\
             chamber_dead_volume_m3 = 4e-8\norifice_proportional_band_pa = 10\n"
        )
        .is_ok()
    );
}

/// The stiff combinations on the chapter 5 step (2 s, scheme 2): the defaults, a 100 Pa
/// band, with the widest orifice, and with the dead volume at its bound and the narrowest
/// band; each finishes with no integration failure, in at most 200 step trials per tick on
/// average (counted), and ends where the same run at a 100 times tighter tolerance ends
/// (within 0.1 mm: the closed loop reads a quantised encoder, so a count apart is the
/// agreement to expect).
#[test]
fn stiff_orifice_steps_finish_in_bounded_steps() {
    let base = "[plant]\nrig = \"thesis_chapter_5\"\nchamber_model = \"orifice\"\n";
    let tail = "[controller]\nscheme = \"smc2\"\ngains = \"table_4_1\"\n\
        [trajectory]\nkind = \"step\"\ntarget_mm = 38.1\n[run]\nduration_s = 2.0\n";
    for extra in [
        "",
        "orifice_proportional_band_pa = 100\n",
        "orifice_proportional_band_pa = 100\norifice_fill_area_m2 = 1e-4\n",
        "orifice_proportional_band_pa = 10\norifice_fill_area_m2 = 1e-4\n\
         chamber_dead_volume_m3 = 4e-8\n",
    ] {
        let run = |tolerance: &str| {
            let text = format!("{base}{extra}{tail}integrator_tolerance = {tolerance}\n");
            experiment(&text).expect("accepted").run_on_rig()
        };
        let fast = run("1e-10");
        let plant = fast.rig.plant();
        assert!(plant.integration_failure().is_none(), "{extra}");
        let steps = plant.orifice_steps();
        let ticks = fast.trace.rows.len() as f64;
        assert_eq!(fast.trace.rows.len(), 2001, "{extra}");
        assert!(
            steps.total() as f64 / ticks <= 200.0,
            "{extra}: {steps:?} over {ticks} ticks"
        );
        let tight = run("1e-12");
        let (a, b) = (
            fast.trace.rows.last().unwrap().x_m,
            tight.trace.rows.last().unwrap().x_m,
        );
        assert!((a - b).abs() < 1e-4, "{extra}: {a} vs {b}");
    }
}

const STEP: &str = "[plant]\nrig = \"thesis_chapter_5\"\nchamber_model = \"orifice\"\n\
    chamber_dead_volume_m3 = 2e-6\n[controller]\nscheme = \"smc2\"\ngains = \"table_4_1\"\n\
    [trajectory]\nkind = \"step\"\ntarget_mm = 38.1\n[run]\nduration_s = 1.5\n";

#[test]
fn a_step_on_orifice_chambers_is_physical_and_repeatable() {
    let a = simulate(STEP);
    let b = simulate(STEP);
    assert_eq!(a.metrics.plant_integrator, "exact+adaptive");
    let rows = &a.trace.rows;
    let end = rows.last().unwrap();
    assert!(
        (end.x_m - 0.0381).abs() < 2e-3,
        "reached the target: {}",
        end.x_m
    );
    for row in rows {
        for p in [row.p1_pa, row.p2_pa] {
            assert!((-101_325.0..=689_476.0 + 1.0).contains(&p), "{p}");
        }
    }
    assert_eq!(format!("{:?}", a.metrics), format!("{:?}", b.metrics));
}

/// Small orifices fill the chambers slower than the valve's 20 ms lag: the supervisor, whose
/// pressure residual window is at least the orifices' response with orifice chambers, does
/// not take that for a lost supply or a stuck valve (with the plain 50 ms window it tripped
/// at 2e-8 to 6e-8 m²), and a real supply loss on the same rig still latches.
#[test]
fn the_supervisor_lets_small_orifices_fill_and_still_sees_a_supply_loss() {
    let base = "[plant]\nrig = \"thesis_chapter_5\"\nchamber_model = \"orifice\"\n";
    let tail = "[controller]\nscheme = \"smc2\"\ngains = \"table_4_1\"\n\
        [trajectory]\nkind = \"step\"\ntarget_mm = 38.1\n[run]\nduration_s = 2.0\n";
    for area in ["1e-9", "2e-8", "4e-8", "6e-8"] {
        let text = format!("{base}orifice_fill_area_m2 = {area}\n{tail}");
        let outcome = simulate(&text);
        assert_eq!(outcome.metrics.fault, "none", "area {area}");
    }
    // The window is the orifices' response (2.2 s at 6e-8 m²): a loss at 0.5 s latches
    // once the residual has lasted that long.
    let faulted = format!(
        "{base}orifice_fill_area_m2 = 6e-8\n{}[[faults]]\nkind = \"supply_loss\"\n\
         supply_pa = 0.0\nstart_s = 0.5\n",
        tail.replace("duration_s = 2.0", "duration_s = 6.0")
    );
    let outcome = simulate(&faulted);
    assert_eq!(outcome.metrics.fault, "supply_loss");
    let at = outcome.metrics.fault_time_s.unwrap();
    assert!(at > 0.5 && at < 6.0, "{at}");
}
