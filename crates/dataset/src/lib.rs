//! Training data for the region segmenter (paper §III-A): the region is painted (a blue collar),
//! so its mask comes for free from the RGB image by HSV thresholding; the network later sees only
//! the depth image.
//!
//! - [`folders`] finds recorded frames: `<garment>/rgb/<frame>.png` beside `<garment>/depth/<frame>.png`.
//! - [`label`] thresholds each frame's RGB (OpenCV's 8-bit HSV), optionally opens the mask to drop
//!   speckle, shuffles the frames (breaking the recording's temporal order), splits them by
//!   garment — garments named as unseen go to `test`, the others to `train` / `val` — and writes
//!   `depth/`, `mask/` and `manifest.json`; a frame's tagged region centre (`point/<frame>.json`,
//!   from the simulated cell) goes into its manifest entry, the Predicted-Point models' label.
//! - [`eval`] scores predicted masks against the labels per garment (the paper's Table I).

pub mod eval;
pub mod folders;
pub mod label;
pub mod morphology;

pub use folders::{find_frames, FrameSource};
pub use garmentflow_types::TaggedPoint;
pub use label::{label, read_manifest, Frame, LabelOptions, Manifest, ManifestEntry, Split};
