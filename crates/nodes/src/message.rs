//! Every message of the dataflow, encoded and decoded in one place: the senders and the
//! receivers of a port call the same pair, so a format and its checks are written once. This
//! file holds the frame-keyed perception messages (depth, image, masks, centre, grasp region,
//! the cloud for the visual log, grasp pose); [`cell`] the acting side's (commands, device states, the tree's status, the
//! simulated outcome).
//!
//! Image metadata uses the key names of dora-hub camera nodes (`width`, `height`, `encoding`,
//! `focal_length`, `resolution` = principal point, `timestamp` in ns), so that a hub node such
//! as `dora-pyrealsense` or `dora-rerun` connects without an adapter. garmentflow adds
//! `frame_id`, `depth_scale` and, where a stage finds no grasp, `no_grasp`.

pub mod cell;

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_pose::GraspPose;
use garmentflow_types::{CameraModel, DepthImage, Mask, Pixel};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use crate::runtime::{Outbox, Payload};

/// Image width, pixels.
pub const WIDTH: &str = "width";
/// Image height, pixels.
pub const HEIGHT: &str = "height";
/// Pixel encoding: `mono16` (depth), `mono8` (masks), `rgb8`.
pub const ENCODING: &str = "encoding";
/// Identifier of the captured frame, carried through every stage (the replay file's stem).
pub const FRAME_ID: &str = "frame_id";
/// Capture time, nanoseconds since the Unix epoch.
pub const TIMESTAMP: &str = "timestamp";
/// `[fx, fy]` in pixels (dora-hub's key).
pub const FOCAL_LENGTH: &str = "focal_length";
/// `[cx, cy]` in pixels: the principal point (dora-hub calls it `resolution`).
pub const RESOLUTION: &str = "resolution";
/// Metres per raw depth unit.
pub const DEPTH_SCALE: &str = "depth_scale";
/// Set, with the reason, when a stage found nothing to pass on for this frame.
pub const NO_GRASP: &str = "no_grasp";

/// The no-grasp helpers live with the messages they mark; [`Outbox`] itself is the runtime's.
impl Outbox {
    /// Sends `output` empty and marked `no_grasp: reason`, keeping the frame's identity.
    pub fn send_no_grasp(&mut self, output: &str, upstream: &MetadataParameters, reason: &str, empty: Payload) {
        self.send(output, no_grasp_metadata(upstream, reason), empty);
    }

    /// If `upstream` is marked `no_grasp`, passes the mark on as `output` and returns true.
    pub fn forward_no_grasp(&mut self, output: &str, upstream: &MetadataParameters, empty: Payload) -> bool {
        match no_grasp(upstream) {
            Some(reason) => {
                self.send_no_grasp(output, upstream, &reason, empty);
                true
            }
            None => false,
        }
    }
}

/// A string parameter.
pub fn string(metadata: &MetadataParameters, key: &str) -> Option<String> {
    match metadata.get(key) {
        Some(Parameter::String(s)) => Some(s.clone()),
        _ => None,
    }
}

/// An integer parameter.
pub fn integer(metadata: &MetadataParameters, key: &str) -> Option<i64> {
    match metadata.get(key) {
        Some(Parameter::Integer(i)) => Some(*i),
        _ => None,
    }
}

/// The frame id of a message. Hub camera nodes send no `frame_id` but stamp all outputs of one
/// capture with the same `timestamp`, which then identifies the frame.
pub fn frame_id(metadata: &MetadataParameters) -> eyre::Result<String> {
    string(metadata, FRAME_ID)
        .or_else(|| integer(metadata, TIMESTAMP).map(|t| t.to_string()))
        .ok_or_else(|| eyre::eyre!("metadata has neither `{FRAME_ID}` nor an integer `{TIMESTAMP}`"))
}

/// The metadata to pass downstream: the frame's identity, timing and region (the profile it was
/// segmented for, when the segmenter chose one), without stage-specific keys.
pub fn frame_metadata(metadata: &MetadataParameters) -> MetadataParameters {
    let keys =
        [FRAME_ID, TIMESTAMP, WIDTH, HEIGHT, FOCAL_LENGTH, RESOLUTION, DEPTH_SCALE, crate::runtime::REGION_PROFILE];
    let mut m: MetadataParameters =
        keys.iter().filter_map(|k| metadata.get(*k).map(|v| (k.to_string(), v.clone()))).collect();
    if let Ok(id) = frame_id(metadata) {
        m.insert(FRAME_ID.into(), Parameter::String(id));
    }
    m
}

/// Metadata describing a depth frame taken by `camera`.
pub fn depth_metadata(camera: &CameraModel, frame_id: &str, timestamp_ns: i64) -> MetadataParameters {
    let mut m = MetadataParameters::new();
    m.insert(WIDTH.into(), Parameter::Integer(camera.width as i64));
    m.insert(HEIGHT.into(), Parameter::Integer(camera.height as i64));
    m.insert(ENCODING.into(), Parameter::String("mono16".into()));
    m.insert(FRAME_ID.into(), Parameter::String(frame_id.into()));
    m.insert(TIMESTAMP.into(), Parameter::Integer(timestamp_ns));
    m.insert(FOCAL_LENGTH.into(), Parameter::ListFloat(vec![camera.fx, camera.fy]));
    m.insert(RESOLUTION.into(), Parameter::ListFloat(vec![camera.cx, camera.cy]));
    m.insert(DEPTH_SCALE.into(), Parameter::Float(camera.depth_scale));
    m
}

/// The reason a frame was dropped upstream, if it was.
pub fn no_grasp(metadata: &MetadataParameters) -> Option<String> {
    string(metadata, NO_GRASP)
}

/// Metadata for "no grasp in this frame", keeping the frame's identity.
pub fn no_grasp_metadata(metadata: &MetadataParameters, reason: &str) -> MetadataParameters {
    let mut m = frame_metadata(metadata);
    m.insert(NO_GRASP.into(), Parameter::String(reason.into()));
    m
}

/// The image size declared in the metadata.
pub fn size(metadata: &MetadataParameters) -> eyre::Result<(u32, u32)> {
    let w = integer(metadata, WIDTH).ok_or_else(|| eyre::eyre!("metadata has no integer `{WIDTH}`"))?;
    let h = integer(metadata, HEIGHT).ok_or_else(|| eyre::eyre!("metadata has no integer `{HEIGHT}`"))?;
    if w <= 0 || h <= 0 || w > u32::MAX as i64 || h > u32::MAX as i64 {
        eyre::bail!("image size {w}x{h} is not valid");
    }
    Ok((w as u32, h as u32))
}

/// Reads a depth frame: `mono16` UInt16 data of `width × height` raw values, borrowed in place
/// from the received message (no copy). Depth in metres as Float64 or Float32 (what some
/// `dora-pyrealsense` versions send) is converted to raw units with the message's `depth_scale`
/// (default 1 mm); non-finite or non-positive values become 0, "no data".
pub fn read_depth<'a>(metadata: &MetadataParameters, data: &'a DoraArray) -> eyre::Result<DepthImage<'a>> {
    let (w, h) = size(metadata)?;
    let check = |n: usize| {
        if n == w as usize * h as usize {
            Ok(())
        } else {
            Err(eyre::eyre!("depth holds {n} values but metadata says {w}x{h}"))
        }
    };
    if let Ok(values) = <&[u16]>::try_from(data) {
        check(values.len())?;
        return Ok(DepthImage::borrowed(w, h, values).expect("size checked"));
    }
    let scale = match metadata.get(DEPTH_SCALE) {
        Some(Parameter::Float(s)) if s.is_finite() && *s > 0.0 => *s,
        _ => garmentflow_types::camera::DEFAULT_DEPTH_SCALE,
    };
    let to_raw = |m: f64| if m.is_finite() && m > 0.0 { (m / scale).round().min(u16::MAX as f64) as u16 } else { 0 };
    let raw: Vec<u16> = if let Ok(metres) = <&[f64]>::try_from(data) {
        metres.iter().map(|&m| to_raw(m)).collect()
    } else if let Ok(metres) = <&[f32]>::try_from(data) {
        metres.iter().map(|&m| to_raw(m as f64)).collect()
    } else {
        eyre::bail!("depth must be UInt16 (mono16) or Float64/Float32 metres, got {}", data.type_name())
    };
    check(raw.len())?;
    Ok(DepthImage::new(w, h, raw).expect("size checked"))
}

/// Reads a depth frame as [`read_depth`] does and checks that it is `camera`'s size.
pub fn read_camera_depth<'a>(
    metadata: &MetadataParameters,
    data: &'a DoraArray,
    camera: &CameraModel,
) -> eyre::Result<DepthImage<'a>> {
    let depth = read_depth(metadata, data)?;
    if (depth.width, depth.height) != (camera.width, camera.height) {
        eyre::bail!(
            "depth is {}x{} but the camera model is {}x{}",
            depth.width,
            depth.height,
            camera.width,
            camera.height
        );
    }
    Ok(depth)
}

/// Reads a `mono8` mask (nonzero = region), checking its size against the metadata.
pub fn read_mask(metadata: &MetadataParameters, data: &DoraArray) -> eyre::Result<Mask> {
    let (w, h) = size(metadata)?;
    let values: &[u8] = data.try_into().map_err(|e| eyre::eyre!("mask is not a UInt8 array: {e}"))?;
    Mask::from_nonzero(w, h, values)
        .ok_or_else(|| eyre::eyre!("mask holds {} values but metadata says {w}x{h}", values.len()))
}

/// A mask's metadata: the upstream frame's keys, its size and `encoding: mono8`.
pub fn mask_metadata(mask: &Mask, upstream: &MetadataParameters) -> MetadataParameters {
    let mut m = frame_metadata(upstream);
    m.insert(WIDTH.into(), Parameter::Integer(mask.width as i64));
    m.insert(HEIGHT.into(), Parameter::Integer(mask.height as i64));
    m.insert(ENCODING.into(), Parameter::String("mono8".into()));
    m
}

/// Sends `mask` as a `mono8` frame (0 / 255) with `metadata`, written in place.
pub fn send_mask(out: &mut Outbox, output: &str, metadata: MetadataParameters, mask: &Mask) {
    let filled = out.send_frame::<u8, std::convert::Infallible>(output, metadata, mask.data.len(), |px| {
        for (p, &b) in px.iter_mut().zip(&mask.data) {
            *p = if b != 0 { 255 } else { 0 };
        }
        Ok(())
    });
    let Ok(()) = filled;
}

/// Reads a UInt8 payload (an RGB image, a mask).
pub fn bytes<'a>(data: &'a DoraArray, what: &str) -> eyre::Result<&'a [u8]> {
    data.try_into().map_err(|e| eyre::eyre!("{what} is not UInt8: {e}"))
}

/// Reads a Float64 payload.
pub fn floats<'a>(data: &'a DoraArray, what: &str) -> eyre::Result<&'a [f64]> {
    data.try_into().map_err(|e| eyre::eyre!("{what} is not Float64: {e}"))
}

/// Reads a Float64 payload of `[x, y, z]` points (a cloud, a mesh's vertices).
pub fn read_points(data: &DoraArray, what: &str) -> eyre::Result<Vec<[f64; 3]>> {
    let values = floats(data, what)?;
    if values.len() % 3 != 0 {
        eyre::bail!("{what} holds {} values, not [x, y, z] triples", values.len());
    }
    Ok(values.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect())
}

/// Reads a `centre` message: UInt32 `[u, v]`.
pub fn read_centre(data: &DoraArray) -> eyre::Result<Pixel> {
    let uv: &[u32] = data.try_into().map_err(|e| eyre::eyre!("centre is not UInt32: {e}"))?;
    let &[u, v] = uv else { eyre::bail!("centre holds {} values, expected 2", uv.len()) };
    Ok(Pixel::new(u, v))
}

/// A `centre` message's payload.
pub fn centre_payload(centre: Pixel) -> Payload {
    Payload::U32(vec![centre.u, centre.v])
}

/// Metadata keys of a `cloud` message.
const CANDIDATES: &str = "candidates";
const NEIGHBOURHOOD: &str = "neighbourhood";
const CHOSEN: &str = "chosen";
const NEIGHBOURHOOD_SIZE: &str = "neighbourhood_size";

/// A `cloud` message (surface variation → the visual log): a frame's filtered cloud, camera
/// frame, with what the strategy looked at (indices into `points`).
#[derive(Debug, Clone, PartialEq)]
pub struct CloudMessage {
    /// The filtered cloud, metres.
    pub points: Vec<[f64; 3]>,
    /// The N points nearest the skeleton's centre.
    pub candidates: Vec<u32>,
    /// The chosen point's n nearest points (its neighbourhood, PCA's input).
    pub neighbourhood: Vec<u32>,
    /// The chosen point.
    pub chosen: u32,
    /// n, the neighbourhood size surface variation was computed over.
    pub neighbourhood_size: usize,
}

/// A `cloud` message: Float64 `[x, y, z]` per point; `candidates`, `neighbourhood` (lists),
/// `chosen` and `neighbourhood_size` in the metadata, beside the frame's keys.
pub fn cloud_message(cloud: &CloudMessage, upstream: &MetadataParameters) -> (MetadataParameters, Payload) {
    let mut m = frame_metadata(upstream);
    let ints = |v: &[u32]| Parameter::ListInt(v.iter().map(|&i| i64::from(i)).collect());
    m.insert(CANDIDATES.into(), ints(&cloud.candidates));
    m.insert(NEIGHBOURHOOD.into(), ints(&cloud.neighbourhood));
    m.insert(CHOSEN.into(), Parameter::Integer(i64::from(cloud.chosen)));
    m.insert(NEIGHBOURHOOD_SIZE.into(), Parameter::Integer(cloud.neighbourhood_size as i64));
    (m, Payload::F64(cloud.points.as_flattened().to_vec()))
}

/// Reads a `cloud` message; refused unless the payload is whole points and every index is one
/// of them.
pub fn read_cloud(meta: &MetadataParameters, data: &DoraArray) -> eyre::Result<CloudMessage> {
    let points = read_points(data, "cloud")?;
    let index = |i: i64| u32::try_from(i).ok().filter(|&i| (i as usize) < points.len());
    let list = |key: &str| -> eyre::Result<Vec<u32>> {
        match meta.get(key) {
            Some(Parameter::ListInt(v)) => v
                .iter()
                .map(|&i| {
                    index(i).ok_or_else(|| eyre::eyre!("cloud `{key}`: {i} is not one of {} points", points.len()))
                })
                .collect(),
            _ => eyre::bail!("cloud has no `{key}` list"),
        }
    };
    let (candidates, neighbourhood) = (list(CANDIDATES)?, list(NEIGHBOURHOOD)?);
    let chosen = integer(meta, CHOSEN).and_then(index).ok_or_else(|| eyre::eyre!("cloud has no valid `{CHOSEN}`"))?;
    let n = integer(meta, NEIGHBOURHOOD_SIZE)
        .filter(|&n| n >= 1)
        .ok_or_else(|| eyre::eyre!("cloud has no valid `{NEIGHBOURHOOD_SIZE}`"))?;
    Ok(CloudMessage { points, candidates, neighbourhood, chosen, neighbourhood_size: n as usize })
}

/// `[x, y, z, qx, qy, qz, qw]` back into a pose; refused unless it is 7 finite numbers with a
/// quaternion that is not zero.
pub fn pose_from_values(v: &[f64], what: &str) -> eyre::Result<Isometry3<f64>> {
    let [x, y, z, qx, qy, qz, qw] = v else { eyre::bail!("{what} has {} numbers, not 7", v.len()) };
    let q = Quaternion::new(*qw, *qx, *qy, *qz);
    if !v.iter().all(|x| x.is_finite()) || q.norm() < 1e-9 {
        eyre::bail!("{what} is not a pose [x, y, z, qx, qy, qz, qw]: {v:?}");
    }
    Ok(Isometry3::from_parts(Translation3::new(*x, *y, *z), UnitQuaternion::from_quaternion(q)))
}

/// The `grasp_pose` message of a grasp: the pose in the base frame as the payload, the
/// pre-grasp, approach, closing direction and camera-frame position in the metadata, the frame's
/// keys and the upstream `strategy` and `surface_variation` kept.
pub fn grasp_pose_message(g: &GraspPose, upstream: &MetadataParameters) -> (MetadataParameters, Payload) {
    let mut m = frame_metadata(upstream);
    for key in ["strategy", "surface_variation"] {
        if let Some(v) = upstream.get(key) {
            m.insert(key.into(), v.clone());
        }
    }
    let pose = |t: &garmentflow_types::Point3, q: [f64; 4]| vec![t.x, t.y, t.z, q[0], q[1], q[2], q[3]];
    m.insert("pre_grasp".into(), Parameter::ListFloat(pose(&g.pre_grasp.translation, g.pre_grasp.rotation_xyzw())));
    m.insert("approach".into(), Parameter::ListFloat(g.approach.iter().copied().collect()));
    m.insert("closing".into(), Parameter::ListFloat(g.closing.iter().copied().collect()));
    m.insert("position_camera".into(), Parameter::ListFloat(g.position_camera.iter().copied().collect()));
    (m, Payload::F64(pose(&g.grasp.translation, g.rotation_xyzw())))
}

/// A received `grasp_pose`: the frame it came from, and the grasp and pre-grasp poses, or why
/// perception found none in that frame.
#[derive(Debug, Clone)]
pub enum GraspPoseMessage {
    /// A grasp.
    Grasp {
        /// The frame's id.
        frame_id: String,
        /// The grasp pose, base frame.
        pose: Isometry3<f64>,
        /// The pre-grasp pose, if the message carries one.
        pre_grasp: Option<Isometry3<f64>>,
    },
    /// No grasp in this frame.
    NoGrasp {
        /// The frame's id.
        frame_id: String,
        /// Why.
        reason: String,
    },
}

/// Reads a `grasp_pose` message.
pub fn read_grasp_pose(meta: &MetadataParameters, data: &DoraArray) -> eyre::Result<GraspPoseMessage> {
    let frame_id = frame_id(meta)?;
    if let Some(reason) = no_grasp(meta) {
        return Ok(GraspPoseMessage::NoGrasp { frame_id, reason });
    }
    let pose = pose_from_values(floats(data, "grasp_pose")?, "grasp_pose")?;
    let pre_grasp = match meta.get("pre_grasp") {
        Some(Parameter::ListFloat(v)) => Some(pose_from_values(v, "pre_grasp")?),
        _ => None,
    };
    Ok(GraspPoseMessage::Grasp { frame_id, pose, pre_grasp })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cloud_reads_back_and_bad_indices_are_refused() {
        let cloud = CloudMessage {
            points: vec![[0.0, 0.0, 0.6], [0.01, 0.0, 0.6], [0.0, 0.01, 0.61]],
            candidates: vec![0, 1, 2],
            neighbourhood: vec![1, 2],
            chosen: 1,
            neighbourhood_size: 50,
        };
        let mut up = MetadataParameters::new();
        up.insert(FRAME_ID.into(), Parameter::String("f7".into()));
        let (m, p) = cloud_message(&cloud, &up);
        assert_eq!(read_cloud(&m, &p.into_arrow()).unwrap(), cloud);
        assert_eq!(frame_id(&m).unwrap(), "f7");
        let mut bad = m.clone();
        bad.insert(NEIGHBOURHOOD.into(), Parameter::ListInt(vec![1, 3]));
        let e = read_cloud(&bad, &Payload::F64(vec![0.0; 9]).into_arrow()).unwrap_err().to_string();
        assert!(e.contains("3 is not one of 3 points"), "{e}");
        let e = read_cloud(&m, &Payload::F64(vec![0.0; 8]).into_arrow()).unwrap_err().to_string();
        assert!(e.contains("not [x, y, z] triples"), "{e}");
    }
    use dora_node_api::IntoArrow;

    #[test]
    fn a_pose_survives_its_layout_and_a_zero_quaternion_is_refused() {
        let q = UnitQuaternion::from_euler_angles(3.1, 0.2, -0.7);
        let xyzw = garmentflow_types::geometry::quaternion_xyzw(&q);
        let back = pose_from_values(&[0.4, -0.1, 0.02, xyzw[0], xyzw[1], xyzw[2], xyzw[3]], "p").unwrap();
        assert!((back.translation.vector - nalgebra::Vector3::new(0.4, -0.1, 0.02)).norm() < 1e-12);
        assert!(back.rotation.angle_to(&q) < 1e-9);
        assert!(pose_from_values(&[0.0; 7], "p").unwrap_err().to_string().contains("not a pose"));
        assert!(pose_from_values(&[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0, 1.0], "p").is_err());
        assert!(pose_from_values(&[1.0; 6], "p").unwrap_err().to_string().contains("6 numbers"));
    }

    fn meta(w: i64, h: i64) -> MetadataParameters {
        let mut m = MetadataParameters::new();
        m.insert(WIDTH.into(), Parameter::Integer(w));
        m.insert(HEIGHT.into(), Parameter::Integer(h));
        m
    }

    #[test]
    fn depth_arrives_as_raw_units_or_metres() {
        let raw = vec![0u16, 700, 65535, 1].into_arrow();
        assert_eq!(&*read_depth(&meta(2, 2), &raw).unwrap().data, &[0, 700, 65535, 1]);
        let metres = vec![0.7f64, f64::NAN, -1.0, 0.0005].into_arrow();
        assert_eq!(&*read_depth(&meta(4, 1), &metres).unwrap().data, &[700, 0, 0, 1]);
        let mut m = meta(2, 1);
        m.insert(DEPTH_SCALE.into(), Parameter::Float(0.0001));
        assert_eq!(&*read_depth(&m, &vec![0.5f32, 0.25].into_arrow()).unwrap().data, &[5000, 2500]);
        assert!(read_depth(&meta(3, 1), &raw).unwrap_err().to_string().contains("3x1"));
        assert!(read_depth(&meta(4, 1), &vec![1u8, 2, 3, 4].into_arrow()).is_err());
    }
}
