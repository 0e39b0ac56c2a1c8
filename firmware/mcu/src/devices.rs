//! The board's devices behind the core's traits. The lock valve's pin is a real output of the
//! machine ([`crate::hw::LockPin`]); the encoder (with its capture timer's latch), the ADC
//! channels (pressure sensors, load cell) and the DAC channels (valves) are not modelled by
//! QEMU's mps2-an386 and come through the processor-in-the-loop link instead: the tick reads
//! the [`SensorFrame`] the plant sent and its outputs go back in the [`ActuatorFrame`].

use crate::hw::LockPin;
use pneubench_core::board::{
    EdgeCapture, Encoder, LoadCell, LockValve, PressureSensors, ValveOutputs,
};
use pneubench_pil::{ActuatorFrame, SensorFrame};

/// One tick's devices: the plant's readings in, the outputs out.
#[derive(Debug)]
pub struct PilDevices<'a> {
    /// The readings of this tick.
    pub sensors: SensorFrame,
    /// The outputs written.
    pub outputs: ActuatorFrame,
    /// The lock valve's pin.
    pub lock: &'a mut LockPin,
}

impl Encoder for PilDevices<'_> {
    fn read_counts(&mut self) -> i64 {
        self.sensors.counts
    }

    fn read_edge_capture(&mut self) -> Option<EdgeCapture> {
        self.sensors.capture
    }
}

impl PressureSensors for PilDevices<'_> {
    fn read_pa(&mut self) -> [f64; 2] {
        self.sensors.pressures_pa
    }
}

impl LoadCell for PilDevices<'_> {
    fn read_n(&mut self) -> f64 {
        self.sensors.load_cell_n
    }
}

impl ValveOutputs for PilDevices<'_> {
    fn write_volts(&mut self, volts: [f64; 2]) {
        self.outputs.volts = volts;
    }
}

impl LockValve for PilDevices<'_> {
    fn set_engaged(&mut self, engaged: bool) {
        self.lock.set(engaged);
        // The plant sees the pin, as read back from the output register.
        self.outputs.lock_engaged = self.lock.is_set();
    }
}
