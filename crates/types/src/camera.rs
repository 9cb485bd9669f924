//! The camera model: pinhole intrinsics, depth scale and the camera's pose in the robot base frame,
//! read from a ROS camera-calibration YAML file with two garmentflow extensions (`depth_scale`,
//! `extrinsics`).
//!
//! De-projection uses the pinhole model only: the depth stream of a RealSense D435i is rectified,
//! so its distortion coefficients are zero. Coefficients are read and kept, not applied.

use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::Deserialize;

use crate::error::{yaml_line_of, InputError};
use crate::geometry::{Point3, Pose};

/// Default depth scale of a RealSense D4xx: one raw unit is one millimetre.
pub const DEFAULT_DEPTH_SCALE: f64 = 0.001;

/// Intrinsics, depth scale and extrinsics of a depth camera.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraModel {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point column.
    pub cx: f64,
    /// Principal point row.
    pub cy: f64,
    /// Metres per raw depth unit.
    pub depth_scale: f64,
    /// The distortion model named in the file (informational).
    pub distortion_model: String,
    /// The distortion coefficients in the file (informational, not applied).
    pub distortion_coefficients: Vec<f64>,
    /// The camera's pose in the robot base frame: `p_world = R·p_cam + t`.
    pub extrinsics: Pose,
}

impl CameraModel {
    /// De-projects pixel `(u, v)` with raw depth `raw` into the camera frame; `None` when `raw` is 0.
    ///
    /// The operation order (`z = d·scale`, `x = (u − cx)·z / fx`) is part of the contract: results are
    /// compared bit for bit against other implementations.
    #[inline]
    pub fn deproject(&self, u: u32, v: u32, raw: u16) -> Option<Point3> {
        if raw == 0 {
            return None;
        }
        let z = raw as f64 * self.depth_scale;
        let x = (u as f64 - self.cx) * z / self.fx;
        let y = (v as f64 - self.cy) * z / self.fy;
        Some(Point3::new(x, y, z))
    }

    /// Reads a camera YAML file.
    pub fn from_yaml_file(path: &Path) -> Result<Self, InputError> {
        Self::from_yaml_str(&crate::config_file::read_text(path)?, path)
    }

    /// Parses camera YAML text; `path` names the source in errors.
    pub fn from_yaml_str(text: &str, path: &Path) -> Result<Self, InputError> {
        let raw: RawCamera = crate::config_file::parse_yaml(text, path)?;
        raw.validate(text, path)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    image_width: u32,
    image_height: u32,
    #[serde(default)]
    #[allow(dead_code)] // part of the ROS format; accepted, not used
    camera_name: Option<String>,
    camera_matrix: RawMatrix,
    #[serde(default)]
    distortion_model: Option<String>,
    #[serde(default)]
    distortion_coefficients: Option<RawMatrix>,
    #[serde(default)]
    #[allow(dead_code)]
    rectification_matrix: Option<RawMatrix>,
    #[serde(default)]
    #[allow(dead_code)]
    projection_matrix: Option<RawMatrix>,
    #[serde(default)]
    depth_scale: Option<f64>,
    #[serde(default)]
    extrinsics: Option<RawExtrinsics>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMatrix {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExtrinsics {
    #[serde(default)]
    translation: Option<[f64; 3]>,
    #[serde(default)]
    rotation_xyzw: Option<[f64; 4]>,
}

impl RawCamera {
    fn validate(self, text: &str, path: &Path) -> Result<CameraModel, InputError> {
        let err = |key: &str, msg: String| InputError::at(path, yaml_line_of(text, key), 1, msg);
        if self.image_width == 0 || self.image_height == 0 {
            return Err(err("image_width", "image_width and image_height must be positive".into()));
        }
        let k = &self.camera_matrix;
        if k.rows != 3 || k.cols != 3 || k.data.len() != 9 {
            return Err(err(
                "camera_matrix",
                format!(
                    "camera_matrix must be 3x3 with 9 values, got rows {} cols {} and {} values",
                    k.rows,
                    k.cols,
                    k.data.len()
                ),
            ));
        }
        let (fx, cx, fy, cy) = (k.data[0], k.data[2], k.data[4], k.data[5]);
        if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0) {
            return Err(err("camera_matrix", format!("focal lengths must be positive, got fx {fx} fy {fy}")));
        }
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(err("camera_matrix", "principal point must be finite".into()));
        }
        let depth_scale = self.depth_scale.unwrap_or(DEFAULT_DEPTH_SCALE);
        if !(depth_scale.is_finite() && depth_scale > 0.0) {
            return Err(err("depth_scale", format!("depth_scale must be positive, got {depth_scale}")));
        }
        let distortion_coefficients = match self.distortion_coefficients {
            Some(d) if d.data.len() != d.rows * d.cols => {
                return Err(err(
                    "distortion_coefficients",
                    format!("distortion_coefficients declares {}x{} but holds {} values", d.rows, d.cols, d.data.len()),
                ))
            }
            Some(d) => d.data,
            None => Vec::new(),
        };
        let extrinsics = match self.extrinsics {
            None => Pose::identity(),
            Some(e) => {
                let t = e.translation.unwrap_or([0.0; 3]);
                let [x, y, z, w] = e.rotation_xyzw.unwrap_or([0.0, 0.0, 0.0, 1.0]);
                let q = Quaternion::new(w, x, y, z);
                if !(t.iter().chain([x, y, z, w].iter()).all(|v| v.is_finite()) && q.norm() > 1e-12) {
                    return Err(err(
                        "extrinsics",
                        "extrinsics need a finite translation and a nonzero rotation_xyzw".into(),
                    ));
                }
                Pose { translation: Vector3::from(t), rotation: UnitQuaternion::from_quaternion(q) }
            }
        };
        Ok(CameraModel {
            width: self.image_width,
            height: self.image_height,
            fx,
            fy,
            cx,
            cy,
            depth_scale,
            distortion_model: self.distortion_model.unwrap_or_else(|| "plumb_bob".into()),
            distortion_coefficients,
            extrinsics,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "image_width: 640\nimage_height: 480\ncamera_name: d435i\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [384.0, 0.0, 320.0, 0.0, 385.0, 236.0, 0.0, 0.0, 1.0]\ndistortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\nextrinsics: {translation: [0.5, 0, 0.75], rotation_xyzw: [2, 0, 0, 0]}\n";

    #[test]
    fn reads_ros_calibration_with_extensions() {
        let cam = CameraModel::from_yaml_str(GOOD, Path::new("cam.yaml")).unwrap();
        assert_eq!((cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy), (640, 480, 384.0, 385.0, 320.0, 236.0));
        assert_eq!(cam.depth_scale, DEFAULT_DEPTH_SCALE);
        // The quaternion is normalised: 180° about X maps +Z (camera forward) to −Z (down).
        let down = cam.extrinsics.transform_point(&Point3::new(0.0, 0.0, 1.0));
        assert!((down - Point3::new(0.5, 0.0, -0.25)).norm() < 1e-12);
    }

    #[test]
    fn deprojects_with_the_pinhole_model() {
        let cam = CameraModel::from_yaml_str(GOOD, Path::new("cam.yaml")).unwrap();
        assert_eq!(cam.deproject(1, 1, 0), None);
        let p = cam.deproject(320 + 384, 236, 1000).unwrap();
        assert!((p - Point3::new(1.0, 0.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn errors_name_file_and_line() {
        let bad = GOOD.replace("image_height: 480", "image_height: 480\nfocal: 3");
        let e = CameraModel::from_yaml_str(&bad, Path::new("c.yaml")).unwrap_err();
        assert_eq!(e.location.map(|l| l.0), Some(3), "{e}");
        assert!(e.to_string().starts_with("c.yaml:3:"), "{e}");
        assert!(e.to_string().contains("focal"), "{e}");

        let bad = GOOD.replace("385.0", "-1.0");
        let e = CameraModel::from_yaml_str(&bad, Path::new("c.yaml")).unwrap_err();
        assert_eq!(e.location.map(|l| l.0), Some(4), "{e}");

        let bad = GOOD.replace("0.0, 0.0, 1.0]", "0.0, 1.0]");
        assert!(CameraModel::from_yaml_str(&bad, Path::new("c.yaml")).unwrap_err().message.contains("9 values"));

        let e = CameraModel::from_yaml_str("image_width: [\n", Path::new("c.yaml")).unwrap_err();
        assert!(e.location.is_some(), "{e}");
    }
}
