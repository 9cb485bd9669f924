//! The executive's configuration as a loader reads it: any text is either accepted or refused with
//! an error naming the file.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| garmentflow_fuzz::config_text(
    data,
    "executive.yaml",
    garmentflow_executive::config::ExecutiveConfig::from_yaml_str
));
