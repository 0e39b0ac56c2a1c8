//! An on-line estimate of the moving mass from the chamber pressures and the encoder (the
//! discrete-time scheme's, not in the thesis), so that a load the law was not told of does not
//! leave it braking a heavier piston with the force of a lighter one.
//!
//! A law that believes the bare piston (0.268 kg) and moves 1.268 kg commands 4.7 times too
//! little force for every acceleration it asks for. Its surface then does not hold, and on a
//! fast move it overshoots by millimetres (README "Move profile, mass estimate, measured
//! force"). The board measures both sides of Newton's law every period: the pressure force
//! `F_p = A_1 p_1 - A_2 p_2` (eq. 3.2, from the pressure sensors, so the valve's lag and dead
//! time are in it) and the position.
//!
//! **Regression** (period `T`, window `W` periods, `k` the newest tick; SI). Over two adjacent
//! windows the second difference of the position is the acceleration weighted by a triangle:
//!
//! ```text
//! phi_k = x_k - 2 x_{k-W} + x_{k-2W} = T^2 sum_{j=k-2W}^{k-1} c_j a_j,
//! c_j = W - |j - (k - W) + 1/2|          (sum c_j = W^2; exact for a constant a)
//! y_k  = T^2 sum_j c_j F_j - c T sum_j c_j (x_{j+1} - x_j)   = m phi_k
//! F_j  = (G_j + G_{j+1}) / 2,   G_j = F_p,j - mu_c sign(v_j)
//! ```
//!
//! The period's force is the mean of its two ends' (the pressures are sampled at the ticks and
//! change between them: a force rising 25 N in a 20 ms lag read at the period's start alone
//! makes the mass 2.5 % light).
//! with the law's viscous friction `c` (its work over each period from the travel, so no
//! velocity estimate enters it) and Coulomb friction `mu_c` against the velocity estimate's
//! sign `v_j`. Only windows
//! in which the piston moved one way on every tick are used (static friction at rest, or a
//! breakaway, is not the Coulomb friction of the model). Recursive least squares with
//! forgetting `lambda` per period, from the prior of the law's model mass with weight `phi_0^2`:
//!
//! ```text
//! P <- lambda P + phi^2,   Q <- lambda Q + phi y,   m_hat = Q / P    (clamped)
//! ```
//!
//! **Accuracy.** A count of 12.7 um is the error of `phi` (three positions, at most about two
//! counts); on a 20 m/s^2 move with a 10 ms window `phi` is 2 mm, so one move gives the mass to
//! about 1 %. The friction the law assumes enters as its error over the force the move takes.
//! The estimate is clamped to `[MIN_RATIO, MAX_RATIO]` times the model mass.
//!
//! **Friction** ([`MassEstimate::friction`], `friction_estimate = true`). A Coulomb friction
//! 40 % below the model's leaves the law braking with 0.3 N too little, and the move overshoots
//! by up to 1.6 mm; 20 % above it, the piston stops short and stays there; a viscous friction
//! 40 % off is 2.7 N at 0.3 m/s (README "A robust recipe"). The same windows then also estimate
//! the corrections `delta_c` of the Coulomb and `delta_v` of the viscous friction. With the
//! model's `mu_c` and `c` already taken from `y`, and one direction `s` over both windows,
//!
//! ```text
//! y = m phi + delta_c psi + delta_v chi,   psi = T^2 sum_j c_j s = T^2 W^2 s,
//!                                          chi = T sum_j c_j (x_{j+1} - x_j)
//! P <- lambda P + r r^T,   Q <- lambda Q + r y,   r = [phi, psi, chi],
//! [m_hat, delta_c, delta_v] = P^-1 Q                  (3 x 3, Cramer's rule)
//! ```
//!
//! from the priors `delta = 0` of weights [`PRIOR_PSI`]`^2` and [`PRIOR_CHI`]`^2`. A cruise
//! (`phi` near 0) gives the friction at one speed, the accelerations and the landing tell the
//! two frictions and the mass apart. The law uses `mu_c + delta_c` and `c + delta_v` (clamped to
//! 0 to [`MAX_FRICTION_RATIO`] times the model's, at least [`MIN_FRICTION_CEILING_N`] and
//! [`MIN_VISCOUS_CEILING_NS_PER_M`]), and shifts its static friction by `delta_c` (with the
//! slope below, by the correction at the newest position).
//!
//! **Friction along the stroke** ([`MassEstimate::slope`], `friction_estimate_slope`, on by
//! default). A cylinder's seals do not rub alike over the stroke: the thesis's rig had more
//! friction near the back cap (section 5.3; the twin's `fopdt_20ms_back_cap` candidate, 0.9 N
//! more at the cap falling to none over 10 mm). A constant correction learnt over a move that
//! starts there is the friction of the path's mean, too high where the move lands, and the
//! landing slid 2 to 6 counts past (the control campaign's `back_cap_*_robust`). With the
//! slope the Coulomb correction is linear in the encoder position `x`, `delta_c + g x`, a
//! fourth regressor beside the three:
//!
//! ```text
//! omega = T^2 s sum_j c_j (x_j + x_{j+1}) / 2         (the friction's work at each position)
//! r = [phi, psi, chi, omega],  [m_hat, delta_c, delta_v, g] = P^-1 Q     (4 x 4, Cholesky)
//! ```
//!
//! and the law uses `mu_c + delta_c + g x` at the newest position. The slope's prior `g = 0`
//! of weight [`PRIOR_OMEGA`]`^2` is kept whatever is forgotten (`P_gg <- f P_gg + (1 - f)
//! PRIOR_OMEGA^2 + omega^2`, `f` the period's forgetting), so moves that do not tell the slope
//! from the constant leave it at 0. Nor is it used until the windows tell it from the other
//! three: its information beyond theirs (the Schur complement of the slope in `P`, the last
//! pivot of the Cholesky factor, squared) is weighed against its prior's: below 2 times
//! ([`SLOPE_EVIDENCE`]) the three-parameter solution is taken, from 4 times the four-parameter
//! one, and in between a blend of the two (a switch flickering between them tracked the sine
//! at 0.33 mm RMS). On a sine the acceleration is `-omega^2` times the position about its
//! middle, so a friction linear in the position is hard to tell from mass: with the slope always
//! used it wandered with the noise and the sine of Table 5.14 tracked at 0.19 mm RMS instead of
//! 0.03. Gated so, the control campaign's steps miss one count in 2 of 192 cases over eight
//! seeds (always used: 10; gated from 2 to 10 times: 17), but the sine still tracks at 0.20 mm
//! with the slope: the robust recipe turns it off for tracking (README "A robust recipe").
//!
//! **Memory over travel** ([`MassEstimate::travel_m`], `friction_estimate_travel_m`, 20 mm by
//! default; 0: none). A line fitted to friction that is not linear (a zone of 10 mm, then
//! none) is wrong at the far end: fitted over a 70 mm move it carried 0.1 N of the zone to
//! the landing, which slid 5 counts past. The friction regression (its four rows, the mass's
//! included) therefore also forgets over the travel: each period's factor is
//! `f = lambda exp(-|x_k - x_{k-1}| / L)`, so what it knows is the friction of about the last
//! `L` of the path. It forgets as it learns, on the periods that give it a window: held
//! still (at rest, sticking, or turning), it keeps what it knows, where a forgetting of the
//! rest alone would let the kept prior of the slope pull the slope to 0 while the piston
//! waits. The mass of the regression without the friction (`friction_estimate = false`)
//! forgets every period over time alone, as before.
//!
//! **Sticking:** static friction is not seen while sliding. A piston held outside the band (no count) for
//! longer than the law needs to see its command act raises the static friction the law assumes
//! by [`STATIC_RATE_N_PER_S`] until it breaks free ([`MassEstimate::rest`]); the board then also
//! puts the observer's piston at rest ([`crate::predictor::Predictor::settle`]), whose model
//! otherwise slides on where the piston sticks and holds the law waiting for it.

/// The forgetting factor per period of a recursive estimate whose memory is `memory_s` at a
/// period `period_s`: `1 - T / M`, at least 0; 1 (nothing forgotten) where either is not
/// positive.
pub fn forgetting_of(memory_s: f64, period_s: f64) -> f64 {
    if memory_s > 0.0 && period_s > 0.0 {
        1.0 - (period_s / memory_s).min(1.0)
    } else {
        1.0
    }
}

/// The memory of a forgetting factor per period, s: `T / (1 - lambda)` ([`forgetting_of`]'s
/// inverse; infinite for 1).
pub fn memory_of(forgetting: f64, period_s: f64) -> f64 {
    period_s / (1.0 - forgetting)
}

/// The longest window, in periods.
pub const MAX_WINDOW_TICKS: usize = 32;

/// Default window, s (10 ms: ten periods at 1 kHz).
pub const DEFAULT_WINDOW_S: f64 = 0.01;

/// Default memory of the estimate (`T / (1 - lambda)`), s.
pub const DEFAULT_MEMORY_S: f64 = 2.0;

/// The smallest estimate, as a fraction of the model mass.
pub const MIN_RATIO: f64 = 0.25;

/// The largest estimate, as a multiple of the model mass.
pub const MAX_RATIO: f64 = 20.0;

/// The prior's weight, as the `phi` of one window, m (a move of 0.1 um of second difference:
/// 1 m/s^2 over a 10 ms window is 100 um, so the first move outweighs the prior at once).
pub const PRIOR_PHI_M: f64 = 1e-7;

/// The friction correction prior's weight, as the friction regressor `psi` of a window, s^2
/// (one hundredth of a 10 ms window's at 1 kHz, `T^2 W^2 = 1e-4`).
pub const PRIOR_PSI: f64 = 1e-6;

/// The viscous friction correction prior's weight, as the regressor `chi` of a window, m s
/// (a tenth of a 10 ms window's at 0.3 m/s and 1 kHz, `T^2 W^2 |v| = 3e-5`: the weight of a
/// hundredth of a window, enough to hold the estimate on a short move's few windows; README
/// "A robust recipe" gives the sweep that chose it).
pub const PRIOR_CHI: f64 = 3e-6;

/// The friction slope's prior weight, as the slope regressor `omega` of a window, s^2 m (a
/// hundredth of a 10 ms window's at 1 kHz 10 mm from the encoder's zero, `T^2 W^2 x = 1e-6`).
/// It is never forgotten (module documentation, "Friction along the stroke").
pub const PRIOR_OMEGA: f64 = 3e-7;

/// How much more than its prior the windows must tell of the friction slope before the law
/// uses it, blended from the first figure to the second (module documentation, "Friction along
/// the stroke").
pub const SLOPE_EVIDENCE: (f64, f64) = (2.0, 4.0);

/// Default memory of the friction regression over travel, m (module documentation, "Memory
/// over travel").
pub const DEFAULT_TRAVEL_M: f64 = 0.02;

/// The viscous friction estimate's ceiling is at least this, N s/m.
pub const MIN_VISCOUS_CEILING_NS_PER_M: f64 = 10.0;

/// The largest Coulomb or viscous friction estimate, as a multiple of the model's.
pub const MAX_FRICTION_RATIO: f64 = 4.0;

/// The Coulomb friction estimate's ceiling is at least this, N (a model without friction can
/// still learn some).
pub const MIN_FRICTION_CEILING_N: f64 = 1.0;

/// The rate at which a piston stuck outside the band raises the static friction the law
/// assumes, N/s ([`MassEstimate::rest`]).
pub const STATIC_RATE_N_PER_S: f64 = 2.0;

/// The most static friction learnt beyond the model's, N.
pub const MAX_STATIC_EXCESS_N: f64 = 5.0;

const HISTORY: usize = 2 * MAX_WINDOW_TICKS + 1;

/// The estimator's settings and state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassEstimate {
    /// Whether the law uses the estimate (default false: the model mass).
    pub enabled: bool,
    /// Window `W`, periods (1 to [`MAX_WINDOW_TICKS`]).
    pub window_ticks: usize,
    /// Forgetting factor per period, `lambda` (0 to 1).
    pub forgetting: f64,
    /// Whether the Coulomb friction is estimated beside the mass (default false: the model's;
    /// module documentation, "Friction").
    pub friction: bool,
    /// Whether the friction estimate's Coulomb correction is linear in the position (default
    /// true; module documentation, "Friction along the stroke").
    pub slope: bool,
    /// The friction regression's memory over travel `L`, m (default [`DEFAULT_TRAVEL_M`]; 0,
    /// negative or not finite: none; module documentation, "Memory over travel").
    pub travel_m: f64,
    positions: [f64; HISTORY],
    forces: [f64; HISTORY],
    head: usize,
    filled: usize,
    moving_ticks: usize,
    direction: f64,
    p: f64,
    q: f64,
    /// The friction regression's information matrix (rows and columns: mass, Coulomb
    /// correction, viscous correction, slope) and vector, forgotten over time and travel.
    pf: [[f64; 4]; 4],
    qf: [f64; 4],
    /// The four-parameter solution of the latest update ([`MassEstimate::solve`]; the slope 0
    /// without [`MassEstimate::slope`]), read by every accessor of a tick instead of solving
    /// again.
    theta: Option<[f64; 4]>,
    primed: bool,
    last_counts: i64,
    rest_ticks: usize,
    static_excess_n: f64,
    coulomb_model_n: f64,
}

impl Default for MassEstimate {
    fn default() -> Self {
        Self::from_times(false, DEFAULT_WINDOW_S, DEFAULT_MEMORY_S, 1e-3)
    }
}

impl MassEstimate {
    /// An estimator (state empty), the window clamped to 1 to [`MAX_WINDOW_TICKS`] periods and
    /// the forgetting factor to 0 to 1.
    pub fn new(enabled: bool, window_ticks: usize, forgetting: f64) -> Self {
        Self {
            enabled,
            window_ticks: window_ticks.clamp(1, MAX_WINDOW_TICKS),
            forgetting: if forgetting.is_finite() {
                forgetting.clamp(0.0, 1.0)
            } else {
                1.0
            },
            positions: [0.0; HISTORY],
            forces: [0.0; HISTORY],
            head: 0,
            filled: 0,
            moving_ticks: 0,
            direction: 0.0,
            friction: false,
            slope: true,
            travel_m: DEFAULT_TRAVEL_M,
            p: 0.0,
            q: 0.0,
            pf: [[0.0; 4]; 4],
            qf: [0.0; 4],
            theta: None,
            primed: false,
            last_counts: 0,
            rest_ticks: 0,
            static_excess_n: 0.0,
            coulomb_model_n: 0.0,
        }
    }

    /// The settings of a config: window and memory in seconds at a period.
    pub fn from_times(enabled: bool, window_s: f64, memory_s: f64, period_s: f64) -> Self {
        let ticks = if period_s > 0.0 && window_s.is_finite() && window_s > 0.0 {
            libm::round(window_s / period_s).clamp(1.0, MAX_WINDOW_TICKS as f64) as usize
        } else {
            1
        };
        Self::new(enabled, ticks, forgetting_of(memory_s, period_s))
    }

    /// The same settings at another control period (the window and the memory kept in
    /// seconds, the friction switch kept), its state empty.
    pub fn at_period(&self, from_s: f64, to_s: f64) -> Self {
        let mut e = Self::from_times(
            self.enabled,
            self.window_ticks as f64 * from_s,
            memory_of(self.forgetting, from_s),
            to_s,
        );
        e.friction = self.friction;
        e.slope = self.slope;
        e.travel_m = self.travel_m;
        e
    }

    /// Forgets every sample (the settings stay).
    pub fn reset(&mut self) {
        let (friction, slope, travel_m) = (self.friction, self.slope, self.travel_m);
        *self = Self::new(self.enabled, self.window_ticks, self.forgetting);
        self.friction = friction;
        self.slope = slope;
        self.travel_m = travel_m;
    }

    /// The mass, the friction's corrections and the slope `[m, delta_c, delta_v, g]` of the
    /// friction regression, unclamped (the slope 0 without [`MassEstimate::slope`]); `None`
    /// where the information matrix is not positive definite (Cholesky, `P = L L^T`).
    fn solve(&self) -> Option<[f64; 4]> {
        let n = if self.slope { 4 } else { 3 };
        let l = self.factor(n)?;
        let three = Self::substitute(&l, &self.qf, 3);
        if !self.slope {
            return three;
        }
        // The slope only where the windows tell it from the rest: the information about it
        // beyond what the other three explain (the Schur complement, `L_33^2`) weighed
        // against its prior's. On a sine the acceleration is -omega^2 times the position, so
        // a friction linear in the position looks like mass and the slope is not seen. The
        // three-parameter solution is the same factor's leading block.
        let four = Self::substitute(&l, &self.qf, 4)?;
        let three = three?;
        let evidence = l[3][3] * l[3][3] / (PRIOR_OMEGA * PRIOR_OMEGA);
        let w =
            ((evidence - SLOPE_EVIDENCE.0) / (SLOPE_EVIDENCE.1 - SLOPE_EVIDENCE.0)).clamp(0.0, 1.0);
        let mut theta = [0.0; 4];
        for (t, (a, b)) in theta.iter_mut().zip(three.iter().zip(&four)) {
            *t = a + w * (b - a);
        }
        Some(theta)
    }

    /// The Cholesky factor `L` (`P = L L^T`) of the information matrix's leading `n x n`
    /// block; `None` where it is not positive definite.
    fn factor(&self, n: usize) -> Option<[[f64; 4]; 4]> {
        let mut l = [[0.0; 4]; 4];
        for i in 0..n {
            for j in 0..=i {
                let mut sum = self.pf[i][j];
                for (a, b) in l[i].iter().zip(&l[j]).take(j) {
                    sum -= a * b;
                }
                if i == j {
                    if !(sum > 0.0 && sum.is_finite()) {
                        return None;
                    }
                    l[i][i] = libm::sqrt(sum);
                } else {
                    l[i][j] = sum / l[j][j];
                }
            }
        }
        Some(l)
    }

    /// The solution over the first `n` parameters (the others 0) of `L L^T theta = Q` for a
    /// factor [`MassEstimate::factor`] of at least `n` rows: `L z = Q`, then `L^T theta = z`;
    /// `None` where it is not finite.
    fn substitute(l: &[[f64; 4]; 4], q: &[f64; 4], n: usize) -> Option<[f64; 4]> {
        let mut z = [0.0; 4];
        for i in 0..n {
            let mut sum = q[i];
            for k in 0..i {
                sum -= l[i][k] * z[k];
            }
            z[i] = sum / l[i][i];
        }
        let mut theta = [0.0; 4];
        for i in (0..n).rev() {
            let mut sum = z[i];
            for k in i + 1..n {
                sum -= l[k][i] * theta[k];
            }
            theta[i] = sum / l[i][i];
        }
        theta.iter().all(|t| t.is_finite()).then_some(theta)
    }

    /// The Coulomb friction the law should use, N: the model's `coulomb_n` until the friction
    /// estimate is on and has seen a move, the estimate after (clamped to 0 to
    /// [`MAX_FRICTION_RATIO`] times the model's, at least [`MIN_FRICTION_CEILING_N`]).
    pub fn coulomb_friction_n(&self, coulomb_n: f64) -> f64 {
        self.friction_correction_n(coulomb_n) + coulomb_n
    }

    /// The estimate's correction to the model's Coulomb friction `coulomb_n`, N (0 until the
    /// friction estimate is on and has seen a move; the clamp of
    /// [`MassEstimate::coulomb_friction_n`]).
    pub fn friction_correction_n(&self, coulomb_n: f64) -> f64 {
        if !(self.enabled && self.friction) {
            return 0.0;
        }
        match self.theta {
            Some([_, delta, _, slope]) => {
                let ceiling = (MAX_FRICTION_RATIO * coulomb_n).max(MIN_FRICTION_CEILING_N);
                let here = delta + slope * self.positions[self.head];
                if here.is_finite() {
                    (coulomb_n + here).clamp(0.0, ceiling) - coulomb_n
                } else {
                    0.0
                }
            }
            _ => 0.0,
        }
    }

    /// The viscous friction the law should use, N s/m: the model's `viscous_ns_per_m` until the
    /// friction estimate is on and has seen a move, the estimate after (clamped to 0 to
    /// [`MAX_FRICTION_RATIO`] times the model's, at least [`MIN_VISCOUS_CEILING_NS_PER_M`]).
    pub fn viscous_friction_ns_per_m(&self, viscous_ns_per_m: f64) -> f64 {
        if !(self.enabled && self.friction) {
            return viscous_ns_per_m;
        }
        match self.theta {
            Some([_, _, delta, _]) if delta.is_finite() => {
                let ceiling =
                    (MAX_FRICTION_RATIO * viscous_ns_per_m).max(MIN_VISCOUS_CEILING_NS_PER_M);
                (viscous_ns_per_m + delta).clamp(0.0, ceiling)
            }
            _ => viscous_ns_per_m,
        }
    }

    /// The mass the law should use, kg: the model's until the estimator is enabled and has seen
    /// a move, the estimate (clamped) after.
    pub fn mass_kg(&self, model_mass_kg: f64) -> f64 {
        if !self.enabled || self.p <= 0.0 {
            return model_mass_kg;
        }
        let mass = if self.friction {
            match self.theta {
                Some([m, ..]) => m,
                None => return model_mass_kg,
            }
        } else {
            self.q / self.p
        };
        mass.clamp(MIN_RATIO * model_mass_kg, MAX_RATIO * model_mass_kg)
    }

    /// The shift of the static friction the law and its predictor assume, N: the Coulomb
    /// friction's correction ([`MassEstimate::friction_correction_n`], against the model's
    /// of the latest [`MassEstimate::update`]) and what sticking taught
    /// ([`MassEstimate::static_excess_n`]); 0 unless the friction estimate is on.
    pub fn static_shift_n(&self) -> f64 {
        if self.enabled && self.friction {
            self.friction_correction_n(self.coulomb_model_n) + self.static_excess_n
        } else {
            0.0
        }
    }

    /// The periods the piston has been held outside the band ([`MassEstimate::rest`]; 0
    /// unless the friction estimate is on, which the board's settling of the observer relies
    /// on).
    pub fn rest_ticks(&self) -> usize {
        self.rest_ticks
    }

    /// The static friction learnt beyond the model's, N: 0 until the friction estimate is on
    /// and the piston has stuck outside the band for longer than the law can react (module
    /// documentation, "Friction").
    pub fn static_excess_n(&self) -> f64 {
        if self.enabled && self.friction {
            self.static_excess_n
        } else {
            0.0
        }
    }

    /// One period's sticking: the encoder `counts`, whether the piston is outside the band,
    /// and the periods the law needs to see its command act (the dead time and two valve
    /// lags). A piston held outside the band longer than that raises the static friction the
    /// law assumes by [`STATIC_RATE_N_PER_S`] until it moves (at most [`MAX_STATIC_EXCESS_N`]).
    pub fn rest(&mut self, counts: i64, outside_band: bool, reaction_ticks: usize, period_s: f64) {
        if !(self.enabled && self.friction) {
            return;
        }
        if counts == self.last_counts && outside_band {
            self.rest_ticks += 1;
        } else {
            self.rest_ticks = 0;
        }
        self.last_counts = counts;
        if self.rest_ticks > reaction_ticks && period_s > 0.0 {
            self.static_excess_n =
                (self.static_excess_n + STATIC_RATE_N_PER_S * period_s).min(MAX_STATIC_EXCESS_N);
        }
    }

    /// One period: the encoder position `x_m`, the pressure force `pressure_force_n`, the
    /// velocity estimate `v_mps` and the law's model (its mass the prior, its friction the
    /// one subtracted). Non-finite inputs are skipped (the history restarts).
    pub fn update(
        &mut self,
        x_m: f64,
        pressure_force_n: f64,
        v_mps: f64,
        model: &crate::control::LawModel,
        period_s: f64,
    ) {
        if !self.enabled {
            return;
        }
        self.coulomb_model_n = model.coulomb_friction_n;
        let usable =
            x_m.is_finite() && pressure_force_n.is_finite() && v_mps.is_finite() && period_s > 0.0;
        if !usable {
            self.filled = 0;
            self.moving_ticks = 0;
            return;
        }
        if !self.primed && model.mass_kg > 0.0 {
            self.primed = true;
            self.p = PRIOR_PHI_M * PRIOR_PHI_M;
            self.q = self.p * model.mass_kg;
            self.pf[0][0] = self.p;
            self.qf[0] = self.q;
            self.pf[1][1] = PRIOR_PSI * PRIOR_PSI;
            self.pf[2][2] = PRIOR_CHI * PRIOR_CHI;
            self.pf[3][3] = PRIOR_OMEGA * PRIOR_OMEGA;
        }
        let direction = crate::control::sign(v_mps);
        if direction != 0.0 && direction == self.direction {
            self.moving_ticks += 1;
        } else {
            self.moving_ticks = usize::from(direction != 0.0);
        }
        self.direction = direction;
        let net = pressure_force_n - model.coulomb_friction_n * direction;
        self.head = (self.head + 1) % HISTORY;
        self.positions[self.head] = x_m;
        self.forces[self.head] = net;
        self.filled = (self.filled + 1).min(HISTORY);
        let w = self.window_ticks;
        self.p *= self.forgetting;
        self.q *= self.forgetting;
        if self.filled < 2 * w + 1 || self.moving_ticks < 2 * w + 1 {
            return;
        }
        // Ticks back from the newest: x_k is 0, x_{k-W} is W, x_{k-2W} is 2W; the forces
        // j = k-1 .. k-2W are 1 .. 2W back.
        let back = |n: usize| (self.head + HISTORY - n) % HISTORY;
        let phi =
            self.positions[back(0)] - 2.0 * self.positions[back(w)] + self.positions[back(2 * w)];
        let (mut weighted, mut travel, mut at) = (0.0, 0.0, 0.0);
        for n in 1..=2 * w {
            // j = k - n; c_j = W - |W - n + 1/2|; the period's travel x_{j+1} - x_j, and (for
            // the friction's slope) its mean position.
            let c = w as f64 - libm::fabs(w as f64 - n as f64 + 0.5);
            weighted += c * 0.5 * (self.forces[back(n)] + self.forces[back(n - 1)]);
            travel += c * (self.positions[back(n - 1)] - self.positions[back(n)]);
            if self.friction {
                at += c * 0.5 * (self.positions[back(n)] + self.positions[back(n - 1)]);
            }
        }
        let y = period_s * (period_s * weighted - model.viscous_friction_ns_per_m * travel);
        self.p += phi * phi;
        self.q += phi * y;
        if self.friction {
            // The Coulomb friction's regressor: T^2 sum_j c_j sign(v_j) = T^2 W^2 s, one
            // direction s over both windows.
            // The viscous friction's: T sum_j c_j (x_{j+1} - x_j), its work in y.
            let psi = period_s * period_s * (w * w) as f64 * self.direction;
            let chi = period_s * travel;
            // The slope's: T^2 s sum_j c_j (x_j + x_{j+1}) / 2.
            let omega = period_s * period_s * self.direction * at;
            let r = [phi, psi, chi, omega];
            // It forgets as it learns: over time and over the period's travel, on the periods
            // that give it a window (held still, it keeps what it knows).
            let factor = if self.travel_m > 0.0 && self.travel_m.is_finite() {
                let step = libm::fabs(self.positions[back(0)] - self.positions[back(1)]);
                self.forgetting * libm::exp(-step / self.travel_m)
            } else {
                self.forgetting
            };
            for row in &mut self.pf {
                for entry in row {
                    *entry *= factor;
                }
            }
            for entry in &mut self.qf {
                *entry *= factor;
            }
            // The slope's prior is kept whatever is forgotten.
            self.pf[3][3] += (1.0 - factor) * PRIOR_OMEGA * PRIOR_OMEGA;
            for (i, row) in self.pf.iter_mut().enumerate() {
                for (j, entry) in row.iter_mut().enumerate() {
                    *entry += r[i] * r[j];
                }
            }
            for (entry, ri) in self.qf.iter_mut().zip(r) {
                *entry += ri * y;
            }
            self.theta = self.solve();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::LawModel;

    /// On a piston of 1.268 kg driven by a known force through the law's friction (viscous and
    /// Coulomb), sampled exactly at 1 kHz, one accelerating move gives the mass to 0.1 %, the
    /// estimator starting from the bare 0.268 kg; at rest nothing changes it.
    #[test]
    fn a_move_gives_the_mass() {
        let model = LawModel::THESIS;
        let (m, t) = (1.268, 1e-3);
        let mut e = MassEstimate::from_times(true, 0.01, 2.0, t);
        for _ in 0..50 {
            e.update(0.0, 0.5, 0.0, &model, t);
        }
        assert_eq!(e.mass_kg(model.mass_kg), model.mass_kg);
        let (mut x, mut v) = (0.0, 1e-3);
        // Integrate finely; the force a smooth function of time.
        for k in 0..80 {
            let force = 20.0 + 10.0 * libm::sin(f64::from(k) * 0.05);
            e.update(x, force, v, &model, t);
            let sub = 1000;
            for _ in 0..sub {
                let dt = t / f64::from(sub);
                let a =
                    (force - model.viscous_friction_ns_per_m * v - model.coulomb_friction_n) / m;
                x += v * dt + 0.5 * a * dt * dt;
                v += a * dt;
            }
        }
        let estimate = e.mass_kg(model.mass_kg);
        assert!((estimate - m).abs() < 1e-3 * m, "{estimate}");
    }

    /// With the friction estimate, a move on a piston whose Coulomb friction is 0.48 N and
    /// viscous friction 13.68 N s/m (the law's model: 0.8 N, 22.8 N s/m) gives the mass to
    /// 0.5 %, the Coulomb friction to 0.01 N and the viscous to 0.2 N s/m from the model's
    /// prior, the force varied so that the piston speeds up and slows down while moving one
    /// way; without it the mass is biased by the frictions' error.
    #[test]
    fn a_move_gives_the_friction_too() {
        let model = LawModel::THESIS;
        let (m, mu, c, t) = (0.5, 0.48, 13.68, 1e-3);
        let run = |friction: bool| {
            let mut e = MassEstimate::from_times(true, 0.01, 2.0, t);
            e.friction = friction;
            drive(&mut e, m, c, |_| mu);
            e
        };
        let e = run(true);
        let (mass, coulomb) = (e.mass_kg(model.mass_kg), e.coulomb_friction_n(0.8));
        assert!((mass - m).abs() < 5e-3 * m, "{mass}");
        assert!((coulomb - mu).abs() < 0.01, "{coulomb}");
        let viscous = e.viscous_friction_ns_per_m(22.8);
        assert!((viscous - c).abs() < 0.2, "{viscous}");
        assert!((e.static_shift_n() - (mu - 0.8)).abs() < 0.01);
        let plain = run(false);
        let biased = plain.mass_kg(model.mass_kg);
        assert!(
            (biased - m).abs() > 4.0 * (mass - m).abs(),
            "{biased} against {mass}"
        );
        assert_eq!(plain.coulomb_friction_n(0.8), 0.8);
        assert_eq!(plain.viscous_friction_ns_per_m(22.8), 22.8);
        assert_eq!(plain.static_shift_n(), 0.0);
    }

    /// A piston of 0.5 kg driven by a smooth force (as the chambers' pressures are) through
    /// viscous friction and a Coulomb friction that falls along the stroke, as the back cap's
    /// zone of the twin's candidate: 0.9 N more at x = 0, falling linearly to none at
    /// `zone_m`; sampled exactly at 1 kHz for 300 periods (about 50 mm). The estimator, its
    /// settings, and the friction at the end.
    fn zone_move(slope: bool, travel_m: f64, zone_m: f64) -> (MassEstimate, f64) {
        let zone = |x: f64| 0.8 + 0.9 * (1.0 - x / zone_m).max(0.0);
        let mut e = MassEstimate::from_times(true, 0.01, 2.0, 1e-3);
        e.friction = true;
        e.slope = slope;
        e.travel_m = travel_m;
        let x = drive(&mut e, 0.5, 22.8, zone);
        (e, zone(x))
    }

    /// 300 periods of 1 ms of a piston of `m` kg from 1 mm/s, driven by a force that is a
    /// smooth function of time (as the chambers' pressures are), read at the ticks, through
    /// the viscous friction `c` and the Coulomb friction `friction(x)`, integrated in 1000
    /// sub-steps a period; the law's model the thesis's. The final position.
    fn drive(e: &mut MassEstimate, m: f64, c: f64, friction: impl Fn(f64) -> f64) -> f64 {
        let (model, t) = (LawModel::THESIS, 1e-3);
        let (mut x, mut v) = (0.0, 1e-3);
        let force = |time: f64| 8.0 + 6.0 * libm::sin(60.0 * time);
        for k in 0..300 {
            e.update(x, force(f64::from(k) * t), v, &model, t);
            let sub = 1000;
            for i in 0..sub {
                let dt = t / f64::from(sub);
                let now = (f64::from(k) + f64::from(i) / f64::from(sub)) * t;
                let a = (force(now) - c * v - friction(x)) / m;
                x += v * dt + 0.5 * a * dt * dt;
                v += a * dt;
            }
            assert!(v > 0.0, "the test's move reversed");
        }
        x
    }

    /// A move inside the zone: with the slope the friction the law uses at the end is the
    /// friction there (within 0.05 N); a constant correction is the move's mean, 0.5 N too
    /// high where the move ends (the overshoot the module documentation traces).
    #[test]
    fn friction_along_the_stroke_is_learnt() {
        let (with, here) = zone_move(true, 0.0, 0.1);
        let (without, _) = zone_move(false, 0.0, 0.1);
        let sloped = with.coulomb_friction_n(0.8);
        let flat = without.coulomb_friction_n(0.8);
        assert!((sloped - here).abs() < 0.05, "{sloped} against {here}");
        assert!(flat - here > 0.3, "{flat} against {here}");
        // The static friction the law assumes moves with it.
        assert!((with.static_shift_n() - (sloped - 0.8)).abs() < 1e-12);
    }

    /// Past a zone of 10 mm a line fitted over the whole move carries the zone to the far end;
    /// the memory over travel forgets it: 40 mm past the zone the friction the law uses is the
    /// plain 0.8 N within 0.05 N with 20 mm of memory, and twice as far off without.
    #[test]
    fn the_memory_over_travel_forgets_the_zone() {
        let (forgetting, here) = zone_move(true, DEFAULT_TRAVEL_M, 0.01);
        let (keeping, _) = zone_move(true, 0.0, 0.01);
        assert_eq!(here, 0.8);
        let near = forgetting.coulomb_friction_n(0.8);
        let far = keeping.coulomb_friction_n(0.8);
        assert!((near - here).abs() < 0.05, "{near}");
        assert!(
            (far - here).abs() > 2.0 * (near - here).abs(),
            "{far} against {near}"
        );
    }

    /// Held still, the friction regression keeps what it knows (it forgets as it learns):
    /// two seconds at rest after the zone's move leave the friction the law uses unchanged.
    #[test]
    fn at_rest_the_friction_is_kept() {
        let (mut e, _) = zone_move(true, DEFAULT_TRAVEL_M, 0.1);
        let before = e.coulomb_friction_n(0.8);
        let x = e.positions[e.head];
        for _ in 0..2000 {
            e.update(x, 0.5, 0.0, &LawModel::THESIS, 1e-3);
        }
        assert_eq!(e.coulomb_friction_n(0.8), before);
    }

    /// Sticking outside the band raises the static friction after the reaction time, at
    /// [`STATIC_RATE_N_PER_S`], up to [`MAX_STATIC_EXCESS_N`]; a count or the band stops it,
    /// and it is kept.
    #[test]
    fn sticking_teaches_the_static_friction() {
        let mut e = MassEstimate::from_times(true, 0.01, 2.0, 1e-3);
        e.friction = true;
        for _ in 0..=50 {
            e.rest(7, true, 50, 1e-3);
        }
        assert_eq!(e.static_excess_n(), 0.0);
        for _ in 0..100 {
            e.rest(7, true, 50, 1e-3);
        }
        assert!((e.static_excess_n() - 0.2).abs() < 1e-12);
        e.rest(8, true, 50, 1e-3);
        e.rest(8, false, 50, 1e-3);
        assert_eq!(e.rest_ticks(), 0);
        assert!((e.static_excess_n() - 0.2).abs() < 1e-12);
        for _ in 0..10_000 {
            e.rest(8, true, 50, 1e-3);
        }
        assert_eq!(e.static_excess_n(), MAX_STATIC_EXCESS_N);
        e.friction = false;
        assert_eq!(e.static_excess_n(), 0.0);
    }

    /// Bad samples restart the history without a panic; the clamps hold.
    #[test]
    fn bad_inputs_and_clamps() {
        let model = LawModel::THESIS;
        let mut e = MassEstimate::from_times(true, 0.01, 2.0, 1e-3);
        e.update(f64::NAN, 1.0, 0.1, &model, 1e-3);
        assert_eq!(e.mass_kg(model.mass_kg), model.mass_kg);
        // A huge force for a tiny acceleration: clamped to MAX_RATIO times the model.
        let mut x = 0.0;
        for _ in 0..100 {
            x += 1e-4 + x * 1e-2;
            e.update(x, 1e6, 0.1, &model, 1e-3);
        }
        assert_eq!(e.mass_kg(model.mass_kg), model.mass_kg * MAX_RATIO);
        let off = MassEstimate::default();
        assert_eq!(off.mass_kg(0.3), 0.3);
    }
}
