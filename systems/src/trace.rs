//! Traces: the full state of an episode at the start of every step, what each monster sensed and
//! decided, and what happened. Written as JSON; what a replay viewer draws and an auditor checks.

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
