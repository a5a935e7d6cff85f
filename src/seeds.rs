//! Where every random number of a run comes from. A run is a pure function of its
//! configuration and seed because every generator is seeded by [`derive_seed`] from
//! (run seed, generation, index): episode `e` of a generation's batch uses index `e`, and the
//! generators that are not episodes' use the reserved indices at the top of the range (the
//! streams below), so no two generators of a run share a seed. The hash is SplitMix64's
//! finaliser, the one the world also uses for its monsters' seeds
//! ([`mmevo_systems::math::mix64`]).

use crate::config::RunConfig;
use mmevo_systems::math::mix64;

/// The seed of a generator derived from (run seed, generation, index) by a hash.
#[inline]
pub fn derive_seed(seed: u64, generation: u32, index: u64) -> u64 {
    mix64(mix64(mix64(seed) ^ generation as u64) ^ index)
}

/// Indices reserved for generators that are not episodes'.
pub const SHUFFLE_STREAM: u64 = u64::MAX;
pub const MUTATION_STREAM: u64 = u64::MAX - 1;
pub const INIT_STREAM: u64 = u64::MAX - 2;
/// The behavioural-diversity syllabus (see `diversity`).
pub const DIVERSITY_STREAM: u64 = u64::MAX - 3;
/// The fresh check's episodes and teams (see `fresh`): a stream of its own, so no fresh episode
/// is a training trial.
pub const FRESH_STREAM: u64 = u64::MAX - 4;

/// The behaviour census's episodes and teams (see `behaviours`): none of them is a training
/// trial or a fresh check's episode.
pub const BEHAVIOUR_STREAM: u64 = u64::MAX - 5;

/// Where a batch's generators come from: episode `e` of the batch plays with
/// `derive_seed(seed, generation, e)` and the teams are shuffled by
/// `derive_seed(seed, generation, SHUFFLE_STREAM)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrialSeeds {
    pub seed: u64,
    pub generation: u32,
}

impl TrialSeeds {
    /// A training generation's trials.
    pub fn training(cfg: &RunConfig, generation: u32) -> Self {
        TrialSeeds {
            seed: cfg.seed,
            generation,
        }
    }

    /// The fresh check after `generation` of a run of `seed`: derived through
    /// [`FRESH_STREAM`], so its episodes and shuffles are none of the run's.
    pub fn fresh(seed: u64, generation: u32) -> Self {
        TrialSeeds {
            seed: derive_seed(seed, generation, FRESH_STREAM),
            generation: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every run's bytes hang on this hash: a change to it is a change to every result, so its
    /// values are pinned (computed independently from SplitMix64's published constants).
    #[test]
    fn derived_seeds_are_splitmix64_of_seed_generation_and_index() {
        assert_eq!(derive_seed(1, 0, 0), 0xb18a02f46d8d86c3);
        assert_eq!(derive_seed(3, 154, 7), 0xc7d2572673dee5d3);
        assert_eq!(derive_seed(42, 999, SHUFFLE_STREAM), 0x04e22d4b39abd935);
    }

    /// The reserved streams are distinct and far above any episode index of a batch.
    #[test]
    fn reserved_streams_are_distinct_and_above_every_episode_index() {
        let streams = [
            SHUFFLE_STREAM,
            MUTATION_STREAM,
            INIT_STREAM,
            DIVERSITY_STREAM,
            FRESH_STREAM,
            BEHAVIOUR_STREAM,
        ];
        for (i, a) in streams.iter().enumerate() {
            assert!(*a > u32::MAX as u64);
            assert!(streams[i + 1..].iter().all(|b| b != a));
        }
    }
}
