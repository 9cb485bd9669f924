//! The Predicted-Point baselines (paper §V, B1 and B2): a network predicts the grasp point
//! straight from the depth image — no segmentation, no skeleton, no surface variation. B1
//! (`predicted-point`) grasps there top-down with a fixed orientation; B2 (`predicted-point-o`)
//! orients the gripper by the PCA of the point's neighbourhood, as our method does (§III-B-3).
//!
//! The neighbourhood comes from the scene around the point: the depth pixels within
//! [`POINT_WINDOW`] of it in the image, de-projected and filtered as the region cloud is.

use std::fmt;

use garmentflow_pose::{grasp_pose, top_down_pose, GraspPose};
use garmentflow_surface_variation::{
    deproject_region, nearest_by_scan, radius_outlier_removal, voxel_down_sample, CloudIndex, Scored,
};
use garmentflow_types::{CameraModel, DepthImage, Mask, Pixel, Point3};

use crate::pipeline::{nearest_pixel_with_depth, GraspParams, NoGrasp};

/// Half-width of the scene patch de-projected around the predicted point, metres at its depth.
pub const POINT_WINDOW: f64 = 0.05;

/// A predicted pixel without depth borrows the depth of the nearest pixel within this many pixels.
pub const DEPTH_SEARCH_RADIUS: u32 = 8;

/// How a Predicted-Point grasp is oriented.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointOrientation {
    /// B1: straight down, closing along the base's X.
    TopDown,
    /// B2: the PCA of the point's neighbourhood (the paper's orientation).
    Pca,
}

impl PointOrientation {
    /// The baselines' command-line names, B1 then B2.
    pub const NAMES: [&'static str; 2] = ["predicted-point", "predicted-point-o"];

    /// Parses a baseline's name.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "predicted-point" => Some(Self::TopDown),
            "predicted-point-o" => Some(Self::Pca),
            _ => None,
        }
    }

    /// The baseline's command-line name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::TopDown => "predicted-point",
            Self::Pca => "predicted-point-o",
        }
    }
}

impl fmt::Display for PointOrientation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A Predicted-Point grasp.
#[derive(Debug, Clone)]
pub struct PointGrasp {
    /// How it is oriented.
    pub orientation: PointOrientation,
    /// The pixel whose depth gave the point (the predicted one unless it had no depth).
    pub depth_px: Pixel,
    /// The filtered scene patch around the point, camera frame.
    pub points: Vec<Point3>,
    /// The patch point nearest the predicted one, scored over its neighbourhood.
    pub chosen: Scored,
    /// The grasp and pre-grasp poses.
    pub pose: GraspPose,
}

impl PointGrasp {
    /// The grasp at the predicted pixel `predicted` of `depth`.
    pub fn compute(
        depth: &DepthImage,
        camera: &CameraModel,
        predicted: Pixel,
        orientation: PointOrientation,
        params: &GraspParams,
    ) -> Result<Self, NoGrasp> {
        let depth_px = nearest_with_depth(depth, predicted, DEPTH_SEARCH_RADIUS).ok_or(NoGrasp::NoValidDepth)?;
        let p = camera.deproject(depth_px.u, depth_px.v, depth.at(depth_px)).expect("the pixel has depth");
        let half = (POINT_WINDOW * camera.fx.max(camera.fy) / p.z).ceil() as u32;
        let patch = window(depth.width, depth.height, depth_px, half);
        let raw = deproject_region(depth, camera, &patch);
        let voxels = voxel_down_sample(&raw, params.cloud.voxel_size);
        let points = radius_outlier_removal(&voxels, params.cloud.outlier_radius, params.cloud.outlier_min_points);
        if points.is_empty() {
            return Err(NoGrasp::NoPointsAfterOutlierRemoval);
        }
        let nearest = nearest_by_scan(&points, &p, 1)[0];
        let chosen = CloudIndex::new(&points).score(nearest, params.neighbourhood);
        let at = points[nearest as usize];
        let pose = match orientation {
            PointOrientation::TopDown => top_down_pose(&at, &camera.extrinsics, params.pre_grasp_offset),
            PointOrientation::Pca => grasp_pose(&at, &chosen.pca, &camera.extrinsics, params.pre_grasp_offset),
        };
        Ok(Self { orientation, depth_px, points, chosen, pose })
    }
}

/// `centre` if it has depth, else the nearest pixel with depth within `radius` (squared pixel
/// distance, ties row-major).
fn nearest_with_depth(depth: &DepthImage, centre: Pixel, radius: u32) -> Option<Pixel> {
    if centre.u >= depth.width || centre.v >= depth.height {
        return None;
    }
    let square = window(depth.width, depth.height, centre, radius);
    nearest_pixel_with_depth(&square, depth, centre).filter(|q| q.distance_squared(&centre) <= (radius * radius) as u64)
}

/// The square of pixels within `half` of `centre` (Chebyshev), clipped to the image.
fn window(width: u32, height: u32, centre: Pixel, half: u32) -> Mask {
    let mut m = Mask { width, height, data: vec![0; (width * height) as usize] };
    let (u0, u1) = (centre.u.saturating_sub(half), (centre.u + half).min(width - 1));
    let (v0, v1) = (centre.v.saturating_sub(half), (centre.v + half).min(height - 1));
    for v in v0..=v1 {
        m.data[(v * width + u0) as usize..=(v * width + u1) as usize].fill(1);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use garmentflow_types::Pose;
    use nalgebra::{UnitQuaternion, Vector3};

    /// A camera 0.75 m above the table looking straight down, at 640×480.
    fn camera() -> CameraModel {
        CameraModel {
            width: 640,
            height: 480,
            fx: 615.0,
            fy: 615.0,
            cx: 320.0,
            cy: 240.0,
            depth_scale: 0.001,
            distortion_model: "plumb_bob".into(),
            distortion_coefficients: vec![0.0; 5],
            extrinsics: Pose {
                translation: Vector3::new(0.5, 0.0, 0.75),
                rotation: UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
            },
        }
    }

    /// The table at 750 mm with a ridge along the image's rows (a fold running along camera y)
    /// whose slopes tilt the surface about the camera's y axis.
    fn ridge() -> DepthImage<'static> {
        let data = (0..480u32)
            .flat_map(|_| {
                (0..640u32).map(|u| {
                    let x = (u as f64 - 320.0).abs();
                    if x < 30.0 {
                        (720.0 + x) as u16
                    } else {
                        750
                    }
                })
            })
            .collect();
        DepthImage::new(640, 480, data).unwrap()
    }

    #[test]
    fn names_round_trip() {
        for name in PointOrientation::NAMES {
            assert_eq!(PointOrientation::from_name(name).unwrap().name(), name);
        }
        assert_eq!(PointOrientation::from_name("ours"), None);
    }

    #[test]
    fn b1_goes_straight_down_and_b2_follows_the_cloth() {
        let (depth, cam, params) = (ridge(), camera(), GraspParams::default());
        // On the ridge's slope, 15 px off its crest: the surface is tilted 45° in the image's x.
        let at = Pixel { u: 335, v: 240 };
        let b1 = PointGrasp::compute(&depth, &cam, at, PointOrientation::TopDown, &params).unwrap();
        let b2 = PointGrasp::compute(&depth, &cam, at, PointOrientation::Pca, &params).unwrap();
        assert_eq!(b1.pose.approach, Point3::new(0.0, 0.0, -1.0));
        assert_eq!(b1.pose.grasp.translation, b2.pose.grasp.translation, "the same point, another orientation");
        let tilt = b2.pose.approach.z.abs().acos().to_degrees();
        assert!(tilt > 20.0, "B2's approach is only {tilt:.1}° from vertical on a 45° slope");
        let grasp = b1.pose.grasp.translation;
        let expected = cam.extrinsics.transform_point(&cam.deproject(335, 240, depth.at(at)).unwrap());
        assert!((grasp - expected).norm() < 0.005, "grasp {grasp:?}, the predicted point at {expected:?}");
    }

    #[test]
    fn a_point_in_a_hole_borrows_nearby_depth_and_one_without_any_is_refused() {
        let (cam, params) = (camera(), GraspParams::default());
        let mut data = vec![750u16; 640 * 480];
        for v in 236..=244 {
            for u in 316..=324 {
                data[v * 640 + u] = 0;
            }
        }
        let depth = DepthImage::new(640, 480, data).unwrap();
        let g = PointGrasp::compute(&depth, &cam, Pixel { u: 320, v: 240 }, PointOrientation::Pca, &params).unwrap();
        assert_eq!(g.depth_px, Pixel { u: 320, v: 235 }, "the nearest pixel with depth, first in row order");
        let empty = DepthImage::new(640, 480, vec![0; 640 * 480]).unwrap();
        let e = PointGrasp::compute(&empty, &cam, Pixel { u: 320, v: 240 }, PointOrientation::TopDown, &params);
        assert_eq!(e.unwrap_err(), NoGrasp::NoValidDepth);
        let outside = PointGrasp::compute(&depth, &cam, Pixel { u: 640, v: 0 }, PointOrientation::TopDown, &params);
        assert_eq!(outside.unwrap_err(), NoGrasp::NoValidDepth);
    }
}
