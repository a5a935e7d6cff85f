//! The batch evaluator: a generation's genomes become teams, the teams become episodes, every
//! episode of the generation plays in one world, and the outcomes come back as scores.

use crate::config::{Credit, RunConfig, Teams};
use crate::genome::Genome;
use mmevo_systems::{
    CompiledNetwork, EpisodeOutcome, EpisodeSpec, FieldError, MAX_WORLD_EPISODES, Task,
    run_batch_in_worlds,
};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use std::sync::Arc;

use crate::seeds::{SHUFFLE_STREAM, TrialSeeds, derive_seed};

/// A generation's evaluation.
#[derive(Clone, Debug, Default)]
pub struct Evaluation {
    /// Per individual, the mean score of every objective.
    pub scores: Vec<Vec<f64>>,
    /// Per individual, how often each of its modes drove an agent (all team members, all trials).
    pub mode_usage: Vec<Vec<u64>>,
    /// Per individual, the number of trials it played in.
    pub trials: Vec<u32>,
    /// The teams played, one per evaluation, as indices into the genomes (see [`make_teams`]).
    pub teams: Vec<[usize; 4]>,
    /// Per team, the mean over its credited members of the scores they were credited with in
    /// its trials (homogeneous: the genome's). Every individual's score is the mean of its
    /// teams' credits, so these are the units of the evaluation's noise (see `fresh`).
    pub team_credits: Vec<Vec<f64>>,
    pub episodes: usize,
    pub monster_steps: u64,
    pub non_finite_outputs: u64,
    /// Seconds spent stepping the worlds (the simulation itself), and building them.
    pub sim_seconds: f64,
    pub world_build_seconds: f64,
}

/// The teams of one evaluation, as indices into the genomes, slot by slot.
///
/// - Homogeneous: each genome fills all 4 slots, `evaluations` times.
/// - Heterogeneous: per evaluation the genomes are shuffled and cut into teams of 4.
/// - Subpopulations: genome `i` belongs to subpopulation `i / (n / 4)` (blocks in order) and
///   plays in slot equal to its subpopulation; per evaluation each subpopulation is shuffled
///   independently (subpopulation 0 first) and team `t` takes the `t`-th member of each.
///
/// Shuffles come from the generation's `SHUFFLE_STREAM` generator. Heterogeneous teams and
/// subpopulations need `n` to divide by 4.
pub fn make_teams(
    cfg: &RunConfig,
    n: usize,
    generation: u32,
) -> Result<Vec<[usize; 4]>, FieldError> {
    make_teams_seeded(cfg, n, TrialSeeds::training(cfg, generation))
}

/// [`make_teams`] with the shuffles of `seeds`.
pub fn make_teams_seeded(
    cfg: &RunConfig,
    n: usize,
    seeds: TrialSeeds,
) -> Result<Vec<[usize; 4]>, FieldError> {
    let mut teams = Vec::new();
    if cfg.teams != Teams::Homogeneous && !n.is_multiple_of(4) {
        return Err(FieldError::new(
            "population",
            format!("{n} genomes do not divide into teams of 4"),
        ));
    }
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(
        seeds.seed,
        seeds.generation,
        SHUFFLE_STREAM,
    ));
    match cfg.teams {
        Teams::Homogeneous => {
            for i in 0..n {
                for _ in 0..cfg.evaluations {
                    teams.push([i; 4]);
                }
            }
        }
        Teams::Heterogeneous => {
            let mut order: Vec<usize> = (0..n).collect();
            for _ in 0..cfg.evaluations {
                order.shuffle(&mut rng);
                for c in order.chunks(4) {
                    teams.push([c[0], c[1], c[2], c[3]]);
                }
            }
        }
        Teams::Subpopulations => {
            let q = n / 4;
            let mut subs: Vec<Vec<usize>> =
                (0..4).map(|s| (s * q..(s + 1) * q).collect()).collect();
            for _ in 0..cfg.evaluations {
                for sub in subs.iter_mut() {
                    sub.shuffle(&mut rng);
                }
                teams.extend((0..q).map(|t| [subs[0][t], subs[1][t], subs[2][t], subs[3][t]]));
            }
        }
    }
    Ok(teams)
}

/// Scores of one trial for the member in `slot` (the team's, or its own under [`Credit::Own`]).
fn trial_scores(task: Task, credit: Credit, out: &EpisodeOutcome, slot: usize) -> Vec<f64> {
    mmevo_systems::rules::settle::member_objectives(task, credit == Credit::Own, out, slot)
}

/// Plays every team of every evaluation in one batch and averages each individual's scores.
/// How a generation's batch is played: on one thread or many, and how many episodes one world
/// holds. Neither changes any result (tested); `true`/`false` mean parallel or not with the
/// default world size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Execution {
    pub parallel: bool,
    pub world_episodes: usize,
}

impl From<bool> for Execution {
    fn from(parallel: bool) -> Self {
        Execution {
            parallel,
            world_episodes: MAX_WORLD_EPISODES,
        }
    }
}

pub fn evaluate(
    cfg: &RunConfig,
    genomes: &[&Genome],
    level_speed: f32,
    generation: u32,
    exec: impl Into<Execution>,
) -> Result<Evaluation, FieldError> {
    evaluate_seeded(
        cfg,
        genomes,
        level_speed,
        TrialSeeds::training(cfg, generation),
        exec,
    )
}

/// [`evaluate`] with the generators of `seeds`.
pub fn evaluate_seeded(
    cfg: &RunConfig,
    genomes: &[&Genome],
    level_speed: f32,
    seeds: TrialSeeds,
    exec: impl Into<Execution>,
) -> Result<Evaluation, FieldError> {
    let n = genomes.len();
    let nets: Vec<CompiledNetwork> = genomes
        .iter()
        .map(|g| g.to_desc().compile(mmevo_systems::n_inputs()))
        .collect::<Result<_, _>>()?;
    let teams = make_teams_seeded(cfg, n, seeds)?;
    let mut specs = Vec::with_capacity(teams.len() * cfg.tasks.len());
    for team in &teams {
        for &task in &cfg.tasks {
            let index = specs.len() as u64;
            specs.push(EpisodeSpec {
                task,
                level_speed,
                networks: team.map(|m| m as u32),
                seed: derive_seed(seeds.seed, seeds.generation, index),
                trace: false,
            });
        }
    }
    let exec = exec.into();
    let (outs, stats) = run_batch_in_worlds(
        &cfg.battle,
        Arc::new(nets),
        &specs,
        exec.parallel,
        exec.world_episodes,
    )?;
    let n_obj = cfg.objectives().len();
    let mut sums = vec![vec![0.0f64; n_obj]; n];
    let mut counts = vec![0u32; n];
    let mut usage: Vec<Vec<u64>> = genomes.iter().map(|g| vec![0; g.modes.len()]).collect();
    let mut non_finite = 0u64;
    let mut team_credits = Vec::with_capacity(teams.len());
    for (t, team) in teams.iter().enumerate() {
        let mut credit_sum = vec![0.0f64; n_obj];
        let mut credited = 0u32;
        let trials = &outs[t * cfg.tasks.len()..(t + 1) * cfg.tasks.len()];
        for (slot, &m) in team.iter().enumerate() {
            // A homogeneous genome is scored once per trial, not once per slot.
            if cfg.teams == Teams::Homogeneous && slot > 0 {
                for out in trials {
                    add_usage(&mut usage[m], &out.mode_usage[slot]);
                }
                continue;
            }
            // A homogeneous genome is the whole team: it gets the team's scores whatever
            // `credit` says (credit is for the members of heterogeneous teams).
            let credit = if cfg.teams == Teams::Homogeneous {
                Credit::Team
            } else {
                cfg.credit
            };
            let mut k = 0;
            for (out, &task) in trials.iter().zip(&cfg.tasks) {
                for v in trial_scores(task, credit, out, slot) {
                    sums[m][k] += v;
                    credit_sum[k] += v;
                    k += 1;
                }
                add_usage(&mut usage[m], &out.mode_usage[slot]);
            }
            counts[m] += 1;
            credited += 1;
        }
        team_credits.push(
            credit_sum
                .into_iter()
                .map(|v| v / credited.max(1) as f64)
                .collect(),
        );
        non_finite += trials
            .iter()
            .map(|o| o.non_finite_outputs as u64)
            .sum::<u64>();
    }
    let scores = sums
        .iter()
        .zip(&counts)
        .map(|(s, &c)| {
            s.iter()
                .map(|v| if c > 0 { v / c as f64 } else { 0.0 })
                .collect()
        })
        .collect();
    Ok(Evaluation {
        scores,
        mode_usage: usage,
        trials: counts,
        teams,
        team_credits,
        episodes: specs.len(),
        monster_steps: stats.monster_steps,
        non_finite_outputs: non_finite,
        sim_seconds: stats.run_seconds,
        world_build_seconds: stats.build_seconds,
    })
}

fn add_usage(total: &mut [u64], add: &[u32]) {
    for (t, a) in total.iter_mut().zip(add) {
        *t += *a as u64;
    }
}
