//! Continuous mode's closed loop with the first-order valves of eq. 3.9 (`valve = "fopdt"`,
//! with or without dead time; without, the realistic rig's valve), the second-order valve of
//! eqs. 3.10 to 3.12 (`valve = "second_order"`) and the valve whose dead time applies on
//! reopening from vent (`valve = "vent_dead_time"`, the calibrated twin's), vented or trapped
//! idle chambers (`idle_chamber = "trapped"`) and orifice chambers (`chamber_model =
//! "orifice"`), integrated by the same ROS34PW2 method as the ideal valve's loop
//! ([`crate::rosenbrock`]) with the valves' states in the state.
//!
//! The state is `y = (x, v, p1, p2)` (m, m/s, Pa, Pa). Each valve regulates its chamber toward
//! the target `u_i = clamp(K w_i(u(t, x, v)), 0, P_max)` with the lag `tau` (thesis eq. 3.9,
//! `t0 = 0`), where `u` is the sliding-mode law on the true state, `w = (max(u, 0) / A1,
//! max(-u, 0) / A2)` the signal chain's split of the force into the chamber pressures (each
//! clipped to the chain's full scale) and `K`, `P_max` the valve's gain and limit; the target
//! is limited before the lag, as in the plant's exact step ([`pneubench_plant::exact`]; the
//! fixed-step valve clips its output instead, the same while `K w` stays in range, as with
//! the unit gain). While sliding in direction `d = ±1`:
//!
//! ```text
//! x'  = v
//! m v' = A1 p1 - A2 p2 - F_spring + F_end(x, v) - d F_c(d, x) - (c_v(d) + c_damper) v
//! p_i' = (u_i(t, x, v) - p_i) / tau
//! ```
//!
//! and while stuck (`v = 0`) `x' = v' = 0` with the same pressure equations at `v = 0`. The
//! piston breaks away when `|D| > max(F_s(push, x), F_c(push, x))`, `D = A1 p1 - A2 p2 -
//! F_spring + F_end(x, 0)` (the pressures are continuous, so the sliding force at `v = 0+` is
//! `|D| - F_c`: with a static friction below the Coulomb one the piston stays stuck).
//!
//! The Jacobian is analytic: the piston rows as for the ideal valve with `dv'/dp1 = A1 / m`,
//! `dv'/dp2 = -A2 / m`, the pressure rows `dp_i'/dx = (du_i/du)(du/dx) / tau` (and the same in
//! `v`) with `du_1/du = K / A1` for `u > 0`, `du_2/du = -K / A2` for `u < 0` in the linear
//! zone (0 where clipped), `dp_i'/dp_i = -1 / tau`; the 4x4 stage matrix `I - gamma h J` is
//! solved by Gaussian elimination with partial pivoting.
//!
//! The events are those of the ideal loop (stop, boundary-layer edges, saturation edges,
//! stroke ends, back-cap zone edge) plus `u = 0`, where the force passes from one chamber to
//! the other (the targets have a kink there, the ideal valve's force `A1 u_1 - A2 u_2 = u`
//! does not), and, while stuck, breakaway (the margin above as an event function, located
//! like the others on every step: the pressures' lag is integrated through the stuck phase,
//! so breakaway is not looked for at the sample points alone). The error weights are those
//! of the ideal loop for `x` and `v` and `tol (|p| + 1e5 Pa)` for the pressures.
//!
//! ## The second-order valve
//!
//! Two lags in cascade per chamber (the plant's [`pneubench_plant::valve`] and exact step):
//! the first stage `q_i' = (u_i - q_i) / tau` toward the same target, the chamber `p_i' =
//! (q_i - p_i) / t0` (`t0` = `valve_dead_time_s`, the second time constant, above zero), both
//! from vented. The state is `y = (x, v, q1, q2, p1, p2)`; the law's derivative enters the
//! `q` rows as it enters the pressure rows above, the `p` rows are `dp_i'/dq_i = 1 / t0`,
//! `dp_i'/dp_i = -1 / t0`; the 6x6 stage matrix is factorised the same way, the first stages'
//! error weights are the pressures'.
//!
//! ## The vent-dead-time valve
//!
//! `valve = "vent_dead_time"` ([`pneubench_plant::valve`], "The valve whose dead time
//! applies only on reopening from vent") on the 4-state loop (the 6-state one with orifice
//! chambers, the valve's output their pilot): each chamber is vented or
//! regulating, a discrete state constant over each step and updated where a step begins.
//! With `D_i` whether the target is a demand (`u_i > P_v`, `P_v` = `valve_vent_pressure_pa`):
//!
//! ```text
//! vented, or regulating under a vent command:  p_i' = -p_i / tau_e
//! regulating under a demand:                   p_i' = (u_i - p_i) / tau
//!                                              tau = tau_f if u_i > p_i, else tau_e
//! ```
//!
//! (`tau_f` = `valve_time_constant_s`, `tau_e` = `valve_exhaust_time_constant_s`; the rate is
//! continuous where `u_i = p_i`, both sides 0 there, so that is no event). The mode changes,
//! in the plant's order: a regulating chamber below `P_v` after a vent command is vented (its
//! pressure only falls under one, so it passed `P_v` on the way); a vented chamber under a
//! demand reopens `t_d` (`valve_dead_time_s`) after the demand began, a breakpoint, and a
//! vent command before then cancels it; both start vented. The demand edges `u_i = P_v` are
//! two more event functions (a step ends just past one, and the next begins with the new
//! demand). With a line delay `t_L > 0` (`valve_line_delay_s`) the target is the law's of
//! `t_L` ago, as with the fopdt valve's dead time below, and its demand edges, located on
//! the accepted steps (and where a step begins with the law's target on the other side of
//! `P_v`: the line's start, a jump at a stop or breakaway), are breakpoints `t_L` later that
//! carry the new demand. The fixed step counts both delays in whole sub-steps and converges
//! to this at first order (`tests/continuous_valve_lag.rs`).
//!
//! ## The trapped idle chamber
//!
//! `idle_chamber = "trapped"` ([`pneubench_plant::trapped`]) behind the fopdt or the vent
//! valve: a chamber whose valve is shut (its target at or below `P_v`, or the vent valve
//! vented and not yet reopened) keeps its air, `(p_i + P_atm) V_i^n` constant, so its row is
//!
//! ```text
//! p_i' = -n (p_i + P_atm) (dV_i/dx) v / V_i,    V_1 = V_0 + A1 x,  V_2 = V_0 + A2 (L - x)
//! ```
//!
//! (0 while stuck; `dV/dx` 0 on the plant's floor of a thousandth of `V_0`), with its
//! Jacobian `-n (dV_i/dx) v / V_i` in `p_i`, `-n (p_i + P_atm) (dV_i/dx) / V_i` in `v` and `n
//! (p_i + P_atm) v (dV_i/dx)^2 / V_i^2` in `x`. Reopened, the chamber is regulated again from
//! the pressure it holds. The shut state is the chamber's demand, with the demand edges as
//! above (for the fopdt valve with a dead time, breakpoints `t0` later); behind the vent valve
//! a trapped chamber below `P_v` is vented, and since its pressure moves with the volume its
//! crossings of `P_v` are two more events. The ideal valve's loop has no chamber states: with
//! a trapped chamber it keeps the fixed step.
//!
//! ## Orifice chambers
//!
//! `chamber_model = "orifice"` ([`pneubench_plant::orifice`], after Richer and Hurmuzlu 2000)
//! behind the fopdt or the vent valve takes the 6-state loop `y = (x, v, u1, u2, p1, p2)`: each
//! valve's output `u_i` (its lag, dead time and modes as above) is the regulator's pilot, and
//! each chamber's gauge pressure follows the orifice flows and its volume (eq. 13 of Richer
//! and Hurmuzlu, `P = p + P_atm`):
//!
//! ```text
//! p_i' = (R T / V_i) (alpha_in q_in - alpha_out q_out) - alpha P_i (dV_i/dx) v / V_i
//! q_in  = A_fill clamp(e / b, 0, 1) q(P_s, P_i)
//! q_out = A_exh clamp(-e / b, 0, 1) q(P_i, P_atm),    e = u_i - p_i
//! ```
//!
//! (both orifices closed while a trapped idle chamber's valve is shut), with the flows'
//! partial derivatives ([`orifice::regulator_flow_partials`]) in the Jacobian: `dp_i'/du_i`,
//! `dp_i'/dp_i`, and the volume's in `x` and `v`. The flow law's kinks (the band's edges, the
//! choked and laminar limits) are not events: the right-hand side is continuous there, and
//! the error control takes them. The ideal and the second-order valves keep the fixed step
//! with orifice chambers.
//!
//! ## Dead time
//!
//! With a dead time `t0 > 0` the target is the law's of `t0` ago, `p_i' = (u_i(t - t0) -
//! p_i) / tau` with `u_i(s) = clamp(K w_i(u(s, x(s), v(s))), 0, P_max)` for `s >= 0` and 0
//! before (the valve's line starts with zero targets, as the plant's does): a delay
//! differential equation whose delayed term is a known function of the past. Every step is
//! at most `t0` long, so the delayed argument of each stage lies in the accepted past, read
//! from the accepted steps' continuous extension (the steps no later stage can reach are
//! dropped). The delayed target does not depend on the state now, so the pressure rows of
//! the Jacobian are `-1 / tau` on the diagonal alone. Its kinks are known in advance, `t0`
//! after their cause, and become breakpoints (steps end there, seeing the left limit): the
//! line's start at `t0`, the reference's kinks, each stop and breakaway (the law's `mu_c
//! sign(v)` jumps there) and each crossing of the law's event functions along the accepted
//! solution (boundary-layer edges, saturation edges, `u = 0`; located on the step's
//! continuous extension by Illinois iteration to 1e-12 s), so with a dead time those are not
//! events of the step itself. The cost grows as `1 / t0` once `t0` is shorter than the steps
//! the tolerance alone would take.

use crate::rosenbrock::{
    ClosedLoop, EVENT_WIDTH_S, crossed, dense, first_crossing, grow, illinois, shrink,
};
use pneubench_core::Trajectory;
use pneubench_core::control::{LawOutput, SlidingModeLaw, sign};
use pneubench_plant::orifice::{self, GAS_CONSTANT, OrificeParameters, TEMPERATURE_K};
use pneubench_plant::trapped::{ATMOSPHERE_PA, IdleChamber};
use pneubench_plant::valve::ValveKind;
use pneubench_plant::{Plant, PlantState};
use std::collections::VecDeque;

/// The absolute floor of state `i`'s error weight: position (m), velocity (m/s), pressures
/// (Pa).
fn floor(i: usize) -> f64 {
    match i {
        0 => 0.01,
        1 => 0.1,
        _ => 1e5,
    }
}
/// Number of event functions: the stop (or breakaway), the law's five, the stroke ends and the
/// back-cap zone's edge, the chambers' two demand edges (`u_i = P_v`) and, for a trapped
/// chamber behind the vent valve, its pressure's two crossings of `P_v`.
const EVENTS: usize = 13;

/// The discrete state of one chamber (module documentation, "The vent-dead-time valve" and
/// "The trapped idle chamber"): constant over each step, updated where a step begins.
#[derive(Debug, Clone, Copy)]
struct ChamberMode {
    /// The vent valve in its vent position (`p' = -p / tau_e`, or trapped) until it reopens
    /// (false for the fopdt valve).
    vented: bool,
    /// Whether the (delayed) target is above `P_v` over the step (a demand, not a vent
    /// command).
    demand: bool,
    /// While vented under a demand: when it reopens, `t_d` after the demand began, s.
    reopen_at: Option<f64>,
}

/// The chambers' discrete states where the valve or the idle chamber has them: the
/// vent-dead-time valve's, a trapped idle chamber's.
#[derive(Debug, Clone)]
struct Modes {
    /// The vent-dead-time valve's `1 / tau_f`, `1 / tau_e`, 1/s (`None`: the fopdt valve).
    vent: Option<(f64, f64)>,
    /// A trapped idle chamber's polytropic index `n` (`None`: the idle chamber vents).
    trapped: Option<f64>,
    /// `P_v`, Pa.
    vent_pa: f64,
    /// `t_d`, s.
    reopen_delay_s: f64,
    chambers: [ChamberMode; 2],
    /// With a line delay: where the delayed target crosses `P_v` ahead (time, chamber, the
    /// demand after it), increasing; each also a breakpoint.
    toggles: VecDeque<(f64, usize, bool)>,
    /// With a line delay: the demand at the end of the accepted past (false before t = 0: the
    /// line starts with zero targets).
    recorded: [bool; 2],
}

impl Modes {
    /// Queues chamber `i`'s demand edge at `at` (with a line delay), after those at or before
    /// it.
    fn toggle(&mut self, at: f64, i: usize, on: bool) {
        let k = self.toggles.partition_point(|&(b, ..)| b <= at);
        self.toggles.insert(k, (at, i, on));
    }
}

/// The right-hand side at one point, its Jacobian and the event functions.
#[derive(Debug, Clone, Copy)]
struct Point<const N: usize> {
    f: [f64; N],
    jac: [[f64; N]; N],
    events: [f64; EVENTS],
    /// The direction of the driving force at rest (±1, 0 when it vanishes).
    push: f64,
}

/// Where the integration stands.
#[derive(Debug, Clone, Copy)]
struct Cursor<const N: usize> {
    t: f64,
    y: [f64; N],
    /// Sliding direction (±1), 0 while stuck.
    d: f64,
    /// The next step's proposed length, s.
    h: f64,
    /// The right-hand side at `(t, y)` in direction `d`.
    p: Option<Point<N>>,
}

/// The last accepted step, for the dense output.
#[derive(Debug, Clone, Copy)]
struct Segment<const N: usize> {
    t0: f64,
    t1: f64,
    y0: [f64; N],
    ks: [[f64; N]; 4],
    d: f64,
}

/// The loop's state at a sample point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagState<const N: usize> {
    /// Time, s.
    pub t_s: f64,
    /// Position (m), velocity (m/s), the second-order valves' first stages or the orifice
    /// regulators' pilots (Pa, `N = 6` only), chamber pressures (Pa).
    pub y: [f64; N],
    /// Sliding direction (±1), or 0 while stuck.
    pub direction: f64,
}

/// The closed loop of continuous mode with first-order valves (`N = 4`: `(x, v, p1, p2)`,
/// with or without dead time, and the vent-dead-time valve), second-order valves or orifice
/// chambers (`N = 6`: `(x, v, q1, q2, p1, p2)`, `q` the first stages or the pilots).
pub struct LagLoop<'a, const N: usize> {
    base: ClosedLoop<'a>,
    /// `1 / tau`, 1/s.
    rate: f64,
    /// The second-order valve's `1 / t0`, 1/s (0 for the other valves).
    second_rate: f64,
    /// The orifice chambers' regulator (`N = 6`: the pilots' and the chambers' pressures),
    /// `None` for chambers at the valves' pressure.
    orifice: Option<OrificeParameters>,
    /// Accepted steps, rejected steps, event iterations, right-hand side evaluations (for
    /// tests and benchmarks).
    pub counts: [u64; 4],
    cursor: Cursor<N>,
    /// The accepted steps whose span the delayed target may still read (the last one only
    /// without dead time), for the dense output.
    history: VecDeque<Segment<N>>,
    /// The valve's dead time `t0`, s (0: none).
    delay_s: f64,
    /// With a dead time: the kinks of the delayed target ahead (the reference's kinks, the
    /// start of the line at `t0`, and each kink of the law's target along the solution, all
    /// `t0` later), increasing.
    pending: VecDeque<f64>,
    /// The chambers' modes: the vent-dead-time valve's or a trapped idle chamber's (with
    /// orifice chambers too), `None` otherwise.
    modes: Option<Modes>,
    sample: LagState<N>,
}

/// The LU factors of the `N x N` `W` by Gaussian elimination with partial pivoting: `U` on and
/// above the diagonal, the multipliers below it, and the rows' order.
fn lu<const N: usize>(mut w: [[f64; N]; N]) -> ([[f64; N]; N], [usize; N]) {
    let mut order: [usize; N] = std::array::from_fn(|i| i);
    for c in 0..N {
        let pivot = (c..N)
            .max_by(|&a, &b| w[a][c].abs().total_cmp(&w[b][c].abs()))
            .unwrap_or(c);
        w.swap(c, pivot);
        order.swap(c, pivot);
        let pivot_row = w[c];
        for row in w.iter_mut().skip(c + 1) {
            let f = row[c] / pivot_row[c];
            row[c] = f;
            if f != 0.0 {
                for (a, b) in row[c + 1..].iter_mut().zip(&pivot_row[c + 1..]) {
                    *a -= f * b;
                }
            }
        }
    }
    (w, order)
}

/// `W k = r` from the factors of [`lu`].
fn lu_solve<const N: usize>(lu: &[[f64; N]; N], order: &[usize; N], r: [f64; N]) -> [f64; N] {
    let mut y: [f64; N] = std::array::from_fn(|i| r[order[i]]);
    for c in 0..N {
        for row in c + 1..N {
            y[row] -= lu[row][c] * y[c];
        }
    }
    let mut out = [0.0; N];
    for c in (0..N).rev() {
        let mut acc = y[c];
        for k in c + 1..N {
            acc -= lu[c][k] * out[k];
        }
        out[c] = acc / lu[c][c];
    }
    out
}

impl<'a, const N: usize> LagLoop<'a, N> {
    /// The loop of a law on a plant with first-order valves (`N = 4`; time constant above
    /// zero, the fopdt valve's dead time if any; a second-order valve with one time constant
    /// zero, the first-order lag of the other; the vent-dead-time valve with both its lags
    /// above zero) or second-order ones (`N = 6`; both
    /// time constants above zero), for a trajectory, from the plant's state (at rest, the
    /// valves vented) at t = 0 with a first step of `h_s`. Panics if `N` does not fit the
    /// valve or the valve has no lag (the ideal valve's loop is [`ClosedLoop`]).
    pub fn new(
        law: SlidingModeLaw,
        trajectory: &'a Trajectory<'a>,
        plant: &'a Plant,
        tolerance: f64,
        h_s: f64,
    ) -> Self {
        let base = ClosedLoop::new(law, trajectory, plant, tolerance);
        let state = plant.state();
        // The first stages (second-order valve) and the pilots (orifice chambers) start
        // where the plant's valves do, vented.
        let mut y = [0.0; N];
        (y[0], y[N - 2], y[N - 1]) = (state.position_m, state.chamber1_pa, state.chamber2_pa);
        let valve = &base.params.valve;
        let orifice = base.params.chambers.orifice;
        assert!(
            N == if six_states(plant.parameters()) { 6 } else { 4 },
            "{N} states for the {:?} valve",
            valve.kind
        );
        assert!(
            orifice.is_none() || valve.kind != ValveKind::SecondOrder,
            "orifice chambers behind the second-order valve take the fixed step"
        );
        let delay_s = match valve.kind {
            ValveKind::Fopdt => valve.dead_time_s.max(0.0),
            ValveKind::VentDeadTime => valve.line_delay_s.max(0.0),
            _ => 0.0,
        };
        let mut pending = VecDeque::new();
        if delay_s > 0.0 {
            pending.push_back(delay_s);
            pending.extend(base.breakpoints.iter().map(|b| b + delay_s));
            pending.make_contiguous().sort_by(f64::total_cmp);
        }
        let is_vent = valve.kind == ValveKind::VentDeadTime;
        let chambers = &base.params.chambers;
        let trapped = chambers.idle == IdleChamber::Trapped;
        let modes = (is_vent || trapped).then(|| {
            assert!(
                !is_vent || valve.exhaust_time_constant_s > 0.0,
                "the vent valve needs both lags"
            );
            let chamber = ChamberMode {
                vented: is_vent,
                demand: false,
                reopen_at: None,
            };
            Modes {
                vent: is_vent.then(|| {
                    (
                        1.0 / valve.time_constant_s,
                        1.0 / valve.exhaust_time_constant_s,
                    )
                }),
                trapped: trapped.then_some(chambers.polytropic_index),
                vent_pa: valve.vent_pressure_pa,
                reopen_delay_s: valve.dead_time_s.max(0.0),
                chambers: [chamber; 2],
                toggles: VecDeque::new(),
                recorded: [false; 2],
            }
        });
        // With two stages the first's lag; a second-order valve with one time constant zero
        // is the first-order lag of the other.
        let lag_s = valve
            .kind
            .first_order_lag_s(valve.time_constant_s, valve.dead_time_s);
        assert!(
            lag_s > 0.0,
            "the {:?} valve has no lag: the ideal loop",
            valve.kind
        );
        Self {
            rate: 1.0 / lag_s,
            second_rate: if N == 6 && orifice.is_none() {
                1.0 / valve.dead_time_s
            } else {
                0.0
            },
            orifice,
            delay_s,
            pending,
            modes,
            history: VecDeque::new(),
            base,
            counts: [0; 4],
            cursor: Cursor {
                t: 0.0,
                y,
                d: 0.0,
                h: h_s,
                p: None,
            },
            sample: LagState {
                t_s: 0.0,
                y,
                direction: 0.0,
            },
        }
    }

    /// The law's output on the true state `(x, v)` at `t` (as [`ClosedLoop::law_output`]).
    pub fn law_output(&self, t: f64, x: f64, v: f64) -> LawOutput {
        self.base.law_output(t, x, v)
    }

    /// The loop's state at the last sample point.
    pub fn state(&self) -> &LagState<N> {
        &self.sample
    }

    /// The plant's state at the last sample point, reached `period_s` after `before`, and
    /// the law's output there.
    pub fn plant_state(&self, before: &PlantState, period_s: f64) -> (PlantState, LawOutput) {
        let s = &self.sample;
        let (x, v, p1, p2) = (s.y[0], s.y[1], s.y[N - 2], s.y[N - 1]);
        let law = self.law_output(s.t_s, x, v);
        let plant = PlantState {
            t_s: s.t_s,
            position_m: x,
            velocity_mps: v,
            acceleration_mps2: (v - before.velocity_mps) / period_s,
            stuck: s.direction == 0.0,
            chamber1_pa: p1,
            chamber2_pa: p2,
            piston_force_n: p1 * self.base.bore_area_m2 - p2 * self.base.rod_area_m2,
            end_stop_force_n: self.base.plant.end_stop_force_at_n(x, v),
            lock_engaged: false,
        };
        (plant, law)
    }

    /// The law's event functions for the force `u` and sliding variable `s`: the boundary
    /// layer's edges, the saturation edges, the chambers' split at `u = 0`.
    fn law_events(&self, u: f64, s: f64) -> [f64; 5] {
        let (sat_fwd, sat_back) = self.base.saturation_n;
        let bl = self.base.law.gains.boundary;
        [s / bl - 1.0, s / bl + 1.0, u - sat_fwd, u - sat_back, u]
    }

    /// The law's output at `t` on the state `y` in direction `d` (0: stuck), with the
    /// velocity conventions of the right-hand side.
    fn law_on(&self, t: f64, y: [f64; N], d: f64) -> LawOutput {
        let v = if d == 0.0 {
            0.0
        } else if y[1] == 0.0 {
            d * f64::MIN_POSITIVE
        } else {
            y[1]
        };
        self.base.law_output(t, y[0], v)
    }

    /// The solution at a past time `s` (at most the start of the step under way) and its
    /// direction, from the accepted steps' dense output; where one step ends and the next
    /// begins, the next one's (the right limit: a stop's or a breakaway's new direction).
    fn past(&self, s: f64) -> ([f64; N], f64) {
        let i = self.history.partition_point(|seg| seg.t1 <= s);
        match self.history.get(i).or(self.history.back()) {
            Some(seg) => {
                let h = seg.t1 - seg.t0;
                let theta = if h > 0.0 {
                    ((s - seg.t0) / h).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                (dense(theta, seg.y0, &seg.ks), seg.d)
            }
            None => (self.cursor.y, self.cursor.d),
        }
    }

    /// The valves' targets `t0` ago (0 before the line has filled: the valves start with a
    /// line of zero targets, as the plant's do), Pa.
    fn delayed_target(&self, t: f64) -> [f64; 2] {
        let s = t - self.delay_s;
        if s < 0.0 {
            return [0.0; 2];
        }
        let (y, d) = self.past(s);
        self.base.pressures(self.law_on(s, y, d).force_n).0
    }

    /// Records an accepted step (with a dead time: the kinks of the law's target along it,
    /// `t0` later, as breakpoints ahead; the steps no delayed argument can reach dropped).
    fn record(&mut self, seg: Segment<N>) {
        if self.delay_s == 0.0 {
            self.history.clear();
            self.history.push_back(seg);
            return;
        }
        while self
            .history
            .front()
            .is_some_and(|f| f.t1 < seg.t0 - self.delay_s)
        {
            self.history.pop_front();
        }
        self.history.push_back(seg);
        let events_at = |this: &Self, theta: f64| {
            let y = dense(theta, seg.y0, &seg.ks);
            let out = this.law_on(seg.t0 + theta * (seg.t1 - seg.t0), y, seg.d);
            let law = this.law_events(out.force_n, out.sliding_variable);
            let edges = this.demand_edges(out.force_n);
            [law[0], law[1], law[2], law[3], law[4], edges[0], edges[1]]
        };
        let (g0, g1) = (events_at(self, 0.0), events_at(self, 1.0));
        let h = seg.t1 - seg.t0;
        let at = seg.t0 + self.delay_s;
        let mut edge = false;
        if let Some(modes) = self.modes.as_mut() {
            // A demand edge where the step begins (the line's start, a jump of the law's
            // target at a stop or breakaway), `t_L` later.
            for i in 0..2 {
                let on = g0[5 + i] > 0.0;
                if on != modes.recorded[i] {
                    modes.toggle(at, i, on);
                    edge = true;
                }
                modes.recorded[i] = g1[5 + i] > 0.0;
            }
        }
        if edge {
            self.push_breakpoint(at);
        }
        // A demand edge is where the demand (`u_i > P_v`) changes, which a target leaving 0
        // with `P_v` 0 does too (the law's events' sign test would not see that one).
        let changed = |i: usize, a: f64, b: f64| {
            if i >= 5 {
                (a > 0.0) != (b > 0.0)
            } else {
                crossed(a, b, 1)
            }
        };
        for i in 0..7 {
            if !changed(i, g0[i], g1[i]) {
                continue;
            }
            // Illinois iteration on the step's fraction.
            let (hi, _, iterations) = illinois(
                (0.0, 1.0),
                (g0[i], g1[i]),
                EVENT_WIDTH_S / h,
                |a, b| changed(i, a, b),
                |mid| (events_at(self, mid)[i], ()),
            );
            self.counts[2] += iterations;
            let at = seg.t0 + hi * h + self.delay_s;
            self.push_breakpoint(at);
            if let Some(modes) = self.modes.as_mut().filter(|_| i >= 5) {
                // A demand edge of chamber `i - 5`, `t_L` later.
                modes.toggle(at, i - 5, g1[i] > 0.0);
            }
        }
    }

    /// The chambers' demand edges for the law's force `u`: `u_i - P_v` for each chamber's
    /// target `u_i` where the chambers have modes (1 otherwise: never crossed).
    fn demand_edges(&self, u: f64) -> [f64; 2] {
        match &self.modes {
            Some(modes) => {
                let target = self.base.pressures(u).0;
                [target[0] - modes.vent_pa, target[1] - modes.vent_pa]
            }
            None => [1.0; 2],
        }
    }

    /// Chamber `i`'s row with the orifice model (module documentation, "Orifice chambers"):
    /// the rate of its gauge pressure `p` for the pilot `u` (gauge), at `(x, v)` (`v` 0 while
    /// stuck), its valve shut or not, and its derivatives in `x`, `v`, `u` and `p`.
    fn orifice_row(
        &self,
        o: &OrificeParameters,
        i: usize,
        (x, v): (f64, f64),
        (u, p): (f64, f64),
        shut: bool,
    ) -> [f64; 5] {
        let (volume, dv_dx) = self.base.plant.chamber_volume_and_slope(i, x);
        let absolute = p + ATMOSPHERE_PA;
        let flows =
            orifice::regulator_flow_partials(o, (u, absolute, o.supply_pa), shut, (0.0, 0.0));
        let (w_in, w_out) = (
            orifice::flow_weight(flows.q_in, o.alpha_in, o.alpha_out),
            orifice::flow_weight(flows.q_out, o.alpha_out, o.alpha_in),
        );
        let gas = GAS_CONSTANT * TEMPERATURE_K / volume;
        let net = w_in * flows.q_in - w_out * flows.q_out;
        let rate = gas * net - o.alpha_volume * absolute * dv_dx * v / volume;
        [
            rate,
            dv_dx / volume * (-gas * net + o.alpha_volume * absolute * dv_dx * v / volume),
            -o.alpha_volume * absolute * dv_dx / volume,
            gas * (w_in * flows.q_in_du - w_out * flows.q_out_du),
            gas * (w_in * flows.q_in_dp - w_out * flows.q_out_dp)
                - o.alpha_volume * dv_dx * v / volume,
        ]
    }

    /// Updates the chambers' modes where a step begins at `t` on `y`, from the demand edges
    /// the step to here ended at (`events`: the right-hand side here, without a line delay or
    /// dead time; the toggles from the accepted past, with one); whether the right-hand side
    /// changed. In order, per chamber of the vent valve: a regulating chamber below `P_v`
    /// after a vent command is vented (under a vent command its pressure only falls, so it
    /// passed `P_v` on the way here; trapped, its crossings are events); a vented one under a
    /// demand reopens `t_d` after the demand began (a breakpoint), and a vent command cancels
    /// that. The demand decides whether a trapped idle chamber's valve is shut.
    fn update_modes(&mut self, t: f64, y: &mut [f64; N], events: &[f64; EVENTS]) -> bool {
        let line = self.delay_s > 0.0;
        let orifice = self.orifice.is_some();
        let ceiling = self.base.params.valve.max_pressure_pa;
        let Some(modes) = self.modes.as_mut() else {
            return false;
        };
        let mut demand = [modes.chambers[0].demand, modes.chambers[1].demand];
        if line {
            while let Some(&(_, i, on)) = modes.toggles.front().filter(|&&(at, ..)| at <= t) {
                demand[i] = on;
                modes.toggles.pop_front();
            }
        } else {
            demand = [events[9] > 0.0, events[10] > 0.0];
        }
        let mut changed = false;
        let vent_valve = modes.vent.is_some();
        for (i, c) in modes.chambers.iter_mut().enumerate() {
            let before = *c;
            // (The valve's output is at least 0: a round-off below it is not a vent.)
            if vent_valve && !c.vented && !c.demand && y[2 + i].max(0.0) < modes.vent_pa {
                c.vented = true;
                c.reopen_at = None;
            }
            c.demand = demand[i];
            if c.vented {
                if !c.demand {
                    c.reopen_at = None;
                } else {
                    let at = *c.reopen_at.get_or_insert(t + modes.reopen_delay_s);
                    if at <= t {
                        (c.vented, c.reopen_at) = (false, None);
                    }
                }
            }
            changed |= (before.vented, before.demand) != (c.vented, c.demand);
            let (was_shut, shut) = (before.vented || !before.demand, c.vented || !c.demand);
            if modes.trapped.is_some() && !orifice && was_shut && !shut {
                // Reopened, the valve regulates from what the trapped air holds, within its
                // range (compressed past its limit, or expanded below atmosphere, the plant's
                // valve clips it to `[0, P_max]` at once).
                y[2 + i] = y[2 + i].clamp(0.0, ceiling);
            }
        }
        changed
    }

    /// A stop or breakaway at `t`: with a dead time, the law's target jumps there (its
    /// `mu_c sign(v)` term), so the delayed target does `t0` later.
    fn push_switch(&mut self, t: f64) {
        if self.delay_s > 0.0 {
            self.push_breakpoint(t + self.delay_s);
        }
    }

    /// A breakpoint of the delayed target ahead, s.
    fn push_breakpoint(&mut self, t: f64) {
        let i = self.pending.partition_point(|&b| b < t);
        if self.pending.get(i) != Some(&t) {
            self.pending.insert(i, t);
        }
    }

    /// The first kink of the right-hand side's time dependence after `t`, if any: the
    /// reference's without dead time, the delayed target's with one.
    fn next_breakpoint(&mut self, t: f64) -> Option<f64> {
        let next = if self.delay_s == 0.0 {
            self.base.next_breakpoint(t)
        } else {
            while self.pending.front().is_some_and(|&b| b <= t) {
                self.pending.pop_front();
            }
            self.pending.front().copied()
        };
        // The vent valve's reopenings ahead.
        let reopen = self.modes.as_ref().and_then(|modes| {
            modes
                .chambers
                .iter()
                .filter_map(|c| c.reopen_at.filter(|&r| r > t))
                .min_by(f64::total_cmp)
        });
        match (next, reopen) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// The right-hand side in direction `d` (0: stuck).
    fn point(&mut self, t: f64, y: [f64; N], d: f64) -> Point<N> {
        self.counts[3] += 1;
        let b = &self.base;
        let p = &b.params;
        let (x, v, p1, p2) = (y[0], y[1], y[N - 2], y[N - 1]);
        // At a move-off (v = 0) the law's `mu_c sign(v)` takes the sliding direction, as the
        // plant's friction does (as for the ideal valve); while stuck the velocity is zero
        // (the law's `mu_c sign(v)` off).
        let v_law = if d == 0.0 {
            0.0
        } else if v == 0.0 {
            d * f64::MIN_POSITIVE
        } else {
            v
        };
        // The targets, their derivatives in `x` and `v`, the law's events.
        let (target, slopes, law_events) = if self.delay_s > 0.0 {
            // The delayed target is a known function of the past: no dependence on the
            // state now, and its kinks are breakpoints, not events.
            (self.delayed_target(t), [[0.0; 2]; 2], [1.0; 5])
        } else {
            let (u, du_dx, du_dv, s) = b.law(t, x, v_law);
            let (target, linear) = b.pressures(u);
            let gain = p.valve.gain;
            let (g1, g2) = match (linear, u > 0.0, u < 0.0) {
                (true, true, _) => (gain / b.bore_area_m2, 0.0),
                (true, _, true) => (0.0, -gain / b.rod_area_m2),
                _ => (0.0, 0.0),
            };
            let slopes = [[g1 * du_dx, g1 * du_dv], [g2 * du_dx, g2 * du_dv]];
            (target, slopes, self.law_events(u, s))
        };
        // The chambers' demand edges (without a line delay or dead time: with one they are
        // breakpoints), and a trapped chamber's crossings of `P_v` behind the vent valve.
        let mut mode_events = [1.0; 4];
        let mut f = [0.0; N];
        let mut jac = [[0.0; N]; N];
        let r2 = self.second_rate;
        // The piston's velocity in the chambers' volume terms (0 while stuck).
        let v_chamber = if d == 0.0 { 0.0 } else { y[1] };
        for i in 0..2 {
            // The stage the target drives (the chamber, the second-order valve's first stage,
            // or the orifice regulator's pilot), and the chamber it feeds.
            let a = 2 + i;
            let mut shut = false;
            match &self.modes {
                None => {
                    let r = self.rate;
                    f[a] = (target[i] - y[a]) * r;
                    (jac[a][0], jac[a][1], jac[a][a]) = (slopes[i][0] * r, slopes[i][1] * r, -r);
                }
                Some(modes) => {
                    if self.delay_s == 0.0 {
                        mode_events[i] = target[i] - modes.vent_pa;
                    }
                    let c = modes.chambers[i];
                    let closed = c.vented || !c.demand;
                    shut = closed && modes.trapped.is_some();
                    if let (Some(n), true) = (modes.trapped, shut && self.orifice.is_none()) {
                        // Trapped: `(p + P_atm) V^n` constant, `p' = -n (p + P_atm) V' / V`
                        // with `V' = (dV/dx) v` (0 while stuck).
                        if modes.vent.is_some() && !c.vented {
                            mode_events[2 + i] = y[a] - modes.vent_pa;
                        }
                        let v = v_chamber;
                        let (volume, dv_dx) = self.base.plant.chamber_volume_and_slope(i, x);
                        let absolute = y[a] + ATMOSPHERE_PA;
                        let k = n * dv_dx / volume;
                        f[a] = -k * absolute * v;
                        (jac[a][0], jac[a][1], jac[a][a]) =
                            (k * dv_dx / volume * absolute * v, -k * absolute, -k * v);
                        continue;
                    }
                    // What it moves toward and how fast: the vent valve vents toward 0 with
                    // `tau_e` while vented or under a vent command, and regulates with `tau_f`
                    // filling and `tau_e` exhausting (the rate is continuous where the target
                    // meets the pressure: both sides give 0 there); the fopdt valve regulates
                    // with its lag.
                    let (goal, r, slope) = match modes.vent {
                        None => (target[i], self.rate, slopes[i]),
                        Some((_, exhaust)) if closed => (0.0, exhaust, [0.0; 2]),
                        Some((fill, _)) if target[i] > y[a] => (target[i], fill, slopes[i]),
                        Some((_, exhaust)) => (target[i], exhaust, slopes[i]),
                    };
                    f[a] = (goal - y[a]) * r;
                    (jac[a][0], jac[a][1], jac[a][a]) = (slope[0] * r, slope[1] * r, -r);
                }
            }
            if N != 6 {
                continue;
            }
            let c = 4 + i;
            match &self.orifice {
                None => {
                    f[c] = (y[a] - y[c]) * r2;
                    (jac[c][a], jac[c][c]) = (r2, -r2);
                }
                Some(o) => {
                    let row = self.orifice_row(o, i, (x, v_chamber), (y[a], y[c]), shut);
                    f[c] = row[0];
                    (jac[c][0], jac[c][1], jac[c][a], jac[c][c]) = (row[1], row[2], row[3], row[4]);
                }
            }
        }
        let pressure_n = p1 * b.bore_area_m2 - p2 * b.rod_area_m2;
        let fr = &p.friction;
        if d == 0.0 {
            let driving = pressure_n - p.spring_force_n + b.plant.end_stop_force_at_n(x, 0.0);
            let push = sign(driving);
            let margin = driving.abs() - fr.static_n(push, x).max(fr.coulomb_n(push, x));
            let mut events = [1.0; EVENTS];
            events[0] = -margin;
            events[1..6].copy_from_slice(&law_events);
            events[9..].copy_from_slice(&mode_events);
            return Point {
                f,
                jac,
                events,
                push,
            };
        }
        let end = b.plant.end_stop_force_at_n(x, v);
        let stroke = p.rig.stroke_m;
        let (k_end, c_end) = if (x < 0.0 || x > stroke) && end != 0.0 {
            (p.end_stop_stiffness_n_per_m, p.end_stop_damping_ns_per_m)
        } else {
            (0.0, 0.0)
        };
        let c = fr.viscous_ns_per_m(d) + p.damper_ns_per_m;
        let zone = fr.back_cap_zone_m;
        let dcoul_dx = if fr.back_cap_extra_n != 0.0 && zone > 0.0 && x > 0.0 && x < zone {
            -fr.back_cap_extra_n / zone
        } else {
            0.0
        };
        let mass = p.total_mass_kg();
        let force = pressure_n - p.spring_force_n + end - d * fr.coulomb_n(d, x) - c * v;
        let mut events = [0.0; EVENTS];
        events[0] = d * v;
        events[1..6].copy_from_slice(&law_events);
        events[6..9].copy_from_slice(&[x, x - stroke, if zone > 0.0 { x - zone } else { 1.0 }]);
        events[9..].copy_from_slice(&mode_events);
        (f[0], f[1]) = (v, force / mass);
        jac[0][1] = 1.0;
        (jac[1][0], jac[1][1]) = ((-k_end - d * dcoul_dx) / mass, (-c_end - c) / mass);
        (jac[1][N - 2], jac[1][N - 1]) = (b.bore_area_m2 / mass, -b.rod_area_m2 / mass);
        Point {
            f,
            jac,
            events,
            push: d,
        }
    }

    /// One ROS34PW2 step of length `h` from `(t, y)` whose right-hand side is `p0`: the new
    /// state, the scaled error norm and the stages.
    fn step(
        &mut self,
        t: f64,
        y: [f64; N],
        p0: &Point<N>,
        h: f64,
        d: f64,
    ) -> ([f64; N], f64, [[f64; N]; 4]) {
        self.step_before(t, y, p0, h, d, f64::INFINITY)
    }

    /// [`Self::step`] with the right-hand side evaluated at no later time than `t_cap` (the
    /// left limit of a breakpoint the step ends at).
    fn step_before(
        &mut self,
        t: f64,
        y: [f64; N],
        p0: &Point<N>,
        h: f64,
        d: f64,
        t_cap: f64,
    ) -> ([f64; N], f64, [[f64; N]; 4]) {
        let gh = pneubench_plant::ros34pw2::GAMMA * h;
        let jac = p0.jac;
        let w: [[f64; N]; N] = std::array::from_fn(|i| {
            std::array::from_fn(|j| f64::from(u8::from(i == j)) - gh * jac[i][j])
        });
        let (lu, order) = lu(w);
        let stage = |fi: [f64; N], g: [f64; N]| {
            let r = std::array::from_fn(|i| {
                h * (fi[i] + (0..N).map(|j| jac[i][j] * g[j]).sum::<f64>())
            });
            lu_solve(&lu, &order, r)
        };
        let (mut out, mut e, mut ks) =
            crate::rosenbrock::ros34pw2_stages(t, y, p0.f, h, stage, |ts, ys| {
                self.point(ts.min(t_cap), ys, d).f
            });
        if d == 0.0 {
            // Stuck: the piston's rows are zero; the elimination's round-off is dropped so
            // that `x` and `v` stay exactly at rest.
            (out[0], out[1], e[0], e[1]) = (y[0], 0.0, 0.0, 0.0);
            for k in &mut ks {
                (k[0], k[1]) = (0.0, 0.0);
            }
        }
        let mut err = 0.0f64;
        for i in 0..N {
            let weight = self.base.tolerance * (out[i].abs().max(y[i].abs()) + floor(i));
            err = err.max((e[i] / weight).abs());
        }
        (out, err, ks)
    }

    /// Advances to the sample point `t_end` (not before the previous one), in at most a
    /// million steps from there (a bound against a runaway, far above need), and returns the
    /// loop's state there.
    pub fn advance_to(&mut self, t_end: f64) -> LagState<N> {
        let mut cur = self.cursor;
        let mut guard = 0u32;
        while cur.t < t_end && guard < 1_000_000 {
            guard += 1;
            self.advance(&mut cur);
        }
        let y = match self.history.back().copied() {
            // Past the sample point: the last step spans it.
            Some(s) if cur.t > t_end && s.t0 <= t_end && t_end <= s.t1 => {
                let h = s.t1 - s.t0;
                let theta = if h > 0.0 { (t_end - s.t0) / h } else { 1.0 };
                (dense(theta, s.y0, &s.ks), s.d)
            }
            _ => (cur.y, cur.d),
        };
        self.cursor = cur;
        self.sample = LagState {
            t_s: t_end,
            y: y.0,
            direction: y.1,
        };
        self.sample
    }

    /// One accepted step (shortened to end at the reference's next kink or just past an
    /// event), or a breakaway at the cursor.
    fn advance(&mut self, cur: &mut Cursor<N>) {
        let (t, mut y, d) = (cur.t, cur.y, cur.d);
        let mut p0 = match cur.p {
            Some(p) => p,
            None => self.point(t, y, d),
        };
        if self.update_modes(t, &mut y, &p0.events) {
            cur.y = y;
            p0 = self.point(t, y, d);
            cur.p = Some(p0);
        }
        if d == 0.0 && p0.events[0] < 0.0 {
            // Stuck with the margin already positive: move off in the push's direction.
            (cur.d, cur.p) = (p0.push, None);
            self.push_switch(t);
            return;
        }
        let proposal = cur.h;
        let limit = self.next_breakpoint(t);
        let mut h = proposal.max(1e-14);
        if self.delay_s > 0.0 {
            // The delayed argument stays in the accepted past.
            h = h.min(self.delay_s);
        }
        let mut clipped = false;
        if let Some(b) = limit.filter(|&b| b - t <= h) {
            h = b - t;
            clipped = true;
        }
        loop {
            // A step ending at a breakpoint sees the right-hand side's left limit there.
            let cap = match limit {
                Some(b) if clipped => b - 4.0 * f64::EPSILON * b.abs(),
                _ => f64::INFINITY,
            };
            let (y1, err, ks) = self.step_before(t, y, &p0, h, d, cap);
            if (err.is_nan() || err > 1.0) && h > 1e-13 {
                self.counts[1] += 1;
                h *= shrink(err);
                clipped = false;
                continue;
            }
            let t1 = if clipped {
                limit.unwrap_or(t + h)
            } else {
                t + h
            };
            // At a kink of the reference, the events are checked on its left limit.
            let t_left = if clipped {
                t1 - 4.0 * f64::EPSILON * t1.abs()
            } else {
                t1
            };
            let p1 = self.point(t_left, y1, d);
            if let Some(first) = first_crossing(&p0.events, &p1.events) {
                let (mut i, mut located) = (first, self.locate(t, y, &p0, h, d, first));
                // A chamber's mode edge crossed before the event located (interpolation can
                // order kinked event functions wrongly, the targets' clamps at `u = 0`):
                // locate that one instead, so that the mode changes where it should.
                for _ in 0..4 {
                    let mut later = p0.events;
                    later[9..].copy_from_slice(&located.2.events[9..]);
                    later[i] = p0.events[i];
                    match first_crossing(&p0.events, &later) {
                        Some(j) => {
                            i = j;
                            located = self.locate(t, y, &p0, located.0, d, j);
                        }
                        None => break,
                    }
                }
                let (h_event, y_event, p_event, ks) = located;
                self.record(Segment {
                    t0: t,
                    t1: t + h_event,
                    y0: y,
                    ks,
                    d,
                });
                (cur.t, cur.y, cur.h, cur.p) = (t + h_event, y_event, h, Some(p_event));
                // Another event located where the stop (or breakaway) is, past it too: the
                // law's `mu_c sign(v)` makes `u` jump where `v` changes sign, so `u = 0` or a
                // saturation edge may be crossed there first by interpolation.
                if i == 0 || p_event.events[0] < 0.0 {
                    self.switch(cur);
                }
                return;
            }
            self.counts[0] += 1;
            let grow = grow(err);
            // A step cut short at a kink keeps the proposal it was cut from.
            let next = if clipped && grow >= 1.0 {
                proposal.max(h * grow)
            } else {
                h * grow
            };
            self.record(Segment {
                t0: t,
                t1,
                y0: y,
                ks,
                d,
            });
            let p = if clipped { self.point(t1, y1, d) } else { p1 };
            (cur.t, cur.y, cur.h, cur.p) = (t1, y1, next.max(1e-9), Some(p));
            return;
        }
    }

    /// A stop (sliding) or a breakaway (stuck) located at the cursor: stuck, or sliding in
    /// the direction of the push.
    fn switch(&mut self, cur: &mut Cursor<N>) {
        self.push_switch(cur.t);
        cur.y[1] = 0.0;
        let rest = self.point(cur.t, cur.y, 0.0);
        if rest.events[0] < 0.0 {
            (cur.d, cur.p) = (rest.push, None);
        } else {
            (cur.d, cur.p) = (0.0, Some(rest));
        }
    }

    /// Illinois iteration on the step length for event `i`, which crosses within `h`: the
    /// shortest step that ends past it (within `EVENT_WIDTH_S`), its end state, the
    /// right-hand side there and its stages.
    fn locate(
        &mut self,
        t: f64,
        y: [f64; N],
        p0: &Point<N>,
        h: f64,
        d: f64,
        i: usize,
    ) -> (f64, [f64; N], Point<N>, [[f64; N]; 4]) {
        let (y_hi, _, k_hi) = self.step(t, y, p0, h, d);
        let p_hi = self.point(t + h, y_hi, d);
        let (hi, last, iterations) = illinois(
            (0.0, h),
            (p0.events[i], p_hi.events[i]),
            EVENT_WIDTH_S,
            |g0, g1| crossed(g0, g1, i),
            |mid| {
                let (ym, _, km) = self.step(t, y, p0, mid, d);
                let pm = self.point(t + mid, ym, d);
                (pm.events[i], (ym, pm, km))
            },
        );
        self.counts[2] += iterations;
        let (y_hi, p_hi, k_hi) = last.unwrap_or((y_hi, p_hi, k_hi));
        self.counts[0] += 1;
        (hi, y_hi, p_hi, k_hi)
    }
}

/// The valve loop of a config: [`LagLoop`] with 4 states (fopdt, vent dead time) or 6 (second
/// order, or orifice chambers).
#[allow(
    clippy::large_enum_variant,
    reason = "one per run, the variants within 15 %"
)]
pub enum ValveLoop<'a> {
    /// The fopdt and vent-dead-time valves: `(x, v, p1, p2)`.
    FirstOrder(LagLoop<'a, 4>),
    /// The second-order valve: `(x, v, q1, q2, p1, p2)`, `q` the first stages; orifice
    /// chambers: `q` the regulators' pilots.
    SecondOrder(LagLoop<'a, 6>),
}

/// Whether the plant takes the 6-state loop: the second-order valve with both time constants
/// above zero (with one of them zero it is the first-order lag of the other), or orifice
/// chambers (a pilot and a chamber each).
fn six_states(plant: &pneubench_plant::PlantParameters) -> bool {
    let valve = &plant.valve;
    plant.chambers.orifice.is_some()
        || (valve.kind == ValveKind::SecondOrder
            && valve.time_constant_s > 0.0
            && valve.dead_time_s > 0.0)
}

impl<'a> ValveLoop<'a> {
    /// The loop for the plant's valve (fopdt, second order or vent dead time), as
    /// [`LagLoop::new`].
    pub fn new(
        law: SlidingModeLaw,
        trajectory: &'a Trajectory<'a>,
        plant: &'a Plant,
        tolerance: f64,
        h_s: f64,
    ) -> Self {
        if six_states(plant.parameters()) {
            Self::SecondOrder(LagLoop::new(law, trajectory, plant, tolerance, h_s))
        } else {
            Self::FirstOrder(LagLoop::new(law, trajectory, plant, tolerance, h_s))
        }
    }

    /// As [`LagLoop::law_output`].
    pub fn law_output(&self, t: f64, x: f64, v: f64) -> LawOutput {
        match self {
            Self::FirstOrder(l) => l.law_output(t, x, v),
            Self::SecondOrder(l) => l.law_output(t, x, v),
        }
    }

    /// As [`LagLoop::advance_to`], without the state.
    pub fn advance_to(&mut self, t_end: f64) {
        match self {
            Self::FirstOrder(l) => {
                l.advance_to(t_end);
            }
            Self::SecondOrder(l) => {
                l.advance_to(t_end);
            }
        }
    }

    /// The position (m) and velocity (m/s) at the last sample point.
    pub fn position_velocity(&self) -> (f64, f64) {
        match self {
            Self::FirstOrder(l) => (l.state().y[0], l.state().y[1]),
            Self::SecondOrder(l) => (l.state().y[0], l.state().y[1]),
        }
    }

    /// As [`LagLoop::plant_state`].
    pub fn plant_state(&self, before: &PlantState, period_s: f64) -> (PlantState, LawOutput) {
        match self {
            Self::FirstOrder(l) => l.plant_state(before, period_s),
            Self::SecondOrder(l) => l.plant_state(before, period_s),
        }
    }

    /// As [`LagLoop::counts`].
    pub fn counts(&self) -> [u64; 4] {
        match self {
            Self::FirstOrder(l) => l.counts,
            Self::SecondOrder(l) => l.counts,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{lu, lu_solve};

    #[test]
    fn lu_solves_a_system_that_needs_pivoting() {
        let w = [
            [0.0, 2.0, 1.0, 0.0],
            [1.0, 0.0, 0.0, 3.0],
            [4.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 5.0, 1.0],
        ];
        let x = [1.0, -2.0, 0.5, 3.0];
        let r = std::array::from_fn(|i| (0..4).map(|j| w[i][j] * x[j]).sum());
        let (factors, order) = lu(w);
        let got = lu_solve(&factors, &order, r);
        for i in 0..4 {
            assert!((got[i] - x[i]).abs() < 1e-14, "{got:?}");
        }
    }
}
