//! Latencies through a recorded dataflow: for every frame, how long after the reference output
//! (the camera's depth, by default) each other output reached the recorder. Both arrive over one
//! hop to the recorder, so the difference is the pipeline's processing plus its hops in between.

use std::collections::HashMap;

use crate::message::frame_id;
use crate::recording::Recorded;

/// Latency statistics of one output, milliseconds.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicLatency {
    /// `<node>/<output>`.
    pub topic: String,
    /// Frames that had both the reference and this output.
    pub frames: usize,
    /// Median.
    pub median_ms: f64,
    /// 90th percentile (nearest rank).
    pub p90_ms: f64,
    /// Largest.
    pub max_ms: f64,
}

/// Per-output latencies of the hop from the sending node to the recorder: the receive time
/// minus the output's `sent_ns` stamp (see [`crate::runtime::SENT_NS`]), for every output that has one.
pub fn hop_latencies(messages: &[Recorded]) -> Vec<TopicLatency> {
    let mut per_topic: HashMap<&str, Vec<f64>> = HashMap::new();
    for m in messages {
        if let Some(dora_node_api::Parameter::Integer(sent)) = m.metadata.get(crate::runtime::SENT_NS) {
            let ms = (m.log_time as i128 - *sent as i128) as f64 / 1e6;
            per_topic.entry(&m.topic).or_default().push(ms);
        }
    }
    statistics(per_topic)
}

/// Per-output latencies relative to `reference`, in order of median; messages without a frame
/// id, and those whose frame's reference was not recorded before them, are skipped.
pub fn frame_latencies(messages: &[Recorded], reference: &str) -> Vec<TopicLatency> {
    // A looping replay repeats frame ids: each output belongs to the latest reference message of
    // its frame id received before it.
    let mut sorted: Vec<&Recorded> = messages.iter().collect();
    sorted.sort_by_key(|m| m.log_time);
    let mut latest: HashMap<String, u64> = HashMap::new();
    let mut per_topic: HashMap<&str, Vec<f64>> = HashMap::new();
    // Other outputs of the reference's own node are sent with it, not after it.
    let node = reference.split('/').next().unwrap_or(reference);
    for m in sorted {
        if m.topic != reference && m.topic.split('/').next() == Some(node) {
            continue;
        }
        let Ok(id) = frame_id(&m.metadata) else { continue };
        if m.topic == reference {
            latest.insert(id, m.log_time);
        } else if let Some(&t0) = latest.get(&id) {
            per_topic.entry(&m.topic).or_default().push((m.log_time - t0) as f64 / 1e6);
        }
    }
    statistics(per_topic)
}

/// Median, 90th percentile and maximum of each topic's samples, in order of median.
fn statistics(per_topic: HashMap<&str, Vec<f64>>) -> Vec<TopicLatency> {
    let mut out: Vec<TopicLatency> = per_topic
        .into_iter()
        .map(|(topic, mut v)| {
            v.sort_by(f64::total_cmp);
            let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
            TopicLatency {
                topic: topic.to_string(),
                frames: v.len(),
                median_ms: rank(0.5),
                p90_ms: rank(0.9),
                max_ms: v[v.len() - 1],
            }
        })
        .collect();
    out.sort_by(|a, b| a.median_ms.total_cmp(&b.median_ms).then(a.topic.cmp(&b.topic)));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::Payload;
    use dora_node_api::{MetadataParameters, Parameter};

    fn msg(topic: &str, frame: &str, t_ms: u64) -> Recorded {
        let mut metadata = MetadataParameters::new();
        metadata.insert("frame_id".into(), Parameter::String(frame.into()));
        Recorded { topic: topic.into(), log_time: t_ms * 1_000_000, metadata, payload: Payload::U8(vec![]) }
    }

    #[test]
    fn latencies_are_per_frame_differences_to_the_reference() {
        let mut m = Vec::new();
        for (k, f) in ["a", "b", "c", "d"].iter().enumerate() {
            let t = 100 * k as u64;
            m.push(msg("camera/image", f, t));
            m.push(msg("camera/depth", f, t));
            m.push(msg("segmenter/mask", f, t + 2));
            m.push(msg("pose/grasp_pose", f, t + 5 + k as u64));
        }
        m.push(msg("pose/grasp_pose", "orphan", 1000)); // its camera frame was not recorded
        m.push(msg("camera/depth", "a", 2000)); // a looping replay: frame `a` again
        m.push(msg("segmenter/mask", "a", 2002));
        let l = frame_latencies(&m, "camera/depth");
        assert_eq!(l.len(), 2);
        assert_eq!((l[0].topic.as_str(), l[0].frames, l[0].median_ms, l[0].max_ms), ("segmenter/mask", 5, 2.0, 2.0));
        assert_eq!(
            (l[1].topic.as_str(), l[1].frames, l[1].median_ms, l[1].p90_ms, l[1].max_ms),
            ("pose/grasp_pose", 4, 6.0, 8.0, 8.0)
        );
    }

    #[test]
    fn a_hop_is_the_receive_time_minus_the_send_stamp() {
        let mut m = Vec::new();
        for (k, hop_us) in [300u64, 500, 400].iter().enumerate() {
            let mut r = msg("camera/depth", "f", 10 + k as u64);
            r.metadata.insert(crate::runtime::SENT_NS.into(), Parameter::Integer((r.log_time - hop_us * 1000) as i64));
            m.push(r);
        }
        m.push(msg("pose/grasp_pose", "f", 20)); // recorded before stamps existed: no hop
        let h = hop_latencies(&m);
        assert_eq!(h.len(), 1);
        assert_eq!((h[0].topic.as_str(), h[0].frames, h[0].median_ms, h[0].max_ms), ("camera/depth", 3, 0.4, 0.5));
    }
}
