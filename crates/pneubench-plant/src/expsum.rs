//! Sums of decaying exponentials, `f(t) = sum_i c_i exp(-r_i t)`, and where they cross zero.
//!
//! Between two control ticks every force and velocity of the exact plant step is such a sum (see
//! [`crate::exact`]). Its zeros are isolated without sampling, by the argument behind Descartes'
//! rule of signs for exponential sums: `h(t) = f(t) exp(r_0 t)` has the sign of `f`, and its
//! derivative `h'` has one term fewer, so the critical points of `h` are the zeros of a shorter
//! sum; recursively, every sum with at most two terms has its zero in closed form
//! (`c_0 + c_1 exp(-r t) = 0` at `t = ln(-c_1 / c_0) / r`). Between consecutive critical points
//! `f` keeps the sign of a monotone function, and a sign change there holds exactly one zero,
//! found by a safeguarded Newton iteration (Newton inside a shrinking bracket, bisection when a
//! Newton step leaves it). No zero is missed, however close two of them are.

/// Most terms a sum holds (constant, two valve lags, the viscous decay, one spare).
pub const MAX_TERMS: usize = 5;

/// `sum_i c_i exp(-r_i t)`, rates in 1/s (0 for the constant term), distinct.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpSum {
    c: [f64; MAX_TERMS],
    r: [f64; MAX_TERMS],
    n: usize,
}

impl Default for ExpSum {
    fn default() -> Self {
        Self::new()
    }
}

impl ExpSum {
    /// The zero function.
    #[inline]
    pub const fn new() -> Self {
        Self {
            c: [0.0; MAX_TERMS],
            r: [0.0; MAX_TERMS],
            n: 0,
        }
    }

    /// A constant.
    #[inline]
    pub fn constant(c: f64) -> Self {
        let mut s = Self::new();
        s.add(c, 0.0);
        s
    }

    /// Adds `c exp(-r t)`; a rate already present takes the coefficient on. Panics past
    /// [`MAX_TERMS`] distinct rates (the plant never builds more).
    #[inline]
    pub fn add(&mut self, c: f64, r: f64) {
        if c == 0.0 {
            return;
        }
        if let Some(i) = self.r[..self.n].iter().position(|&ri| ri == r) {
            self.c[i] += c;
            return;
        }
        assert!(self.n < MAX_TERMS, "ExpSum holds at most {MAX_TERMS} terms");
        self.c[self.n] = c;
        self.r[self.n] = r;
        self.n += 1;
    }

    /// `self + k other`.
    #[inline]
    pub fn plus_scaled(mut self, k: f64, other: &ExpSum) -> Self {
        for i in 0..other.n {
            self.add(k * other.c[i], other.r[i]);
        }
        self
    }

    /// The terms, `(coefficient, rate)`.
    #[inline]
    pub fn terms(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.c[..self.n]
            .iter()
            .copied()
            .zip(self.r[..self.n].iter().copied())
    }

    /// `g(t) = f(shift + t)`: the same function with its time origin moved to `shift`.
    #[inline]
    pub fn shifted(&self, shift: f64) -> Self {
        if shift == 0.0 {
            return *self;
        }
        let mut s = *self;
        for i in 0..s.n {
            s.c[i] *= (-s.r[i] * shift).exp();
        }
        s
    }

    /// Bounds of `f` over `t >= 0`: the constant term plus or minus the other terms' sizes
    /// (each `exp(-r t)` lies in (0, 1]), `(low, high)`.
    #[inline]
    pub fn bounds(&self) -> (f64, f64) {
        let (mut constant, mut spread) = (0.0, 0.0);
        for i in 0..self.n {
            if self.r[i] == 0.0 {
                constant += self.c[i];
            } else {
                spread += self.c[i].abs();
            }
        }
        (constant - spread, constant + spread)
    }

    /// `f(t)`.
    #[inline]
    pub fn eval(&self, t: f64) -> f64 {
        let mut sum = 0.0;
        for i in 0..self.n {
            sum += if self.r[i] == 0.0 {
                self.c[i]
            } else {
                self.c[i] * (-self.r[i] * t).exp()
            };
        }
        sum
    }

    /// `f'(t)`.
    #[inline]
    pub fn slope(&self, t: f64) -> f64 {
        let mut sum = 0.0;
        for i in 0..self.n {
            if self.r[i] != 0.0 {
                sum -= self.r[i] * self.c[i] * (-self.r[i] * t).exp();
            }
        }
        sum
    }

    /// `(d/dt)(f(t) exp(r_0 t)) exp(-r_0 t)`: zero exactly where `f exp(r_0 t)` has a critical
    /// point, with one term fewer.
    fn reduced(&self) -> Self {
        let r0 = self.r[0];
        let mut s = Self::new();
        for i in 1..self.n {
            s.add(-(self.r[i] - r0) * self.c[i], self.r[i]);
        }
        s
    }

    /// Every point in `(lo, hi)` where `f` changes sign, ascending, into `out`; returns how
    /// many (at most `n - 1`).
    pub fn sign_changes(&self, lo: f64, hi: f64, out: &mut [f64; MAX_TERMS]) -> usize {
        if self.n <= 1 || hi <= lo {
            return 0;
        }
        if self.n == 2 {
            // c0 e^{-r0 t} + c1 e^{-r1 t} = 0  <=>  e^{(r1 - r0) t} = -c1 / c0.
            let ratio = -self.c[1] / self.c[0];
            if ratio > 0.0 {
                let t = ratio.ln() / (self.r[1] - self.r[0]);
                if t > lo && t < hi {
                    out[0] = t;
                    return 1;
                }
            }
            return 0;
        }
        let mut critical = [0.0; MAX_TERMS];
        let m = self.reduced().sign_changes(lo, hi, &mut critical);
        let mut count = 0;
        let mut a = lo;
        let mut fa = self.eval(lo);
        for &b in critical[..m].iter().chain(core::iter::once(&hi)) {
            let fb = self.eval(b);
            if (fa > 0.0 && fb < 0.0) || (fa < 0.0 && fb > 0.0) {
                out[count] = bracketed_root(|t| (self.eval(t), self.slope(t)), a, b, fa);
                count += 1;
            }
            if fb != 0.0 {
                fa = fb;
            }
            a = b;
        }
        count
    }

    /// The first time in `(lo, hi]` at which `f` becomes negative, given `f(lo) >= 0` (a value
    /// within rounding of 0 may be either sign): the zero where it falls through 0, `lo` when it
    /// is negative right after `lo`, or `None` when it stays at or above 0.
    pub fn first_negative(&self, lo: f64, hi: f64) -> Option<f64> {
        let mut roots = [0.0; MAX_TERMS];
        let m = self.sign_changes(lo, hi, &mut roots);
        // Values within rounding of the terms' size count as 0, not as negative: right after an
        // event the sum starts at 0 and must not stop again at once on a rounding error.
        let scale: f64 = self.c[..self.n].iter().map(|c| c.abs()).sum();
        let negative = |t: f64| self.eval(t) < -1e-13 * scale;
        let mut start = lo;
        for (k, &end) in roots[..m].iter().chain(core::iter::once(&hi)).enumerate() {
            if negative(0.5 * (start + end)) || (k == m && negative(end)) {
                return Some(start);
            }
            start = end;
        }
        None
    }
}

/// The zero of `f` in `[a, b]`, where `f(a)` has the sign of `fa` and `f(b)` the other one,
/// by Newton's method kept inside the bracket (bisection when a step would leave it), to the
/// resolution of f64 in `t`. `f` returns the value and the slope.
pub fn bracketed_root(f: impl Fn(f64) -> (f64, f64), mut a: f64, mut b: f64, fa: f64) -> f64 {
    let positive_at_a = fa > 0.0;
    let mut t = 0.5 * (a + b);
    for _ in 0..200 {
        let (ft, slope) = f(t);
        if ft == 0.0 {
            return t;
        }
        if (ft > 0.0) == positive_at_a {
            a = t;
        } else {
            b = t;
        }
        let newton = t - ft / slope;
        let next = if slope != 0.0 && newton > a && newton < b {
            newton
        } else {
            0.5 * (a + b)
        };
        if next == t || b - a <= 4.0 * f64::EPSILON * b.abs().max(a.abs()).max(1e-300) {
            return next;
        }
        t = next;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sum with a triple zero at 0 and, lowered by 1e-6, its one crossing, to rounding.
    #[test]
    fn finds_close_zeros_without_sampling() {
        let mut f = ExpSum::new();
        f.add(1.0, 0.0);
        f.add(-3.0, 50.0);
        f.add(3.0, 100.0);
        f.add(-1.0, 150.0);
        // f = (1 - e^{-50 t})^3: a triple zero at 0, none after.
        let mut out = [0.0; MAX_TERMS];
        assert_eq!(f.sign_changes(0.01, 1.0, &mut out), 0);
        // Shift down a little: one crossing where (1 - e^{-50t})^3 = 1e-6, t = -ln(1 - 0.01)/50.
        let g = f.plus_scaled(1.0, &ExpSum::constant(-1e-6));
        let m = g.sign_changes(0.0, 1.0, &mut out);
        assert_eq!(m, 1);
        let expected = -(1.0f64 - 0.01).ln() / 50.0;
        // Conditioning: rounding of 1e-16 over a slope of 0.015 at the zero.
        assert!(
            (out[0] - expected).abs() < 1e-13,
            "{} vs {expected}",
            out[0]
        );
    }

    /// Zeros of c0 + c1 e^{-a t} + c2 e^{-b t} near a tangency: two close zeros both found.
    #[test]
    fn near_tangency_two_zeros() {
        // f(t) = e^{-2t} - 2 e^{-t} + 1 - eps = (1 - e^{-t})^2 - eps: zeros at
        // e^{-t} = 1 -+ sqrt(eps), only one for t > 0 (the other is negative).
        // Use g(t) = f(t - t0) by shifting: zeros at t0 + (-ln(1 + s)), t0 - ln(1 - s).
        let (eps, t0) = (1e-12f64, 0.5);
        let mut f = ExpSum::new();
        f.add(1.0 - eps, 0.0);
        f.add(-2.0, 1.0);
        f.add(1.0, 2.0);
        let g = f.shifted(-t0); // g(t) = f(t - t0)
        let s = eps.sqrt();
        let z1 = t0 - (1.0 + s).ln();
        let z2 = t0 - (1.0 - s).ln();
        let mut out = [0.0; MAX_TERMS];
        let m = g.sign_changes(0.0, 1.0, &mut out);
        assert_eq!(m, 2, "{out:?}");
        assert!(
            (out[0] - z1).abs() < 1e-9 && (out[1] - z2).abs() < 1e-9,
            "{out:?}"
        );
        assert_eq!(g.first_negative(0.0, 1.0), Some(out[0]));
    }
}
