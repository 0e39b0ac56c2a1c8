//! Tests of the stage config.

use super::*;

#[test]
fn defaults_follow_the_stroke_and_the_braking_margin() {
    let c = BridgeConfig::default_config().unwrap();
    assert_eq!(c.registration, crate::Registration::IDENTITY);
    assert!((c.workspace_min_mm()[0] - 2.0).abs() < 1e-9);
    assert!((c.workspace_max_mm()[0] - 112.0).abs() < 1e-9);
    assert_eq!(c.home_mm(), c.workspace_min_mm());
}

#[test]
fn bad_keys_are_named() {
    let error = |text: &str| {
        BridgeConfig::from_toml_str(text, "t.toml")
            .unwrap_err()
            .to_string()
    };
    let e = error("[igtl]\nworkspace_max_mm = [200.0]\n");
    assert!(e.contains("workspace_max_mm") && e.contains("112"), "{e}");
    let e = error("[igtl]\nregistration = [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]\n");
    assert!(e.contains("registration") && e.contains("last row"), "{e}");
    let e = error("[igtl]\nregistration = [[0,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n");
    assert!(e.contains("singular"), "{e}");
    let e = error("[igtl]\nspeed = 3\n");
    assert!(e.contains("unknown field") && e.contains("speed"), "{e}");
    let e = error("[igtl]\npose_rate_hz = 0\n");
    assert!(e.contains("pose_rate_hz"), "{e}");
    let e = error("[supervisor]\nwatchdog_s = 0.05\n[igtl]\npose_rate_hz = 20\n");
    assert!(
        e.contains("pose_rate_hz") && e.contains("at least 40 Hz"),
        "{e}"
    );
    let e = error("[plant]\nstroke_m = -1\n");
    assert!(e.contains("stroke_m"), "{e}");
}

#[test]
fn the_experiment_sections_still_apply() {
    let (c, experiment) =
        BridgeConfig::from_toml_str("[plant]\nstroke_m = 0.2\n[igtl]\nhome_mm = [50]\n", "t")
            .unwrap();
    assert!((experiment.plant.rig.stroke_m - 0.2).abs() < 1e-12);
    assert!((c.workspace_max_mm()[0] - 198.0).abs() < 1e-9);
    assert_eq!(c.home_mm(), [50.0]);
}

#[test]
fn several_axes_each_over_the_shared_sections() {
    let text = "[plant]\nstroke_m = 0.2\n[igtl]\nmax_speed_mm_s = 30\n\
        [[axes]]\nname = \"x\"\nboard = \"sim\"\n\
        [[axes]]\nboard = \"tcp://127.0.0.1:1965\"\nmax_speed_mm_s = 10\nhome_mm = 20\n[axes.plant]\nadded_mass_kg = 0.3\n\
        [[axes]]\ndirection = [0, 0, -2]\n[axes.plant]\nstroke_m = 0.1\n";
    let (c, first) = BridgeConfig::from_toml_str(text, "t").unwrap();
    assert_eq!(c.axes.len(), 3);
    assert_eq!(first, c.axes[0].experiment);
    assert_eq!(c.axes[0].name, "x");
    assert_eq!(c.axes[1].name, "axis 2");
    assert_eq!(c.axes[0].board, Some(BoardSpec::Simulated));
    assert_eq!(
        c.axes[1].board,
        Some(BoardSpec::Url("tcp://127.0.0.1:1965".into()))
    );
    assert_eq!(c.axes[2].board, None);
    assert_eq!(
        [c.axes[0].max_speed_mm_s, c.axes[1].max_speed_mm_s],
        [30.0, 10.0]
    );
    assert!((c.axes[1].experiment.plant.rig.stroke_m - 0.2).abs() < 1e-12);
    assert!((c.axes[2].workspace_max_mm - 98.0).abs() < 1e-9);
    assert!((c.axes[1].workspace_max_mm - 198.0).abs() < 1e-9);
    assert_eq!(c.home_mm(), [2.0, 20.0, 2.0]);
    assert_eq!(c.frame.direction(2), [0.0, 0.0, -1.0]);
    assert_eq!(c.frame.direction(1), [0.0, 1.0, 0.0]);
}

#[test]
fn bad_axes_are_named() {
    let error = |text: &str| {
        BridgeConfig::from_toml_str(text, "t.toml")
            .unwrap_err()
            .to_string()
    };
    let e = error("[[axes]]\n[[axes]]\nworkspace_max_mm = 500\n");
    assert!(
        e.contains("axis 2") && e.contains("workspace_max_mm") && e.contains("112"),
        "{e}"
    );
    let e = error("[[axes]]\n[[axes]]\ndirection = [2, 0, 0]\n");
    assert!(
        e.contains("direction") && e.contains("linearly independent"),
        "{e}"
    );
    let e = error("[[axes]]\nspeed = 3\n");
    assert!(
        e.contains("axis 1") && e.contains("unknown key `speed`"),
        "{e}"
    );
    let e = error("[[axes]]\n[axes.plant]\nstroke = 3\n");
    assert!(e.contains("axis 1") && e.contains("stroke"), "{e}");
    let e = error("[[axes]]\nboard = \"udp://x\"\n");
    assert!(e.contains("board") && e.contains("sim"), "{e}");
    let e = error("[igtl]\nhome_mm = [3]\n[[axes]]\n");
    assert!(e.contains("home_mm") && e.contains("each axis"), "{e}");
    let e = error("[[axes]]\n[[axes]]\n[[axes]]\n[[axes]]\n[[axes]]\n");
    assert!(e.contains("1 to 4 axes"), "{e}");
    // Four axes whose fourth defaults to z: redundant with axis 3, accepted (shares 1 each).
    let (c, _) =
        BridgeConfig::from_toml_str("[[axes]]\n[[axes]]\n[[axes]]\n[[axes]]\n", "t").unwrap();
    assert_eq!(c.frame.direction(3), [0.0, 0.0, 1.0]);
    let e = error("[[axes]]\nname = \"x\"\n[[axes]]\nname = \"x\"\n");
    assert!(
        e.contains("axis 2")
            && e.contains("name")
            && e.contains("\"x\"")
            && e.contains("axis 1 is"),
        "{e}"
    );
    // A default name taken by an earlier axis is a duplicate too.
    let e = error("[[axes]]\nname = \"axis 2\"\n[[axes]]\n");
    assert!(
        e.contains("axis 2") && e.contains("name") && e.contains("no other axis"),
        "{e}"
    );
    let e = error("[[axes]]\nshare = 0\n");
    assert!(e.contains("share") && e.contains("> 0"), "{e}");
    let e = error("[[axes]]\n[[axes]]\n[[axes]]\n[[axes]]\ndirection = [1, 1, 0]\n[[axes]]\n");
    assert!(e.contains("1 to 4 axes"), "{e}");
    let e = error("axes = 3\n");
    assert!(e.contains("array of tables"), "{e}");
    let e = error("[igtl]\nworkspace_min_mm = [3, 4]\n");
    assert!(
        e.contains("workspace_min_mm") && e.contains("[[axes]]"),
        "{e}"
    );
}

#[test]
fn board_axes_are_checked() {
    let error = |text: &str| {
        BridgeConfig::from_toml_str(text, "t.toml")
            .unwrap_err()
            .to_string()
    };
    let url = "board = \"tcp://127.0.0.1:1965\"\n";
    let e = error(&format!(
        "[[axes]]\nname = \"x\"\n{url}board_axis = 1\n[[axes]]\nname = \"y\"\n{url}board_axis = 1\n"
    ));
    assert!(
        e.contains("board_axis") && e.contains("x and y both drive it"),
        "{e}"
    );
    let (c, _) = BridgeConfig::from_toml_str(
        &format!("[[axes]]\n{url}[[axes]]\n{url}board_axis = 1\n"),
        "t",
    )
    .unwrap();
    assert_eq!(
        [c.axes[0].board_axis, c.axes[1].board_axis],
        [None, Some(1)]
    );
    let e = error("[[axes]]\nboard = \"sim\"\nboard_axis = 1\n");
    assert!(e.contains("board_axis") && e.contains("0 to n - 1"), "{e}");
    let e = error("[[axes]]\nboard_axis = 4\n");
    assert!(e.contains("board_axis") && e.contains("0 to 3"), "{e}");
}
