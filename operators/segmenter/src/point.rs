//! The point-prediction model of the paper's Predicted-Point baselines (B1, B2): the same U-Net
//! and export as the segmenter (`training/ --task point`), whose single output is a heatmap of the
//! tagged region centre. Its peak, where its probability reaches the sidecar's threshold, is the
//! predicted point, brought back to camera pixels.

use std::path::Path;

use garmentflow_types::{DepthImage, InputError, Pixel};

use crate::onnx::{ModelConfig, OnnxModel};

/// The sidecar format of a point model.
pub const POINT_FORMAT: &str = "garmentflow-point/1";

/// Where the model puts the tagged point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictedPoint {
    /// Column in camera pixels (the peak cell's centre mapped back; may be fractional).
    pub u: f64,
    /// Row in camera pixels.
    pub v: f64,
    /// The camera pixel it falls in.
    pub pixel: Pixel,
    /// The peak's probability.
    pub probability: f64,
}

/// The peak of `logits` (`height × width` row-major): (row, column, logit), the first of equal
/// maxima in row-major order, as NumPy's and PyTorch's argmax pick it.
pub fn peak(logits: &[f32], width: usize) -> Option<(usize, usize, f32)> {
    let mut best: Option<(usize, f32)> = None;
    for (k, &l) in logits.iter().enumerate() {
        if best.is_none_or(|(_, b)| l > b) {
            best = Some((k, l));
        }
    }
    best.map(|(k, l)| (k / width, k % width, l))
}

/// A network cell's centre in camera pixels: `(i + 0.5) · camera / network − 0.5`.
pub fn to_camera(index: usize, network: usize, camera: u32) -> f64 {
    (index as f64 + 0.5) * camera as f64 / network as f64 - 0.5
}

/// A point-prediction U-Net.
pub struct OnnxPointModel {
    model: OnnxModel,
}

impl OnnxPointModel {
    /// Loads `model` (`.onnx`) and its sidecar (`.json` beside it, format `garmentflow-point/1`),
    /// with `threads` intra-op threads.
    pub fn open(model: &Path, threads: usize) -> Result<Self, InputError> {
        Ok(Self { model: OnnxModel::open(model, threads, POINT_FORMAT)? })
    }

    /// The sidecar's settings (its threshold is the peak probability a point needs).
    pub fn config(&self) -> &ModelConfig {
        self.model.config()
    }

    /// The heatmap's logits for `depth`, network size, row-major.
    pub fn logits(&mut self, depth: &DepthImage) -> Result<Vec<f32>, InputError> {
        self.model.logits(depth)
    }

    /// The predicted point, or `None` when the heatmap's peak stays below the threshold (the
    /// model sees no tag: hidden, or out of view).
    pub fn predict(&mut self, depth: &DepthImage) -> Result<Option<PredictedPoint>, InputError> {
        let logits = self.logits(depth)?;
        let c = self.config().input;
        let Some((row, col, logit)) = peak(&logits, c.width) else { return Ok(None) };
        let probability = 1.0 / (1.0 + (-(logit as f64)).exp());
        if probability < self.config().threshold {
            return Ok(None);
        }
        let (u, v) = (to_camera(col, c.width, depth.width), to_camera(row, c.height, depth.height));
        let clamp = |x: f64, n: u32| x.round().clamp(0.0, (n - 1) as f64) as u32;
        let pixel = Pixel { u: clamp(u, depth.width), v: clamp(v, depth.height) };
        Ok(Some(PredictedPoint { u, v, pixel, probability }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peak_is_the_first_maximum_in_row_major_order() {
        assert_eq!(peak(&[0.0, 2.0, 1.0, 2.0, -1.0, 0.5], 3), Some((0, 1, 2.0)));
        assert_eq!(peak(&[-3.0, -1.0, -2.0, -1.5], 2), Some((0, 1, -1.0)));
        assert_eq!(peak(&[], 4), None);
    }

    #[test]
    fn network_cells_map_to_camera_pixel_centres() {
        // 320 columns over 640: cell 0 covers camera pixels 0 and 1, whose centre is 0.5.
        assert_eq!(to_camera(0, 320, 640), 0.5);
        assert_eq!(to_camera(319, 320, 640), 638.5);
        assert_eq!(to_camera(5, 10, 10), 5.0);
    }
}
