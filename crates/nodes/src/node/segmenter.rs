//! The `segmenter` node: per frame, the region mask (`mask`, mono8).
//!
//! Variants, chosen by the region profile ([`RegionSegmenter`]): `mask-files` reads the frame's
//! precomputed mask (`<dir>/<frame_id>.png`) on each `depth`; `hsv` thresholds the RGB `image` by
//! the profile's tag colour; `onnx` runs the learned U-Net on each `depth`.

use std::path::PathBuf;

use garmentflow_config::RegionProfile;
use dora_node_api::{DoraArray, MetadataParameters};
use garmentflow_config::segmenter::{RegionSegmenter, SegmenterInput};

use crate::args::ProfileArg;
use crate::message::{self, bytes, frame_id, mask_metadata, send_mask, string, ENCODING};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Port, Stage};

/// The node's declaration.
pub struct SegmenterNode;

/// Arguments of `garmentflow node segmenter`.
#[derive(clap::Args, Debug)]
pub struct SegmenterArgs {
    #[command(flatten)]
    profile: ProfileArg,
}

impl Node for SegmenterNode {
    const NAME: &'static str = "segmenter";
    const ABOUT: &'static str = "The region mask of each frame, by the profile's segmenter (mask files, HSV or the U-Net).";
    const INPUTS: &'static [Port] = &[
        Port { name: "image", payload: "UInt8 W×H×3", about: "RGB (the hsv variant)" },
        Port { name: "depth", payload: "UInt16 W×H", about: "depth (the mask-files and onnx variants)" },
    ];
    const OUTPUTS: &'static [Port] =
        &[Port { name: "mask", payload: "UInt8 W×H", about: "the region, 0 / 255, `encoding: mono8`" }];
    type Args = SegmenterArgs;

    fn build(args: SegmenterArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        let segmenter = RegionSegmenter::open(&args.profile.load(ctx)?, None)?;
        Ok(Launch::Stage(Box::new(SegmenterStage { segmenter })))
    }

    fn check(args: &SegmenterArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        // The profile checks that its model and sidecar exist; opening them needs ONNX Runtime.
        Ok(vec![args.profile.check(ctx)?])
    }
}

/// The segmenter as a stage: it answers the input its variant reads and ignores the other (a
/// dataflow wires both, so that a profile can switch the variant).
pub struct SegmenterStage {
    /// The opened segmenter.
    pub segmenter: RegionSegmenter,
}

impl Stage for SegmenterStage {
    fn taps(&self) -> &'static [&'static str] {
        // The cell's tap of its latest depth frame (garmentflow cell tap depth).
        &["depth"]
    }

    fn switch_profile(&mut self, profile: &RegionProfile) -> eyre::Result<bool> {
        // The new variant and its model are opened before the old are let go.
        self.segmenter = RegionSegmenter::open(profile, None)?;
        Ok(true)
    }

    fn on_input(&mut self, id: &str, meta: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        let mask = match (self.segmenter.input(), id) {
            (SegmenterInput::Depth, "depth") => {
                let depth = message::read_depth(meta, data)?;
                self.segmenter.segment_depth(&frame_id(meta)?, &depth)?
            }
            (SegmenterInput::Rgb, "image") => {
                match string(meta, ENCODING).as_deref() {
                    Some("rgb8") => {}
                    other => eyre::bail!("the hsv segmenter needs rgb8 images, got {other:?}"),
                }
                let (w, h) = message::size(meta)?;
                self.segmenter.segment_rgb(bytes(data, "image")?, w, h)?
            }
            _ => return Ok(()),
        };
        send_mask(out, "mask", mask_metadata(&mask, meta), &mask);
        Ok(())
    }
}
