//! The episode row: one episode's whole state (its four monsters, its opponent and the bat, the
//! events of the step, what it has scored), one component on the episode's entity.
//!
//! Why one component and not an entity per agent: every stage of the step needs a whole
//! episode (teammates, the opponent, contacts), and with an entity per agent each stage loaded
//! each agent's components from a column of its own and each episode's row by index, out of
//! order once despawns have moved entities around. With the row as the component, every stage
//! is one query over one dense column, in order (see `docs/performance.md`, "The world step").

use crate::base::components::{Action, Body, Knockback, StepEvents};
use crate::base::config::Task;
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

/// One monster of an episode: its body, health and knockback. The stages update it in place:
/// at the start of a step it holds the start-of-step state the sensors read.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MonsterView {
    pub pos: Vec2,
    pub heading: f32,
    pub alive: bool,
    pub hp: i32,
    pub knockback: u8,
    pub invulnerable: bool,
}

/// The opponent of an episode, with the fighter's bat (`swing_phase`, `sweep`).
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

/// `body()` and `knockback()` for the views of agents.
macro_rules! agent_view {
    ($($view:ty),*) => {$(
        impl $view {
            /// Its position and heading.
            #[inline]
            pub fn body(&self) -> Body {
                Body {
                    pos: self.pos,
                    heading: self.heading,
                }
            }

            /// Its knockback counter, and whether it was knocked back at the start of this
            /// step.
            #[inline]
            pub fn knockback(&self) -> Knockback {
                Knockback {
                    counter: self.knockback,
                    invulnerable: self.invulnerable,
                }
            }
        }
    )*};
}
agent_view!(MonsterView, OpponentView);

/// One episode's row: the component that holds the episode's agents.
#[derive(Component, Clone, Debug)]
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
    /// Damage each monster has taken.
    pub damage_taken: [i32; 4],
    /// The opponent's top speed (u/step): its level speed times the monsters'.
    pub opponent_speed: f32,
    /// The opponent's action for this step (the decide stage's).
    pub opponent_action: Action,
    /// The episode's generator (the opponent's respawn headings).
    pub rng: rand_pcg::Pcg64Mcg,
}

impl EpisodeRow {
    /// A running episode's row at step 0 with these monsters and this opponent: no events yet,
    /// nothing dealt or taken, speed 1, seed 0 (for sensors and rules used outside a world,
    /// and tests).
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
            damage_taken: [0; 4],
            opponent_speed: 1.0,
            opponent_action: Action::default(),
            rng: rand::SeedableRng::seed_from_u64(0),
        }
    }
}
