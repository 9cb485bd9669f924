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
///
/// The tree can cover the whole cloud ([`CloudIndex::new`]) or only the part within a radius of a
/// centre ([`CloudIndex::around`]), which is much cheaper to build when every query lies near that
/// centre. Answers are exact either way: a local answer is only returned when its neighbourhood
/// provably lies inside the indexed ball, and otherwise the query falls back to a full scan.
pub struct CloudIndex<'a> {
    points: &'a [Point3],
    tree: Option<ImmutableKdTree<f64, 3>>,
    /// For a local index: the global index of each tree item, and the indexed ball.
    local: Option<(Vec<u32>, Point3, f64)>,
}

impl<'a> CloudIndex<'a> {
    /// Indexes all of `points` (at most `u32::MAX` of them).
    pub fn new(points: &'a [Point3]) -> Self {
        Self { points, tree: build_tree(points.iter()), local: None }
    }

    /// Indexes the points within `radius` of `centre`; queries near the centre are answered from
    /// that part of the cloud alone.
    pub fn around(points: &'a [Point3], centre: &Point3, radius: f64) -> Self {
        let r2 = radius * radius;
        let items: Vec<u32> =
            (0..points.len() as u32).filter(|&i| distance_squared(centre, &points[i as usize]) <= r2).collect();
        if items.len() == points.len() {
            return Self::new(points);
        }
        let tree = build_tree(items.iter().map(|&i| &points[i as usize]));
        Self { points, tree, local: Some((items, *centre, radius)) }
    }

    /// The indexed cloud.
    pub fn points(&self) -> &'a [Point3] {
        self.points
    }

    /// Indices of the `min(k, len)` points nearest to `query`, ordered by `(distance², index)`.
    pub fn nearest(&self, query: &Point3, k: usize) -> Vec<u32> {
        let k = k.min(self.points.len());
        if k == 0 {
            return Vec::new();
        }
        match &self.local {
            None => self.nearest_in_tree(query, k, self.points.len(), |i| i),
            Some((items, centre, radius)) => {
                if k <= items.len() {
                    let found = self.nearest_in_tree(query, k, items.len(), |i| items[i as usize]);
                    let reach = distance_squared(query, &self.points[found[k - 1] as usize]).sqrt();
                    // The closed ball of the answer must lie inside the indexed ball (with a margin
                    // for rounding), or a point outside the index could be nearer.
                    if (query - centre).norm() + reach <= radius * (1.0 - 1e-9) {
                        return found;
                    }
                }
                nearest_by_scan(self.points, query, k)
            }
        }
    }

    /// The k nearest among the `size` tree items, `to_global` mapping tree items to cloud indices.
    fn nearest_in_tree(&self, query: &Point3, k: usize, size: usize, to_global: impl Fn(u32) -> u32) -> Vec<u32> {
        let tree = match &self.tree {
            Some(tree) if k < size => tree,
            _ => return rank(self.points, (0..size as u32).map(&to_global), query, k),
        };
        let q = [query.x, query.y, query.z];
        // One extra neighbour tells whether the k-th distance is shared with points left out.
        let found = tree.query(&q).nearest_n::<SquaredEuclidean<f64>>(NonZero::new(k + 1).unwrap()).execute();
        let mut ranked: Vec<(f64, u32)> = found
            .iter()
            .map(|r| {
                let g = to_global(r.item);
                (distance_squared(query, &self.points[g as usize]), g)
            })
            .collect();
        ranked.sort_unstable_by(by_distance_then_index);
        let kth = ranked[k - 1].0;
        let next = ranked.get(k).map_or(f64::INFINITY, |r| r.0);
        if next > kth * (1.0 + 1e-9) + 1e-300 {
            return ranked[..k].iter().map(|r| r.1).collect();
        }
        // A tie (or near tie) at the boundary: take every point up to the k-th distance and rank exactly.
        let reach = kth * (1.0 + 1e-6) + 1e-300;
        let within = tree.query(&q).within::<SquaredEuclidean<f64>>(reach).execute();
        rank(self.points, within.iter().map(|r| to_global(r.item)), query, k)
    }
}

/// The order of every neighbour list: distance², then index.
fn by_distance_then_index(a: &(f64, u32), b: &(f64, u32)) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
}

/// The `k` of `candidates` (cloud indices) nearest to `query`, ordered by `(distance², index)`.
fn rank(points: &[Point3], candidates: impl Iterator<Item = u32>, query: &Point3, k: usize) -> Vec<u32> {
    let mut all: Vec<(f64, u32)> = candidates.map(|i| (distance_squared(query, &points[i as usize]), i)).collect();
    if k == 0 {
        return Vec::new();
    }
    if k < all.len() {
        all.select_nth_unstable_by(k - 1, by_distance_then_index);
        all.truncate(k);
    }
    all.sort_unstable_by(by_distance_then_index);
    all.into_iter().map(|r| r.1).collect()
}

/// The `min(k, len)` points nearest to `query` by a full scan, ordered by `(distance², index)`:
/// linear time, for one-off queries where building a tree would cost more.
pub fn nearest_by_scan(points: &[Point3], query: &Point3, k: usize) -> Vec<u32> {
    rank(points, 0..points.len() as u32, query, k.min(points.len()))
}

fn build_tree<'p>(points: impl Iterator<Item = &'p Point3>) -> Option<ImmutableKdTree<f64, 3>> {
    let coords: Vec<[f64; 3]> = points.map(|p| [p.x, p.y, p.z]).collect();
    // A tree is only useful when a query can leave points out.
    (coords.len() > 1).then(|| ImmutableKdTree::new_from_slice(&coords).ok()).flatten()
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
    fn local_index_and_scan_equal_brute_force() {
        let mut state = 99u64;
        let mut r = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        // A wavy sheet with quantised coordinates (ties) and a few far points.
        let mut pts: Vec<Point3> = (0..3000)
            .map(|_| {
                let (x, y) = ((r() * 100.0).round() * 0.003, (r() * 60.0).round() * 0.003);
                Point3::new(x, y, 0.7 + 0.01 * (x * 40.0).sin())
            })
            .collect();
        pts.push(Point3::new(5.0, 5.0, 5.0));
        let centre = pts[17];
        for radius in [0.01, 0.03, 0.1, 100.0] {
            let local = CloudIndex::around(&pts, &centre, radius);
            for q in [centre, pts[18], pts[2000], Point3::new(0.15, 0.09, 0.7)] {
                for k in [1, 12, 50, 4000] {
                    let want = brute(&pts, &q, k);
                    assert_eq!(local.nearest(&q, k), want, "radius {radius} k {k}");
                    assert_eq!(nearest_by_scan(&pts, &q, k), want);
                }
            }
        }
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
