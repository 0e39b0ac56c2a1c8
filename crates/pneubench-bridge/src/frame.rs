//! The stage frame and its axes. Axis `i` moves along the unit vector `d_i` of the stage frame
//! (mm), so the stage's point is `p = sum_i q_i d_i` for axis positions `q_i` (mm, each axis's
//! own encoder reading). A target point `p` maps to axis positions as follows (`D` the 3 x n
//! matrix of the directions):
//!
//! - Linearly independent directions (one to three axes): the positions that come closest to
//!   it, `q = (D^T D)^-1 D^T p`: for orthogonal axes simply `q_i = d_i . p`, and what lies
//!   outside the axes' span is ignored (the one-axis stage along x takes a target's x and
//!   ignores its y and z).
//! - More axes than the dimensions they span (a redundant axis, such as a fourth axis that
//!   inserts a needle along the gantry's z): `D q = p` has a line (or more) of solutions, and
//!   the frame takes the one of least weighted norm, `min sum_i q_i^2 / w_i` subject to
//!   `D q = p`: `q = W D^T (D W D^T)^-1 p` (`W = diag(w_i)`, each axis's `share`, default 1),
//!   the weighted pseudo-inverse of redundant manipulators. Two axes along z with equal shares
//!   take half of a target's z each; a share of 3 against 1 takes three quarters. The
//!   directions must then span all three dimensions (`D W D^T` invertible): a redundant axis
//!   in a stage that does not reach every point is refused.
//!
//! Both maps are linear, so a straight line of axis positions is a straight line of the stage
//! (the coordinated move of [`crate::stage::plan_coordinated`]).

/// Most axes of a stage: the converter board's 8 valve channels, two per axis.
pub const MAX_AXES: usize = 4;

/// Directions of at most [`MAX_AXES`] axes in the stage frame, and the map from a point to
/// them.
#[derive(Debug, Clone, PartialEq)]
pub struct StageFrame {
    directions: Vec<[f64; 3]>,
    /// `(D^T D)^-1 D^T` (independent axes) or `W D^T (D W D^T)^-1` (redundant), one row per
    /// axis.
    projection: Vec<[f64; 3]>,
}

/// Why directions do not make a stage frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// A direction of (nearly) zero length or not finite.
    #[error("axis {0}'s direction is not a finite nonzero vector")]
    Zero(usize),
    /// Directions that do not span as many dimensions as there are axes, nor all three.
    #[error(
        "the axes' directions are not linearly independent (two or more are parallel or coplanar), and do not span all three dimensions either (a redundant axis needs a stage that reaches every point)"
    )]
    Dependent,
    /// More than [`MAX_AXES`] axes.
    #[error("a stage has at most 4 axes (8 valve channels, two per axis), not {0}")]
    TooMany(usize),
    /// A share that is not a finite number above 0.
    #[error("axis {0}'s share is not a finite number above 0")]
    Share(usize),
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Inverse of a symmetric positive definite matrix of size 1 to 4 by Gauss-Jordan with partial
/// pivoting; `None` when its determinant relative to its scale is below 1e-9.
fn invert(m: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = m.len();
    let mut a: Vec<Vec<f64>> = m.to_vec();
    let mut inv: Vec<Vec<f64>> = (0..n)
        .map(|r| (0..n).map(|c| f64::from(u8::from(r == c))).collect())
        .collect();
    let mut det = 1.0;
    for col in 0..n {
        let pivot = (col..n).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
        a.swap(col, pivot);
        inv.swap(col, pivot);
        let p = a[col][col];
        det *= p;
        if p.abs() < 1e-12 {
            return None;
        }
        for c in 0..n {
            a[col][c] /= p;
            inv[col][c] /= p;
        }
        for r in 0..n {
            if r != col {
                let f = a[r][col];
                for c in 0..n {
                    a[r][c] -= f * a[col][c];
                    inv[r][c] -= f * inv[col][c];
                }
            }
        }
    }
    // Unit directions: the Gram determinant is the squared volume they span, at most 1.
    (det.abs() >= 1e-9).then_some(inv)
}

impl StageFrame {
    /// The frame of the one-axis stage: axis 1 along stage x.
    pub fn one_axis() -> Self {
        Self::new(&[[1.0, 0.0, 0.0]]).unwrap_or_else(|_| unreachable!("x is a direction"))
    }

    /// A frame from the axes' directions (normalised here), every share 1.
    pub fn new(directions: &[[f64; 3]]) -> Result<Self, FrameError> {
        Self::with_shares(directions, &vec![1.0; directions.len()])
    }

    /// A frame from the axes' directions (normalised here) and their shares of a redundant
    /// motion (`w_i` of the module's map; they matter only when the axes are redundant).
    pub fn with_shares(directions: &[[f64; 3]], shares: &[f64]) -> Result<Self, FrameError> {
        if directions.len() > MAX_AXES {
            return Err(FrameError::TooMany(directions.len()));
        }
        if let Some(i) = (0..directions.len())
            .find(|&i| !shares.get(i).is_some_and(|w| w.is_finite() && *w > 0.0))
        {
            return Err(FrameError::Share(i + 1));
        }
        let mut units = Vec::with_capacity(directions.len());
        for (i, d) in directions.iter().enumerate() {
            let norm = dot(d, d).sqrt();
            if !norm.is_finite() || norm < 1e-9 {
                return Err(FrameError::Zero(i + 1));
            }
            units.push(d.map(|v| v / norm));
        }
        let gram: Vec<Vec<f64>> = units
            .iter()
            .map(|a| units.iter().map(|b| dot(a, b)).collect())
            .collect();
        let projection = match invert(&gram) {
            Some(inverse) => inverse
                .iter()
                .map(|row| {
                    core::array::from_fn(|k| row.iter().zip(&units).map(|(g, d)| g * d[k]).sum())
                })
                .collect(),
            None => Self::redundant(&units, shares)?,
        };
        Ok(Self {
            directions: units,
            projection,
        })
    }

    /// Rows of `W D^T (D W D^T)^-1` for redundant axes spanning all three dimensions.
    fn redundant(units: &[[f64; 3]], shares: &[f64]) -> Result<Vec<[f64; 3]>, FrameError> {
        let weighted: Vec<Vec<f64>> = (0..3)
            .map(|r| {
                (0..3)
                    .map(|c| units.iter().zip(shares).map(|(d, w)| w * d[r] * d[c]).sum())
                    .collect()
            })
            .collect();
        // Scaled by the largest share so that the determinant test is on unit directions.
        let scale = shares.iter().copied().fold(0.0, f64::max);
        let scaled: Vec<Vec<f64>> = weighted
            .iter()
            .map(|row| row.iter().map(|v| v / scale).collect())
            .collect();
        let inverse = invert(&scaled).ok_or(FrameError::Dependent)?;
        Ok(units
            .iter()
            .zip(shares)
            .map(|(d, w)| {
                core::array::from_fn(|k| (0..3).map(|r| w / scale * d[r] * inverse[r][k]).sum())
            })
            .collect())
    }

    /// Number of axes.
    pub fn axes(&self) -> usize {
        self.directions.len()
    }

    /// The unit direction of axis `i` (0-based).
    pub fn direction(&self, i: usize) -> [f64; 3] {
        self.directions[i]
    }

    /// The axis positions closest to a stage point, mm.
    pub fn to_axes(&self, p_mm: [f64; 3]) -> Vec<f64> {
        self.projection.iter().map(|row| dot(row, &p_mm)).collect()
    }

    /// The stage point of axis positions `q_mm` (missing ones taken as 0), mm.
    pub fn to_stage(&self, q_mm: &[f64]) -> [f64; 3] {
        core::array::from_fn(|k| {
            self.directions
                .iter()
                .zip(q_mm)
                .map(|(d, q)| d[k] * q)
                .sum()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orthogonal_axes_take_their_components_and_map_back() {
        let f = StageFrame::new(&[[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, -1.0]]).unwrap();
        let q = f.to_axes([10.0, 20.0, 30.0]);
        assert!((q[0] - 10.0).abs() < 1e-12 && (q[1] - 20.0).abs() < 1e-12);
        assert!((q[2] + 30.0).abs() < 1e-12);
        assert_eq!(f.to_stage(&q), [10.0, 20.0, 30.0]);
        // One axis along x ignores y and z.
        assert_eq!(StageFrame::one_axis().to_axes([5.0, 7.0, -3.0]), [5.0]);
    }

    #[test]
    fn oblique_axes_reach_every_point_of_their_span() {
        let f = StageFrame::new(&[[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]).unwrap();
        let p = [3.0, 4.0, 0.0];
        let back = f.to_stage(&f.to_axes(p));
        for k in 0..3 {
            assert!((back[k] - p[k]).abs() < 1e-12, "{back:?}");
        }
        // Off the plane: the nearest point of it.
        let back = f.to_stage(&f.to_axes([3.0, 4.0, 9.0]));
        assert!((back[2]).abs() < 1e-12 && (back[1] - 4.0).abs() < 1e-12);
    }

    #[test]
    fn dependent_and_zero_directions_are_refused() {
        assert_eq!(
            StageFrame::new(&[[1.0, 0.0, 0.0], [-2.0, 0.0, 0.0]]),
            Err(FrameError::Dependent)
        );
        assert_eq!(
            StageFrame::new(&[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]),
            Err(FrameError::Dependent)
        );
        assert_eq!(
            StageFrame::new(&[[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
            Err(FrameError::Zero(2))
        );
        assert_eq!(
            StageFrame::new(&[[1.0, 0.0, 0.0]; 5]),
            Err(FrameError::TooMany(5))
        );
        // Redundant but not spanning the space: four axes in a plane.
        assert_eq!(
            StageFrame::new(&[
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [1.0, 1.0, 0.0],
                [1.0, -1.0, 0.0]
            ]),
            Err(FrameError::Dependent)
        );
        assert_eq!(
            StageFrame::with_shares(&[[1.0, 0.0, 0.0]], &[0.0]),
            Err(FrameError::Share(1))
        );
    }

    #[test]
    fn a_redundant_axis_shares_the_motion_by_its_weight() {
        let gantry = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let along_z = [gantry[0], gantry[1], gantry[2], [0.0, 0.0, 1.0]];
        let f = StageFrame::new(&along_z).unwrap();
        let q = f.to_axes([10.0, 20.0, 30.0]);
        for (got, want) in q.iter().zip([10.0, 20.0, 15.0, 15.0]) {
            assert!((got - want).abs() < 1e-12, "{q:?}");
        }
        let f = StageFrame::with_shares(&along_z, &[1.0, 1.0, 1.0, 3.0]).unwrap();
        let q = f.to_axes([10.0, 20.0, 40.0]);
        assert!(
            (q[2] - 10.0).abs() < 1e-12 && (q[3] - 30.0).abs() < 1e-12,
            "{q:?}"
        );
        // An oblique insertion axis: every point is reached exactly, and the solution is the
        // one of least norm (orthogonal to the null space of D).
        let oblique = [gantry[0], gantry[1], gantry[2], [0.0, 0.6, 0.8]];
        let f = StageFrame::new(&oblique).unwrap();
        for p in [[10.0, 20.0, 30.0], [-5.0, 70.0, 2.5]] {
            let q = f.to_axes(p);
            let back = f.to_stage(&q);
            for k in 0..3 {
                assert!((back[k] - p[k]).abs() < 1e-12, "{back:?} {p:?}");
            }
            let null = [0.0, -0.6, -0.8, 1.0];
            let along: f64 = q.iter().zip(null).map(|(a, b)| a * b).sum();
            assert!(along.abs() < 1e-12, "{q:?}");
        }
    }
}
