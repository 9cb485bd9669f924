//! Labelling: HSV masks from the RGB, optional opening, shuffled splits by garment, the dataset
//! on disk with its manifest.

use std::collections::BTreeSet;
use std::path::Path;

use garmentflow_camera::read_depth_png;
use garmentflow_segmenter::{hsv_mask, HsvRange};
use garmentflow_types::png_io::{read_png, write_gray16, write_gray8, Channels, Samples};
use garmentflow_types::rng::splitmix64;
use garmentflow_types::{InputError, TaggedPoint};
use serde::{Deserialize, Serialize};

use crate::folders::FrameSource;
use crate::morphology::open;

/// One recorded frame in memory.
#[derive(Debug, Clone)]
pub struct Frame {
    /// The garment it shows.
    pub garment: String,
    /// Its name within the garment's recording.
    pub frame: String,
    /// Where it came from (a file, or `recording.mcap#frame`), for the manifest.
    pub source: String,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Interleaved RGB8, used only for the label.
    pub rgb: Vec<u8>,
    /// Raw depth, what the network sees.
    pub depth: Vec<u16>,
    /// The tagged region centre, where the recording has it.
    pub point: Option<TaggedPoint>,
}

/// Reads a `point/<frame>.json` label.
pub fn read_point_label(path: &Path) -> Result<TaggedPoint, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")))?;
    let p: TaggedPoint = serde_json::from_str(&text)
        .map_err(|e| InputError::at(path, e.line(), e.column(), format!("not a point label: {e}")))?;
    if !(p.u.is_finite() && p.v.is_finite()) {
        return Err(InputError::new(path, "the point's coordinates are not finite"));
    }
    Ok(p)
}

impl Frame {
    /// Reads a frame's two PNGs (RGB or RGBA 8-bit, depth 16-bit grey, the same size).
    pub fn read(src: &FrameSource) -> Result<Self, InputError> {
        let depth = read_depth_png(&src.depth)?;
        let png = read_png(&src.rgb)?;
        let rgb = match (png.channels, png.samples) {
            (Channels::Rgb, Samples::U8(v)) => v,
            (Channels::Rgba, Samples::U8(v)) => v.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect(),
            _ => return Err(InputError::new(&src.rgb, "the RGB frame must be 8-bit RGB or RGBA")),
        };
        if (png.width, png.height) != (depth.width, depth.height) {
            let msg =
                format!("RGB is {}x{} but its depth frame is {}x{}", png.width, png.height, depth.width, depth.height);
            return Err(InputError::new(&src.rgb, msg));
        }
        Ok(Self {
            garment: src.garment.clone(),
            frame: src.frame.clone(),
            source: src.depth.display().to_string(),
            width: depth.width,
            height: depth.height,
            rgb,
            depth: depth.data.into_owned(),
            point: src.point.as_deref().map(read_point_label).transpose()?,
        })
    }
}

/// How to label and split.
#[derive(Debug, Clone)]
pub struct LabelOptions {
    /// The painted region's colour (the region profile's `tag_colour`).
    pub range: HsvRange,
    /// Opening radius in 3×3 steps (0: none).
    pub open_radius: u32,
    /// Garments kept out of training and validation: the `test` split (the paper's unseen garments).
    pub unseen: Vec<String>,
    /// Fraction of the other garments' frames for validation.
    pub val_fraction: f64,
    /// Seed of the shuffle.
    pub seed: u64,
    /// Frames whose mask has fewer pixels are left out (and counted).
    pub min_pixels: usize,
    /// Replace a dataset already in the output folder (its manifest; refused otherwise).
    pub replace: bool,
}

/// Which part of the dataset a frame is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training.
    Train,
    /// Validation (seen garments, held-out frames).
    Val,
    /// Test (unseen garments).
    Test,
}

/// One sample in the manifest.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ManifestEntry {
    /// `<garment>__<frame>`, also the file name.
    pub id: String,
    /// The garment.
    pub garment: String,
    /// The frame.
    pub frame: String,
    /// Its split.
    pub split: Split,
    /// `depth/<id>.png`, relative to the manifest.
    pub depth: String,
    /// `mask/<id>.png` (0 / 255), relative to the manifest.
    pub mask: String,
    /// Pixels in the mask.
    pub region_pixels: usize,
    /// The recording it came from.
    pub source: String,
    /// The tagged region centre, where the recording labels it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<TaggedPoint>,
}

/// `manifest.json`: how the dataset was made and its samples, in shuffled order.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    /// Format tag.
    pub format: String,
    /// HSV range `{h, s, v}` used.
    pub hsv: [[u8; 2]; 3],
    /// Opening radius.
    pub open_radius: u32,
    /// Shuffle seed.
    pub seed: u64,
    /// Validation fraction of seen garments.
    pub val_fraction: f64,
    /// Garments in the test split.
    pub unseen: Vec<String>,
    /// Frames left out for having fewer than `min_pixels` region pixels.
    pub skipped: usize,
    /// Samples per split: train, val, test.
    pub counts: [usize; 3],
    /// The samples.
    pub samples: Vec<ManifestEntry>,
}

/// The manifest's format tag.
pub const FORMAT: &str = "garmentflow-dataset/1";

/// Reads `<dir>/manifest.json`.
pub fn read_manifest(dir: &Path) -> Result<Manifest, InputError> {
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path).map_err(|e| InputError::new(&path, format!("cannot read: {e}")))?;
    let m: Manifest = serde_json::from_str(&text)
        .map_err(|e| InputError::at(&path, e.line(), e.column(), format!("not a dataset manifest: {e}")))?;
    if m.format != FORMAT {
        return Err(InputError::new(&path, format!("format `{}` is not {FORMAT}", m.format)));
    }
    Ok(m)
}

/// Fisher–Yates with SplitMix64 draws (the k-th draw is SplitMix64's k-th output for `seed`).
fn shuffle<T>(items: &mut [T], seed: u64) {
    for (k, i) in (1..items.len()).rev().enumerate() {
        let draw = splitmix64(seed.wrapping_add((k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)));
        items.swap(i, (draw % (i as u64 + 1)) as usize);
    }
}

/// Labels `frames` into `out` (`depth/`, `mask/`, `manifest.json`). `out` must not hold a
/// dataset already, unless `options.replace`.
pub fn label(
    frames: impl IntoIterator<Item = Result<Frame, InputError>>,
    out: &Path,
    options: &LabelOptions,
) -> Result<Manifest, InputError> {
    if !(0.0..1.0).contains(&options.val_fraction) {
        return Err(InputError::new(out, format!("val fraction {} is not in [0, 1)", options.val_fraction)));
    }
    let manifest_path = out.join("manifest.json");
    if manifest_path.exists() && !options.replace {
        return Err(InputError::new(
            &manifest_path,
            "a dataset is already there: pass --force to replace it, or choose another output folder",
        ));
    }
    for sub in ["depth", "mask"] {
        std::fs::create_dir_all(out.join(sub))
            .map_err(|e| InputError::new(out.join(sub), format!("cannot create: {e}")))?;
    }
    let mut entries = Vec::new();
    let mut garments = BTreeSet::new();
    let mut skipped = 0;
    for frame in frames {
        let f = frame?;
        garments.insert(f.garment.clone());
        let raw = hsv_mask(&f.rgb, f.width, f.height, &options.range)
            .ok_or_else(|| InputError::new(&f.source, "RGB and depth sizes disagree"))?;
        let mask = open(&raw, options.open_radius);
        let pixels = mask.count();
        if pixels < options.min_pixels {
            skipped += 1;
            continue;
        }
        let id = format!("{}__{}", f.garment, f.frame);
        let (depth, mask_file) = (format!("depth/{id}.png"), format!("mask/{id}.png"));
        write_gray16(&out.join(&depth), f.width, f.height, &f.depth)?;
        let bytes: Vec<u8> = mask.data.iter().map(|&v| v * 255).collect();
        write_gray8(&out.join(&mask_file), f.width, f.height, &bytes)?;
        entries.push(ManifestEntry {
            id,
            garment: f.garment,
            frame: f.frame,
            split: Split::Train,
            depth,
            mask: mask_file,
            region_pixels: pixels,
            source: f.source,
            point: f.point,
        });
    }
    if let Some(missing) = options.unseen.iter().find(|g| !garments.contains(*g)) {
        let known: Vec<&str> = garments.iter().map(String::as_str).collect();
        return Err(InputError::new(
            out,
            format!("unseen garment `{missing}` is not in the recordings ({})", known.join(", ")),
        ));
    }
    if entries.is_empty() {
        return Err(InputError::new(out, "no frame has a labelled region"));
    }
    shuffle(&mut entries, options.seed);
    let seen = entries.iter().filter(|e| !options.unseen.contains(&e.garment)).count();
    let mut val_left = (options.val_fraction * seen as f64).round() as usize;
    for e in &mut entries {
        e.split = if options.unseen.contains(&e.garment) {
            Split::Test
        } else if val_left > 0 {
            val_left -= 1;
            Split::Val
        } else {
            Split::Train
        };
    }
    let count = |s: Split| entries.iter().filter(|e| e.split == s).count();
    let manifest = Manifest {
        format: FORMAT.into(),
        hsv: [options.range.h, options.range.s, options.range.v],
        open_radius: options.open_radius,
        seed: options.seed,
        val_fraction: options.val_fraction,
        unseen: options.unseen.clone(),
        skipped,
        counts: [count(Split::Train), count(Split::Val), count(Split::Test)],
        samples: entries,
    };
    let json = serde_json::to_string_pretty(&manifest).map_err(|e| InputError::new(&manifest_path, e.to_string()))?;
    garmentflow_types::write_atomic(&manifest_path, json.as_bytes())?;
    Ok(manifest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shuffle_is_a_seeded_permutation() {
        let mut a: Vec<u32> = (0..50).collect();
        let mut b = a.clone();
        shuffle(&mut a, 7);
        shuffle(&mut b, 7);
        assert_eq!(a, b);
        assert_ne!(a, (0..50).collect::<Vec<_>>());
        let mut sorted = a.clone();
        sorted.sort();
        assert_eq!(sorted, (0..50).collect::<Vec<_>>());
        let mut c: Vec<u32> = (0..50).collect();
        shuffle(&mut c, 8);
        assert_ne!(a, c);
    }
}
