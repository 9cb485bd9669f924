//! The `camera` node: a folder of recorded depth frames (and, optionally, the RGB frames taken
//! with them) played one frame per `tick`.
//!
//! Layout: `<dir>/depth/<frame>.png` (16-bit) and optionally `<dir>/rgb/<frame>.png` (8-bit RGB);
//! frames play in file-name order and `<frame>` becomes the `frame_id`. A real D435i is the
//! `dora-pyrealsense` hub node instead (see `dataflow.yml`).

use std::path::{Path, PathBuf};

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_types::png_io::{read_gray16_into, read_png, Channels, Samples};
use garmentflow_types::{CameraModel, InputError};

use crate::args::CameraArg;
use crate::message::{depth_metadata, ENCODING};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Payload, Port, Stage};

/// The node's declaration.
pub struct CameraNode;

/// Arguments of `garmentflow node camera`.
#[derive(clap::Args, Debug)]
pub struct CameraArgs {
    /// The recording folder to replay (depth/*.png, optional rgb/*.png).
    #[arg(long)]
    frames: PathBuf,
    #[command(flatten)]
    camera: CameraArg,
    /// Replay in a loop rather than once.
    #[arg(long = "loop")]
    looping: bool,
    /// Timestamp step between replayed frames, milliseconds.
    #[arg(long, default_value_t = 66)]
    period_ms: i64,
}

impl Node for CameraNode {
    const NAME: &'static str = "camera";
    const ABOUT: &'static str = "A recorded camera: one depth frame (and its RGB frame) per tick.";
    const INPUTS: &'static [Port] = &[Port { name: "tick", payload: "timer", about: "sends the next frame" }];
    const OUTPUTS: &'static [Port] = &[
        Port { name: "image", payload: "UInt8 W×H×3", about: "RGB, `encoding: rgb8` (when the recording has it)" },
        Port { name: "depth", payload: "UInt16 W×H", about: "raw depth, `encoding: mono16`" },
    ];
    type Args = CameraArgs;

    fn build(args: CameraArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        let camera = args.camera.load(ctx)?;
        let replay = ReplayCamera::open(&ctx.path(&args.frames), camera, args.looping, args.period_ms * 1_000_000)?;
        Ok(Launch::Stage(Box::new(replay)))
    }

    fn check(args: &CameraArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        let frames = ctx.path(&args.frames);
        if !frames.is_dir() {
            eyre::bail!("--frames {}: not a folder", frames.display());
        }
        Ok(vec![args.camera.check(ctx)?, frames])
    }
}

/// One recorded frame on disk.
#[derive(Debug, Clone)]
struct Frame {
    name: String,
    depth: PathBuf,
    rgb: Option<PathBuf>,
}

/// Plays a recorded folder.
pub struct ReplayCamera {
    camera: CameraModel,
    frames: Vec<Frame>,
    looping: bool,
    period_ns: i64,
    played: usize,
}

impl ReplayCamera {
    /// Opens a recording folder. Timestamps are synthetic and deterministic: frame `k` of the
    /// replay is stamped `k × period_ns`, so replays are identical run to run.
    pub fn open(dir: &Path, camera: CameraModel, looping: bool, period_ns: i64) -> Result<Self, InputError> {
        let depth_dir = dir.join("depth");
        let entries = std::fs::read_dir(&depth_dir)
            .map_err(|e| InputError::new(&depth_dir, format!("cannot list depth frames: {e}")))?;
        let mut frames = Vec::new();
        for entry in entries {
            let path = entry.map_err(|e| InputError::new(&depth_dir, e.to_string()))?.path();
            if path.extension().is_some_and(|x| x == "png") {
                let name = path.file_stem().unwrap_or_default().to_string_lossy().into_owned();
                let rgb = dir.join("rgb").join(format!("{name}.png"));
                frames.push(Frame { name, depth: path, rgb: rgb.exists().then_some(rgb) });
            }
        }
        if frames.is_empty() {
            return Err(InputError::new(&depth_dir, "no depth frames (*.png) to replay"));
        }
        frames.sort_by(|a, b| a.name.cmp(&b.name));
        Ok(Self { camera, frames, looping, period_ns, played: 0 })
    }

    fn emit(&self, frame: &Frame, out: &mut Outbox) -> Result<(), InputError> {
        let (w, h) = (self.camera.width, self.camera.height);
        let meta = depth_metadata(&self.camera, &frame.name, self.played as i64 * self.period_ns);
        // The RGB frame is read and checked first, so that a bad frame sends nothing.
        let rgb = match &frame.rgb {
            None => None,
            Some(rgb_path) => {
                let png = read_png(rgb_path)?;
                match (png.channels, png.samples) {
                    (Channels::Rgb, Samples::U8(v)) if (png.width, png.height) == (w, h) => Some(v),
                    _ => return Err(InputError::new(rgb_path, "RGB frame must be 8-bit RGB of the depth frame's size")),
                }
            }
        };
        // The depth is decoded straight into the frame it is sent in.
        out.send_frame::<u16, InputError>("depth", meta.clone(), (w * h) as usize, |px| {
            read_gray16_into(&frame.depth, w, h, px)
        })?;
        if let Some(rgb) = rgb {
            let mut m = meta;
            m.insert(ENCODING.into(), Parameter::String("rgb8".into()));
            out.send("image", m, Payload::U8(rgb));
        }
        Ok(())
    }
}

impl Stage for ReplayCamera {
    fn on_input(&mut self, _id: &str, _m: &MetadataParameters, _d: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        if self.finished() {
            return Ok(());
        }
        let frame = self.frames[self.played % self.frames.len()].clone();
        let result = self.emit(&frame, out);
        self.played += 1;
        Ok(result?)
    }

    fn finished(&self) -> bool {
        !self.looping && self.played >= self.frames.len()
    }
}
