//! The learned segmenter: a U-Net exported by `training/` (ONNX, with a sidecar JSON), run with
//! ONNX Runtime through `ort`. The runtime library is loaded at run time from the PyPI
//! `onnxruntime` wheel (`ORT_DYLIB_PATH`, else where `./run setup` unpacks it), never downloaded.
//!
//! Preprocessing is the training's, number for number (`training/garmentflow_train/preprocess.py`):
//! metres = raw × scale; `(far − d) / (far − near)` clipped to [0, 1], no data 0, computed in f64
//! and stored as f32; pixel-centre nearest-neighbour resize to the network's input; stacked three
//! times. The logits are brought back to the camera's resolution by the same nearest rule and
//! thresholded at the sidecar's probability.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use garmentflow_types::{DepthImage, InputError, Mask};
use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::TensorRef;
use serde::Deserialize;

use crate::Segmenter;

/// The sidecar JSON written beside the model (`model.json` for `model.onnx`).
#[derive(Debug, Clone, Deserialize)]
pub struct ModelConfig {
    /// Format tag: `garmentflow-segmenter/1`, or `garmentflow-point/1` for a point model.
    pub format: String,
    /// Network input size.
    pub input: InputSize,
    /// Depth normalisation.
    pub depth: DepthNormalisation,
    /// Probability above which a pixel is the region.
    pub threshold: f64,
    /// The encoder the network was trained with (informational).
    pub encoder: String,
    /// Name of the model's input.
    pub input_name: String,
    /// Name of the model's output (logits, 1 channel).
    pub output_name: String,
    /// SHA-256 of the training dataset's manifest.
    pub training_data_sha256: String,
}

/// The largest network input a sidecar may ask for, pixels per side (the shipped models take
/// 240 × 320): the input tensor is allocated from these numbers before the model runs.
pub const MAX_INPUT_SIDE: usize = 4096;
/// The most input channels a sidecar may ask for (the shipped models stack depth three times).
pub const MAX_INPUT_CHANNELS: usize = 16;

impl ModelConfig {
    /// Parses and checks a sidecar's JSON (read from `sidecar`), which must be of `format`.
    pub fn from_json_str(text: &str, sidecar: &Path, format: &str) -> Result<Self, InputError> {
        let config: ModelConfig = serde_json::from_str(text)
            .map_err(|e| InputError::at(sidecar, e.line(), e.column(), format!("bad sidecar: {e}")))?;
        if config.format != format {
            return Err(InputError::new(sidecar, format!("format `{}` is not {format}", config.format)));
        }
        let (d, i) = (config.depth, config.input);
        if !(1..=MAX_INPUT_SIDE).contains(&i.height)
            || !(1..=MAX_INPUT_SIDE).contains(&i.width)
            || !(1..=MAX_INPUT_CHANNELS).contains(&i.channels)
        {
            return Err(InputError::new(
                sidecar,
                format!(
                    "input {}x{}x{} is outside 1..={MAX_INPUT_SIDE} per side and 1..={MAX_INPUT_CHANNELS} channels",
                    i.channels, i.height, i.width
                ),
            ));
        }
        // NaN compares to nothing, so it is refused too.
        if d.far.partial_cmp(&d.near) != Some(std::cmp::Ordering::Greater)
            || d.scale.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
            || !(d.near.is_finite() && d.far.is_finite() && d.scale.is_finite())
        {
            return Err(InputError::new(sidecar, "depth must have finite far > near and scale > 0"));
        }
        if !(config.threshold > 0.0 && config.threshold < 1.0) {
            return Err(InputError::new(
                sidecar,
                format!("threshold {} is not a probability in (0, 1)", config.threshold),
            ));
        }
        Ok(config)
    }
}

/// Network input size.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct InputSize {
    /// Rows.
    pub height: usize,
    /// Columns.
    pub width: usize,
    /// Channels (3: depth stacked).
    pub channels: usize,
}

/// How raw depth becomes the network's input.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct DepthNormalisation {
    /// Metres per raw unit.
    pub scale: f64,
    /// Nearer than this is clipped to 1.
    pub near: f64,
    /// Farther than this (and no data) is 0.
    pub far: f64,
}

/// Source index of every destination index: `floor((i + 0.5) · src / dst)`.
pub fn nearest_indices(src: usize, dst: usize) -> Vec<usize> {
    (0..dst).map(|i| (((i as f64 + 0.5) * src as f64 / dst as f64) as usize).min(src - 1)).collect()
}

/// The network input for `depth`: `channels × height × width` f32, row-major.
pub fn preprocess(depth: &DepthImage, cfg: &ModelConfig) -> Vec<f32> {
    let (h, w) = (cfg.input.height, cfg.input.width);
    let (rows, cols) = (nearest_indices(depth.height as usize, h), nearest_indices(depth.width as usize, w));
    let d = cfg.depth;
    let mut plane = Vec::with_capacity(h * w);
    for &r in &rows {
        for &c in &cols {
            let raw = depth.data[r * depth.width as usize + c];
            let v = if raw == 0 { 0.0 } else { ((d.far - raw as f64 * d.scale) / (d.far - d.near)).clamp(0.0, 1.0) };
            plane.push(v as f32);
        }
    }
    let mut out = Vec::with_capacity(cfg.input.channels * plane.len());
    for _ in 0..cfg.input.channels {
        out.extend_from_slice(&plane);
    }
    out
}

/// The ONNX Runtime release the `ort` crate is built against (the PyPI wheel `./run setup`
/// unpacks, pinned in training/requirements.lock).
pub const ONNX_RUNTIME_VERSION: &str = "1.31.1";

/// Finds the ONNX Runtime library: `ORT_DYLIB_PATH` if set, else where `./run setup` puts it
/// (`$GARMENTFLOW_ORT`, default `~/.cache/garmentflow/onnxruntime-1.31.1/`), so that a learned
/// model works from a shell with nothing exported.
pub fn library_path() -> Result<PathBuf, String> {
    let file = format!("libonnxruntime.so.{ONNX_RUNTIME_VERSION}");
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH") {
        let p = PathBuf::from(p);
        return if p.is_file() { Ok(p) } else { Err(format!("ORT_DYLIB_PATH={} is not a file", p.display())) };
    }
    let folder = match std::env::var_os("GARMENTFLOW_ORT") {
        Some(dir) => PathBuf::from(dir),
        None => match std::env::var_os("HOME") {
            Some(home) => {
                Path::new(&home).join(".cache/garmentflow").join(format!("onnxruntime-{ONNX_RUNTIME_VERSION}"))
            }
            None => PathBuf::from(format!("onnxruntime-{ONNX_RUNTIME_VERSION}")),
        },
    };
    let lib = folder.join(&file);
    if lib.is_file() {
        Ok(lib)
    } else {
        Err(format!(
            "ONNX Runtime not found: {} does not exist and ORT_DYLIB_PATH is not set; run `./run setup` \
             (it unpacks {file} from the PyPI onnxruntime wheel there) or point ORT_DYLIB_PATH at that file",
            lib.display()
        ))
    }
}

/// The process's ONNX Runtime environment (the library can be loaded once).
fn environment() -> Result<&'static ort::environment::Environment, String> {
    static ENV: OnceLock<Result<ort::environment::Environment, String>> = OnceLock::new();
    ENV.get_or_init(|| {
        let lib = library_path()?;
        let builder = ort::init_from(&lib).map_err(|e| format!("{}: cannot load ONNX Runtime: {e}", lib.display()))?;
        builder.with_name("garmentflow").build().map_err(|e| format!("ONNX Runtime environment: {e}"))
    })
    .as_ref()
    .map_err(Clone::clone)
}

fn open_session(model: &Path, threads: usize) -> Result<Session, String> {
    let env = environment()?;
    let builder = Session::builder(env).map_err(|e| e.to_string())?;
    let builder = builder.with_optimization_level(GraphOptimizationLevel::Level3).map_err(|e| e.to_string())?;
    let mut builder = builder.with_intra_threads(threads.max(1)).map_err(|e| e.to_string())?;
    builder.commit_from_file(model).map_err(|e| e.to_string())
}

/// The sidecar format of a segmentation model.
pub const SEGMENTER_FORMAT: &str = "garmentflow-segmenter/1";

/// An exported U-Net with its sidecar: the session and the preprocessing every task shares.
pub struct OnnxModel {
    session: Session,
    config: ModelConfig,
    path: PathBuf,
}

impl OnnxModel {
    /// Loads `model` (`.onnx`) and its sidecar (`.json` beside it), which must be of `format`,
    /// with `threads` intra-op threads.
    pub fn open(model: &Path, threads: usize, format: &str) -> Result<Self, InputError> {
        let sidecar = model.with_extension("json");
        let text = garmentflow_types::config_file::read_text(&sidecar)?;
        let config = ModelConfig::from_json_str(&text, &sidecar, format)?;
        let session = open_session(model, threads).map_err(|e| InputError::new(model, e))?;
        Ok(Self { session, config, path: model.to_path_buf() })
    }

    /// The sidecar's settings.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// The network's logits for `depth`, `height × width` row-major.
    pub fn logits(&mut self, depth: &DepthImage) -> Result<Vec<f32>, InputError> {
        let c = &self.config;
        let shape = [1usize, c.input.channels, c.input.height, c.input.width];
        let input = preprocess(depth, c);
        let err = |e: ort::Error| InputError::new(&self.path, format!("inference failed: {e}"));
        let tensor = TensorRef::from_array_view((shape, input.as_slice())).map_err(err)?;
        let input_name = c.input_name.clone();
        let output_name = c.output_name.clone();
        let outputs = self.session.run(ort::inputs![input_name => tensor]).map_err(err)?;
        let logits = outputs
            .get(&output_name)
            .ok_or_else(|| InputError::new(&self.path, format!("the model has no output `{output_name}`")))?;
        let (out_shape, values) = logits.try_extract_tensor::<f32>().map_err(err)?;
        let expected = c.input.height * c.input.width;
        if values.len() != expected {
            let msg =
                format!("output `{output_name}` has shape {out_shape:?}, not 1×1×{}×{}", c.input.height, c.input.width);
            return Err(InputError::new(&self.path, msg));
        }
        Ok(values.to_vec())
    }
}

/// A U-Net segmenter.
pub struct OnnxSegmenter {
    model: OnnxModel,
}

impl OnnxSegmenter {
    /// Loads `model` (`.onnx`) and its sidecar (`.json` beside it), with `threads` intra-op threads.
    pub fn open(model: &Path, threads: usize) -> Result<Self, InputError> {
        Ok(Self { model: OnnxModel::open(model, threads, SEGMENTER_FORMAT)? })
    }

    /// The sidecar's settings.
    pub fn config(&self) -> &ModelConfig {
        self.model.config()
    }

    /// The network's logits for `depth`, `height × width` row-major.
    pub fn logits(&mut self, depth: &DepthImage) -> Result<Vec<f32>, InputError> {
        self.model.logits(depth)
    }
}

impl Segmenter for OnnxSegmenter {
    fn segment(&mut self, depth: &DepthImage) -> Result<Mask, InputError> {
        let logits = self.logits(depth)?;
        let (h, w) = (self.config().input.height, self.config().input.width);
        let t = self.config().threshold;
        let cut = (t / (1.0 - t)).ln() as f32;
        let rows = nearest_indices(h, depth.height as usize);
        let cols = nearest_indices(w, depth.width as usize);
        let mut data = Vec::with_capacity(depth.width as usize * depth.height as usize);
        for &r in &rows {
            data.extend(cols.iter().map(|&c| (logits[r * w + c] > cut) as u8));
        }
        Ok(Mask { width: depth.width, height: depth.height, data })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_indices_follow_the_pixel_centre_rule() {
        assert_eq!(nearest_indices(480, 240)[..3], [1, 3, 5]);
        assert_eq!(nearest_indices(4, 8), [0, 0, 1, 1, 2, 2, 3, 3]);
        assert_eq!(nearest_indices(5, 5), [0, 1, 2, 3, 4]);
    }

    #[test]
    fn the_library_is_found_where_setup_puts_it_without_a_variable() {
        // One test changes the environment (nextest runs each test in its own process).
        let dir = std::env::temp_dir().join(format!("garmentflow-ort-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::env::remove_var("ORT_DYLIB_PATH");
        std::env::set_var("GARMENTFLOW_ORT", &dir);
        let missing = library_path().unwrap_err();
        assert!(missing.contains("./run setup") && missing.contains(&dir.display().to_string()), "{missing}");
        let lib = dir.join(format!("libonnxruntime.so.{ONNX_RUNTIME_VERSION}"));
        std::fs::write(&lib, b"").unwrap();
        assert_eq!(library_path().unwrap(), lib);
        std::env::set_var("ORT_DYLIB_PATH", dir.join("nothing-here"));
        assert!(library_path().unwrap_err().contains("ORT_DYLIB_PATH="), "a set variable wins, and is checked");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
