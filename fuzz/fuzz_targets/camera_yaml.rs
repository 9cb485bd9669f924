//! The camera file (ROS camera_info YAML) as a loader reads it: any text is either accepted or
//! refused with an error naming the file.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| garmentflow_fuzz::config_text(
    data,
    "camera.yaml",
    garmentflow_types::CameraModel::from_yaml_str
));
