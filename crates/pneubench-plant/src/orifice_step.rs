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
//! Each step is explicit (Dormand-Prince 5(4)) or linearly implicit (ROS34PW2, the
//! [`crate::orifice_implicit`] module) by the stiffness where it starts: with `rho` a bound
//! on the spectral radius of the Jacobian there (Gershgorin, the Jacobian analytic in the
//! pressures), a step of length `h` is explicit while `h rho <= 3` (inside Dormand-Prince's
//! stability region, about 3.3 on the negative real axis) and implicit above. So the
//! non-stiff runs take the explicit steps they took before, and a chamber whose pressure
//! relaxes to its pilot a million times faster than the tick (a wide orifice, a small dead
//! volume, a narrow band) takes steps sized by the slow dynamics instead of by the explicit
//! method's stability. The events are located the same way in both (bisection, each trial a
//! fresh step of the same kind).
//!
//! A hard budget: at most [`MAX_STEPS_PER_PIECE`] step trials (accepted, rejected and
//! bisection trials) per piece of a tick (a tick has at most three). A piece that needs more
//! stops there: the plant records an [`IntegrationFailure`] ([`Plant::integration_failure`]),
//! holds its state from then on, and every caller that runs it (a simulation, the emulated
//! board) reports the failure instead of carrying on. No accepted configuration of the test
//! suite comes near it; it is the guard that no tick can hang.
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
use crate::orifice_implicit::Linearisation;
use crate::trapped::ATMOSPHERE_PA;
use crate::valve::ValveKind;
use pneubench_core::control::sign;

/// Size of the integrated state: x, v, P1, P2 (absolute), mass in 1, mass in 2.
pub(crate) const N: usize = 6;

/// Most step trials (explicit or implicit, accepted or rejected, and the trials of event
/// location) one piece of a control tick may take before the plant gives up with an
/// [`IntegrationFailure`].
pub const MAX_STEPS_PER_PIECE: u32 = 20_000;

/// Event functions of a segment: the piston's three (stop or breakaway, the edge ahead, the
/// cushion's kink), each regulator's two saturation edges (`e = b`, `e = -b`, where the flow's
/// slope jumps) and each chamber's volume floor (where its volume rate jumps).
const EVENTS: usize = 9;

/// Above this `h rho` (step times the Jacobian's spectral bound) a step is implicit.
const EXPLICIT_LIMIT: f64 = 3.0;

/// The orifice integrator's work so far (cumulative; for tests and benchmarks).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OrificeSteps {
    /// Accepted explicit (Dormand-Prince) steps.
    pub explicit: u64,
    /// Accepted implicit (ROS34PW2) steps.
    pub implicit: u64,
    /// Rejected steps (error over the tolerance, or a singular implicit matrix).
    pub rejected: u64,
    /// Step trials of the event location.
    pub event_trials: u64,
    /// The most step trials one piece of a tick took.
    pub most_in_a_piece: u32,
}

impl OrificeSteps {
    /// Every step trial.
    pub fn total(&self) -> u64 {
        self.explicit + self.implicit + self.rejected + self.event_trials
    }
}

/// The orifice integrator gave up on a piece of a tick (its step budget ran out).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegrationFailure {
    /// Simulated time where the piece began, s.
    pub at_s: f64,
    /// How far into the piece it got, s.
    pub reached_s: f64,
    /// The piece's length, s.
    pub piece_s: f64,
}

impl std::fmt::Display for IntegrationFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the orifice chambers' integrator took {MAX_STEPS_PER_PIECE} steps in the control \
             period at t = {:.6} s and reached only {:.3e} s of its {:.3e} s: the chambers are \
             stiffer than it resolves at this tolerance ([plant] orifice_proportional_band_pa, \
             orifice_fill_area_m2, orifice_exhaust_area_m2, chamber_dead_volume_m3; [run] \
             integrator_tolerance); the run stopped there",
            self.at_s, self.reached_s, self.piece_s
        )
    }
}

impl std::error::Error for IntegrationFailure {}

/// The gas in the chambers (orifice model only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Gas {
    /// Absolute pressures, Pa.
    pub(crate) pa: [f64; 2],
    /// Net mass that has flowed into each chamber since the start, kg.
    pub(crate) flowed_kg: [f64; 2],
    /// The last accepted step, s (the next segment starts from it).
    step_s: f64,
    /// The implicit steps' proposal, s.
    implicit_step_s: f64,
    /// The integrator's work so far.
    pub(crate) steps: OrificeSteps,
    /// Where it gave up, if it did.
    pub(crate) failure: Option<IntegrationFailure>,
}

impl Default for Gas {
    fn default() -> Self {
        Self {
            pa: [ATMOSPHERE_PA; 2],
            flowed_kg: [0.0; 2],
            step_s: 1e-5,
            implicit_step_s: 1e-5,
            steps: OrificeSteps::default(),
            failure: None,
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

/// The kind of a step: explicit, or implicit with the rate and linearisation at its start.
#[derive(Clone, Copy)]
#[allow(clippy::large_enum_variant)] // a value on the stack, per step: no allocation
enum Kind {
    Explicit,
    Implicit([f64; N], Linearisation),
}

/// The step trial counter of one piece, against [`MAX_STEPS_PER_PIECE`].
struct Budget<'a> {
    steps: &'a mut OrificeSteps,
    used: u32,
}

impl Budget<'_> {
    /// Counts one trial; `false` once the budget is spent.
    fn spend(&mut self) -> bool {
        self.used += 1;
        self.steps.most_in_a_piece = self.steps.most_in_a_piece.max(self.used);
        self.used <= MAX_STEPS_PER_PIECE
    }
}

/// One step of `kind`: the new state and the error estimate (`None`: a singular implicit
/// matrix).
fn trial(
    f: &impl Fn(f64, &[f64; N]) -> [f64; N],
    kind: &Kind,
    t: f64,
    y: &[f64; N],
    h: f64,
) -> Option<([f64; N], [f64; N])> {
    match kind {
        Kind::Explicit => Some(dp_step(f, t, y, h)),
        Kind::Implicit(f0, lin) => crate::orifice_implicit::step(f, t, y, f0, lin, h),
    }
}

/// Integrates `y' = f(t, y)` from `(t0, y0)` to `t_end` or the first event of `g`, starting
/// with the steps `h0` (explicit, implicit); returns the end and the last steps of each kind,
/// or `Err(t)` (how far it got) when the budget runs out.
///
/// Each kind keeps its own step proposal, set by its own error estimates (exponent 1/5 for
/// the fifth-order explicit pair, 1/3 for the implicit one's second-order estimate). A step is
/// implicit where the implicit proposal is the longer one after the explicit one is capped at
/// its stability limit `3 / rho`: so the explicit pair runs where the chambers are not stiff
/// (the defaults' runs take the explicit steps they always took) and the implicit step takes
/// over where stiffness, not accuracy, would hold the explicit one back.
#[allow(clippy::too_many_arguments)]
fn integrate(
    f: &impl Fn(f64, &[f64; N]) -> [f64; N],
    lin: &impl Fn(f64, &[f64; N]) -> Linearisation,
    g: &impl Fn(f64, &[f64; N]) -> [f64; EVENTS],
    (t0, y0): (f64, [f64; N]),
    t_end: f64,
    h0: (f64, f64),
    tol: f64,
    budget: &mut Budget<'_>,
) -> Result<(End, (f64, f64)), f64> {
    let (mut t, mut y) = (t0, y0);
    let mut orientation = g(t, &y).map(sign);
    let mut h = h0.0.clamp(1e-9, 1e-3);
    let mut h_implicit = h0.1.clamp(1e-12, 1e-3);
    let mut last = h;
    let mut tries = 0u32;
    // The linearisation at (t, y), recomputed after each accepted step.
    let mut here = lin(t, &y);
    let mut rho = here.spectral_bound();
    let mut f_here: Option<[f64; N]> = None;
    while t < t_end {
        h = h.min(t_end - t);
        let cap = EXPLICIT_LIMIT / rho;
        let implicit = h_implicit > h.min(cap);
        let (kind, step, exponent) = if implicit {
            h_implicit = h_implicit.min(t_end - t);
            let f0 = *f_here.get_or_insert_with(|| f(t, &y));
            (Kind::Implicit(f0, here), h_implicit, -1.0 / 3.0)
        } else {
            if h > cap {
                // Held back by stability: the implicit step gets another try next.
                h_implicit = 2.0 * cap;
            }
            (Kind::Explicit, h, -0.2)
        };
        if !budget.spend() {
            return Err(t);
        }
        let (y1, norm) = match trial(f, &kind, t, &y, step) {
            Some((y1, err)) => (y1, error_norm(&y1, &err, tol)),
            None => (y, f64::NAN),
        };
        tries += 1;
        let proposal = |norm: f64, low: f64, high: f64| {
            if norm.is_finite() {
                if norm > 0.0 {
                    (0.9 * norm.powf(exponent)).clamp(low, high)
                } else {
                    high
                }
            } else {
                0.1
            }
        };
        if (norm.is_nan() || norm > 1.0) && step > 1e-14 && tries < 1_000_000 {
            budget.steps.rejected += 1;
            let shrink = proposal(norm, 0.1, 0.9);
            if implicit {
                h_implicit *= shrink;
            } else {
                h *= shrink;
            }
            continue;
        }
        let g1 = g(t + step, &y1);
        if (0..EVENTS).any(|i| orientation[i] * g1[i] < 0.0) {
            return locate(f, &kind, g, &orientation, (t, y), step, budget)
                .map(|end| (end, (last, h_implicit)));
        }
        for i in 0..EVENTS {
            if orientation[i] == 0.0 {
                orientation[i] = sign(g1[i]);
            }
        }
        t = if step == t_end - t { t_end } else { t + step };
        y = y1;
        let grow = proposal(norm, 0.2, 5.0);
        if implicit {
            budget.steps.implicit += 1;
            h_implicit *= grow;
        } else {
            budget.steps.explicit += 1;
            last = h;
            h *= grow;
        }
        if t < t_end {
            here = lin(t, &y);
            rho = here.spectral_bound();
            f_here = None;
        }
    }
    Ok((
        End {
            t: t_end,
            y,
            event: None,
        },
        (last, h_implicit),
    ))
}

/// The first event inside the step `h` from `(t, y)`, by bisection on the step length (each
/// trial a fresh step of `kind`); `Err(t)` when the budget runs out.
fn locate(
    f: &impl Fn(f64, &[f64; N]) -> [f64; N],
    kind: &Kind,
    g: &impl Fn(f64, &[f64; N]) -> [f64; EVENTS],
    orientation: &[f64; EVENTS],
    (t, y): (f64, [f64; N]),
    h: f64,
    budget: &mut Budget<'_>,
) -> Result<End, f64> {
    let mut fired = |hh: f64| {
        if !budget.spend() {
            return Err(t);
        }
        budget.steps.event_trials += 1;
        let yy = trial(f, kind, t, &y, hh).map_or(y, |(yy, _)| yy);
        let gg = g(t + hh, &yy);
        Ok(((0..EVENTS).find(|&i| orientation[i] * gg[i] < 0.0), yy))
    };
    let (mut lo, mut hi) = (0.0, h);
    let (mut event, mut y_hi) = fired(h)?;
    while hi - lo > 1e-15 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let (e, yy) = fired(mid)?;
        if e.is_some() {
            (hi, event, y_hi) = (mid, e, yy);
        } else {
            lo = mid;
        }
    }
    Ok(End {
        t: t + hi,
        y: y_hi,
        event,
    })
}

impl Plant {
    /// The orifice model's parameters, if the plant has it.
    pub fn orifice(&self) -> Option<&OrificeParameters> {
        self.parameters.chambers.orifice.as_ref()
    }

    /// The orifice integrator's work so far (zeros without the orifice model).
    pub fn orifice_steps(&self) -> OrificeSteps {
        self.gas.steps
    }

    /// Where the orifice integrator gave up (its step budget spent in one piece of a tick),
    /// if it did: from then on the plant holds its state and the run must end with this error.
    pub fn integration_failure(&self) -> Option<IntegrationFailure> {
        self.gas.failure
    }

    /// The net mass that has flowed into each chamber since the start, kg (orifice model;
    /// zeros otherwise).
    pub fn orifice_mass_flowed_kg(&self) -> [f64; 2] {
        self.gas.flowed_kg
    }

    /// The volume of chamber `i` at `x` and its rate for velocity `v`, m³ and m³/s (0 where
    /// the volume is at its floor, deep in a cushion).
    fn volume_and_rate(&self, i: usize, x: f64, v: f64) -> (f64, f64) {
        let (volume, slope) = self.chamber_volume_and_slope(i, x);
        // (+0 on the floor whatever the sign of `v`.)
        (volume, if slope == 0.0 { 0.0 } else { slope * v })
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
            out[0] = v;
            out[1] = self.orifice_acceleration(drive, s, x, v, y[2], y[3]);
        }
        out
    }

    /// The piston's acceleration sliding in `s` at `(x, v)` with absolute pressures `p1`,
    /// `p2`, m/s².
    fn orifice_acceleration(&self, drive: &Drive, s: f64, x: f64, v: f64, p1: f64, p2: f64) -> f64 {
        let p = &self.parameters;
        let c = p.friction.viscous_ns_per_m(s) + p.damper_ns_per_m;
        let force = self.gas_force_n(p1, p2) - p.spring_force_n
            + self.external_force_n
            + self.end_stop_force_n(x, v)
            - s * (p.friction.coulomb_n(s, x) + drive.clamp_n)
            - c * v;
        force / p.total_mass_kg()
    }

    /// The Jacobian of [`Self::orifice_rate`] and its time derivative at `(t, y)` in `mode`:
    /// analytic in the pressures (the orifice flows' partials) and in the volumes' dependence
    /// on `(x, v)`; the acceleration's own `(x, v)` partials by central differences.
    #[allow(clippy::too_many_arguments)]
    fn orifice_linearisation(
        &self,
        o: &OrificeParameters,
        drive: &Drive,
        mode: Mode,
        tol: f64,
        t: f64,
        y: &[f64; N],
    ) -> Linearisation {
        let mut jac = [[0.0; N]; N];
        let mut f_t = [0.0; N];
        let x = y[0];
        let sliding = match mode {
            Mode::Sliding(s) => Some(s),
            Mode::Stuck => None,
        };
        let v = if sliding.is_some() { y[1] } else { 0.0 };
        let rt = GAS_CONSTANT * TEMPERATURE_K;
        let mut stiffness: f64 = 0.0;
        for i in 0..2 {
            let (volume, rate) = self.volume_and_rate(i, x, v);
            let pilot = drive.pilots[i].eval(t);
            let pressure = y[2 + i];
            let pilot_rate = drive.pilots[i].slope(t);
            // The error's rate: the pilot's less the pressure's (the rate without the flows
            // is the volume change's).
            let heading = pilot_rate + o.alpha_volume * pressure * rate / volume;
            // Within a hundred times the pressure's error tolerance of the set point, the side
            // it heads to.
            let near = 100.0 * tol * (1e3 + pressure.abs());
            let flows = orifice::regulator_flow_partials(
                o,
                (pilot, pressure, drive.supply_pa[i]),
                drive.shut[i],
                (near, heading),
            );
            let w_in = orifice::flow_weight(flows.q_in, o.alpha_in, o.alpha_out);
            let w_out = orifice::flow_weight(flows.q_out, o.alpha_out, o.alpha_in);
            let net_dp = w_in * flows.q_in_dp - w_out * flows.q_out_dp;
            let net_du = w_in * flows.q_in_du - w_out * flows.q_out_du;
            let error = pilot - (pressure - ATMOSPHERE_PA);
            if !drive.shut[i] && error.abs() < o.proportional_band_pa {
                // Inside the band the stiffness is the stiffer orifice's, whichever is open:
                // a step from one side of the set point may end on the other.
                let band_rate = rt / volume
                    * (o.alpha_in * flows.fill_band_slope + o.alpha_out * flows.exhaust_band_slope);
                stiffness = stiffness.max(band_rate);
            }
            let p_rate = orifice::pressure_rate(o, flows.q_in, flows.q_out, pressure, volume, rate);
            let row = 2 + i;
            jac[row][row] = rt / volume * net_dp - o.alpha_volume * rate / volume;
            let floor = 1e-3 * self.parameters.chambers.dead_volume_m3;
            let dv_dx = if volume <= floor {
                0.0
            } else if i == 0 {
                self.bore_area_m2
            } else {
                -self.rod_side_area_m2
            };
            if sliding.is_some() {
                // (At rest the position is constant: its column stays 0.)
                jac[row][0] = -p_rate / volume * dv_dx;
                jac[row][1] = -o.alpha_volume * pressure * dv_dx / volume;
            }
            f_t[row] = rt / volume * net_du * pilot_rate;
            jac[4 + i][row] = flows.q_in_dp - flows.q_out_dp;
            f_t[4 + i] = (flows.q_in_du - flows.q_out_du) * pilot_rate;
        }
        if let Some(s) = sliding {
            let m = self.parameters.total_mass_kg();
            let (p1, p2) = (y[2], y[3]);
            let a = |x: f64, v: f64| self.orifice_acceleration(drive, s, x, v, p1, p2);
            let dx = 1e-9 * (1.0 + x.abs());
            let dv = 1e-7 * (1e-2 + v.abs());
            jac[0][1] = 1.0;
            jac[1][0] = (a(x + dx, v) - a(x - dx, v)) / (2.0 * dx);
            jac[1][1] = (a(x, v + dv) - a(x, v - dv)) / (2.0 * dv);
            jac[1][2] = self.bore_area_m2 / m;
            jac[1][3] = -self.rod_side_area_m2 / m;
        }
        Linearisation {
            jac,
            f_t,
            stiffness,
        }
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
        if self.gas.failure.is_some() {
            // Gave up earlier: hold (the caller reports the failure).
            return;
        }
        let p = self.parameters;
        let mut steps = self.gas.steps;
        let mut budget = Budget {
            steps: &mut steps,
            used: 0,
        };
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
            let linearisation =
                |tt: f64, y: &[f64; N]| self.orifice_linearisation(&o, drive, mode, tol, tt, y);
            let edge = match mode {
                Mode::Sliding(s) => self.edge_ahead(x, s),
                Mode::Stuck => None,
            };
            let stroke = p.rig.stroke_m;
            let (k, cs) = (p.end_stop_stiffness_n_per_m, p.end_stop_damping_ns_per_m);
            let band = o.proportional_band_pa;
            let dead = p.chambers.dead_volume_m3;
            let (a1, a2) = (self.bore_area_m2, self.rod_side_area_m2);
            let events = |tt: f64, y: &[f64; N]| {
                let mut g = [1.0; EVENTS];
                let (x, v) = (y[0], y[1]);
                match mode {
                    Mode::Stuck => {
                        let d = self.rest_drive_n(x, y[2], y[3]);
                        g[0] = statics(1.0, x) - d;
                        g[1] = statics(-1.0, x) + d;
                    }
                    Mode::Sliding(s) => {
                        g[0] = s * v;
                        g[1] = edge.map_or(1.0, |e| s * (e - x));
                        g[2] = crate::slide::cushion_kink((k, cs), stroke, x, v);
                        // The volumes' floors (deep in a cushion).
                        g[7] = dead + a1 * x - 1e-3 * dead;
                        g[8] = dead + a2 * (stroke - x) - 1e-3 * dead;
                    }
                }
                for i in 0..2 {
                    if !drive.shut[i] {
                        let e = drive.pilots[i].eval(tt) - (y[2 + i] - ATMOSPHERE_PA);
                        g[3 + 2 * i] = e - band;
                        g[4 + 2 * i] = e + band;
                    }
                }
                g
            };
            let (end, last) = match integrate(
                &rate,
                &linearisation,
                &events,
                (t, y0),
                h,
                (self.gas.step_s, self.gas.implicit_step_s),
                tol,
                &mut budget,
            ) {
                Ok(done) => done,
                Err(reached) => {
                    self.gas.failure = Some(IntegrationFailure {
                        at_s: start_s,
                        reached_s: reached,
                        piece_s: h,
                    });
                    break;
                }
            };
            if let Some(tick) = self.tick.as_mut() {
                tick.adaptive_segments += 1;
            }
            (self.gas.step_s, self.gas.implicit_step_s) = last;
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
        self.gas.steps = steps;
    }
}

/// The mass of air in chamber volume `v` at absolute pressure `p`, kg (ideal gas at the
/// supply's temperature).
pub fn air_mass_kg(p_abs_pa: f64, volume_m3: f64) -> f64 {
    p_abs_pa * volume_m3 / (GAS_CONSTANT * TEMPERATURE_K)
}
