//! The per-episode table: a compact view of every episode, rebuilt from the components at fixed
//! points of the step, so systems that need a whole episode (teammates, the opponent, contacts)
//! read one row instead of querying entity by entity.

use crate::components::StepEvents;
use crate::config::Task;
use bevy_ecs::prelude::*;
use glam::Vec2;

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// `T` steps were played.
    Time,
    /// Every monster died (Fight).
    AllDead,
    /// The prey escaped (Flight).
    Escape,
}

impl EndReason {
    pub fn name(self) -> &'static str {
        match self {
            EndReason::Time => "time",
            EndReason::AllDead => "all_dead",
            EndReason::Escape => "escape",
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MonsterView {
    pub pos: Vec2,
    pub heading: f32,
    pub alive: bool,
    pub hp: i32,
    pub knockback: u8,
    pub invulnerable: bool,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OpponentView {
    pub pos: Vec2,
    pub heading: f32,
    pub hp: i32,
    pub knockback: u8,
    pub invulnerable: bool,
    /// Fight only: the fighter carries a bat.
    pub has_bat: bool,
    pub swing_phase: u8,
    pub sweep: Option<(u8, u8)>,
}

/// One episode's row.
#[derive(Clone, Debug)]
pub struct EpisodeRow {
    pub task: Task,
    pub level_speed: f32,
    pub seed: u64,
    pub running: bool,
    pub steps_run: u32,
    pub end: Option<EndReason>,
    pub monsters: [MonsterView; 4],
    pub opponent: OpponentView,
    /// Events of the last completed step: the sensors' flags.
    pub events: StepEvents,
    pub damage_dealt: i32,
    /// The step in which each monster died, if it did.
    pub death_step: [Option<u32>; 4],
    pub monster_entities: [Entity; 4],
    pub opponent_entity: Entity,
    /// The entity carrying the team's senses and brains.
    pub team_entity: Entity,
    /// The actions the team's think stage chose this step, by slot (copied from its brain).
    pub actions: [crate::components::Action; 4],
}

impl EpisodeRow {
    /// A running episode's row at step 0 with these monsters and this opponent: no events yet,
    /// nothing dealt, no entities (for sensors and rules used outside a world, and tests).
    pub fn new(task: Task, monsters: [MonsterView; 4], opponent: OpponentView) -> EpisodeRow {
        EpisodeRow {
            task,
            level_speed: 1.0,
            seed: 0,
            running: true,
            steps_run: 0,
            end: None,
            monsters,
            opponent,
            events: StepEvents::default(),
            damage_dealt: 0,
            death_step: [None; 4],
            monster_entities: [Entity::PLACEHOLDER; 4],
            opponent_entity: Entity::PLACEHOLDER,
            team_entity: Entity::PLACEHOLDER,
            actions: Default::default(),
        }
    }
}

/// Every episode of the batch, indexed by [`EpisodeId`](crate::EpisodeId).
#[derive(Resource, Default)]
pub struct EpisodeTable {
    pub rows: Vec<EpisodeRow>,
}
