//! Files written whole or not at all: the bytes go to a temporary file beside the target, are
//! flushed to disk, and the temporary is renamed over the target. A writer killed at any moment
//! leaves the previous file as it was (and at most a stray `.<name>.partial-…` beside it, which no
//! reader opens); a reader never sees half a file.
//!
//! Streams that must survive a crash as far as they got (the MCAP recorder, the tree logs) are
//! not written this way: they append and their readers take what is complete.
//!
//! Nor is an output replaced unless the user asked: [`refuse_existing`] is each command's check,
//! before any work, that what it is about to write is not there yet (or that `--force` was given).

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::InputError;

/// A file being written: [`Write`] into it, then [`AtomicFile::commit`] puts it in place. Dropped
/// without a commit (an error on the way), it is removed and the target is untouched.
pub struct AtomicFile {
    target: PathBuf,
    partial: PathBuf,
    file: Option<std::io::BufWriter<File>>,
}

/// Distinguishes the temporaries of one process's concurrent writes to the same folder.
static NEXT: AtomicU64 = AtomicU64::new(0);

impl AtomicFile {
    /// Starts writing `target` (its folder must exist).
    pub fn create(target: &Path) -> Result<Self, InputError> {
        let name = target
            .file_name()
            .ok_or_else(|| InputError::new(target, "cannot write: not a file name"))?
            .to_string_lossy();
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let partial = target.with_file_name(format!(".{name}.partial-{}-{n}", std::process::id()));
        let file = File::create(&partial).map_err(|e| InputError::io(target, "cannot write", e))?;
        Ok(Self { target: target.to_path_buf(), partial, file: Some(std::io::BufWriter::new(file)) })
    }

    /// Flushes the bytes to disk and renames them over the target.
    pub fn commit(mut self) -> Result<(), InputError> {
        let file = self.file.take().expect("a file not yet committed");
        let fail = |e| {
            // The temporary goes with the failed write.
            let _ = std::fs::remove_file(&self.partial);
            InputError::io(&self.target, "cannot write", e)
        };
        let file = file.into_inner().map_err(|e| fail(e.into_error()))?;
        file.sync_all().map_err(fail)?;
        std::fs::rename(&self.partial, &self.target).map_err(fail)?;
        // The rename itself reaches the disk with the folder's own sync (best effort: not every
        // file system lets a folder be opened).
        if let Some(dir) = self.target.parent().filter(|d| !d.as_os_str().is_empty()) {
            if let Ok(d) = File::open(dir) {
                let _ = d.sync_all();
            }
        }
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file.as_mut().expect("a file not yet committed").write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.as_mut().expect("a file not yet committed").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

/// Writes `bytes` as the whole of `path`, atomically ([`AtomicFile`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), InputError> {
    let mut file = AtomicFile::create(path)?;
    file.write_all(bytes).map_err(|e| InputError::io(path, "cannot write", e))?;
    file.commit()
}

/// Refuses to write over outputs that are already there unless `force` (the commands' `--force`):
/// `paths` are what a command is about to write, each a file, or a folder that counts as taken
/// when anything is in it. Called before any work starts, so that a refused command has written
/// nothing; the error names the first output taken and counts the others.
pub fn refuse_existing<P: AsRef<Path>>(paths: impl IntoIterator<Item = P>, force: bool) -> Result<(), InputError> {
    if force {
        return Ok(());
    }
    let mut taken = paths.into_iter().filter(|p| is_taken(p.as_ref()));
    let Some(first) = taken.next() else { return Ok(()) };
    let first = first.as_ref();
    let what = if first.is_dir() { "already holds files" } else { "already exists" };
    let others = match taken.count() {
        0 => String::new(),
        n => format!(" (as do {n} more of the outputs)"),
    };
    Err(InputError::new(first, format!("{what}{others}: pass --force to replace, or choose another path")))
}

/// Whether `path` holds something: any file (a link too, dangling or not), or a folder with
/// anything in it (an unreadable folder counts as full: nothing in it is known to be safe to
/// replace).
fn is_taken(path: &Path) -> bool {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => std::fs::read_dir(path).map_or(true, |mut d| d.next().is_some()),
        Ok(_) => true,
        Err(_) => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("gf-atomic-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_committed_file_replaces_the_old_one_and_leaves_nothing_beside_it() {
        let dir = dir("commit");
        let path = dir.join("results.json");
        write_atomic(&path, b"old").unwrap();
        write_atomic(&path, b"new and longer").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new and longer");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "a temporary was left");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_write_that_never_commits_leaves_the_previous_file_intact() {
        let dir = dir("abandon");
        let path = dir.join("model.onnx");
        write_atomic(&path, b"the previous model").unwrap();
        {
            let mut file = AtomicFile::create(&path).unwrap();
            file.write_all(b"half of a new").unwrap();
            // Seen from outside while the write is under way: the old file, whole.
            assert_eq!(std::fs::read(&path).unwrap(), b"the previous model");
        }
        assert_eq!(std::fs::read(&path).unwrap(), b"the previous model");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "the abandoned temporary is removed");
        let e = write_atomic(&dir.join("missing/x.json"), b"x").unwrap_err().to_string();
        assert!(e.contains("missing/x.json") && e.contains("cannot write"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn an_output_already_there_is_refused_without_force_and_an_empty_folder_is_free() {
        let dir = dir("refuse");
        let file = dir.join("overlay.png");
        let folder = dir.join("dataset");
        std::fs::create_dir_all(&folder).unwrap();
        // Nothing there yet, and an empty folder: free.
        refuse_existing([&file, &folder], false).unwrap();
        std::fs::write(&file, b"x").unwrap();
        std::fs::write(folder.join("manifest.json"), b"{}").unwrap();
        let e = refuse_existing([&file, &folder], false).unwrap_err().to_string();
        assert!(e.contains("overlay.png") && e.contains("already exists") && e.contains("--force"), "{e}");
        assert!(e.contains("1 more"), "{e}");
        let e = refuse_existing([&folder], false).unwrap_err().to_string();
        assert!(e.contains("dataset") && e.contains("already holds files"), "{e}");
        refuse_existing([&file, &folder], true).unwrap();
        std::fs::remove_dir_all(dir).unwrap();
    }
}
