//! An on-line estimate of the valve's dead time from the commands and the chamber pressures
//! (the predicting schemes', not in the thesis), so that a predictor built for 30 ms does not
//! brake 10 ms early or late on a valve whose dead time is 20 or 40 ms.
//!
//! The predictor ([`crate::predictor`]) rolls its model over the commands of one dead time.
//! Where the valve's dead time is longer than the model's, the braking the law computes
//! arrives late: at 0.3 m/s, 10 ms late is 3 mm of travel unbraked, and the move overshoots
//! by up to 1.5 mm (README "Move profile, mass estimate, measured force"). The board reads the
//! valve's output every period: the pressure force `F = A_1 p_1 - A_2 p_2` of the chamber
//! sensors (eq. 3.2).
//!
//! **Estimate** (period `T`, the law's valve lag `tau`, `rho = exp(-T / tau)`; SI). For every
//! candidate dead time `d` of `d_min ..= d_max` periods the estimator runs the law's valve model
//! (eq. 3.9 after a dead time, as the predictor's) on the commands the board sent, and sums the
//! squared error of its force against the measured one, with forgetting `lambda` per period:
//!
//! ```text
//! f_d,k+1 = u_{k-d} + (f_d,k - u_{k-d}) rho          (after the command u_k is sent)
//! J_d    <- lambda J_d + (F_k - f_d,k)^2              (each tick, F_k read before u_k)
//! d*     =  argmin_d J_d                               (the current d^ kept on a tie)
//! d^     <- d^ + sign(d* - d^)                         (one period a tick toward it)
//! ```
//!
//! While the commands are steady every candidate's model force is the same and so is every
//! cost's increment: the estimate moves only when the commands change, which is when the
//! measured force tells dead times apart. It starts at the predictor's own dead time. Sensor
//! noise adds the same to every cost where the candidates agree and a spread where they do
//! not; a step of the command shows the dead time within a period or two of its arrival.
//!
//! **One period a tick.** The estimate follows the least cost by at most one period a tick:
//! a valve's dead time does not jump, and the first ticks of a move are little evidence. On the
//! orifice chambers of Richer and Hurmuzlu (README "Candidate plant models"), which fill far
//! slower than the law's lag, the force had hardly risen a few ticks into a move, and the
//! least cost went from 0 to 24 periods on the first tick that told the candidates apart and
//! on to 52 within twenty; an estimate that took it made the predictor count that many more
//! ticks of push as still on the way, and the law braked the piston back into the
//! stroke-limit fault (the control campaign's `orifice_vent_known_robust`, 4 of its 12 steps).
//! Followed one period a tick, the estimate reached 10, the least cost fell back to 0 once the
//! force rose, and all 12 steps settle; the drawn rigs of `examples/dead_time_recipe.toml` keep
//! their yields within 3 % (README "A robust recipe"). Slower still (one period every 5 or 10
//! ticks) held the 5 m lines back, whose long pneumatic delay the estimate must reach within a
//! move (their 38.1 mm yield fell from 97 % to 75 and 43 %).
//!
//! **Reopening from vent** is not the loop's dead time: a valve whose chamber was vented waits
//! before it regulates again (the vent candidate's `valve_vent_dead_time`, 30 ms on the
//! calibrated rig), after which it follows with its lag alone. While a chamber commanded above
//! the vent level [`DeadTimeEstimate::vent_pa`] (the supervisor's `valve_vent_pressure_pa`)
//! reads at or below it, no cost accrues and every candidate's force restarts from the measured
//! one. Without this, the first reopening of a run passed for a 30 ms dead time on the vent rig,
//! whose loop has none once both chambers are biased, and short steps stuck outside the band.
//! Up to [`MAX_CANDIDATES`] candidates, no allocation; non-finite inputs are skipped.

/// The most candidate dead times, periods (`d_max - d_min + 1`).
pub const MAX_CANDIDATES: usize = 64;

/// The longest dead time a candidate may have, periods (the predictor's queue).
pub const MAX_TICKS: usize = crate::predictor::MAX_DELAY_TICKS - 1;

/// Default longest candidate dead time, s (the config's `dead_time_estimate_max_s`).
pub const DEFAULT_MAX_S: f64 = 0.06;

/// Default memory of the costs (`T / (1 - lambda)`), s.
pub const DEFAULT_MEMORY_S: f64 = 0.5;

const HISTORY: usize = crate::predictor::MAX_DELAY_TICKS;

/// Why a range of candidate dead times does not fit ([`DeadTimeEstimate::range_error`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RangeError {
    /// The longest is more than [`MAX_TICKS`] periods (it is, rounded).
    TooLong {
        /// The longest, periods.
        ticks: f64,
    },
    /// The longest is more than [`MAX_CANDIDATES`] - 1 periods above the shortest.
    TooWide {
        /// Longest less shortest, periods.
        span: f64,
    },
}

/// The estimator's settings and state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadTimeEstimate {
    /// Whether the predictor uses the estimate (default false: its configured dead time).
    pub enabled: bool,
    /// Shortest candidate, periods.
    pub min_ticks: usize,
    /// Longest candidate, periods (at most [`MAX_TICKS`], and `min_ticks + MAX_CANDIDATES - 1`).
    pub max_ticks: usize,
    /// Forgetting factor per period (0 to 1).
    pub forgetting: f64,
    commands: [f64; HISTORY],
    head: usize,
    forces: [f64; MAX_CANDIDATES],
    costs: [f64; MAX_CANDIDATES],
    best: Option<usize>,
    /// The vent level, Pa gauge: a chamber commanded above it that reads at or below it is
    /// reopening from vent (module documentation).
    pub vent_pa: f64,
    commanded_pa: [f64; 2],
}

impl Default for DeadTimeEstimate {
    fn default() -> Self {
        Self::new(false, 0, 0, 1.0)
    }
}

impl DeadTimeEstimate {
    /// An estimator (state empty) over `min_ticks ..= max_ticks`, clamped to [`MAX_TICKS`] and
    /// [`MAX_CANDIDATES`] candidates (a range given the wrong way round is swapped); the
    /// forgetting factor clamped to 0 to 1.
    pub fn new(enabled: bool, min_ticks: usize, max_ticks: usize, forgetting: f64) -> Self {
        let (lo, hi) = if min_ticks <= max_ticks {
            (min_ticks, max_ticks)
        } else {
            (max_ticks, min_ticks)
        };
        let lo = lo.min(MAX_TICKS);
        let hi = hi.min(MAX_TICKS).min(lo + MAX_CANDIDATES - 1);
        Self {
            enabled,
            min_ticks: lo,
            max_ticks: hi,
            forgetting: if forgetting.is_finite() {
                forgetting.clamp(0.0, 1.0)
            } else {
                1.0
            },
            commands: [0.0; HISTORY],
            head: 0,
            forces: [0.0; MAX_CANDIDATES],
            costs: [0.0; MAX_CANDIDATES],
            best: None,
            vent_pa: 0.0,
            commanded_pa: [0.0; 2],
        }
    }

    /// The settings of a config: the range and the memory in seconds at a period.
    pub fn from_times(enabled: bool, min_s: f64, max_s: f64, memory_s: f64, period_s: f64) -> Self {
        let ticks = |s: f64| Self::ticks_of(s, period_s).min(MAX_TICKS as f64) as usize;
        Self::new(
            enabled,
            ticks(min_s),
            ticks(max_s),
            crate::mass_estimate::forgetting_of(memory_s, period_s),
        )
    }

    /// The same settings at another control period (the range and the memory kept in
    /// seconds, the vent level kept), its state empty.
    pub fn at_period(&self, from_s: f64, to_s: f64) -> Self {
        Self {
            vent_pa: self.vent_pa,
            ..Self::from_times(
                self.enabled,
                self.min_ticks as f64 * from_s,
                self.max_ticks as f64 * from_s,
                self.memory_s(from_s),
                to_s,
            )
        }
    }

    /// The memory of the costs at a period, s (infinite where nothing is forgotten).
    pub fn memory_s(&self, period_s: f64) -> f64 {
        crate::mass_estimate::memory_of(self.forgetting, period_s)
    }

    /// What a range of `min_s ..= max_s` at a period is outside of, once rounded to periods
    /// ([`DeadTimeEstimate::ticks_of`]): `None` where it fits. The one rule of the config and
    /// the board.
    pub fn range_error(min_s: f64, max_s: f64, period_s: f64) -> Option<RangeError> {
        let (lo, hi) = (
            Self::ticks_of(min_s, period_s),
            Self::ticks_of(max_s, period_s),
        );
        if hi > MAX_TICKS as f64 {
            Some(RangeError::TooLong { ticks: hi })
        } else if hi - lo + 1.0 > MAX_CANDIDATES as f64 {
            Some(RangeError::TooWide { span: hi - lo })
        } else {
            None
        }
    }

    /// A dead time of `s` seconds in periods of `period_s`, rounded to the nearest and not
    /// clamped (what [`DeadTimeEstimate::from_times`] clamps to [`MAX_TICKS`]; a board checks
    /// a range against the limits with it): 0 for a time or a period that is not positive and
    /// finite.
    pub fn ticks_of(s: f64, period_s: f64) -> f64 {
        if period_s > 0.0 && s.is_finite() && s > 0.0 {
            libm::round(s / period_s)
        } else {
            0.0
        }
    }

    /// Forgets every sample (the settings stay).
    pub fn reset(&mut self) {
        *self = Self {
            vent_pa: self.vent_pa,
            ..Self::new(
                self.enabled,
                self.min_ticks,
                self.max_ticks,
                self.forgetting,
            )
        };
    }

    /// The dead time the predictor should use, periods: `None` until the estimator is enabled
    /// and has told the candidates apart (the predictor's own until then).
    pub fn ticks(&self) -> Option<usize> {
        if self.enabled { self.best } else { None }
    }

    /// Each tick, before the command: the measured pressure force `force_n`, N, the chamber
    /// pressures `pressures_pa` (Pa gauge) and the dead time in use, periods (the
    /// tie-breaker).
    pub fn measure(&mut self, force_n: f64, pressures_pa: [f64; 2], current_ticks: usize) {
        if !self.enabled || !force_n.is_finite() {
            return;
        }
        let n = self.max_ticks - self.min_ticks + 1;
        let reopening = self
            .commanded_pa
            .iter()
            .zip(pressures_pa)
            .any(|(&cmd, p)| cmd > self.vent_pa && p <= self.vent_pa);
        if reopening {
            for f in self.forces.iter_mut().take(n) {
                *f = force_n;
            }
            return;
        }
        for (f, cost) in self.forces.iter().zip(self.costs.iter_mut()).take(n) {
            let e = force_n - f;
            *cost = self.forgetting * *cost + e * e;
        }
        // The current candidate holds unless another's cost is strictly lower.
        let current = self.best.unwrap_or(current_ticks);
        let (mut best, mut best_cost) = match current.checked_sub(self.min_ticks) {
            Some(j) if j < n => (current, self.costs[j]),
            _ => (current, f64::INFINITY),
        };
        for (j, &cost) in self.costs.iter().take(n).enumerate() {
            if cost < best_cost {
                best = self.min_ticks + j;
                best_cost = cost;
            }
        }
        // One period a tick toward the least cost: a valve's dead time does not jump, and a
        // jump on the evidence of a few ticks is what threw the orifice chambers back.
        let best = match best.cmp(&current) {
            core::cmp::Ordering::Greater => current + 1,
            core::cmp::Ordering::Less => current - 1,
            core::cmp::Ordering::Equal => current,
        };
        if best != current || self.best.is_some() {
            self.best = Some(best);
        }
    }

    /// After the command: the force `force_n` the board commanded this tick, N, its chamber
    /// pressures `commanded_pa` (Pa gauge), and the valve lag's `rho = exp(-T / tau)` of the
    /// law's model (0 without a lag).
    pub fn command(&mut self, force_n: f64, commanded_pa: [f64; 2], rho: f64) {
        if !self.enabled {
            return;
        }
        self.commanded_pa = commanded_pa;
        let u = if force_n.is_finite() { force_n } else { 0.0 };
        self.head = (self.head + 1) % HISTORY;
        self.commands[self.head] = u;
        let n = self.max_ticks - self.min_ticks + 1;
        for (j, f) in self.forces.iter_mut().take(n).enumerate() {
            let d = self.min_ticks + j;
            let acting = self.commands[(self.head + HISTORY - d) % HISTORY];
            *f = acting + (*f - acting) * rho;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A valve of 20 ms lag and 37 ms dead time, commanded in steps: the estimate over 20 to
    /// 40 ms finds 37 once the first step has arrived, with 0.1 N of measurement noise; before
    /// it, and while the command is steady, it keeps the predictor's.
    #[test]
    fn a_step_shows_the_dead_time() {
        let (t, tau, true_d) = (1e-3, 0.02, 37usize);
        let rho = libm::exp(-t / tau);
        let mut e = DeadTimeEstimate::from_times(true, 0.02, 0.04, 1.0, t);
        assert_eq!((e.min_ticks, e.max_ticks), (20, 40));
        let mut sent = [0.0; 400];
        let mut valve = 0.0;
        let mut rng = crate::rng::PortableRng::seed_from_u64(7);
        for k in 0..400 {
            // Noise of +-0.1 N on the reading.
            let noise = 0.2 * (rng.next_f64() - 0.5);
            e.measure(valve + noise, [1e5, 1e5], 30);
            if k < 100 {
                assert_eq!(e.ticks(), None, "moved at {k} on a steady command");
            }
            let u = if k < 100 {
                0.0
            } else if k < 250 {
                10.0
            } else {
                -5.0
            };
            sent[k] = u;
            e.command(u, [1e5, 1e5], rho);
            let acting = if k >= true_d { sent[k - true_d] } else { 0.0 };
            valve = acting + (valve - acting) * rho;
        }
        assert_eq!(e.ticks(), Some(true_d));
        let mut off = e;
        off.enabled = false;
        assert_eq!(off.ticks(), None);
        e.reset();
        assert_eq!(e.ticks(), None);
    }

    /// A chamber that reopens from vent 30 ms into a push ramped up from the first tick and
    /// then fills far slower than the law's lag (a force rising at 0.3 s where the model has
    /// 20 ms, no dead time), as the orifice chambers do: the least cost leaps across the
    /// candidates, and the estimate follows it one period a tick.
    #[test]
    fn the_estimate_moves_one_period_a_tick() {
        let (t, tau) = (1e-3, 0.02);
        let rho = libm::exp(-t / tau);
        let slow = libm::exp(-t / 0.3);
        let mut e = DeadTimeEstimate::from_times(true, 0.0, 0.06, 0.5, t);
        e.vent_pa = 2000.0;
        let n = e.max_ticks - e.min_ticks + 1;
        let (mut force, mut last, mut leap) = (0.0, 0, 0);
        for k in 0..120usize {
            let reading_pa = if k < 30 { 0.0 } else { 1e5 };
            e.measure(force, [reading_pa, 0.0], 0);
            // The least cost (the first of the lowest), as the estimate would have jumped to.
            let least = (0..n).fold(0, |b, j| if e.costs[j] < e.costs[b] { j } else { b });
            let now = e.ticks().unwrap_or(0);
            assert!(now.abs_diff(last) <= 1, "moved from {last} to {now} at {k}");
            leap = leap.max(least.abs_diff(last));
            last = now;
            let u = 3.0 * k as f64;
            e.command(u, [1e5, 0.0], rho);
            if k >= 30 {
                force = u + (force - u) * slow;
            }
        }
        assert!(leap > 10, "the least cost never leapt ({leap})");
        assert!(last > 0);
    }

    /// A valve without dead time that reopens from vent 30 ms after the first command (the
    /// vent candidate's dead time): while the commanded chamber reads vented nothing is
    /// learnt, and the steps after show no dead time, where the predictor was told 30 ms.
    /// Without the gate (a vent level below every reading) the reopening passes for a dead
    /// time.
    #[test]
    fn a_reopening_from_vent_is_not_a_dead_time() {
        let (t, tau) = (1e-3, 0.02);
        let rho = libm::exp(-t / tau);
        let run = |vent_pa: f64| {
            let mut e = DeadTimeEstimate::from_times(true, 0.0, 0.04, 0.5, t);
            e.vent_pa = vent_pa;
            let (mut valve, mut pressure) = (0.0, 0.0);
            for k in 0..300usize {
                e.measure(valve, [pressure, 0.0], 30);
                // Forces 1e-4 N/Pa of chamber 1 (a bias of 1e5 Pa, then steps about it).
                let u = if k < 150 { 10.0 } else { 14.0 };
                e.command(u, [u * 1e4, 0.0], rho);
                if k >= 30 {
                    valve = u + (valve - u) * rho;
                }
                pressure = valve * 1e4;
            }
            e.ticks()
        };
        assert_eq!(run(2000.0), Some(0));
        assert_ne!(run(-1.0), Some(0));
    }

    /// Ranges out of order or too wide are clamped; non-finite readings are skipped.
    #[test]
    fn limits_and_bad_inputs() {
        let e = DeadTimeEstimate::new(true, 500, 3, 2.0);
        assert_eq!((e.min_ticks, e.max_ticks), (3, 3 + MAX_CANDIDATES - 1));
        assert_eq!(e.forgetting, 1.0);
        let mut e = DeadTimeEstimate::new(true, 0, 10, 0.99);
        e.measure(f64::NAN, [0.0; 2], 5);
        e.command(f64::INFINITY, [0.0; 2], 0.9);
        assert_eq!(e.ticks(), None);
        assert!(e.forces.iter().all(|f| f.is_finite()));
    }
}
