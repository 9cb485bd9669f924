//! The five stages, end to end.

use std::fmt;

use garmentflow_clusterer::{extract_largest_cluster, DEFAULT_DISTANCE_THRESHOLD};
use garmentflow_pose::{grasp_pose, GraspPose, DEFAULT_PRE_GRASP_OFFSET};
use garmentflow_skeletoniser::{fallback_centre, skeleton_centre, skeletonize};
use garmentflow_surface_variation::{
    best_by_surface_variation, centroid, deproject_region, nearest_by_scan, radius_outlier_removal, voxel_down_sample,
    CloudIndex, CloudParams, Scored,
};
use garmentflow_types::{CameraModel, DepthImage, Mask, Pixel, Point3};

use crate::strategy::Strategy;
use garmentflow_types::rng::splitmix64;

/// Parameters of the pipeline; the defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspParams {
    /// Single-linkage clustering threshold, pixels (pixels closer than this are linked).
    pub cluster_distance: f64,
    /// Point-cloud preparation.
    pub cloud: CloudParams,
    /// N: candidate points nearest the skeleton centre.
    pub candidates: usize,
    /// n: neighbours (the point included) for surface variation and orientation.
    pub neighbourhood: usize,
    /// Pre-grasp distance back along the approach, metres.
    pub pre_grasp_offset: f64,
}

impl Default for GraspParams {
    fn default() -> Self {
        Self {
            cluster_distance: DEFAULT_DISTANCE_THRESHOLD,
            cloud: CloudParams::default(),
            candidates: 50,
            neighbourhood: 50,
            pre_grasp_offset: DEFAULT_PRE_GRASP_OFFSET,
        }
    }
}

/// Why no grasp can be proposed for a frame (the scene, not the input files, is at fault).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoGrasp {
    /// The segmentation mask has no pixel set.
    EmptyMask,
    /// No pixel of the kept cluster has a depth reading.
    NoValidDepth,
    /// Every point was removed as an outlier.
    NoPointsAfterOutlierRemoval,
}

impl fmt::Display for NoGrasp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            NoGrasp::EmptyMask => "empty mask",
            NoGrasp::NoValidDepth => "no valid depth in cluster",
            NoGrasp::NoPointsAfterOutlierRemoval => "no points left after radius outlier removal",
        })
    }
}

impl std::error::Error for NoGrasp {}

/// Everything the pipeline computed for one frame, for the caller, debugging and visualisation.
#[derive(Debug, Clone)]
pub struct Stages {
    /// Number of clusters in the mask.
    pub clusters: usize,
    /// Pixels of the kept cluster, before dilation.
    pub cluster_pixels: usize,
    /// The kept cluster after dilation.
    pub region: Mask,
    /// The skeleton of the region (all components).
    pub skeleton: Mask,
    /// The centre pixel (skeleton centre, or the fallback for an empty skeleton).
    pub centre_px: Pixel,
    /// The point cloud and the candidates around the centre.
    pub cloud: CloudStage,
}

/// Stages 4 and 5's shared part: the region's filtered cloud and the candidates around `P`.
#[derive(Debug, Clone)]
pub struct CloudStage {
    /// The pixel whose depth gave the centre point `P` (the centre itself unless it had no depth).
    pub centre_depth_px: Pixel,
    /// `P` in the camera frame.
    pub centre_point: Point3,
    /// De-projected region points.
    pub raw_points: usize,
    /// Points after voxel down-sampling.
    pub voxel_points: usize,
    /// The filtered cloud, camera frame.
    pub points: Vec<Point3>,
    /// The N cloud points nearest `P`, ordered by (distance², index).
    pub candidates: Vec<u32>,
}

/// A proposed grasp.
#[derive(Debug, Clone)]
pub struct GraspEstimate {
    /// The strategy that chose it.
    pub strategy: Strategy,
    /// The chosen cloud point, its neighbourhood and surface variation.
    pub chosen: Scored,
    /// The grasp and pre-grasp poses.
    pub pose: GraspPose,
    /// The intermediate results.
    pub stages: Stages,
}

impl GraspEstimate {
    /// Runs the whole pipeline on one frame. `depth` and `mask` must have the camera's size
    /// (the loaders check this).
    pub fn compute(
        depth: &DepthImage,
        mask: &Mask,
        camera: &CameraModel,
        strategy: Strategy,
        params: &GraspParams,
    ) -> Result<Self, NoGrasp> {
        let stages = Stages::compute(depth, mask, camera, params)?;
        let chosen = stages.cloud.choose(strategy, params);
        let point = stages.cloud.points[chosen.index as usize];
        let pose = grasp_pose(&point, &chosen.pca, &camera.extrinsics, params.pre_grasp_offset);
        Ok(Self { strategy, chosen, pose, stages })
    }
}

impl Stages {
    /// Stages 1–4 up to the candidate list: everything every strategy shares.
    pub fn compute(
        depth: &DepthImage,
        mask: &Mask,
        camera: &CameraModel,
        params: &GraspParams,
    ) -> Result<Self, NoGrasp> {
        let clustering = extract_largest_cluster(mask, params.cluster_distance).ok_or(NoGrasp::EmptyMask)?;
        let region = clustering.dilated;
        let skeleton = skeletonize(&region);
        let centre_px = centre_of(&skeleton, &region);
        let cloud = CloudStage::compute(depth, camera, &region, centre_px, params)?;
        Ok(Self {
            clusters: clustering.clusters,
            cluster_pixels: clustering.cluster_pixels,
            region,
            skeleton,
            centre_px,
            cloud,
        })
    }
}

/// The skeleton's centre, or the fallback for an empty skeleton. `region` must not be empty.
pub fn centre_of(skeleton: &Mask, region: &Mask) -> Pixel {
    skeleton_centre(skeleton).or_else(|| fallback_centre(region)).expect("a dilated non-empty cluster is not empty")
}

impl CloudStage {
    /// De-projects the region, filters the cloud and finds the candidates around the centre.
    pub fn compute(
        depth: &DepthImage,
        camera: &CameraModel,
        region: &Mask,
        centre_px: Pixel,
        params: &GraspParams,
    ) -> Result<Self, NoGrasp> {
        let raw = deproject_region(depth, camera, region);
        if raw.is_empty() {
            return Err(NoGrasp::NoValidDepth);
        }
        let centre_depth_px = nearest_pixel_with_depth(region, depth, centre_px).ok_or(NoGrasp::NoValidDepth)?;
        let centre_point = camera
            .deproject(centre_depth_px.u, centre_depth_px.v, depth.at(centre_depth_px))
            .expect("the pixel was chosen for having depth");
        let voxels = voxel_down_sample(&raw, params.cloud.voxel_size);
        let points = radius_outlier_removal(&voxels, params.cloud.outlier_radius, params.cloud.outlier_min_points);
        if points.is_empty() {
            return Err(NoGrasp::NoPointsAfterOutlierRemoval);
        }
        let candidates = nearest_by_scan(&points, &centre_point, params.candidates);
        Ok(Self {
            centre_depth_px,
            centre_point,
            raw_points: raw.len(),
            voxel_points: voxels.len(),
            points,
            candidates,
        })
    }

    /// A neighbour index over the part of the cloud the candidates and their neighbourhoods can
    /// reach: three times the distance from `P` to the farthest candidate. It is exact regardless
    /// (queries that reach outside fall back to a full scan) and far cheaper than a tree over the
    /// whole cloud.
    pub fn index_around_centre(&self) -> CloudIndex<'_> {
        let farthest = self.candidates.last().map_or(0.0, |&i| (self.points[i as usize] - self.centre_point).norm());
        CloudIndex::around(&self.points, &self.centre_point, 3.0 * farthest + 1e-9)
    }

    /// The grasp point the strategy picks, scored over its neighbourhood.
    pub fn choose(&self, strategy: Strategy, params: &GraspParams) -> Scored {
        let cloud = &self.points;
        let n = params.neighbourhood;
        match strategy {
            Strategy::Ours => best_by_surface_variation(&self.index_around_centre(), &self.candidates, n),
            Strategy::OnlyCentering { seed } => {
                let pick = self.candidates[(splitmix64(seed) % self.candidates.len() as u64) as usize];
                Some(self.index_around_centre().score(pick, n))
            }
            Strategy::OnlySurfaceVariation => {
                let all: Vec<u32> = (0..cloud.len() as u32).collect();
                best_by_surface_variation(&CloudIndex::new(cloud), &all, n)
            }
            Strategy::Centroid => {
                let c = centroid(cloud).expect("the filtered cloud is not empty");
                Some(CloudIndex::new(cloud).score(nearest_by_scan(cloud, &c, 1)[0], n))
            }
        }
        .expect("the filtered cloud is not empty, so there is at least one candidate")
    }
}

/// `centre` if it has depth, else the region pixel with depth nearest to it (squared pixel
/// distance, ties row-major).
pub(crate) fn nearest_pixel_with_depth(region: &Mask, depth: &DepthImage, centre: Pixel) -> Option<Pixel> {
    if depth.at(centre) != 0 {
        return Some(centre);
    }
    region.pixels().filter(|&p| depth.at(p) != 0).min_by_key(|p| (p.distance_squared(&centre), *p))
}
