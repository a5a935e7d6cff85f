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

/// Whether `path` names something, like [`Path::exists`]; but a symbolic link that cannot be
/// followed (a loop, or a link to nothing) is an error naming the path, not "missing", so a
/// damaged record is never taken for one not written yet.
pub fn present(path: &Path) -> Result<bool, UserError> {
    match std::fs::metadata(path) {
        Ok(_) => Ok(true),
        // (A path through a file, `afile/x`, names nothing either.)
        Err(e)
            if matches!(
                e.kind(),
                std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
            ) =>
        {
            match std::fs::symlink_metadata(path) {
                // A link whose target does not exist.
                Ok(m) if m.file_type().is_symlink() => Err(UserError::in_file(
                    path,
                    format!(
                        "cannot read: it is a symbolic link to {}, which does not exist",
                        std::fs::read_link(path)
                            .map_or_else(|_| "?".into(), |t| t.display().to_string())
                    ),
                )),
                _ => Ok(false),
            }
        }
        Err(e) => Err(UserError::in_file(path, format!("cannot read: {e}"))),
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
            // `?` marks a place serde could not name (a tuple-like node): it is left out.
            let field = e.path().to_string().replace(".?", "");
            let spanned = de.span_error(e.into_inner());
            // `.` is the root and `?` an unknown place: neither names a field.
            let parent = !(field == "." || field.is_empty() || field.starts_with('?'));
            let (line, col) = (spanned.position.line, spanned.position.col);
            // The parser stopped after a value it read in full (`8` of `8.0`, `fight` of
            // `fight x`) and wanted a comma: serde's path no longer names that field, so the
            // field is found in the text, written before the place the parser stopped.
            let stopped = match spanned.code {
                ron::Error::ExpectedComma => value_cut_short(text, line, col),
                _ => None,
            };
            let place = if parent {
                format!("field `{field}`: ")
            } else {
                String::new()
            };
            let message = match stopped {
                Some((key, read, rest)) => {
                    let name = if parent {
                        format!("{field}.{key}")
                    } else {
                        key
                    };
                    let whole = format!("{read}{rest}");
                    if rest.starts_with(['.', 'e', 'E']) && number_like(&whole) {
                        // `8.0` is like `8`, `1.5e1` like `15`; `2.5` is not whole: like `2`.
                        let like = whole
                            .parse::<f64>()
                            .ok()
                            .filter(|v| v.fract() == 0.0 && v.abs() < 1e30)
                            .map_or(read.clone(), |v| format!("{}", v as i128));
                        format!(
                            "field `{name}`: `{whole}` is written with a decimal point or an exponent; this field takes whole numbers, written without either (like `{like}`)"
                        )
                    } else {
                        format!("field `{name}`: expected a comma after `{read}`, found `{rest}`")
                    }
                }
                None if spanned.code == ron::Error::IntegerOutOfBounds => {
                    match number_before(text, line, col) {
                        Some(n) if n.starts_with('-') => format!(
                            "{place}`{n}` is out of range: this field takes no negative numbers"
                        ),
                        Some(n) => format!(
                            "{place}`{n}` is out of range: too large a whole number for this field"
                        ),
                        None => format!("{place}{}", spanned.code),
                    }
                }
                // A whole number written with an exponent (`1e3`): the parser stops at the `e`.
                None if matches!(
                    spanned.code,
                    ron::Error::InvalidIntegerDigit {
                        digit: 'e' | 'E',
                        base: 10
                    }
                ) =>
                {
                    match exponent_number_at(text, line, col) {
                        Some((written, whole)) => format!(
                            "{place}`{written}` is written with an exponent; this field takes whole numbers, written without one{}",
                            whole.map_or(String::new(), |w| format!(" (like `{w}`)"))
                        ),
                        None => format!("{place}{}", spanned.code),
                    }
                }
                // A variant with fields written bare (`z_scores` for `z_scores()`).
                None if parent && spanned.code == ron::Error::ExpectedStructLike => {
                    let name = field.rsplit('.').next().unwrap_or(&field);
                    format!(
                        "field `{field}`: expected `(` after `{name}`: this variant takes its fields in parentheses, `{name}(...)`; `{name}()` leaves every field that has a default to it"
                    )
                }
                None => format!("{place}{}", spanned.code),
            };
            return Err(UserError(format!(
                "{}:{line}:{col}: {message}",
                path.display()
            )));
        }
    };
    de.end().map_err(|e| at(de.span_error(e)))?;
    Ok(value)
}

/// Where the parser stopped at `line:col` (1-based, in characters) in the middle of a value
/// written after `key:` on the same line: the key, what the parser read of the value, and what
/// follows up to the next `,`, `)`, `]` or space. `None` when the text before the stop is not
/// `key: value`.
fn value_cut_short(text: &str, line: usize, col: usize) -> Option<(String, String, String)> {
    let (before, after) = split_line_at(text, line, col)?;
    let colon = before.rfind(':')?;
    let read = before[colon + 1..].trim();
    // Only a plain value: not the end of a list or structure, a string, or a comment.
    if read.is_empty() || read.contains([',', '(', ')', '[', ']', '"', '\'', '/', '*']) {
        return None;
    }
    let key = trailing_word(before[..colon].trim_end(), |c| c == '_');
    if key.is_empty() || key.starts_with(|c: char| c.is_ascii_digit()) {
        return None;
    }
    let rest_end = after
        .find(|c: char| c == ',' || c == ')' || c == ']' || c.is_whitespace())
        .unwrap_or(after.len());
    Some((
        key.to_string(),
        read.to_string(),
        after[..rest_end].to_string(),
    ))
}

/// The number written just before `line:col` (1-based, in characters), where the parser
/// stopped after reading it.
fn number_before(text: &str, line: usize, col: usize) -> Option<String> {
    let (before, _) = split_line_at(text, line, col)?;
    let n = trailing_word(before.trim_end(), |c| matches!(c, '-' | '+' | '_'));
    n.starts_with(|c: char| c.is_ascii_digit() || c == '-' || c == '+')
        .then(|| n.to_string())
}

/// The number written around `line:col`, where the parser met the `e` of an exponent in a
/// whole-number field, and its value as a whole number when it is one (`1e3`: `1000`).
fn exponent_number_at(text: &str, line: usize, col: usize) -> Option<(String, Option<i128>)> {
    let (before, after) = split_line_at(text, line, col)?;
    let head = trailing_word(before, |c| matches!(c, '-' | '+' | '_' | '.'));
    let tail_len = after
        .char_indices()
        .find(|&(i, c)| {
            !(c.is_ascii_alphanumeric() || c == '.' || ((c == '-' || c == '+') && i == 1))
        })
        .map_or(after.len(), |(i, _)| i);
    let written = format!("{head}{}", &after[..tail_len]);
    let value: f64 = written.replace('_', "").parse().ok()?;
    let whole = (value.fract() == 0.0 && value.abs() < 1e30).then_some(value as i128);
    Some((written, whole))
}

/// Line `line` of `text` cut at column `col` (both 1-based, columns in characters, as the
/// parser counts them): the text before and from there.
fn split_line_at(text: &str, line: usize, col: usize) -> Option<(&str, &str)> {
    let row = text.lines().nth(line.checked_sub(1)?)?;
    let at = row
        .char_indices()
        .nth(col.checked_sub(1)?)
        .map_or(row.len(), |(i, _)| i);
    Some(row.split_at(at))
}

/// The run of ASCII letters and digits (and characters `also` takes) that ends `s`.
fn trailing_word(s: &str, also: impl Fn(char) -> bool) -> &str {
    let start = s
        .char_indices()
        .rev()
        .find(|&(_, c)| !(c.is_ascii_alphanumeric() || also(c)))
        .map_or(0, |(i, c)| i + c.len_utf8());
    &s[start..]
}

/// Whether `s` reads as a number (`8.0`, `-1e3`, `.5`).
fn number_like(s: &str) -> bool {
    s.parse::<f64>().is_ok()
}

/// Reads and parses a RON file.
pub fn load_ron<T: DeserializeOwned>(path: &Path) -> Result<T, UserError> {
    parse_ron(path, &read_text(path)?)
}

/// Writes a file atomically: a temporary file beside it, then a rename. What the path names is
/// kept: a symbolic link is followed (the file it points at is replaced, not the link), a device
/// (`/dev/null`, a terminal) or a named pipe is written through, and a folder is refused.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::{Error, ErrorKind, Write};
    let link = std::fs::symlink_metadata(path)
        .map(|m| m.file_type().is_symlink())
        .unwrap_or(false);
    // The process's own standard output or error, by name: written to the stream itself (a
    // file the shell redirected it to keeps what was written before and after, in order).
    let name = path.to_string_lossy();
    if matches!(&*name, "/dev/stdout" | "/dev/fd/1" | "/proc/self/fd/1") {
        let mut out = std::io::stdout().lock();
        return out.write_all(bytes).and_then(|_| out.flush());
    }
    if matches!(&*name, "/dev/stderr" | "/dev/fd/2" | "/proc/self/fd/2") {
        return std::io::stderr().lock().write_all(bytes);
    }
    // Other names under /dev and /proc name devices and open files: written through, never
    // replaced.
    let system = path.starts_with("/dev") || path.starts_with("/proc");
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => Err(Error::new(
            ErrorKind::IsADirectory,
            "is a folder, not a file",
        )),
        Ok(m) if !m.is_file() || system => write_through(path, bytes),
        Ok(_) if link => replace_file(&std::fs::canonicalize(path)?, bytes),
        // A link to nothing: the file it names is made (by opening through the link).
        Err(e) if link && e.kind() == ErrorKind::NotFound => write_through(path, bytes),
        _ => replace_file(path, bytes),
    }
}

/// Writes `bytes` into what `path` opens as: a device or a pipe (or the file a dangling link
/// names). A pipe that no process reads is refused rather than waited on.
fn write_through(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::{ErrorKind, Write};
    let mut opts = std::fs::OpenOptions::new();
    opts.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // Opening a pipe for writing waits for a reader; without blocking it fails at once.
        opts.custom_flags(libc::O_NONBLOCK);
    }
    let mut f = match opts.open(path) {
        #[cfg(unix)]
        Err(e) if e.raw_os_error() == Some(libc::ENXIO) => {
            use std::os::unix::fs::FileTypeExt;
            let fifo = std::fs::metadata(path).is_ok_and(|m| m.file_type().is_fifo());
            return Err(std::io::Error::other(if fifo {
                "is a named pipe that no process reads; start the reader first"
            } else {
                "cannot be opened for writing (a socket, or a device with nothing behind it)"
            }));
        }
        r => r?,
    };
    let mut rest = bytes;
    while !rest.is_empty() {
        match f.write(rest) {
            Ok(0) => return Err(ErrorKind::WriteZero.into()),
            Ok(n) => rest = &rest[n..],
            // A full pipe, written without blocking: wait for the reader.
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                std::thread::sleep(std::time::Duration::from_millis(1))
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    f.flush()
}

/// [`write_atomic`] of a regular file (or one not there yet).
fn replace_file(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        count: u32,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Outer {
        size: u32,
        inner: Inner,
    }

    fn err(text: &str) -> String {
        parse_ron::<Outer>(Path::new("c.ron"), text).unwrap_err().0
    }

    #[test]
    fn a_fraction_where_a_whole_number_belongs_names_the_field_and_the_value() {
        assert_eq!(
            err("(size: 8.0, inner: (count: 1))"),
            "c.ron:1:9: field `size`: `8.0` is written with a decimal point or an exponent; this \
             field takes whole numbers, written without either (like `8`)"
        );
        assert_eq!(
            err("(size: 8,\n inner: (count: 2.5))"),
            "c.ron:2:18: field `inner.count`: `2.5` is written with a decimal point or an \
             exponent; this field takes whole numbers, written without either (like `2`)"
        );
    }

    #[test]
    fn two_values_where_one_belongs_names_the_field_and_both_values() {
        assert_eq!(
            err("(size: 5 6, inner: (count: 1))"),
            "c.ron:1:10: field `size`: expected a comma after `5`, found `6`"
        );
    }

    #[test]
    fn a_missing_comma_between_fields_keeps_the_parser_s_message() {
        // Not a value cut short: the text before the stop ends a structure, or is a comment.
        for text in [
            "(size: 5, inner: (count: 1) (x))",
            "(size: 5 /* c: */ 9, inner: (count: 1))",
        ] {
            let e = err(text);
            assert!(e.starts_with("c.ron:1:"), "{e}");
            assert!(e.ends_with("Expected comma"), "{text}: {e}");
        }
    }

    #[test]
    fn text_with_wide_characters_before_the_stop_is_no_panic() {
        for text in [
            "(size: 5 /*\u{e9}x: */ 9, inner: (count: 1))",
            "(\u{85}size: 5 9, inner: (count: 1))",
            "(size:\u{85}-5, inner: (count: 1))",
            "(size: 1, inner: (count:\u{85}4294967296))",
        ] {
            let e = err(text);
            assert!(e.starts_with("c.ron:1:"), "{text}: {e}");
        }
    }

    #[test]
    fn a_whole_number_out_of_range_says_which_way() {
        assert_eq!(
            err("(size: -3, inner: (count: 1))"),
            "c.ron:1:10: field `size`: `-3` is out of range: this field takes no negative numbers"
        );
        assert_eq!(
            err("(size: 1, inner: (count: 4294967296))"),
            "c.ron:1:36: field `inner.count`: `4294967296` is out of range: too large a whole \
             number for this field"
        );
    }

    #[test]
    fn value_cut_short_reads_the_key_and_the_value_around_the_stop() {
        let text = "a: 1,\n  speed_x: 12.5,";
        assert_eq!(
            value_cut_short(text, 2, 14),
            Some(("speed_x".into(), "12".into(), ".5".into()))
        );
        assert_eq!(value_cut_short(text, 3, 1), None);
        assert_eq!(value_cut_short(text, 0, 1), None);
        assert_eq!(value_cut_short("[1, 2] 3", 1, 8), None);
    }
}
