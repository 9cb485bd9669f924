//! Surface variation on a synthetic fold whose crease is known: the grasp point must land on it.

use garmentflow_perception::{GraspEstimate, GraspParams, Strategy};
use garmentflow_types::{CameraModel, DepthImage, Mask, Pixel, Pose};

const W: u32 = 640;
const H: u32 = 480;

fn camera(depth_scale: f64) -> CameraModel {
    CameraModel {
        width: W,
        height: H,
        fx: 384.0,
        fy: 384.0,
        cx: 320.0,
        cy: 236.0,
        depth_scale,
        distortion_model: "plumb_bob".into(),
        distortion_coefficients: vec![0.0; 5],
        extrinsics: Pose::identity(),
    }
}

/// A table 0.70 m away with a ridge-shaped fold along the column `crease_u`: the cloth rises
/// linearly to `height` metres at the crease over `half_width` pixels on each side.
fn fold_scene(crease_u: f64, height: f64, half_width: f64, scale: f64) -> (DepthImage<'static>, Mask) {
    let mut depth = vec![0u16; (W * H) as usize];
    for v in 0..H {
        for u in 0..W {
            let rise = height * (1.0 - (u as f64 - crease_u).abs() / half_width).max(0.0);
            depth[(v * W + u) as usize] = ((0.70 - rise) / scale).round() as u16;
        }
    }
    // The "collar": a band 160 px wide and 50 px tall around the image centre.
    let mask = Mask::from_pixels(W, H, (211..261).flat_map(|v| (240..400).map(move |u| Pixel::new(u, v))));
    (DepthImage::new(W, H, depth).unwrap(), mask)
}

#[test]
fn grasp_point_lands_on_the_crease() {
    let scale = 0.0001; // 0.1 mm depth units, so quantisation does not fake wrinkles
                        // Creases within the reach of the N = 50 candidates around the centre (about 12 mm at 3 mm voxels).
    for crease_u in [316.0, 323.5, 325.0] {
        let (depth, mask) = fold_scene(crease_u, 0.02, 40.0, scale);
        let cam = camera(scale);
        let est = GraspEstimate::compute(&depth, &mask, &cam, Strategy::Ours, &GraspParams::default()).unwrap();
        let p = est.pose.position_camera;
        // The crease in the camera frame at the grasp's depth.
        let crease_x = (crease_u - cam.cx) * p.z / cam.fx;
        assert!(
            (p.x - crease_x).abs() < 0.005,
            "crease at u={crease_u}: grasp x {:.4} vs crease x {:.4}",
            p.x,
            crease_x
        );
        // Around a symmetric ridge the region's normal is the viewing direction.
        assert!(est.pose.approach.z > 0.9, "approach {:?}", est.pose.approach);
        assert!(est.chosen.surface_variation > 0.0);
    }
}

#[test]
fn baselines_run_every_stage_and_pick_cloud_points() {
    let scale = 0.0001;
    let (depth, mask) = fold_scene(330.0, 0.02, 40.0, scale);
    let cam = camera(scale);
    let params = GraspParams::default();
    let ours = GraspEstimate::compute(&depth, &mask, &cam, Strategy::Ours, &params).unwrap();
    for strategy in [Strategy::OnlyCentering { seed: 7 }, Strategy::OnlySurfaceVariation, Strategy::Centroid] {
        let e = GraspEstimate::compute(&depth, &mask, &cam, strategy, &params).unwrap();
        assert_eq!(e.stages.centre_px, ours.stages.centre_px);
        assert_eq!(e.stages.cloud.points.len(), ours.stages.cloud.points.len());
        assert_eq!(e.pose.position_camera, e.stages.cloud.points[e.chosen.index as usize]);
        if strategy == Strategy::OnlySurfaceVariation {
            assert!(e.chosen.surface_variation >= ours.chosen.surface_variation);
        }
    }
}
