//! The numerics of the fits, on maintained crates: linear least squares by singular value
//! decomposition (nalgebra), the covariance of a nonlinear fit from its Jacobian, the Student t
//! quantile of the 95 % intervals (statrs), and a one-dimensional minimum by golden-section
//! search (argmin).

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::goldensectionsearch::GoldenSectionSearch;
use nalgebra::{DMatrix, DVector, SVD};
use statrs::distribution::{Continuous, ContinuousCDF, StudentsT};

/// The two-sided 95 % quantile of Student's t distribution with `dof` degrees of freedom,
/// `t` with `P(|T| <= t) = 0.95` (12.706 for 1, 2.228 for 10, 1.960 in the limit); infinite for
/// no degree of freedom.
///
/// statrs's `inverse_cdf` inverts the regularized incomplete beta function by a search that
/// loses precision (and time) as the degrees of freedom grow (1e-4 off at 10^6, 0.13 off at
/// 10^7): it starts the search up to 10^4 degrees of freedom, the Cornish-Fisher expansion
/// `z + (z^3 + z) / 4n + (5 z^5 + 16 z^3 + 3 z) / 96 n^2` above, and Newton steps on statrs's
/// `cdf` (accurate there) finish it.
pub(super) fn t95(dof: usize) -> f64 {
    const Z_975: f64 = 1.959_963_984_540_054;
    if dof == 0 {
        return f64::INFINITY;
    }
    let n = dof as f64;
    let Ok(t) = StudentsT::new(0.0, 1.0, n) else {
        return f64::INFINITY;
    };
    let mut q = if dof <= 10_000 {
        t.inverse_cdf(0.975)
    } else {
        let z = Z_975;
        z + (z.powi(3) + z) / (4.0 * n)
            + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * n * n)
    };
    for _ in 0..3 {
        let density = t.pdf(q);
        if density > 0.0 {
            q -= (t.cdf(q) - 0.975) / density;
        }
    }
    q
}

/// A linear least-squares fit `y ~ X b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct LinearFit<const N: usize> {
    /// The coefficients `b`.
    pub coefficients: [f64; N],
    /// Their standard errors, `sqrt(s^2 diag((X'X)^-1))` with `s^2 = SSE / (n - N)`.
    pub standard_errors: [f64; N],
    /// The residual RMS, `sqrt(SSE / n)`.
    pub residual_rms: f64,
    /// Degrees of freedom of the residual, `n - N`.
    pub dof: usize,
}

/// The singular value decomposition of a matrix whose columns were scaled to unit norm (so
/// that the rank test does not depend on their units), and the scales.
struct ScaledSvd {
    svd: SVD<f64, nalgebra::Dyn, nalgebra::Dyn>,
    scales: Vec<f64>,
}

impl ScaledSvd {
    /// `None` when the columns are (numerically) linearly dependent: the smallest singular value
    /// of the scaled matrix is below `max(rows, columns) eps` times the largest (the rank test of
    /// LAPACK's and numpy's least squares).
    fn new(mut matrix: DMatrix<f64>) -> Option<Self> {
        let mut scales = Vec::with_capacity(matrix.ncols());
        for mut column in matrix.column_iter_mut() {
            let norm = column.norm();
            if !(norm.is_finite() && norm > 0.0) {
                return None;
            }
            column /= norm;
            scales.push(norm);
        }
        let (rows, columns) = matrix.shape();
        let svd = SVD::new(matrix, true, true);
        let largest = svd.singular_values.max();
        let smallest = svd.singular_values.min();
        let tolerance = rows.max(columns) as f64 * f64::EPSILON * largest;
        (smallest > tolerance).then_some(Self { svd, scales })
    }

    /// `diag((X'X)^-1)` of the unscaled matrix: `sum_j (V_ij / sigma_j)^2 / scale_i^2`.
    fn inverse_gram_diagonal(&self) -> Vec<f64> {
        let v_t = self.svd.v_t.as_ref().expect("V computed");
        let sigma = &self.svd.singular_values;
        self.scales
            .iter()
            .enumerate()
            .map(|(i, scale)| {
                let sum: f64 = (0..sigma.len())
                    .map(|j| (v_t[(j, i)] / sigma[j]).powi(2))
                    .sum();
                sum / (scale * scale)
            })
            .collect()
    }
}

/// Least squares of `y` on `N` regressors, one `(x, y)` per row, by SVD of the regressor
/// matrix (never the normal equations, which square its condition number). `None` when the rows
/// do not determine the coefficients (fewer rows than `N`, or dependent columns).
pub(super) fn least_squares<const N: usize>(rows: &[([f64; N], f64)]) -> Option<LinearFit<N>> {
    if rows.len() < N {
        return None;
    }
    let x = DMatrix::from_fn(rows.len(), N, |i, j| rows[i].0[j]);
    let y = DVector::from_iterator(rows.len(), rows.iter().map(|r| r.1));
    let scaled = ScaledSvd::new(x.clone())?;
    let solution = scaled.svd.solve(&y, 0.0).ok()?;
    let coefficients: [f64; N] = std::array::from_fn(|i| solution[i] / scaled.scales[i]);
    let fitted = &x * DVector::from_column_slice(&coefficients);
    let sse = (y - fitted).norm_squared();
    let dof = rows.len() - N;
    let s2 = sse / dof.max(1) as f64;
    let diagonal = scaled.inverse_gram_diagonal();
    Some(LinearFit {
        coefficients,
        standard_errors: std::array::from_fn(|i| (s2 * diagonal[i]).sqrt()),
        residual_rms: (sse / rows.len() as f64).sqrt(),
        dof,
    })
}

/// The variances of a nonlinear least-squares fit's parameters at its optimum, from the
/// Jacobian of the model (`n` rows, one column per parameter) and the residual variance `s2`:
/// `s2 diag((J'J)^-1)`, by SVD of `J`. Infinite where `J` is rank deficient.
pub(super) fn jacobian_variances(jacobian: DMatrix<f64>, s2: f64) -> Vec<f64> {
    let columns = jacobian.ncols();
    match ScaledSvd::new(jacobian) {
        Some(scaled) => scaled
            .inverse_gram_diagonal()
            .into_iter()
            .map(|d| s2 * d)
            .collect(),
        None => vec![f64::INFINITY; columns],
    }
}

/// A one-dimensional cost for argmin.
struct Scalar<F>(F);

impl<F: Fn(f64) -> f64> CostFunction for Scalar<F> {
    type Param = f64;
    type Output = f64;

    fn cost(&self, x: &f64) -> Result<f64, argmin::core::Error> {
        let c = (self.0)(*x);
        // A non-finite cost compares false both ways and would steer the search at random.
        Ok(if c.is_nan() { f64::INFINITY } else { c })
    }
}

/// The minimum of a unimodal `cost` over `[a, b]` by argmin's golden-section search, started
/// at the golden point `a + (2 - phi) (b - a)` so that its first bracket is the golden one, for
/// at most `iterations` narrowings (each `1 / phi` of the bracket, one new evaluation) or until
/// the bracket is below `1e-12` relative. `None` only if `[a, b]` is empty.
pub(super) fn golden_section(
    a: f64,
    b: f64,
    iterations: u64,
    cost: impl Fn(f64) -> f64,
) -> Option<f64> {
    const TWO_MINUS_PHI: f64 = 0.381_966_011_250_105_1;
    let solver = GoldenSectionSearch::new(a, b)
        .and_then(|s| s.with_tolerance(1e-12))
        .ok()?;
    let result = Executor::new(Scalar(cost), solver)
        .configure(|state| {
            state
                .param(a + TWO_MINUS_PHI * (b - a))
                .max_iters(iterations)
        })
        .timer(false)
        .run()
        .ok()?;
    result.state().get_best_param().copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two-sided 95 % quantiles of the usual tables.
    #[test]
    fn student_t_quantiles_match_the_tables() {
        for (dof, table) in [
            (1, 12.706),
            (2, 4.303),
            (5, 2.571),
            (10, 2.228),
            (30, 2.042),
            (120, 1.980),
        ] {
            assert!((t95(dof) - table).abs() < 5e-4, "dof {dof}: {}", t95(dof));
        }
        // Large degrees of freedom: the Cornish-Fisher expansion, exact to O(1/n^3), and the
        // CDF at the quantile.
        let z = 1.959_963_984_540_054f64;
        for dof in [20_000usize, 100_000, 1_000_000] {
            let n = dof as f64;
            let expansion = z
                + (z.powi(3) + z) / (4.0 * n)
                + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * n * n);
            assert!(
                (t95(dof) - expansion).abs() < 1e-8,
                "dof {dof}: {}",
                t95(dof)
            );
        }
        for dof in [3usize, 40, 5_000, 10_000, 10_001] {
            let t = StudentsT::new(0.0, 1.0, dof as f64).unwrap();
            assert!((t.cdf(t95(dof)) - 0.975).abs() < 1e-12, "dof {dof}");
        }
        assert_eq!(t95(0), f64::INFINITY);
    }

    /// A line through known points is recovered exactly, and the standard errors are those of
    /// the textbook formula for a straight line, `s / sqrt(Sxx)` for the slope.
    #[test]
    fn least_squares_recovers_a_line_and_its_standard_errors() {
        let noise = [0.3, -0.1, -0.4, 0.2, 0.5, -0.6, 0.1, 0.0];
        let rows: Vec<([f64; 2], f64)> = noise
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let x = i as f64;
                ([1.0, x], 2.0 + 0.5 * x + e)
            })
            .collect();
        let fit = least_squares(&rows).unwrap();
        let n = rows.len() as f64;
        let mean_x = (n - 1.0) / 2.0;
        let sxx: f64 = (0..rows.len()).map(|i| (i as f64 - mean_x).powi(2)).sum();
        let mean_y = rows.iter().map(|r| r.1).sum::<f64>() / n;
        let sxy: f64 = rows
            .iter()
            .enumerate()
            .map(|(i, r)| (i as f64 - mean_x) * (r.1 - mean_y))
            .sum();
        let slope = sxy / sxx;
        let intercept = mean_y - slope * mean_x;
        assert!((fit.coefficients[1] - slope).abs() < 1e-12);
        assert!((fit.coefficients[0] - intercept).abs() < 1e-12);
        let sse: f64 = rows
            .iter()
            .enumerate()
            .map(|(i, r)| (r.1 - intercept - slope * i as f64).powi(2))
            .sum();
        let s = (sse / (n - 2.0)).sqrt();
        assert!((fit.standard_errors[1] - s / sxx.sqrt()).abs() < 1e-12);
        let intercept_error = s * (1.0 / n + mean_x * mean_x / sxx).sqrt();
        assert!((fit.standard_errors[0] - intercept_error).abs() < 1e-12);
        assert_eq!(fit.dof, rows.len() - 2);
    }

    /// Columns of very different scale (as m, m s and s^2 in the friction fit) are no reason to
    /// refuse; dependent columns are.
    #[test]
    fn least_squares_refuses_dependent_columns_only() {
        let rows: Vec<([f64; 3], f64)> = (0..50)
            .map(|i| {
                let t = i as f64 * 1e-3;
                ([t * 1e-3, t * t, 1e4 * t.powi(3)], 1.0 + t)
            })
            .collect();
        assert!(least_squares(&rows).is_some());
        let dependent: Vec<([f64; 3], f64)> = (0..50)
            .map(|i| {
                let t = i as f64;
                ([t, 2.0 * t, t * t], t)
            })
            .collect();
        assert!(least_squares(&dependent).is_none());
        assert!(least_squares::<3>(&dependent[..2]).is_none());
    }

    #[test]
    fn golden_section_finds_a_parabola_minimum() {
        let x = golden_section(-3.0, 5.0, 100, |x| (x - 1.234).powi(2) + 7.0).unwrap();
        assert!((x - 1.234).abs() < 1e-7, "{x}");
        assert!(golden_section(1.0, 1.0, 10, |x| x).is_none());
    }

    /// For `y = a x` with known noise, `s2 (J'J)^-1 = s2 / sum x^2`.
    #[test]
    fn jacobian_variances_of_a_proportional_model() {
        let xs = [1.0, 2.0, 3.0, 4.0];
        let j = DMatrix::from_fn(4, 1, |i, _| xs[i]);
        let v = jacobian_variances(j, 2.0);
        assert!((v[0] - 2.0 / 30.0).abs() < 1e-15);
        let flat = DMatrix::from_fn(4, 2, |i, _| xs[i]);
        assert!(jacobian_variances(flat, 1.0)[0].is_infinite());
    }
}
