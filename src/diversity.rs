//! Behavioural diversity (evolution.md, "Behavioural diversity"): an optional extra objective
//! that rewards genomes whose networks answer a random *syllabus* of input vectors differently
//! from everyone else's.
//!
//! - **Syllabus**: each generation, `syllabus` input vectors drawn from a generator derived
//!   from `(run seed, generation, DIVERSITY_STREAM)`: input 0 (bias) is 1, each angle input
//!   ([`ANGLE_INPUTS`]: 1, 2 and 11-18 of battle.md's Sensors table) uniform in [-1, 1], each
//!   other input (a flag) 0 or 1 with probability 1/2. Vectors are drawn one after the other,
//!   inputs in index order.
//! - **Behaviour vector**: the network starts from a reset (all-zero) state and is fed the
//!   syllabus in order, one activation per vector; after each activation it contributes the
//!   `(turn, thrust)` of the mode that would drive an agent (`choose_mode`), a non-finite value
//!   counting as 0 and values clamped to [-1, 1], exactly what the world would act on. Using
//!   the driving mode's outputs (rather than every output) keeps all behaviour vectors of a run
//!   the same length whatever number of modes a network has. With several tasks the pass is
//!   repeated from a reset state once per task (the task picks the mode of a multitask network)
//!   and the vectors are concatenated.
//! - **Score**: the mean Euclidean distance of a genome's behaviour vector to those of every
//!   other genome of the pool (parents and children), or, as an option, the distance to its
//!   nearest neighbour. One genome alone scores 0. Scores are relative, so the parents' scores
//!   are recomputed every generation together with the children's.
//!
//! The objective is maximised and has no goal: it never blocks a level and TUG never switches
//! it off.

use crate::config::{Diversity, DiversityDistance, RunConfig};
use crate::genome::Genome;
use crate::seeds::{DIVERSITY_STREAM, derive_seed};
use mmevo_systems::{CompiledNetwork, FieldError, N_INPUTS, sanitize};
use rand::{Rng, SeedableRng};

/// The angle inputs of battle.md's Sensors table (headings and bearings divided by pi); every
/// other input but the bias is a flag.
pub const ANGLE_INPUTS: [usize; 10] = [1, 2, 11, 12, 13, 14, 15, 16, 17, 18];

/// The syllabus of a generation: `len` input vectors of `N_INPUTS` values.
pub fn syllabus(seed: u64, generation: u32, len: usize) -> Vec<Vec<f32>> {
    let mut rng =
        rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(seed, generation, DIVERSITY_STREAM));
    (0..len)
        .map(|_| {
            (0..N_INPUTS)
                .map(|i| {
                    if i == 0 {
                        1.0
                    } else if ANGLE_INPUTS.contains(&i) {
                        rng.random_range(-1.0f32..=1.0)
                    } else if rng.random_bool(0.5) {
                        1.0
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect()
}

/// A network's behaviour vector on a syllabus: per task index, from a reset state, the
/// driving mode's `(turn, thrust)` after each input vector.
pub fn behaviour(net: &CompiledNetwork, syllabus: &[Vec<f32>], task_indices: &[usize]) -> Vec<f64> {
    let mut out = Vec::with_capacity(2 * syllabus.len() * task_indices.len());
    let mut state = vec![0.0f32; net.n_nodes()];
    for &task in task_indices {
        state.iter_mut().for_each(|v| *v = 0.0);
        for inputs in syllabus {
            net.activate(&mut state, inputs);
            let mode = net.choose_mode(&state, task);
            let (turn, thrust) = net.mode_outputs(&state, mode);
            out.push(sanitize(turn).0 as f64);
            out.push(sanitize(thrust).0 as f64);
        }
    }
    out
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Every behaviour vector's mean (or nearest) Euclidean distance to all the others.
pub fn diversity_scores(behaviours: &[Vec<f64>], how: DiversityDistance) -> Vec<f64> {
    let n = behaviours.len();
    let mut d = vec![0.0f64; n * n];
    for i in 0..n {
        for j in i + 1..n {
            let v = distance(&behaviours[i], &behaviours[j]);
            d[i * n + j] = v;
            d[j * n + i] = v;
        }
    }
    (0..n)
        .map(|i| {
            let others = (0..n).filter(|&j| j != i).map(|j| d[i * n + j]);
            if n < 2 {
                0.0
            } else {
                match how {
                    DiversityDistance::Mean => others.sum::<f64>() / (n - 1) as f64,
                    DiversityDistance::Nearest => others.fold(f64::INFINITY, f64::min),
                }
            }
        })
        .collect()
}

/// The diversity scores of a pool of genomes in generation `generation`, or `None` when the
/// run has no diversity objective.
pub fn pool_diversity(
    cfg: &RunConfig,
    genomes: &[&Genome],
    generation: u32,
) -> Result<Option<Vec<f64>>, FieldError> {
    let Diversity::Behaviour {
        syllabus: len,
        distance,
    } = &cfg.diversity
    else {
        return Ok(None);
    };
    let syl = syllabus(cfg.seed, generation, *len);
    let tasks: Vec<usize> = cfg.tasks.iter().map(|t| t.index()).collect();
    let behaviours = genomes
        .iter()
        .map(|g| Ok(behaviour(&g.to_desc().compile(N_INPUTS)?, &syl, &tasks)))
        .collect::<Result<Vec<_>, FieldError>>()?;
    Ok(Some(diversity_scores(&behaviours, *distance)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_syllabus_has_a_bias_of_one_angles_in_range_and_binary_flags() {
        let s = syllabus(3, 7, 10);
        assert_eq!(s.len(), 10);
        for v in &s {
            assert_eq!(v.len(), N_INPUTS);
            assert_eq!(v[0], 1.0);
            for (i, &x) in v.iter().enumerate().skip(1) {
                if ANGLE_INPUTS.contains(&i) {
                    assert!((-1.0..=1.0).contains(&x));
                } else {
                    assert!(x == 0.0 || x == 1.0, "input {i} is {x}");
                }
            }
        }
        assert_eq!(s, syllabus(3, 7, 10));
        assert_ne!(s, syllabus(3, 8, 10));
        // Both flag values and varied angles occur.
        let flags: Vec<f32> = s.iter().map(|v| v[3]).collect();
        assert!(flags.contains(&0.0) && flags.contains(&1.0));
    }

    #[test]
    fn nearest_distance_is_the_smallest_and_mean_the_average() {
        let b = vec![vec![0.0, 0.0], vec![3.0, 4.0], vec![0.0, 1.0]];
        let mean = diversity_scores(&b, DiversityDistance::Mean);
        let near = diversity_scores(&b, DiversityDistance::Nearest);
        let d01 = 5.0;
        let d02 = 1.0;
        let d12 = (9.0f64 + 9.0).sqrt();
        assert!((mean[0] - (d01 + d02) / 2.0).abs() < 1e-12);
        assert!((mean[1] - (d01 + d12) / 2.0).abs() < 1e-12);
        assert!((mean[2] - (d02 + d12) / 2.0).abs() < 1e-12);
        assert_eq!(near, vec![d02, d12, d02]);
        assert_eq!(
            diversity_scores(&b[..1], DiversityDistance::Mean),
            vec![0.0]
        );
    }
}
