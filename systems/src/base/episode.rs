//! What a batch is asked to play, episode by episode, and what each episode produced.

use crate::base::config::Task;
use crate::base::table::EndReason;
use crate::base::trace::Trace;

/// One episode to play: a task, the opponent's level speed, the network index of each of the
/// 4 team slots, and the seed of its own generator.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeSpec {
    pub task: Task,
    pub level_speed: f32,
    pub networks: [u32; 4],
    pub seed: u64,
    pub trace: bool,
}

/// What an episode produced.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeOutcome {
    pub task: Task,
    pub steps_run: u32,
    pub end: EndReason,
    /// In the order of [`Task::objectives`].
    pub objectives: Vec<f32>,
    pub damage_dealt: i32,
    pub damage_taken: [i32; 4],
    pub time_alive: [u32; 4],
    pub mode_usage: [Vec<u32>; 4],
    pub non_finite_outputs: u32,
    pub trace: Option<Trace>,
}

pub(crate) fn blank_outcome(task: Task) -> EpisodeOutcome {
    EpisodeOutcome {
        task,
        steps_run: 0,
        end: EndReason::Time,
        objectives: Vec::new(),
        damage_dealt: 0,
        damage_taken: [0; 4],
        time_alive: [0; 4],
        mode_usage: Default::default(),
        non_finite_outputs: 0,
        trace: None,
    }
}
