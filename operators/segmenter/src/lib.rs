//! Segmenter operator core: turns a depth frame into a binary mask of the garment region.
//!
//! Segmenters: [`MaskFile`] (precomputed masks: labelling, recordings, tests), HSV thresholding
//! of a painted tag, and — with the `onnx` feature — [`onnx::OnnxSegmenter`], the learned U-Net run
//! with ONNX Runtime, and [`point::OnnxPointModel`], the same network trained to find the tagged
//! region centre (the paper's Predicted-Point baselines).

mod hsv;
#[cfg(feature = "onnx")]
pub mod onnx;
#[cfg(feature = "onnx")]
pub mod point;

use std::path::{Path, PathBuf};

pub use hsv::{hsv_mask, rgb_to_hsv, HsvRange};

use garmentflow_types::png_io::{read_png, Channels, DecodedPng, Samples};
use garmentflow_types::{DepthImage, InputError, Mask};

/// Anything that segments a garment region from a depth image.
pub trait Segmenter {
    /// The region mask for `depth`, at the depth image's resolution.
    fn segment(&mut self, depth: &DepthImage) -> Result<Mask, InputError>;
}

/// A "segmenter" that reads a precomputed mask PNG, checking it against the frame's size.
#[derive(Debug, Clone)]
pub struct MaskFile {
    path: PathBuf,
}

impl MaskFile {
    /// A source reading the mask at `path` on each call.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into() }
    }
}

impl Segmenter for MaskFile {
    fn segment(&mut self, depth: &DepthImage) -> Result<Mask, InputError> {
        let mask = read_mask_png(&self.path)?;
        if (mask.width, mask.height) != (depth.width, depth.height) {
            return Err(InputError::new(
                &self.path,
                format!(
                    "mask is {}x{} but the depth image is {}x{}",
                    mask.width, mask.height, depth.width, depth.height
                ),
            ));
        }
        Ok(mask)
    }
}

/// Reads a mask PNG: 8-bit, nonzero = region. For RGB(A) masks a pixel counts if any of its first
/// three channels is nonzero; for grey+alpha masks the grey channel decides.
pub fn read_mask_png(path: &Path) -> Result<Mask, InputError> {
    mask_from_png(read_png(path)?, path)
}

/// A decoded PNG (read from `path`) as a mask, by the rule of [`read_mask_png`].
pub fn mask_from_png(png: DecodedPng, path: &Path) -> Result<Mask, InputError> {
    let bytes = match png.samples {
        Samples::U8(bytes) => bytes,
        Samples::U16(_) => return Err(InputError::new(path, "mask PNG must be 8-bit, found 16-bit")),
    };
    let n = png.channels.count();
    let colour = match png.channels {
        Channels::Gray | Channels::GrayAlpha => 1,
        Channels::Rgb | Channels::Rgba => 3,
    };
    let values: Vec<u8> = bytes.chunks_exact(n).map(|px| px[..colour].iter().any(|&c| c != 0) as u8).collect();
    Mask::from_nonzero(png.width, png.height, &values)
        .ok_or_else(|| InputError::new(path, "mask PNG data does not match its declared size"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_rgba(path: &Path, w: u32, h: u32, data: &[u8]) {
        let file = std::fs::File::create(path).unwrap();
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
        enc.set_color(png::ColorType::Rgba);
        enc.write_header().unwrap().write_image_data(data).unwrap();
    }

    #[test]
    fn colour_masks_count_any_colour_channel_but_not_alpha() {
        let dir = std::env::temp_dir().join(format!("gf-seg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("m.png");
        // pixel 0: alpha only; 1: blue; 2: black; 3: red.
        write_rgba(&p, 4, 1, &[0, 0, 0, 255, 0, 0, 9, 0, 0, 0, 0, 0, 1, 0, 0, 0]);
        let m = read_mask_png(&p).unwrap();
        assert_eq!(m.data, vec![0, 1, 0, 1]);

        let depth = DepthImage::new(5, 1, vec![0; 5]).unwrap();
        let e = MaskFile::new(&p).segment(&depth).unwrap_err().to_string();
        assert!(e.contains("m.png") && e.contains("4x1") && e.contains("5x1"), "{e}");
        std::fs::remove_dir_all(dir).ok();
    }
}
