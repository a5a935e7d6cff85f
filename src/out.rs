//! What the commands print: standard output that never panics on a closed pipe or a full disk,
//! and names shown safely on a terminal.

use crate::load::UserError;

/// `println!` to standard output, but a failed write never panics and never stops the
/// command: `mmevo inspect g.ron --dot | head -1` or `> /dev/full` must not crash, and a command
/// whose printout nobody reads still does all it was asked (writes its trace, reports its
/// failed runs). The first failure is kept ([`stdout_write`]) and decides the exit code.
macro_rules! outln {
    ($($t:tt)*) => {
        $crate::out::stdout_write(|w| std::io::Write::write_fmt(w, format_args!("{}\n", format_args!($($t)*))))
    };
}

pub(crate) use outln;

/// `print!` to standard output, like [`outln!`].
macro_rules! out {
    ($($t:tt)*) => {
        $crate::out::stdout_write(|w| std::io::Write::write_fmt(w, format_args!($($t)*)))
    };
}

pub(crate) use out;

/// The first failed write to standard output, if any; once one failed, nothing more is
/// written.
static STDOUT_FAILED: std::sync::Mutex<Option<std::io::ErrorKind>> = std::sync::Mutex::new(None);

/// Writes to standard output unless an earlier write failed; keeps the first failure.
pub fn stdout_write(f: impl FnOnce(&mut std::io::StdoutLock<'_>) -> std::io::Result<()>) {
    let mut failed = STDOUT_FAILED.lock().unwrap_or_else(|e| e.into_inner());
    if failed.is_some() {
        return;
    }
    if let Err(e) = f(&mut std::io::stdout().lock()) {
        *failed = Some(e.kind());
    }
}

/// What a failed write to standard output makes of a command that otherwise succeeded: a
/// closed pipe (the reader had all it wanted, as with `| head`) is no failure; any other (a full
/// disk) is an error that says so.
pub fn stdout_outcome() -> Result<(), UserError> {
    let failed = *STDOUT_FAILED.lock().unwrap_or_else(|e| e.into_inner());
    match failed {
        None | Some(std::io::ErrorKind::BrokenPipe) => Ok(()),
        Some(kind) => Err(UserError(format!(
            "cannot write to standard output: {}",
            std::io::Error::from(kind)
        ))),
    }
}

/// A configuration's name as the terminal shows it: control characters (a line break, an
/// escape sequence) escaped, so a name cannot break a table or recolour the terminal; an empty
/// name shown as `(no name)`.
pub fn shown_name(name: &str) -> String {
    if name.is_empty() {
        "(no name)".to_string()
    } else if name.chars().any(char::is_control) {
        name.escape_default().collect()
    } else {
        name.to_string()
    }
}

/// Text for a Markdown table cell: its `|` escaped, line breaks (which would end the row) as
/// spaces.
pub fn md(text: &str) -> String {
    text.replace('|', "\\|").replace(['\r', '\n'], " ")
}

/// A progress bar of `len` steps in the commands' one style, drawn from `template` (an
/// `indicatif` template); hidden when `show` is false (`--quiet`, or output meant for a
/// program).
pub fn progress_bar(len: u64, template: &str, show: bool) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(len);
    pb.set_style(
        indicatif::ProgressStyle::with_template(template)
            .expect("a valid template")
            .progress_chars("=> "),
    );
    pb
}
