//! The skeleton centre on shapes whose closeness-centrality centre is known.

use garmentflow_skeletoniser::{fallback_centre, skeleton_centre};
use garmentflow_types::{Mask, Pixel};

fn mask(w: u32, h: u32, pixels: impl IntoIterator<Item = (u32, u32)>) -> Mask {
    Mask::from_pixels(w, h, pixels.into_iter().map(|(u, v)| Pixel::new(u, v)))
}

#[test]
fn path_centres() {
    // Odd length: the middle pixel.
    assert_eq!(skeleton_centre(&mask(10, 3, (1..8).map(|u| (u, 1)))), Some(Pixel::new(4, 1)));
    // Even length: the two middle pixels tie; the smaller (v, u) wins.
    assert_eq!(skeleton_centre(&mask(10, 3, (1..7).map(|u| (u, 1)))), Some(Pixel::new(3, 1)));
    // A diagonal staircase path counts hops, not Euclidean length.
    assert_eq!(skeleton_centre(&mask(9, 9, (0..9).map(|i| (i, 8 - i)))), Some(Pixel::new(4, 4)));
    assert_eq!(skeleton_centre(&mask(3, 3, [(1, 1)])), Some(Pixel::new(1, 1)));
    assert_eq!(skeleton_centre(&Mask::empty(3, 3)), None);
}

#[test]
fn ring_of_equivalent_pixels_goes_to_the_first_in_row_major_order() {
    // A diamond |du| + |dv| = 6: an 8-connected cycle of 24 pixels, all with the same distance sum.
    let r = 6i64;
    let px = (-r..=r).flat_map(|du: i64| {
        let dv = r - du.abs();
        [(du, dv), (du, -dv)]
    });
    let m = mask(15, 15, px.map(|(du, dv)| ((7 + du) as u32, (7 + dv) as u32)));
    assert_eq!(m.count(), 24);
    assert_eq!(skeleton_centre(&m), Some(Pixel::new(7, 1)));
}

#[test]
fn tree_centre_accounts_for_diagonal_links() {
    // A T: bar (0..=10, 0), stem (5, 1..=10). The stem's first pixel touches three bar pixels
    // (8-connectivity), which makes it the centre (sum 76) rather than the junction (sum 85).
    let bar = (0..=10).map(|u| (u, 0));
    let stem = (1..=10).map(|v| (5, v));
    assert_eq!(skeleton_centre(&mask(11, 11, bar.chain(stem))), Some(Pixel::new(5, 1)));
}

#[test]
fn largest_component_wins_and_ties_go_row_major() {
    // A 3-pixel path (row 5) and a 5-pixel path (row 1): the longer one holds the centre.
    let m = mask(12, 7, (0..3).map(|u| (u, 5)).chain((4..9).map(|u| (u, 1))));
    assert_eq!(skeleton_centre(&m), Some(Pixel::new(6, 1)));
    // Two 3-pixel paths: the one holding the first pixel in row-major order wins.
    let m = mask(12, 7, (6..9).map(|u| (u, 5)).chain((0..3).map(|u| (u, 2))));
    assert_eq!(skeleton_centre(&m), Some(Pixel::new(1, 2)));
}

#[test]
fn fallback_is_the_region_pixel_nearest_the_mean() {
    // A U shape: the mean lies in the gap, the nearest region pixels tie and row-major order decides.
    let m = Mask::from_text("1001\n1001\n1111\n").unwrap();
    // Mean (u, v) = (1.5, 1.25): (1,2) and (2,2) are both at distance² 0.8125; (1,2) comes first.
    assert_eq!(fallback_centre(&m), Some(Pixel::new(1, 2)));
    assert_eq!(fallback_centre(&Mask::empty(2, 2)), None);
}
