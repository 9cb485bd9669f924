//! Surface variation of neighbourhoods and the choice of the most wrinkled point.

use garmentflow_types::{Pca, Point3};

use crate::neighbours::CloudIndex;

/// A cloud point scored by the surface variation of its neighbourhood.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    /// Index of the point in the cloud.
    pub index: u32,
    /// Surface variation `l0 / (l0 + l1 + l2)` of its neighbourhood.
    pub surface_variation: f64,
    /// Its `n` nearest points (itself included), ascending by cloud index.
    pub neighbourhood: Vec<u32>,
    /// PCA of that neighbourhood (the pose is derived from it).
    pub pca: Pca,
}

impl CloudIndex<'_> {
    /// Scores point `index` over its `n` nearest neighbours. The neighbourhood is summed in cloud
    /// order, so the result does not depend on the order the neighbours were found in.
    pub fn score(&self, index: u32, n: usize) -> Scored {
        let mut neighbourhood = self.nearest(&self.points()[index as usize], n);
        neighbourhood.sort_unstable();
        let pts = self.points();
        let pca = Pca::of(neighbourhood.iter().map(|&i| &pts[i as usize]))
            .expect("a neighbourhood holds at least the point itself");
        Scored { index, surface_variation: pca.surface_variation(), neighbourhood, pca }
    }
}

/// Among `candidates`, the point of maximum surface variation over `n` neighbours; ties go to the
/// lowest cloud index. `None` when there are no candidates.
pub fn best_by_surface_variation(index: &CloudIndex<'_>, candidates: &[u32], n: usize) -> Option<Scored> {
    let mut best: Option<Scored> = None;
    for &c in candidates {
        let s = index.score(c, n);
        let better = match &best {
            None => true,
            Some(b) => {
                s.surface_variation > b.surface_variation
                    || (s.surface_variation == b.surface_variation && s.index < b.index)
            }
        };
        if better {
            best = Some(s);
        }
    }
    best
}

/// The mean of the cloud, summed in order; `None` for an empty cloud.
pub fn centroid(points: &[Point3]) -> Option<Point3> {
    if points.is_empty() {
        return None;
    }
    let mut sum = Point3::zeros();
    for p in points {
        sum += p;
    }
    Some(sum / points.len() as f64)
}
