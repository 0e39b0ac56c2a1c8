//! The stiff step of the orifice chamber model ([`crate::orifice`]): a linearly implicit
//! Rosenbrock step, ROS34PW2 (J. Rang and L. Angermann, "New Rosenbrock W-methods of order 3
//! for partial differential algebraic equations of index 1", BIT 45, 761-787, 2005): four
//! stages, order 3 with an embedded order-2 solution for the error estimate, L-stable and
//! stiffly accurate, order 2 even with an inexact Jacobian (a W-method).
//!
//! Why: inside the regulator's proportional band a chamber's pressure relaxes to its pilot at
//! the rate `lambda = alpha R T A_e q* / (V b)` (`q*` the mass flux per unit area, `b` the
//! band): 2e4 1/s for the defaults at the dead volume, 1e13 1/s and more for a large orifice,
//! a tiny dead volume and a narrow band. An explicit method is stable only for `h lambda`
//! under about 3.3, so it crawls there; the implicit step is stable for every `h` and damps
//! the stiff relaxation (`R(inf) = 0`), so the step follows the slow dynamics (the piston, the
//! pilot) whatever `lambda` is.
//!
//! One step of size `h` from `(t, y)`, with `J = df/dy` and `f_t = df/dt` at `(t, y)`:
//!
//! ```text
//! (I - h gamma J) k_i = h f(t + c_i h, y + sum_{j<i} a_ij k_j) + h J sum_{j<i} g_ij k_j
//!                       + h^2 gamma_i f_t,          gamma_i = gamma + sum_{j<i} g_ij
//! y_1 = y + sum b_i k_i,      error = sum (b_i - bhat_i) k_i
//! ```
//!
//! `J` is analytic in the pressures (the orifice flow's partials,
//! [`crate::orifice::regulator_flow_partials`]) and in the volume's dependence on position
//! and velocity; the piston's acceleration's dependence on its own position and velocity (the
//! end-stop cushion, the friction grade) is a central difference. The matrix is block
//! triangular (nothing depends on the flowed masses), so one 4x4 LU per step length serves its
//! four stages.

use crate::orifice_step::N;

use crate::ros34pw2::{A, B, B2 as B_HAT, C, G, GAMMA};

/// The linearisation at a step's start: `J = df/dy` and `f_t = df/dt`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Linearisation {
    pub(crate) jac: [[f64; N]; N],
    pub(crate) f_t: [f64; N],
    /// A rate the spectral estimate must reach at least, s^-1 (a chamber inside its band:
    /// the stiffer orifice's rate, whichever side of the set point it is on).
    pub(crate) stiffness: f64,
}

impl Linearisation {
    /// An estimate of the spectral radius of `J` over the controlled states, s^-1: the
    /// largest of each pressure's and the velocity's own rate (`|J_PP|`, `|J_vv|`), the
    /// frequency of the piston on its air springs and end stop
    /// (`sqrt(|J_vx| + |J_vP1 J_P1v| + |J_vP2 J_P2v|)`) and of the loop position, pressure,
    /// velocity (`cbrt(|J_vP1 J_P1x| + |J_vP2 J_P2x|)`). (A Gershgorin bound mixes the
    /// states' units and overstates it by orders of magnitude.)
    pub(crate) fn spectral_bound(&self) -> f64 {
        let j = &self.jac;
        let spring = (j[1][0].abs() + (j[1][2] * j[2][1]).abs() + (j[1][3] * j[3][1]).abs()).sqrt();
        let looped = ((j[1][2] * j[2][0]).abs() + (j[1][3] * j[3][0]).abs()).cbrt();
        [
            j[2][2].abs(),
            j[3][3].abs(),
            j[1][1].abs(),
            spring,
            looped,
            self.stiffness,
        ]
        .into_iter()
        .fold(0.0, f64::max)
    }
}

/// `M = I - h gamma J` on the first four states, factored (LU with partial pivoting).
struct Factored {
    lu: [[f64; 4]; 4],
    pivot: [usize; 4],
}

impl Factored {
    #[allow(clippy::needless_range_loop)] // a 4x4 elimination reads best with its indices
    fn new(jac: &[[f64; N]; N], h: f64) -> Option<Self> {
        let mut lu = [[0.0; 4]; 4];
        for (i, row) in lu.iter_mut().enumerate() {
            for (j, m) in row.iter_mut().enumerate() {
                *m = f64::from(u8::from(i == j)) - h * GAMMA * jac[i][j];
            }
        }
        let mut pivot = [0, 1, 2, 3];
        for col in 0..4 {
            let best = (col..4).max_by(|&a, &b| lu[a][col].abs().total_cmp(&lu[b][col].abs()))?;
            if lu[best][col] == 0.0 || !lu[best][col].is_finite() {
                return None;
            }
            lu.swap(col, best);
            pivot.swap(col, best);
            for r in col + 1..4 {
                let factor = lu[r][col] / lu[col][col];
                lu[r][col] = factor;
                for c in col + 1..4 {
                    lu[r][c] -= factor * lu[col][c];
                }
            }
        }
        Some(Self { lu, pivot })
    }

    /// Solves `M z = r` in place for the full state (the masses' rows below the 4x4 block:
    /// `z_m = r_m + h gamma J_m z`).
    fn solve(&self, jac: &[[f64; N]; N], h: f64, r: &mut [f64; N]) {
        let mut z = [0.0; 4];
        for (i, zi) in z.iter_mut().enumerate() {
            *zi = r[self.pivot[i]];
        }
        for i in 0..4 {
            for j in 0..i {
                z[i] -= self.lu[i][j] * z[j];
            }
        }
        for i in (0..4).rev() {
            for j in i + 1..4 {
                z[i] -= self.lu[i][j] * z[j];
            }
            z[i] /= self.lu[i][i];
        }
        for row in 4..N {
            let coupled: f64 = (0..4).map(|j| jac[row][j] * z[j]).sum();
            r[row] += h * GAMMA * coupled;
        }
        r[..4].copy_from_slice(&z);
    }
}

/// One ROS34PW2 step of length `h` from `(t, y)` with the rate `f0 = f(t, y)` and the
/// linearisation there: the third-order state and the error estimate, or `None` where the
/// matrix is singular (the caller shortens the step).
pub(crate) fn step(
    f: &impl Fn(f64, &[f64; N]) -> [f64; N],
    t: f64,
    y: &[f64; N],
    f0: &[f64; N],
    lin: &Linearisation,
    h: f64,
) -> Option<([f64; N], [f64; N])> {
    let m = Factored::new(&lin.jac, h)?;
    let mut k = [[0.0; N]; 4];
    for i in 0..4 {
        let mut ys = *y;
        let mut coupled = [0.0; N];
        let mut gamma_i = GAMMA;
        for j in 0..i {
            gamma_i += G[i][j];
            for n in 0..N {
                ys[n] += A[i][j] * k[j][n];
                coupled[n] += G[i][j] * k[j][n];
            }
        }
        let fi = if i == 0 { *f0 } else { f(t + C[i] * h, &ys) };
        let mut r = [0.0; N];
        for n in 0..N {
            let jc: f64 = (0..N).map(|j| lin.jac[n][j] * coupled[j]).sum();
            r[n] = h * fi[n] + h * jc + h * h * gamma_i * lin.f_t[n];
        }
        m.solve(&lin.jac, h, &mut r);
        k[i] = r;
    }
    let mut y1 = *y;
    let mut err = [0.0; N];
    for i in 0..4 {
        for n in 0..N {
            y1[n] += B[i] * k[i][n];
            err[n] += (B[i] - B_HAT[i]) * k[i][n];
        }
    }
    // The embedded solution is not L-stable: on a stiff transient its difference from the
    // third-order one measures the transient, not the error. Filtered by `M^-1` (as Radau5
    // filters its estimate, Hairer and Wanner IV.8) the stiff components are damped by
    // `1 / (h gamma lambda)` and the non-stiff ones kept.
    m.solve(&lin.jac, h, &mut err);
    Some((y1, err))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tableau's order conditions up to order 3 (`sum b = 1`, `sum b beta' = 1/2 - gamma`
    /// and the two third-order ones, Hairer and Wanner IV.7, Table 7.1), the embedded pair's
    /// to order 2, and stiff accuracy (`b` the last row of `A + G` with `gamma`).
    #[test]
    fn tableau_order_conditions() {
        let beta = |i: usize| -> [f64; 4] {
            let mut row = [0.0; 4];
            for j in 0..i {
                row[j] = A[i][j] + G[i][j];
            }
            row[i] = GAMMA;
            row
        };
        let alpha = |i: usize| (0..i).map(|j| A[i][j]).sum::<f64>();
        let beta_p = |i: usize| (0..i).map(|j| beta(i)[j]).sum::<f64>();
        for (w, order) in [(B, 3), (B_HAT, 2)] {
            let sum: f64 = w.iter().sum();
            assert!((sum - 1.0).abs() < 1e-14, "{sum}");
            let second: f64 = (0..4).map(|i| w[i] * beta_p(i)).sum();
            assert!((second - (0.5 - GAMMA)).abs() < 1e-14, "{second}");
            if order == 3 {
                let a2: f64 = (0..4).map(|i| w[i] * alpha(i) * alpha(i)).sum();
                assert!((a2 - 1.0 / 3.0).abs() < 1e-14, "{a2}");
                let bb: f64 = (0..4)
                    .map(|i| w[i] * (0..i).map(|j| beta(i)[j] * beta_p(j)).sum::<f64>())
                    .sum();
                let expected = 1.0 / 6.0 - GAMMA + GAMMA * GAMMA;
                assert!((bb - expected).abs() < 1e-14, "{bb} vs {expected}");
            }
        }
        for (i, c) in C.iter().enumerate() {
            assert!((alpha(i) - c).abs() < 1e-15);
        }
        for j in 0..3 {
            assert!((A[3][j] + G[3][j] - B[j]).abs() < 1e-15, "{j}");
        }
        assert_eq!(B[3], GAMMA);
    }

    /// On the stiff scalar test equation `y' = lambda (y - cos t)` the step is stable and
    /// follows the slow solution for `h lambda` up to 1e12.
    #[test]
    fn stable_on_a_very_stiff_relaxation() {
        for lambda in [-1e3, -1e6, -1e9, -1e12] {
            let f = |t: f64, y: &[f64; N]| {
                let mut out = [0.0; N];
                out[2] = lambda * (y[2] - t.cos());
                out
            };
            let mut lin = Linearisation {
                jac: [[0.0; N]; N],
                f_t: [0.0; N],
                stiffness: 0.0,
            };
            let (mut t, mut y) = (0.0f64, [0.0; N]);
            y[2] = 5.0;
            let h = 1e-3;
            for _ in 0..1000 {
                lin.jac[2][2] = lambda;
                lin.f_t[2] = lambda * t.sin();
                let f0 = f(t, &y);
                y = step(&f, t, &y, &f0, &lin, h).unwrap().0;
                t += h;
            }
            // The slow solution: cos t - sin t / lambda + O(1 / lambda^2).
            let slow = t.cos() - t.sin() / lambda;
            assert!(
                (y[2] - slow).abs() < 1e-6,
                "lambda {lambda}: {} vs {slow}",
                y[2]
            );
        }
    }
}
