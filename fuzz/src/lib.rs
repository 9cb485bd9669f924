//! What the fuzz targets share: a configuration loader's promise, checked on any text.

use std::path::Path;

use garmentflow_types::InputError;

/// Feeds `data` (when it is UTF-8) to `parse` as the text of `file` in the repository's
/// `config/` folder (so the files it names resolve as they do there) and checks the loader's
/// promise: the text is accepted, or refused with an error that names the file — or, when the
/// problem is in a file it names (missing, malformed), that file.
pub fn config_text<T>(data: &[u8], file: &str, parse: impl Fn(&str, &Path) -> Result<T, InputError>) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config").join(file);
    if let Err(e) = parse(text, &path) {
        let dir = path.parent().expect("a file in config/");
        let named = e.path == path || e.path.starts_with(dir) || text.contains(&*e.path.to_string_lossy());
        assert!(named, "the error names neither the file nor one it names: {e}");
        assert!(e.to_string().starts_with(&*e.path.to_string_lossy()), "{e}");
    }
}
