//! The gripper's line protocol as the driver reads it: `STATE <id> <width mm> <busy> <fault>`.
//! Any line is parsed into a finite width or refused, never a panic.
#![no_main]

use garmentflow_drivers::GripperReading;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    for line in text.lines() {
        if let Ok(r) = GripperReading::parse(line) {
            assert!(r.width.is_finite(), "{line}");
        }
    }
});
