//! The bottom layer: the types and helpers every other layer shares, importing nothing from the
//! crate above it. An episode's state ([`table::EpisodeRow`] and the agent values of
//! [`components`]), the task configuration ([`config`]), plane geometry ([`geometry`]) and the
//! engine's own elementary functions ([`math`]), what a batch is asked and answers
//! ([`episode`]), traces ([`trace`]), and the world resources every stage reads
//! ([`resources`]).

pub mod components;
pub mod config;
pub mod episode;
pub mod geometry;
pub mod math;
pub mod order;
pub mod resources;
pub mod table;
pub mod task;
pub mod task_names;
pub mod trace;

/// Inputs per monster that the Battle sensors write. Sensors registered beyond them
/// (`fast::sense::register_sensor`) add theirs after these: `fast::sense::n_inputs` counts all.
pub const N_INPUTS: usize = 38;
