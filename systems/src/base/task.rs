//! Tasks beyond Fight and Flight: a task is a [`TaskDef`] registered once ([`register`]), which
//! gives it a [`Task::Registered`] value that episodes, configurations and traces use like the
//! built-in ones (by name). Its episodes carry the [`Registered`](crate::base::components::Registered)
//! marker and the task's own marker ([`TaskDef::spawn`]); they are sensed and think like every
//! episode, and the task's own systems ([`TaskDef::systems`]) take the place of decide, move
//! and strike for them. The built-in stages skip them by that marker (a filter on the query,
//! decided per table, not per episode), so Fight and Flight play exactly as before.

use crate::base::config::{BattleConfig, ObjectiveSpec, Task};
use crate::base::episode::EpisodeOutcome;
use crate::base::table::{EndReason, EpisodeRow};
use bevy_ecs::schedule::ScheduleConfigs;
use bevy_ecs::system::ScheduleSystem;
use bevy_ecs::world::EntityWorldMut;
use std::sync::RwLock;

/// A task: its name, its marker, its systems, its end condition and its objectives.
///
/// The world plays a registered task's episode like this each step: the sense and think stages
/// as for every episode, then [`TaskDef::systems`] (which decide the opponent's action, move
/// every agent by `TeamBrain::actions` and the opponent's action, and land the hits, writing
/// `EpisodeRow::events` as the strike stage does), then the settle stage's deaths and damage
/// accounting with [`TaskDef::end_check`] as the end condition. When the episode ends,
/// [`TaskDef::scores`] gives its objectives in the order of [`TaskDef::objectives`].
pub trait TaskDef: Send + Sync + 'static {
    /// The task's name in configurations, traces and messages (not `fight` or `flight`).
    fn name(&self) -> &'static str;
    /// The per-trial objectives, as (name, minimum, goal).
    fn objectives(&self, cfg: &BattleConfig) -> Vec<ObjectiveSpec>;
    /// Inserts the task's own marker on a newly spawned episode, for its systems to query by.
    fn spawn(&self, entity: &mut EntityWorldMut);
    /// The systems that take the place of decide, move and strike for the task's episodes
    /// (run in this order, after the built-in stages of the step, each world-step).
    fn systems(&self) -> ScheduleConfigs<ScheduleSystem>;
    /// How the episode ends after this step's deaths (with `row.steps_run` already counting
    /// this step), if it does.
    fn end_check(&self, cfg: &BattleConfig, row: &mut EpisodeRow) -> Option<EndReason>;
    /// The objectives of an ended episode, in the order of [`TaskDef::objectives`].
    fn scores(&self, out: &EpisodeOutcome) -> Vec<f32>;
}

/// Every registered task, by [`Task::Registered`] index (its name is at the same index in
/// [`crate::base::task_names`]).
static TASKS: RwLock<Vec<&'static dyn TaskDef>> = RwLock::new(Vec::new());

impl Task {
    /// The per-trial objectives of this task, as (name, minimum, goal).
    pub fn objectives(self, cfg: &BattleConfig) -> Vec<ObjectiveSpec> {
        match self {
            Task::Fight => vec![
                ObjectiveSpec::new("damage_dealt", 0.0, cfg.goals.damage_dealt),
                ObjectiveSpec::new(
                    "damage_received",
                    -(cfg.health as f32),
                    cfg.goals.damage_received,
                ),
                ObjectiveSpec::new("time_alive", 0.0, cfg.goals.time_alive),
            ],
            Task::Flight => vec![ObjectiveSpec::new(
                "flight_damage_dealt",
                0.0,
                cfg.goals.flight_damage_dealt,
            )],
            Task::Registered(i) => def(i).objectives(cfg),
        }
    }
}

/// Registers a task (once per process, before it is played or named in a configuration) and
/// returns its [`Task`]. Registering a task of the same name again returns the same value.
///
/// # Panics
/// If the name is a built-in task's (`fight`, `flight`) or more than 200 tasks are registered:
/// both are mistakes in the program, not in its input.
pub fn register(def: &'static dyn TaskDef) -> Task {
    let name = def.name();
    assert!(
        !matches!(name, "fight" | "flight"),
        "`{name}` is a built-in task's name"
    );
    let mut tasks = TASKS.write().unwrap_or_else(|e| e.into_inner());
    if let Some(i) = tasks.iter().position(|t| t.name() == name) {
        return Task::Registered(i as u8);
    }
    assert!(tasks.len() < 200, "too many registered tasks");
    tasks.push(def);
    let i = crate::base::task_names::push(name);
    debug_assert_eq!(i as usize, tasks.len() - 1);
    Task::Registered(i)
}

/// The definition of registered task `i`.
///
/// # Panics
/// If no task was registered as `i` (a `Task::Registered` is only made by [`register`] and
/// [`find`]).
pub fn def(i: u8) -> &'static dyn TaskDef {
    let tasks = TASKS.read().unwrap_or_else(|e| e.into_inner());
    *tasks
        .get(i as usize)
        .expect("a registered task's index comes from `register`")
}

/// The registered task of this name, if any.
pub fn find(name: &str) -> Option<Task> {
    crate::base::task_names::find(name).map(Task::Registered)
}

/// The names of every task, built-in and registered, for messages.
pub fn names() -> Vec<&'static str> {
    crate::base::task_names::all()
}
