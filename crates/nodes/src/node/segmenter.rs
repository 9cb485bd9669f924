//! The `segmenter` node: per frame, the region mask (`mask`, mono8).
//!
//! Variants, chosen by the region profile ([`RegionSegmenter`]): `mask-files` reads the frame's
//! precomputed mask (`<dir>/<frame_id>.png`) on each `depth`; `hsv` thresholds the RGB `image` by
//! the profile's tag colour; `onnx` runs the learned U-Net on each `depth`.
//!
//! Given several profiles (`GARMENTFLOW_PROFILE=a.yaml,b.yaml`, all segmenting the same image),
//! it segments every frame for each region and sends the mask of the region it finds most pixels
//! of, naming that profile in the mask's `region_profile`; the stages downstream switch to the
//! region each frame names (`runtime::RegionFollower`). A mixed pile is taken region by region.

use std::path::PathBuf;

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_config::segmenter::{shared_input, RegionSegmenter, SegmenterInput};
use garmentflow_config::RegionProfile;

use crate::args::ProfileArg;
use crate::message::{self, bytes, frame_id, mask_metadata, send_mask, string, ENCODING};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Port, Stage, REGION_PROFILE};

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
    const ABOUT: &'static str = "The region mask of each frame, by the profile's segmenter (mask files, HSV or the U-Net); with several profiles, the region found most of.";
    const INPUTS: &'static [Port] = &[
        Port { name: "image", payload: "UInt8 W×H×3", about: "RGB (the hsv variant)" },
        Port { name: "depth", payload: "UInt16 W×H", about: "depth (the mask-files and onnx variants)" },
    ];
    const OUTPUTS: &'static [Port] = &[Port {
        name: "mask",
        payload: "UInt8 W×H",
        about: "the region, 0 / 255, `encoding: mono8`; `region_profile`: the profile chosen (several profiles)",
    }];
    type Args = SegmenterArgs;

    fn build(args: SegmenterArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        let mut stage = SegmenterStage { regions: Vec::new(), chosen: None };
        stage.switch_profiles(&args.profile.load_all(ctx)?)?;
        Ok(Launch::Stage(Box::new(stage)))
    }

    fn check(args: &SegmenterArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        // The profile checks that its model and sidecar exist; opening them needs ONNX Runtime.
        let profiles = args.profile.load_all(ctx)?;
        shared_input(&profiles)?;
        Ok(profiles.into_iter().map(|(p, _)| p).collect())
    }
}

/// One region the segmenter looks for: its profile's file and name, and its opened segmenter.
pub struct Region {
    /// The profile's file, as the dataflow names it (what the masks' `region_profile` says).
    pub path: PathBuf,
    /// The profile's `region`.
    pub name: String,
    /// Its segmenter.
    pub segmenter: RegionSegmenter,
}

/// The segmenter as a stage: it answers the input its variant reads and ignores the other (a
/// dataflow wires both, so that a profile can switch the variant). With several regions it
/// segments each frame for every one, sends the mask of the region it found most pixels of (the
/// first region's, when it finds none) and names that region's profile in the mask's metadata.
pub struct SegmenterStage {
    regions: Vec<Region>,
    /// The region chosen for the last frame (logged when it changes).
    chosen: Option<usize>,
}

impl SegmenterStage {
    /// A stage with one segmenter.
    pub fn new(segmenter: RegionSegmenter) -> Self {
        Self { regions: vec![Region { path: PathBuf::new(), name: String::new(), segmenter }], chosen: None }
    }

}

impl Stage for SegmenterStage {
    fn taps(&self) -> &'static [&'static str] {
        // The cell's tap of its latest depth frame (garmentflow cell tap depth).
        &["depth"]
    }

    fn switch_profile(&mut self, profile: &RegionProfile) -> eyre::Result<bool> {
        // The new variant and its model are opened before the old are let go; an operator's
        // one profile ends a choice between regions.
        *self = Self::new(RegionSegmenter::open(profile, None)?);
        Ok(true)
    }

    fn switch_profiles(&mut self, profiles: &[(PathBuf, RegionProfile)]) -> eyre::Result<bool> {
        // Before any model is opened.
        shared_input(profiles)?;
        let mut regions = Vec::new();
        for (path, profile) in profiles {
            let segmenter = RegionSegmenter::open(profile, None)?;
            regions.push(Region { path: path.clone(), name: profile.region.clone(), segmenter });
        }
        *self = Self { regions, chosen: None };
        Ok(true)
    }

    fn on_input(&mut self, id: &str, meta: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        let input = self.regions[0].segmenter.input();
        let mut masks = Vec::with_capacity(self.regions.len());
        match (input, id) {
            (SegmenterInput::Depth, "depth") => {
                let depth = message::read_depth(meta, data)?;
                let frame = frame_id(meta)?;
                for r in &mut self.regions {
                    masks.push(r.segmenter.segment_depth(&frame, &depth)?);
                }
            }
            (SegmenterInput::Rgb, "image") => {
                match string(meta, ENCODING).as_deref() {
                    Some("rgb8") => {}
                    other => eyre::bail!("the hsv segmenter needs rgb8 images, got {other:?}"),
                }
                let (w, h) = message::size(meta)?;
                let rgb = bytes(data, "image")?;
                for r in &mut self.regions {
                    masks.push(r.segmenter.segment_rgb(rgb, w, h)?);
                }
            }
            _ => return Ok(()),
        }
        let mut metadata = mask_metadata(&masks[0], meta);
        let pick = if self.regions.len() > 1 {
            let found: Vec<usize> = masks.iter().map(|m| m.count()).collect();
            // The most pixels wins; ties (none found anywhere) go to the first region.
            let pick = (0..found.len()).fold(0, |best, k| if found[k] > found[best] { k } else { best });
            if self.chosen != Some(pick) {
                let counts: Vec<String> =
                    self.regions.iter().zip(&found).map(|(r, n)| format!("{} {n} px", r.name)).collect();
                eprintln!("segmenter: frame {}: region {} ({})", frame_id(meta).unwrap_or_default(), self.regions[pick].name, counts.join(", "));
            }
            let path = self.regions[pick].path.display().to_string();
            metadata.insert(REGION_PROFILE.into(), Parameter::String(path));
            pick
        } else {
            0
        };
        self.chosen = Some(pick);
        send_mask(out, "mask", metadata, &masks[pick]);
        Ok(())
    }
}
