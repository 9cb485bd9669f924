//! The node table in `crates/nodes/README.md` is the nodes' declarations, as
//! `registry::markdown()` writes them: a node's ports or parameters cannot change without the
//! README. `GARMENTFLOW_BLESS=1 cargo test --workspace --test readme` rewrites it.

use std::path::Path;

use garmentflow_nodes::registry;

const BEGIN: &str = "<!-- nodes: generated from the declarations (registry::markdown) -->\n";
const END: &str = "<!-- end of nodes -->";

#[test]
fn the_readme_lists_the_nodes_as_they_are_declared() {
    let path =
        Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())).join("README.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let (Some(start), Some(end)) = (text.find(BEGIN), text.find(END)) else {
        panic!("{}: no `{}` … `{END}` section", path.display(), BEGIN.trim());
    };
    let generated = registry::markdown();
    if std::env::var_os("GARMENTFLOW_BLESS").is_some() {
        let new = format!("{}{BEGIN}{generated}{}", &text[..start], &text[end..]);
        std::fs::write(&path, new).unwrap();
        return;
    }
    assert!(
        text[start + BEGIN.len()..end] == generated,
        "{} is out of date with the node declarations: run GARMENTFLOW_BLESS=1 cargo test --workspace --test readme",
        path.display()
    );
}
