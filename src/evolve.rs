//! One generation of multiobjective neuroevolution: children, evaluation, survival (NSGA-II or
//! z-scores), goals and levels (incremental evolution).

use crate::config::{Children, GoalRaise, Parents, RunConfig, Selection, Teams};
use crate::diversity::pool_diversity;
use crate::evaluate::evaluate;
use crate::genome::{Genome, Innovations};
use crate::nsga2::{self, Points};
use crate::seeds::{INIT_STREAM, MUTATION_STREAM, derive_seed};
use mmevo_systems::{FieldError, ObjectiveSpec, n_inputs};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// A genome with the scores of its evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Individual {
    pub genome: Genome,
    pub scores: Vec<f64>,
    pub mode_usage: Vec<u64>,
}

impl Individual {
    /// A genome with its evaluation: (scores, mode usage).
    pub fn scored((genome, (scores, mode_usage)): (Genome, (Vec<f64>, Vec<u64>))) -> Individual {
        Individual {
            genome,
            scores,
            mode_usage,
        }
    }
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
    /// Every level was beaten (open-ended TUG goes on after it).
    pub success: bool,
    /// How many times open-ended TUG raised the goals.
    #[serde(default)]
    pub raises: u32,
}

/// A goal raised by open-ended TUG (one row of `goals.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct GoalChange {
    pub objective: usize,
    pub old: f64,
    pub new: f64,
}

/// What one goal update did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GoalUpdate {
    /// A level was beaten for the first time (the last level too).
    pub level_beaten: bool,
    /// Goals raised by open-ended TUG, in objective order (every task objective, also those
    /// whose raise is 0).
    pub raised: Vec<GoalChange>,
    /// The recency-weighted averages this update judged the goals by: after the update, before
    /// a rise resets them.
    pub averages: Vec<f64>,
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
            raises: 0,
        }
    }

    /// Folds in the parents' mean scores `x` after survival. A goal is achieved when both
    /// `x >= goal` and `r >= goal`; all achieved raises the level and resets every `r` to its
    /// minimum; all achieved at the last level is success. Returns whether the level was beaten.
    pub fn update(&mut self, x: &[f64], alpha: f64, generation: u32) -> bool {
        self.advance(x, &[], None, alpha, generation).level_beaten
    }

    /// [`GoalState::update`] with open-ended TUG: when `raise` is given, all goals achieved at
    /// the last level beats it (the first time) and raises every goal instead of ending the
    /// run: by `fraction * (best[j] - goal[j])`, `best` being the best score of each objective
    /// among the parents, or by `increments[j]`. The averages then reset to the minimums, as at
    /// a level rise. After a rise (of level or goals) `achieved` stays all true for this
    /// generation's record; the next update judges the new level or goals.
    pub fn advance(
        &mut self,
        x: &[f64],
        best: &[f64],
        raise: Option<&GoalRaise>,
        alpha: f64,
        generation: u32,
    ) -> GoalUpdate {
        for (j, &xj) in x.iter().enumerate() {
            self.averages[j] += alpha * (xj - self.averages[j]);
            self.achieved[j] = xj >= self.goals[j] && self.averages[j] >= self.goals[j];
        }
        self.means = x.to_vec();
        let mut up = GoalUpdate {
            averages: self.averages.clone(),
            ..GoalUpdate::default()
        };
        if (self.success && raise.is_none()) || !self.achieved.iter().all(|&a| a) {
            return up;
        }
        if self.beaten_at[self.level].is_none() {
            self.beaten_at[self.level] = Some(generation);
            up.level_beaten = true;
        }
        if self.level + 1 < self.beaten_at.len() {
            self.level += 1;
            self.averages = self.minimums.clone();
            return up;
        }
        self.success = true;
        if let Some(raise) = raise {
            for j in 0..self.goals.len() {
                let old = self.goals[j];
                let new = match raise {
                    GoalRaise::TowardBest { fraction } => old + fraction * (best[j] - old),
                    GoalRaise::Fixed { increments } => old + increments[j],
                };
                self.goals[j] = new;
                up.raised.push(GoalChange {
                    objective: j,
                    old,
                    new,
                });
            }
            self.raises += 1;
            self.averages = self.minimums.clone();
        }
        up
    }

    /// The TUG mask over the task objectives for the next selection: an objective is active
    /// while its goal is not achieved; when every goal is achieved (the level or the goals just
    /// rose, or the run ended) every objective is active again, so the mask is never empty.
    pub fn unachieved_mask(&self) -> Vec<bool> {
        if self.achieved.iter().all(|&a| a) {
            vec![true; self.achieved.len()]
        } else {
            self.achieved.iter().map(|&a| !a).collect()
        }
    }
}

/// The active mask for the next generation's selection, over every objective (task objectives,
/// then diversity, which is always active): all active without TUG, else
/// [`GoalState::unachieved_mask`].
pub fn next_active(cfg: &RunConfig, goals: &GoalState) -> Vec<bool> {
    let n_all = cfg.objective_names().len();
    let mut mask = if cfg.tug.targets_unachieved() {
        goals.unachieved_mask()
    } else {
        vec![true; goals.goals.len()]
    };
    mask.resize(n_all, true);
    mask
}

/// The best score of each of the first `n_obj` objectives among `inds`.
pub fn best_scores(inds: &[Individual], n_obj: usize) -> Vec<f64> {
    (0..n_obj)
        .map(|j| {
            inds.iter()
                .map(|i| i.scores[j])
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect()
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

/// The groups selection works on, as ranges of a pool of `n` ordered by subpopulation: four
/// equal blocks under [`Teams::Subpopulations`], else the whole pool.
pub fn selection_groups(cfg: &RunConfig, n: usize) -> Vec<std::ops::Range<usize>> {
    if cfg.teams == Teams::Subpopulations {
        let b = n / 4;
        (0..4).map(|s| s * b..(s + 1) * b).collect()
    } else {
        std::iter::once(0..n).collect()
    }
}

/// Survival of the whole pool: [`survive`] on each selection group separately (each
/// subpopulation keeps `k / 4` of its own members, judged on its own members' scores), kept
/// indices in group order.
pub fn select(cfg: &RunConfig, scores: &[Vec<f64>], active: &[bool], k: usize) -> Vec<usize> {
    let groups = selection_groups(cfg, scores.len());
    let per_group = k / groups.len();
    groups
        .into_iter()
        .flat_map(|g| {
            survive(&cfg.selection, &scores[g.clone()], active, per_group)
                .into_iter()
                .map(move |i| g.start + i)
        })
        .collect()
}

/// Where each pool member comes from, as an index into `parents ++ children` (`n` each): the
/// same order, or under subpopulations `[parents of 0, children of 0, parents of 1, ...]`.
fn pool_order(cfg: &RunConfig, n: usize) -> Vec<usize> {
    if cfg.teams != Teams::Subpopulations {
        return (0..2 * n).collect();
    }
    selection_groups(cfg, n)
        .into_iter()
        .flat_map(|g| g.clone().chain(g.start + n..g.end + n))
        .collect()
}

/// The parent each child is made from; under subpopulations child `i` comes from a parent of
/// the same subpopulation (block `i / (n / 4)`).
fn child_parents(
    cfg: &RunConfig,
    parents: &[Individual],
    active: &[bool],
    rng: &mut impl Rng,
) -> Vec<usize> {
    let mut from = Vec::with_capacity(parents.len());
    for g in selection_groups(cfg, parents.len()) {
        let start = g.start;
        from.extend(
            group_child_parents(cfg, &parents[g], active, rng)
                .into_iter()
                .map(|i| start + i),
        );
    }
    from
}

fn group_child_parents(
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

/// Sets every individual's diversity score (objective `n_task`, after the task objectives)
/// relative to the whole pool, when the run has a diversity objective.
fn set_diversity(
    cfg: &RunConfig,
    pool: &mut [Individual],
    n_task: usize,
    generation: u32,
) -> Result<(), FieldError> {
    let genomes: Vec<&Genome> = pool.iter().map(|i| &i.genome).collect();
    if let Some(d) = pool_diversity(cfg, &genomes, generation)? {
        for (ind, v) in pool.iter_mut().zip(d) {
            ind.scores.truncate(n_task);
            ind.scores.push(v);
        }
    }
    Ok(())
}

/// What a generation did, for the records.
#[derive(Clone, Debug, Default)]
pub struct GenerationReport {
    pub episodes: usize,
    pub monster_steps: u64,
    pub non_finite_outputs: u64,
    pub level_beaten: bool,
    /// The active mask this generation's selection used (generation 0, which selects nothing,
    /// reports every objective active).
    pub active: Vec<bool>,
    /// The goals this generation's scores were judged against (before any raise).
    pub goals: Vec<f64>,
    /// The recency-weighted averages they were judged by (before a rise resets them), so the
    /// generation's record shows the average that achieved its goal, beside the level played
    /// and the goals judged.
    pub averages: Vec<f64>,
    /// Goals raised by open-ended TUG at the end of this generation.
    pub goal_changes: Vec<GoalChange>,
    /// Seconds of simulation (stepping the worlds) in this generation; not part of any record
    /// that must be byte-identical.
    pub sim_seconds: f64,
    /// The mean of each task objective over the whole pool selection chose from (parents and
    /// children; generation 0: the initial population): the parents' means less this is what
    /// one generation's selection adds, noise included.
    pub pool_means: Vec<f64>,
}

/// The whole evolving state of a run after some generation: what a checkpoint holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// The last generation completed (0: the initial population was evaluated).
    pub generation: u32,
    pub parents: Vec<Individual>,
    pub innovations: Innovations,
    pub goals: GoalState,
    /// Which objectives count in the next generation's selection (task objectives, then
    /// diversity): set after this generation's goal update (see [`next_active`]).
    pub active: Vec<bool>,
    pub episodes_total: u64,
    pub monster_steps_total: u64,
}

impl RunState {
    /// Generation 0: the Feature Selective population, evaluated at the first level.
    pub fn initial(
        cfg: &RunConfig,
        parallel: impl Into<crate::evaluate::Execution>,
    ) -> Result<(RunState, GenerationReport), FieldError> {
        let objectives = cfg.objectives();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(cfg.seed, 0, INIT_STREAM));
        let mut innovations = Innovations::new(n_inputs());
        let genomes: Vec<Genome> = (0..cfg.population)
            .map(|_| {
                Genome::feature_selective(
                    n_inputs(),
                    cfg.network.modes,
                    cfg.network.preference,
                    cfg.network.arbitration,
                    &mut rng,
                    &mut innovations,
                )
            })
            .collect();
        let refs: Vec<&Genome> = genomes.iter().collect();
        let ev = evaluate(cfg, &refs, cfg.levels[0], 0, parallel.into())?;
        let mut parents: Vec<Individual> = genomes
            .into_iter()
            .zip(ev.scores.into_iter().zip(ev.mode_usage))
            .map(Individual::scored)
            .collect();
        set_diversity(cfg, &mut parents, objectives.len(), 0)?;
        let mut goals = GoalState::new(&objectives, cfg.levels.len());
        let judged = goals.goals.clone();
        let up = goals.advance(
            &mean_scores(&parents, objectives.len()),
            &best_scores(&parents, objectives.len()),
            cfg.tug.raise(),
            cfg.alpha,
            0,
        );
        let active = next_active(cfg, &goals);
        let report = GenerationReport {
            episodes: ev.episodes,
            monster_steps: ev.monster_steps,
            non_finite_outputs: ev.non_finite_outputs,
            level_beaten: up.level_beaten,
            active: vec![true; active.len()],
            goals: judged,
            averages: up.averages.clone(),
            goal_changes: up.raised,
            sim_seconds: ev.sim_seconds,
            pool_means: mean_scores(&parents, objectives.len()),
        };
        let state = RunState {
            generation: 0,
            parents,
            innovations,
            goals,
            active,
            episodes_total: ev.episodes as u64,
            monster_steps_total: ev.monster_steps,
        };
        Ok((state, report))
    }

    /// Whether a state read back from a checkpoint fits this configuration: the parents, their
    /// scores and mode counts, the goals and levels, the active objectives, the generation and
    /// the innovation counters all have the sizes and ranges the configuration gives them.
    /// (A checkpoint whose checksum holds can still have been edited by hand, or the run
    /// folder's `config.ron` changed after it was written.) Returns the first misfit, as
    /// `(field, what is wrong)`.
    pub fn check(&self, cfg: &RunConfig) -> Result<(), (String, String)> {
        let n_obj = cfg.objective_names().len();
        let n_task = cfg.objectives().len();
        let misfit = |field: &str, what: String| Err((field.to_string(), what));
        if self.generation > cfg.generations {
            return misfit(
                "state.generation",
                format!(
                    "{} is beyond the configuration's cap of {} generations",
                    self.generation, cfg.generations
                ),
            );
        }
        if self.parents.len() != cfg.population {
            return misfit(
                "state.parents",
                format!(
                    "{} parents; the configuration's population is {}",
                    self.parents.len(),
                    cfg.population
                ),
            );
        }
        let mut max_node = 0u32;
        let mut max_link = None::<u64>;
        for (i, p) in self.parents.iter().enumerate() {
            if let Err(e) = p.genome.validate(n_inputs()) {
                return misfit(&format!("state.parents[{i}].genome.{}", e.field), e.message);
            }
            if p.scores.len() != n_obj {
                return misfit(
                    &format!("state.parents[{i}].scores"),
                    format!(
                        "{} scores; the configuration has {n_obj} objectives ({})",
                        p.scores.len(),
                        cfg.objective_names().join(", ")
                    ),
                );
            }
            if p.mode_usage.len() != p.genome.modes.len() {
                return misfit(
                    &format!("state.parents[{i}].mode_usage"),
                    format!(
                        "{} counts for a genome of {} modes",
                        p.mode_usage.len(),
                        p.genome.modes.len()
                    ),
                );
            }
            max_node = p.genome.nodes.iter().map(|n| n.id).fold(max_node, u32::max);
            max_link = p
                .genome
                .links
                .iter()
                .map(|l| l.innovation)
                .max()
                .max(max_link);
        }
        // Room for every node id a run can add (a genome holds at most `MAX_NODES`).
        let node_room = crate::genome::Innovations::NODE_ROOM;
        if self.innovations.next_node <= max_node || self.innovations.next_node > node_room {
            return misfit(
                "state.innovations.next_node",
                format!(
                    "{} must be above every node id of the parents ({max_node}) and at most {node_room}",
                    self.innovations.next_node
                ),
            );
        }
        if max_link.is_some_and(|m| self.innovations.next_link <= m)
            || self.innovations.next_link > crate::genome::Innovations::LINK_ROOM
        {
            return misfit(
                "state.innovations.next_link",
                format!(
                    "{} must be above every link innovation of the parents and at most {}",
                    self.innovations.next_link,
                    crate::genome::Innovations::LINK_ROOM
                ),
            );
        }
        if self.active.len() != n_obj {
            return misfit(
                "state.active",
                format!("{} flags for {n_obj} objectives", self.active.len()),
            );
        }
        let g = &self.goals;
        for (field, len) in [
            ("goals", g.goals.len()),
            ("minimums", g.minimums.len()),
            ("averages", g.averages.len()),
            ("means", g.means.len()),
            ("achieved", g.achieved.len()),
        ] {
            if len != n_task {
                return misfit(
                    &format!("state.goals.{field}"),
                    format!("{len} values for {n_task} task objectives"),
                );
            }
        }
        let levels = cfg.levels.len();
        if g.beaten_at.len() != levels {
            return misfit(
                "state.goals.beaten_at",
                format!("{} entries for {levels} levels", g.beaten_at.len()),
            );
        }
        if g.level >= levels {
            return misfit(
                "state.goals.level",
                format!("{} is not a level: the configuration has {levels}", g.level),
            );
        }
        if let Some((l, at)) = g
            .beaten_at
            .iter()
            .enumerate()
            .find_map(|(l, b)| b.filter(|&at| at > self.generation).map(|at| (l, at)))
        {
            return misfit(
                &format!("state.goals.beaten_at[{l}]"),
                format!(
                    "generation {at} is after the checkpoint's generation {}",
                    self.generation
                ),
            );
        }
        let all_beaten = g.beaten_at.iter().all(Option::is_some);
        if g.success != all_beaten {
            return misfit(
                "state.goals.success",
                format!(
                    "{}, but {} of the {levels} levels have a `beaten_at`: success is every level \
                     beaten",
                    g.success,
                    g.beaten_at.iter().filter(|b| b.is_some()).count()
                ),
            );
        }
        if g.raises > 0 && cfg.tug.raise().is_none() {
            return misfit(
                "state.goals.raises",
                format!(
                    "{}, but the configuration's TUG never raises goals (only open-ended TUG \
                     does)",
                    g.raises
                ),
            );
        }
        Ok(())
    }

    /// Whether the run has ended: success (unless open-ended), or the generation cap.
    pub fn done(&self, cfg: &RunConfig) -> bool {
        (self.goals.success && cfg.tug.raise().is_none()) || self.generation >= cfg.generations
    }

    /// The opponent speed of the current level.
    pub fn level_speed(&self, cfg: &RunConfig) -> f32 {
        cfg.levels[self.goals.level]
    }

    /// Whether the next generation plays its parents again: always under
    /// [`Parents::Reevaluate`], and under [`Parents::Keep`] when the last generation raised the
    /// level (the parents' scores were earned at the level before).
    pub fn replays_parents(&self, cfg: &RunConfig) -> bool {
        let level = self.goals.level;
        cfg.parents == Parents::Reevaluate
            || (level > 0 && self.goals.beaten_at[level - 1] == Some(self.generation))
    }

    /// The next generation's children, in order; the innovation counters advance. A pure
    /// function of the state and the configuration (its generator is the next generation's
    /// `MUTATION_STREAM`), so a test can rebuild a generation's batch.
    pub fn breed(&mut self, cfg: &RunConfig) -> Result<Vec<Genome>, FieldError> {
        let g = self.generation + 1;
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(cfg.seed, g, MUTATION_STREAM));
        let from = child_parents(cfg, &self.parents, &self.active, &mut rng);
        let mut children: Vec<Genome> = Vec::with_capacity(from.len());
        for &p in &from {
            let mut child = self.parents[p].genome.clone();
            // The parent's mode usage from its evaluation drives the restriction and deletion.
            let usage = &self.parents[p].mode_usage;
            child.mutate(&cfg.mutation, usage, &mut rng, &mut self.innovations);
            children.push(child);
        }
        // Ids that ran out may have repeated: stop before any such child is played (the last
        // checkpoint, from the generation before, stays as it was).
        if let Some(why) = self.innovations.exhausted() {
            return Err(FieldError::new("state.innovations", why));
        }
        Ok(children)
    }

    /// The genomes the next generation plays, in the order of its batch, given its children:
    /// parents and children together (ordered by subpopulation under subpopulations) when
    /// [`RunState::replays_parents`], else the children alone.
    pub fn batch<'a>(&'a self, cfg: &RunConfig, children: &'a [Genome]) -> Vec<&'a Genome> {
        if !self.replays_parents(cfg) {
            return children.iter().collect();
        }
        let both: Vec<&Genome> = self
            .parents
            .iter()
            .map(|p| &p.genome)
            .chain(children.iter())
            .collect();
        pool_order(cfg, self.parents.len())
            .iter()
            .map(|&i| both[i])
            .collect()
    }

    /// One generation: children, their evaluation (with the parents, see
    /// [`RunState::replays_parents`]), (mu + lambda) survival, goals.
    pub fn step(
        &mut self,
        cfg: &RunConfig,
        parallel: impl Into<crate::evaluate::Execution>,
    ) -> Result<GenerationReport, FieldError> {
        let parallel: crate::evaluate::Execution = parallel.into();
        let g = self.generation + 1;
        let n_obj = self.goals.goals.len();
        let n = self.parents.len();
        let children = self.breed(cfg)?;
        let speed = self.level_speed(cfg);
        let replay = self.replays_parents(cfg);
        let ev = {
            let batch = self.batch(cfg, &children);
            evaluate(cfg, &batch, speed, g, parallel)?
        };
        let report = (
            ev.episodes,
            ev.monster_steps,
            ev.non_finite_outputs,
            ev.sim_seconds,
        );
        let order = pool_order(cfg, n);
        let mut pool: Vec<Individual> = if replay {
            let mut both: Vec<Option<Genome>> = std::mem::take(&mut self.parents)
                .into_iter()
                .map(|p| Some(p.genome))
                .chain(children.into_iter().map(Some))
                .collect();
            order
                .iter()
                .map(|&i| both[i].take().expect("placed once"))
                .zip(ev.scores.into_iter().zip(ev.mode_usage))
                .map(Individual::scored)
                .collect()
        } else {
            let mut pool = std::mem::take(&mut self.parents);
            pool.extend(
                children
                    .into_iter()
                    .zip(ev.scores.into_iter().zip(ev.mode_usage))
                    .map(Individual::scored),
            );
            if cfg.teams == Teams::Subpopulations {
                let mut slots: Vec<Option<Individual>> = pool.into_iter().map(Some).collect();
                pool = order
                    .iter()
                    .map(|&i| slots[i].take().expect("placed once"))
                    .collect();
            }
            pool
        };
        set_diversity(cfg, &mut pool, n_obj, g)?;
        let pool_means = mean_scores(&pool, n_obj);
        let scores: Vec<Vec<f64>> = pool.iter().map(|i| i.scores.clone()).collect();
        let active = std::mem::take(&mut self.active);
        let keep = select(cfg, &scores, &active, cfg.population);
        let mut slots: Vec<Option<Individual>> = pool.into_iter().map(Some).collect();
        self.parents = keep
            .iter()
            .map(|&i| slots[i].take().expect("kept once"))
            .collect();
        let judged = self.goals.goals.clone();
        let up = self.goals.advance(
            &mean_scores(&self.parents, n_obj),
            &best_scores(&self.parents, n_obj),
            cfg.tug.raise(),
            cfg.alpha,
            g,
        );
        self.active = next_active(cfg, &self.goals);
        self.generation = g;
        self.episodes_total += report.0 as u64;
        self.monster_steps_total = self.monster_steps_total.saturating_add(report.1);
        Ok(GenerationReport {
            episodes: report.0,
            monster_steps: report.1,
            non_finite_outputs: report.2,
            level_beaten: up.level_beaten,
            active,
            goals: judged,
            averages: up.averages.clone(),
            goal_changes: up.raised,
            sim_seconds: report.3,
            pool_means,
        })
    }
}
