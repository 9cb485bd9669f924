//! From region pixels to a filtered point cloud.

use garmentflow_types::{CameraModel, DepthImage, Mask, Point3};

use crate::neighbours::distance_squared;

/// Point-cloud preparation parameters (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CloudParams {
    /// Voxel edge for down-sampling.
    pub voxel_size: f64,
    /// Radius of the outlier test (neighbours must be strictly closer).
    pub outlier_radius: f64,
    /// A point is kept iff at least this many points, itself included, lie within the radius.
    pub outlier_min_points: usize,
}

impl Default for CloudParams {
    /// The values used throughout the paper's pipeline: 3 mm voxels, 10 mm radius, more than 10 points.
    fn default() -> Self {
        Self { voxel_size: 0.003, outlier_radius: 0.010, outlier_min_points: 11 }
    }
}

/// De-projects every region pixel with depth > 0, in row-major order, into the camera frame.
pub fn deproject_region(depth: &DepthImage, camera: &CameraModel, region: &Mask) -> Vec<Point3> {
    region.pixels().filter_map(|p| camera.deproject(p.u, p.v, depth.at(p))).collect()
}

/// Voxel down-sampling with Open3D's semantics: the grid starts half a voxel below the per-axis
/// minimum, a point falls in voxel `floor((p − vmin) / size)`, and each voxel becomes the mean of
/// its points summed in input order. The output is sorted by voxel index `(ix, iy, iz)`.
pub fn voxel_down_sample(points: &[Point3], voxel_size: f64) -> Vec<Point3> {
    let Some(min) = per_axis_min(points) else { return Vec::new() };
    let vmin = min - Point3::repeat(voxel_size * 0.5);
    let cell = |p: &Point3| -> [i64; 3] {
        let r = (p - vmin) / voxel_size;
        [floor(r.x), floor(r.y), floor(r.z)]
    };
    let grid = CellGrid::new(points, cell);
    let mut out = Vec::with_capacity(grid.cell_count());
    for members in grid.cells_in_order() {
        let mut sum = Point3::zeros();
        for &i in members {
            sum += points[i as usize];
        }
        out.push(sum / members.len() as f64);
    }
    out
}

/// Radius outlier removal with Open3D's semantics: a point is kept iff at least `min_points`
/// points (itself included) lie strictly closer than `radius`. Order is preserved.
pub fn radius_outlier_removal(points: &[Point3], radius: f64, min_points: usize) -> Vec<Point3> {
    if min_points <= 1 {
        return points.to_vec();
    }
    let r2 = radius * radius;
    let Some(min) = per_axis_min(points) else { return Vec::new() };
    let cell = |p: &Point3| -> [i64; 3] {
        let r = (p - min) / radius;
        [floor(r.x), floor(r.y), floor(r.z)]
    };
    let grid = CellGrid::new(points, cell);
    // Cells are one radius wide, so every point closer than the radius is in the 27 cells around
    // its own. The nearest cells go first: most points reach `min_points` early and stop.
    let mut around: Vec<[i64; 3]> = (0..27).map(|k| [k / 9 - 1, (k / 3) % 3 - 1, k % 3 - 1]).collect();
    around.sort_by_key(|d| d[0].abs() + d[1].abs() + d[2].abs());
    // The points in cell order, so that each cell's points lie next to each other in memory.
    let by_cell: Vec<Point3> = grid.members.iter().map(|&j| points[j as usize]).collect();
    points
        .iter()
        .enumerate()
        .filter(|&(i, p)| {
            let c = grid.cell_of[i];
            let mut count = 0usize;
            for d in &around {
                let (a, b) = grid.range([c[0] + d[0], c[1] + d[1], c[2] + d[2]]);
                for q in &by_cell[a..b] {
                    if distance_squared(p, q) < r2 {
                        count += 1;
                        if count >= min_points {
                            return true;
                        }
                    }
                }
            }
            false
        })
        .map(|(_, p)| *p)
        .collect()
}

/// `x.floor() as i64` for finite `x` (cell indices are far below 2⁶³), without the libm call
/// that `f64::floor` compiles to on baseline x86-64.
#[inline]
fn floor(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t - 1
    } else {
        t
    }
}

fn per_axis_min(points: &[Point3]) -> Option<Point3> {
    let first = *points.first()?;
    Some(points.iter().fold(first, |m, p| m.inf(p)))
}

/// Points bucketed by integer cell, cells in lexicographic `(ix, iy, iz)` order, points within a
/// cell in input order. Dense (counting sort) when the grid is small, sorted otherwise.
struct CellGrid {
    cell_of: Vec<[i64; 3]>,
    /// Distinct cells in order, with the range of `members` they own.
    cells: Vec<([i64; 3], u32, u32)>,
    members: Vec<u32>,
    /// Dense lookup from cell to its slot in `cells` (u32::MAX when empty), if the grid is small.
    dense: Option<(Vec<u32>, [i64; 3])>,
}

/// Above this many cells the dense lookup table would cost more than it saves.
const MAX_DENSE_CELLS: i64 = 1 << 22;

impl CellGrid {
    fn new(points: &[Point3], cell: impl Fn(&Point3) -> [i64; 3]) -> Self {
        let cell_of: Vec<[i64; 3]> = points.iter().map(cell).collect();
        let mut hi = [0i64; 3];
        for c in &cell_of {
            for a in 0..3 {
                hi[a] = hi[a].max(c[a]);
            }
        }
        let dims = [hi[0] + 1, hi[1] + 1, hi[2] + 1];
        let dense_size = dims[0].checked_mul(dims[1]).and_then(|x| x.checked_mul(dims[2]));
        // A dense table pays off while it is not much larger than the cloud; sorting wins beyond.
        let dense_limit = (4 * points.len() as i64 + 4096).min(MAX_DENSE_CELLS);
        let (cells, members, dense) = match dense_size {
            Some(size) if size <= dense_limit => Self::bucket_dense(&cell_of, dims, size as usize),
            _ => Self::bucket_sorted(&cell_of, dims),
        };
        Self { cell_of, cells, members, dense }
    }

    #[allow(clippy::type_complexity)]
    fn bucket_dense(
        cell_of: &[[i64; 3]],
        dims: [i64; 3],
        size: usize,
    ) -> (Vec<([i64; 3], u32, u32)>, Vec<u32>, Option<(Vec<u32>, [i64; 3])>) {
        let linear = |c: &[i64; 3]| ((c[0] * dims[1] + c[1]) * dims[2] + c[2]) as usize;
        let mut count = vec![0u32; size];
        for c in cell_of {
            count[linear(c)] += 1;
        }
        let mut slot = vec![u32::MAX; size];
        let mut cells = Vec::new();
        let mut start = 0u32;
        for (lin, &n) in count.iter().enumerate() {
            if n > 0 {
                let l = lin as i64;
                let c = [l / (dims[1] * dims[2]), (l / dims[2]) % dims[1], l % dims[2]];
                slot[lin] = cells.len() as u32;
                cells.push((c, start, start + n));
                start += n;
            }
        }
        let mut fill: Vec<u32> = cells.iter().map(|c| c.1).collect();
        let mut members = vec![0u32; cell_of.len()];
        for (i, c) in cell_of.iter().enumerate() {
            let s = slot[linear(c)] as usize;
            members[fill[s] as usize] = i as u32;
            fill[s] += 1;
        }
        (cells, members, Some((slot, dims)))
    }

    #[allow(clippy::type_complexity)]
    fn bucket_sorted(
        cell_of: &[[i64; 3]],
        dims: [i64; 3],
    ) -> (Vec<([i64; 3], u32, u32)>, Vec<u32>, Option<(Vec<u32>, [i64; 3])>) {
        let members: Vec<u32> = if dims.iter().all(|&d| d <= 1 << 14) && cell_of.len() < 1 << 22 {
            // Cell and index packed into one word: 14 bits per axis, 22 for the index, so a plain
            // integer sort orders by (ix, iy, iz) and then input order.
            let mut keys: Vec<u64> = cell_of
                .iter()
                .enumerate()
                .map(|(i, c)| ((c[0] as u64) << 50) | ((c[1] as u64) << 36) | ((c[2] as u64) << 22) | i as u64)
                .collect();
            keys.sort_unstable();
            keys.into_iter().map(|k| (k & ((1 << 22) - 1)) as u32).collect()
        } else {
            let mut members: Vec<u32> = (0..cell_of.len() as u32).collect();
            members.sort_by_key(|&i| (cell_of[i as usize], i));
            members
        };
        let mut cells: Vec<([i64; 3], u32, u32)> = Vec::new();
        for (k, &i) in members.iter().enumerate() {
            let c = cell_of[i as usize];
            match cells.last_mut() {
                Some(last) if last.0 == c => last.2 = k as u32 + 1,
                _ => cells.push((c, k as u32, k as u32 + 1)),
            }
        }
        (cells, members, None)
    }

    fn cell_count(&self) -> usize {
        self.cells.len()
    }

    fn cells_in_order(&self) -> impl Iterator<Item = &[u32]> {
        self.cells.iter().map(|&(_, a, b)| &self.members[a as usize..b as usize])
    }

    /// The range of `members` holding cell `c` (empty for cells outside the grid).
    fn range(&self, c: [i64; 3]) -> (usize, usize) {
        let slot = match &self.dense {
            Some((slots, dims)) => {
                if (0..3).any(|a| c[a] < 0 || c[a] >= dims[a]) {
                    return (0, 0);
                }
                slots[((c[0] * dims[1] + c[1]) * dims[2] + c[2]) as usize]
            }
            None => match self.cells.binary_search_by(|probe| probe.0.cmp(&c)) {
                Ok(s) => s as u32,
                Err(_) => u32::MAX,
            },
        };
        if slot == u32::MAX {
            return (0, 0);
        }
        let (_, a, b) = self.cells[slot as usize];
        (a as usize, b as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_matches_std() {
        for x in [0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.9999999999999996, -3.0000000000000004, 1e15 + 0.5, -7.25] {
            assert_eq!(floor(x), x.floor() as i64, "{x}");
        }
    }

    #[test]
    fn voxels_average_in_input_order_and_sort_by_index() {
        let pts = vec![
            Point3::new(0.010, 0.0, 0.0),
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.0005, 0.0, 0.0),
            Point3::new(0.0, 0.0, 0.0031),
        ];
        let v = voxel_down_sample(&pts, 0.003);
        // vmin = -1.5 mm: x = 0 and 0.5 mm share voxel (0,0,0); z = 3.1 mm is voxel (0,0,1); x = 10 mm is (3,0,0).
        assert_eq!(v.len(), 3);
        assert_eq!(v[0], Point3::new(0.00025, 0.0, 0.0));
        assert_eq!(v[1], Point3::new(0.0, 0.0, 0.0031));
        assert_eq!(v[2], Point3::new(0.010, 0.0, 0.0));
        assert!(voxel_down_sample(&[], 0.003).is_empty());
    }

    /// The definition, with an ordered map: voxel index → points in input order.
    fn naive_voxels(points: &[Point3], size: f64) -> Vec<Point3> {
        let min = per_axis_min(points).unwrap() - Point3::repeat(size * 0.5);
        let mut voxels: std::collections::BTreeMap<[i64; 3], Vec<Point3>> = Default::default();
        for p in points {
            let r = (p - min) / size;
            voxels.entry([r.x.floor() as i64, r.y.floor() as i64, r.z.floor() as i64]).or_default().push(*p);
        }
        voxels
            .values()
            .map(|ps| {
                let mut sum = Point3::zeros();
                for p in ps {
                    sum += p;
                }
                sum / ps.len() as f64
            })
            .collect()
    }

    #[test]
    fn voxels_equal_the_definition_on_dense_packed_and_general_grids() {
        let mut s = 3u64;
        let mut r = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        // Compact (dense table), wide (packed sort) and huge (general sort) extents.
        for spread in [0.05, 20.0, 1e5] {
            let pts: Vec<Point3> =
                (0..2000).map(|_| Point3::new(r() * 0.3, r() * spread * 0.01, 0.6 + r() * spread * 0.001)).collect();
            assert_eq!(voxel_down_sample(&pts, 0.003), naive_voxels(&pts, 0.003), "spread {spread}");
        }
    }

    #[test]
    fn a_point_exactly_at_the_radius_is_not_counted() {
        // A centre with neighbours: 9 at 5 mm and one exactly at 10 mm: 10 counted (itself included) < 11.
        let mut pts = vec![Point3::zeros()];
        for k in 0..9 {
            let a = k as f64 * 0.6;
            pts.push(Point3::new(0.005 * a.cos(), 0.005 * a.sin(), 0.0));
        }
        pts.push(Point3::new(0.010, 0.0, 0.0));
        let kept = radius_outlier_removal(&pts, 0.010, 11);
        assert!(!kept.contains(&Point3::zeros()));
        // One more neighbour strictly inside tips the centre over.
        pts.push(Point3::new(0.0, 0.0, 0.0099));
        assert!(radius_outlier_removal(&pts, 0.010, 11).contains(&Point3::zeros()));
    }

    #[test]
    fn outlier_removal_equals_brute_force_on_dense_and_sparse_grids() {
        let mut s = 7u64;
        let mut r = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for spread in [0.03, 0.3, 50.0] {
            let mut pts: Vec<Point3> =
                (0..600).map(|_| Point3::new(r() * spread, r() * spread * 0.5, r() * 0.02)).collect();
            pts.push(Point3::new(1e6, 0.0, 0.0)); // forces the sorted grid for the widest case
            let brute: Vec<Point3> = pts
                .iter()
                .filter(|p| pts.iter().filter(|q| distance_squared(p, q) < 0.01 * 0.01).count() >= 11)
                .copied()
                .collect();
            assert_eq!(radius_outlier_removal(&pts, 0.01, 11), brute, "spread {spread}");
        }
    }
}
