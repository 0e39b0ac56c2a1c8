//! # pneubench-plant
//!
//! The physics of the simulated rig: the cylinder, friction with true sticking, loads,
//! cushioned end stops, the two pressure-regulating valves and the sensors. Deterministic for
//! given parameters and seed.
//!
//! Two ways to advance it:
//!
//! - [`Plant::advance_exact`] (module [`exact`]), one call per control period with the valve
//!   commands held: the exact solution of the piecewise-linear dynamics, in closed form where
//!   the segment is linear with distinct rates (stuck, sliding on the free stroke), with stops
//!   and breakaways located as zeros of exponential sums ([`expsum`]), and an adaptive,
//!   event-aware Dormand-Prince integrator ([`adaptive`]) for the segments that are not
//!   (inside the end-stop cushions, inside the back-cap zone, no viscous friction). The
//!   simulated rig ([`SimulatedRig`]) uses it by default ([`PlantIntegrator::Exact`]).
//! - [`Plant::step`], the fixed-step integrator below (continuous control, where the law
//!   changes the command at every step, and [`PlantIntegrator::FixedStep`] as a reference).
//!
//! ## Equations (thesis chapter 3)
//!
//! Motion, eq. 3.5 with loads and end stops added, position `x` (m) from the back cap,
//! positive extending:
//!
//! ```text
//! (m + m_added) x'' = P1 A1 - P2 A2 - F_spring + F_stop + F_ext - F_fric
//! F_fric = (mu_v(dir) + c_damper) x' + mu_c(dir, x) sign(x')          while moving
//! ```
//!
//! with `A1`, `A2` of eqs. 3.6 and 3.7, `F_spring` a constant force pulling back (the
//! constant-force spring of section 2.3.2.5, "simulation of gravity"), `F_ext` an external
//! disturbance, and `F_stop` the cushioned end stops (section 2.3.1): a spring and damper that
//! only push, `k_stop` times the penetration past 0 or past the stroke.
//!
//! Sticking: at rest the piston stays put, exactly, while the driving force
//! `|P1 A1 - P2 A2 - F_spring + F_stop + F_ext|` is at most the static friction `mu_s(dir, x)`;
//! it breaks away when the force exceeds it and then slides against Coulomb friction. A moving
//! piston whose velocity reaches zero within a step stops at that instant (found exactly), and
//! for the rest of the step sticks or, if the force exceeds static friction, moves off the other
//! way. No creep, no chatter at rest.
//!
//! ## Integrator
//!
//! Fixed step `dt` (sub-steps of the control period). Over one step the pressures, spring,
//! stop and Coulomb forces are held (the pressures at their mean over the step, exact for
//! the ideal and first-order valves) and the viscous term is integrated exactly:
//!
//! ```text
//! beta = c / m,  v(h) = F/c + (v0 - F/c) exp(-beta h),
//! x(h) = x0 + (F/c) h + (v0 - F/c)(1 - exp(-beta h)) / beta
//! ```
//!
//! so a coast-down with viscous and Coulomb friction is reproduced to rounding, including where
//! it stops. Valves are stepped first in each step (their new pressure acts over the step).
//!
//! Assumptions: chamber pressures are what the regulating valves deliver (section 3.2: the
//! thesis's own simplification; no air compressibility or line dynamics beyond the valve
//! model); the vented chamber follows the same valve dynamics to 0 Pa gauge; temperature is
//! constant.

pub mod adaptive;
pub mod edges;
pub mod exact;
pub mod expsum;
pub mod faults;
pub mod friction;
pub mod orifice;
mod orifice_implicit;
mod orifice_step;
pub mod rig;
pub mod ros34pw2;
pub mod sensors;
mod slide;
pub mod trapped;
pub mod valve;
mod vent;

pub use exact::PlantIntegrator;
pub use faults::{Fault, FaultKind};
pub use friction::FrictionParameters;
pub use orifice::OrificeParameters;
pub use orifice_step::{IntegrationFailure, MAX_STEPS_PER_PIECE, OrificeSteps, air_mass_kg};
pub use rig::SimulatedRig;
pub use sensors::{SensorParameters, SensorReading, Sensors};
pub use trapped::{ChamberParameters, IdleChamber};
pub use valve::{Valve, ValveKind, ValveParameters, ValveStep};

use pneubench_core::RigParameters;
use pneubench_core::control::sign;

/// Everything the plant needs to know. SI units, named in each field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantParameters {
    /// Cylinder geometry and pressure limit.
    pub rig: RigParameters,
    /// Moving mass without added weights, kg. Thesis: 0.268 kg.
    pub moving_mass_kg: f64,
    /// Weights on the carriage, kg.
    pub added_mass_kg: f64,
    /// Friction.
    pub friction: FrictionParameters,
    /// Damper in parallel with the cylinder, N s/m (adds to viscous friction).
    pub damper_ns_per_m: f64,
    /// Constant-force spring, N (positive pulls back toward 0).
    pub spring_force_n: f64,
    /// End-stop cushion stiffness, N/m.
    pub end_stop_stiffness_n_per_m: f64,
    /// End-stop cushion damping, N s/m.
    pub end_stop_damping_ns_per_m: f64,
    /// Valve model (both valves alike).
    pub valve: ValveParameters,
    /// The chambers' air: vented or trapped behind a shut valve ([`trapped`]).
    pub chambers: ChamberParameters,
    /// Sensors.
    pub sensors: SensorParameters,
    /// The rod lock, if fitted.
    pub lock: Option<LockParameters>,
}

/// The rod lock (thesis chapter 6): two opposed cylinders squeezing the rod, on one on-off
/// valve. Closed, it adds `holding_force_n` to the static friction and, once the rod slips,
/// the same to the sliding friction; open, it touches nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LockParameters {
    /// Force the closed lock holds, N.
    pub holding_force_n: f64,
    /// From the valve opening to the lock holding, s.
    pub engage_delay_s: f64,
    /// From the valve closing to the lock open, s.
    pub release_delay_s: f64,
}

impl PlantParameters {
    /// The thesis's rig with ideal valves: Table 4.1's mass and friction, 0.9 N static friction.
    pub fn thesis() -> Self {
        Self {
            rig: RigParameters::THESIS,
            moving_mass_kg: 0.268,
            added_mass_kg: 0.0,
            friction: FrictionParameters::THESIS,
            damper_ns_per_m: 0.0,
            spring_force_n: 0.0,
            end_stop_stiffness_n_per_m: 1.0e5,
            end_stop_damping_ns_per_m: 50.0,
            valve: ValveParameters {
                kind: ValveKind::Ideal,
                gain: 1.0,
                time_constant_s: 0.02,
                dead_time_s: 0.0,
                max_pressure_pa: RigParameters::THESIS.max_pressure_pa,
                exhaust_time_constant_s: 0.02,
                vent_pressure_pa: 2000.0,
                line_delay_s: 0.0,
            },
            chambers: ChamberParameters::DEFAULT,
            sensors: SensorParameters::default(),
            lock: None,
        }
    }

    /// Moving plus added mass, kg.
    pub fn total_mass_kg(&self) -> f64 {
        self.moving_mass_kg + self.added_mass_kg
    }
}

/// The plant's state after a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantState {
    /// Simulated time, s.
    pub t_s: f64,
    /// Position from the back cap, m.
    pub position_m: f64,
    /// Velocity, m/s.
    pub velocity_mps: f64,
    /// Mean acceleration over the last step, m/s².
    pub acceleration_mps2: f64,
    /// The piston is held by static friction.
    pub stuck: bool,
    /// Chamber 1 (bore side) pressure, Pa gauge.
    pub chamber1_pa: f64,
    /// Chamber 2 (rod side) pressure, Pa gauge.
    pub chamber2_pa: f64,
    /// Net pressure force on the piston P1 A1 - P2 A2, N.
    pub piston_force_n: f64,
    /// Force of the end-stop cushions, N.
    pub end_stop_force_n: f64,
    /// The lock holds the rod.
    pub lock_engaged: bool,
}

/// The simulated rig.
#[derive(Debug, Clone)]
pub struct Plant {
    parameters: PlantParameters,
    dt_s: f64,
    bore_area_m2: f64,
    rod_side_area_m2: f64,
    valves: [Valve; 2],
    state: PlantState,
    external_force_n: f64,
    lock_command: bool,
    lock_timer_s: f64,
    tick: Option<exact::TickState>,
    /// Trapped chambers' invariant `(P + P_atm) V^n`, Pa m^(3n) ([`trapped`]).
    trapped: [Option<f64>; 2],
    /// The chambers' air in the orifice model ([`orifice`]).
    gas: orifice_step::Gas,
}

/// Constant force `force_n` against viscous `c` on mass `m` for `h` seconds from `(x0, v0)`.
fn exact_step(x0: f64, v0: f64, force_n: f64, c: f64, m: f64, h: f64) -> (f64, f64) {
    if c > 0.0 {
        let beta = c / m;
        let terminal = force_n / c;
        let decay = (-beta * h).exp();
        let v = terminal + (v0 - terminal) * decay;
        let x = x0 + terminal * h + (v0 - terminal) * (1.0 - decay) / beta;
        (x, v)
    } else {
        let a = force_n / m;
        (x0 + v0 * h + 0.5 * a * h * h, v0 + a * h)
    }
}

/// Time for velocity `v0` to reach zero under `force_n` (opposing it) and viscous `c`.
fn time_to_stop(v0: f64, force_n: f64, c: f64, m: f64) -> f64 {
    if c > 0.0 {
        let ratio = force_n / (force_n - c * v0);
        -(m / c) * ratio.ln()
    } else {
        -v0 * m / force_n
    }
}

impl Plant {
    /// A plant at rest at `initial_position_m`, valves vented, stepped every `dt_s`.
    pub fn new(parameters: PlantParameters, dt_s: f64, initial_position_m: f64) -> Self {
        let valve = Valve::new(&parameters.valve, dt_s);
        let mut plant = Self {
            bore_area_m2: parameters.rig.bore_area_m2(),
            rod_side_area_m2: parameters.rig.rod_side_area_m2(),
            parameters,
            dt_s,
            valves: [valve.clone(), valve],
            state: PlantState {
                position_m: initial_position_m,
                stuck: true,
                ..PlantState::default()
            },
            external_force_n: 0.0,
            lock_command: false,
            lock_timer_s: 0.0,
            tick: None,
            trapped: [None; 2],
            gas: orifice_step::Gas::default(),
        };
        plant.state.end_stop_force_n = plant.end_stop_force_n(initial_position_m, 0.0);
        plant
    }

    /// Sets the velocity (for coast-down experiments); a non-zero velocity unsticks the piston.
    pub fn set_velocity_mps(&mut self, velocity_mps: f64) {
        self.state.velocity_mps = velocity_mps;
        self.state.stuck = velocity_mps == 0.0;
    }

    /// Applies an external force from now on, N (positive extends).
    pub fn set_external_force_n(&mut self, force_n: f64) {
        self.external_force_n = force_n;
    }

    /// Commands the lock valve (no effect without a lock).
    pub fn set_lock_command(&mut self, engaged: bool) {
        self.lock_command = engaged;
    }

    /// The valve of a chamber (0 or 1), for fault injection.
    pub fn valve_mut(&mut self, chamber: usize) -> &mut Valve {
        &mut self.valves[chamber.min(1)]
    }

    /// The parameters.
    pub fn parameters(&self) -> &PlantParameters {
        &self.parameters
    }

    /// The integrator step, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The state now.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// Replaces the state: for integrators of the closed loop outside the plant (continuous
    /// mode's Rosenbrock integrator, which advances position and velocity itself).
    pub fn set_state(&mut self, state: PlantState) {
        self.state = state;
    }

    /// The force of the end-stop cushions at a position and velocity, N (a linear
    /// spring-damper that only pushes, outside `[0, stroke]`).
    pub fn end_stop_force_at_n(&self, position_m: f64, velocity_mps: f64) -> f64 {
        self.end_stop_force_n(position_m, velocity_mps)
    }

    fn end_stop_force_n(&self, position_m: f64, velocity_mps: f64) -> f64 {
        let p = &self.parameters;
        let (k, c) = (p.end_stop_stiffness_n_per_m, p.end_stop_damping_ns_per_m);
        if position_m < 0.0 {
            (k * -position_m - c * velocity_mps).max(0.0)
        } else if position_m > p.rig.stroke_m {
            -(k * (position_m - p.rig.stroke_m) + c * velocity_mps).max(0.0)
        } else {
            0.0
        }
    }

    /// Advances one integrator step with the valve commands (Pa) held over it.
    pub fn step(&mut self, command_pa: [f64; 2]) {
        if self.parameters.chambers.orifice.is_some() {
            return self.orifice_fixed_step(command_pa);
        }
        let starts = [self.valves[0].output_pa, self.valves[1].output_pa];
        let mut valve1 = self.valves[0].step_with_mean(command_pa[0]);
        let mut valve2 = self.valves[1].step_with_mean(command_pa[1]);
        if self.parameters.chambers.idle == IdleChamber::Trapped {
            // A shut valve's chamber holds its air: its pressure at the step's start position,
            // held over the step (first order; the exact step integrates it adaptively).
            let targets = [
                self.valves[0].last_delayed_pa,
                self.valves[1].last_delayed_pa,
            ];
            self.update_trapped(targets, starts);
            let x0 = self.state.position_m;
            for (i, step) in [&mut valve1, &mut valve2].into_iter().enumerate() {
                if let Some(pa) = self.trapped_pa(i, x0) {
                    *step = ValveStep {
                        end_pa: pa,
                        mean_pa: pa,
                    };
                    let valve = &mut self.valves[i];
                    valve.output_pa = pa;
                    if valve.kind == ValveKind::VentDeadTime && !valve.vented && pa < valve.vent_pa
                    {
                        valve.mark_vented();
                    }
                }
            }
        }
        let (chamber1_pa, chamber2_pa) = (valve1.end_pa, valve2.end_pa);
        let p = &self.parameters;
        let h = self.dt_s;
        let mass = p.total_mass_kg();
        let PlantState {
            position_m: x0,
            velocity_mps: v0,
            ..
        } = self.state;

        // The pressures' mean over the step drives the piston.
        let (mean1, mean2) = (valve1.mean_pa, valve2.mean_pa);
        let piston_force_n = chamber1_pa * self.bore_area_m2 - chamber2_pa * self.rod_side_area_m2;
        let pressure_force_n = mean1 * self.bore_area_m2 - mean2 * self.rod_side_area_m2;
        let end_stop_force_n = self.end_stop_force_n(x0, v0);
        let driving_n =
            pressure_force_n - p.spring_force_n + end_stop_force_n + self.external_force_n;
        let friction = &p.friction;
        // The lock acts after its delay; closed, it adds its holding force to both frictions.
        let mut lock_engaged = self.state.lock_engaged;
        if let Some(lock) = &p.lock {
            if self.lock_command != lock_engaged {
                self.lock_timer_s += h;
                let delay = if self.lock_command {
                    lock.engage_delay_s
                } else {
                    lock.release_delay_s
                };
                if self.lock_timer_s >= delay - 1e-12 {
                    lock_engaged = self.lock_command;
                    self.lock_timer_s = 0.0;
                }
            } else {
                self.lock_timer_s = 0.0;
            }
        }
        let clamp_n = match (&p.lock, lock_engaged) {
            (Some(lock), true) => lock.holding_force_n,
            _ => 0.0,
        };
        let static_n = |dir: f64, x: f64| friction.static_n(dir, x) + clamp_n;
        let coulomb_n = |dir: f64, x: f64| friction.coulomb_n(dir, x) + clamp_n;

        // From rest: stay stuck, or break away in the direction of the push, for `span` s.
        let from_rest = |x_rest: f64, span: f64| {
            let push = sign(driving_n);
            if driving_n.abs() <= static_n(push, x_rest) {
                (x_rest, 0.0, true)
            } else {
                let c = friction.viscous_ns_per_m(push) + p.damper_ns_per_m;
                let net = driving_n - push * coulomb_n(push, x_rest);
                let (x, v) = exact_step(x_rest, 0.0, net, c, mass, span);
                (x, v, false)
            }
        };
        let (x, v, stuck) = if self.state.stuck || v0 == 0.0 {
            from_rest(x0, h)
        } else {
            let moving = sign(v0);
            let c = friction.viscous_ns_per_m(moving) + p.damper_ns_per_m;
            let net = driving_n - moving * coulomb_n(moving, x0);
            let (x, v) = exact_step(x0, v0, net, c, mass, h);
            if v * moving > 0.0 {
                (x, v, false)
            } else {
                // The velocity reaches zero inside the step: stop there, then stick or move
                // off again for the rest of the step.
                let t_stop = time_to_stop(v0, net, c, mass).clamp(0.0, h);
                let (x_stop, _) = exact_step(x0, v0, net, c, mass, t_stop);
                from_rest(x_stop, h - t_stop)
            }
        };

        self.state = PlantState {
            t_s: self.state.t_s + h,
            position_m: x,
            velocity_mps: v,
            acceleration_mps2: (v - v0) / h,
            stuck,
            chamber1_pa,
            chamber2_pa,
            piston_force_n,
            end_stop_force_n,
            lock_engaged,
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant(configure: impl FnOnce(&mut PlantParameters)) -> Plant {
        let mut parameters = PlantParameters::thesis();
        configure(&mut parameters);
        Plant::new(parameters, 1e-4, 0.05)
    }

    /// With no input, a coast-down from v0 follows m v' = -c v - F_c: v(t) = (v0 + F_c/c)
    /// exp(-c t/m) - F_c/c, stopping at t* = (m/c) ln(1 + c v0 / F_c), and then stays put
    /// (Coulomb below static friction).
    #[test]
    fn coast_down_follows_viscous_plus_coulomb_solution() {
        let mut plant = plant(|_| {});
        let (m, c, fc, v0, x0) = (0.268, 22.8, 0.8, 0.2, 0.05);
        plant.set_velocity_mps(v0);
        let tau = m / c;
        let t_stop = tau * (1.0 + c * v0 / fc).ln();
        let x_stop = x0 + tau * (v0 + fc / c) * (1.0 - (-t_stop / tau).exp()) - fc / c * t_stop;
        for n in 1..=2000 {
            plant.step([0.0, 0.0]);
            let t = n as f64 * 1e-4;
            let s = plant.state();
            if t < t_stop {
                let v = (v0 + fc / c) * (-t / tau).exp() - fc / c;
                let x = x0 + tau * (v0 + fc / c) * (1.0 - (-t / tau).exp()) - fc / c * t;
                assert!((s.velocity_mps - v).abs() < 1e-12, "t = {t}");
                assert!((s.position_m - x).abs() < 1e-12, "t = {t}");
            } else if t > t_stop + 1e-4 {
                assert_eq!(s.velocity_mps, 0.0);
                assert!(s.stuck);
                assert!((s.position_m - x_stop).abs() < 1e-12, "t = {t}");
            }
        }
    }

    /// Without Coulomb friction the viscous decay is x = x0 + v0 tau (1 - exp(-t/tau)).
    #[test]
    fn pure_viscous_decay_is_exponential() {
        let mut plant = plant(|p| p.friction = FrictionParameters::symmetric(22.8, 0.0, 0.0));
        plant.set_velocity_mps(-0.1);
        let tau = 0.268 / 22.8;
        for n in 1..=500 {
            plant.step([0.0, 0.0]);
            let t = n as f64 * 1e-4;
            let expected = 0.05 - 0.1 * tau * (1.0 - (-t / tau).exp());
            assert!((plant.state().position_m - expected).abs() < 1e-12);
        }
    }

    /// A force just below static friction never moves the piston: no creep, not even by 1e-15.
    #[test]
    fn force_below_static_friction_never_moves() {
        let mut plant = plant(|_| {});
        let area = RigParameters::THESIS.bore_area_m2();
        let below = 0.9 * 0.999 / area;
        for _ in 0..100_000 {
            plant.step([below, 0.0]);
            assert_eq!(plant.state().position_m, 0.05);
            assert_eq!(plant.state().velocity_mps, 0.0);
        }
        plant.set_external_force_n(-0.85);
        for _ in 0..1000 {
            plant.step([0.0, 0.0]);
        }
        assert_eq!(plant.state().position_m, 0.05);
    }

    /// Above static friction it breaks away, and accelerates at (F - F_c)/m at first.
    #[test]
    fn force_above_static_friction_breaks_away() {
        let mut plant = plant(|_| {});
        let area = RigParameters::THESIS.bore_area_m2();
        plant.step([2.0 / area, 0.0]);
        let s = plant.state();
        assert!(!s.stuck && s.velocity_mps > 0.0);
        let expected_a = (2.0 - 0.8) / 0.268;
        assert!((s.acceleration_mps2 - expected_a).abs() / expected_a < 1e-2);
    }

    /// Full pressure on the bore: 46.8 N.
    #[test]
    fn full_pressure_on_the_bore_is_46_8_newtons() {
        let mut plant = plant(|_| {});
        plant.step([689_476.0, 0.0]);
        assert!((plant.state().piston_force_n - 46.8).abs() < 0.05);
    }

    /// The cushioned stops hold the piston inside the stroke under full pressure.
    #[test]
    fn end_stops_hold_under_full_pressure() {
        let mut plant = plant(|_| {});
        for _ in 0..20_000 {
            plant.step([689_476.0, 0.0]);
        }
        let s = plant.state();
        let penetration = s.position_m - 0.114;
        assert!(penetration > 0.0 && penetration < 1e-3, "{penetration}");
        assert!(s.velocity_mps.abs() < 1e-6);
    }

    /// Direction-dependent friction: the same push breaks away one way and not the other.
    #[test]
    fn direction_dependent_static_friction() {
        let mut plant = plant(|p| p.friction.static_backward_n = 1.5);
        plant.set_external_force_n(-1.2);
        plant.step([0.0, 0.0]);
        assert!(plant.state().stuck);
        plant.set_external_force_n(1.2);
        plant.step([0.0, 0.0]);
        assert!(!plant.state().stuck);
    }
}
