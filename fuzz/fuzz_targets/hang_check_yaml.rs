//! The hang check's volume as a loader reads it: any text is either accepted or refused with an
//! error naming the file.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| garmentflow_fuzz::config_text(
    data,
    "hang_check.yaml",
    garmentflow_config::hang_check::hang_volume_from_yaml_str
));
