//! The JSON sidecar of an exported model, for both formats: parsed and checked (input size within
//! its limits, depth range, threshold) or refused with an error naming the file.
#![no_main]

use garmentflow_segmenter::onnx::{ModelConfig, MAX_INPUT_CHANNELS, MAX_INPUT_SIDE, SEGMENTER_FORMAT};
use garmentflow_segmenter::point::POINT_FORMAT;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = std::path::Path::new("fuzzed.json");
    for format in [SEGMENTER_FORMAT, POINT_FORMAT] {
        match ModelConfig::from_json_str(text, path, format) {
            Ok(c) => assert!(
                c.input.height <= MAX_INPUT_SIDE
                    && c.input.width <= MAX_INPUT_SIDE
                    && c.input.channels <= MAX_INPUT_CHANNELS
            ),
            Err(e) => assert!(e.to_string().contains("fuzzed.json"), "{e}"),
        }
    }
});
