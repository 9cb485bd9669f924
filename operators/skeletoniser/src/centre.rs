//! The skeleton's centre: the pixel of maximum closeness centrality (minimum sum of hop distances
//! to every other pixel) in the largest 8-connected component of the skeleton.

use garmentflow_types::{Mask, Pixel};
use petgraph::graph::{NodeIndex, UnGraph};
use petgraph::unionfind::UnionFind;

/// The skeleton as an unweighted 8-connected graph; node `i` is the `i`-th skeleton pixel in
/// row-major order.
pub struct SkeletonGraph {
    /// The graph; node weights are the pixels.
    pub graph: UnGraph<Pixel, ()>,
}

impl SkeletonGraph {
    /// Builds the graph of the set pixels of `skeleton`.
    pub fn new(skeleton: &Mask) -> Self {
        let mut graph = UnGraph::new_undirected();
        let Some((u0, v0, u1, v1)) = skeleton.bounding_box() else { return Self { graph } };
        // Node lookup over the bounding box only, with a one-pixel margin on the right and below.
        let (bw, bh) = ((u1 - u0 + 2) as usize, (v1 - v0 + 2) as usize);
        let mut node_at = vec![u32::MAX; bw * bh];
        let slot = |u: u32, v: u32| (v - v0) as usize * bw + (u - u0) as usize;
        for p in skeleton.pixels() {
            node_at[slot(p.u, p.v)] = graph.add_node(p).index() as u32;
        }
        // Each edge once: to the east, south-west, south and south-east neighbours.
        for n in graph.node_indices() {
            let p = graph[n];
            for (du, dv) in [(1i32, 0u32), (-1, 1), (0, 1), (1, 1)] {
                let Some(qu) = p.u.checked_add_signed(du).filter(|&u| u >= u0) else { continue };
                let m = node_at[slot(qu, p.v + dv)];
                if m != u32::MAX {
                    graph.add_edge(n, NodeIndex::new(m as usize), ());
                }
            }
        }
        Self { graph }
    }

    /// Nodes of the largest connected component, ascending; ties go to the component holding the
    /// first pixel in row-major order. Empty for an empty graph.
    pub fn largest_component(&self) -> Vec<NodeIndex> {
        let n = self.graph.node_count();
        let mut sets = UnionFind::<usize>::new(n);
        for e in self.graph.raw_edges() {
            sets.union(e.source().index(), e.target().index());
        }
        let labels = sets.into_labeling();
        let mut size = vec![0usize; n];
        let mut first = vec![usize::MAX; n];
        for (i, &l) in labels.iter().enumerate() {
            size[l] += 1;
            first[l] = first[l].min(i);
        }
        let best = (0..n).filter(|&l| size[l] > 0).min_by_key(|&l| (std::cmp::Reverse(size[l]), first[l]));
        match best {
            Some(b) => (0..n).filter(|&i| labels[i] == b).map(NodeIndex::new).collect(),
            None => Vec::new(),
        }
    }
}

/// The centre of a skeleton: in its largest component, the pixel with the minimum sum of hop
/// distances to all others (maximum closeness centrality), ties to the smallest `(v, u)`.
/// `None` for an empty skeleton.
pub fn skeleton_centre(skeleton: &Mask) -> Option<Pixel> {
    let sg = SkeletonGraph::new(skeleton);
    let component = sg.largest_component();
    let graph = CompactGraph::from_component(&sg.graph, &component);
    let best = graph.min_distance_sum_node()?;
    Some(sg.graph[component[best]])
}

/// The centre used when the skeleton is empty: the region pixel nearest the mean `(u, v)` of the
/// region's pixels (ties row-major). `None` for an empty region.
pub fn fallback_centre(region: &Mask) -> Option<Pixel> {
    let (mut su, mut sv, mut n) = (0.0f64, 0.0f64, 0usize);
    for p in region.pixels() {
        su += p.u as f64;
        sv += p.v as f64;
        n += 1;
    }
    if n == 0 {
        return None;
    }
    let (mu, mv) = (su / n as f64, sv / n as f64);
    let mut best: Option<(f64, Pixel)> = None;
    for p in region.pixels() {
        let d = (p.u as f64 - mu).powi(2) + (p.v as f64 - mv).powi(2);
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, p));
        }
    }
    best.map(|(_, p)| p)
}

/// A connected component in compressed adjacency form, nodes renumbered `0..n` in the same order.
struct CompactGraph {
    offsets: Vec<u32>,
    targets: Vec<u32>,
}

impl CompactGraph {
    fn from_component(graph: &UnGraph<Pixel, ()>, component: &[NodeIndex]) -> Self {
        let mut local = vec![u32::MAX; graph.node_count()];
        for (i, n) in component.iter().enumerate() {
            local[n.index()] = i as u32;
        }
        let mut offsets = Vec::with_capacity(component.len() + 1);
        let mut targets = Vec::new();
        offsets.push(0);
        for &n in component {
            targets.extend(graph.neighbors(n).map(|m| local[m.index()]));
            offsets.push(targets.len() as u32);
        }
        Self { offsets, targets }
    }

    fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    fn neighbours(&self, i: u32) -> &[u32] {
        &self.targets[self.offsets[i as usize] as usize..self.offsets[i as usize + 1] as usize]
    }

    /// Hop distances from `source` to every node.
    fn distances(&self, source: u32) -> Vec<u32> {
        let mut dist = vec![u32::MAX; self.len()];
        let mut queue = std::collections::VecDeque::with_capacity(self.len());
        dist[source as usize] = 0;
        queue.push_back(source);
        while let Some(x) = queue.pop_front() {
            let d = dist[x as usize] + 1;
            for &y in self.neighbours(x) {
                if dist[y as usize] == u32::MAX {
                    dist[y as usize] = d;
                    queue.push_back(y);
                }
            }
        }
        dist
    }

    /// Sum of hop distances from `source`, or `None` as soon as it is certain to exceed `limit`.
    fn distance_sum_bounded(&self, source: u32, limit: u64, seen: &mut [u32], stamp: u32) -> Option<u64> {
        let n = self.len() as u64;
        let mut frontier = vec![source];
        let mut next = Vec::new();
        seen[source as usize] = stamp;
        let (mut visited, mut sum, mut level) = (1u64, 0u64, 0u64);
        while !frontier.is_empty() {
            // Every node not reached yet is at least one level further out.
            if sum + (n - visited) * (level + 1) > limit {
                return None;
            }
            level += 1;
            next.clear();
            for &x in &frontier {
                for &y in self.neighbours(x) {
                    if seen[y as usize] != stamp {
                        seen[y as usize] = stamp;
                        next.push(y);
                    }
                }
            }
            visited += next.len() as u64;
            sum += next.len() as u64 * level;
            std::mem::swap(&mut frontier, &mut next);
        }
        Some(sum)
    }

    /// The node with the minimum sum of distances, ties to the lowest index.
    ///
    /// Exact, but avoids a breadth-first search from every node: distances from two far-apart
    /// nodes `a` and `b` give each node `x` the lower bound `Σ_y |d(a,x) − d(a,y)|` (and the same
    /// for `b`) by the triangle inequality. Nodes are tried in order of that bound, each search is
    /// cut off once it cannot beat the best so far, and the scan stops when no bound can.
    fn min_distance_sum_node(&self) -> Option<usize> {
        let n = self.len();
        if n <= 1 {
            return (n == 1).then_some(0);
        }
        let from_first = self.distances(0);
        let a = argmax(&from_first);
        let da = self.distances(a as u32);
        let b = argmax(&da);
        let db = self.distances(b as u32);
        let (la, lb) = (absolute_deviation_sums(&da), absolute_deviation_sums(&db));
        let bound: Vec<u64> = la.iter().zip(&lb).map(|(&x, &y)| x.max(y)).collect();

        let mut order: Vec<u32> = (0..n as u32).collect();
        order.sort_unstable_by_key(|&i| (bound[i as usize], i));
        let mut seen = vec![0u32; n];
        let mut best: Option<(u64, usize)> = None;
        for (k, &x) in order.iter().enumerate() {
            let x = x as usize;
            if let Some((best_sum, best_node)) = best {
                if (bound[x], x) > (best_sum, best_node) {
                    break; // sorted by bound: nothing later can win either
                }
            }
            // A tie with the best sum only wins with a lower index, so the limit allows equality then.
            let limit = match best {
                None => u64::MAX,
                Some((s, node)) if x < node => s,
                Some((s, _)) => s.saturating_sub(1),
            };
            if let Some(sum) = self.distance_sum_bounded(x as u32, limit, &mut seen, k as u32 + 1) {
                if best.is_none_or(|(s, node)| (sum, x) < (s, node)) {
                    best = Some((sum, x));
                }
            }
        }
        best.map(|(_, node)| node)
    }
}

fn argmax(values: &[u32]) -> usize {
    values.iter().enumerate().max_by_key(|&(i, &d)| (d, std::cmp::Reverse(i))).map_or(0, |(i, _)| i)
}

/// For each `i`, `Σ_j |values[i] − values[j]|`, in O(n + max) with a histogram.
fn absolute_deviation_sums(values: &[u32]) -> Vec<u64> {
    let max = values.iter().copied().max().unwrap_or(0) as usize;
    let mut count = vec![0u64; max + 2];
    for &v in values {
        count[v as usize] += 1;
    }
    let total_n = values.len() as u64;
    let total_sum: u64 = values.iter().map(|&v| v as u64).sum();
    // below[t] = (number, sum) of values < t
    let (mut below_n, mut below_sum) = (vec![0u64; max + 2], vec![0u64; max + 2]);
    for t in 1..=max + 1 {
        below_n[t] = below_n[t - 1] + count[t - 1];
        below_sum[t] = below_sum[t - 1] + count[t - 1] * (t as u64 - 1);
    }
    values
        .iter()
        .map(|&v| {
            let t = v as u64;
            let (bn, bs) = (below_n[v as usize], below_sum[v as usize]);
            let (an, asum) = (total_n - bn, total_sum - bs); // values ≥ t
            (bn * t - bs) + (asum - an * t)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: a full breadth-first search from every node.
    fn brute_centre(g: &CompactGraph) -> usize {
        (0..g.len()).min_by_key(|&i| (g.distances(i as u32).iter().map(|&d| d as u64).sum::<u64>(), i)).unwrap()
    }

    #[test]
    fn deviation_sums() {
        assert_eq!(absolute_deviation_sums(&[0, 1, 3]), vec![4, 3, 5]);
    }

    #[test]
    fn pruned_search_matches_brute_force_on_random_skeleton_like_graphs() {
        let mut state = 12345u64;
        let mut rnd = |n: u64| {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) % n
        };
        for _ in 0..200 {
            let (w, h) = (rnd(20) as u32 + 2, rnd(20) as u32 + 2);
            let mut m = Mask::empty(w, h);
            // random walks: paths, branches and small cycles
            for _ in 0..rnd(4) + 1 {
                let (mut u, mut v) = (rnd(w as u64) as i64, rnd(h as u64) as i64);
                for _ in 0..rnd(40) + 1 {
                    m.set(Pixel::new(u as u32, v as u32), true);
                    u = (u + rnd(3) as i64 - 1).clamp(0, w as i64 - 1);
                    v = (v + rnd(3) as i64 - 1).clamp(0, h as i64 - 1);
                }
            }
            let sg = SkeletonGraph::new(&m);
            let comp = sg.largest_component();
            let g = CompactGraph::from_component(&sg.graph, &comp);
            assert_eq!(g.min_distance_sum_node(), Some(brute_centre(&g)), "\n{}", m.to_text());
        }
    }
}
