//! A dataflow file (dora's schema, as lockstep reads it) as a loader reads it: any text is either
//! accepted or refused with an error naming the file.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| garmentflow_fuzz::config_text(
    data,
    "../dataflow.sim.yml",
    garmentflow_config::dataflow::Dataflow::from_yaml_str
));
