//! The simulated rig as the board's devices: the plant and its sensors behind the core's
//! [`Encoder`], [`PressureSensors`], [`LoadCell`], [`ValveOutputs`] and [`LockValve`] traits.
//!
//! The board loop reads the encoder first each tick; that read takes one reading of every
//! sensor (one draw of noise each, in a fixed order), which the pressure and load-cell reads of
//! the same tick return. The valve voltages written are held (zero-order hold) while
//! [`SimulatedRig::advance`] steps the plant through one control period; each valve regulates
//! to the pressure its voltage stands for (voltage, converter current, valve current, pressure).
//! The period is advanced by the plant's integrator ([`PlantIntegrator`]): exact by default;
//! `substeps` only matters for [`PlantIntegrator::FixedStep`] and for continuous control, which
//! steps the plant itself.
//!
//! A perfect encoder (`encoder_counts_per_m = 0`) reports nanometre counts:
//! [`SimulatedRig::counts_per_m`] says which resolution the board must use.
//!
//! The encoder's capture timer ([`Encoder::read_edge_capture`]): from the first time the board
//! reads it, each [`SimulatedRig::advance`] keeps the plant's position and velocity at the ends
//! of its steps, and the next read solves the period's count edges on them
//! ([`crate::edges`]). A rig whose board never reads it keeps nothing. Without a timer
//! (`encoder_edge_timer_hz = 0`) or with a perfect encoder there is no capture (`None`); a
//! lost encoder (the fault) latches no edges.

use crate::{Fault, FaultKind, Plant, PlantIntegrator, PlantParameters, SensorReading, Sensors};
use pneubench_core::board::{
    EdgeCapture, Encoder, LoadCell, LockValve, PressureSensors, ValveOutputs,
};
use pneubench_core::signal_chain::SignalChain;

/// Counts per metre of the stand-in for a perfect encoder (1 nm).
pub const PERFECT_COUNTS_PER_M: f64 = 1e9;

/// The simulated rig: plant, sensors, held valve voltages and lock command.
#[derive(Debug, Clone)]
pub struct SimulatedRig {
    plant: Plant,
    sensors: Sensors,
    chain: SignalChain,
    substeps: usize,
    integrator: PlantIntegrator,
    reading: SensorReading,
    volts: [f64; 2],
    lock_engaged: bool,
    period_s: f64,
    ticks: u64,
    faults: Vec<Fault>,
    frozen_counts: Option<i64>,
    initial_position_m: f64,
    seed: u64,
    edge_path: Option<EdgePath>,
}

/// The plant's position and velocity at the ends of the latest period's steps, m and m/s.
#[derive(Debug, Clone, Default)]
struct EdgePath {
    step_s: f64,
    states: Vec<(f64, f64)>,
}

impl SimulatedRig {
    /// A rig at rest at `initial_position_m`, valves vented, with `substeps` plant steps per
    /// control period of `period_s`, sensor noise seeded by `seed`.
    pub fn new(
        parameters: PlantParameters,
        period_s: f64,
        substeps: usize,
        initial_position_m: f64,
        seed: u64,
    ) -> Self {
        let substeps = substeps.max(1);
        let chain = SignalChain::new(&parameters.rig);
        let mut plant = Plant::new(parameters, period_s / substeps as f64, initial_position_m);
        plant.prepare_exact(period_s);
        Self {
            plant,
            sensors: Sensors::new(parameters.sensors, seed),
            chain,
            substeps,
            integrator: PlantIntegrator::DEFAULT,
            reading: SensorReading::default(),
            volts: [chain.pressure_to_voltage_v(0.0); 2],
            lock_engaged: false,
            period_s,
            ticks: 0,
            faults: Vec::new(),
            frozen_counts: None,
            initial_position_m,
            seed,
            edge_path: None,
        }
    }

    /// Puts the rig back in the state [`SimulatedRig::new`] gave it, at `initial_position_m`
    /// (`None`: the one it was built with), on the same integrator: at rest, chambers and valves vented, lock open,
    /// the sensor noise restarted from the seed, the fault schedule from t = 0. The control
    /// period stays the present one ([`SimulatedRig::set_period_s`]).
    pub fn reset(&mut self, initial_position_m: Option<f64>) {
        let position = initial_position_m.unwrap_or(self.initial_position_m);
        let mut fresh = Self::new(
            *self.plant.parameters(),
            self.period_s,
            self.substeps,
            position,
            self.seed,
        )
        .with_integrator(self.integrator)
        .with_faults(std::mem::take(&mut self.faults));
        fresh.initial_position_m = self.initial_position_m;
        fresh.edge_path = self.edge_path.take().map(|_| EdgePath::default());
        *self = fresh;
    }

    /// The control period each [`SimulatedRig::advance`] steps through, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Steps through `period_s` per [`SimulatedRig::advance`] from now on (the same number of
    /// plant steps per period). The plant is rebuilt for the new step at its present position
    /// and velocity, valves and chambers vented, the lock open (the board commands it again
    /// at its next tick): exact for a rig at rest with vented chambers, which is how a board
    /// leaves it while idle, the only time a rate may change. The sensor noise stream and the
    /// simulated time go on.
    pub fn set_period_s(&mut self, period_s: f64) {
        if period_s == self.period_s || !(period_s.is_finite() && period_s > 0.0) {
            return;
        }
        let state = *self.plant.state();
        let t_s = self.t_s();
        self.plant = Plant::new(
            *self.plant.parameters(),
            period_s / self.substeps as f64,
            state.position_m,
        );
        self.plant.prepare_exact(period_s);
        if state.velocity_mps != 0.0 {
            self.plant.set_velocity_mps(state.velocity_mps);
        }
        self.period_s = period_s;
        self.ticks = (t_s / period_s).round() as u64;
        if let Some(path) = self.edge_path.as_mut() {
            path.states.clear();
        }
    }

    /// Schedules faults (each acts from its start time on).
    pub fn with_faults(mut self, faults: Vec<Fault>) -> Self {
        self.faults = faults;
        self
    }

    /// Chooses how the plant is advanced between ticks ([`PlantIntegrator::FixedStep`] uses
    /// its own sub-step count, not the one given to [`SimulatedRig::new`]).
    pub fn with_integrator(mut self, integrator: PlantIntegrator) -> Self {
        if let PlantIntegrator::FixedStep { substeps } = integrator {
            let substeps = (substeps as usize).max(1);
            let (x, parameters) = (self.plant.state().position_m, *self.plant.parameters());
            self.plant = Plant::new(parameters, self.period_s / substeps as f64, x);
            self.substeps = substeps;
        }
        self.integrator = integrator;
        self
    }

    /// How the plant is advanced between ticks.
    pub fn integrator(&self) -> PlantIntegrator {
        self.integrator
    }

    /// Which integrator ran so far, for `metrics.json`: `exact` (closed form throughout),
    /// `exact+adaptive` (some segments adaptive), `adaptive`, or `fixed_step`.
    pub fn integrator_used(&self) -> &'static str {
        match self.integrator {
            PlantIntegrator::Exact { .. } if self.plant.adaptive_segments() > 0 => "exact+adaptive",
            PlantIntegrator::Exact { .. } => "exact",
            PlantIntegrator::Adaptive { .. } => "adaptive",
            PlantIntegrator::FixedStep { .. } => "fixed_step",
        }
    }

    /// Simulated time: control periods advanced times the period, s.
    pub fn t_s(&self) -> f64 {
        self.ticks as f64 * self.period_s
    }

    fn active(&self) -> impl Iterator<Item = FaultKind> + '_ {
        let now = self.t_s() + 1e-9;
        self.faults
            .iter()
            .filter(move |f| f.start_s <= now)
            .map(|f| f.kind)
    }

    /// Whether the host has gone silent (a [`FaultKind::HostSilent`] has started).
    pub fn host_silent(&self) -> bool {
        self.active().any(|k| k == FaultKind::HostSilent)
    }

    /// The resolution the board must use, counts per metre.
    pub fn counts_per_m(&self) -> f64 {
        let cpm = self.sensors.parameters().encoder_counts_per_m;
        if cpm > 0.0 { cpm } else { PERFECT_COUNTS_PER_M }
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The plant, to step it with other commands (continuous control) or disturb it.
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// The sensor reading of the latest tick.
    pub fn reading(&self) -> &SensorReading {
        &self.reading
    }

    /// Reads every sensor now (what the encoder read of a tick does).
    pub fn read_sensors(&mut self) -> &SensorReading {
        let s = *self.plant.state();
        self.reading =
            self.sensors
                .read(s.position_m, s.chamber1_pa, s.chamber2_pa, s.piston_force_n);
        if self.sensors.parameters().encoder_counts_per_m <= 0.0 {
            self.reading.encoder_counts = (s.position_m * PERFECT_COUNTS_PER_M).round() as i64;
        }
        let faults: Vec<FaultKind> = if self.faults.is_empty() {
            Vec::new()
        } else {
            self.active().collect()
        };
        for kind in faults {
            match kind {
                FaultKind::EncoderJump { counts } => self.reading.encoder_counts += counts,
                FaultKind::EncoderLost => {
                    let frozen = *self
                        .frozen_counts
                        .get_or_insert(self.reading.encoder_counts);
                    self.reading.encoder_counts = frozen;
                }
                FaultKind::PressureSensorDisconnected { chamber } => {
                    let sensor = self.sensors.parameters().pressure_sensor;
                    let rail = sensor.from_volts(sensor.full_scale_v);
                    if chamber <= 1 {
                        self.reading.chamber1_v = sensor.full_scale_v;
                        self.reading.chamber1_pa = rail;
                    } else {
                        self.reading.chamber2_v = sensor.full_scale_v;
                        self.reading.chamber2_pa = rail;
                    }
                }
                FaultKind::LoadCellSaturated => {
                    let cell = self.sensors.parameters().load_cell;
                    self.reading.load_cell_v = cell.full_scale_v;
                    self.reading.load_cell_n = cell.from_volts(cell.full_scale_v);
                }
                _ => {}
            }
        }
        self.reading.position_m = self.reading.encoder_counts as f64 / self.counts_per_m();
        &self.reading
    }

    /// The valve voltages last written, V.
    pub fn volts(&self) -> [f64; 2] {
        self.volts
    }

    /// Whether the lock is commanded engaged.
    pub fn lock_engaged(&self) -> bool {
        self.lock_engaged
    }

    /// The pressures the valves regulate to for the held voltages, Pa.
    pub fn regulated_pa(&self) -> [f64; 2] {
        [
            self.chain.voltage_to_pressure_pa(self.volts[0]),
            self.chain.voltage_to_pressure_pa(self.volts[1]),
        ]
    }

    /// Steps the plant through one control period with the held voltages.
    pub fn advance(&mut self) {
        if !self.faults.is_empty() {
            let faults: Vec<FaultKind> = self.active().collect();
            for kind in faults {
                match kind {
                    FaultKind::ExternalForce { force_n } => {
                        self.plant.set_external_force_n(force_n)
                    }
                    FaultKind::SupplyLoss { supply_pa } => {
                        self.plant.valve_mut(0).set_supply_pa(supply_pa);
                        self.plant.valve_mut(1).set_supply_pa(supply_pa);
                    }
                    FaultKind::StuckValve { chamber } => {
                        self.plant.valve_mut(chamber.saturating_sub(1)).stick()
                    }
                    _ => {}
                }
            }
        }
        self.plant.set_lock_command(self.lock_engaged);
        let command = self.regulated_pa();
        if let Some(path) = self.edge_path.as_mut() {
            let s = self.plant.state();
            path.states.clear();
            path.states.push((s.position_m, s.velocity_mps));
            path.step_s = match self.integrator {
                PlantIntegrator::FixedStep { .. } => self.period_s / self.substeps as f64,
                _ => self.period_s,
            };
        }
        match self.integrator {
            PlantIntegrator::Exact { tolerance } => {
                self.plant
                    .advance_exact(command, self.period_s, tolerance, true)
            }
            PlantIntegrator::Adaptive { tolerance } => {
                self.plant
                    .advance_exact(command, self.period_s, tolerance, false)
            }
            PlantIntegrator::FixedStep { .. } => {
                for _ in 0..self.substeps {
                    self.plant.step(command);
                    if let Some(path) = self.edge_path.as_mut() {
                        let s = self.plant.state();
                        path.states.push((s.position_m, s.velocity_mps));
                    }
                }
            }
        }
        if let Some(path) = self.edge_path.as_mut()
            && !matches!(self.integrator, PlantIntegrator::FixedStep { .. })
        {
            let s = self.plant.state();
            path.states.push((s.position_m, s.velocity_mps));
        }
        self.ticks += 1;
    }
}

impl SimulatedRig {
    /// The capture of the latest period's count edges ([`crate::edges`]; the module
    /// documentation says when there is none).
    pub fn edge_capture(&mut self) -> Option<EdgeCapture> {
        let p = self.sensors.parameters();
        let (cpm, timer_hz) = (p.encoder_counts_per_m, p.encoder_edge_timer_hz);
        if !(cpm > 0.0 && timer_hz > 0.0) {
            return None;
        }
        if self.edge_path.is_none() {
            // From now on each advance keeps its path.
            self.edge_path = Some(EdgePath::default());
        }
        if self.active().any(|k| k == FaultKind::EncoderLost) {
            return Some(EdgeCapture::default());
        }
        let path = self.edge_path.as_ref()?;
        let mut edges = 0u32;
        let mut latest = None;
        for (i, pair) in path.states.windows(2).enumerate() {
            let ((x0, v0), (x1, v1)) = (pair[0], pair[1]);
            let step = crate::edges::step_edges(x0, v0, x1, v1, path.step_s, cpm);
            edges = edges.saturating_add(step.edges);
            if let Some((t, up)) = step.latest {
                latest = Some((i as f64 * path.step_s + t, up));
            }
        }
        let span = path.step_s * path.states.len().saturating_sub(1) as f64;
        Some(crate::edges::capture(
            edges,
            latest.map(|(t, up)| (span - t, up)),
            timer_hz,
        ))
    }
}

impl Encoder for SimulatedRig {
    fn read_counts(&mut self) -> i64 {
        self.read_sensors().encoder_counts
    }

    fn read_edge_capture(&mut self) -> Option<EdgeCapture> {
        self.edge_capture()
    }
}

impl PressureSensors for SimulatedRig {
    fn read_pa(&mut self) -> [f64; 2] {
        [self.reading.chamber1_pa, self.reading.chamber2_pa]
    }
}

impl LoadCell for SimulatedRig {
    fn read_n(&mut self) -> f64 {
        self.reading.load_cell_n
    }
}

impl ValveOutputs for SimulatedRig {
    fn write_volts(&mut self, volts: [f64; 2]) {
        self.volts = volts;
    }
}

impl LockValve for SimulatedRig {
    fn set_engaged(&mut self, engaged: bool) {
        self.lock_engaged = engaged;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reset (the board's `rset`, before every `host run`) keeps the integrator the rig was
    /// built with: it had fallen back to the default, so a board ran a configured
    /// `plant_integrator` or `integrator_tolerance` only until its first reset.
    #[test]
    fn a_reset_keeps_the_integrator() {
        for integrator in [
            PlantIntegrator::Adaptive { tolerance: 1e-7 },
            PlantIntegrator::Exact { tolerance: 1e-12 },
            PlantIntegrator::FixedStep { substeps: 7 },
        ] {
            let mut rig = SimulatedRig::new(PlantParameters::thesis(), 1e-3, 20, 0.02, 1)
                .with_integrator(integrator);
            rig.reset(None);
            assert_eq!(rig.integrator(), integrator);
            rig.set_period_s(2e-3);
            rig.reset(Some(0.03));
            assert_eq!(rig.integrator(), integrator);
        }
    }

    /// The encoder's capture costs nothing until the board reads it: no path is kept before
    /// the first read; from it on every advance keeps one, and a reset keeps keeping it.
    #[test]
    fn the_capture_path_is_kept_only_once_read() {
        let mut rig = SimulatedRig::new(PlantParameters::thesis(), 1e-3, 1, 0.02, 1);
        rig.plant_mut().set_velocity_mps(0.05);
        for _ in 0..5 {
            rig.read_counts();
            rig.advance();
        }
        assert!(rig.edge_path.is_none());
        rig.read_counts();
        assert_eq!(rig.read_edge_capture(), Some(EdgeCapture::default()));
        rig.advance();
        assert_eq!(rig.edge_path.as_ref().map(|p| p.states.len()), Some(2));
        rig.read_counts();
        assert!(rig.read_edge_capture().is_some_and(|c| c.edges > 0));
        rig.reset(None);
        assert!(rig.edge_path.as_ref().is_some_and(|p| p.states.is_empty()));
    }
}
