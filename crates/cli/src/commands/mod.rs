//! One module per subcommand.

pub mod cell;
pub mod config;
pub mod eval;
pub mod grasp;
pub mod label;
pub mod latency;
pub mod monitor;
pub mod node;
pub mod peer;
pub mod recording;
pub mod sim;
pub mod tree;

/// Whether two paths name one existing file (an output that would replace its own input).
pub fn same_file(a: &std::path::Path, b: &std::path::Path) -> bool {
    matches!((a.canonicalize(), b.canonicalize()), (Ok(a), Ok(b)) if a == b)
}

/// Creates the folder a file is about to be written in (none for a bare file name).
pub fn create_parent(file: &std::path::Path) -> Result<(), String> {
    match file.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display())),
        None => Ok(()),
    }
}
