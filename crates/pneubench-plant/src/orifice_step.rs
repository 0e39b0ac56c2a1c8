//! The orifice chamber model's integration ([`crate::orifice`] has the physics): position,
//! velocity and both chambers' absolute pressures advanced together by an adaptive,
//! error-controlled Dormand-Prince 5(4) pair, with the events of the plant's other paths
//! located inside the step (bisection on the step length, each trial a fresh step from the
//! step's start, to 1e-15 s):
//!
//! - at rest: the breakaway, where the driving force `D = A_1 (P_1 - P_atm) - A_2 (P_2 -
//!   P_atm) - F_spring + F_ext + F_stop(x, 0)` leaves `[-mu_s(-, x) - F_lock, mu_s(+, x) +
//!   F_lock]` (the pressures keep changing while the piston is held; true sticking, no creep);
//! - sliding in `s`: the stop (`s v` reaching 0), the edge ahead (a stroke end, the back-cap
//!   zone's edge), the cushion's kink (where its damper would pull).
//!
//! Error control per accepted step: `|e_x| <= tol (1e-3 m + |x|)`, `|e_v| <= tol (1e-2 m/s +
//! |v|)`, `|e_P| <= tol (1 kPa + |P|)`, `tol` the run's tolerance. Two more components carry
//! each chamber's net inflow of mass, kg (integrated, not controlled): the test of mass
//! conservation compares it with `P V / (R T)`. The pilot pressures (the valve model's output,
//! [`crate::valve`]) enter as the exact functions of time the exact step's valve laws give, so
//! the valve's own dead times and lags stay exact.

use crate::Plant;
use crate::expsum::ExpSum;
use crate::orifice::{self, GAS_CONSTANT, OrificeParameters, TEMPERATURE_K};
use crate::trapped::ATMOSPHERE_PA;
use crate::valve::ValveKind;
use pneubench_core::control::sign;

/// Size of the integrated state: x, v, P1, P2 (absolute), mass in 1, mass in 2.
const N: usize = 6;

/// The gas in the chambers (orifice model only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Gas {
    /// Absolute pressures, Pa.
    pub(crate) pa: [f64; 2],
    /// Net mass that has flowed into each chamber since the start, kg.
    pub(crate) flowed_kg: [f64; 2],
    /// The last accepted step, s (the next segment starts from it).
    step_s: f64,
}

impl Default for Gas {
    fn default() -> Self {
        Self {
            pa: [ATMOSPHERE_PA; 2],
            flowed_kg: [0.0; 2],
            step_s: 1e-5,
        }
    }
}

/// What drives the chambers over a piece: the pilot laws (gauge Pa against piece time), which
/// valves are shut, the supplies (gauge) and the lock's force.
struct Drive {
    pilots: [ExpSum; 2],
    shut: [bool; 2],
    supply_pa: [f64; 2],
    clamp_n: f64,
}

#[derive(Clone, Copy, PartialEq)]
enum Mode {
    Stuck,
    Sliding(f64),
}

// The Dormand-Prince 5(4) tableau, shared with the piston's adaptive integrator.
use crate::adaptive::{A, C, E};

/// One Dormand-Prince step: the fifth-order state and the error estimate.
fn dp_step(
    f: &impl Fn(f64, &[f64; N]) -> [f64; N],
    t: f64,
    y: &[f64; N],
    h: f64,
) -> ([f64; N], [f64; N]) {
    let mut k = [[0.0; N]; 7];
    for stage in 0..7 {
        let mut ys = *y;
        for (j, kj) in k.iter().enumerate().take(stage) {
            for (yi, ki) in ys.iter_mut().zip(kj) {
                *yi += h * A[stage][j] * ki;
            }
        }
        k[stage] = f(t + C[stage] * h, &ys);
        if stage == 6 {
            let mut err = [0.0; N];
            for (e, kj) in E.iter().zip(&k) {
                for (ei, ki) in err.iter_mut().zip(kj) {
                    *ei += h * e * ki;
                }
            }
            return (ys, err);
        }
    }
    unreachable!()
}

fn error_norm(y: &[f64; N], err: &[f64; N], tol: f64) -> f64 {
    const FLOOR: [f64; 4] = [1e-3, 1e-2, 1e3, 1e3];
    (0..4)
        .map(|i| err[i].abs() / (tol * (FLOOR[i] + y[i].abs())))
        .fold(0.0, f64::max)
}

/// Where an integration ended: time, state, the event that ended it.
struct End {
    t: f64,
    y: [f64; N],
    event: Option<usize>,
}

/// Integrates `y' = f(t, y)` from `(t0, y0)` to `t_end` or the first event of `g`, starting
/// with the step `h0`; returns the end and the last accepted step.
fn integrate(
    f: &impl Fn(f64, &[f64; N]) -> [f64; N],
    g: &impl Fn(&[f64; N]) -> [f64; 3],
    (t0, y0): (f64, [f64; N]),
    t_end: f64,
    h0: f64,
    tol: f64,
) -> (End, f64) {
    let (mut t, mut y) = (t0, y0);
    let mut orientation = g(&y).map(sign);
    let mut h = h0.clamp(1e-9, 1e-3);
    let mut last = h;
    let mut tries = 0u32;
    while t < t_end {
        h = h.min(t_end - t);
        let (y1, err) = dp_step(f, t, &y, h);
        let norm = error_norm(&y1, &err, tol);
        tries += 1;
        if (norm.is_nan() || norm > 1.0) && h > 1e-14 && tries < 1_000_000 {
            h *= if norm.is_finite() {
                (0.9 * norm.powf(-0.2)).clamp(0.1, 0.9)
            } else {
                0.1
            };
            continue;
        }
        let g1 = g(&y1);
        if (0..3).any(|i| orientation[i] * g1[i] < 0.0) {
            return (locate(f, g, &orientation, (t, y), h), last);
        }
        for i in 0..3 {
            if orientation[i] == 0.0 {
                orientation[i] = sign(g1[i]);
            }
        }
        t = if h == t_end - t { t_end } else { t + h };
        y = y1;
        last = h;
        h *= if norm > 0.0 {
            (0.9 * norm.powf(-0.2)).clamp(0.2, 5.0)
        } else {
            5.0
        };
    }
    (
        End {
            t: t_end,
            y,
            event: None,
        },
        last,
    )
}

/// The first event inside the step `h` from `(t, y)`, by bisection on the step length.
fn locate(
    f: &impl Fn(f64, &[f64; N]) -> [f64; N],
    g: &impl Fn(&[f64; N]) -> [f64; 3],
    orientation: &[f64; 3],
    (t, y): (f64, [f64; N]),
    h: f64,
) -> End {
    let fired = |hh: f64| {
        let (yy, _) = dp_step(f, t, &y, hh);
        let gg = g(&yy);
        ((0..3).find(|&i| orientation[i] * gg[i] < 0.0), yy)
    };
    let (mut lo, mut hi) = (0.0, h);
    let (mut event, mut y_hi) = fired(h);
    while hi - lo > 1e-15 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let (e, yy) = fired(mid);
        if e.is_some() {
            (hi, event, y_hi) = (mid, e, yy);
        } else {
            lo = mid;
        }
    }
    End {
        t: t + hi,
        y: y_hi,
        event,
    }
}

impl Plant {
    /// The orifice model's parameters, if the plant has it.
    pub fn orifice(&self) -> Option<&OrificeParameters> {
        self.parameters.chambers.orifice.as_ref()
    }

    /// The net mass that has flowed into each chamber since the start, kg (orifice model;
    /// zeros otherwise).
    pub fn orifice_mass_flowed_kg(&self) -> [f64; 2] {
        self.gas.flowed_kg
    }

    /// The volume of chamber `i` at `x` and its rate for velocity `v`, m³ and m³/s (0 where
    /// the volume is at its floor, deep in a cushion).
    fn volume_and_rate(&self, i: usize, x: f64, v: f64) -> (f64, f64) {
        let volume = self.chamber_volume_m3(i, x);
        let floor = 1e-3 * self.parameters.chambers.dead_volume_m3;
        let rate = if volume <= floor {
            0.0
        } else if i == 0 {
            self.bore_area_m2 * v
        } else {
            -self.rod_side_area_m2 * v
        };
        (volume, rate)
    }

    /// The net force of the chambers' pressures on the piston, N.
    fn gas_force_n(&self, p1: f64, p2: f64) -> f64 {
        self.bore_area_m2 * (p1 - ATMOSPHERE_PA) - self.rod_side_area_m2 * (p2 - ATMOSPHERE_PA)
    }

    /// Whether chamber `i`'s valve is shut (trapped idle chamber only), with target `u`.
    fn orifice_shut(&self, i: usize, u: f64) -> bool {
        let valve = &self.valves[i];
        self.parameters.chambers.idle == crate::IdleChamber::Trapped
            && !valve.stuck
            && (u <= valve.vent_pa || (valve.kind == ValveKind::VentDeadTime && valve.vented))
    }

    /// One piece of a tick (targets held) with the orifice model: the pilot laws of the valve
    /// models, the chambers and the piston integrated together; the valves' outputs (the
    /// pilots) advanced to the piece's end.
    pub(crate) fn orifice_piece(&mut self, piece: crate::exact::Piece, tolerance: f64) {
        let laws = [
            crate::exact::chamber_law(&self.valves[0], piece.targets[0]),
            crate::exact::chamber_law(&self.valves[1], piece.targets[1]),
        ];
        let drive = self.drive([laws[0].0, laws[1].0], piece.targets, piece.clamp_n);
        self.orifice_segments(&drive, piece.length_s, tolerance, piece.start_s);
        let h = piece.length_s;
        for (valve, law) in self.valves.iter_mut().zip(&laws) {
            if !valve.stuck {
                let ceiling = valve.ceiling_pa();
                valve.output_pa = law.0.eval(h).clamp(0.0, ceiling);
                valve.first_stage_pa = law.1.eval(h).clamp(0.0, ceiling);
            }
        }
    }

    fn drive(&self, pilots: [ExpSum; 2], targets: [f64; 2], clamp_n: f64) -> Drive {
        let supply = self.orifice().map_or(0.0, |o| o.supply_pa);
        Drive {
            pilots,
            shut: [
                self.orifice_shut(0, targets[0]),
                self.orifice_shut(1, targets[1]),
            ],
            supply_pa: [
                supply.min(self.valves[0].supply_pa),
                supply.min(self.valves[1].supply_pa),
            ],
            clamp_n,
        }
    }

    /// The fixed-step path with the orifice model: the valves (pilots) stepped as usual, then
    /// the chambers and piston integrated adaptively over the step with each pilot held at its
    /// mean over the step; the lock holds its present state.
    pub(crate) fn orifice_fixed_step(&mut self, command_pa: [f64; 2]) {
        let means = [
            self.valves[0].step_with_mean(command_pa[0]).mean_pa,
            self.valves[1].step_with_mean(command_pa[1]).mean_pa,
        ];
        let targets = [
            self.valves[0].last_delayed_pa,
            self.valves[1].last_delayed_pa,
        ];
        let clamp_n = match (&self.parameters.lock, self.state.lock_engaged) {
            (Some(lock), true) => lock.holding_force_n,
            _ => 0.0,
        };
        let drive = self.drive(
            [ExpSum::constant(means[0]), ExpSum::constant(means[1])],
            targets,
            clamp_n,
        );
        let (v0, t0) = (self.state.velocity_mps, self.state.t_s);
        let h = self.dt_s;
        self.orifice_segments(&drive, h, crate::adaptive::DEFAULT_TOLERANCE, t0);
        self.state.t_s = t0 + h;
        self.state.acceleration_mps2 = (self.state.velocity_mps - v0) / h;
        self.finish_orifice_state();
    }

    /// Writes the chambers' gauge pressures, the piston force and the stop force into the state.
    pub(crate) fn finish_orifice_state(&mut self) {
        let [p1, p2] = self.gas.pa;
        let (x, v) = (self.state.position_m, self.state.velocity_mps);
        self.state.chamber1_pa = p1 - ATMOSPHERE_PA;
        self.state.chamber2_pa = p2 - ATMOSPHERE_PA;
        self.state.piston_force_n = self.gas_force_n(p1, p2);
        self.state.end_stop_force_n = self.end_stop_force_n(x, v);
    }

    /// The state's derivative in `mode` at piece time `t`.
    fn orifice_rate(
        &self,
        o: &OrificeParameters,
        drive: &Drive,
        mode: Mode,
        t: f64,
        y: &[f64; N],
    ) -> [f64; N] {
        let p = &self.parameters;
        let x = y[0];
        let v = if mode == Mode::Stuck { 0.0 } else { y[1] };
        let mut out = [0.0; N];
        for i in 0..2 {
            let (volume, rate) = self.volume_and_rate(i, x, v);
            let (q_in, q_out) = orifice::regulator_flows(
                o,
                drive.pilots[i].eval(t),
                y[2 + i],
                drive.supply_pa[i],
                drive.shut[i],
            );
            out[2 + i] = orifice::pressure_rate(o, q_in, q_out, y[2 + i], volume, rate);
            out[4 + i] = q_in - q_out;
        }
        if let Mode::Sliding(s) = mode {
            let c = p.friction.viscous_ns_per_m(s) + p.damper_ns_per_m;
            let force = self.gas_force_n(y[2], y[3]) - p.spring_force_n
                + self.external_force_n
                + self.end_stop_force_n(x, v)
                - s * (p.friction.coulomb_n(s, x) + drive.clamp_n)
                - c * v;
            out[0] = v;
            out[1] = force / p.total_mass_kg();
        }
        out
    }

    /// The driving force at rest at `x` with pressures `p1`, `p2`, N.
    fn rest_drive_n(&self, x: f64, p1: f64, p2: f64) -> f64 {
        self.gas_force_n(p1, p2) - self.parameters.spring_force_n
            + self.external_force_n
            + self.end_stop_force_n(x, 0.0)
    }

    /// Advances the piston and chambers over `h` seconds of a piece: stuck, breaking away,
    /// sliding and stopping as the events say.
    fn orifice_segments(&mut self, drive: &Drive, h: f64, tol: f64, start_s: f64) {
        let Some(o) = self.orifice().copied() else {
            return;
        };
        let p = self.parameters;
        let mut t = 0.0;
        let mut dir = sign(self.state.velocity_mps);
        let mut segments = 0;
        while t < h {
            segments += 1;
            if segments > 10_000 {
                // Zeno guard, as the exact step's: hold the rest of the piece.
                self.state.velocity_mps = 0.0;
                self.state.stuck = true;
                break;
            }
            let x = self.state.position_m;
            let y0 = [
                x,
                self.state.velocity_mps,
                self.gas.pa[0],
                self.gas.pa[1],
                self.gas.flowed_kg[0],
                self.gas.flowed_kg[1],
            ];
            let statics = |s: f64, x: f64| p.friction.static_n(s, x) + drive.clamp_n;
            let mode = if self.state.stuck || (self.state.velocity_mps == 0.0 && dir == 0.0) {
                let d = self.rest_drive_n(x, y0[2], y0[3]);
                if d > statics(1.0, x) {
                    dir = 1.0;
                } else if d < -statics(-1.0, x) {
                    dir = -1.0;
                } else {
                    dir = 0.0;
                }
                if dir == 0.0 {
                    Mode::Stuck
                } else {
                    self.state.stuck = false;
                    self.state.velocity_mps = 0.0;
                    self.record(false, start_s + t);
                    Mode::Sliding(dir)
                }
            } else {
                if self.state.velocity_mps != 0.0 {
                    dir = sign(self.state.velocity_mps);
                }
                Mode::Sliding(dir)
            };
            let rate = |tt: f64, y: &[f64; N]| self.orifice_rate(&o, drive, mode, tt, y);
            let edge = match mode {
                Mode::Sliding(s) => self.edge_ahead(x, s),
                Mode::Stuck => None,
            };
            let stroke = p.rig.stroke_m;
            let (k, cs) = (p.end_stop_stiffness_n_per_m, p.end_stop_damping_ns_per_m);
            let events = |y: &[f64; N]| match mode {
                Mode::Stuck => {
                    let d = self.rest_drive_n(y[0], y[2], y[3]);
                    [statics(1.0, y[0]) - d, statics(-1.0, y[0]) + d, 1.0]
                }
                Mode::Sliding(s) => {
                    let (x, v) = (y[0], y[1]);
                    let kink = if x < 0.0 {
                        -k * x - cs * v
                    } else if x > stroke {
                        k * (x - stroke) + cs * v
                    } else {
                        1.0
                    };
                    [s * v, edge.map_or(1.0, |e| s * (e - x)), kink]
                }
            };
            let (end, last) = integrate(&rate, &events, (t, y0), h, self.gas.step_s, tol);
            if let Some(tick) = self.tick.as_mut() {
                tick.adaptive_segments += 1;
            }
            self.gas.step_s = last;
            self.gas.pa = [end.y[2], end.y[3]];
            self.gas.flowed_kg = [end.y[4], end.y[5]];
            t = end.t.max(t + f64::MIN_POSITIVE).min(h);
            match (mode, end.event) {
                (Mode::Stuck, _) => {
                    // A breakaway (if any) is taken up at the next segment's start.
                    self.state.velocity_mps = 0.0;
                }
                (Mode::Sliding(_), Some(0)) => {
                    self.state.position_m = end.y[0];
                    self.state.velocity_mps = 0.0;
                    self.state.stuck = true;
                    self.record(true, start_s + t);
                }
                (Mode::Sliding(_), event) => {
                    self.state.position_m = match (event, edge) {
                        (Some(1), Some(e)) => e,
                        _ => end.y[0],
                    };
                    self.state.velocity_mps = end.y[1];
                }
            }
        }
    }
}

/// The mass of air in chamber volume `v` at absolute pressure `p`, kg (ideal gas at the
/// supply's temperature).
pub fn air_mass_kg(p_abs_pa: f64, volume_m3: f64) -> f64 {
    p_abs_pa * volume_m3 / (GAS_CONSTANT * TEMPERATURE_K)
}
