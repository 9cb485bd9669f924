//! Recorded frames on disk: a garment folder holds `rgb/<frame>.png` and `depth/<frame>.png`
//! (what `garmentflow sim record` and the replay camera use), and optionally
//! `point/<frame>.json`, the tagged region centre `{"u", "v", "visible"}` (the simulated cell
//! writes it); a recordings folder holds garment folders.

use std::path::{Path, PathBuf};

use garmentflow_types::InputError;

/// One recorded frame's files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameSource {
    /// The garment (its folder's name).
    pub garment: String,
    /// The frame (the file stem).
    pub frame: String,
    /// The RGB image.
    pub rgb: PathBuf,
    /// The depth image.
    pub depth: PathBuf,
    /// The tagged point's label, where the recording has one.
    pub point: Option<PathBuf>,
}

fn pngs(dir: &Path) -> Result<Vec<PathBuf>, InputError> {
    let entries = std::fs::read_dir(dir).map_err(|e| InputError::new(dir, format!("cannot list: {e}")))?;
    let mut out: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
        .collect();
    out.sort();
    Ok(out)
}

fn garment_frames(dir: &Path) -> Result<Vec<FrameSource>, InputError> {
    let garment = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (rgb_dir, depth_dir) = (dir.join("rgb"), dir.join("depth"));
    let mut out = Vec::new();
    for depth in pngs(&depth_dir)? {
        let stem = depth.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let rgb = rgb_dir.join(format!("{stem}.png"));
        if !rgb.is_file() {
            return Err(InputError::new(
                &depth,
                format!("no RGB frame {} beside it: labels come from the RGB", rgb.display()),
            ));
        }
        let point = dir.join("point").join(format!("{stem}.json"));
        let point = point.is_file().then_some(point);
        out.push(FrameSource { garment: garment.clone(), frame: stem, rgb, depth, point });
    }
    if out.is_empty() {
        return Err(InputError::new(&depth_dir, "no depth frames (*.png)"));
    }
    Ok(out)
}

/// The frames under `input`: a garment folder (with `depth/` and `rgb/`) or a folder of them,
/// in garment then frame order.
pub fn find_frames(input: &Path) -> Result<Vec<FrameSource>, InputError> {
    if input.join("depth").is_dir() {
        return garment_frames(input);
    }
    let entries = std::fs::read_dir(input).map_err(|e| InputError::new(input, format!("cannot list: {e}")))?;
    let mut garments: Vec<PathBuf> =
        entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.join("depth").is_dir()).collect();
    garments.sort();
    if garments.is_empty() {
        return Err(InputError::new(input, "neither a garment folder (depth/, rgb/) nor a folder of them"));
    }
    let mut out = Vec::new();
    for g in garments {
        out.extend(garment_frames(&g)?);
    }
    Ok(out)
}
