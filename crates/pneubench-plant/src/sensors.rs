//! The rig's sensors as the servo board sees them.
//!
//! - Encoder (US Digital EM1, 500 CPI strip in quadrature, 2000 counts/in): the count is
//!   `floor(x * counts_per_m)`, so the reading lies up to one count (0.0127 mm) below the truth;
//!   `counts_per_m = 0` gives a perfect position. Its decoder has a capture timer of
//!   `encoder_edge_timer_hz` (default 1 MHz; 0: none) that latches the time of the latest count
//!   edge ([`crate::edges`]).
//! - Pressure sensors (PX309, 0 to 100 psig, 0 to 5 V) and load cell (LSB200, +-44.48 N,
//!   +-10 V): true value plus Gaussian noise (standard deviation in SI units), to volts,
//!   clipped to the output range, quantised by an ADC of `adc_bits` over that range
//!   (0 = no quantisation), and back to SI.
//! - The load cell sits between rod and carriage; it is taken to read the net pressure force
//!   on the piston (piston and rod mass and the seal friction on the cylinder side neglected).
//!
//! Noise comes from a PCG64 generator seeded from the run's seed, drawn in a fixed order each
//! read, so a run is reproducible bit for bit.

use pneubench_core::rng::PortableRng;
use pneubench_core::signal_chain::LinearSensor;

/// Sensor parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorParameters {
    /// Encoder resolution, counts per metre (0: perfect measurement).
    pub encoder_counts_per_m: f64,
    /// The encoder decoder's capture timer, Hz (0: none): the edge times it latches are
    /// whole periods of it ([`crate::edges`]).
    pub encoder_edge_timer_hz: f64,
    /// Pressure sensor transfer (range and full-scale voltage).
    pub pressure_sensor: LinearSensor,
    /// Pressure sensor noise standard deviation, Pa.
    pub pressure_noise_pa: f64,
    /// Load cell transfer.
    pub load_cell: LinearSensor,
    /// Load cell noise standard deviation, N.
    pub load_cell_noise_n: f64,
    /// ADC resolution for the analog sensors, bits (0: none).
    pub adc_bits: u32,
}

impl Default for SensorParameters {
    fn default() -> Self {
        Self {
            encoder_counts_per_m: 2000.0 / 0.0254,
            encoder_edge_timer_hz: pneubench_core::edge_timing::DEFAULT_EDGE_TIMER_HZ,
            pressure_sensor: LinearSensor::PRESSURE_PX309,
            pressure_noise_pa: 0.0,
            load_cell: LinearSensor::LOAD_CELL_LSB200,
            load_cell_noise_n: 0.0,
            adc_bits: 10,
        }
    }
}

/// One read of all sensors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorReading {
    /// Encoder count (0 when the encoder is perfect).
    pub encoder_counts: i64,
    /// Position the board computes from the count, m.
    pub position_m: f64,
    /// Chamber 1 pressure sensor voltage, V.
    pub chamber1_v: f64,
    /// Chamber 2 pressure sensor voltage, V.
    pub chamber2_v: f64,
    /// Load cell voltage, V.
    pub load_cell_v: f64,
    /// Chamber 1 pressure from its sensor, Pa.
    pub chamber1_pa: f64,
    /// Chamber 2 pressure from its sensor, Pa.
    pub chamber2_pa: f64,
    /// Force from the load cell, N.
    pub load_cell_n: f64,
}

/// The sensors with their noise generator.
#[derive(Debug, Clone)]
pub struct Sensors {
    parameters: SensorParameters,
    rng: PortableRng,
}

fn quantise(volts: f64, sensor: &LinearSensor, bits: u32) -> f64 {
    if bits == 0 {
        return volts;
    }
    let lowest = if sensor.bipolar {
        -sensor.full_scale_v
    } else {
        0.0
    };
    let span = sensor.full_scale_v - lowest;
    let levels = ((1u64 << bits.min(52)) - 1) as f64;
    let code = ((volts - lowest) / span * levels).round();
    lowest + code / levels * span
}

impl Sensors {
    /// Sensors with noise seeded from `seed`.
    pub fn new(parameters: SensorParameters, seed: u64) -> Self {
        Self {
            parameters,
            rng: PortableRng::seed_from_u64(seed),
        }
    }

    /// The parameters.
    pub fn parameters(&self) -> &SensorParameters {
        &self.parameters
    }

    /// The encoder count for a true position.
    pub fn encoder_counts(&self, position_m: f64) -> i64 {
        let cpm = self.parameters.encoder_counts_per_m;
        if cpm > 0.0 {
            (position_m * cpm).floor() as i64
        } else {
            0
        }
    }

    /// The position the encoder reports for a true position, m.
    pub fn encoder_position_m(&self, position_m: f64) -> f64 {
        let cpm = self.parameters.encoder_counts_per_m;
        if cpm > 0.0 {
            self.encoder_counts(position_m) as f64 / cpm
        } else {
            position_m
        }
    }

    fn analog(&mut self, value: f64, noise_std: f64, sensor: LinearSensor) -> (f64, f64) {
        let noisy = if noise_std > 0.0 {
            value + noise_std * self.rng.standard_normal()
        } else {
            value
        };
        let volts = quantise(sensor.to_volts(noisy), &sensor, self.parameters.adc_bits);
        (volts, sensor.from_volts(volts))
    }

    /// Reads every sensor for the true position, chamber pressures and piston force.
    pub fn read(
        &mut self,
        position_m: f64,
        chamber1_pa: f64,
        chamber2_pa: f64,
        piston_force_n: f64,
    ) -> SensorReading {
        let p = self.parameters;
        let (chamber1_v, chamber1_read) =
            self.analog(chamber1_pa, p.pressure_noise_pa, p.pressure_sensor);
        let (chamber2_v, chamber2_read) =
            self.analog(chamber2_pa, p.pressure_noise_pa, p.pressure_sensor);
        let (load_cell_v, load_cell_n) =
            self.analog(piston_force_n, p.load_cell_noise_n, p.load_cell);
        SensorReading {
            encoder_counts: self.encoder_counts(position_m),
            position_m: self.encoder_position_m(position_m),
            chamber1_v,
            chamber2_v,
            load_cell_v,
            chamber1_pa: chamber1_read,
            chamber2_pa: chamber2_read,
            load_cell_n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoder_floors_to_counts() {
        let sensors = Sensors::new(SensorParameters::default(), 1);
        let count = 0.0254 / 2000.0;
        assert_eq!(sensors.encoder_counts(3000.5 * count), 3000);
        assert_eq!(sensors.encoder_counts(-0.5 * count), -1);
        assert!((sensors.encoder_position_m(0.0381 + 0.3 * count) - 0.0381).abs() < 1e-12);
    }

    #[test]
    fn adc_resolution_and_range() {
        let mut sensors = Sensors::new(SensorParameters::default(), 1);
        let reading = sensors.read(0.0, 689_476.0 / 3.0, 1.0e7, 0.0);
        // 10 bits over 0 to 5 V: within half an LSB of 689476 Pa / 1023.
        assert!((reading.chamber1_pa - 689_476.0 / 3.0).abs() <= 0.5 * 689_476.0 / 1023.0);
        assert_eq!(reading.chamber2_v, 5.0);
    }

    #[test]
    fn noise_is_seeded() {
        let params = SensorParameters {
            pressure_noise_pa: 500.0,
            adc_bits: 0,
            ..SensorParameters::default()
        };
        let read = |seed| {
            Sensors::new(params, seed)
                .read(0.0, 2.0e5, 0.0, 0.0)
                .chamber1_pa
        };
        assert_eq!(read(7), read(7));
        assert_ne!(read(7), read(8));
    }
}
