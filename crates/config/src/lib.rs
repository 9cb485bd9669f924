//! Region profiles (`config/regions/<region>.yaml`): for one garment region — a collar, a
//! waistband — the operator variant and parameters of every stage of the pipeline.
//!
//! Switching the cell from one region to another is a change of profile, not of code. Profiles
//! are strict: an unknown key, a wrong type or an out-of-range value is an error that names the
//! file and the line.

pub mod dataflow;
pub mod hang_check;
pub mod hardware;
pub mod segmenter;

use std::path::{Path, PathBuf};

use garmentflow_perception::{GraspParams, Strategy};
pub use garmentflow_segmenter::HsvRange;
use garmentflow_surface_variation::CloudParams;
use garmentflow_types::config_file;
use garmentflow_types::error::yaml_line_of;
use garmentflow_types::InputError;
use serde::Deserialize;

/// A region profile.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionProfile {
    /// The region's name (`collar`, `waistband`, ...).
    pub region: String,
    /// How the region is segmented.
    pub segmenter: SegmenterConfig,
    /// HSV range of the painted tag that marks the region in RGB recordings (labelling and the
    /// `hsv` segmenter), OpenCV 8-bit convention.
    pub tag_colour: HsvRange,
    /// Grasp strategy.
    pub strategy: Strategy,
    /// Pipeline parameters.
    pub grasp: GraspParams,
}

/// The segmenter variant.
#[derive(Debug, Clone, PartialEq)]
pub enum SegmenterConfig {
    /// Masks precomputed per frame: `<dir>/<frame name>.png` (labelled data, replays).
    MaskFiles {
        /// Folder of mask PNGs, resolved against the profile's folder when relative.
        dir: PathBuf,
    },
    /// Threshold the RGB image by the profile's `tag_colour` (garments with a painted region).
    Hsv,
    /// The learned U-Net from `training/`: an ONNX model with its sidecar JSON beside it.
    Onnx {
        /// The `.onnx` file, resolved against the profile's folder when relative.
        model: PathBuf,
        /// ONNX Runtime intra-op threads.
        threads: usize,
    },
}

impl RegionProfile {
    /// Reads a profile file.
    pub fn from_file(path: &Path) -> Result<Self, InputError> {
        Self::from_yaml_str(&config_file::read_text(path)?, path)
    }

    /// Parses profile YAML; `path` names the source in errors and anchors relative paths.
    pub fn from_yaml_str(text: &str, path: &Path) -> Result<Self, InputError> {
        let raw: RawProfile = config_file::parse_yaml(text, path)?;
        raw.validate(text, path)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProfile {
    region: String,
    segmenter: RawSegmenter,
    #[serde(default)]
    tag_colour: Option<HsvRange>,
    #[serde(default)]
    clusterer: RawClusterer,
    #[serde(default)]
    surface_variation: RawSurfaceVariation,
    #[serde(default)]
    pose: RawPose,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, tag = "variant", rename_all = "kebab-case")]
enum RawSegmenter {
    MaskFiles {
        dir: PathBuf,
    },
    Hsv,
    Onnx {
        model: PathBuf,
        #[serde(default = "default_threads")]
        threads: usize,
    },
}

fn default_threads() -> usize {
    2
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawClusterer {
    distance_threshold: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSurfaceVariation {
    strategy: Option<String>,
    seed: Option<u64>,
    candidates: Option<usize>,
    neighbourhood: Option<usize>,
    voxel_size: Option<f64>,
    outlier_radius: Option<f64>,
    outlier_min_points: Option<usize>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawPose {
    pre_grasp_offset: Option<f64>,
}

impl RawProfile {
    fn validate(self, text: &str, path: &Path) -> Result<RegionProfile, InputError> {
        let err = |key: &str, msg: String| InputError::at(path, yaml_line_of(text, key), 1, msg);
        let defaults = GraspParams::default();
        let sv = &self.surface_variation;
        let positive = |key: &str, v: Option<f64>, default: f64| -> Result<f64, InputError> {
            match v {
                Some(x) if !(x.is_finite() && x > 0.0) => {
                    Err(err(key, format!("{key} must be a positive number, got {x}")))
                }
                Some(x) => Ok(x),
                None => Ok(default),
            }
        };
        let at_least_one = |key: &str, v: Option<usize>, default: usize| -> Result<usize, InputError> {
            match v {
                Some(0) => Err(err(key, format!("{key} must be at least 1"))),
                Some(x) => Ok(x),
                None => Ok(default),
            }
        };
        let cluster_distance =
            positive("distance_threshold", self.clusterer.distance_threshold, defaults.cluster_distance)?;
        let cloud = CloudParams {
            voxel_size: positive("voxel_size", sv.voxel_size, defaults.cloud.voxel_size)?,
            outlier_radius: positive("outlier_radius", sv.outlier_radius, defaults.cloud.outlier_radius)?,
            outlier_min_points: sv.outlier_min_points.unwrap_or(defaults.cloud.outlier_min_points),
        };
        let grasp = GraspParams {
            cluster_distance,
            cloud,
            candidates: at_least_one("candidates", sv.candidates, defaults.candidates)?,
            neighbourhood: at_least_one("neighbourhood", sv.neighbourhood, defaults.neighbourhood)?,
            pre_grasp_offset: match self.pose.pre_grasp_offset {
                Some(x) if !(x.is_finite() && x >= 0.0) => {
                    return Err(err("pre_grasp_offset", format!("pre_grasp_offset must be ≥ 0, got {x}")))
                }
                Some(x) => x,
                None => defaults.pre_grasp_offset,
            },
        };
        let name = sv.strategy.as_deref().unwrap_or("ours");
        let strategy = Strategy::from_name(name, sv.seed.unwrap_or(0)).ok_or_else(|| {
            err("strategy", format!("unknown strategy '{name}' (expected one of {})", Strategy::NAMES.join(", ")))
        })?;
        let tag_colour = self.tag_colour.unwrap_or(HsvRange::BLUE);
        if tag_colour.h[0] > tag_colour.h[1]
            || tag_colour.h[1] > 179
            || tag_colour.s[0] > tag_colour.s[1]
            || tag_colour.v[0] > tag_colour.v[1]
        {
            return Err(err("tag_colour", "tag_colour ranges must be [low, high] with H at most 179".into()));
        }
        if self.region.trim().is_empty() {
            return Err(err("region", "region must be named".into()));
        }
        let base = path.parent().unwrap_or(Path::new("."));
        let segmenter = match self.segmenter {
            RawSegmenter::MaskFiles { dir } => {
                SegmenterConfig::MaskFiles { dir: if dir.is_relative() { base.join(dir) } else { dir } }
            }
            RawSegmenter::Hsv => SegmenterConfig::Hsv,
            RawSegmenter::Onnx { threads: 0, .. } => return Err(err("threads", "threads must be at least 1".into())),
            RawSegmenter::Onnx { model, threads } => {
                let model = if model.is_relative() { base.join(model) } else { model };
                if !model.is_file() {
                    return Err(err("model", format!("model {} does not exist", model.display())));
                }
                SegmenterConfig::Onnx { model, threads }
            }
        };
        Ok(RegionProfile { region: self.region, segmenter, tag_colour, strategy, grasp })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const COLLAR: &str = "region: collar\nsegmenter:\n  variant: hsv\ntag_colour: {h: [100, 130], s: [80, 255], v: [40, 255]}\nclusterer:\n  distance_threshold: 5.0\nsurface_variation:\n  strategy: ours\n  candidates: 50\n  neighbourhood: 50\n  voxel_size: 0.003\n  outlier_radius: 0.01\n  outlier_min_points: 11\npose:\n  pre_grasp_offset: 0.05\n";

    #[test]
    fn the_paper_profile_gives_the_paper_parameters() {
        let p = RegionProfile::from_yaml_str(COLLAR, Path::new("regions/collar.yaml")).unwrap();
        assert_eq!(p.grasp, GraspParams::default());
        assert_eq!(p.strategy, Strategy::Ours);
        assert_eq!(p.segmenter, SegmenterConfig::Hsv);
        assert!(p.tag_colour.contains([115, 200, 100]) && !p.tag_colour.contains([60, 200, 100]));
    }

    #[test]
    fn unknown_keys_and_bad_values_name_file_and_line() {
        let bad = COLLAR.replace("  candidates: 50", "  candidate: 50");
        let e = RegionProfile::from_yaml_str(&bad, Path::new("c.yaml")).unwrap_err();
        assert!(e.to_string().starts_with("c.yaml:9:") && e.message.contains("candidate"), "{e}");

        let bad = COLLAR.replace("voxel_size: 0.003", "voxel_size: -1");
        let e = RegionProfile::from_yaml_str(&bad, Path::new("c.yaml")).unwrap_err();
        assert!(e.to_string().starts_with("c.yaml:11:") && e.message.contains("voxel_size"), "{e}");

        let bad = COLLAR.replace("strategy: ours", "strategy: nearest");
        let e = RegionProfile::from_yaml_str(&bad, Path::new("c.yaml")).unwrap_err();
        assert!(e.to_string().starts_with("c.yaml:8:"), "{e}");

        let bad = COLLAR.replace("variant: hsv", "variant: magic");
        assert!(RegionProfile::from_yaml_str(&bad, Path::new("c.yaml")).unwrap_err().location.is_some());
    }

    #[test]
    fn mask_folders_resolve_against_the_profile() {
        let text = COLLAR.replace("  variant: hsv", "  variant: mask-files\n  dir: masks");
        let p = RegionProfile::from_yaml_str(&text, Path::new("/cell/config/regions/collar.yaml")).unwrap();
        assert_eq!(p.segmenter, SegmenterConfig::MaskFiles { dir: PathBuf::from("/cell/config/regions/masks") });
    }

    #[test]
    fn every_shipped_profile_loads() {
        let dir = Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
            .join("../../config/regions");
        let mut names = Vec::new();
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let p = RegionProfile::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
            names.push((path.file_stem().unwrap().to_string_lossy().into_owned(), p.segmenter));
        }
        names.sort_by(|a, b| a.0.cmp(&b.0));
        assert_eq!(
            names.iter().map(|n| n.0.as_str()).collect::<Vec<_>>(),
            ["collar", "collar-learned", "waistband", "waistband-learned"]
        );
        for (k, model) in
            [(1, "models/collar-mobilenetv2-240x320.onnx"), (3, "models/waistband-mobilenetv2-240x320.onnx")]
        {
            assert!(
                matches!(&names[k].1, SegmenterConfig::Onnx { model: m, threads: 2 } if m.ends_with(model)),
                "{}: {:?}",
                names[k].0,
                names[k].1
            );
        }
    }

    #[test]
    fn the_onnx_variant_needs_an_existing_model_and_threads() {
        let path = std::env::temp_dir().join(format!("gf-profile-onnx-{}.yaml", std::process::id()));
        let model = path.with_extension("onnx");
        std::fs::write(&model, b"x").unwrap();
        let text = COLLAR.replace("  variant: hsv", &format!("  variant: onnx\n  model: {}", model.display()));
        std::fs::write(&path, &text).unwrap();
        let p = RegionProfile::from_file(&path).unwrap();
        assert_eq!(p.segmenter, SegmenterConfig::Onnx { model: model.clone(), threads: 2 });
        std::fs::write(&path, text.replace(".onnx", ".missing.onnx")).unwrap();
        let e = RegionProfile::from_file(&path).unwrap_err().to_string();
        assert!(e.contains(":4:") && e.contains("does not exist"), "{e}");
        std::fs::write(&path, text.replace("  model:", "  threads: 0\n  model:")).unwrap();
        let e = RegionProfile::from_file(&path).unwrap_err().to_string();
        assert!(e.contains("threads must be at least 1"), "{e}");
        std::fs::remove_file(&path).unwrap();
        std::fs::remove_file(&model).unwrap();
    }
}
