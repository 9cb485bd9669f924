//! The perception stages as nodes: clusterer, skeletoniser, surface-variation and pose.
//!
//! Each stage forwards the frame's identity; when a stage finds nothing (an empty mask, no depth)
//! it sends its output empty with `no_grasp` set, so every downstream stage — and the executive —
//! learns about the frame.

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_clusterer::extract_largest_cluster;
use garmentflow_perception::{centre_of, CloudStage, GraspParams, NoGrasp, Strategy};
use garmentflow_pose::grasp_pose;
use garmentflow_skeletoniser::skeletonize;
use garmentflow_types::{CameraModel, Pca, Pixel, Point3};

use crate::join::{FrameJoin, Received};
use crate::message::{self, frame_id, frame_metadata, mask_message, no_grasp, Outbox, Payload};
use crate::Stage;

/// `mask` → largest cluster, dilated → `region` (mono8).
pub struct Clusterer {
    /// Single-linkage threshold, pixels.
    pub distance_threshold: f64,
}

impl Stage for Clusterer {
    fn on_input(
        &mut self,
        _id: &str,
        meta: &MetadataParameters,
        data: &DoraArray,
        out: &mut Outbox,
    ) -> eyre::Result<()> {
        if out.forward_no_grasp("region", meta, Payload::U8(Vec::new())) {
            return Ok(());
        }
        let mask = message::read_mask(meta, data)?;
        match extract_largest_cluster(&mask, self.distance_threshold) {
            None => out.send_no_grasp("region", meta, &NoGrasp::EmptyMask.to_string(), Payload::U8(Vec::new())),
            Some(c) => {
                let (mut m, payload) = mask_message(&c.dilated, meta);
                m.insert("cluster_pixels".into(), Parameter::Integer(c.cluster_pixels as i64));
                m.insert("clusters".into(), Parameter::Integer(c.clusters as i64));
                out.send("region", m, payload);
            }
        }
        Ok(())
    }
}

/// `region` → skeleton → `centre` (UInt32 `[u, v]`), and `skeleton` (mono8) for visualisation.
pub struct Skeletoniser;

impl Stage for Skeletoniser {
    fn on_input(
        &mut self,
        _id: &str,
        meta: &MetadataParameters,
        data: &DoraArray,
        out: &mut Outbox,
    ) -> eyre::Result<()> {
        if out.forward_no_grasp("centre", meta, Payload::U32(Vec::new())) {
            return Ok(());
        }
        let region = message::read_mask(meta, data)?;
        if region.count() == 0 {
            eyre::bail!("region is empty but not marked `no_grasp`");
        }
        let skeleton = skeletonize(&region);
        let centre = centre_of(&skeleton, &region);
        let mut m = frame_metadata(meta);
        m.insert("skeleton_pixels".into(), Parameter::Integer(skeleton.count() as i64));
        out.send("centre", m, Payload::U32(vec![centre.u, centre.v]));
        let (sm, payload) = mask_message(&skeleton, meta);
        out.send("skeleton", sm, payload);
        Ok(())
    }
}

/// `depth` + `region` + `centre` of one frame → cloud → grasp point → `grasp_region`:
/// Float64 `[x, y, z]` of the grasp point followed by its neighbourhood (camera frame, `n × 3`,
/// cloud order).
pub struct SurfaceVariation {
    camera: CameraModel,
    strategy: Strategy,
    params: GraspParams,
    join: FrameJoin,
}

impl SurfaceVariation {
    /// A stage for frames from `camera`.
    pub fn new(camera: CameraModel, strategy: Strategy, params: GraspParams) -> Self {
        Self { camera, strategy, params, join: FrameJoin::new(&["depth", "region", "centre"], 8) }
    }
}

impl Stage for SurfaceVariation {
    fn on_input(
        &mut self,
        id: &str,
        meta: &MetadataParameters,
        data: &DoraArray,
        out: &mut Outbox,
    ) -> eyre::Result<()> {
        let frame = frame_id(meta)?;
        let Some(parts) = self.join.add(id, frame, Received { metadata: meta.clone(), data: data.clone() }) else {
            return Ok(());
        };
        let (depth, region, centre) = (&parts[0], &parts[1], &parts[2]);
        if let Some(reason) = no_grasp(&region.metadata).or_else(|| no_grasp(&centre.metadata)) {
            out.send_no_grasp("grasp_region", &depth.metadata, &reason, Payload::F64(Vec::new()));
            return Ok(());
        }
        let depth_image = message::read_depth(&depth.metadata, &depth.data)?;
        if (depth_image.width, depth_image.height) != (self.camera.width, self.camera.height) {
            eyre::bail!(
                "depth is {}x{} but the camera model is {}x{}",
                depth_image.width,
                depth_image.height,
                self.camera.width,
                self.camera.height
            );
        }
        let region_mask = message::read_mask(&region.metadata, &region.data)?;
        let uv: &[u32] = (&centre.data).try_into().map_err(|e| eyre::eyre!("centre is not UInt32: {e}"))?;
        let &[u, v] = uv else { eyre::bail!("centre holds {} values, expected 2", uv.len()) };
        if (region_mask.width, region_mask.height) != (depth_image.width, depth_image.height)
            || u >= region_mask.width
            || v >= region_mask.height
        {
            eyre::bail!("region, centre and depth of frame {} do not agree in size", message::frame_id(meta)?);
        }
        match CloudStage::compute(&depth_image, &self.camera, &region_mask, Pixel::new(u, v), &self.params) {
            Err(reason) => {
                out.send_no_grasp("grasp_region", &depth.metadata, &reason.to_string(), Payload::F64(Vec::new()))
            }
            Ok(cloud) => {
                let chosen = cloud.choose(self.strategy, &self.params);
                let mut values = Vec::with_capacity(3 * (chosen.neighbourhood.len() + 1));
                let grasp = cloud.points[chosen.index as usize];
                values.extend([grasp.x, grasp.y, grasp.z]);
                for &i in &chosen.neighbourhood {
                    let p = cloud.points[i as usize];
                    values.extend([p.x, p.y, p.z]);
                }
                let mut m = frame_metadata(&depth.metadata);
                m.insert("strategy".into(), Parameter::String(self.strategy.name().into()));
                m.insert("surface_variation".into(), Parameter::Float(chosen.surface_variation));
                m.insert("cloud_points".into(), Parameter::Integer(cloud.points.len() as i64));
                out.send("grasp_region", m, Payload::F64(values));
            }
        }
        Ok(())
    }
}

/// `grasp_region` → PCA → `grasp_pose`: Float64 `[x, y, z, qx, qy, qz, qw]` in the robot base
/// frame; metadata adds `pre_grasp` (same layout), `approach`, `closing` and `position_camera`.
pub struct PoseStage {
    /// The camera's pose in the base frame.
    pub camera: CameraModel,
    /// Pre-grasp distance back along the approach, metres.
    pub pre_grasp_offset: f64,
    /// Log a line per frame (under dora, in `dora logs`; off for in-process runs).
    pub log_frames: bool,
}

impl Stage for PoseStage {
    fn on_input(
        &mut self,
        _id: &str,
        meta: &MetadataParameters,
        data: &DoraArray,
        out: &mut Outbox,
    ) -> eyre::Result<()> {
        if let Some(reason) = no_grasp(meta) {
            if self.log_frames {
                println!("frame {}: no grasp ({reason})", message::frame_id(meta).unwrap_or_default());
            }
            out.send_no_grasp("grasp_pose", meta, &reason, Payload::F64(Vec::new()));
            return Ok(());
        }
        let values: &[f64] = data.try_into().map_err(|e| eyre::eyre!("grasp_region is not Float64: {e}"))?;
        if values.len() < 6 || !values.len().is_multiple_of(3) {
            eyre::bail!(
                "grasp_region holds {} values, expected a point and a neighbourhood of 3-vectors",
                values.len()
            );
        }
        let points: Vec<Point3> = values.chunks_exact(3).map(|c| Point3::new(c[0], c[1], c[2])).collect();
        let pca = Pca::of(&points[1..]).expect("checked non-empty");
        let g = grasp_pose(&points[0], &pca, &self.camera.extrinsics, self.pre_grasp_offset);
        let pose = |t: &Point3, q: [f64; 4]| vec![t.x, t.y, t.z, q[0], q[1], q[2], q[3]];
        let mut m = frame_metadata(meta);
        for key in ["strategy", "surface_variation"] {
            if let Some(v) = meta.get(key) {
                m.insert(key.into(), v.clone());
            }
        }
        m.insert("pre_grasp".into(), Parameter::ListFloat(pose(&g.pre_grasp.translation, g.pre_grasp.rotation_xyzw())));
        m.insert("approach".into(), Parameter::ListFloat(g.approach.iter().copied().collect()));
        m.insert("closing".into(), Parameter::ListFloat(g.closing.iter().copied().collect()));
        m.insert("position_camera".into(), Parameter::ListFloat(g.position_camera.iter().copied().collect()));
        // One line per frame in the node's log (`dora logs <dataflow> pose`).
        let (t, q) = (g.grasp.translation, g.rotation_xyzw());
        if self.log_frames {
            println!(
                "frame {}: grasp at [{:.4}, {:.4}, {:.4}] m, rotation xyzw [{:.4}, {:.4}, {:.4}, {:.4}]",
                message::frame_id(meta).unwrap_or_default(),
                t.x,
                t.y,
                t.z,
                q[0],
                q[1],
                q[2],
                q[3]
            );
        }
        out.send("grasp_pose", m, Payload::F64(pose(&t, q)));
        Ok(())
    }
}
