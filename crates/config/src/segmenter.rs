//! The segmenter a region profile names, opened once: the one place that turns a profile's
//! `segmenter:` block into something that segments frames. The segmenter node, the grasping
//! benchmark and `garmentflow grasp --profile` all use it.

use std::path::PathBuf;

use garmentflow_segmenter::onnx::OnnxSegmenter;
use garmentflow_segmenter::{hsv_mask, HsvRange, MaskFile, Segmenter};
use garmentflow_types::{DepthImage, InputError, Mask};

use crate::{RegionProfile, SegmenterConfig};

/// Which image a segmenter reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SegmenterInput {
    /// The depth image (mask files are looked up by its frame; the U-Net sees depth only).
    Depth,
    /// The RGB image (the painted tag's colour).
    Rgb,
}

/// An opened segmenter.
pub enum RegionSegmenter {
    /// Precomputed masks, `<dir>/<frame>.png`.
    MaskFiles(PathBuf),
    /// The profile's tag colour thresholded in HSV.
    Hsv(HsvRange),
    /// The learned U-Net.
    Onnx(Box<OnnxSegmenter>),
}

impl SegmenterInput {
    /// The image a configured segmenter reads (without opening it).
    pub fn of(config: &SegmenterConfig) -> Self {
        match config {
            SegmenterConfig::Hsv => SegmenterInput::Rgb,
            SegmenterConfig::MaskFiles { .. } | SegmenterConfig::Onnx { .. } => SegmenterInput::Depth,
        }
    }

    /// The image, in words.
    pub fn image(self) -> &'static str {
        match self {
            SegmenterInput::Depth => "the depth image",
            SegmenterInput::Rgb => "the RGB image",
        }
    }
}

/// The one image the segmenters of `profiles` read; an error naming the first and another that
/// reads a different one: a choice between regions compares masks of the same frame.
pub fn shared_input(profiles: &[(PathBuf, RegionProfile)]) -> Result<SegmenterInput, InputError> {
    let Some((first, profile)) = profiles.first() else {
        return Err(InputError::new("GARMENTFLOW_PROFILE", "no region profile named"));
    };
    let input = SegmenterInput::of(&profile.segmenter);
    match profiles.iter().find(|(_, p)| SegmenterInput::of(&p.segmenter) != input) {
        Some((other, p)) => Err(InputError::new(
            first,
            format!(
                "segments {} and {} {}: the regions to choose between must be segmented from the same image",
                input.image(),
                other.display(),
                SegmenterInput::of(&p.segmenter).image()
            ),
        )),
        None => Ok(input),
    }
}

impl RegionSegmenter {
    /// Opens the segmenter `profile` names (loading the model, for the U-Net, with the profile's
    /// threads or `threads` when given: a benchmark running one scene per core wants one).
    pub fn open(profile: &RegionProfile, threads: Option<usize>) -> Result<Self, InputError> {
        Ok(match &profile.segmenter {
            SegmenterConfig::MaskFiles { dir } => Self::MaskFiles(dir.clone()),
            SegmenterConfig::Hsv => Self::Hsv(profile.tag_colour),
            SegmenterConfig::Onnx { model, threads: own } => {
                Self::Onnx(Box::new(OnnxSegmenter::open(model, threads.unwrap_or(*own))?))
            }
        })
    }

    /// The image it segments.
    pub fn input(&self) -> SegmenterInput {
        match self {
            Self::Hsv(_) => SegmenterInput::Rgb,
            Self::MaskFiles(_) | Self::Onnx(_) => SegmenterInput::Depth,
        }
    }

    /// The region of frame `frame` from its depth image (mask files and the U-Net).
    pub fn segment_depth(&mut self, frame: &str, depth: &DepthImage) -> Result<Mask, InputError> {
        match self {
            Self::MaskFiles(dir) => MaskFile::new(dir.join(format!("{frame}.png"))).segment(depth),
            Self::Onnx(model) => model.segment(depth),
            Self::Hsv(_) => Err(InputError::new(frame, "the hsv segmenter needs the RGB image, not depth")),
        }
    }

    /// The region from an RGB image of `width × height` (the HSV tag).
    pub fn segment_rgb(&mut self, rgb: &[u8], width: u32, height: u32) -> Result<Mask, InputError> {
        match self {
            Self::Hsv(range) => hsv_mask(rgb, width, height, range).ok_or_else(|| {
                InputError::new("image", format!("the image holds {} bytes, not 3 × {width} × {height}", rgb.len()))
            }),
            _ => Err(InputError::new("image", "this segmenter reads the depth image, not RGB")),
        }
    }
}
