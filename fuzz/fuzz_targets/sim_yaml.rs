//! The simulated cell's layout as a loader reads it: any text is either accepted or refused with an
//! error naming the file.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| garmentflow_fuzz::config_text(
    data,
    "sim.yaml",
    garmentflow_sim::world::CellLayout::from_yaml_str
));
