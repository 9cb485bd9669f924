//! Message payloads and metadata keys shared by the nodes.
//!
//! Image metadata uses the key names of dora-hub camera nodes (`width`, `height`, `encoding`,
//! `focal_length`, `resolution` = principal point, `timestamp` in ns), so that a hub node such
//! as `dora-pyrealsense` or `dora-rerun` connects without an adapter. garmentflow adds
//! `frame_id`, `depth_scale` and, where a stage finds no grasp, `no_grasp`.

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_types::{CameraModel, DepthImage, Mask};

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

/// A payload to send.
#[derive(Debug, Clone, PartialEq)]
pub enum Payload {
    /// UInt8 array (masks, RGB).
    U8(Vec<u8>),
    /// UInt16 array (depth).
    U16(Vec<u16>),
    /// UInt32 array (pixel coordinates).
    U32(Vec<u32>),
    /// Float64 array (points, poses).
    F64(Vec<f64>),
}

impl Payload {
    /// The Arrow array dora would deliver for this payload (for driving stages in process).
    pub fn into_arrow(self) -> DoraArray {
        use dora_node_api::IntoArrow;
        match self {
            Payload::U8(v) => v.into_arrow(),
            Payload::U16(v) => v.into_arrow(),
            Payload::U32(v) => v.into_arrow(),
            Payload::F64(v) => v.into_arrow(),
        }
    }
}

/// Outputs produced while handling one input.
#[derive(Debug, Default)]
pub struct Outbox {
    items: Vec<(String, MetadataParameters, Payload)>,
}

impl Outbox {
    /// Queues an output.
    pub fn send(&mut self, output: &str, metadata: MetadataParameters, payload: Payload) {
        self.items.push((output.to_string(), metadata, payload));
    }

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

    /// Takes the queued outputs.
    pub fn drain(&mut self) -> impl Iterator<Item = (String, MetadataParameters, Payload)> + '_ {
        self.items.drain(..)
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

/// The metadata to pass downstream: the frame's identity and timing, without stage-specific keys.
pub fn frame_metadata(metadata: &MetadataParameters) -> MetadataParameters {
    let mut m: MetadataParameters = [FRAME_ID, TIMESTAMP, WIDTH, HEIGHT, FOCAL_LENGTH, RESOLUTION, DEPTH_SCALE]
        .iter()
        .filter_map(|k| metadata.get(*k).map(|v| (k.to_string(), v.clone())))
        .collect();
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

/// Reads a `mono8` mask (nonzero = region), checking its size against the metadata.
pub fn read_mask(metadata: &MetadataParameters, data: &DoraArray) -> eyre::Result<Mask> {
    let (w, h) = size(metadata)?;
    let values: &[u8] = data.try_into().map_err(|e| eyre::eyre!("mask is not a UInt8 array: {e}"))?;
    Mask::from_nonzero(w, h, values)
        .ok_or_else(|| eyre::eyre!("mask holds {} values but metadata says {w}x{h}", values.len()))
}

/// A mask as a `mono8` payload (0 / 255) with its metadata.
pub fn mask_message(mask: &Mask, upstream: &MetadataParameters) -> (MetadataParameters, Payload) {
    let mut m = frame_metadata(upstream);
    m.insert(WIDTH.into(), Parameter::Integer(mask.width as i64));
    m.insert(HEIGHT.into(), Parameter::Integer(mask.height as i64));
    m.insert(ENCODING.into(), Parameter::String("mono8".into()));
    (m, Payload::U8(mask.data.iter().map(|&b| if b != 0 { 255 } else { 0 }).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dora_node_api::IntoArrow;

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
