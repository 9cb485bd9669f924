//! The `camera` node's replay source: a folder of recorded depth frames (and, optionally, the
//! RGB frames taken with them), one frame per `tick`.
//!
//! Layout: `<dir>/depth/<frame>.png` (16-bit) and optionally `<dir>/rgb/<frame>.png` (8-bit RGB);
//! frames play in file-name order and `<frame>` becomes the `frame_id`. A real D435i is the
//! `dora-pyrealsense` hub node instead (see `dataflow.yml`).

use std::path::{Path, PathBuf};

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_camera::read_depth_png;
use garmentflow_types::png_io::{read_png, Channels, Samples};
use garmentflow_types::{CameraModel, InputError};

use crate::message::{depth_metadata, Outbox, Payload, ENCODING};
use crate::Stage;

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
        let depth = read_depth_png(&frame.depth)?;
        if (depth.width, depth.height) != (self.camera.width, self.camera.height) {
            return Err(InputError::new(
                &frame.depth,
                format!(
                    "depth is {}x{} but the camera is {}x{}",
                    depth.width, depth.height, self.camera.width, self.camera.height
                ),
            ));
        }
        let meta = depth_metadata(&self.camera, &frame.name, self.played as i64 * self.period_ns);
        if let Some(rgb_path) = &frame.rgb {
            let png = read_png(rgb_path)?;
            let rgb = match (png.channels, png.samples) {
                (Channels::Rgb, Samples::U8(v)) if (png.width, png.height) == (depth.width, depth.height) => v,
                _ => return Err(InputError::new(rgb_path, "RGB frame must be 8-bit RGB of the depth frame's size")),
            };
            let mut m = meta.clone();
            m.insert(ENCODING.into(), Parameter::String("rgb8".into()));
            out.send("image", m, Payload::U8(rgb));
        }
        out.send("depth", meta, Payload::U16(depth.data.into_owned()));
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
        result.map_err(|e| eyre::eyre!("{e}"))
    }

    fn finished(&self) -> bool {
        !self.looping && self.played >= self.frames.len()
    }
}
