//! The batch: many episodes in one `World`, stepped stage by stage until the last one ends.
//!
//! - `schedule`: the step's stages in order, timed or fused;
//! - `build`: the checks and the world's entities and resources;
//! - `traces`: the traces a batch records;
//! - `cut`: cutting a batch into worlds and sharing them out to threads.

mod build;
mod cut;
mod schedule;
mod traces;

pub use build::MIN_PARALLEL_EPISODES;
pub use cut::{
    MAX_WORLD_EPISODES, align_cuts, batch_threads, run_batch, run_batch_in_worlds, run_batch_on,
    world_sizes,
};

use crate::base::components::*;
use crate::base::episode::EpisodeOutcome;
use crate::base::table::EpisodeRow;
use crate::fast::arena::Networks;
use crate::stages::Finished;
use bevy_ecs::prelude::*;
use schedule::{FusedStep, Stage, StepPlan, step_stages};
use std::time::Instant;

/// Counters of a batch run, like rapier's per-stage timings.
#[derive(Clone, Debug, Default)]
pub struct BatchStats {
    pub episodes: usize,
    pub steps: u32,
    pub monster_steps: u64,
    pub build_seconds: f64,
    pub run_seconds: f64,
    /// Seconds spent in each stage, in step order; empty unless the batch was timed
    /// ([`Batch::timed`]).
    pub stage_seconds: Vec<(&'static str, f64)>,
    /// Bytes of component data per episode (networks aside), with the fused stage's held rows;
    /// for a batch of several worlds, the most any world took.
    pub bytes_per_episode: usize,
}

/// A batch of episodes in one world.
pub struct Batch {
    world: World,
    /// The step stage by stage, timed; empty unless the batch is timed ([`Batch::timed`]).
    stages: Vec<Stage>,
    /// The step, untimed.
    fused: FusedStep,
    /// The registered tasks and sensors the step plays.
    plan: StepPlan,
    build_seconds: f64,
    episodes: usize,
}

impl Batch {
    /// Episodes still running.
    pub fn running(&self) -> usize {
        self.world.resource::<Finished>().running
    }

    /// Times each stage of the step ([`BatchStats::stage_seconds`]), at the cost of a schedule
    /// and two clock readings per stage and step. Off by default; the results are the same
    /// either way (tested).
    pub fn timed(mut self, on: bool) -> Batch {
        self.stages = if on {
            step_stages(&self.plan)
        } else {
            Vec::new()
        };
        self
    }

    /// Runs the world's vector kernels on `path` instead of the widest path this processor
    /// has (see [`crate::fast::wide`]). Every path gives the same bits (tested), so only the speed
    /// changes. Panics if the processor does not run `path` ([`crate::fast::wide::runs`]).
    pub fn on_path(mut self, path: crate::fast::wide::Path) -> Batch {
        assert!(
            crate::fast::wide::runs(path),
            "this processor does not run the {} path",
            path.name()
        );
        self.world.insert_resource(crate::fast::wide::Vectors(path));
        self
    }

    /// Plays one step of every running episode.
    pub fn step(&mut self) {
        if self.stages.is_empty() {
            match &mut self.fused {
                FusedStep::Schedule(schedule) => schedule.run(&mut self.world),
                FusedStep::Systems(systems) => {
                    for system in systems.iter_mut() {
                        system
                            .run((), &mut self.world)
                            .expect("the step's resources are in the world");
                    }
                    // What a schedule's run does: keep old change ticks from wrapping (a
                    // no-op until enough ticks have passed).
                    self.world.check_change_ticks();
                }
            }
            return;
        }
        // The stages read every team's node values from its brain.
        crate::fast::think::flush_held(&mut self.world);
        for st in &mut self.stages {
            let t = Instant::now();
            st.schedule.run(&mut self.world);
            st.seconds += t.elapsed().as_secs_f64();
        }
    }

    /// Plays until every episode has ended; returns one outcome per episode, in order.
    pub fn run(mut self) -> (Vec<EpisodeOutcome>, BatchStats) {
        let t0 = Instant::now();
        let mut steps = 0;
        while self.running() > 0 {
            self.step();
            steps += 1;
        }
        let run_seconds = t0.elapsed().as_secs_f64();
        let bytes_per_episode = self.bytes_per_episode();
        let mut finished = self.world.remove_resource::<Finished>().expect("finished");
        let outcomes = finished
            .outcomes
            .iter_mut()
            .map(|o| o.take().expect("every episode ended"))
            .collect();
        let stats = BatchStats {
            episodes: self.episodes,
            steps,
            monster_steps: finished.monster_steps,
            build_seconds: self.build_seconds,
            run_seconds,
            stage_seconds: self.stages.iter().map(|s| (s.name, s.seconds)).collect(),
            bytes_per_episode,
        };
        (outcomes, stats)
    }

    /// Component and table bytes per episode, networks' shared arrays aside (brain state included,
    /// and the most the fused stage's held rows took, `fast::think::HeldGroups`, spread over the
    /// episodes).
    fn bytes_per_episode(&self) -> usize {
        use std::mem::size_of;
        let episode = size_of::<EpisodeId>()
            + size_of::<TeamSenses>()
            + size_of::<TeamBrain>()
            + size_of::<EpisodeRow>()
            + size_of::<Entity>();
        let nets = &self.world.resource::<Networks>().nets;
        let mean_state = if nets.is_empty() {
            0
        } else {
            // A slot's node values, and its mode counts unless they fit in its brain.
            let counts = |modes: usize| {
                if 4 * modes > crate::base::components::ModeUsage::INLINE {
                    modes * 4
                } else {
                    0
                }
            };
            nets.iter()
                .map(|n| n.n_nodes() * 4 + counts(n.modes().len()))
                .sum::<usize>()
                / nets.len()
        };
        4 * mean_state
            + episode
            + size_of::<Option<EpisodeOutcome>>()
            // Its place in the sense-and-think groups' order (`fast::think::GroupOrder`).
            + size_of::<(u32, u32, bool)>()
            + size_of::<u32>()
            + self.world.resource::<crate::fast::think::HeldGroups>().peak_bytes / self.episodes.max(1)
    }
}
