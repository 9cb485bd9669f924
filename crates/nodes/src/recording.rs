//! Recording dataflow messages to MCAP and replaying them.
//!
//! File layout: one MCAP channel per recorded output, topic `<node>/<output>` (the recorder's
//! input `<node>.<output>`), message encoding `garmentflow-array`, channel metadata `dtype`
//! (`UInt8`, `UInt16`, `UInt32`, `Float64`). A message's data is a little-endian `u32` length,
//! that many bytes of the dora metadata as JSON, then the array's values little-endian. Log time
//! is the receive time in nanoseconds; the dataflow YAML, when given, is attached as
//! `dataflow.yml`. Chunks are zstd-compressed.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use dora_node_api::{DoraArray, MetadataParameters};
use mcap::records::MessageHeader;

use crate::runtime::{Outbox, Payload, Stage};

/// The MCAP message encoding of garmentflow recordings.
pub const ENCODING: &str = "garmentflow-array";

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

/// Borrowed values of one message, as received or as a payload: recording encodes them without
/// an intermediate copy.
#[derive(Debug, Clone, Copy)]
pub enum Values<'a> {
    /// UInt8.
    U8(&'a [u8]),
    /// UInt16.
    U16(&'a [u16]),
    /// UInt32.
    U32(&'a [u32]),
    /// Float64.
    F64(&'a [f64]),
}

impl<'a> Values<'a> {
    /// The values of a payload.
    pub fn of_payload(p: &'a Payload) -> Self {
        match p {
            Payload::U8(v) => Values::U8(v),
            Payload::U16(v) => Values::U16(v),
            Payload::U32(v) => Values::U32(v),
            Payload::F64(v) => Values::F64(v),
        }
    }

    /// The values of a received array (the types garmentflow sends), borrowed in place.
    pub fn of_array(data: &'a DoraArray) -> eyre::Result<Self> {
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

    fn dtype(&self) -> &'static str {
        match self {
            Values::U8(_) => "UInt8",
            Values::U16(_) => "UInt16",
            Values::U32(_) => "UInt32",
            Values::F64(_) => "Float64",
        }
    }

    fn byte_len(&self) -> usize {
        match self {
            Values::U8(v) => v.len(),
            Values::U16(v) => 2 * v.len(),
            Values::U32(v) => 4 * v.len(),
            Values::F64(v) => 8 * v.len(),
        }
    }

    /// Appends the values little-endian.
    fn append_le(&self, out: &mut Vec<u8>) {
        match self {
            Values::U8(v) => out.extend_from_slice(v),
            Values::U16(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            Values::U32(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            Values::F64(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
        }
    }
}

fn decode_payload(dtype: &str, bytes: &[u8]) -> eyre::Result<Payload> {
    let width = match dtype {
        "UInt8" => 1,
        "UInt16" => 2,
        "UInt32" => 4,
        "Float64" => 8,
        other => eyre::bail!("unsupported dtype `{other}`"),
    };
    if !bytes.len().is_multiple_of(width) {
        eyre::bail!("{} bytes are not a whole number of {dtype} values", bytes.len());
    }
    Ok(match dtype {
        "UInt8" => Payload::U8(bytes.to_vec()),
        "UInt16" => Payload::U16(bytes.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect()),
        "UInt32" => Payload::U32(bytes.chunks_exact(4).map(|b| u32::from_le_bytes(b.try_into().unwrap())).collect()),
        _ => Payload::F64(bytes.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect()),
    })
}

/// The `record` node: writes every input message to an MCAP file.
pub struct Recorder {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    path: PathBuf,
    channels: HashMap<String, u16>,
    sequence: u32,
}

impl Recorder {
    /// Creates `path`, attaching the dataflow file `dataflow` if given.
    pub fn create(path: &Path, dataflow: Option<&Path>) -> eyre::Result<Self> {
        let file = File::create(path).map_err(|e| eyre::eyre!("{}: cannot create: {e}", path.display()))?;
        let options = mcap::WriteOptions::new().compression(Some(mcap::Compression::Zstd)).profile("garmentflow");
        let mut writer = options.create(BufWriter::new(file))?;
        if let Some(yaml) = dataflow {
            let data = std::fs::read(yaml).map_err(|e| eyre::eyre!("{}: cannot read: {e}", yaml.display()))?;
            let now = now_ns();
            writer.attach(&mcap::Attachment {
                log_time: now,
                create_time: now,
                name: "dataflow.yml".into(),
                media_type: "application/yaml".into(),
                data: data.into(),
            })?;
        }
        Ok(Self { writer: Some(writer), path: path.to_path_buf(), channels: HashMap::new(), sequence: 0 })
    }

    /// Writes one message (also used by tests and tools that record without a dataflow).
    pub fn write(
        &mut self,
        topic: &str,
        log_time: u64,
        metadata: &MetadataParameters,
        values: Values<'_>,
    ) -> eyre::Result<()> {
        let writer = self.writer.as_mut().ok_or_else(|| eyre::eyre!("recording already finished"))?;
        let dtype = values.dtype();
        let channel = match self.channels.get(topic) {
            Some(&c) => c,
            None => {
                let meta = [("dtype".to_string(), dtype.to_string())].into_iter().collect();
                let c = writer.add_channel(0, topic, ENCODING, &meta)?;
                self.channels.insert(topic.to_string(), c);
                c
            }
        };
        let json = dora_node_api::serde_json::to_vec(metadata)?;
        let mut data = Vec::with_capacity(4 + json.len() + values.byte_len());
        data.extend((json.len() as u32).to_le_bytes());
        data.extend(json);
        values.append_le(&mut data);
        self.sequence += 1;
        let header = MessageHeader { channel_id: channel, sequence: self.sequence, log_time, publish_time: log_time };
        writer.write_to_known_channel(&header, &data)?;
        Ok(())
    }

    /// Finishes the file (summary and index); also done on drop.
    pub fn finish(&mut self) -> eyre::Result<()> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| eyre::eyre!("{}: {e}", self.path.display()))?;
        }
        Ok(())
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if let Err(e) = self.finish() {
            eprintln!("warning: {e:#}");
        }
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
        self.write(&topic, now_ns(), meta, Values::of_array(data)?)
    }
}

fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// Reads every message of a recording, in log-time order.
pub fn read_recording(path: &Path) -> eyre::Result<Vec<Recorded>> {
    let bytes = std::fs::read(path).map_err(|e| eyre::eyre!("{}: cannot read: {e}", path.display()))?;
    let mut out = Vec::new();
    for message in
        mcap::MessageStream::new(&bytes).map_err(|e| eyre::eyre!("{}: not an MCAP file: {e}", path.display()))?
    {
        let m = message.map_err(|e| eyre::eyre!("{}: corrupt MCAP: {e}", path.display()))?;
        if m.channel.message_encoding != ENCODING {
            continue;
        }
        let dtype = m.channel.metadata.get("dtype").map(String::as_str).unwrap_or("");
        let data = &m.data;
        let bad = || eyre::eyre!("{}: message {} on {} is truncated", path.display(), m.sequence, m.channel.topic);
        let len = u32::from_le_bytes(data.get(..4).ok_or_else(bad)?.try_into().unwrap()) as usize;
        let json = data.get(4..4 + len).ok_or_else(bad)?;
        let metadata: MetadataParameters = dora_node_api::serde_json::from_slice(json)?;
        let payload = decode_payload(dtype, &data[4 + len..])
            .map_err(|e| eyre::eyre!("{}: {}: {e}", path.display(), m.channel.topic))?;
        out.push(Recorded { topic: m.channel.topic.clone(), log_time: m.log_time, metadata, payload });
    }
    out.sort_by_key(|r| r.log_time); // stable: equal times keep file order
    Ok(out)
}

/// The attachment called `name` in a recording (the recorder attaches `dataflow.yml`), if any.
pub fn read_attachment(path: &Path, name: &str) -> eyre::Result<Option<Vec<u8>>> {
    let bytes = std::fs::read(path).map_err(|e| eyre::eyre!("{}: cannot read: {e}", path.display()))?;
    let reader =
        mcap::read::LinearReader::new(&bytes).map_err(|e| eyre::eyre!("{}: not an MCAP file: {e}", path.display()))?;
    for record in reader {
        if let mcap::records::Record::Attachment { header, data, .. } =
            record.map_err(|e| eyre::eyre!("{}: corrupt MCAP: {e}", path.display()))?
        {
            if header.name == name {
                return Ok(Some(data.into_owned()));
            }
        }
    }
    Ok(None)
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
            r.write("camera/depth", 10, &meta, Values::of_payload(&depth)).unwrap();
            r.write("pose/grasp_pose", 5, &meta, Values::of_payload(&pose)).unwrap();
        }
        let back = read_recording(&path).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!((back[0].topic.as_str(), back[0].log_time, &back[0].payload), ("pose/grasp_pose", 5, &pose));
        assert_eq!((back[1].topic.as_str(), &back[1].metadata, &back[1].payload), ("camera/depth", &meta, &depth));
        std::fs::write(&path, b"not mcap").unwrap();
        assert!(read_recording(&path).is_err());
        std::fs::remove_file(path).ok();
    }
}
