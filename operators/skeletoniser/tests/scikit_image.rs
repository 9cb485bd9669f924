//! The skeletoniser against scikit-image: its lookup table and its output on fixture shapes.
//! Fixtures come from `tools/reference/make_skeleton_fixtures.py` (scikit-image 0.26).

use std::path::Path;

use garmentflow_skeletoniser::{skeletonize, LUT};
use garmentflow_types::Mask;

fn fixtures() -> std::path::PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())).join("tests/fixtures")
}

#[test]
fn lut_is_scikit_images() {
    let text = std::fs::read_to_string(fixtures().join("lut.txt")).unwrap();
    let values: Vec<u8> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .flat_map(|l| l.split_whitespace().map(|v| v.parse::<u8>().unwrap()))
        .collect();
    assert_eq!(values.len(), 256);
    assert_eq!(&LUT[..], &values[..]);
}

/// Textbook Zhang–Suen deletability, encoded as the LUT is (1 = pass 1, 2 = pass 2, 3 = both).
fn textbook(code: usize) -> u8 {
    let bit = |i: usize| ((code >> i) & 1) as u8;
    let (nw, n, ne, e, se, s, sw, w) = (bit(0), bit(1), bit(2), bit(3), bit(4), bit(5), bit(6), bit(7));
    let ring = [n, ne, e, se, s, sw, w, nw, n];
    let transitions = (0..8).filter(|&i| ring[i] == 0 && ring[i + 1] == 1).count();
    let count: u8 = ring[..8].iter().sum();
    let base = (2..=6).contains(&count) && transitions == 1;
    let p1 = base && n * e * s == 0 && e * s * w == 0;
    let p2 = base && n * e * w == 0 && n * s * w == 0;
    p1 as u8 | (p2 as u8) << 1
}

#[test]
fn lut_differs_from_textbook_zhang_suen_in_25_entries() {
    assert_eq!((0..256).filter(|&c| LUT[c] != textbook(c)).count(), 25);
}

#[test]
fn skeletons_equal_scikit_image_on_fixture_shapes() {
    let mut checked = 0;
    for entry in std::fs::read_dir(fixtures().join("shapes")).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        let dims: Vec<usize> = lines.next().unwrap().split_whitespace().map(|v| v.parse().unwrap()).collect();
        let (h, w) = (dims[0], dims[1]);
        let rest: Vec<&str> = lines.collect();
        let parse = |rows: &[&str]| {
            let mut m = Mask::empty(w as u32, h as u32);
            for (v, row) in rows.iter().enumerate() {
                for (u, c) in row.chars().enumerate() {
                    m.data[v * w + u] = (c == '1') as u8;
                }
            }
            m
        };
        let input = parse(&rest[..h]);
        let expected = parse(&rest[h + 1..2 * h + 1]);
        let got = skeletonize(&input);
        assert_eq!(got.to_text(), expected.to_text(), "{}:\ninput\n{}", path.display(), input.to_text());
        checked += 1;
    }
    assert!(checked >= 20, "only {checked} fixtures found");
}
