//! PNG decoding and the three ways a PNG is used: a depth frame (16-bit grey), a mask (8-bit,
//! nonzero = region) and a depth frame decoded in place into a camera-sized buffer. Headers
//! claiming huge sizes are refused before allocation (libFuzzer's RSS limit catches the rest).
#![no_main]

use garmentflow_types::png_io::{decode_gray16_into, decode_png};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::path::Path::new("fuzzed.png");
    if let Ok(png) = decode_png(data) {
        let (w, h) = (png.width, png.height);
        match garmentflow_camera::depth_from_png(png.clone(), path) {
            Ok(depth) => assert_eq!(depth.data.len(), w as usize * h as usize),
            Err(e) => assert!(e.to_string().contains("fuzzed.png"), "{e}"),
        }
        if let Ok(mask) = garmentflow_segmenter::mask_from_png(png, path) {
            assert_eq!((mask.width, mask.height), (w, h));
        }
    }
    let mut frame = vec![0u16; 64 * 48];
    if let Err(e) = decode_gray16_into(data, path, 64, 48, &mut frame) {
        assert!(e.to_string().contains("fuzzed.png"), "{e}");
    }
});
