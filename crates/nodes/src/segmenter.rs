//! The `segmenter` node: per frame, the region mask (`mask`, mono8).
//!
//! Variants, chosen by the region profile: `mask-files` reads the frame's precomputed mask
//! (`<dir>/<frame_id>.png`) on each `depth`; `hsv` thresholds the RGB `image` by the profile's
//! tag colour; `onnx` runs the learned U-Net on each `depth`.

use std::path::PathBuf;

use dora_node_api::{DoraArray, MetadataParameters};
use garmentflow_segmenter::{hsv_mask, HsvRange, MaskFile, Segmenter};

use crate::message::{self, frame_id, mask_message, string, Outbox, ENCODING};
use crate::Stage;

/// The mask-files variant.
pub struct MaskFiles {
    /// Folder of `<frame_id>.png` masks.
    pub dir: PathBuf,
}

impl Stage for MaskFiles {
    fn on_input(
        &mut self,
        id: &str,
        meta: &MetadataParameters,
        data: &DoraArray,
        out: &mut Outbox,
    ) -> eyre::Result<()> {
        if id != "depth" {
            return Ok(()); // the dataflow may wire the RGB image too, for the hsv variant
        }
        let depth = message::read_depth(meta, data)?;
        // The operator's mask-file source reads the PNG and checks it against the frame's size.
        let path = self.dir.join(format!("{}.png", frame_id(meta)?));
        let mask = MaskFile::new(path).segment(&depth).map_err(|e| eyre::eyre!("{e}"))?;
        let (m, payload) = mask_message(&mask, meta);
        out.send("mask", m, payload);
        Ok(())
    }
}

/// The hsv variant.
pub struct HsvTag {
    /// The tag colour.
    pub range: HsvRange,
}

impl Stage for HsvTag {
    fn on_input(
        &mut self,
        id: &str,
        meta: &MetadataParameters,
        data: &DoraArray,
        out: &mut Outbox,
    ) -> eyre::Result<()> {
        if id != "image" {
            return Ok(()); // depth is wired too, for the mask-files variant
        }
        match string(meta, ENCODING).as_deref() {
            Some("rgb8") => {}
            other => eyre::bail!("the hsv segmenter needs rgb8 images, got {other:?}"),
        }
        let rgb: &[u8] = data.try_into().map_err(|e| eyre::eyre!("image is not UInt8: {e}"))?;
        let (w, h) = message::size(meta)?;
        let mask = hsv_mask(rgb, w, h, &self.range)
            .ok_or_else(|| eyre::eyre!("image holds {} bytes, not 3 x {w} x {h}", rgb.len()))?;
        let (m, payload) = mask_message(&mask, meta);
        out.send("mask", m, payload);
        Ok(())
    }
}

/// The onnx variant: the learned U-Net on each depth frame.
pub struct Learned {
    /// The loaded model.
    pub segmenter: garmentflow_segmenter::onnx::OnnxSegmenter,
}

impl Stage for Learned {
    fn on_input(
        &mut self,
        id: &str,
        meta: &MetadataParameters,
        data: &DoraArray,
        out: &mut Outbox,
    ) -> eyre::Result<()> {
        if id != "depth" {
            return Ok(()); // the image is wired too, for the hsv variant: the network sees depth only
        }
        let depth = message::read_depth(meta, data)?;
        let mask = self.segmenter.segment(&depth).map_err(|e| eyre::eyre!("{e}"))?;
        let (m, payload) = mask_message(&mask, meta);
        out.send("mask", m, payload);
        Ok(())
    }
}
