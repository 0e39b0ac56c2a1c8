//! The registration: the affine map from the image frame (RAS, mm, as 3D Slicer sends targets)
//! to the stage frame (mm), `p_stage = A p_image + t`, given as the 4x4 homogeneous matrix
//! `[[A, t], [0 0 0 1]]`. The stage pose goes back through the inverse,
//! `p_image = A^-1 (p_stage - t)`.

/// An invertible affine map, image to stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Registration {
    forward: [[f64; 4]; 4],
    inverse: [[f64; 4]; 4],
}

impl Registration {
    /// The identity: image and stage frames coincide.
    pub const IDENTITY: Self = Self {
        forward: IDENTITY,
        inverse: IDENTITY,
    };

    /// From a 4x4 row-major matrix: finite, last row 0 0 0 1, linear part not singular.
    pub fn new(matrix: [[f64; 4]; 4]) -> Result<Self, &'static str> {
        if matrix.iter().flatten().any(|v| !v.is_finite()) {
            return Err("not finite");
        }
        if matrix[3] != [0.0, 0.0, 0.0, 1.0] {
            return Err("the last row must be 0 0 0 1");
        }
        let a = |r: usize, c: usize| matrix[r][c];
        // Cofactors of the 3x3 linear part.
        let cof = [
            [
                a(1, 1) * a(2, 2) - a(1, 2) * a(2, 1),
                a(1, 2) * a(2, 0) - a(1, 0) * a(2, 2),
                a(1, 0) * a(2, 1) - a(1, 1) * a(2, 0),
            ],
            [
                a(0, 2) * a(2, 1) - a(0, 1) * a(2, 2),
                a(0, 0) * a(2, 2) - a(0, 2) * a(2, 0),
                a(0, 1) * a(2, 0) - a(0, 0) * a(2, 1),
            ],
            [
                a(0, 1) * a(1, 2) - a(0, 2) * a(1, 1),
                a(0, 2) * a(1, 0) - a(0, 0) * a(1, 2),
                a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0),
            ],
        ];
        let det = a(0, 0) * cof[0][0] + a(0, 1) * cof[0][1] + a(0, 2) * cof[0][2];
        if det.abs() < 1e-9 {
            return Err("the linear part is singular");
        }
        let mut inverse = IDENTITY;
        for r in 0..3 {
            for c in 0..3 {
                inverse[r][c] = cof[c][r] / det;
            }
        }
        for row in inverse.iter_mut().take(3) {
            row[3] = -(0..3).map(|c| row[c] * matrix[c][3]).sum::<f64>();
        }
        Ok(Self {
            forward: matrix,
            inverse,
        })
    }

    /// A point of the image frame in the stage frame, mm.
    pub fn image_to_stage(&self, p_mm: [f64; 3]) -> [f64; 3] {
        apply(&self.forward, p_mm)
    }

    /// A point of the stage frame in the image frame, mm.
    pub fn stage_to_image(&self, p_mm: [f64; 3]) -> [f64; 3] {
        apply(&self.inverse, p_mm)
    }

    /// The image-frame pose of the stage frame translated to `p_stage_mm`: the inverse map
    /// composed with that translation, as the upper 3x4 of a homogeneous matrix.
    pub fn stage_pose_in_image(&self, p_stage_mm: [f64; 3]) -> [[f64; 4]; 3] {
        let origin = self.stage_to_image(p_stage_mm);
        let mut pose = [[0.0; 4]; 3];
        for r in 0..3 {
            pose[r][..3].copy_from_slice(&self.inverse[r][..3]);
            pose[r][3] = origin[r];
        }
        pose
    }
}

const IDENTITY: [[f64; 4]; 4] = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

fn apply(m: &[[f64; 4]; 4], p: [f64; 3]) -> [f64; 3] {
    core::array::from_fn(|r| m[r][0] * p[0] + m[r][1] * p[1] + m[r][2] * p[2] + m[r][3])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_undoes_a_rigid_and_an_affine_map() {
        let (s, c) = (0.6f64, 0.8f64);
        for matrix in [
            [
                [c, -s, 0.0, 10.0],
                [s, c, 0.0, -5.0],
                [0.0, 0.0, 1.0, 2.5],
                [0.0, 0.0, 0.0, 1.0],
            ],
            [
                [2.0, 0.3, 0.0, 1.0],
                [0.0, 0.5, 0.1, 0.0],
                [0.2, 0.0, 1.5, -7.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
        ] {
            let r = Registration::new(matrix).unwrap();
            for p in [[0.0, 0.0, 0.0], [12.0, -40.0, 3.5], [-100.0, 7.0, 55.0]] {
                let back = r.stage_to_image(r.image_to_stage(p));
                for i in 0..3 {
                    assert!((back[i] - p[i]).abs() < 1e-9, "{back:?} {p:?}");
                }
            }
        }
    }

    #[test]
    fn a_rotation_about_z_maps_image_y_to_stage_x() {
        // Stage x is image +y: A = [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], offset 5 mm.
        let r = Registration::new([
            [0.0, 1.0, 0.0, 5.0],
            [-1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ])
        .unwrap();
        assert_eq!(r.image_to_stage([0.0, 30.0, 0.0]), [35.0, 0.0, 0.0]);
        let pose = r.stage_pose_in_image([35.0, 0.0, 0.0]);
        assert_eq!([pose[0][3], pose[1][3], pose[2][3]], [0.0, 30.0, 0.0]);
    }
}
