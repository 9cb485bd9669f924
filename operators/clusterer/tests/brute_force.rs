//! The clusterer against a brute-force O(n²) single-linkage clustering on random masks.

use garmentflow_clusterer::{dilate_3x3, extract_largest_cluster, ClusterLabels, DEFAULT_DISTANCE_THRESHOLD};
use garmentflow_types::{Mask, Pixel};

/// Deterministic xorshift64* so failures reproduce.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545F4914F6CDD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// Components of the "closer than the threshold" graph, by breadth-first search over all pairs.
/// Returns, for each pixel in row-major order, the index of its component's first pixel.
fn brute_force_labels(pixels: &[Pixel], threshold: f64) -> Vec<usize> {
    let mut label = vec![usize::MAX; pixels.len()];
    for start in 0..pixels.len() {
        if label[start] != usize::MAX {
            continue;
        }
        label[start] = start;
        let mut stack = vec![start];
        while let Some(i) = stack.pop() {
            for j in 0..pixels.len() {
                if label[j] == usize::MAX && (pixels[i].distance_squared(&pixels[j]) as f64).sqrt() < threshold {
                    label[j] = start;
                    stack.push(j);
                }
            }
        }
    }
    label
}

fn random_mask(rng: &mut Rng, w: u32, h: u32) -> Mask {
    let mut mask = Mask::empty(w, h);
    match rng.below(3) {
        // sparse noise: many clusters, many exact-threshold distances
        0 => {
            let n = rng.below((w * h / 6).max(1) as u64) + 1;
            for _ in 0..n {
                mask.set(Pixel::new(rng.below(w as u64) as u32, rng.below(h as u64) as u32), true);
            }
        }
        // pixels on a 5-px lattice with jitter: distances of exactly 5 (never linked) and sqrt(20)/sqrt(24) (linked)
        1 => {
            for v in (0..h).step_by(5) {
                for u in (0..w).step_by(5) {
                    if rng.below(3) != 0 {
                        let du = rng.below(2) as u32;
                        let p = Pixel::new((u + du).min(w - 1), v);
                        mask.set(p, true);
                    }
                }
            }
        }
        // blobs
        _ => {
            for _ in 0..rng.below(5) + 1 {
                let (cu, cv, r) = (rng.below(w as u64) as i64, rng.below(h as u64) as i64, rng.below(6) as i64 + 1);
                for v in (cv - r).max(0)..=(cv + r).min(h as i64 - 1) {
                    for u in (cu - r).max(0)..=(cu + r).min(w as i64 - 1) {
                        if (u - cu).pow(2) + (v - cv).pow(2) <= r * r {
                            mask.set(Pixel::new(u as u32, v as u32), true);
                        }
                    }
                }
            }
        }
    }
    mask
}

#[test]
fn labels_equal_brute_force_single_linkage() {
    let mut rng = Rng(0x9E3779B97F4A7C15);
    for case in 0..300 {
        let (w, h) = (rng.below(40) as u32 + 1, rng.below(40) as u32 + 1);
        let mask = random_mask(&mut rng, w, h);
        let pixels: Vec<Pixel> = mask.pixels().collect();
        let threshold = if case % 4 == 3 {
            [0.5, 1.0, 1.5, 2.0, 3.0, 7.3][rng.below(6) as usize]
        } else {
            DEFAULT_DISTANCE_THRESHOLD
        };
        let Some(labels) = ClusterLabels::compute(&mask, threshold) else {
            assert!(pixels.is_empty());
            continue;
        };
        let ours: Vec<(Pixel, u32)> = labels.labels().collect();
        let expected = brute_force_labels(&pixels, threshold);
        assert_eq!(ours.len(), pixels.len());
        for (i, (p, root)) in ours.iter().enumerate() {
            assert_eq!(*p, pixels[i]);
            assert_eq!(
                *root as usize, expected[i],
                "case {case}: pixel {p:?} in a {w}x{h} mask, threshold {threshold}"
            );
        }
    }
}

#[test]
fn exactly_five_pixels_apart_is_not_linked() {
    // (0,0)-(5,0), (0,0)-(0,5) and (0,0)-(3,4) are exactly 5 px apart; (0,0)-(4,2) is sqrt(20).
    let mask = Mask::from_pixels(12, 12, [Pixel::new(0, 0), Pixel::new(5, 0), Pixel::new(0, 5)]);
    assert_eq!(ClusterLabels::compute(&mask, 5.0).unwrap().cluster_count(), 3);
    let mask = Mask::from_pixels(12, 12, [Pixel::new(0, 0), Pixel::new(3, 4)]);
    assert_eq!(ClusterLabels::compute(&mask, 5.0).unwrap().cluster_count(), 2);
    let mask = Mask::from_pixels(12, 12, [Pixel::new(0, 0), Pixel::new(4, 2)]);
    assert_eq!(ClusterLabels::compute(&mask, 5.0).unwrap().cluster_count(), 1);
}

#[test]
fn largest_cluster_ties_go_to_the_first_pixel_and_dilation_stays_in_the_image() {
    // Two 2-pixel clusters, far apart: the one starting at row 1 wins over the one at row 3.
    let mask = Mask::from_pixels(20, 6, [Pixel::new(15, 1), Pixel::new(16, 1), Pixel::new(0, 3), Pixel::new(0, 4)]);
    let c = extract_largest_cluster(&mask, 5.0).unwrap();
    assert_eq!((c.clusters, c.cluster_pixels), (2, 2));
    assert!(c.cluster.get(Pixel::new(15, 1)) && !c.cluster.get(Pixel::new(0, 3)));
    assert_eq!(c.dilated.count(), 12);

    // Dilation at a corner: outside counts as 0, the 2x2 corner block results.
    let corner = dilate_3x3(&Mask::from_pixels(4, 4, [Pixel::new(0, 0)]));
    assert_eq!(corner.to_text(), "1100\n1100\n0000\n0000\n");
    assert!(extract_largest_cluster(&Mask::empty(4, 4), 5.0).is_none());
}

#[test]
fn dilation_equals_the_definition() {
    let mut rng = Rng(42);
    for _ in 0..100 {
        let (w, h) = (rng.below(20) as u32 + 1, rng.below(20) as u32 + 1);
        let mask = random_mask(&mut rng, w, h);
        let d = dilate_3x3(&mask);
        for v in 0..h as i64 {
            for u in 0..w as i64 {
                let any = (-1..=1).any(|dv: i64| {
                    (-1..=1).any(|du: i64| {
                        let (qu, qv) = (u + du, v + dv);
                        qu >= 0
                            && qv >= 0
                            && qu < w as i64
                            && qv < h as i64
                            && mask.get(Pixel::new(qu as u32, qv as u32))
                    })
                });
                assert_eq!(d.get(Pixel::new(u as u32, v as u32)), any);
            }
        }
    }
}
