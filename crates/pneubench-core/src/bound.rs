//! The time-optimal bound of a set-point move: the shortest time in which any law could bring
//! the piston from rest to rest at the target, given the largest forces the valves can give,
//! the friction, the valve lag and the dead time (SPEC-NOTES section 4).
//!
//! Model (units SI; the move is taken in its own direction, so `x` grows from 0 to `X`):
//!
//! ```text
//! command u(t) = +F_a for t < t1, then -F_b        (bang-bang, one switch)
//! force   f    = u through the valve's lags         (tau_i f_i' = f_{i-1} - f_i, f_0 = u)
//! motion  m x'' = f + F_k - c x' - F_c              (while moving, x' > 0)
//! start   the piston breaks away once f + F_k > F_s (static friction)
//! end     the first time x' returns to 0 after moving; t1 is chosen so that x there is X
//! bound   T = t_stop + t_0                          (the dead time delays everything)
//! ```
//!
//! `F_a` is the largest push in the direction of motion (full pressure on that chamber, the
//! other vented), `F_b` the largest push against it, `c` the viscous friction (damper
//! included), `F_c` and `F_s` the Coulomb and static friction, `F_k` any constant force along
//! the motion (the constant-force spring, negative when it pulls back). With every force
//! bounded by `F_a` and `F_b` at the valve input, no input reaches `X` with `x' = 0` sooner
//! (the bang-bang switch is the time-optimal control of this monotone system; a third switch to
//! bring the force back within static friction at the end would only add time). It is a lower
//! bound: the band (0.1 mm) is not subtracted and the end force is not required to hold the
//! piston.
//!
//! With the thesis rig (46.8 / 41.4 N, 0.268 kg, 22.8 N s/m, 0.8 N, 0.9 N) and a 30 ms dead
//! time it gives 42.6 / 64.2 / 80.9 ms for the 6.35 / 38.1 / 69.85 mm steps, and 58.0 / 87.2 /
//! 106.4 ms with a 20 ms first-order lag as well: the 42/64/81 and 58/87/106 ms of SPEC-NOTES
//! section 4.
//!
//! The integration is exact for a constant force over each step of [`STEP_S`] (the piston part,
//! as the plant does it) and exact for a held input through each lag; the switch falls on a
//! step boundary: the least number of accelerating steps whose trial stops at or past the
//! target (the stopping point grows with it). It is found by a secant search on the trials'
//! stopping points, from a first guess (the frictionless bang-bang switch delayed by the
//! lags), kept inside a bracket, each trial going on from the accelerating steps that all
//! later trials share: 5 to 7 trials on the thesis rig, where the former doubling and
//! bisection (still the fallback, and the reference it is tested against) took about 20. The
//! least such step is one number whichever trials find it, so both give the same bound bit
//! for bit. Everything is bounded: at most [`MAX_STEPS`] steps a trial, no allocation, no
//! panic.

/// Integration step of the bound, s.
pub const STEP_S: f64 = 1.0e-5;
/// Most steps of one trial (10 s at [`STEP_S`]): a trial that has not stopped by then counts
/// as having gone past the target.
pub const MAX_STEPS: u32 = 1_000_000;

/// What the bound needs to know about the rig, for one direction of motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundModel {
    /// Moving mass m, kg (carriage plus added weights).
    pub mass_kg: f64,
    /// Largest push in the direction of motion F_a, N.
    pub accelerate_force_n: f64,
    /// Largest push against the motion F_b, N.
    pub brake_force_n: f64,
    /// Viscous friction c, N s/m (damper included).
    pub viscous_ns_per_m: f64,
    /// Coulomb friction F_c, N.
    pub coulomb_n: f64,
    /// Static friction F_s, N.
    pub static_n: f64,
    /// Constant force along the motion F_k, N (a spring pulling back is negative).
    pub constant_force_n: f64,
    /// Time constants of the valve's first-order lags, s (0: no lag).
    pub lags_s: [f64; 2],
    /// Pure dead time of the valve, s.
    pub dead_time_s: f64,
}

impl BoundModel {
    /// The bound for a move of `distance_m` (> 0) from rest, s; `None` when the forces cannot
    /// move the piston (`F_a + F_k` not above static friction) or an input is not finite or
    /// negative where it must not be.
    pub fn time_optimal_s(&self, distance_m: f64) -> Option<f64> {
        let values = [
            self.mass_kg,
            self.accelerate_force_n,
            self.brake_force_n,
            self.viscous_ns_per_m,
            self.coulomb_n,
            self.static_n,
            self.lags_s[0],
            self.lags_s[1],
            self.dead_time_s,
        ];
        if values.iter().any(|v| !v.is_finite() || *v < 0.0)
            || !self.constant_force_n.is_finite()
            || !distance_m.is_finite()
            || self.mass_kg <= 0.0
        {
            return None;
        }
        if distance_m <= 0.0 {
            return Some(0.0);
        }
        if self.accelerate_force_n + self.constant_force_n <= self.static_n {
            return None;
        }
        let setup = Setup::new(self);
        let stop_s = match setup.search_interpolating(distance_m) {
            Some(found) => found,
            None => setup.search_bisecting(distance_m),
        };
        stop_s.map(|t| t + self.dead_time_s)
    }

    /// [`Self::time_optimal_s`] by the former search alone (doubling, then bisection on the
    /// switch step): the same value bit for bit, in about twice as many trials. Kept as the
    /// reference the faster search is tested and timed against (`pneubench-bench
    /// bound-ratio`).
    pub fn time_optimal_bisecting_s(&self, distance_m: f64) -> Option<f64> {
        let valid = self.time_optimal_s(distance_m);
        if valid.is_none() || distance_m <= 0.0 {
            return valid;
        }
        Setup::new(self)
            .search_bisecting(distance_m)
            .map(|t| t + self.dead_time_s)
    }
}

mod closed;

/// What a trial with `k` accelerating steps gave, for the interpolating search.
#[derive(Debug, Clone, Copy)]
enum Probe {
    /// Stopped short of the target, at `x` (m).
    Short(f64),
    /// Stopped at or past the target: where and when.
    Reached(f64, f64),
    /// Passed far beyond the target while still moving, or did not stop within
    /// [`MAX_STEPS`]: it reaches, its stop is not known.
    Far,
}

impl Setup<'_> {
    /// The former search, kept as it was: grow k until a trial reaches the target, then bisect
    /// on k. The stop instant of the least k that reaches (`None`: none stops).
    ///
    /// The command switches at a step boundary, so a trial is fixed by the number of
    /// accelerating steps k, and the stopping point grows with k: the bound is the trial of
    /// the least k that reaches the target. Every trial with k >= lo shares the first lo
    /// accelerating steps: they are integrated once (the prefix), and each trial goes on from
    /// there.
    fn search_bisecting(&self, distance_m: f64) -> Option<f64> {
        let mut prefix = State::REST;
        let (mut lo, mut hi) = (0u32, 100u32);
        loop {
            match self.run(prefix, lo, hi, distance_m) {
                Some((x, _)) if x < distance_m => {}
                _ => break,
            }
            prefix = self.accelerate(prefix, lo, hi);
            lo = hi;
            hi = hi.saturating_mul(2);
            if f64::from(hi) * STEP_S > 10.0 {
                return None;
            }
        }
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            match self.run(prefix, lo, mid, distance_m) {
                Some((x, _)) if x < distance_m => {
                    prefix = self.accelerate(prefix, lo, mid);
                    lo = mid;
                }
                _ => hi = mid,
            }
        }
        self.run(prefix, lo, hi, f64::INFINITY).map(|(_, t)| t)
    }

    /// The same least k, found in far fewer trials, or `None` where this search does not
    /// apply (then [`Self::search_bisecting`] runs). It applies when the trial with 100
    /// accelerating steps (the former search's first) moves and stops short of the target:
    /// from there on every trial breaks away at the same step and the stopping point grows
    /// with k, so the least k that reaches is one number, whichever trials find it, and the
    /// bound (the stop instant of that trial, integrated step by step as before) is the same
    /// bit for bit. The trials are chosen by the secant through the last two stopping points
    /// (a smooth function of k), kept inside the bracket, with bisection where a stopping
    /// point is unknown or the secant leaves the bracket, and the neighbour of each probe is
    /// tried next to close the bracket once the secant is within a step.
    fn search_interpolating(&self, distance_m: f64) -> Option<Option<f64>> {
        const FIRST: u32 = 100;
        let far_m = 4.0 * distance_m;
        let limit = (10.0 / STEP_S) as u32;
        // The trial of k from the prefix (`lo` accelerating steps, lo < k), and the state
        // after its k accelerating steps.
        let probe = |prefix: State, lo: u32, k: u32| {
            let (end, kept) = self.run_keeping(prefix, lo, k, far_m);
            let probe = match end {
                Some((x, _)) if x < distance_m => Probe::Short(x),
                Some((x, t)) if x < far_m => Probe::Reached(x, t),
                _ => Probe::Far,
            };
            (
                probe,
                kept.unwrap_or_else(|| self.accelerate(prefix, lo, k)),
            )
        };
        let (Probe::Short(x_first), mut prefix) = probe(State::REST, 0, FIRST) else {
            return None;
        };
        let mut lo = FIRST;
        // The reaching end: the least k known to reach, and its stop (if known).
        let mut hi: Option<(u32, Option<(f64, f64)>)> = None;
        // The last two trials (k, stop) for the secant; the first guess is the frictionless
        // bang-bang switch, delayed by the lags.
        let mut last: [(u32, f64); 2] = [(0, 0.0), (FIRST, x_first)];
        let bang_bang = self.switch_guess_steps(distance_m);
        let closed = self.closed_switch_guess(prefix, lo, distance_m, bang_bang);
        // The closed form is within a step of the answer: its step below is tried first, and
        // the one above next (`close`).
        let mut close_first = closed.is_some();
        let mut guess = Some(closed.map_or(bang_bang, |k| libm::ceil(k) - 1.0));
        loop {
            let hi_k = hi.map(|(k, _)| k);
            if hi_k == Some(lo + 1) {
                break;
            }
            let [(k0, x0), (k1, x1)] = last;
            let guessed = guess.take();
            let secant = match guessed {
                Some(g) => g,
                None if x1 != x0 && k1 != k0 => {
                    f64::from(k1) + (distance_m - x1) * (f64::from(k1) - f64::from(k0)) / (x1 - x0)
                }
                None => f64::NAN,
            };
            let k = match hi_k {
                None => {
                    // No reaching trial yet: the guess, then extrapolate (at most four times
                    // as far as lo), or double lo when the secant says nothing.
                    if lo >= limit {
                        return Some(None);
                    }
                    let cap = if guessed.is_some() {
                        limit
                    } else {
                        lo.saturating_mul(4).min(limit)
                    };
                    if secant.is_finite() && secant > f64::from(lo) {
                        (libm::ceil(secant.min(f64::from(cap))) as u32).clamp(lo + 1, cap)
                    } else {
                        lo.saturating_mul(2).min(cap)
                    }
                }
                Some(h) => {
                    if secant.is_finite() && secant > f64::from(lo) && secant < f64::from(h) {
                        (libm::floor(secant) as u32).clamp(lo + 1, h - 1)
                    } else {
                        lo + (h - lo) / 2
                    }
                }
            };
            // Once the secant moves by under two steps it is within a step of the answer:
            // the neighbour that closes the bracket is tried next.
            let close =
                core::mem::take(&mut close_first) || (f64::from(k) - f64::from(k1)).abs() < 2.0;
            let mut next = Some(k);
            while let Some(k) = next.take() {
                match probe(prefix, lo, k) {
                    (Probe::Short(x), state) => {
                        prefix = state;
                        lo = k;
                        last = [last[1], (k, x)];
                        if close && hi.is_none_or(|(h, _)| k + 1 < h) {
                            next = Some(k + 1);
                        }
                    }
                    (Probe::Reached(x, t), _) => {
                        hi = Some((k, Some((x, t))));
                        last = [last[1], (k, x)];
                        if close && k > lo + 1 {
                            next = Some(k - 1);
                        }
                    }
                    (Probe::Far, _) => hi = Some((k, None)),
                }
            }
        }
        Some(match hi {
            Some((_, Some((_, t)))) => Some(t),
            // The least reaching trial's stop was not followed (it went far): follow it.
            Some((k, None)) => self.run(prefix, lo, k, f64::INFINITY).map(|(_, t)| t),
            None => None,
        })
    }

    /// A first guess of the switch step: the frictionless bang-bang switch
    /// `t1 = sqrt(2 X m F_b / (F_a (F_a + F_b)))`, delayed by the lags (each delays the push
    /// and the braking alike). Only where the search looks first; the result does not depend
    /// on it.
    fn switch_guess_steps(&self, distance_m: f64) -> f64 {
        let m = self.model;
        let (fa, fb) = (
            m.accelerate_force_n + m.constant_force_n - m.coulomb_n,
            m.brake_force_n - m.constant_force_n + m.coulomb_n,
        );
        if !(fa > 0.0 && fb > 0.0) {
            return f64::NAN;
        }
        let t1 = libm::sqrt(2.0 * distance_m * m.mass_kg * fb / (fa * (fa + fb)));
        (t1 + m.lags_s[0] + m.lags_s[1]) / STEP_S
    }
}

/// The integration state of a trial.
#[derive(Debug, Clone, Copy)]
struct State {
    f1: f64,
    f2: f64,
    x: f64,
    v: f64,
    moving: bool,
}

impl State {
    const REST: Self = Self {
        f1: 0.0,
        f2: 0.0,
        x: 0.0,
        v: 0.0,
        moving: false,
    };
}

/// What every step of every trial uses: the model and its per-step constants.
struct Setup<'a> {
    model: &'a BoundModel,
    /// Per-step retention of each lag, exp(-h / tau).
    retain: [f64; 2],
    /// Per-step viscous decay, exp(-c h / m).
    decay: f64,
    /// The viscous rate c / m (0 without viscous friction), 1/s.
    beta: f64,
}

/// What one step did.
enum Step {
    Moved,
    /// Stopped within the step: the place and the instant.
    Stopped(f64, f64),
}

impl<'a> Setup<'a> {
    fn new(model: &'a BoundModel) -> Self {
        let h = STEP_S;
        let retain = |tau: f64| if tau > 0.0 { libm::exp(-h / tau) } else { 0.0 };
        let beta = if model.viscous_ns_per_m > 0.0 {
            model.viscous_ns_per_m / model.mass_kg
        } else {
            0.0
        };
        Self {
            model,
            retain: [retain(model.lags_s[0]), retain(model.lags_s[1])],
            decay: libm::exp(-beta * h),
            beta,
        }
    }

    /// Step `step` (from `t = step h`) under the command `u`: exact for the input held
    /// through each lag, and for the force at the step's start over the piston's step.
    fn step(&self, state: &mut State, step: u32, u: f64) -> Step {
        let h = STEP_S;
        let m = self.model;
        state.f1 = u + (state.f1 - u) * self.retain[0];
        state.f2 = state.f1 + (state.f2 - state.f1) * self.retain[1];
        let push = state.f2 + m.constant_force_n;
        if !state.moving {
            if push <= m.static_n {
                return Step::Moved;
            }
            state.moving = true;
        }
        let net = push - m.coulomb_n;
        let c = m.viscous_ns_per_m;
        let (x, v) = (state.x, state.v);
        let (x_next, v_next) = if c > 0.0 {
            let beta = self.beta;
            let terminal = net / c;
            (
                x + terminal * h + (v - terminal) * (1.0 - self.decay) / beta,
                terminal + (v - terminal) * self.decay,
            )
        } else {
            (
                x + v * h + 0.5 * net / m.mass_kg * h * h,
                v + net / m.mass_kg * h,
            )
        };
        if v_next <= 0.0 {
            // Stopped within this step: interpolate the instant and the place.
            let fraction = if v > v_next { v / (v - v_next) } else { 0.0 };
            return Step::Stopped(
                x + 0.5 * v * fraction * h,
                f64::from(step) * h + fraction * h,
            );
        }
        state.x = x_next;
        state.v = v_next;
        Step::Moved
    }

    /// The state after accelerating steps `from..to`, from `state` after `from` steps. Only
    /// called where a trial with `to` accelerating steps was seen not to stop before then.
    fn accelerate(&self, mut state: State, from: u32, to: u32) -> State {
        for step in from..to {
            let _ = self.step(&mut state, step, self.model.accelerate_force_n);
        }
        state
    }

    /// The trial with `k` accelerating steps, going on from `state` after `from` of them:
    /// where and when the piston stops (`None` if it does not within [`MAX_STEPS`]). A trial
    /// whose piston passes `past_m` while still moving ends there (the position only grows
    /// while moving, so it stops beyond it): the place it returns is then not a stop, only
    /// a place at or past `past_m`.
    fn run(&self, state: State, from: u32, k: u32, past_m: f64) -> Option<(f64, f64)> {
        self.run_keeping(state, from, k, past_m).0
    }

    /// [`Self::run`], and the state after the `k` accelerating steps when the trial got that
    /// far (it is [`Self::accelerate`]'s, the same steps in the same order).
    fn run_keeping(
        &self,
        mut state: State,
        from: u32,
        k: u32,
        past_m: f64,
    ) -> (Option<(f64, f64)>, Option<State>) {
        let mut kept = (from == k).then_some(state);
        for step in from..MAX_STEPS {
            if step == k {
                kept = Some(state);
            }
            let u = if step < k {
                self.model.accelerate_force_n
            } else {
                -self.model.brake_force_n
            };
            if let Step::Stopped(x, t) = self.step(&mut state, step, u) {
                return (Some((x, t)), kept);
            }
            // Braking and still held by static friction: the first lag's force falls toward
            // -F_b from here on, and once it is below the second's, so is the push. The piston
            // never breaks away: the trial stops where it is, short of any target (without
            // this it would count, after MAX_STEPS, as one that reached).
            if step >= k && !state.moving && state.f1 <= state.f2 {
                return (Some((state.x, f64::from(step + 1) * STEP_S)), kept);
            }
            if state.x >= past_m {
                return (Some((state.x, f64::from(step) * STEP_S)), kept);
            }
        }
        (None, kept)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::RigParameters;

    fn thesis(lag_s: f64) -> BoundModel {
        let rig = RigParameters::THESIS;
        BoundModel {
            mass_kg: 0.268,
            accelerate_force_n: rig.max_extend_force_n(),
            brake_force_n: rig.max_retract_force_n(),
            viscous_ns_per_m: 22.8,
            coulomb_n: 0.8,
            static_n: 0.9,
            constant_force_n: 0.0,
            lags_s: [lag_s, 0.0],
            dead_time_s: 0.03,
        }
    }

    /// SPEC-NOTES section 4: about 42/64/81 ms with 30 ms dead time, 58/87/106 ms with a
    /// 20 ms lag added.
    #[test]
    fn reproduces_the_spec_notes_figures() {
        for (lag, expected_ms) in [(0.0, [42.6, 64.2, 80.9]), (0.02, [58.0, 87.2, 106.4])] {
            for (distance, expected) in [0.00635, 0.0381, 0.06985].into_iter().zip(expected_ms) {
                let t = thesis(lag).time_optimal_s(distance).unwrap() * 1000.0;
                assert!(
                    (t - expected).abs() < 0.3,
                    "lag {lag}: {distance} m: {t} ms"
                );
            }
        }
    }

    /// Without friction, lag or dead time and with equal forces the bound is the analytic
    /// bang-bang time `2 sqrt(X m / F)`.
    #[test]
    fn frictionless_bang_bang_is_analytic() {
        let model = BoundModel {
            mass_kg: 0.5,
            accelerate_force_n: 10.0,
            brake_force_n: 10.0,
            viscous_ns_per_m: 0.0,
            coulomb_n: 0.0,
            static_n: 0.0,
            constant_force_n: 0.0,
            lags_s: [0.0, 0.0],
            dead_time_s: 0.0,
        };
        let t = model.time_optimal_s(0.04).unwrap();
        let analytic = 2.0 * libm::sqrt(0.04 * 0.5 / 10.0);
        assert!((t - analytic).abs() < 2.0 * STEP_S, "{t} vs {analytic}");
    }

    /// The interpolating search finds the same bound as the former bisection, bit for bit,
    /// over a grid of rigs (mass, lags, friction, spring, forces) and moves, and it applies
    /// (does not fall back) on the thesis rig's moves.
    #[test]
    fn the_interpolating_search_is_the_bisection_bit_for_bit() {
        let mut applied = 0;
        let mut cases = 0;
        let mut thesis_cases = 0;
        for mass in [0.268, 1.268] {
            for lags in [[0.0, 0.0], [0.02, 0.0], [0.02, 0.03]] {
                for (viscous, coulomb, static_n) in
                    [(22.8, 0.8, 0.9), (0.0, 0.0, 0.0), (5.0, 3.0, 6.0)]
                {
                    for spring in [0.0, -8.0, 4.0] {
                        for distance in [1e-4, 0.00635, 0.0381, 0.06985] {
                            let mut model = thesis(lags[0]);
                            model.mass_kg = mass;
                            model.lags_s = lags;
                            model.viscous_ns_per_m = viscous;
                            model.coulomb_n = coulomb;
                            model.static_n = static_n;
                            model.constant_force_n = spring;
                            let setup = Setup::new(&model);
                            let old = setup.search_bisecting(distance);
                            let new = setup.search_interpolating(distance);
                            cases += 1;
                            if new.is_some() {
                                applied += 1;
                            }
                            // The thesis rig (ideal or 20 ms valve) on the thesis's moves: the
                            // fast search applies.
                            if mass == 0.268
                                && lags[1] == 0.0
                                && lags[0] <= 0.02
                                && viscous == 22.8
                                && spring == 0.0
                                && distance > 1e-3
                            {
                                thesis_cases += 1;
                                assert!(new.is_some(), "{model:?} over {distance} m");
                            }
                            let new = new.unwrap_or_else(|| setup.search_bisecting(distance));
                            assert_eq!(
                                new.map(f64::to_bits),
                                old.map(f64::to_bits),
                                "{model:?} over {distance} m: {new:?} vs {old:?}"
                            );
                        }
                    }
                }
            }
        }
        assert_eq!(thesis_cases, 6);
        // It does not apply where 1 ms of full push does not break the piston away (the
        // second-order valve here) or already reaches the target (the 0.1 mm move).
        assert!(applied * 2 >= cases, "applied {applied} of {cases}");
    }

    #[test]
    fn slow_valves_have_a_bound() {
        // A lag of 0.1 to 0.2 s: the first trials end before the piston breaks away. They
        // are short of the target, not past it, and the bound is found (it once was `None`).
        let mut last = 0.0;
        for lag in [0.05, 0.1, 0.2] {
            for lags in [[lag, 0.0], [lag, lag / 2.0]] {
                let model = BoundModel {
                    lags_s: lags,
                    ..thesis(0.0)
                };
                let t = model
                    .time_optimal_s(0.0381)
                    .expect("a slow valve still moves");
                assert_eq!(Some(t), model.time_optimal_bisecting_s(0.0381), "{lags:?}");
                assert!(t > thesis(0.0).time_optimal_s(0.0381).unwrap(), "{t}");
                if lags[1] == 0.0 {
                    assert!(t > last, "a slower valve, a later bound");
                    last = t;
                }
            }
        }
    }

    #[test]
    fn heavier_slower_and_impossible_cases() {
        let light = thesis(0.02).time_optimal_s(0.0381).unwrap();
        let mut heavy = thesis(0.02);
        heavy.mass_kg += 1.0;
        assert!(heavy.time_optimal_s(0.0381).unwrap() > light);
        let mut weak = thesis(0.02);
        weak.accelerate_force_n = 0.5;
        assert_eq!(weak.time_optimal_s(0.0381), None);
        assert_eq!(thesis(0.02).time_optimal_s(0.0), Some(0.0));
        let mut bad = thesis(0.02);
        bad.mass_kg = f64::NAN;
        assert_eq!(bad.time_optimal_s(0.0381), None);
    }
}
