//! Depth images, binary masks and pixel coordinates (u = column, v = row, row-major storage).

use std::borrow::Cow;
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

/// A horizontal run of set pixels: row `v`, columns `u0..u1` (end exclusive).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Run {
    /// Row.
    pub v: u32,
    /// First column of the run.
    pub u0: u32,
    /// One past the last column.
    pub u1: u32,
}

impl Run {
    /// Number of pixels in the run.
    pub fn len(&self) -> u32 {
        self.u1 - self.u0
    }

    /// Whether the run is empty (never true for runs produced by [`Mask::runs`]).
    pub fn is_empty(&self) -> bool {
        self.u1 == self.u0
    }
}

/// Iterator over the runs of one row, skipping clear bytes eight at a time.
struct RowRuns<'a> {
    row: &'a [u8],
    v: u32,
    at: usize,
}

impl Iterator for RowRuns<'_> {
    type Item = Run;

    fn next(&mut self) -> Option<Run> {
        let row = self.row;
        let mut i = self.at;
        // Skip whole zero words, then single bytes.
        while i + 8 <= row.len() && u64::from_ne_bytes(row[i..i + 8].try_into().unwrap()) == 0 {
            i += 8;
        }
        while i < row.len() && row[i] == 0 {
            i += 1;
        }
        if i >= row.len() {
            self.at = row.len();
            return None;
        }
        let start = i;
        while i < row.len() && row[i] != 0 {
            i += 1;
        }
        self.at = i;
        Some(Run { v: self.v, u0: start as u32, u1: i as u32 })
    }
}

/// A 16-bit depth image: raw sensor units, metres = value × depth_scale, 0 = no data.
///
/// The values are owned (decoded files) or borrowed (a frame in a dataflow's shared memory), so
/// operators read received frames in place.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DepthImage<'a> {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major raw depth values, `width × height` of them.
    pub data: Cow<'a, [u16]>,
}

impl DepthImage<'static> {
    /// Wraps owned row-major data; `None` if its length is not `width × height`.
    pub fn new(width: u32, height: u32, data: Vec<u16>) -> Option<Self> {
        (data.len() == width as usize * height as usize).then_some(Self { width, height, data: Cow::Owned(data) })
    }
}

impl<'a> DepthImage<'a> {
    /// Borrows row-major data without copying; `None` if its length is not `width × height`.
    pub fn borrowed(width: u32, height: u32, data: &'a [u16]) -> Option<Self> {
        (data.len() == width as usize * height as usize).then_some(Self { width, height, data: Cow::Borrowed(data) })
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
        self.runs().fold(None, |b, r| {
            let (u0, v0, u1, _) = b.unwrap_or((u32::MAX, r.v, 0, 0));
            Some((u0.min(r.u0), v0, u1.max(r.u1 - 1), r.v))
        })
    }

    /// Number of set pixels.
    pub fn count(&self) -> usize {
        // Eight bytes at a time: the high bit of each byte of `t` is set iff that byte is nonzero.
        const LOW7: u64 = 0x7F7F_7F7F_7F7F_7F7F;
        let words = self.data.chunks_exact(8);
        let tail = words.remainder().iter().filter(|&&b| b != 0).count();
        words
            .map(|w| {
                let w = u64::from_ne_bytes(w.try_into().unwrap());
                let t = ((w & LOW7).wrapping_add(LOW7) | w) & !LOW7;
                t.count_ones() as usize
            })
            .sum::<usize>()
            + tail
    }

    /// The set pixels in row-major order.
    pub fn pixels(&self) -> impl Iterator<Item = Pixel> + '_ {
        self.runs().flat_map(|r| (r.u0..r.u1).map(move |u| Pixel::new(u, r.v)))
    }

    /// Horizontal runs of set pixels in row-major order. Masks of garment regions are a few
    /// hundred runs in a 640×480 image, so run-based stages skip the empty background quickly.
    pub fn runs(&self) -> impl Iterator<Item = Run> + '_ {
        let w = self.width.max(1) as usize;
        self.data.chunks_exact(w).enumerate().flat_map(|(v, row)| RowRuns { row, v: v as u32, at: 0 })
    }

    /// Sets the pixels of a run (which must lie inside the image).
    pub fn fill_run(&mut self, run: Run) {
        let start = run.v as usize * self.width as usize;
        self.data[start + run.u0 as usize..start + run.u1 as usize].fill(1);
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
        let wide = Mask::from_text("0110000000111\n1000000000000\n").unwrap();
        let runs: Vec<(u32, u32, u32)> = wide.runs().map(|r| (r.v, r.u0, r.u1)).collect();
        assert_eq!(runs, vec![(0, 1, 3), (0, 10, 13), (1, 0, 1)]);
        assert_eq!(wide.pixels().count(), wide.count());
        let odd = Mask { width: 11, height: 1, data: vec![0, 255, 1, 128, 0, 0, 0, 0, 7, 0, 9] };
        assert_eq!(odd.count(), 5);
        assert_eq!(wide.bounding_box(), Some((0, 0, 12, 1)));
    }
}

/// Where a garment's tagged region centre appears in a frame: the label of the Predicted-Point
/// model (the simulated cell writes it per frame, `garmentflow label` carries it on).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaggedPoint {
    /// Column, pixels (may lie outside the image).
    pub u: f64,
    /// Row, pixels.
    pub v: f64,
    /// Seen by the camera (false: hidden or out of view; the model should then find nothing).
    pub visible: bool,
}
