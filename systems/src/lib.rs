//! mmevo's world: the Battle domain (Fight and Flight) as bevy_ecs components and systems,
//! batched so thousands of episodes play at once in one `World`. Knows nothing about evolution.
//!
//! Layers, each importing only the ones before it:
//! - [`base`]: the types every layer shares (an episode's row, agent values, configuration,
//!   geometry, the engine's elementary functions, traces, world resources);
//! - [`rules`]: the spec (`spec/battle.md`) in plain scalar Rust, one module a section, and the
//!   reference episode ([`rules::reference`]);
//! - [`fast`]: the same rules many agents or episodes at once, on vector lanes;
//! - `stages`: the step's ECS systems, choosing between a rule and its fast form;
//! - `world`: the schedule, building and running batches, cutting them into worlds.
//!
//! This file only names the crate's public surface.

// A system's `Query` types are its signature: the whole truth about what it reads and writes.
// Hiding them behind aliases would hide that, so the lint that asks for it is off.
#![allow(clippy::type_complexity)]

pub mod base;
pub mod fast;
pub mod rules;
mod stages;
mod world;

pub use base::components::*;
pub use base::config::{
    BattleConfig, FieldError, Goals, ObjectiveSpec, Task, check_int, check_level_speed,
    check_range, shown_f32,
};
pub use base::episode::{EpisodeOutcome, EpisodeSpec};
pub use base::resources::{Config, Parallel, init_threads};
pub use base::table::{EndReason, EpisodeRow, MonsterView, OpponentView};
pub use base::task as tasks;
pub use base::trace::{Frame, MonsterFrame, OpponentFrame, Trace, TraceEvent};
pub use base::{N_INPUTS, geometry, math};
pub use fast::arena::Networks;
pub use fast::opponents::{fighter_action_lanes, prey_action_lanes};
pub use fast::sense::{ExtraSensor, n_inputs, register_sensor};
pub use fast::think::{think_one, think_team};
pub use fast::wide::Vectors;
pub use fast::{act, lanes, wide};
pub use rules::bat::{advance_swing, bat_sweeps};
pub use rules::contact::{land_hits_on_monsters, strike_one, take_hit_one};
pub use rules::motion::{move_body, sanitize};
pub use rules::network::{
    Arbitration, CompiledMode, CompiledNetwork, DEFAULT_TEMPERATURE, LANES, Lane, LinkDesc,
    MAX_LINKS, MAX_MODES, MAX_NODES, MAX_WEIGHT, ModeDesc, NetCode, NetworkDesc, NodeDesc,
    NodeKind, NodeValues, check_sizes, random_network,
};
pub use rules::opponents::{fighter_action, nearest_monster, prey_action, turn_towards};
pub use rules::settle::{escaped, objectives};
pub use rules::start::{draw_heading, start_heading, start_pos};
pub use world::{
    Batch, BatchStats, MAX_WORLD_EPISODES, MIN_PARALLEL_EPISODES, align_cuts, batch_threads,
    run_batch, run_batch_in_worlds, run_batch_on, world_sizes,
};

pub use glam::Vec2;

/// The sensors under one name: their rules ([`rules::sensors`]) and their fast forms and
/// declarations ([`fast::sense`]).
pub mod sensors {
    pub use crate::fast::sense::*;
    pub use crate::rules::sensors::*;
}
