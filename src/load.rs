//! Reading users' files: every failure names the file, the line and what was wrong.

use mmevo_systems::FieldError;
use serde::de::DeserializeOwned;
use std::fmt;
use std::path::Path;

/// Largest file mmevo reads, so a hostile file cannot exhaust memory.
pub const MAX_FILE_BYTES: u64 = 256 * 1024 * 1024;

/// An error the user can fix: printed as is, exit code 2.
#[derive(Debug, Clone, PartialEq)]
pub struct UserError(pub String);

impl fmt::Display for UserError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UserError {}

impl UserError {
    pub fn in_file(path: &Path, err: impl fmt::Display) -> Self {
        UserError(format!("{}: {err}", path.display()))
    }
    pub fn field(path: &Path, err: &FieldError) -> Self {
        UserError(format!("{}: {err}", path.display()))
    }
}

/// Reads a file's bytes, refusing ones larger than [`MAX_FILE_BYTES`].
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, UserError> {
    let meta = std::fs::metadata(path)
        .map_err(|e| UserError::in_file(path, format!("cannot read: {e}")))?;
    // A pipe with no writer would block the read for ever, and a device may never end: only
    // regular files are read (a symbolic link counts as what it points to).
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a folder"
        } else {
            "not a regular file (a pipe, socket or device)"
        };
        return Err(UserError::in_file(
            path,
            format!("cannot read: {what}; give the path of a file"),
        ));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(UserError::in_file(
            path,
            format!(
                "file is {} bytes; at most {MAX_FILE_BYTES} are read",
                meta.len()
            ),
        ));
    }
    // The file may grow between the check above and the read: the read itself stops one byte
    // past the limit, so no input can fill the memory.
    let file = std::fs::File::open(path)
        .map_err(|e| UserError::in_file(path, format!("cannot read: {e}")))?;
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(
        &mut std::io::Read::take(file, MAX_FILE_BYTES + 1),
        &mut bytes,
    )
    .map_err(|e| UserError::in_file(path, format!("cannot read: {e}")))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(UserError::in_file(
            path,
            format!("more than {MAX_FILE_BYTES} bytes; at most {MAX_FILE_BYTES} are read"),
        ));
    }
    Ok(bytes)
}

/// Reads a text file, refusing ones that are too large or not UTF-8.
pub fn read_text(path: &Path) -> Result<String, UserError> {
    let bytes = read_bytes(path)?;
    String::from_utf8(bytes).map_err(|e| UserError::in_file(path, format!("not UTF-8 text: {e}")))
}

/// Parses RON text; errors carry `line:column` and the path of the field that was wrong.
pub fn parse_ron<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T, UserError> {
    let at = |e: ron::error::SpannedError| {
        UserError(format!(
            "{}:{}:{}: {}",
            path.display(),
            e.position.line,
            e.position.col,
            e.code
        ))
    };
    // A byte-order mark (some editors write one) is not part of the text.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let opts = ron::Options::default().with_recursion_limit(64);
    let mut de = ron::Deserializer::from_str_with_options(text, &opts).map_err(at)?;
    let value = match serde_path_to_error::deserialize(&mut de) {
        Ok(v) => v,
        Err(e) => {
            let field = e.path().to_string();
            let spanned = de.span_error(e.into_inner());
            // `.` is the root and `?` an unknown place: neither names a field.
            let where_ = if field == "." || field.is_empty() || field.starts_with('?') {
                String::new()
            } else {
                format!("field `{field}`: ")
            };
            return Err(UserError(format!(
                "{}:{}:{}: {where_}{}",
                path.display(),
                spanned.position.line,
                spanned.position.col,
                spanned.code
            )));
        }
    };
    de.end().map_err(|e| at(de.span_error(e)))?;
    Ok(value)
}

/// Reads and parses a RON file.
pub fn load_ron<T: DeserializeOwned>(path: &Path) -> Result<T, UserError> {
    parse_ron(path, &read_text(path)?)
}

/// Writes a file atomically: a temporary file beside it, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if written.is_err() {
        // A full disk, or a folder where the file should be: leave nothing behind.
        let _ = std::fs::remove_file(&tmp);
    }
    written
}
