//! The behaviour-tree loader (BehaviorTree.CPP v4 XML) with the cell's leaves: any text is built
//! into a tree or refused with an error naming the file, within the depth and size limits.
#![no_main]

use garmentflow_behaviors::Tree;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = std::path::Path::new("fuzzed.xml");
    if let Err(e) = Tree::from_xml(text, path, &garmentflow_executive::registry()) {
        assert!(e.to_string().contains("fuzzed.xml"), "{e}");
    }
});
