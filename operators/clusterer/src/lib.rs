//! Clusterer operator core: separates the segmented region into clusters of nearby pixels, keeps
//! the largest one and dilates it (paper §III-B-1, "Clustering").
//!
//! Clustering is single-linkage agglomerative clustering of pixel coordinates with a distance
//! threshold, which is exactly the connected components of the graph linking every two pixels
//! closer than the threshold (scikit-learn's `AgglomerativeClustering(distance_threshold=t,
//! linkage="single")`). We compute those components with a union-find over horizontal runs of
//! pixels instead of building the O(n²) dendrogram.

use garmentflow_types::{Mask, Pixel, Run};

/// The paper's threshold: pixels closer than 5 px belong to the same cluster.
pub const DEFAULT_DISTANCE_THRESHOLD: f64 = 5.0;

/// What the clusterer keeps of a mask.
#[derive(Debug, Clone)]
pub struct Clustering {
    /// Number of clusters found.
    pub clusters: usize,
    /// The kept (largest) cluster, before dilation.
    pub cluster: Mask,
    /// Pixels in the kept cluster, before dilation.
    pub cluster_pixels: usize,
    /// The kept cluster dilated once with a 3×3 square.
    pub dilated: Mask,
}

/// Clusters `mask`, keeps the largest cluster (tie: the one holding the first pixel in row-major
/// order) and dilates it; `None` when the mask is empty.
pub fn extract_largest_cluster(mask: &Mask, distance_threshold: f64) -> Option<Clustering> {
    let labels = ClusterLabels::compute(mask, distance_threshold)?;
    let cluster = labels.largest_cluster();
    let cluster_pixels = cluster.count();
    let dilated = dilate_3x3(&cluster);
    Some(Clustering { clusters: labels.cluster_count(), cluster, cluster_pixels, dilated })
}

/// Binary dilation with a 3×3 square, once; pixels outside the image count as 0.
pub fn dilate_3x3(mask: &Mask) -> Mask {
    let mut out = Mask::empty(mask.width, mask.height);
    for r in mask.runs() {
        let u0 = r.u0.saturating_sub(1);
        let u1 = (r.u1 + 1).min(mask.width);
        for v in r.v.saturating_sub(1)..=(r.v + 1).min(mask.height - 1) {
            out.fill_run(Run { v, u0, u1 });
        }
    }
    out
}

/// Cluster labels of the set pixels of a mask, held per horizontal run (a run is always inside
/// one cluster: its pixels are 1 px apart).
pub struct ClusterLabels {
    width: u32,
    height: u32,
    /// The runs of the mask in row-major order.
    runs: Vec<Run>,
    /// For each run, the index of its cluster's first run (which holds the cluster's first pixel).
    root: Vec<u32>,
}

impl ClusterLabels {
    /// Labels the set pixels of `mask`: two pixels are linked iff their Euclidean distance is
    /// below `distance_threshold`. `None` when the mask is empty.
    ///
    /// Two runs `dv` rows apart are linked iff the horizontal gap between them, `du` (0 when they
    /// overlap), satisfies `du² + dv² < t²`; so each run only needs comparing with the runs of the
    /// few rows above it that come within reach.
    pub fn compute(mask: &Mask, distance_threshold: f64) -> Option<Self> {
        let t2 = distance_threshold * distance_threshold;
        let runs: Vec<Run> = if t2 > 1.0 {
            mask.runs().collect()
        } else {
            // Neighbouring pixels are not linked: every pixel is a run of its own.
            mask.pixels().map(|p| Run { v: p.v, u0: p.u, u1: p.u + 1 }).collect()
        };
        if runs.is_empty() {
            return None;
        }
        // reach[dv] = the largest horizontal gap still linked at vertical distance dv (None: none is).
        let max_dv = distance_threshold.max(0.0).ceil() as u32;
        let reach: Vec<Option<u32>> =
            (0..=max_dv).map(|dv| (0..=max_dv).take_while(|&du| ((du * du + dv * dv) as f64) < t2).last()).collect();
        // First run index of every row, so rows above are found directly.
        let mut row_start = vec![0u32; mask.height as usize + 1];
        for r in &runs {
            row_start[r.v as usize + 1] += 1;
        }
        for v in 0..mask.height as usize {
            row_start[v + 1] += row_start[v];
        }

        let mut sets = UnionFind::new(runs.len());
        for (i, r) in runs.iter().enumerate() {
            for (dv, gap) in reach.iter().enumerate() {
                let Some(gap) = *gap else { continue };
                if dv as u32 > r.v {
                    break;
                }
                let v = (r.v - dv as u32) as usize;
                // Runs of that row (for dv = 0, only the ones before this run).
                let (lo, hi) = (row_start[v] as usize, if dv == 0 { i } else { row_start[v + 1] as usize });
                for (j, q) in runs.iter().enumerate().take(hi).skip(lo) {
                    let du = if q.u1 <= r.u0 {
                        r.u0 - (q.u1 - 1)
                    } else if r.u1 <= q.u0 {
                        q.u0 - (r.u1 - 1)
                    } else {
                        0
                    };
                    if du <= gap {
                        sets.union(i as u32, j as u32);
                    }
                }
            }
        }
        let root = (0..runs.len() as u32).map(|i| sets.find(i)).collect();
        Some(Self { width: mask.width, height: mask.height, runs, root })
    }

    /// Number of clusters.
    pub fn cluster_count(&self) -> usize {
        self.root.iter().enumerate().filter(|&(i, &r)| i as u32 == r).count()
    }

    /// Every set pixel in row-major order with its cluster id: the row-major index (among set
    /// pixels) of the cluster's first pixel.
    pub fn labels(&self) -> impl Iterator<Item = (Pixel, u32)> + '_ {
        // Pixel index of each run's first pixel, to express cluster ids as pixel indices.
        let mut first_pixel = Vec::with_capacity(self.runs.len());
        let mut count = 0u32;
        for r in &self.runs {
            first_pixel.push(count);
            count += r.len();
        }
        self.runs.iter().zip(self.root.iter()).flat_map(move |(r, &root)| {
            let id = first_pixel[root as usize];
            (r.u0..r.u1).map(move |u| (Pixel::new(u, r.v), id))
        })
    }

    /// The largest cluster as a mask; ties go to the cluster whose first pixel comes first.
    pub fn largest_cluster(&self) -> Mask {
        let mut size = vec![0u64; self.runs.len()];
        for (r, &root) in self.runs.iter().zip(&self.root) {
            size[root as usize] += r.len() as u64;
        }
        // Roots are first runs, so scanning upward and keeping strict maxima breaks ties row-major.
        let mut best = 0usize;
        for (id, &s) in size.iter().enumerate() {
            if s > size[best] {
                best = id;
            }
        }
        let mut mask = Mask::empty(self.width, self.height);
        for (r, &root) in self.runs.iter().zip(&self.root) {
            if root as usize == best {
                mask.fill_run(*r);
            }
        }
        mask
    }
}

/// Union-find whose roots are always the smallest id of their set.
struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).collect() }
    }

    fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let grand = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grand;
            x = grand;
        }
        x
    }

    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra < rb {
            self.parent[rb as usize] = ra;
        } else if rb < ra {
            self.parent[ra as usize] = rb;
        }
    }
}
