//! `garmentflow label`: a segmentation dataset from recordings of garments with a painted region.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;
use garmentflow_config::RegionProfile;
use garmentflow_dataset::{find_frames, label, Frame, LabelOptions};
use garmentflow_nodes::message::{frame_id, size};
use garmentflow_nodes::recording::read_recording;
use garmentflow_nodes::runtime::Payload;
use garmentflow_types::InputError;

use crate::progress::Progress;

/// Arguments of `garmentflow label`.
#[derive(Args)]
pub struct LabelArgs {
    /// Recordings: a garment folder (`rgb/`, `depth/`), a folder of garment folders, or an MCAP
    /// recording with `camera/image` and `camera/depth` (the garment is the file's stem).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// The dataset folder to write (`depth/`, `mask/`, `manifest.json`): new or empty, one
    /// dataset per folder.
    #[arg(short, long)]
    output: PathBuf,
    /// Write into a folder that already holds files (a dataset there is replaced; files the new
    /// manifest does not list stay but are not part of the dataset).
    #[arg(long)]
    force: bool,
    /// Region profile whose `tag_colour` is the painted region's HSV range.
    #[arg(long, env = "GARMENTFLOW_PROFILE", default_value = "config/regions/collar.yaml")]
    profile: PathBuf,
    /// Opening radius (3×3 steps) applied to the masks; 0 keeps them as thresholded.
    #[arg(long = "open", default_value_t = 1)]
    open_radius: u32,
    /// Garments kept for testing only (unseen in training), comma-separated.
    #[arg(long, value_delimiter = ',')]
    unseen: Vec<String>,
    /// Fraction of the seen garments' frames used for validation.
    #[arg(long, default_value_t = 0.1)]
    val_fraction: f64,
    /// Shuffle seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Frames with fewer region pixels are left out.
    #[arg(long, default_value_t = 1)]
    min_pixels: usize,
}

/// The frames of an MCAP recording: `camera/image` and `camera/depth` paired by frame id.
fn mcap_frames(path: &Path) -> Result<Vec<Frame>, InputError> {
    let messages = read_recording(path).map_err(|e| InputError::new(path, format!("{e:#}")))?;
    let garment = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut images: BTreeMap<String, Vec<u8>> = BTreeMap::new();
    let mut frames = Vec::new();
    for m in &messages {
        let Ok(id) = frame_id(&m.metadata) else { continue };
        match (m.topic.as_str(), &m.payload) {
            ("camera/image", Payload::U8(rgb)) => {
                images.insert(id, rgb.clone());
            }
            ("camera/depth", Payload::U16(depth)) => {
                let (width, height) =
                    size(&m.metadata).map_err(|e| InputError::new(path, format!("frame {id}: {e}")))?;
                let Some(rgb) = images.remove(&id) else {
                    return Err(InputError::new(path, format!("frame {id}: depth without an RGB image before it")));
                };
                if depth.len() != (width * height) as usize || rgb.len() != 3 * depth.len() {
                    return Err(InputError::new(
                        path,
                        format!("frame {id}: image sizes do not match {width}x{height}"),
                    ));
                }
                let source = format!("{}#{id}", path.display());
                frames.push(Frame {
                    garment: garment.clone(),
                    frame: id,
                    source,
                    width,
                    height,
                    rgb,
                    depth: depth.clone(),
                    point: None,
                });
            }
            _ => {}
        }
    }
    if frames.is_empty() {
        return Err(InputError::new(path, "no camera/image + camera/depth frames in the recording"));
    }
    Ok(frames)
}

fn run_inner(args: &LabelArgs) -> Result<(), InputError> {
    // Before any recording is read: a folder with files in it (a dataset, or the frames of a run
    // that failed half way) is not written into unless asked.
    garmentflow_types::refuse_existing([&args.output], args.force)?;
    let profile = RegionProfile::from_file(&args.profile)?;
    let mut frames: Vec<Box<dyn FnOnce() -> Result<Frame, InputError>>> = Vec::new();
    for input in &args.inputs {
        if input.extension().is_some_and(|e| e == "mcap") {
            for f in mcap_frames(input)? {
                frames.push(Box::new(move || Ok(f)));
            }
        } else {
            for src in find_frames(input)? {
                frames.push(Box::new(move || Frame::read(&src)));
            }
        }
    }
    let options = LabelOptions {
        range: profile.tag_colour,
        open_radius: args.open_radius,
        unseen: args.unseen.clone(),
        val_fraction: args.val_fraction,
        seed: args.seed,
        min_pixels: args.min_pixels,
        replace: args.force,
    };
    let progress = Progress::new(frames.len() as u64, "frames");
    let m = label(
        frames.into_iter().map(|f| {
            progress.inc();
            f()
        }),
        &args.output,
        &options,
    )?;
    progress.finish();
    println!(
        "{}: {} samples (train {}, val {}, test {}), {} frames without a region left out",
        args.output.join("manifest.json").display(),
        m.samples.len(),
        m.counts[0],
        m.counts[1],
        m.counts[2],
        m.skipped
    );
    Ok(())
}

/// Runs `garmentflow label`; bad inputs exit 1 with the file named.
pub fn run(args: &LabelArgs) -> ExitCode {
    match run_inner(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
