//! `mmevo replay`: pictures of behaviour. One episode of a genome (the same network in all four
//! slots) is played with a trace, then drawn:
//!
//! - `.html`: one self-contained page (the trace JSON embedded, plain JavaScript and a canvas, no
//!   network access) that plays the episode: the arena, every agent with its heading, the bat,
//!   health bars, hits and deaths marked, each monster coloured by the mode driving it,
//!   play/pause/step and a time slider. `?t=N` opens it at step N, `?play=1` plays at once and
//!   `&speed=max` as fast as the browser can; `window.mmevoDone` becomes true at the end.
//! - `.png` / `.svg`: every agent's trajectory in one image.
//! - `.gif`: an animation.

mod gif;
mod html;
mod source;
mod style;
mod trajectory;

pub use gif::{GifOptions, gif};
pub use html::{MAX_HTML_STEPS, html};
pub use source::{ReplaySource, load_trace, play, resolve};
pub use style::{MODE_COLOURS, SLOT_COLOURS, caption, objectives_text};
pub use trajectory::{Bounds, TrajectoryFigure};

use crate::figures::{Figure, encode_png};
use crate::load::{UserError, write_atomic};
use mmevo_systems::{BattleConfig, Task, Trace};
use std::path::{Path, PathBuf};

/// The output formats, by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Html,
    Png,
    Svg,
    Gif,
}

impl Format {
    pub fn of(path: &Path) -> Result<Format, UserError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "html" | "htm" => Ok(Format::Html),
            "png" => Ok(Format::Png),
            "svg" => Ok(Format::Svg),
            "gif" => Ok(Format::Gif),
            _ => Err(UserError(format!(
                "--out {}: the file name must end in .html, .png, .svg or .gif",
                path.display()
            ))),
        }
    }
}

/// Writes the trace as `out`'s format.
pub fn write(
    trace: &Trace,
    battle: &BattleConfig,
    label: &str,
    out: &Path,
) -> Result<Format, UserError> {
    let format = Format::of(out)?;
    if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| UserError::in_file(dir, format!("cannot create the folder: {e}")))?;
    }
    let bytes = match format {
        Format::Html => html(trace, battle, label).into_bytes(),
        Format::Svg => crate::figures::draw_svg(&TrajectoryFigure::new(trace, battle, label))
            .map_err(|e| UserError::in_file(out, format!("cannot draw: {e}")))?
            .into_bytes(),
        Format::Png => {
            let fig = TrajectoryFigure::new(trace, battle, label);
            let (w, h) = fig.size();
            let rgb = crate::figures::draw_rgb(&fig)
                .map_err(|e| UserError::in_file(out, format!("cannot draw: {e}")))?;
            encode_png(w, h, &rgb).map_err(|e| UserError::in_file(out, e))?
        }
        Format::Gif => gif(trace, battle, label, &GifOptions::default())
            .map_err(|e| UserError::in_file(out, format!("cannot draw: {e}")))?,
    };
    write_atomic(out, &bytes).map_err(|e| UserError::in_file(out, format!("cannot write: {e}")))?;
    Ok(format)
}

/// Resolves the arguments of `mmevo replay` and writes the picture; returns what was written.
pub fn replay(
    genome: Option<&Path>,
    run: Option<&Path>,
    objective: Option<&str>,
    task: Option<Task>,
    level: f32,
    seed: u64,
    out: &Path,
) -> Result<(PathBuf, Format, Trace), UserError> {
    let format = Format::of(out)?;
    let src = resolve(genome, run, objective)?;
    if format == Format::Html && src.battle.steps > MAX_HTML_STEPS {
        return Err(UserError(format!(
            "--out {}: an episode of battle.steps = {} steps is too long for the HTML player \
             (at most {MAX_HTML_STEPS} steps, a page of about 30 MB: every frame is in the \
             page); draw it as .png or .svg (trajectories) or .gif (an animation of 300 frames)",
            out.display(),
            src.battle.steps
        )));
    }
    let trace = play(&src, task.unwrap_or(src.task), level, seed)?;
    let format = write(&trace, &src.battle, &src.label, out)?;
    Ok((out.to_path_buf(), format, trace))
}
