//! The one way a configuration file is read: at most [`MAX_CONFIG_BYTES`], parsed strictly into
//! a `#[serde(deny_unknown_fields)]` struct, with every error naming the file and the line.
//! Checks after parsing (a value out of range) use [`ConfigText::error`] to point at the key.

use std::io::Read;
use std::path::Path;

use serde::de::DeserializeOwned;

use crate::error::yaml_line_of;
use crate::InputError;

/// No configuration file of this project is more than a few kilobytes; anything larger than
/// this is refused before it is read into memory.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// A configuration file's text, kept to locate keys in errors found after parsing.
#[derive(Debug, Clone)]
pub struct ConfigText<'a> {
    /// The file it was read from.
    pub path: &'a Path,
    /// Its contents.
    pub text: String,
}

impl ConfigText<'_> {
    /// An error at the first line where `key:` appears (line 1 when it does not).
    pub fn error(&self, key: &str, message: impl Into<String>) -> InputError {
        InputError::at(self.path, yaml_line_of(&self.text, key), 1, message)
    }
}

/// Reads `path` (refusing files over [`MAX_CONFIG_BYTES`]) and parses it into `T`.
pub fn read_yaml<T: DeserializeOwned>(path: &Path) -> Result<(T, ConfigText<'_>), InputError> {
    parse_yaml_text(&read_text(path)?, path)
}

/// Parses `text` (read from `path`) into `T`, keeping the text to locate keys in later errors:
/// what every loader's `from_yaml_str` starts with (the fuzz targets call those directly).
pub fn parse_yaml_text<'p, T: DeserializeOwned>(text: &str, path: &'p Path) -> Result<(T, ConfigText<'p>), InputError> {
    let value = parse_yaml(text, path)?;
    Ok((value, ConfigText { path, text: text.to_string() }))
}

/// Parses `text` (read from `path`, at most [`MAX_CONFIG_BYTES`]) into `T`, the error naming
/// `path` and the line.
pub fn parse_yaml<T: DeserializeOwned>(text: &str, path: &Path) -> Result<T, InputError> {
    if text.len() as u64 > MAX_CONFIG_BYTES {
        return Err(too_large(path));
    }
    serde_yaml::from_str(text).map_err(|e| yaml_error(path, &e))
}

fn too_large(path: &Path) -> InputError {
    InputError::new(path, format!("larger than {} KiB: not a configuration file", MAX_CONFIG_BYTES >> 10))
}

/// Reads a UTF-8 text file of at most [`MAX_CONFIG_BYTES`].
pub fn read_text(path: &Path) -> Result<String, InputError> {
    let file = std::fs::File::open(path).map_err(|e| InputError::io(path, "cannot read file", e))?;
    let mut text = String::new();
    file.take(MAX_CONFIG_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| InputError::io(path, "cannot read file", e))?;
    if text.len() as u64 > MAX_CONFIG_BYTES {
        return Err(too_large(path));
    }
    Ok(text)
}

/// A serde_yaml error as an [`InputError`] at its line and column.
pub fn yaml_error(path: &Path, e: &serde_yaml::Error) -> InputError {
    let text = e.to_string();
    let message = text.split(" at line ").next().unwrap_or(&text).to_string();
    match e.location() {
        Some(loc) => InputError::at(path, loc.line(), loc.column(), message),
        None => InputError::new(path, message),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Deserialize, Debug)]
    #[serde(deny_unknown_fields)]
    struct Small {
        #[allow(dead_code)]
        a: u32,
    }

    #[test]
    fn unknown_keys_oversized_and_missing_files_name_the_file() {
        let dir = std::env::temp_dir().join(format!("gf-config-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.yaml");
        std::fs::write(&good, "a: 1\n").unwrap();
        let (_, text) = read_yaml::<Small>(&good).unwrap();
        assert_eq!(text.error("a", "too big").to_string(), format!("{}:1:1: too big", good.display()));

        let unknown = dir.join("unknown.yaml");
        std::fs::write(&unknown, "a: 1\nb: 2\n").unwrap();
        let e = read_yaml::<Small>(&unknown).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}:2:", unknown.display())) && e.contains("unknown field `b`"), "{e}");

        let huge = dir.join("huge.yaml");
        std::fs::write(&huge, "#".repeat(MAX_CONFIG_BYTES as usize + 10)).unwrap();
        let e = read_yaml::<Small>(&huge).unwrap_err().to_string();
        assert!(e.contains("huge.yaml") && e.contains("larger than 1024 KiB"), "{e}");

        let missing = dir.join("missing.yaml");
        let e = read_yaml::<Small>(&missing).unwrap_err();
        assert!(e.to_string().contains("missing.yaml: cannot read file"), "{e}");
        assert!(std::error::Error::source(&e).is_some(), "the I/O error is kept as the source");
        std::fs::remove_dir_all(dir).ok();
    }
}
