//! The signal chain between the law's force and the hardware (thesis sections 2.4.1 and 3.2).
//!
//! Force to chamber pressure (SPEC-NOTES section 2): one valve is driven at a time, the other
//! vented. Positive `u` drives chamber 1 (bore side, area A1), negative `u` chamber 2 (rod side,
//! area A2):
//!
//! ```text
//! u >= 0:  P1 = u / A1,  P2 = 0        u < 0:  P1 = 0,  P2 = -u / A2
//! ```
//!
//! both clamped to `[0, P_max]` (689 kPa).
//!
//! Pressure to valve current (Hoerbiger PRE-I, section 2.3.2.2): 4 mA is 0 psi, 20 mA is
//! 100 psi, linear: `I = 4 mA + 16 mA P / P_max`. Current to servo-board voltage through the
//! AM422 converter (section 2.4.1.1), 0 to 10 V gives 0 to 20 mA: `V = I / (2 mA/V)`. So 2 V is
//! 0 psi and 10 V is 100 psi.
//!
//! Sensors, back to SI: pressure sensors (Omega PX309-100G5V, 0 to 100 psig) give
//! `V = V_fs P / P_range`; the load cell (Futek LSB200, 10 lb = 44.48 N both ways, 10 V output
//! magnitude) `V = V_fs F / F_range`; the encoder (US Digital EM1, 2000 counts/in in
//! quadrature) `x = counts / (counts per metre)`.

use crate::rig::RigParameters;

/// Valve current at zero pressure, mA.
pub const VALVE_CURRENT_MIN_MA: f64 = 4.0;
/// Valve current at the maximum pressure, mA.
pub const VALVE_CURRENT_MAX_MA: f64 = 20.0;
/// Voltage-to-current converter gain, mA per V (0 to 10 V gives 0 to 20 mA).
pub const CONVERTER_MA_PER_V: f64 = 2.0;
/// Servo-board analog output range, V.
pub const BOARD_OUTPUT_MAX_V: f64 = 10.0;

/// Pressures to command to the two chambers, and whether the force had to be clipped.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChamberCommand {
    /// Chamber 1 (bore side) pressure, Pa.
    pub chamber1_pa: f64,
    /// Chamber 2 (rod side) pressure, Pa.
    pub chamber2_pa: f64,
    /// The force asked for more than the maximum pressure gives.
    pub saturated: bool,
}

/// Force, pressure, current and voltage conversions for one rig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalChain {
    bore_area_m2: f64,
    rod_side_area_m2: f64,
    max_pressure_pa: f64,
}

impl SignalChain {
    /// The chain of a rig.
    pub fn new(rig: &RigParameters) -> Self {
        Self {
            bore_area_m2: rig.bore_area_m2(),
            rod_side_area_m2: rig.rod_side_area_m2(),
            max_pressure_pa: rig.max_pressure_pa,
        }
    }

    /// The maximum pressure, Pa.
    #[inline]
    pub fn max_pressure_pa(&self) -> f64 {
        self.max_pressure_pa
    }

    /// The bore-side piston area A1, m^2.
    #[inline]
    pub fn bore_area_m2(&self) -> f64 {
        self.bore_area_m2
    }

    /// The rod-side piston area A2, m^2.
    #[inline]
    pub fn rod_side_area_m2(&self) -> f64 {
        self.rod_side_area_m2
    }

    /// Force to the chamber pressures: one chamber driven, the other vented, clamped.
    #[inline]
    pub fn force_to_pressures(&self, force_n: f64) -> ChamberCommand {
        let (wanted1, wanted2) = if force_n >= 0.0 {
            (force_n / self.bore_area_m2, 0.0)
        } else {
            (0.0, -force_n / self.rod_side_area_m2)
        };
        let clamp = |p: f64| {
            if p.is_finite() {
                p.clamp(0.0, self.max_pressure_pa)
            } else {
                0.0
            }
        };
        ChamberCommand {
            chamber1_pa: clamp(wanted1),
            chamber2_pa: clamp(wanted2),
            saturated: !(wanted1 <= self.max_pressure_pa && wanted2 <= self.max_pressure_pa),
        }
    }

    /// The force the two chamber pressures give on the piston, N (eq. 3.2).
    #[inline]
    pub fn pressure_force_n(&self, chamber1_pa: f64, chamber2_pa: f64) -> f64 {
        chamber1_pa * self.bore_area_m2 - chamber2_pa * self.rod_side_area_m2
    }

    /// Pressure command to valve current, mA (clamped to 4 to 20 mA).
    #[inline]
    pub fn pressure_to_current_ma(&self, pressure_pa: f64) -> f64 {
        let fraction = (pressure_pa / self.max_pressure_pa).clamp(0.0, 1.0);
        VALVE_CURRENT_MIN_MA + (VALVE_CURRENT_MAX_MA - VALVE_CURRENT_MIN_MA) * fraction
    }

    /// Valve current to the pressure it regulates to, Pa (below 4 mA: 0; above 20 mA: max).
    #[inline]
    pub fn current_to_pressure_pa(&self, current_ma: f64) -> f64 {
        let fraction = ((current_ma - VALVE_CURRENT_MIN_MA)
            / (VALVE_CURRENT_MAX_MA - VALVE_CURRENT_MIN_MA))
            .clamp(0.0, 1.0);
        if fraction.is_nan() {
            return 0.0;
        }
        fraction * self.max_pressure_pa
    }

    /// Pressure command to servo-board voltage, V.
    #[inline]
    pub fn pressure_to_voltage_v(&self, pressure_pa: f64) -> f64 {
        current_to_voltage_v(self.pressure_to_current_ma(pressure_pa))
    }

    /// Servo-board voltage to the pressure the valve regulates to, Pa.
    #[inline]
    pub fn voltage_to_pressure_pa(&self, voltage_v: f64) -> f64 {
        self.current_to_pressure_pa(voltage_to_current_ma(voltage_v))
    }
}

/// Converter current for a board voltage, mA (board output clamped to 0 to 10 V).
#[inline]
pub fn voltage_to_current_ma(voltage_v: f64) -> f64 {
    voltage_v.clamp(0.0, BOARD_OUTPUT_MAX_V) * CONVERTER_MA_PER_V
}

/// Board voltage that gives a converter current, V.
#[inline]
pub fn current_to_voltage_v(current_ma: f64) -> f64 {
    (current_ma / CONVERTER_MA_PER_V).clamp(0.0, BOARD_OUTPUT_MAX_V)
}

/// A linear sensor: `V = full_scale_v * value / range`, symmetric or one-sided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearSensor {
    /// The measured quantity at full-scale output (Pa or N).
    pub range: f64,
    /// Output at full range, V.
    pub full_scale_v: f64,
    /// True for sensors that read both ways (load cell), false for one-sided (pressure).
    pub bipolar: bool,
}

impl LinearSensor {
    /// The PX309-100G5V pressure sensor: 0 to 100 psig, 0 to 5 V.
    pub const PRESSURE_PX309: Self = Self {
        range: 689_476.0,
        full_scale_v: 5.0,
        bipolar: false,
    };
    /// The LSB200 load cell: 10 lb (44.48 N) both ways, 10 V output magnitude.
    pub const LOAD_CELL_LSB200: Self = Self {
        range: 44.482_216,
        full_scale_v: 10.0,
        bipolar: true,
    };

    /// The output voltage for a value, clipped to the output range.
    #[inline]
    pub fn to_volts(&self, value: f64) -> f64 {
        let lowest = if self.bipolar {
            -self.full_scale_v
        } else {
            0.0
        };
        (self.full_scale_v * value / self.range).clamp(lowest, self.full_scale_v)
    }

    /// The value a voltage stands for.
    #[inline]
    pub fn from_volts(&self, volts: f64) -> f64 {
        volts * self.range / self.full_scale_v
    }

    /// Whether a voltage is at (or past) the end of the output range.
    #[inline]
    pub fn is_saturated(&self, volts: f64) -> bool {
        let lowest = if self.bipolar {
            -self.full_scale_v
        } else {
            0.0
        };
        volts >= self.full_scale_v || (self.bipolar && volts <= lowest)
    }
}

/// Encoder counts to metres; `counts_per_m = 0` means a perfect position measurement.
#[inline]
pub fn counts_to_m(counts: i64, counts_per_m: f64) -> f64 {
    counts as f64 / counts_per_m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain() -> SignalChain {
        SignalChain::new(&RigParameters::THESIS)
    }

    #[test]
    fn positive_force_drives_chamber_1_and_vents_chamber_2() {
        let c = chain().force_to_pressures(10.0);
        assert!((c.chamber1_pa * RigParameters::THESIS.bore_area_m2() - 10.0).abs() < 1e-9);
        assert_eq!(c.chamber2_pa, 0.0);
        assert!(!c.saturated);
        let c = chain().force_to_pressures(-10.0);
        assert_eq!(c.chamber1_pa, 0.0);
        assert!((chain().pressure_force_n(c.chamber1_pa, c.chamber2_pa) + 10.0).abs() < 1e-9);
    }

    #[test]
    fn pressure_is_clamped_to_the_maximum() {
        let c = chain().force_to_pressures(1000.0);
        assert_eq!(c.chamber1_pa, 689_476.0);
        assert!(c.saturated);
        let c = chain().force_to_pressures(f64::NAN);
        assert_eq!((c.chamber1_pa, c.chamber2_pa), (0.0, 0.0));
        assert!(c.saturated);
    }

    /// 2 V is 4 mA is 0 psi; 10 V is 20 mA is 100 psi (SPEC-NOTES section 1).
    #[test]
    fn voltage_current_pressure_end_points() {
        let chain = chain();
        assert_eq!(chain.pressure_to_voltage_v(0.0), 2.0);
        assert_eq!(chain.pressure_to_voltage_v(689_476.0), 10.0);
        assert_eq!(chain.pressure_to_current_ma(689_476.0 / 2.0), 12.0);
        assert_eq!(chain.voltage_to_pressure_pa(2.0), 0.0);
        assert_eq!(chain.voltage_to_pressure_pa(0.0), 0.0);
        assert_eq!(chain.voltage_to_pressure_pa(12.0), 689_476.0);
        let p = 123_456.0;
        assert!((chain.voltage_to_pressure_pa(chain.pressure_to_voltage_v(p)) - p).abs() < 1e-6);
    }

    #[test]
    fn sensors_round_trip_and_saturate() {
        let px = LinearSensor::PRESSURE_PX309;
        assert_eq!(px.to_volts(689_476.0), 5.0);
        assert!((px.from_volts(px.to_volts(2.0e5)) - 2.0e5).abs() < 1e-6);
        assert_eq!(px.to_volts(-5.0), 0.0);
        let cell = LinearSensor::LOAD_CELL_LSB200;
        assert_eq!(cell.to_volts(-100.0), -10.0);
        assert!(cell.is_saturated(-10.0));
        assert!(!cell.is_saturated(3.0));
        assert!((counts_to_m(2000, 2000.0 / 0.0254) - 0.0254).abs() < 1e-15);
    }
}
