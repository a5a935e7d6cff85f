//! One generation of multiobjective neuroevolution: children, evaluation, survival (NSGA-II or
//! z-scores), goals and levels (incremental evolution).

use crate::config::{Children, RunConfig, Selection};
use crate::evaluate::{INIT_STREAM, MUTATION_STREAM, derive_seed, evaluate};
use crate::genome::{Genome, Innovations};
use crate::nsga2::{self, Points};
use mmevo_systems::{FieldError, N_INPUTS, ObjectiveSpec};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// A genome with the scores of its evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Individual {
    pub genome: Genome,
    pub scores: Vec<f64>,
    pub mode_usage: Vec<u64>,
}

/// Goals, recency-weighted averages and levels (evolution.md, "Incremental evolution and goals").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalState {
    pub goals: Vec<f64>,
    pub minimums: Vec<f64>,
    /// The recency-weighted averages `r`.
    pub averages: Vec<f64>,
    /// The parents' latest means `x`.
    pub means: Vec<f64>,
    pub achieved: Vec<bool>,
    /// Index into the run's levels.
    pub level: usize,
    /// The generation at which each level was beaten.
    pub beaten_at: Vec<Option<u32>>,
    pub success: bool,
}

impl GoalState {
    pub fn new(objectives: &[ObjectiveSpec], levels: usize) -> Self {
        let minimums: Vec<f64> = objectives.iter().map(|o| o.minimum as f64).collect();
        GoalState {
            goals: objectives.iter().map(|o| o.goal as f64).collect(),
            averages: minimums.clone(),
            means: minimums.clone(),
            minimums,
            achieved: vec![false; objectives.len()],
            level: 0,
            beaten_at: vec![None; levels],
            success: false,
        }
    }

    /// Folds in the parents' mean scores `x` after survival. A goal is achieved when both
    /// `x >= goal` and `r >= goal`; all achieved raises the level and resets every `r` to its
    /// minimum; all achieved at the last level is success. Returns whether the level was beaten.
    pub fn update(&mut self, x: &[f64], alpha: f64, generation: u32) -> bool {
        for (j, &xj) in x.iter().enumerate() {
            self.averages[j] += alpha * (xj - self.averages[j]);
            self.achieved[j] = xj >= self.goals[j] && self.averages[j] >= self.goals[j];
        }
        self.means = x.to_vec();
        if self.success || !self.achieved.iter().all(|&a| a) {
            return false;
        }
        self.beaten_at[self.level] = Some(generation);
        if self.level + 1 == self.beaten_at.len() {
            self.success = true;
        } else {
            self.level += 1;
            self.averages = self.minimums.clone();
        }
        true
    }
}

/// Mean of each objective over a set of individuals.
pub fn mean_scores(inds: &[Individual], n_obj: usize) -> Vec<f64> {
    let mut m = vec![0.0; n_obj];
    for ind in inds {
        for (a, s) in m.iter_mut().zip(&ind.scores) {
            *a += s;
        }
    }
    m.iter().map(|v| v / inds.len().max(1) as f64).collect()
}

/// Z-score fitness: per objective, `(x - mean) / sd` over all points (0 where the spread is 0),
/// weighted and summed over the active objectives.
pub fn z_fitness(scores: &[Vec<f64>], weights: &[f64], active: &[bool]) -> Vec<f64> {
    let n = scores.len();
    let mut fit = vec![0.0; n];
    if n == 0 {
        return fit;
    }
    for j in 0..weights.len() {
        if !active[j] {
            continue;
        }
        let mean = scores.iter().map(|s| s[j]).sum::<f64>() / n as f64;
        let var = scores
            .iter()
            .map(|s| (s[j] - mean) * (s[j] - mean))
            .sum::<f64>()
            / n as f64;
        let sd = var.sqrt();
        if sd == 0.0 {
            continue;
        }
        for (f, s) in fit.iter_mut().zip(scores) {
            *f += weights[j] * (s[j] - mean) / sd;
        }
    }
    fit
}

/// Indices sorted best first by fitness (ties: lower index).
fn by_fitness(fit: &[f64]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..fit.len()).collect();
    idx.sort_by(|&a, &b| fit[b].total_cmp(&fit[a]).then(a.cmp(&b)));
    idx
}

/// Survival: the `k` indices kept, best first.
pub fn survive(sel: &Selection, scores: &[Vec<f64>], active: &[bool], k: usize) -> Vec<usize> {
    match sel {
        Selection::Nsga2 => {
            let flat: Vec<f64> = scores.iter().flatten().copied().collect();
            nsga2::survival(
                Points {
                    values: &flat,
                    m: active.len(),
                },
                active,
                k,
            )
        }
        Selection::ZScores { weights } => {
            let mut idx = by_fitness(&z_fitness(scores, weights, active));
            idx.truncate(k);
            idx
        }
    }
}

/// The parent each child is made from.
fn child_parents(
    cfg: &RunConfig,
    parents: &[Individual],
    active: &[bool],
    rng: &mut impl Rng,
) -> Vec<usize> {
    let n = parents.len();
    match cfg.children {
        Children::CloneEach => (0..n).collect(),
        Children::Tournament => {
            let scores: Vec<Vec<f64>> = parents.iter().map(|p| p.scores.clone()).collect();
            let better: Box<dyn Fn(usize, usize) -> usize> = match &cfg.selection {
                Selection::Nsga2 => {
                    let flat: Vec<f64> = scores.iter().flatten().copied().collect();
                    let (rank, crowd) = nsga2::rank_and_crowding(
                        Points {
                            values: &flat,
                            m: active.len(),
                        },
                        active,
                    );
                    Box::new(move |a, b| nsga2::crowded_compare(&rank, &crowd, a, b))
                }
                Selection::ZScores { weights } => {
                    let fit = z_fitness(&scores, weights, active);
                    Box::new(move |a, b| {
                        if fit[b] > fit[a] || (fit[b] == fit[a] && b < a) {
                            b
                        } else {
                            a
                        }
                    })
                }
            };
            (0..n)
                .map(|_| {
                    let a = rng.random_range(0..n);
                    let b = rng.random_range(0..n);
                    better(a, b)
                })
                .collect()
        }
    }
}

/// What a generation did, for the records.
#[derive(Clone, Debug, Default)]
pub struct GenerationReport {
    pub episodes: usize,
    pub monster_steps: u64,
    pub non_finite_outputs: u64,
    pub level_beaten: bool,
}

/// The whole evolving state of a run after some generation: what a checkpoint holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// The last generation completed (0: the initial population was evaluated).
    pub generation: u32,
    pub parents: Vec<Individual>,
    pub innovations: Innovations,
    pub goals: GoalState,
    /// Which objectives count in selection this generation.
    pub active: Vec<bool>,
    pub episodes_total: u64,
    pub monster_steps_total: u64,
}

impl RunState {
    /// Generation 0: the Feature Selective population, evaluated at the first level.
    pub fn initial(
        cfg: &RunConfig,
        parallel: bool,
    ) -> Result<(RunState, GenerationReport), FieldError> {
        let objectives = cfg.objectives();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(cfg.seed, 0, INIT_STREAM));
        let mut innovations = Innovations::new(N_INPUTS);
        let genomes: Vec<Genome> = (0..cfg.population)
            .map(|_| {
                Genome::feature_selective(
                    N_INPUTS,
                    1,
                    false,
                    Default::default(),
                    &mut rng,
                    &mut innovations,
                )
            })
            .collect();
        let refs: Vec<&Genome> = genomes.iter().collect();
        let ev = evaluate(cfg, &refs, cfg.levels[0], 0, parallel)?;
        let parents: Vec<Individual> = genomes
            .into_iter()
            .zip(ev.scores)
            .zip(ev.mode_usage)
            .map(|((genome, scores), mode_usage)| Individual {
                genome,
                scores,
                mode_usage,
            })
            .collect();
        let mut goals = GoalState::new(&objectives, cfg.levels.len());
        let beaten = goals.update(&mean_scores(&parents, objectives.len()), cfg.alpha, 0);
        let state = RunState {
            generation: 0,
            parents,
            innovations,
            goals,
            active: vec![true; objectives.len()],
            episodes_total: ev.episodes as u64,
            monster_steps_total: ev.monster_steps,
        };
        let report = GenerationReport {
            episodes: ev.episodes,
            monster_steps: ev.monster_steps,
            non_finite_outputs: ev.non_finite_outputs,
            level_beaten: beaten,
        };
        Ok((state, report))
    }

    /// Whether the run has ended: success, or the generation cap.
    pub fn done(&self, cfg: &RunConfig) -> bool {
        self.goals.success || self.generation >= cfg.generations
    }

    /// The opponent speed of the current level.
    pub fn level_speed(&self, cfg: &RunConfig) -> f32 {
        cfg.levels[self.goals.level]
    }

    /// One generation: children, their evaluation, (mu + lambda) survival, goals.
    pub fn step(
        &mut self,
        cfg: &RunConfig,
        parallel: bool,
    ) -> Result<GenerationReport, FieldError> {
        let g = self.generation + 1;
        let n_obj = self.active.len();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(cfg.seed, g, MUTATION_STREAM));
        let from = child_parents(cfg, &self.parents, &self.active, &mut rng);
        let mut children: Vec<Genome> = Vec::with_capacity(from.len());
        for &p in &from {
            let mut child = self.parents[p].genome.clone();
            child.mutate(&cfg.mutation, &mut rng, &mut self.innovations);
            children.push(child);
        }
        let speed = self.level_speed(cfg);
        let mut pool: Vec<Individual>;
        let report;
        if cfg.reevaluate_parents {
            let all: Vec<&Genome> = self
                .parents
                .iter()
                .map(|p| &p.genome)
                .chain(children.iter())
                .collect();
            let ev = evaluate(cfg, &all, speed, g, parallel)?;
            report = (ev.episodes, ev.monster_steps, ev.non_finite_outputs);
            pool = all
                .into_iter()
                .cloned()
                .zip(ev.scores)
                .zip(ev.mode_usage)
                .map(|((genome, scores), mode_usage)| Individual {
                    genome,
                    scores,
                    mode_usage,
                })
                .collect();
        } else {
            let refs: Vec<&Genome> = children.iter().collect();
            let ev = evaluate(cfg, &refs, speed, g, parallel)?;
            report = (ev.episodes, ev.monster_steps, ev.non_finite_outputs);
            pool = std::mem::take(&mut self.parents);
            pool.extend(children.into_iter().zip(ev.scores).zip(ev.mode_usage).map(
                |((genome, scores), mode_usage)| Individual {
                    genome,
                    scores,
                    mode_usage,
                },
            ));
        }
        let scores: Vec<Vec<f64>> = pool.iter().map(|i| i.scores.clone()).collect();
        let keep = survive(&cfg.selection, &scores, &self.active, cfg.population);
        let mut slots: Vec<Option<Individual>> = pool.into_iter().map(Some).collect();
        self.parents = keep
            .iter()
            .map(|&i| slots[i].take().expect("kept once"))
            .collect();
        let beaten = self
            .goals
            .update(&mean_scores(&self.parents, n_obj), cfg.alpha, g);
        self.generation = g;
        self.episodes_total += report.0 as u64;
        self.monster_steps_total += report.1;
        Ok(GenerationReport {
            episodes: report.0,
            monster_steps: report.1,
            non_finite_outputs: report.2,
            level_beaten: beaten,
        })
    }
}
