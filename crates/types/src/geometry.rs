//! Points and poses, in metres and unit quaternions.

use nalgebra::{UnitQuaternion, Vector3};

/// A 3-D point or direction in metres.
pub type Point3 = Vector3<f64>;

/// A rigid pose: `p_parent = rotation · p_child + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position of the child frame's origin in the parent frame, metres.
    pub translation: Point3,
    /// Orientation of the child frame in the parent frame.
    pub rotation: UnitQuaternion<f64>,
}

impl Pose {
    /// The identity pose.
    pub fn identity() -> Self {
        Self { translation: Point3::zeros(), rotation: UnitQuaternion::identity() }
    }

    /// Maps a point from the child frame into the parent frame.
    pub fn transform_point(&self, p: &Point3) -> Point3 {
        self.rotation * p + self.translation
    }

    /// The quaternion as `[x, y, z, w]` in the hemisphere `w ≥ 0`, the convention of our outputs.
    pub fn rotation_xyzw(&self) -> [f64; 4] {
        quaternion_xyzw(&self.rotation)
    }
}

/// A unit quaternion as `[x, y, z, w]`, sign chosen so that `w ≥ 0`.
pub fn quaternion_xyzw(q: &UnitQuaternion<f64>) -> [f64; 4] {
    let c = q.coords; // nalgebra stores [i, j, k, w]
    if c.w < 0.0 {
        [-c.x, -c.y, -c.z, -c.w]
    } else {
        [c.x, c.y, c.z, c.w]
    }
}

/// Principal components of a set of points: mean, eigenvalues ascending (clamped at 0) and the
/// matching unit eigenvectors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pca {
    /// Mean of the points.
    pub mean: Point3,
    /// Eigenvalues `l0 ≤ l1 ≤ l2` of the covariance `Σ(p−μ)(p−μ)ᵀ / n`, each at least 0.
    pub eigenvalues: [f64; 3],
    /// Unit eigenvectors `v0, v1, v2` for those eigenvalues.
    pub eigenvectors: [Point3; 3],
}

impl Pca {
    /// PCA of `points` (in the given order: the sums are sequential, which fixes the rounding).
    /// `None` for no points.
    pub fn of<'a>(points: impl IntoIterator<Item = &'a Point3> + Clone) -> Option<Self> {
        let mut n = 0usize;
        let mut sum = Point3::zeros();
        for p in points.clone() {
            sum += p;
            n += 1;
        }
        if n == 0 {
            return None;
        }
        let nf = n as f64;
        let mean = sum / nf;
        let mut c = nalgebra::Matrix3::<f64>::zeros();
        for p in points {
            let d = p - mean;
            c += d * d.transpose();
        }
        c /= nf;
        let eig = nalgebra::SymmetricEigen::new(c);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let eigenvalues = order.map(|i| eig.eigenvalues[i].max(0.0));
        let eigenvectors = order.map(|i| eig.eigenvectors.column(i).normalize());
        Some(Self { mean, eigenvalues, eigenvectors })
    }

    /// Surface variation `l0 / (l0 + l1 + l2)` (Pauly et al. 2002); 0 when all eigenvalues are 0.
    pub fn surface_variation(&self) -> f64 {
        let [l0, l1, l2] = self.eigenvalues;
        let total = l0 + l1 + l2;
        if total > 0.0 {
            l0 / total
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pca_of_a_flat_patch_has_the_plane_normal_first() {
        let pts: Vec<Point3> =
            (0..25).map(|i| Point3::new((i % 5) as f64 * 0.01, (i / 5) as f64 * 0.02, 0.5)).collect();
        let pca = Pca::of(&pts).unwrap();
        assert!(pca.eigenvalues[0].abs() < 1e-15);
        assert!(pca.eigenvalues[0] <= pca.eigenvalues[1] && pca.eigenvalues[1] <= pca.eigenvalues[2]);
        assert!((pca.eigenvectors[0].z.abs() - 1.0).abs() < 1e-9);
        assert!((pca.eigenvectors[2].y.abs() - 1.0).abs() < 1e-9, "largest spread is along y");
        assert!(pca.surface_variation() < 1e-12);
        assert!(Pca::of(&[] as &[Point3]).is_none());
        assert_eq!(Pca::of(&[Point3::new(1.0, 2.0, 3.0)]).unwrap().surface_variation(), 0.0);
    }
}
