//! mmevo's world: the Battle domain (Fight and Flight) as bevy_ecs components and systems,
//! batched so thousands of episodes play at once in one `World`. Knows nothing about evolution.

// A system's `Query` types are its signature: the whole truth about what it reads and writes.
// Hiding them behind aliases would hide that, so the lint that asks for it is off.
#![allow(clippy::type_complexity)]

pub mod act;
mod brain;
mod combat;
mod components;
mod config;
pub mod geometry;
pub mod lanes;
pub mod math;
mod motion;
mod network;
mod opponents;
pub mod sensors;
mod table;
mod trace;
pub mod wide;
mod world;

pub use brain::{Networks, sanitize, think_one, think_team};
pub use combat::{bat_sweeps, draw_heading, start_heading, start_pos, strike_one, take_hit_one};
pub use components::*;
pub use config::{
    BattleConfig, FieldError, Goals, ObjectiveSpec, Task, check_int, check_level_speed,
    check_range, shown_f32,
};
pub use motion::move_body;
pub use network::{
    Arbitration, CompiledMode, CompiledNetwork, DEFAULT_TEMPERATURE, LANES, Lane, LinkDesc,
    MAX_LINKS, MAX_MODES, MAX_NODES, MAX_WEIGHT, ModeDesc, NetCode, NetworkDesc, NodeDesc,
    NodeKind, NodeValues, check_sizes, random_network,
};
pub use opponents::{
    advance_swing, fighter_action, fighter_action_lanes, nearest_monster, prey_action,
    prey_action_lanes, turn_towards,
};
pub use table::{EndReason, EpisodeRow, MonsterView, OpponentView};
pub use trace::{Frame, MonsterFrame, OpponentFrame, Trace, TraceEvent};
pub use world::{
    Batch, BatchStats, EpisodeOutcome, EpisodeSpec, MAX_WORLD_EPISODES, MIN_PARALLEL_EPISODES,
    align_cuts, batch_threads, escaped, objectives, run_batch, run_batch_in_worlds, run_batch_on,
    world_sizes,
};

pub use glam::Vec2;

use bevy_ecs::prelude::Resource;

/// Inputs per monster in the Battle tasks.
pub const N_INPUTS: usize = 38;

/// The task configuration, as a world resource.
#[derive(Resource, Clone)]
pub struct Config(pub BattleConfig);

/// Whether systems iterate in parallel (on the compute task pool) or on one thread.
#[derive(Resource, Clone, Copy)]
pub struct Parallel(pub bool);

/// The vector path the world's kernels run on ([`wide::Path`]): the widest this processor has
/// unless the batch asks for another ([`Batch::on_path`]). Every path gives the same bits
/// (tested on whole batches), so this is only a matter of speed.
#[derive(Resource, Clone, Copy, Debug, PartialEq, Eq)]
pub struct Vectors(pub wide::Path);

/// Iterates a query mutably, in parallel when the batch is parallel. The closure must be `Fn`:
/// each item is computed from its own components and shared read-only data only, so the result
/// does not depend on the thread count.
#[macro_export]
#[doc(hidden)]
macro_rules! each_mut {
    ($q:ident, $par:ident, $f:expr) => {{
        if $par.0 {
            $q.par_iter_mut()
                .batching_strategy(bevy_ecs::batching::BatchingStrategy::fixed(1024))
                .for_each($f)
        } else {
            $q.iter_mut().for_each($f)
        }
    }};
}

/// Sets up the compute task pool with `threads` threads (0: one per core) and returns the
/// number it has. The pool is global to the process: once made, later calls return the size it
/// was made with. With one thread, batches iterate sequentially and never touch the pool.
pub fn init_threads(threads: usize) -> usize {
    let n = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let pool = bevy_tasks::ComputeTaskPool::get_or_init(|| {
        bevy_tasks::TaskPoolBuilder::new().num_threads(n).build()
    });
    pool.thread_num()
}

/// Moves each of `items` to its place: item `i` to `dest[i]` (`dest` a permutation of
/// `0..items.len()`), in place, with one swap for each item that moves; `dest` ends as
/// `0, 1, 2, ...`.
pub(crate) fn move_to<T>(items: &mut [T], dest: &mut [usize]) {
    assert_eq!(items.len(), dest.len(), "one place for each item");
    for i in 0..items.len() {
        while dest[i] != i {
            let d = dest[i];
            items.swap(i, d);
            dest.swap(i, d);
        }
    }
}
