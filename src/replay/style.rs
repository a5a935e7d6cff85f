//! What every replay picture shares: the colours of slots, modes and events, and the caption
//! that names an episode.

use mmevo_systems::Trace;
use plotters::prelude::*;

/// Colours of the four monster slots (outlines and trajectories).
pub const SLOT_COLOURS: [RGBColor; 4] = [
    RGBColor(0, 114, 178),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
];

/// Colours of output modes 0, 1, ... (monster fill).
pub const MODE_COLOURS: [RGBColor; 6] = [
    RGBColor(86, 180, 233),
    RGBColor(240, 100, 40),
    RGBColor(120, 200, 80),
    RGBColor(150, 90, 200),
    RGBColor(240, 210, 50),
    RGBColor(120, 120, 120),
];

pub(crate) const OPPONENT: RGBColor = RGBColor(60, 60, 60);
pub(crate) const BAT: RGBColor = RGBColor(150, 90, 30);
pub(crate) const HIT: RGBColor = RGBColor(220, 30, 30);
pub(crate) const CONTACT: RGBColor = RGBColor(255, 140, 0);
/// The rings around the moments a behaviour census marks.
pub(crate) const MARK: RGBColor = RGBColor(200, 0, 200);

pub(crate) fn slot_colour(s: usize) -> RGBColor {
    SLOT_COLOURS[s % 4]
}

pub(crate) fn mode_colour(m: usize) -> RGBColor {
    MODE_COLOURS[m % MODE_COLOURS.len()]
}

/// A trace's objectives as `name value, name value, ...`.
pub fn objectives_text(trace: &Trace) -> String {
    let objs: Vec<String> = trace
        .objectives
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    objs.join(", ")
}

/// A title line for a trace.
pub fn caption(trace: &Trace, label: &str) -> String {
    format!(
        "{label} | {} speed {} seed {} | {} steps, end {} | {}",
        trace.task,
        trace.level_speed,
        trace.seed,
        trace.steps_run,
        trace.end,
        objectives_text(trace)
    )
}
