//! The MCAP recording reader (messages and attachments): any bytes are read or refused with an
//! error naming the file; chunk sizes a file claims do not become allocations.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::path::Path::new("fuzzed.mcap");
    match garmentflow_recording::read_messages(data, path) {
        Ok(messages) => assert!(messages.windows(2).all(|w| w[0].log_time <= w[1].log_time)),
        Err(e) => assert!(e.to_string().contains("fuzzed.mcap"), "{e}"),
    }
    if let Err(e) = garmentflow_recording::read_attachment(data, path, "dataflow.yml") {
        assert!(e.to_string().contains("fuzzed.mcap"), "{e}");
    }
});
