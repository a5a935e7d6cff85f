//! The HTML player: one self-contained page with the trace embedded, played by plain
//! JavaScript on a canvas.

use super::style::*;
use mmevo_systems::{BattleConfig, Trace};

pub(crate) fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// JSON safe inside a `<script>` element: `<` only occurs in strings, where `\u003c` means it.
pub(crate) fn script_json(v: &impl serde::Serialize) -> String {
    serde_json::to_string(v)
        .expect("a trace serialises")
        .replace('<', "\\u003c")
}

pub(crate) const VIEWER: &str = include_str!("viewer.html");

/// Longest episode the HTML player is made for: it holds every frame (about 1.5 KB each).
pub const MAX_HTML_STEPS: u32 = 20_000;

/// The self-contained HTML viewer of a trace.
pub fn html(trace: &Trace, battle: &BattleConfig, label: &str) -> String {
    let world = serde_json::json!({
        "label": label,
        "caption": caption(trace, label),
        "radius": battle.radius,
        "bat_length": battle.bat_length,
        "swing_phases": battle.swing_phases,
        "bat_angles": (0..battle.swing_phases.min(256)).map(|k| battle.bat_angle(k as u8)).collect::<Vec<f32>>(),
        "ray_length": battle.ray_length,
        "health": battle.health,
        "sensors": crate::inspect::SENSOR_NAMES.to_vec(),
        "slot_colours": SLOT_COLOURS.iter().map(|c| format!("rgb({},{},{})", c.0, c.1, c.2)).collect::<Vec<_>>(),
        "mode_colours": MODE_COLOURS.iter().map(|c| format!("rgb({},{},{})", c.0, c.1, c.2)).collect::<Vec<_>>(),
    });
    VIEWER
        .replace("{{TITLE}}", &html_escape(&format!("mmevo replay: {label}")))
        .replace("{{WORLD_JSON}}", &script_json(&world))
        .replace("{{TRACE_JSON}}", &script_json(trace))
}
