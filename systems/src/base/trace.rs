//! Traces: the full state of an episode at the start of every step, what each monster sensed and
//! decided, and what happened. Written as JSON; what a replay viewer draws and an auditor checks.

use crate::base::components::StepEvents;
use crate::base::table::EpisodeRow;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OpponentFrame {
    pub x: f32,
    pub y: f32,
    pub heading: f32,
    pub hp: i32,
    pub knockback: u8,
    pub swing_phase: u8,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MonsterFrame {
    pub slot: u8,
    pub alive: bool,
    pub x: f32,
    pub y: f32,
    pub heading: f32,
    pub hp: i32,
    pub knockback: u8,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inputs: Option<Vec<f32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<Vec<f32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<u8>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceEvent {
    /// `bat_hit`, `contact_hit`, `monster_death`, `respawn` or `escape`.
    pub kind: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slot: Option<u8>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    pub t: u32,
    pub opponent: OpponentFrame,
    pub monsters: Vec<MonsterFrame>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<TraceEvent>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    pub task: String,
    pub level_speed: f32,
    pub seed: u64,
    pub steps_run: u32,
    pub end: String,
    pub frames: Vec<Frame>,
    pub objectives: serde_json::Map<String, serde_json::Value>,
}

/// The trace events of one step.
pub(crate) fn step_events(ev: &StepEvents) -> Vec<TraceEvent> {
    let mut out = Vec::new();
    let e = |kind: &str, slot: Option<u8>| TraceEvent {
        kind: kind.to_string(),
        slot,
    };
    for (s, &hit) in ev.bat_hit.iter().enumerate() {
        if hit {
            out.push(e("bat_hit", Some(s as u8)));
        }
    }
    if let Some(s) = ev.contact {
        out.push(e("contact_hit", Some(s)));
    }
    for (s, &d) in ev.deaths.iter().enumerate() {
        if d {
            out.push(e("monster_death", Some(s as u8)));
        }
    }
    if ev.respawn {
        out.push(e("respawn", None));
    }
    if ev.escape {
        out.push(e("escape", None));
    }
    out
}

/// A trace frame of a row's state, with no inputs, outputs or events yet.
pub(crate) fn state_frame(row: &EpisodeRow) -> Frame {
    let o = &row.opponent;
    Frame {
        t: row.steps_run,
        opponent: OpponentFrame {
            x: o.pos.x,
            y: o.pos.y,
            heading: o.heading,
            hp: o.hp,
            knockback: o.knockback,
            swing_phase: o.swing_phase,
        },
        monsters: row
            .monsters
            .iter()
            .enumerate()
            .map(|(s, m)| MonsterFrame {
                slot: s as u8,
                alive: m.alive,
                x: m.pos.x,
                y: m.pos.y,
                heading: m.heading,
                hp: m.hp,
                knockback: m.knockback,
                inputs: None,
                outputs: None,
                mode: None,
            })
            .collect(),
        events: Vec::new(),
    }
}
