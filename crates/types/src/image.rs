//! Depth images, binary masks and pixel coordinates (u = column, v = row, row-major storage).

use std::cmp::Ordering;

/// A pixel coordinate. Pixels order row-major: by `v`, then by `u`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Pixel {
    /// Column.
    pub u: u32,
    /// Row.
    pub v: u32,
}

impl Pixel {
    /// A pixel at column `u`, row `v`.
    pub const fn new(u: u32, v: u32) -> Self {
        Self { u, v }
    }

    /// Squared Euclidean distance in pixels.
    pub fn distance_squared(&self, other: &Pixel) -> u64 {
        let du = self.u as i64 - other.u as i64;
        let dv = self.v as i64 - other.v as i64;
        (du * du + dv * dv) as u64
    }
}

impl Ord for Pixel {
    fn cmp(&self, other: &Self) -> Ordering {
        (self.v, self.u).cmp(&(other.v, other.u))
    }
}

impl PartialOrd for Pixel {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// A 16-bit depth image: raw sensor units, metres = value × depth_scale, 0 = no data.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DepthImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major raw depth values, `width × height` of them.
    pub data: Vec<u16>,
}

impl DepthImage {
    /// Wraps row-major data; `None` if its length is not `width × height`.
    pub fn new(width: u32, height: u32, data: Vec<u16>) -> Option<Self> {
        (data.len() == width as usize * height as usize).then_some(Self { width, height, data })
    }

    /// The raw value at a pixel (which must lie inside the image).
    #[inline]
    pub fn at(&self, p: Pixel) -> u16 {
        self.data[p.v as usize * self.width as usize + p.u as usize]
    }
}

/// A binary mask: one byte per pixel, 1 inside the region and 0 outside.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major values, each 0 or 1.
    pub data: Vec<u8>,
}

impl Mask {
    /// An all-zero mask.
    pub fn empty(width: u32, height: u32) -> Self {
        Self { width, height, data: vec![0; width as usize * height as usize] }
    }

    /// A mask from row-major values where any nonzero byte counts as inside;
    /// `None` if the length is not `width × height`.
    pub fn from_nonzero(width: u32, height: u32, values: &[u8]) -> Option<Self> {
        (values.len() == width as usize * height as usize).then(|| Self {
            width,
            height,
            data: values.iter().map(|&b| (b != 0) as u8).collect(),
        })
    }

    /// A mask with exactly the given pixels set (pixels outside the image are ignored).
    pub fn from_pixels(width: u32, height: u32, pixels: impl IntoIterator<Item = Pixel>) -> Self {
        let mut mask = Self::empty(width, height);
        for p in pixels {
            if p.u < width && p.v < height {
                mask.set(p, true);
            }
        }
        mask
    }

    /// Whether a pixel inside the image is set.
    #[inline]
    pub fn get(&self, p: Pixel) -> bool {
        self.data[p.v as usize * self.width as usize + p.u as usize] != 0
    }

    /// Sets or clears a pixel inside the image.
    #[inline]
    pub fn set(&mut self, p: Pixel, value: bool) {
        self.data[p.v as usize * self.width as usize + p.u as usize] = value as u8;
    }

    /// Inclusive bounding box `(u0, v0, u1, v1)` of the set pixels; `None` when none is set.
    pub fn bounding_box(&self) -> Option<(u32, u32, u32, u32)> {
        let w = self.width as usize;
        if w == 0 {
            return None;
        }
        let (mut u0, mut v0, mut u1, mut v1) = (usize::MAX, usize::MAX, 0, 0);
        for (v, row) in self.data.chunks_exact(w).enumerate() {
            if let Some(first) = row.iter().position(|&b| b != 0) {
                let last = row.iter().rposition(|&b| b != 0).unwrap_or(first);
                u0 = u0.min(first);
                u1 = u1.max(last);
                v0 = v0.min(v);
                v1 = v;
            }
        }
        (u0 != usize::MAX).then_some((u0 as u32, v0 as u32, u1 as u32, v1 as u32))
    }

    /// Number of set pixels.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b != 0).count()
    }

    /// The set pixels in row-major order.
    pub fn pixels(&self) -> impl Iterator<Item = Pixel> + '_ {
        let w = self.width as usize;
        self.data
            .iter()
            .enumerate()
            .filter(|(_, &b)| b != 0)
            .map(move |(i, _)| Pixel::new((i % w) as u32, (i / w) as u32))
    }

    /// Renders the mask as text, one row per line, `1` for set and `0` for clear (for tests and debugging).
    pub fn to_text(&self) -> String {
        let mut s = String::with_capacity(self.data.len() + self.height as usize);
        for row in self.data.chunks(self.width.max(1) as usize) {
            s.extend(row.iter().map(|&b| if b != 0 { '1' } else { '0' }));
            s.push('\n');
        }
        s
    }

    /// Parses the format of [`Mask::to_text`]; `None` if rows differ in length or hold other characters.
    pub fn from_text(text: &str) -> Option<Self> {
        let rows: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
        let width = rows.first().map_or(0, |r| r.len());
        let mut data = Vec::with_capacity(width * rows.len());
        for row in &rows {
            if row.len() != width {
                return None;
            }
            for c in row.chars() {
                data.push(match c {
                    '0' => 0,
                    '1' => 1,
                    _ => return None,
                });
            }
        }
        Some(Self { width: width as u32, height: rows.len() as u32, data })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixels_order_row_major() {
        let mut px = vec![Pixel::new(3, 1), Pixel::new(0, 2), Pixel::new(5, 0), Pixel::new(1, 1)];
        px.sort();
        assert_eq!(px, vec![Pixel::new(5, 0), Pixel::new(1, 1), Pixel::new(3, 1), Pixel::new(0, 2)]);
    }

    #[test]
    fn mask_text_round_trip() {
        let m = Mask::from_text("010\n111\n").unwrap();
        assert_eq!((m.width, m.height, m.count()), (3, 2, 4));
        assert_eq!(m.to_text(), "010\n111\n");
        assert!(Mask::from_text("01\n1\n").is_none());
        assert_eq!(m.pixels().next(), Some(Pixel::new(1, 0)));
        assert_eq!(m.bounding_box(), Some((0, 0, 2, 1)));
        assert_eq!(Mask::empty(3, 3).bounding_box(), None);
    }
}
