//! Writes a small recording (three frames of a 4 × 3 camera, a pose, the dataflow attached): the
//! seed of the recording fuzz target, small enough for the fuzzer to mutate quickly.
use garmentflow_recording::{Values, Writer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).ok_or("usage: tiny_recording FILE")?;
    let mut w = Writer::create(std::path::Path::new(&path), Some(("dataflow.yml", b"nodes: []\n".to_vec(), 1)))?;
    for k in 0..3u16 {
        let meta = format!(r#"{{"frame_id":{{"String":"f{k}"}},"width":{{"Integer":4}},"height":{{"Integer":3}}}}"#);
        let depth: Vec<u16> = (0..12).map(|i| 700 + i + k).collect();
        w.write("camera/depth", 10 * u64::from(k), meta.as_bytes(), Values::U16(&depth))?;
        w.write(
            "segmenter/mask",
            10 * u64::from(k) + 1,
            meta.as_bytes(),
            Values::U8(&[0, 1, 1, 0, 0, 1, 1, 0, 0, 0, 0, 0]),
        )?;
    }
    w.write("pose/grasp_pose", 40, b"{}", Values::F64(&[0.4, -0.1, 0.05, 0.0, 0.0, 0.0, 1.0]))?;
    w.finish()?;
    Ok(())
}
