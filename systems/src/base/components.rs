//! Components of the Battle world, and the values its rules work on.
//!
//! Each episode is one entity: [`Team`], [`EpisodeId`], [`TeamSenses`], [`TeamBrain`], its
//! [`EpisodeRow`](crate::base::table::EpisodeRow) (the four monsters and the opponent), [`Fighter`] or
//! [`Prey`], and [`Traced`] if its trace is recorded. The rules' functions (`move_body`,
//! `strike_one`, `take_hit_one`, ...) take an agent's state as the plain values below
//! ([`Body`], [`Health`], [`Knockback`], [`Action`], [`Swing`], [`MonsterRecord`]); the stages
//! read them from the episode's row and write them back.

use bevy_ecs::prelude::*;
use glam::Vec2;

/// Index of an episode in its batch: its place among the batch's outcomes and traces.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
pub struct EpisodeId(pub u32);

/// Fight: the opponent chases the nearest monster in front and swings a bat.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct Fighter;

/// Flight: the opponent backs away from the nearest monster.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct Prey;

/// A registered task's episode ([`crate::base::task::TaskDef`]): the built-in decide, move,
/// strike and settle stages skip it, and its task's systems play it. It also carries its
/// task's own marker.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct Registered;

/// Position and heading on the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    pub pos: Vec2,
    pub heading: f32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Health(pub i32);

/// Knockback counter: while above 0 at the start of a step the agent is pushed backward,
/// ignores its controller and cannot be damaged during that step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Knockback {
    pub counter: u8,
    /// Whether the counter was above 0 at the start of this step (set by the move stage).
    pub invulnerable: bool,
}

/// A controller's wish for this step; `mode` is the network mode that produced it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Action {
    pub turn: f32,
    pub thrust: f32,
    pub mode: u8,
}

/// The bat's swing. `sweep` is the phase pair swept on this step, if any.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Swing {
    pub phase: u8,
    pub sweep: Option<(u8, u8)>,
}

/// Marks an episode's entity: it carries the senses and brains of the episode's four monsters,
/// so the sense and think stages work on a whole team at once, and its row.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct Team;

/// The 38 sensor values of each of a team's four monsters for this step, interleaved:
/// `0[i][slot]` is input `i` of the monster in `slot` (a dead monster's lane is left as it was).
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct TeamSenses(pub [[f32; 4]; crate::base::N_INPUTS]);

impl Default for TeamSenses {
    fn default() -> Self {
        TeamSenses([[0.0; 4]; crate::base::N_INPUTS])
    }
}

impl TeamSenses {
    /// The inputs of the monster in `slot`.
    pub fn slot(&self, slot: usize) -> [f32; crate::base::N_INPUTS] {
        self.0.map(|lane| lane[slot])
    }
}

/// The node values of a team's four brains. The input rows are scratch: the one-team
/// activation copies the step's inputs into them, the grouped one reads the inputs from
/// [`TeamSenses`] and leaves them as they were; nothing else reads them.
#[derive(Clone, Debug, PartialEq)]
pub enum TeamState {
    /// All four slots use one network: node values interleaved (`[node][slot]`), activated four
    /// lanes at once.
    Lanes(Vec<[f32; 4]>),
    /// Slots use different networks: one array per slot.
    Slots([Vec<f32>; 4]),
}

/// The brains of a team: which compiled network drives each slot, the node values, each
/// monster's generator (for softmax arbitration), the actions chosen this step, and what the
/// think stage counts for each monster (steps in control per mode, non-finite outputs).
#[derive(Component, Clone, Debug)]
pub struct TeamBrain {
    pub nets: [u32; 4],
    pub state: TeamState,
    pub rngs: [MonsterRng; 4],
    pub actions: [Action; 4],
    pub mode_usage: ModeUsage,
    pub non_finite_outputs: [u32; 4],
}

/// Steps in control per mode for the four slots of a team, slot by slot in one block of
/// memory: inside the team's brain when the slots have at most [`ModeUsage::INLINE`] modes
/// among them (one-mode networks need four), so the think stage's counting touches no other
/// memory; otherwise in one allocation.
#[derive(Clone, Debug, Default)]
pub struct ModeUsage {
    inline: [u32; ModeUsage::INLINE],
    /// The counts when there are more than [`ModeUsage::INLINE`] of them; empty otherwise.
    heap: Vec<u32>,
    starts: [u32; 5],
}

impl ModeUsage {
    /// Most counts kept inside the team's brain.
    pub const INLINE: usize = 8;

    /// Zero counts for slots with these numbers of modes.
    pub fn new(modes: [usize; 4]) -> Self {
        let mut starts = [0u32; 5];
        for s in 0..4 {
            starts[s + 1] = starts[s] + modes[s] as u32;
        }
        let total = starts[4] as usize;
        ModeUsage {
            inline: [0; Self::INLINE],
            heap: if total > Self::INLINE {
                vec![0; total]
            } else {
                Vec::new()
            },
            starts,
        }
    }

    /// One more step of `slot` driven by `mode`.
    #[inline]
    pub fn count(&mut self, slot: usize, mode: usize) {
        let at = self.starts[slot] as usize + mode;
        debug_assert!(
            at < self.starts[slot + 1] as usize,
            "mode {mode} of slot {slot}"
        );
        if self.heap.is_empty() {
            self.inline[at] += 1;
        } else {
            self.heap[at] += 1;
        }
    }

    /// The counts of `slot`, one per mode of its network.
    pub fn slot(&self, slot: usize) -> &[u32] {
        let counts = if self.heap.is_empty() {
            &self.inline[..]
        } else {
            &self.heap[..]
        };
        &counts[self.starts[slot] as usize..self.starts[slot + 1] as usize]
    }
}

/// What a monster accumulates over its trial: the damage it took (kept in its episode's row).
/// (What its network did, steps per mode and non-finite outputs, is counted on its team's
/// [`TeamBrain`].)
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MonsterRecord {
    pub damage_taken: i32,
}

/// What happened in the current step of an episode: written by the strike stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepEvents {
    /// Slots hit by the bat in this step.
    pub bat_hit: [bool; 4],
    /// The slot that dealt a contact hit in this step.
    pub contact: Option<u8>,
    /// Whether the opponent was killed and respawned.
    pub respawn: bool,
    /// Slots that died in this step (filled by the settle stage).
    pub deaths: [bool; 4],
    /// Whether the prey escaped (Flight).
    pub escape: bool,
}

/// A monster's own generator, for probabilistic (softmax) arbitration: seeded from the
/// episode's seed and the monster's slot ([`monster_seed`]), so its draws depend on nothing
/// else (not the batch, not the thread count). It keeps running across respawns.
#[derive(Clone, Debug)]
pub struct MonsterRng(pub rand_pcg::Pcg64Mcg);

impl MonsterRng {
    pub fn new(episode_seed: u64, slot: usize) -> Self {
        use rand::SeedableRng;
        MonsterRng(rand_pcg::Pcg64Mcg::seed_from_u64(monster_seed(
            episode_seed,
            slot,
        )))
    }
}

/// The seed of the generator of the monster in `slot` of the episode seeded `episode_seed`:
/// SplitMix64's finaliser over the episode seed and the slot, so the four monsters' streams
/// and the episode's own are unrelated.
pub fn monster_seed(episode_seed: u64, slot: usize) -> u64 {
    use crate::base::math::mix64;
    // The constant keeps slot seeds away from seeds an evaluator may derive the same way.
    mix64(mix64(episode_seed ^ 0x6D6F_6E73_7465_7221) ^ slot as u64)
}

/// Marks an episode whose trace is recorded.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct Traced;

#[cfg(test)]
mod tests {
    use super::ModeUsage;

    /// Counts by slot and mode, kept inside the brain (few modes) or in an allocation (many),
    /// against a plain table of counts.
    #[test]
    fn mode_usage_counts_every_slot_and_mode_inline_or_not() {
        for modes in [
            [1, 1, 1, 1],
            [2, 2, 2, 2],
            [1, 3, 2, 2],
            [3, 3, 3, 3],
            [1, 1, 1, 9],
        ] {
            let mut usage = ModeUsage::new(modes);
            let mut want: Vec<Vec<u32>> = modes.iter().map(|&m| vec![0; m]).collect();
            for step in 0..100usize {
                let slot = step * 7 % 4;
                let mode = step * 5 % modes[slot];
                usage.count(slot, mode);
                want[slot][mode] += 1;
            }
            for (slot, want) in want.iter().enumerate() {
                assert_eq!(usage.slot(slot), &want[..], "{modes:?} slot {slot}");
            }
            let total: usize = modes.iter().sum();
            assert_eq!(
                usage.heap.len(),
                if total > ModeUsage::INLINE { total } else { 0 }
            );
        }
    }
}
