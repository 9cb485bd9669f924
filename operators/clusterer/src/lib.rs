//! Clusterer operator core: separates the segmented region into clusters of nearby pixels, keeps
//! the largest one and dilates it (paper §III-B-1, "Clustering").
//!
//! Clustering is single-linkage agglomerative clustering of pixel coordinates with a distance
//! threshold, which is exactly the connected components of the graph linking every two pixels
//! closer than the threshold (scikit-learn's `AgglomerativeClustering(distance_threshold=t,
//! linkage="single")`). We compute those components with a union-find over a raster scan instead
//! of building the O(n²) dendrogram.

use garmentflow_types::{Mask, Pixel};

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
    let (w, h) = (mask.width as usize, mask.height as usize);
    let mut out = Mask::empty(mask.width, mask.height);
    if w == 0 || h == 0 {
        return out;
    }
    // Horizontal then vertical max: separable, two passes over the image.
    let mut horizontal = vec![0u8; w * h];
    for (src, dst) in mask.data.chunks_exact(w).zip(horizontal.chunks_exact_mut(w)) {
        for (u, out) in dst.iter_mut().enumerate() {
            let lo = u.saturating_sub(1);
            let hi = (u + 1).min(w - 1);
            *out = src[lo..=hi].iter().any(|&b| b != 0) as u8;
        }
    }
    for v in 0..h {
        let lo = v.saturating_sub(1);
        let hi = (v + 1).min(h - 1);
        for u in 0..w {
            out.data[v * w + u] = (lo..=hi).any(|r| horizontal[r * w + u] != 0) as u8;
        }
    }
    out
}

/// Cluster labels of the set pixels of a mask.
pub struct ClusterLabels {
    width: u32,
    height: u32,
    /// The set pixels in row-major order.
    pixels: Vec<Pixel>,
    /// For each pixel, the index (into `pixels`) of its cluster's first pixel.
    root: Vec<u32>,
}

impl ClusterLabels {
    /// Labels the set pixels of `mask`: two pixels are linked iff their Euclidean distance is
    /// below `distance_threshold`. `None` when the mask is empty.
    pub fn compute(mask: &Mask, distance_threshold: f64) -> Option<Self> {
        let w = mask.width as i64;
        let (u0, v0, u1, v1) = mask.bounding_box()?;
        let bw = (u1 - u0 + 1) as i64;
        let bh = (v1 - v0 + 1) as i64;
        let offsets = LinkOffsets::new(distance_threshold);

        // id of each set pixel inside the bounding box, u32::MAX where clear.
        let mut ids = vec![u32::MAX; (bw * bh) as usize];
        let mut pixels = Vec::new();
        for v in v0..=v1 {
            let row = &mask.data[(v as i64 * w) as usize..((v as i64 + 1) * w) as usize];
            for u in u0..=u1 {
                if row[u as usize] != 0 {
                    ids[((v - v0) as i64 * bw + (u - u0) as i64) as usize] = pixels.len() as u32;
                    pixels.push(Pixel::new(u, v));
                }
            }
        }

        let mut sets = UnionFind::new(pixels.len());
        for (id, p) in pixels.iter().enumerate() {
            let (bu, bv) = ((p.u - u0) as i64, (p.v - v0) as i64);
            let id_at = |du: i64, dv: i64| -> Option<u32> {
                let (qu, qv) = (bu + du, bv + dv);
                if qu < 0 || qv < 0 || qu >= bw || qv >= bh {
                    return None;
                }
                let q = ids[(qv * bw + qu) as usize];
                (q != u32::MAX).then_some(q)
            };
            // If the left neighbour is set, everything it links to backwards is already in its set,
            // so only the part of our backward disk outside its disk needs checking.
            let candidates = match id_at(-1, 0) {
                Some(left) if offsets.left_is_linked => {
                    sets.union(id as u32, left);
                    &offsets.beyond_left
                }
                _ => &offsets.backward,
            };
            for &(du, dv) in candidates {
                if let Some(q) = id_at(du, dv) {
                    sets.union(id as u32, q);
                }
            }
        }
        let root = (0..pixels.len() as u32).map(|i| sets.find(i)).collect();
        Some(Self { width: mask.width, height: mask.height, pixels, root })
    }

    /// Number of clusters.
    pub fn cluster_count(&self) -> usize {
        self.root.iter().enumerate().filter(|&(i, &r)| i as u32 == r).count()
    }

    /// The cluster id (index of its first pixel in row-major order) of every set pixel, in row-major order.
    pub fn labels(&self) -> impl Iterator<Item = (Pixel, u32)> + '_ {
        self.pixels.iter().copied().zip(self.root.iter().copied())
    }

    /// The largest cluster as a mask; ties go to the cluster whose first pixel comes first.
    pub fn largest_cluster(&self) -> Mask {
        let mut size = vec![0u32; self.pixels.len()];
        for &r in &self.root {
            size[r as usize] += 1;
        }
        // Roots are first pixels, so scanning ids upward and keeping strict maxima breaks ties row-major.
        let mut best = 0usize;
        for (id, &s) in size.iter().enumerate() {
            if s > size[best] {
                best = id;
            }
        }
        let keep = best as u32;
        Mask::from_pixels(self.width, self.height, self.labels().filter(|&(_, r)| r == keep).map(|(p, _)| p))
    }
}

/// Pixel offsets within the link distance that come earlier in a raster scan.
struct LinkOffsets {
    /// All backward offsets `(du, dv)` within the link distance.
    backward: Vec<(i64, i64)>,
    /// Backward offsets that are not within the link distance of the left neighbour.
    beyond_left: Vec<(i64, i64)>,
    /// Whether the left neighbour itself is within the link distance.
    left_is_linked: bool,
}

impl LinkOffsets {
    fn new(threshold: f64) -> Self {
        let t2 = threshold * threshold;
        let linked = |du: i64, dv: i64| ((du * du + dv * dv) as f64) < t2;
        let reach = threshold.max(0.0).ceil() as i64;
        let mut backward = Vec::new();
        for dv in -reach..=0 {
            for du in -reach..=reach {
                if (dv < 0 || du < 0) && linked(du, dv) {
                    backward.push((du, dv));
                }
            }
        }
        // Relative to the left neighbour at (-1, 0), offset (du, dv) is (du + 1, dv).
        let beyond_left = backward.iter().copied().filter(|&(du, dv)| !linked(du + 1, dv)).collect();
        Self { backward, beyond_left, left_is_linked: linked(-1, 0) }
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
