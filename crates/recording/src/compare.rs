//! Two recordings compared topic by topic and frame by frame: the replay regression test.
//!
//! The k-th message of a topic in one recording is compared with the k-th of the same topic in
//! the other (frames in log order). Values are compared exactly, or within an absolute tolerance
//! (one for every topic, or per topic); so is each message's metadata (a pose's pre-grasp, a
//! frame's id), numbers within the same tolerance, except the keys a run stamps afresh (its send
//! times, [`Tolerance::ignored_metadata`]). A frame present in one recording only is a
//! difference: a replay that drops a frame fails, it is never silent.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

use crate::{Array, Message};

/// How close two values must be, per topic.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerance {
    /// For every topic without its own: the largest absolute difference that still agrees (0:
    /// exact).
    pub default: f64,
    /// Per topic (`<node>/<output>`).
    pub topics: BTreeMap<String, f64>,
    /// Metadata keys not compared: what a run stamps afresh (default: `sent_ns`, the send time).
    pub ignored_metadata: BTreeSet<String>,
}

impl Default for Tolerance {
    fn default() -> Self {
        Self { default: 0.0, topics: BTreeMap::new(), ignored_metadata: ["sent_ns".to_string()].into() }
    }
}

impl Tolerance {
    fn of(&self, topic: &str) -> f64 {
        self.topics.get(topic).copied().unwrap_or(self.default)
    }
}

/// The first way a topic's frame differs.
#[derive(Debug, Clone, PartialEq)]
pub enum Difference {
    /// The expected recording has frame `frame`; the other has no such frame.
    Missing,
    /// The other recording has a frame `frame` the expected one does not.
    Extra,
    /// Different value types (`dtype`s) or counts.
    Shape {
        /// The expected dtype and count.
        expected: (&'static str, usize),
        /// What came.
        got: (&'static str, usize),
    },
    /// Metadata `key` differs (or is in one message only; None: absent), or a message's
    /// metadata is not JSON.
    Metadata {
        /// The key.
        key: String,
        /// The expected value, as JSON.
        expected: Option<String>,
        /// What came.
        got: Option<String>,
    },
    /// Value `index` differs by more than the tolerance.
    Value {
        /// Its index in the frame's values.
        index: usize,
        /// The expected value.
        expected: f64,
        /// What came.
        got: f64,
    },
}

/// One topic's result.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicComparison {
    /// `<node>/<output>`.
    pub topic: String,
    /// Frames in the expected recording.
    pub expected: usize,
    /// Frames in the other.
    pub got: usize,
    /// Frames that differ (missing and extra ones included).
    pub differing: usize,
    /// The first differing frame (0-based) and how it differs.
    pub first: Option<(usize, Difference)>,
}

/// The whole comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Every compared topic, by name.
    pub topics: Vec<TopicComparison>,
}

impl Comparison {
    /// Does every frame of every topic agree?
    pub fn agrees(&self) -> bool {
        self.topics.iter().all(|t| t.differing == 0)
    }

    /// Frames compared, over every topic.
    pub fn frames(&self) -> usize {
        self.topics.iter().map(|t| t.expected.max(t.got)).sum()
    }

    /// Topics asked for that neither recording holds (a mistyped name compares nothing).
    pub fn absent(&self) -> Vec<&str> {
        self.topics.iter().filter(|t| t.expected == 0 && t.got == 0).map(|t| t.topic.as_str()).collect()
    }
}

/// The values of a frame as f64, with their dtype name (every stored dtype converts exactly).
fn as_f64(values: &Array) -> (&'static str, Vec<f64>) {
    match values {
        Array::U8(v) => ("UInt8", v.iter().map(|&x| f64::from(x)).collect()),
        Array::U16(v) => ("UInt16", v.iter().map(|&x| f64::from(x)).collect()),
        Array::U32(v) => ("UInt32", v.iter().map(|&x| f64::from(x)).collect()),
        Array::F64(v) => ("Float64", v.clone()),
    }
}

fn frame_difference(expected: &Array, got: &Array, tolerance: f64) -> Option<Difference> {
    // Equal frames (the usual case) need no conversion; NaNs fail `==` and take the long way.
    if expected == got {
        return None;
    }
    let ((dtype_e, e), (dtype_g, g)) = (as_f64(expected), as_f64(got));
    if dtype_e != dtype_g || e.len() != g.len() {
        return Some(Difference::Shape { expected: (dtype_e, e.len()), got: (dtype_g, g.len()) });
    }
    // NaN agrees with NaN: an absent value (e.g. no grasp) recorded the same way twice.
    let same = |a: f64, b: f64| (a.is_nan() && b.is_nan()) || (a - b).abs() <= tolerance || a == b;
    e.iter().zip(&g).position(|(&a, &b)| !same(a, b)).map(|index| Difference::Value {
        index,
        expected: e[index],
        got: g[index],
    })
}

/// Do two JSON values agree, numbers within `tolerance`?
fn json_agrees(a: &serde_json::Value, b: &serde_json::Value, tolerance: f64) -> bool {
    use serde_json::Value;
    match (a, b) {
        // Integers (frame counters, nanosecond times) exactly: an f64 holds them only to 2⁵³.
        (Value::Number(x), Value::Number(y)) if !(x.is_f64() || y.is_f64()) => x == y,
        (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => x == y || (x - y).abs() <= tolerance,
            _ => false,
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| json_agrees(x, y, tolerance))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| json_agrees(v, w, tolerance)))
        }
        _ => a == b,
    }
}

fn metadata_difference(expected: &[u8], got: &[u8], tolerance: &Tolerance, tol: f64) -> Option<Difference> {
    let parse = |bytes: &[u8]| serde_json::from_slice::<serde_json::Map<String, serde_json::Value>>(bytes);
    let (e, g) = match (parse(expected), parse(got)) {
        (Ok(e), Ok(g)) => (e, g),
        _ if expected == got => return None,
        (e, g) => {
            let text =
                |r: Result<_, serde_json::Error>| Some(r.map_or_else(|e| format!("not JSON: {e}"), |_| "JSON".into()));
            return Some(Difference::Metadata {
                key: "(all)".into(),
                expected: text(e.map(|_| ())),
                got: text(g.map(|_| ())),
            });
        }
    };
    let keys: BTreeSet<&String> =
        e.keys().chain(g.keys()).filter(|k| !tolerance.ignored_metadata.contains(*k)).collect();
    let first = keys.into_iter().find_map(|key| {
        let (a, b) = (e.get(key), g.get(key));
        let agree = match (a, b) {
            (Some(a), Some(b)) => json_agrees(a, b, tol),
            _ => false,
        };
        (!agree).then(|| Difference::Metadata {
            key: key.clone(),
            expected: a.map(|v| v.to_string()),
            got: b.map(|v| v.to_string()),
        })
    });
    first
}

/// Each topic's frames, in log order (a recorder writes them as they come; equal times keep the
/// file's order).
fn by_topic(messages: &[Message]) -> BTreeMap<String, Vec<&Message>> {
    let mut map: BTreeMap<String, Vec<&Message>> = BTreeMap::new();
    for m in messages {
        map.entry(m.topic.clone()).or_default().push(m);
    }
    for frames in map.values_mut() {
        frames.sort_by_key(|m| m.log_time);
    }
    map
}

/// Compares `got` with `expected` on `topics` (None: every topic either recording holds).
pub fn compare(expected: &[Message], got: &[Message], topics: Option<&[String]>, tolerance: &Tolerance) -> Comparison {
    let (e, g) = (by_topic(expected), by_topic(got));
    let names: BTreeSet<String> = match topics {
        Some(list) => list.iter().cloned().collect(),
        None => e.keys().chain(g.keys()).cloned().collect(),
    };
    let empty = Vec::new();
    let topics = names
        .into_iter()
        .map(|topic| {
            let (fe, fg) = (e.get(&topic).unwrap_or(&empty), g.get(&topic).unwrap_or(&empty));
            let tol = tolerance.of(&topic);
            let mut differing = 0;
            let mut first = None;
            for k in 0..fe.len().max(fg.len()) {
                let difference = match (fe.get(k), fg.get(k)) {
                    (Some(a), Some(b)) => frame_difference(&a.values, &b.values, tol)
                        .or_else(|| metadata_difference(&a.metadata_json, &b.metadata_json, tolerance, tol)),
                    (Some(_), None) => Some(Difference::Missing),
                    (None, Some(_)) => Some(Difference::Extra),
                    (None, None) => None,
                };
                if let Some(d) = difference {
                    differing += 1;
                    first.get_or_insert((k, d));
                }
            }
            TopicComparison { topic, expected: fe.len(), got: fg.len(), differing, first }
        })
        .collect();
    Comparison { topics }
}

impl fmt::Display for Difference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Difference::Missing => write!(f, "missing"),
            Difference::Extra => write!(f, "extra (not in the expected recording)"),
            Difference::Shape { expected, got } => {
                write!(f, "{} {} values expected, {} {} came", expected.1, expected.0, got.1, got.0)
            }
            Difference::Metadata { key, expected, got } => {
                let show = |v: &Option<String>| v.clone().unwrap_or_else(|| "absent".into());
                write!(f, "metadata `{key}` is {}, expected {}", show(got), show(expected))
            }
            Difference::Value { index, expected, got } => {
                write!(f, "value {index} is {got}, expected {expected} (off by {:e})", (got - expected).abs())
            }
        }
    }
}

impl fmt::Display for Comparison {
    /// One line per topic, then the verdict.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for t in &self.topics {
            match &t.first {
                None => writeln!(f, "{}: {} frames agree", t.topic, t.expected)?,
                Some((frame, d)) => writeln!(
                    f,
                    "{}: {} of {} frames differ ({} expected, {} came); first at frame {frame}: {d}",
                    t.topic,
                    t.differing,
                    t.expected.max(t.got),
                    t.expected,
                    t.got
                )?,
            }
        }
        let differing = self.topics.iter().filter(|t| t.differing > 0).count();
        if differing == 0 {
            write!(f, "the recordings agree on {} topics", self.topics.len())
        } else {
            write!(f, "the recordings differ on {differing} of {} topics", self.topics.len())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(topic: &str, t: u64, values: Array) -> Message {
        Message { topic: topic.into(), log_time: t, metadata_json: b"{}".to_vec(), values }
    }

    fn run() -> Vec<Message> {
        (0..3)
            .flat_map(|k| {
                [
                    message("segmenter/mask", 10 * k, Array::U8(vec![0, 1, 1, k as u8])),
                    message("pose/grasp_pose", 10 * k + 5, Array::F64(vec![0.5, -0.1, f64::NAN, k as f64])),
                ]
            })
            .collect()
    }

    #[test]
    fn a_recording_agrees_with_itself_in_any_order_of_topics() {
        let mut shuffled = run();
        shuffled.reverse();
        let c = compare(&run(), &shuffled, None, &Tolerance::default());
        assert!(c.agrees(), "{c}");
        assert_eq!(c.topics.len(), 2);
        assert!(c.to_string().ends_with("the recordings agree on 2 topics"), "{c}");
    }

    #[test]
    fn a_changed_value_names_the_topic_the_frame_and_the_value() {
        let mut got = run();
        let Array::F64(v) = &mut got[3].values else { unreachable!() };
        v[1] += 1e-3; // frame 1 of pose/grasp_pose
        let c = compare(&run(), &got, None, &Tolerance::default());
        assert!(!c.agrees());
        let pose = c.topics.iter().find(|t| t.topic == "pose/grasp_pose").unwrap();
        assert_eq!(pose.differing, 1);
        assert!(matches!(pose.first, Some((1, Difference::Value { index: 1, .. }))), "{:?}", pose.first);
        let text = c.to_string();
        assert!(text.contains("pose/grasp_pose: 1 of 3 frames differ") && text.contains("first at frame 1"), "{text}");
        // Within a tolerance for that topic it agrees; others stay exact.
        let loose = Tolerance { topics: [("pose/grasp_pose".to_string(), 1e-2)].into(), ..Default::default() };
        assert!(compare(&run(), &got, None, &loose).agrees());
    }

    #[test]
    fn a_dropped_frame_and_an_extra_one_are_differences() {
        let full = run();
        let dropped: Vec<Message> =
            full.iter().filter(|m| !(m.topic == "segmenter/mask" && m.log_time == 10)).cloned().collect();
        let c = compare(&full, &dropped, None, &Tolerance::default());
        let mask = c.topics.iter().find(|t| t.topic == "segmenter/mask").unwrap();
        assert_eq!((mask.expected, mask.got), (3, 2));
        // Frames shift after the gap: frame 1 now holds frame 2's values, frame 2 is missing.
        assert_eq!(mask.differing, 2);
        assert!(matches!(mask.first, Some((1, Difference::Value { .. }))));
        let c = compare(&dropped, &full, None, &Tolerance::default());
        let mask = c.topics.iter().find(|t| t.topic == "segmenter/mask").unwrap();
        assert!(matches!(mask.first, Some((1, Difference::Value { .. }))) && mask.differing == 2);
        let c = compare(&full, &[], Some(&["pose/grasp_pose".to_string()]), &Tolerance::default());
        assert_eq!(c.topics.len(), 1, "only the topics asked for");
        assert_eq!(c.topics[0].first, Some((0, Difference::Missing)));
        assert!(c.to_string().contains("3 of 3 frames differ (3 expected, 0 came)"), "{c}");
    }

    #[test]
    fn metadata_is_compared_except_the_send_times() {
        let with = |pre: f64, sent: u64| {
            let mut m = message("pose/grasp_pose", 0, Array::F64(vec![1.0]));
            m.metadata_json =
                format!(r#"{{"pre_grasp":{{"ListFloat":[0.1,{pre}]}},"sent_ns":{{"Integer":{sent}}}}}"#).into_bytes();
            vec![m]
        };
        assert!(compare(&with(0.2, 1), &with(0.2, 99), None, &Tolerance::default()).agrees(), "send times differ");
        let c = compare(&with(0.2, 1), &with(0.25, 1), None, &Tolerance::default());
        assert!(matches!(&c.topics[0].first, Some((0, Difference::Metadata { key, .. })) if key == "pre_grasp"), "{c}");
        assert!(c.to_string().contains("metadata `pre_grasp` is {\"ListFloat\":[0.1,0.25]}"), "{c}");
        assert!(
            compare(&with(0.2, 1), &with(0.25, 1), None, &Tolerance { default: 0.1, ..Default::default() }).agrees()
        );
    }

    #[test]
    fn integers_in_metadata_are_compared_exactly_and_absent_topics_are_named() {
        let stamped = |t: u64| {
            let mut m = message("camera/depth", 0, Array::U16(vec![700]));
            m.metadata_json = format!(r#"{{"timestamp":{{"Integer":{t}}}}}"#).into_bytes();
            vec![m]
        };
        // 2⁵⁴ + 1 and 2⁵⁴ are the same f64.
        let (a, b) = (1u64 << 54, (1u64 << 54) + 1);
        assert!(!compare(&stamped(a), &stamped(b), None, &Tolerance { default: 0.5, ..Default::default() }).agrees());
        let c = compare(&stamped(a), &stamped(a), Some(&["camera/dpeth".to_string()]), &Tolerance::default());
        assert_eq!((c.absent(), c.frames()), (vec!["camera/dpeth"], 0));
    }

    #[test]
    fn a_frame_of_another_type_or_size_is_a_shape_difference() {
        let mut got = run();
        got[0].values = Array::U16(vec![0, 1, 1, 0]);
        got[1].values = Array::F64(vec![0.5]);
        let c = compare(&run(), &got, None, &Tolerance { default: 1.0, ..Default::default() });
        for t in &c.topics {
            assert!(matches!(t.first, Some((0, Difference::Shape { .. }))), "{}: {:?}", t.topic, t.first);
        }
    }
}
