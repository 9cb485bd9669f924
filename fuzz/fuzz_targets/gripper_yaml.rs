//! The gripper's connection settings as a loader reads it: any text is either accepted or refused
//! with an error naming the file.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| garmentflow_fuzz::config_text(
    data,
    "gripper.yaml",
    garmentflow_config::hardware::gripper_from_yaml_str
));
