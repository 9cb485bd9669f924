//! Recording dataflow messages to MCAP and replaying them: the `record` node's stage and the
//! reader replay uses, over the format in `garmentflow-recording` (which knows nothing of dora;
//! here the metadata becomes dora's and the values a [`Payload`]).

use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use dora_node_api::{DoraArray, MetadataParameters};
use garmentflow_recording::{Array, Writer};
pub use garmentflow_recording::{Values, ENCODING};

use crate::runtime::{Outbox, Payload, Stage};

/// A decoded recorded message.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// `<node>/<output>`.
    pub topic: String,
    /// Receive time, ns.
    pub log_time: u64,
    /// The dora metadata.
    pub metadata: MetadataParameters,
    /// The values.
    pub payload: Payload,
}

/// The values of a payload, borrowed.
pub fn payload_values(p: &Payload) -> Values<'_> {
    match p {
        Payload::U8(v) => Values::U8(v),
        Payload::U16(v) => Values::U16(v),
        Payload::U32(v) => Values::U32(v),
        Payload::F64(v) => Values::F64(v),
    }
}

/// The values of a received array (the types garmentflow sends), borrowed in place.
pub fn array_values(data: &DoraArray) -> eyre::Result<Values<'_>> {
    if let Ok(v) = <&[u8]>::try_from(data) {
        return Ok(Values::U8(v));
    }
    if let Ok(v) = <&[u16]>::try_from(data) {
        return Ok(Values::U16(v));
    }
    if let Ok(v) = <&[u32]>::try_from(data) {
        return Ok(Values::U32(v));
    }
    if let Ok(v) = <&[f64]>::try_from(data) {
        return Ok(Values::F64(v));
    }
    eyre::bail!("cannot record an array of type {}", data.type_name())
}

/// The `record` node: writes every input message to an MCAP file.
pub struct Recorder {
    writer: Writer,
    timing_only: bool,
}

impl Recorder {
    /// Creates `path`, attaching the dataflow file `dataflow` if given.
    pub fn create(path: &Path, dataflow: Option<&Path>) -> eyre::Result<Self> {
        let attachment = match dataflow {
            Some(yaml) => {
                let data = std::fs::read(yaml).map_err(|e| eyre::eyre!("{}: cannot read: {e}", yaml.display()))?;
                Some(("dataflow.yml", data, now_ns()))
            }
            None => None,
        };
        Ok(Self { writer: Writer::create(path, attachment)?, timing_only: false })
    }

    /// Records each message's metadata (its send stamp, frame id) and receive time with an empty
    /// payload: a hop measured without the recorder's own writing in the way. Such a file is for
    /// `garmentflow latency`, not for replay.
    pub fn timing_only(self) -> Self {
        Self { timing_only: true, ..self }
    }

    /// Writes one message (also used by tests and tools that record without a dataflow).
    pub fn write(
        &mut self,
        topic: &str,
        log_time: u64,
        metadata: &MetadataParameters,
        values: Values<'_>,
    ) -> eyre::Result<()> {
        let json = dora_node_api::serde_json::to_vec(metadata)?;
        let values = match values {
            values if !self.timing_only => values,
            // The same channel type, no data.
            Values::U8(_) => Values::U8(&[]),
            Values::U16(_) => Values::U16(&[]),
            Values::U32(_) => Values::U32(&[]),
            Values::F64(_) => Values::F64(&[]),
        };
        Ok(self.writer.write(topic, log_time, &json, values)?)
    }

    /// Finishes the file (summary and index); also done on drop.
    pub fn finish(&mut self) -> eyre::Result<()> {
        Ok(self.writer.finish()?)
    }
}

impl Stage for Recorder {
    fn on_input(
        &mut self,
        id: &str,
        meta: &MetadataParameters,
        data: &DoraArray,
        _out: &mut Outbox,
    ) -> eyre::Result<()> {
        let topic = id.replacen('.', "/", 1);
        self.write(&topic, now_ns(), meta, array_values(data)?)
    }
}

fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// Reads every message of a recording, in log-time order.
pub fn read_recording(path: &Path) -> eyre::Result<Vec<Recorded>> {
    let bytes = garmentflow_recording::read_file(path)?;
    let mut out = Vec::new();
    for m in garmentflow_recording::read_messages(&bytes, path)? {
        let metadata: MetadataParameters = dora_node_api::serde_json::from_slice(&m.metadata_json)
            .map_err(|e| eyre::eyre!("{}: {}: metadata is not dora's: {e}", path.display(), m.topic))?;
        let payload = match m.values {
            Array::U8(v) => Payload::U8(v),
            Array::U16(v) => Payload::U16(v),
            Array::U32(v) => Payload::U32(v),
            Array::F64(v) => Payload::F64(v),
        };
        out.push(Recorded { topic: m.topic, log_time: m.log_time, metadata, payload });
    }
    Ok(out)
}

/// The attachment called `name` in a recording (the recorder attaches `dataflow.yml`), if any.
pub fn read_attachment(path: &Path, name: &str) -> eyre::Result<Option<Vec<u8>>> {
    Ok(garmentflow_recording::read_attachment(&garmentflow_recording::read_file(path)?, path, name)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dora_node_api::Parameter;

    #[test]
    fn messages_round_trip_through_a_file() {
        let path = std::env::temp_dir().join(format!("gf-rec-{}.mcap", std::process::id()));
        let mut meta = MetadataParameters::new();
        meta.insert("frame_id".into(), Parameter::String("f1".into()));
        meta.insert("focal_length".into(), Parameter::ListFloat(vec![384.0, 385.5]));
        let depth = Payload::U16(vec![0, 1, 700, 65535]);
        let pose = Payload::F64(vec![0.1, -0.2, 0.3, 0.0, 0.0, 0.0, 1.0]);
        {
            let mut r = Recorder::create(&path, None).unwrap();
            r.write("camera/depth", 10, &meta, payload_values(&depth)).unwrap();
            r.write("pose/grasp_pose", 5, &meta, payload_values(&pose)).unwrap();
        }
        let back = read_recording(&path).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!((back[0].topic.as_str(), back[0].log_time, &back[0].payload), ("pose/grasp_pose", 5, &pose));
        assert_eq!((back[1].topic.as_str(), &back[1].metadata, &back[1].payload), ("camera/depth", &meta, &depth));
        std::fs::write(&path, b"not mcap").unwrap();
        assert!(read_recording(&path).is_err());
        std::fs::remove_file(path).ok();
    }

    #[test]
    fn a_timing_only_recording_keeps_the_metadata_and_times_but_no_data() {
        let path = std::env::temp_dir().join(format!("gf-rec-timing-{}.mcap", std::process::id()));
        let mut meta = MetadataParameters::new();
        meta.insert(crate::runtime::SENT_NS.into(), Parameter::Integer(9_000_000));
        {
            let mut r = Recorder::create(&path, None).unwrap().timing_only();
            r.write("sim/depth", 10_500_000, &meta, Values::U16(&[700; 307_200])).unwrap();
        }
        let back = read_recording(&path).unwrap();
        assert_eq!((back[0].log_time, &back[0].metadata, &back[0].payload), (10_500_000, &meta, &Payload::U16(vec![])));
        assert!(std::fs::metadata(&path).unwrap().len() < 4096, "a depth frame's data was written");
        let hop = crate::latency::hop_latencies(&back);
        assert_eq!((hop[0].frames, hop[0].median_ms), (1, 1.5));
        std::fs::remove_file(path).ok();
    }
}
