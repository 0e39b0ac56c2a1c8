//! `[lock]` (the rod lock, thesis chapter 6), `[supervisor]` (the board's safety checks) and
//! `[[faults]]` (faults injected into the rig). Every key is checked, whether the lock is
//! fitted or the supervisor enabled or not.

use super::ConfigError;
use super::check::Check;
use super::plant::PlantConfig;
use pneubench_core::control::LawModel;
use pneubench_core::supervisor::SupervisorConfig;
use serde::{Deserialize, Serialize};

/// Most `[[faults]]` entries.
pub const MAX_FAULTS: usize = 1000;

/// Longest time of a supervisor or lock window, s.
const WINDOW_S: f64 = 3600.0;

/// `[lock]`: the rod lock (thesis chapter 6) and when the supervisor engages it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LockConfig {
    /// A lock is fitted.
    pub present: bool,
    /// Force it holds, N.
    pub holding_force_n: f64,
    /// From the command to holding, s.
    pub engage_delay_s: f64,
    /// From the command to open, s.
    pub release_delay_s: f64,
    /// Engage once the position has settled within the band.
    pub engage_on_settle: bool,
    /// The position must change by less than this ...
    pub settle_threshold_mm: f64,
    /// ... over this window, s.
    pub settle_window_s: f64,
}

impl Default for LockConfig {
    fn default() -> Self {
        Self {
            present: false,
            holding_force_n: 30.0,
            engage_delay_s: 0.02,
            release_delay_s: 0.02,
            engage_on_settle: true,
            settle_threshold_mm: 0.0127,
            settle_window_s: 0.2,
        }
    }
}

const LOCK: &str = "lock";

impl LockConfig {
    /// Checks every key, fitted or not.
    pub fn validate(&self, check: &Check<'_>) -> Result<(), ConfigError> {
        check.positive(LOCK, "holding_force_n", self.holding_force_n, 1.0e6)?;
        check.non_negative(LOCK, "engage_delay_s", self.engage_delay_s, WINDOW_S)?;
        check.non_negative(LOCK, "release_delay_s", self.release_delay_s, WINDOW_S)?;
        check.positive(LOCK, "settle_threshold_mm", self.settle_threshold_mm, 1.0e4)?;
        check.positive(LOCK, "settle_window_s", self.settle_window_s, WINDOW_S)?;
        Ok(())
    }
}

/// `[supervisor]`: the board's safety checks (sampled mode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorSection {
    /// Highest commanded pressure, Pa (default: the plant's maximum).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_pressure_pa: Option<f64>,
    /// Distance kept from each end of the stroke, mm.
    pub braking_margin_mm: f64,
    /// Slower than this toward an end is no hazard, m/s.
    pub braking_min_speed_mps: f64,
    /// Largest external force (not known to the law) that the stopping distance assumes
    /// pushes toward the end, N (default: the plant's |spring_force_n|).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub external_force_n: Option<f64>,
    /// Run the checks (false: only clamp the pressure, as a bare law).
    pub enabled: bool,
    /// Overshoot guard, mm (0: off).
    pub overshoot_guard_mm: f64,
    /// Host silence that trips the watchdog, s (0: off).
    pub watchdog_s: f64,
    /// Largest plausible encoder change in one period, mm (2.5 mm per 1 ms is 2.5 m/s).
    pub encoder_max_step_mm: f64,
    /// Driven with no count change this long: encoder lost, s (0: off).
    pub encoder_lost_s: f64,
    /// Persistence of a sensor at its rail, s.
    pub sensor_window_s: f64,
    /// Pressure residual against the valve model that counts, Pa.
    pub pressure_residual_pa: f64,
    /// Persistence of a pressure residual, s (0: off).
    pub pressure_residual_window_s: f64,
}

impl Default for SupervisorSection {
    fn default() -> Self {
        Self {
            max_pressure_pa: None,
            braking_margin_mm: 2.0,
            braking_min_speed_mps: 0.02,
            external_force_n: None,
            enabled: true,
            overshoot_guard_mm: 0.0,
            watchdog_s: 0.0,
            encoder_max_step_mm: 2.5,
            encoder_lost_s: 0.02,
            sensor_window_s: 0.005,
            pressure_residual_pa: 137_895.0,
            pressure_residual_window_s: 0.05,
        }
    }
}

const SUPERVISOR: &str = "supervisor";

/// What the supervisor's settings are resolved against.
#[derive(Debug, Clone, Copy)]
pub struct SupervisorContext<'a> {
    /// The rig.
    pub plant: &'a PlantConfig,
    /// The lock.
    pub lock: &'a LockConfig,
    /// The law's model.
    pub model: LawModel,
    /// The control period, s.
    pub period_s: f64,
    /// The metrics band, mm.
    pub band_mm: f64,
}

impl SupervisorSection {
    /// Highest commanded pressure, Pa.
    pub fn max_pressure_pa(&self, plant: &PlantConfig) -> f64 {
        self.max_pressure_pa.unwrap_or(plant.max_pressure_pa)
    }

    /// Checks every key, enabled or not.
    pub fn validate(&self, check: &Check<'_>, plant: &PlantConfig) -> Result<(), ConfigError> {
        let max = self.max_pressure_pa(plant);
        if !(max.is_finite() && max > 0.0 && max <= plant.max_pressure_pa) {
            return Err(check.fail(
                SUPERVISOR,
                "max_pressure_pa",
                max,
                &format!(
                    "a pressure > 0 and at most [plant] max_pressure_pa ({})",
                    plant.max_pressure_pa
                ),
            ));
        }
        check.non_negative(
            SUPERVISOR,
            "braking_margin_mm",
            self.braking_margin_mm,
            1.0e4,
        )?;
        check.non_negative(
            SUPERVISOR,
            "braking_min_speed_mps",
            self.braking_min_speed_mps,
            1.0e3,
        )?;
        if let Some(force) = self.external_force_n {
            check.non_negative(SUPERVISOR, "external_force_n", force, 1.0e4)?;
        }
        check.non_negative(
            SUPERVISOR,
            "overshoot_guard_mm",
            self.overshoot_guard_mm,
            1.0e4,
        )?;
        check.non_negative(SUPERVISOR, "watchdog_s", self.watchdog_s, WINDOW_S)?;
        check.positive(
            SUPERVISOR,
            "encoder_max_step_mm",
            self.encoder_max_step_mm,
            1.0e4,
        )?;
        check.non_negative(SUPERVISOR, "encoder_lost_s", self.encoder_lost_s, WINDOW_S)?;
        check.positive(
            SUPERVISOR,
            "sensor_window_s",
            self.sensor_window_s,
            WINDOW_S,
        )?;
        check.positive(
            SUPERVISOR,
            "pressure_residual_pa",
            self.pressure_residual_pa,
            1.0e8,
        )?;
        check.non_negative(
            SUPERVISOR,
            "pressure_residual_window_s",
            self.pressure_residual_window_s,
            WINDOW_S,
        )?;
        Ok(())
    }

    /// The supervisor's settings (of a validated config).
    pub fn supervisor(&self, context: &SupervisorContext<'_>) -> SupervisorConfig {
        let SupervisorContext {
            plant: p,
            lock: l,
            model,
            period_s,
            band_mm,
        } = *context;
        let ticks = |seconds: f64| (seconds / period_s).round().min(f64::from(u32::MAX)) as u32;
        let max_pressure_pa = self.max_pressure_pa(p);
        let count_m = p.count_m();
        let max_step_m = self.encoder_max_step_mm / 1000.0;
        let cylinder = pneubench_core::RigParameters {
            bore_diameter_m: p.bore_diameter_m,
            rod_diameter_m: p.rod_diameter_m,
            stroke_m: p.stroke_m,
            max_pressure_pa: p.max_pressure_pa,
        };
        let supervisor = SupervisorConfig {
            max_pressure_pa,
            stroke_m: p.stroke_m,
            braking_margin_m: self.braking_margin_mm / 1000.0,
            lock_holding_force_n: if l.present { l.holding_force_n } else { 0.0 },
            external_force_n: self.external_force_n.unwrap_or(p.spring_force_n.abs()),
            bore_area_m2: cylinder.bore_area_m2(),
            rod_side_area_m2: cylinder.rod_side_area_m2(),
            model_mass_kg: model.mass_kg,
            model_viscous_ns_per_m: model.viscous_friction_ns_per_m,
            model_coulomb_n: model.coulomb_friction_n,
            braking_min_speed_mps: self.braking_min_speed_mps,
            overshoot_guard_m: self.overshoot_guard_mm / 1000.0,
            watchdog_ticks: ticks(self.watchdog_s),
            encoder_max_step_counts: (max_step_m / count_m).ceil().min(1e15) as i64,
            encoder_lost_ticks: ticks(self.encoder_lost_s),
            static_friction_n: p.static_friction_n,
            pressure_sensor_range_pa: p.pressure_sensor_range_pa,
            load_cell_range_n: p.load_cell_range_n,
            sensor_window_ticks: ticks(self.sensor_window_s).max(1),
            pressure_residual_pa: self.pressure_residual_pa,
            // Orifice chambers may follow slower than the valve's lag: the window is at least
            // their response (0 stays off).
            pressure_residual_ticks: ticks(if self.pressure_residual_window_s > 0.0 {
                self.pressure_residual_window_s.max(p.orifice_response_s())
            } else {
                0.0
            }),
            valve_time_constant_s: p.first_order_lag_s(),
            valve_dead_time_ticks: ticks(p.loop_delay_s()).min(127),
            valve_vent_model: p.valve == pneubench_core::rig::ValveKind::VentDeadTime,
            valve_exhaust_time_constant_s: p.exhaust_time_constant_s(),
            valve_vent_dead_time_ticks: match p.valve {
                pneubench_core::rig::ValveKind::VentDeadTime => ticks(p.valve_dead_time_s),
                _ => 0,
            },
            valve_vent_pressure_pa: p.vent_pressure_pa(),
            idle_trapped: p.trapped(),
            period_s,
            engage_on_settle: l.engage_on_settle,
            lock_present: l.present,
            settle_threshold_m: l.settle_threshold_mm / 1000.0,
            settle_window_ticks: ticks(l.settle_window_s),
            lock_engage_ticks: ticks(l.engage_delay_s),
            lock_release_ticks: ticks(l.release_delay_s),
            count_m,
            band_m: band_mm / 1000.0,
        };
        if self.enabled {
            return supervisor;
        }
        let mut bare = SupervisorConfig::permissive(max_pressure_pa, p.stroke_m, period_s);
        bare.lock_present = supervisor.lock_present;
        bare.engage_on_settle = supervisor.engage_on_settle;
        bare.settle_threshold_m = supervisor.settle_threshold_m;
        bare.settle_window_ticks = supervisor.settle_window_ticks;
        bare.lock_engage_ticks = supervisor.lock_engage_ticks;
        bare.lock_release_ticks = supervisor.lock_release_ticks;
        bare.count_m = supervisor.count_m;
        bare.band_m = supervisor.band_m;
        bare
    }
}

/// Fault kinds of `[[faults]]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultName {
    /// The encoder count jumps by `counts`.
    EncoderJump,
    /// The encoder stops counting.
    EncoderLost,
    /// Pressure sensor `chamber` reads its rail.
    PressureSensorDisconnected,
    /// The load cell reads its rail.
    LoadCellSaturated,
    /// A force `force_n` on the carriage.
    ExternalForce,
    /// The supply drops to `supply_pa`.
    SupplyLoss,
    /// Valve `chamber` freezes.
    StuckValve,
    /// The host stops talking.
    HostSilent,
}

/// One `[[faults]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    /// What goes wrong.
    pub kind: FaultName,
    /// When, s.
    pub start_s: f64,
    /// encoder_jump: counts added (default 500).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub counts: Option<i64>,
    /// pressure_sensor_disconnected, stuck_valve: chamber 1 or 2 (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chamber: Option<u8>,
    /// external_force: force, N (positive extends; required).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_n: Option<f64>,
    /// supply_loss: remaining supply, Pa (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supply_pa: Option<f64>,
}

const FAULTS: &str = "faults";

/// Largest encoder jump, counts.
const MAX_JUMP_COUNTS: i64 = 1_000_000_000;

impl FaultConfig {
    /// The chamber index (1 or 2; of a validated entry).
    pub fn chamber(&self) -> usize {
        usize::from(self.chamber.unwrap_or(1))
    }

    /// Checks every key of entry `i`, whichever kind it is.
    pub fn validate(&self, check: &Check<'_>, i: usize) -> Result<(), ConfigError> {
        let key = |name: &str| format!("faults[{i}].{name}");
        if !(self.start_s.is_finite() && (0.0..=1.0e9).contains(&self.start_s)) {
            return Err(check.fail(
                FAULTS,
                &key("start_s"),
                self.start_s,
                "a finite time from 0 to 1e9 s",
            ));
        }
        if let Some(c) = self.chamber.filter(|c| !matches!(c, 1 | 2)) {
            return Err(check.fail(FAULTS, &key("chamber"), c, "1 (bore side) or 2 (rod side)"));
        }
        if let Some(counts) = self.counts.filter(|c| c.abs() > MAX_JUMP_COUNTS) {
            return Err(check.fail(
                FAULTS,
                &key("counts"),
                counts,
                &format!("an integer from -{MAX_JUMP_COUNTS} to {MAX_JUMP_COUNTS}"),
            ));
        }
        let force = self.force_n.filter(|v| v.is_finite() && v.abs() <= 1.0e6);
        if force.is_none() && (self.force_n.is_some() || self.kind == FaultName::ExternalForce) {
            return Err(check.fail(
                FAULTS,
                &key("force_n"),
                self.force_n.map_or("missing".into(), |v| v.to_string()),
                "a finite force from -1e6 to 1e6 N (external_force needs it)",
            ));
        }
        check.optional(self.supply_pa, |v| {
            check.non_negative(FAULTS, &key("supply_pa"), v, 1.0e8)
        })?;
        Ok(())
    }
}
