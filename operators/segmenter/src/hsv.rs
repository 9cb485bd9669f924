//! Segmentation of a painted tag by colour: RGB → HSV (OpenCV's 8-bit convention) → range test.
//!
//! This is how the paper labels its training data (blue-painted collars), and a segmenter in its
//! own right for cells whose garments carry a painted region.

use garmentflow_types::Mask;

/// An inclusive HSV box in OpenCV's 8-bit convention: H in 0–179, S and V in 0–255.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HsvRange {
    /// Hue range `[low, high]`.
    pub h: [u8; 2],
    /// Saturation range.
    pub s: [u8; 2],
    /// Value range.
    pub v: [u8; 2],
}

impl HsvRange {
    /// The default blue tag: H 100–130, S 80–255, V 40–255.
    pub const BLUE: HsvRange = HsvRange { h: [100, 130], s: [80, 255], v: [40, 255] };

    /// Whether an HSV triple lies inside the box.
    pub fn contains(&self, [h, s, v]: [u8; 3]) -> bool {
        (self.h[0]..=self.h[1]).contains(&h)
            && (self.s[0]..=self.s[1]).contains(&s)
            && (self.v[0]..=self.v[1]).contains(&v)
    }
}

/// One RGB pixel in OpenCV's 8-bit HSV, bit for bit: `V = max`, `S = 255·(max − min)/max` and H
/// in half-degrees from the channel holding the maximum (red first, then green), both divisions
/// done with OpenCV's 12-bit fixed-point reciprocal tables.
pub fn rgb_to_hsv(r: u8, g: u8, b: u8) -> [u8; 3] {
    const SHIFT: i32 = 12;
    // OpenCV rounds the table entries with cvRound: to nearest, ties to even.
    let reciprocal = |numerator: f64, d: i32| {
        if d == 0 {
            0
        } else {
            (numerator * (1 << SHIFT) as f64 / d as f64).round_ties_even() as i32
        }
    };
    let (r, g, b) = (r as i32, g as i32, b as i32);
    let v = r.max(g).max(b);
    let diff = v - r.min(g).min(b);
    let s = (diff * reciprocal(255.0, v) + (1 << (SHIFT - 1))) >> SHIFT;
    let x = if v == r {
        g - b
    } else if v == g {
        b - r + 2 * diff
    } else {
        r - g + 4 * diff
    };
    let mut h = (x * reciprocal(30.0, diff) + (1 << (SHIFT - 1))) >> SHIFT;
    if h < 0 {
        h += 180;
    }
    [h as u8, s as u8, v as u8]
}

/// The pixels of an interleaved RGB8 image whose HSV lies in `range`; `None` if `rgb` does not
/// hold `3 × width × height` bytes.
pub fn hsv_mask(rgb: &[u8], width: u32, height: u32, range: &HsvRange) -> Option<Mask> {
    if rgb.len() != 3 * width as usize * height as usize {
        return None;
    }
    let data = rgb.chunks_exact(3).map(|p| range.contains(rgb_to_hsv(p[0], p[1], p[2])) as u8).collect();
    Some(Mask { width, height, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_opencv_on_primary_and_mixed_colours() {
        // Values as cv2.cvtColor(..., cv2.COLOR_RGB2HSV) gives them (see also tests/hsv_opencv.rs).
        assert_eq!(rgb_to_hsv(255, 0, 0), [0, 255, 255]);
        assert_eq!(rgb_to_hsv(0, 255, 0), [60, 255, 255]);
        assert_eq!(rgb_to_hsv(0, 0, 255), [120, 255, 255]);
        assert_eq!(rgb_to_hsv(255, 0, 255), [150, 255, 255]);
        assert_eq!(rgb_to_hsv(0, 0, 0), [0, 0, 0]);
        assert_eq!(rgb_to_hsv(128, 128, 128), [0, 0, 128]);
        assert_eq!(rgb_to_hsv(30, 60, 200), [115, 217, 200]);
        assert_eq!(rgb_to_hsv(200, 120, 90), [8, 140, 200]);
    }

    #[test]
    fn blue_tags_are_found_and_white_cloth_is_not() {
        let rgb = [30, 60, 200, 240, 240, 240, 10, 10, 60, 200, 30, 30];
        let m = hsv_mask(&rgb, 4, 1, &HsvRange::BLUE).unwrap();
        assert_eq!(m.data, vec![1, 0, 1, 0]);
        assert!(hsv_mask(&rgb, 5, 1, &HsvRange::BLUE).is_none());
    }
}
