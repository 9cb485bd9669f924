//! Binary opening with a 3×3 square, as OpenCV's `morphologyEx(MORPH_OPEN)` with default
//! borders: erosion treats pixels outside the image as set, dilation as unset.

use garmentflow_clusterer::dilate_3x3;
use garmentflow_types::Mask;

fn complement(m: &Mask) -> Mask {
    Mask { width: m.width, height: m.height, data: m.data.iter().map(|&v| 1 - v).collect() }
}

/// Erosion with a 3×3 square, once.
pub fn erode_3x3(mask: &Mask) -> Mask {
    complement(&dilate_3x3(&complement(mask)))
}

/// `radius` erosions then `radius` dilations (radius 0 leaves the mask as it is).
pub fn open(mask: &Mask, radius: u32) -> Mask {
    let mut m = mask.clone();
    for _ in 0..radius {
        m = erode_3x3(&m);
    }
    for _ in 0..radius {
        m = dilate_3x3(&m);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `#` set, `.` clear.
    fn mask(text: &str) -> Mask {
        Mask::from_text(&text.replace('#', "1").replace('.', "0")).unwrap()
    }

    #[test]
    fn opening_removes_speckle_and_keeps_blobs() {
        let m = mask(".......\n.###...\n.###..#\n.###...\n.......\n");
        assert_eq!(open(&m, 1), mask(".......\n.###...\n.###...\n.###...\n.......\n"));
        assert_eq!(open(&m, 0), m);
    }

    #[test]
    fn erosion_does_not_eat_the_border() {
        let m = mask("###\n###\n");
        assert_eq!(erode_3x3(&m), m, "outside counts as set");
    }
}
