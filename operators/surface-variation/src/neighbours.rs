//! Exact k-nearest-neighbour queries over a point cloud, ordered by (distance², index).

use std::num::NonZero;

use garmentflow_types::Point3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};

/// Squared Euclidean distance, summed x, y, z in that order (the order fixes the rounding, and so
/// which of two nearly equidistant points comes first).
#[inline]
pub fn distance_squared(a: &Point3, b: &Point3) -> f64 {
    let (dx, dy, dz) = (a.x - b.x, a.y - b.y, a.z - b.z);
    dx * dx + dy * dy + dz * dz
}

/// A k-d tree over a cloud, answering k-nearest-neighbour queries exactly: results are the `k`
/// smallest `(distance², index)` pairs, so ties between equidistant points go to the lower index.
pub struct CloudIndex<'a> {
    points: &'a [Point3],
    tree: Option<ImmutableKdTree<f64, 3>>,
}

impl<'a> CloudIndex<'a> {
    /// Indexes `points` (at most `u32::MAX` of them).
    pub fn new(points: &'a [Point3]) -> Self {
        let coords: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        // The tree is only needed when a query can leave points out.
        let tree = (points.len() > 1).then(|| ImmutableKdTree::new_from_slice(&coords).ok()).flatten();
        Self { points, tree }
    }

    /// The indexed points.
    pub fn points(&self) -> &'a [Point3] {
        self.points
    }

    /// Indices of the `min(k, len)` points nearest to `query`, ordered by `(distance², index)`.
    pub fn nearest(&self, query: &Point3, k: usize) -> Vec<u32> {
        let n = self.points.len();
        let k = k.min(n);
        if k == 0 {
            return Vec::new();
        }
        let tree = match &self.tree {
            Some(tree) if k < n => tree,
            _ => return self.ranked((0..n as u32).collect(), query, k),
        };
        let q = [query.x, query.y, query.z];
        // One extra neighbour tells whether the k-th distance is shared with points left out.
        let found = tree.query(&q).nearest_n::<SquaredEuclidean<f64>>(NonZero::new(k + 1).unwrap()).execute();
        let mut ranked: Vec<(f64, u32)> =
            found.iter().map(|r| (distance_squared(query, &self.points[r.item as usize]), r.item)).collect();
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let kth = ranked[k - 1].0;
        let next = ranked.get(k).map_or(f64::INFINITY, |r| r.0);
        if next > kth * (1.0 + 1e-9) + 1e-300 {
            return ranked[..k].iter().map(|r| r.1).collect();
        }
        // A tie (or near tie) at the boundary: take every point up to the k-th distance and rank exactly.
        let reach = kth * (1.0 + 1e-6) + 1e-300;
        let within = tree.query(&q).within::<SquaredEuclidean<f64>>(reach).execute();
        self.ranked(within.iter().map(|r| r.item).collect(), query, k)
    }

    fn ranked(&self, candidates: Vec<u32>, query: &Point3, k: usize) -> Vec<u32> {
        let mut ranked: Vec<(f64, u32)> =
            candidates.into_iter().map(|i| (distance_squared(query, &self.points[i as usize]), i)).collect();
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        ranked.truncate(k);
        ranked.into_iter().map(|r| r.1).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(points: &[Point3], q: &Point3, k: usize) -> Vec<u32> {
        let mut all: Vec<(f64, u32)> =
            points.iter().enumerate().map(|(i, p)| (distance_squared(q, p), i as u32)).collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.into_iter().take(k).map(|r| r.1).collect()
    }

    #[test]
    fn equals_brute_force_including_ties_on_a_lattice() {
        // A flat lattice: many equal distances and many equal coordinates on an axis.
        let pts: Vec<Point3> =
            (0..400).map(|i| Point3::new((i % 20) as f64 * 0.003, (i / 20) as f64 * 0.003, 0.7)).collect();
        let idx = CloudIndex::new(&pts);
        for (qi, k) in [(0usize, 1usize), (210, 50), (399, 9), (57, 400), (57, 1000), (123, 4)] {
            assert_eq!(idx.nearest(&pts[qi], k), brute(&pts, &pts[qi], k), "query {qi} k {k}");
        }
        let off = Point3::new(0.0301, 0.0299, 0.7);
        assert_eq!(idx.nearest(&off, 13), brute(&pts, &off, 13));
    }

    #[test]
    fn duplicates_and_tiny_clouds() {
        let pts = vec![Point3::new(1.0, 1.0, 1.0); 70];
        let idx = CloudIndex::new(&pts);
        assert_eq!(idx.nearest(&Point3::zeros(), 50), (0..50).collect::<Vec<u32>>());
        let one = [Point3::zeros()];
        assert_eq!(CloudIndex::new(&one).nearest(&Point3::zeros(), 50), vec![0]);
        assert!(CloudIndex::new(&[]).nearest(&Point3::zeros(), 5).is_empty());
    }
}
