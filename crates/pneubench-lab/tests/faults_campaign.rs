//! The built-in `faults` campaign: every fault kind is detected as itself and ends in the
//! safe state, within stated bounds.

use pneubench_lab::Campaign;
use pneubench_lab::faults::outcome;

/// Detection within 150 ms of the fault's start, the safe state within 200 ms.
const DETECTION_BOUND_MS: f64 = 150.0;
const SAFE_STATE_BOUND_MS: f64 = 200.0;

#[test]
fn every_fault_is_detected_and_ends_safe() {
    let campaign = Campaign::load("faults").unwrap();
    let results = campaign.run(None, &|| {}).unwrap();
    let expected = [
        ("encoder_jump", "encoder_jump"),
        ("encoder_lost", "encoder_lost"),
        ("pressure_sensor_disconnected", "pressure_sensor"),
        ("load_cell_saturated", "load_cell_saturated"),
        ("supply_loss", "supply_loss"),
        ("stuck_valve", "stuck_valve"),
        ("host_silent", "watchdog"),
        ("stroke_limit", "stroke_limit"),
        ("overshoot_guard", "overshoot"),
    ];
    assert_eq!(results.len(), expected.len());
    for (result, (case, code)) in results.iter().zip(expected) {
        let o = outcome(result);
        assert_eq!(o.fault, case);
        assert_eq!(o.code, code, "{case} detected as {}", o.code);
        let detected = o.detected_after_ms.unwrap();
        let safe = o.safe_state_after_ms.unwrap();
        assert!(
            detected <= DETECTION_BOUND_MS,
            "{case}: detected after {detected} ms"
        );
        assert!(safe <= SAFE_STATE_BOUND_MS, "{case}: safe after {safe} ms");
        assert!(o.safe, "{case}: not safe: {o:?}");
        // The fault was not there before its start: nothing latched earlier.
        let start = result.spec.config.faults[0].start_s;
        assert!(
            result
                .outcome
                .trace
                .rows
                .iter()
                .filter(|r| r.t_s < start - 1e-9)
                .all(|r| r.fault_code == 0),
            "{case}"
        );
    }
}
