//! The MCAP recording format of garmentflow dataflows, independent of the runtime.
//!
//! File layout: one MCAP channel per recorded output, topic `<node>/<output>`, message encoding
//! [`ENCODING`], channel metadata `dtype` (`UInt8`, `UInt16`, `UInt32`, `Float64`). A message's
//! data is a little-endian `u32` length, that many bytes of the message's metadata as JSON, then
//! the values little-endian. Log time is the receive time in nanoseconds; the dataflow YAML, when
//! given, is attached as `dataflow.yml`. Chunks are zstd-compressed.

pub mod compare;

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Read};
use std::path::{Path, PathBuf};

use garmentflow_types::InputError;
use mcap::records::MessageHeader;

/// The MCAP message encoding of garmentflow recordings.
pub const ENCODING: &str = "garmentflow-array";

/// The largest recording read, bytes: the reader holds the file and every decoded message in
/// memory (a 295-frame camera recording is about 40 MB on disk), so a file claiming more is
/// refused before it is read.
pub const MAX_RECORDING_BYTES: u64 = 4 << 30;

/// Borrowed values of one message: recording encodes them without an intermediate copy.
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

impl Values<'_> {
    /// The channel's `dtype` for these values.
    pub fn dtype(&self) -> &'static str {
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

/// The decoded values of one message.
#[derive(Debug, Clone, PartialEq)]
pub enum Array {
    /// UInt8.
    U8(Vec<u8>),
    /// UInt16.
    U16(Vec<u16>),
    /// UInt32.
    U32(Vec<u32>),
    /// Float64.
    F64(Vec<f64>),
}

/// One recorded message as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// `<node>/<output>`.
    pub topic: String,
    /// Receive time, ns.
    pub log_time: u64,
    /// The message's metadata, JSON (dora's metadata parameters, for the nodes crate).
    pub metadata_json: Vec<u8>,
    /// The values.
    pub values: Array,
}

fn decode_values(dtype: &str, bytes: &[u8]) -> Result<Array, String> {
    let width = match dtype {
        "UInt8" => 1,
        "UInt16" => 2,
        "UInt32" => 4,
        "Float64" => 8,
        other => return Err(format!("unsupported dtype `{other}`")),
    };
    if !bytes.len().is_multiple_of(width) {
        return Err(format!("{} bytes are not a whole number of {dtype} values", bytes.len()));
    }
    Ok(match dtype {
        "UInt8" => Array::U8(bytes.to_vec()),
        "UInt16" => Array::U16(bytes.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect()),
        "UInt32" => Array::U32(bytes.chunks_exact(4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()),
        _ => Array::F64(
            bytes
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
                .collect(),
        ),
    })
}

/// Writes a recording.
pub struct Writer {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    path: PathBuf,
    channels: HashMap<String, u16>,
    sequence: u32,
}

impl Writer {
    /// Creates `path`, attaching `dataflow` (name, bytes and its time, ns) if given.
    pub fn create(path: &Path, dataflow: Option<(&str, Vec<u8>, u64)>) -> Result<Self, InputError> {
        let file = File::create(path).map_err(|e| InputError::io(path, "cannot create", e))?;
        let options = mcap::WriteOptions::new().compression(Some(mcap::Compression::Zstd)).profile("garmentflow");
        let mcap_err = |e: mcap::McapError| InputError::io(path, "cannot write MCAP", e);
        let mut writer = options.create(BufWriter::new(file)).map_err(mcap_err)?;
        if let Some((name, data, time)) = dataflow {
            writer
                .attach(&mcap::Attachment {
                    log_time: time,
                    create_time: time,
                    name: name.into(),
                    media_type: "application/yaml".into(),
                    data: data.into(),
                })
                .map_err(mcap_err)?;
        }
        Ok(Self { writer: Some(writer), path: path.to_path_buf(), channels: HashMap::new(), sequence: 0 })
    }

    /// Writes one message: its metadata as JSON and its values.
    pub fn write(
        &mut self,
        topic: &str,
        log_time: u64,
        metadata_json: &[u8],
        values: Values<'_>,
    ) -> Result<(), InputError> {
        let path = &self.path;
        let mcap_err = |e: mcap::McapError| InputError::io(path, "cannot write MCAP", e);
        let writer = self.writer.as_mut().ok_or_else(|| InputError::new(path, "recording already finished"))?;
        let len = u32::try_from(metadata_json.len())
            .map_err(|_| InputError::new(path, format!("{topic}: metadata of {} bytes", metadata_json.len())))?;
        let channel = match self.channels.get(topic) {
            Some(&c) => c,
            None => {
                let meta = [("dtype".to_string(), values.dtype().to_string())].into_iter().collect();
                let c = writer.add_channel(0, topic, ENCODING, &meta).map_err(mcap_err)?;
                self.channels.insert(topic.to_string(), c);
                c
            }
        };
        let mut data = Vec::with_capacity(4 + metadata_json.len() + values.byte_len());
        data.extend(len.to_le_bytes());
        data.extend_from_slice(metadata_json);
        values.append_le(&mut data);
        self.sequence += 1;
        let header = MessageHeader { channel_id: channel, sequence: self.sequence, log_time, publish_time: log_time };
        writer.write_to_known_channel(&header, &data).map_err(mcap_err)?;
        Ok(())
    }

    /// Finishes the file (summary and index); also done on drop.
    pub fn finish(&mut self) -> Result<(), InputError> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| InputError::io(&self.path, "cannot finish MCAP", e))?;
        }
        Ok(())
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        if let Err(e) = self.finish() {
            eprintln!("warning: {e}");
        }
    }
}

/// Reads a recording's bytes, refusing files over [`MAX_RECORDING_BYTES`] before reading them.
pub fn read_file(path: &Path) -> Result<Vec<u8>, InputError> {
    let file = File::open(path).map_err(|e| InputError::io(path, "cannot read", e))?;
    let mut bytes = Vec::new();
    file.take(MAX_RECORDING_BYTES + 1).read_to_end(&mut bytes).map_err(|e| InputError::io(path, "cannot read", e))?;
    if bytes.len() as u64 > MAX_RECORDING_BYTES {
        return Err(InputError::new(path, format!("larger than {} GiB: not a recording", MAX_RECORDING_BYTES >> 30)));
    }
    Ok(bytes)
}

/// The most message bytes a recording may decode to: the reader holds every message in memory,
/// and compressed chunks can claim far more than the file holds. 1 GiB is about 550 frames of
/// depth and RGB at 640 × 480; a longer recording is refused (record it in parts).
pub const MAX_DECODED_BYTES: usize = 1 << 30;

/// The largest single record read, bytes (a 640 × 480 RGB frame is 0.9 MB, a 4K one 25 MB).
/// A record inside a compressed chunk can be larger than the whole file, so the file's size is
/// no bound; this is.
pub const MAX_RECORD_BYTES: usize = 256 << 20;

/// Walks every record of an MCAP file (with `unpack_chunks`, the records inside its chunks in
/// place of the chunks), calling `f` on each. Unlike the mcap
/// crate's own iterators, every record's claimed length is checked against
/// [`MAX_RECORD_BYTES`] before a byte is reserved for it (its `MessageStream` reserves a nested
/// record's claimed length, up to 2^64, and aborts), and the decoded total against
/// [`MAX_DECODED_BYTES`].
fn each_record(
    bytes: &[u8],
    path: &Path,
    unpack_chunks: bool,
    mut f: impl FnMut(mcap::records::Record<'_>) -> Result<(), InputError>,
) -> Result<(), InputError> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(InputError::new(path, "not an MCAP file (no MCAP magic at its start)"));
    }
    if !uncompressed_chunks_hold_their_records(bytes) {
        return Err(InputError::new(path, "corrupt MCAP: a chunk's record runs past the chunk"));
    }
    let corrupt = |e: mcap::McapError| InputError::io(path, "corrupt MCAP", e);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(MAX_RECORD_BYTES).with_emit_chunks(!unpack_chunks),
    );
    let (mut rest, mut decoded) = (bytes, 0usize);
    while let Some(event) = reader.next_event() {
        match event.map_err(corrupt)? {
            // The file ends before the reader is done and without the closing magic a finished
            // recording ends with: the recorder was killed mid-write. garmentflow's chunks are
            // compressed, so each is handed on only once it is all there: what came before is
            // the recording's complete chunks. A finished file that runs short (a length
            // field past its end) is corrupt, not cut, and stays an error.
            LinearReadEvent::ReadRequest(_) if rest.is_empty() && !bytes.ends_with(mcap::MAGIC) => return Ok(()),
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
            }
            LinearReadEvent::Record { data, opcode } => {
                decoded += data.len();
                if decoded > MAX_DECODED_BYTES {
                    return Err(InputError::new(
                        path,
                        format!("decodes to more than {} MiB: record it in parts", MAX_DECODED_BYTES >> 20),
                    ));
                }
                if opcode == mcap::records::op::ATTACHMENT && !attachment_holds_its_crc(data) {
                    return Err(InputError::new(path, "corrupt MCAP: an attachment record ends before its CRC"));
                }
                f(mcap::parse_record(opcode, data).map_err(corrupt)?)?;
            }
        }
    }
    Ok(())
}

/// Whether an attachment record's body (log and create time, name, media type, data length)
/// leaves room for its 4-byte CRC: the mcap crate slices up to it before checking, and panics
/// when it does not (found by the fuzz target).
fn attachment_holds_its_crc(body: &[u8]) -> bool {
    let string_end = |at: usize| -> Option<usize> {
        let len = u32::from_le_bytes(body.get(at..at.checked_add(4)?)?.try_into().ok()?);
        at.checked_add(4)?.checked_add(len as usize)
    };
    let header_end = string_end(16).and_then(string_end).and_then(|at| at.checked_add(8));
    header_end.and_then(|end| end.checked_add(4)).is_some_and(|need| body.len() >= need)
}

/// Whether every uncompressed chunk of an MCAP file holds its records whole: the mcap crate
/// subtracts a record's length from what is left of its chunk without checking (an overflow:
/// a panic in debug builds, garbage in release; found by the fuzz target). Compressed chunks are
/// checked by the reader as it decompresses them.
fn uncompressed_chunks_hold_their_records(bytes: &[u8]) -> bool {
    let u64_at = |b: &[u8], at: usize| -> Option<u64> { Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?)) };
    let mut at = mcap::MAGIC.len();
    while let (Some(&opcode), Some(len)) = (bytes.get(at), u64_at(bytes, at + 1)) {
        // A record running past the file is cut at its end: the reader streams a chunk's
        // records before it has the whole chunk, so those it reaches are checked too.
        let rest = bytes.get(at + 9..).unwrap_or_default();
        let body = &rest[..usize::try_from(len).map_or(rest.len(), |len| len.min(rest.len()))];
        let start = at + 9;
        at += 9 + body.len();
        if opcode != mcap::records::op::CHUNK {
            continue;
        }
        // Start and end time, uncompressed size and CRC (28 bytes), compression, records.
        let Some(compression) = body.get(28..32).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize) else {
            continue;
        };
        let Some(records_len) = 32usize.checked_add(compression).and_then(|c| u64_at(body, c)) else { continue };
        if compression != 0 {
            continue;
        }
        // The reader takes each record it holds whole off what the chunk claims is left, reading
        // on past the chunk's own end into the file if a record says so.
        let records = bytes.get(start + 40..).unwrap_or_default();
        let (mut left, mut pos) = (records_len, 0usize);
        while let Some(len) = u64_at(records, pos + 1).filter(|_| left > 0) {
            let size = len.saturating_add(9);
            if (pos as u64).saturating_add(size) > records.len() as u64 {
                break; // not all in the file: the reader reports the end of the file
            }
            if size > left {
                return false;
            }
            (left, pos) = (left - size, pos + size as usize);
        }
    }
    true
}

/// Every garmentflow message of a recording's `bytes` (read from `path`), in log-time order;
/// other channels are skipped.
pub fn read_messages(bytes: &[u8], path: &Path) -> Result<Vec<Message>, InputError> {
    use mcap::records::Record;
    // Channel id → (topic, dtype) for the channels of garmentflow's encoding.
    let mut channels: HashMap<u16, Option<(String, String)>> = HashMap::new();
    let mut out = Vec::new();
    each_record(bytes, path, true, |record| {
        match record {
            Record::Channel(c) => {
                let ours = (c.message_encoding == ENCODING)
                    .then(|| (c.topic.clone(), c.metadata.get("dtype").cloned().unwrap_or_default()));
                channels.insert(c.id, ours);
            }
            Record::Message { header, data } => {
                let Some(channel) = channels.get(&header.channel_id) else {
                    return Err(InputError::new(
                        path,
                        format!("message {} is on channel {}, never declared", header.sequence, header.channel_id),
                    ));
                };
                let Some((topic, dtype)) = channel else { return Ok(()) };
                let truncated =
                    || InputError::new(path, format!("message {} on {topic} is truncated", header.sequence));
                let head: [u8; 4] = data.get(..4).and_then(|h| h.try_into().ok()).ok_or_else(truncated)?;
                let len = u32::from_le_bytes(head) as usize;
                let json = data.get(4..).and_then(|rest| rest.get(..len)).ok_or_else(truncated)?;
                let values = decode_values(dtype, &data[4 + len..])
                    .map_err(|e| InputError::new(path, format!("{topic}: {e}")))?;
                out.push(Message {
                    topic: topic.clone(),
                    log_time: header.log_time,
                    metadata_json: json.to_vec(),
                    values,
                });
            }
            _ => {}
        }
        Ok(())
    })?;
    out.sort_by_key(|r| r.log_time); // stable: equal times keep file order
    Ok(out)
}

/// The attachment called `name` in a recording's `bytes` (the recorder attaches `dataflow.yml`).
pub fn read_attachment(bytes: &[u8], path: &Path, name: &str) -> Result<Option<Vec<u8>>, InputError> {
    // Attachments lie outside chunks: those are passed over, not decompressed.
    let mut found = None;
    each_record(bytes, path, false, |record| {
        if let mcap::records::Record::Attachment { header, data, .. } = record {
            if found.is_none() && header.name == name {
                found = Some(data.into_owned());
            }
        }
        Ok(())
    })?;
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_recording_cut_short_by_a_crash_reads_up_to_its_last_complete_chunk() {
        let path = std::env::temp_dir().join(format!("gf-recording-cut-{}.mcap", std::process::id()));
        // Frames that do not compress (a noisy depth image does not, much): each fills a chunk.
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let frames: Vec<Vec<u16>> = (0..8)
            .map(|_| {
                (0..640 * 480)
                    .map(|_| {
                        state ^= state << 13;
                        state ^= state >> 7;
                        state ^= state << 17;
                        state as u16
                    })
                    .collect()
            })
            .collect();
        {
            let mut w = Writer::create(&path, None).unwrap();
            for (k, f) in frames.iter().enumerate() {
                w.write("camera/depth", k as u64, b"{}", Values::U16(f)).unwrap();
            }
        }
        let whole = read_file(&path).unwrap();
        // A finished file whose footer claims more than there is: corrupt, not cut short.
        let mut short = whole[..whole.len() / 2].to_vec();
        short.extend_from_slice(mcap::MAGIC);
        assert!(read_messages(&short, &path).is_err(), "a corrupt finished file read as a short one");
        // As a kill -9 leaves it: the file stops somewhere in the middle, no summary, no footer.
        let cut = &whole[..whole.len() * 6 / 10];
        let back = read_messages(cut, &path).unwrap();
        assert!(!back.is_empty() && back.len() < frames.len(), "{} of {} frames", back.len(), frames.len());
        for (k, m) in back.iter().enumerate() {
            assert_eq!((m.log_time, &m.values), (k as u64, &Array::U16(frames[k].clone())), "frame {k} is whole");
        }
        std::fs::remove_file(path).ok();
    }

    #[test]
    fn messages_round_trip_and_bad_bytes_are_named() {
        let path = std::env::temp_dir().join(format!("gf-recording-{}.mcap", std::process::id()));
        let depth = [0u16, 1, 700, 65535];
        let pose = [0.1, -0.2, 0.3, 0.0, 0.0, 0.0, 1.0];
        {
            let mut w = Writer::create(&path, Some(("dataflow.yml", b"nodes: []\n".to_vec(), 1))).unwrap();
            w.write("camera/depth", 10, br#"{"frame_id":"f1"}"#, Values::U16(&depth)).unwrap();
            w.write("pose/grasp_pose", 5, b"{}", Values::F64(&pose)).unwrap();
        }
        let bytes = read_file(&path).unwrap();
        let back = read_messages(&bytes, &path).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(
            (back[0].topic.as_str(), back[0].log_time, &back[0].values),
            ("pose/grasp_pose", 5, &Array::F64(pose.to_vec()))
        );
        assert_eq!(back[1].metadata_json, br#"{"frame_id":"f1"}"#);
        assert_eq!(back[1].values, Array::U16(depth.to_vec()));
        assert_eq!(read_attachment(&bytes, &path, "dataflow.yml").unwrap().as_deref(), Some(&b"nodes: []\n"[..]));

        let e = read_messages(b"not mcap", &path).unwrap_err().to_string();
        assert!(e.contains(&path.display().to_string()) && e.contains("not an MCAP file"), "{e}");
        // A frame compresses to far less than itself: a record larger than the whole file reads.
        let frame = vec![700u16; 640 * 480];
        {
            let mut w = Writer::create(&path, None).unwrap();
            w.write("camera/depth", 1, b"{}", Values::U16(&frame)).unwrap();
        }
        let bytes = read_file(&path).unwrap();
        assert!(bytes.len() < frame.len(), "{} bytes", bytes.len());
        assert_eq!(read_messages(&bytes, &path).unwrap()[0].values, Array::U16(frame));
        // Cut anywhere, the file is refused with its name, never a panic.
        for cut in (0..bytes.len()).step_by(7) {
            if let Err(e) = read_messages(&bytes[..cut], &path) {
                assert!(e.to_string().contains("gf-recording-"), "{e}");
            }
        }
        std::fs::remove_file(path).ok();
    }

    /// Found by the `recording` fuzz target: an attachment header whose name claims 3 GB in a
    /// 1 KB file. The mcap crate reserves the claimed length (address space only) and then
    /// finds the bytes missing; the file is refused with its name.
    /// Reading the regression file `name` (messages, then the attachment): each refusal's text.
    fn refusals(name: &str) -> [String; 2] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name);
        let bytes = read_file(&path).unwrap();
        [
            read_messages(&bytes, &path).unwrap_err().to_string(),
            read_attachment(&bytes, &path, "x").unwrap_err().to_string(),
        ]
    }

    #[test]
    fn a_string_claiming_gigabytes_is_refused() {
        for e in refusals("claims-a-3gb-string.mcap") {
            assert!(e.contains("claims-a-3gb-string.mcap: corrupt MCAP"), "{e}");
        }
    }

    /// Found by the `recording` fuzz target: a record inside a zstd chunk claiming some 10^17
    /// bytes. The mcap crate's `MessageStream` reserved that much and aborted the process; the
    /// reader here checks every record's length against its limit first.
    #[test]
    fn a_record_claiming_more_than_the_file_is_refused() {
        let [e, _] = refusals("claims-a-huge-record.mcap");
        assert!(e.contains("claims-a-huge-record.mcap: corrupt MCAP"), "{e}");
    }

    /// Found by the `recording` fuzz target: an attachment record that ends inside its header's
    /// data length, which made the mcap crate panic on a slice.
    #[test]
    fn an_attachment_without_room_for_its_crc_is_refused() {
        for e in refusals("attachment-without-crc.mcap") {
            assert!(e.contains("attachment-without-crc.mcap: corrupt MCAP"), "{e}");
        }
        assert!(attachment_holds_its_crc(&[0; 16 + 4 + 4 + 8 + 4]));
        assert!(!attachment_holds_its_crc(&[0; 16 + 4 + 4 + 8 + 3]));
        assert!(!attachment_holds_its_crc(&[0xff; 40]));
    }

    /// Found by the `recording` fuzz target: uncompressed chunks whose record claims more than
    /// the chunk holds (within the file, and running on past the chunk's end into the file),
    /// which overflowed a subtraction in the mcap crate (a panic in debug).
    #[test]
    fn a_record_running_past_its_chunk_is_refused() {
        for name in ["record-past-its-chunk.mcap", "record-past-its-chunk-end.mcap"] {
            for e in refusals(name) {
                assert!(e.contains(&format!("{name}: corrupt MCAP")), "{e}");
            }
        }
    }

    #[test]
    fn values_that_do_not_fill_their_type_are_refused() {
        assert_eq!(decode_values("UInt16", &[1, 0, 2, 0]).unwrap(), Array::U16(vec![1, 2]));
        assert!(decode_values("UInt16", &[1, 0, 2]).unwrap_err().contains("3 bytes are not a whole number"));
        assert!(decode_values("Int8", &[1]).unwrap_err().contains("unsupported dtype `Int8`"));
    }
}
