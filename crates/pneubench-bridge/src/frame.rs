//! The stage frame and its axes. Axis `i` moves along the unit vector `d_i` of the stage frame
//! (mm), so the stage's point is `p = sum_i q_i d_i` for axis positions `q_i` (mm, each axis's
//! own encoder reading). A target point `p` maps to the axis positions that come closest to it,
//! `q = (D^T D)^-1 D^T p` (`D` the 3 x n matrix of the directions): for orthogonal axes simply
//! `q_i = d_i . p`, and what lies outside the axes' span is ignored (the one-axis stage along x
//! takes a target's x and ignores its y and z). The directions must be linearly independent.

/// Directions of at most three axes in the stage frame, and the map from a point to them.
#[derive(Debug, Clone, PartialEq)]
pub struct StageFrame {
    directions: Vec<[f64; 3]>,
    /// `(D^T D)^-1 D^T`, one row per axis.
    projection: Vec<[f64; 3]>,
}

/// Why directions do not make a stage frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// A direction of (nearly) zero length or not finite.
    #[error("axis {0}'s direction is not a finite nonzero vector")]
    Zero(usize),
    /// Directions that do not span as many dimensions as there are axes.
    #[error(
        "the axes' directions are not linearly independent (two or more are parallel or coplanar)"
    )]
    Dependent,
    /// More than three axes.
    #[error("a stage has at most three translation axes, not {0}")]
    TooMany(usize),
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Inverse of a symmetric positive definite matrix of size 1 to 3 by Gauss-Jordan with partial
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

    /// A frame from the axes' directions (normalised here).
    pub fn new(directions: &[[f64; 3]]) -> Result<Self, FrameError> {
        if directions.len() > 3 {
            return Err(FrameError::TooMany(directions.len()));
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
        let inverse = invert(&gram).ok_or(FrameError::Dependent)?;
        let projection = inverse
            .iter()
            .map(|row| {
                core::array::from_fn(|k| row.iter().zip(&units).map(|(g, d)| g * d[k]).sum())
            })
            .collect();
        Ok(Self {
            directions: units,
            projection,
        })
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
            StageFrame::new(&[[1.0, 0.0, 0.0]; 4]),
            Err(FrameError::TooMany(4))
        );
    }
}
