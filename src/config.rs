//! A run's configuration (RON): population, teams, selection, levels, mutation and the task.
//! Unknown fields are rejected; every error names the file, the line or the field.

use crate::genome::{MutationRates, NetworkConfig};
use crate::load::{UserError, parse_ron, read_text};
use mmevo_systems::{BattleConfig, FieldError, ObjectiveSpec, Task, check_int, check_range};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How teams are formed (evolution.md, "Teams").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Teams {
    /// A genome fills all 4 slots (team-level selection).
    Homogeneous,
    /// The population is shuffled once per evaluation and cut into teams of 4.
    Heterogeneous,
    /// One subpopulation per team slot (population / 4 members each, parents ordered by
    /// subpopulation): a team takes one member of each, every member plays `evaluations` teams
    /// with random partners, and each subpopulation is selected on its own members' scores.
    Subpopulations,
}

/// What an individual of a heterogeneous team is credited with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Credit {
    /// The team's scores (the source's choice).
    #[default]
    Team,
    /// Its own damage received and time alive; damage dealt stays the team's.
    Own,
}

/// Largest generation cap a configuration (or `--generations`) may give.
pub const MAX_GENERATIONS: u32 = 10_000_000;

/// Largest z-score weight in magnitude: a z-score is at most the square root of the pool's
/// size, so weighted sums of up to a few hundred objectives stay finite.
pub const MAX_Z_WEIGHT: f64 = 1e300;

/// Survival selection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Selection {
    /// NSGA-II: non-dominated fronts, then crowding distance.
    Nsga2,
    /// Weighted sum of per-objective z-scores, one weight per objective. Left out, the weights
    /// are the source's for the Fight objectives (evolution.md): 2.0, 1.0, 0.5.
    ZScores {
        #[serde(default = "source_z_weights")]
        weights: Vec<f64>,
    },
}

/// The source's z-score weights: damage dealt 2.0, damage received 1.0, time alive 0.5.
pub fn source_z_weights() -> Vec<f64> {
    vec![2.0, 1.0, 0.5]
}

/// How children are made from the parents.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Children {
    /// Every parent is cloned and mutated once (the source: no selection pressure here).
    #[default]
    CloneEach,
    /// Binary tournament on (rank, crowding) for NSGA-II, on fitness for z-scores.
    Tournament,
}

/// What happens to the parents' scores from one generation to the next (evolution.md,
/// "Selection").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parents {
    /// Every generation the parents are played again with the children, in one batch, with
    /// fresh trials at the current level; selection uses only those scores. Scores are noisy,
    /// and a kept score lets a lucky or obsolete genome survive forever.
    #[default]
    Reevaluate,
    /// For comparison only: a parent keeps the scores of its last evaluation while the level
    /// stays the same, and children are played among themselves. Every parent is still played
    /// again in the first generation after a level change, so scores earned at two levels are
    /// never compared. Biased toward lucky trials (`mmevo run` warns).
    Keep,
}

/// Objective management (evolution.md, "TUG"): which objectives count in selection, and what
/// all goals achieved at the last level does.
///
/// Under TUG the mask of active objectives is updated once per generation, right after that
/// generation's goal update, and is used by the *next* generation's selection (and its
/// tournament, if any): an objective is active while its goal is not achieved. A generation in
/// which every goal is achieved (reached together or one after another) raises the level, the
/// goals (open-ended, last level) or ends the run, and makes every objective active again, so
/// the mask is never empty. The behavioural-diversity objective has no goal and is always active.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Tug {
    /// Every objective is always active; all goals achieved at the last level ends the run.
    #[default]
    Off,
    /// TUG: objectives whose goals are achieved leave dominance, crowding and z-scores.
    On,
    /// TUG, and at the last level all goals achieved raises every goal instead of ending the
    /// run: the averages reset and evolution goes on until the generation cap.
    OpenEnded {
        #[serde(default)]
        raise: GoalRaise,
    },
}

impl Tug {
    /// Whether objectives are switched off when their goals are achieved.
    pub fn targets_unachieved(&self) -> bool {
        !matches!(self, Tug::Off)
    }

    /// How goals rise at the last level, when the run is open-ended.
    pub fn raise(&self) -> Option<&GoalRaise> {
        match self {
            Tug::OpenEnded { raise } => Some(raise),
            _ => None,
        }
    }
}

/// How open-ended TUG raises the goals once all are achieved at the last level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum GoalRaise {
    /// Each goal rises by `fraction * (best score among the parents - goal)` (spec: 0.3).
    TowardBest { fraction: f64 },
    /// Each goal rises by a fixed increment, one per task objective.
    Fixed { increments: Vec<f64> },
}

impl Default for GoalRaise {
    fn default() -> Self {
        GoalRaise::TowardBest { fraction: 0.3 }
    }
}

/// The behavioural-diversity objective (evolution.md, "Behavioural diversity").
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Diversity {
    /// No diversity objective.
    #[default]
    Off,
    /// An extra objective `diversity`, appended after the task objectives: the distance of a
    /// genome's behaviour on a random syllabus of `syllabus` input vectors to the others'.
    Behaviour {
        #[serde(default = "default_syllabus")]
        syllabus: usize,
        #[serde(default)]
        distance: DiversityDistance,
    },
}

/// Which distance to the other behaviour vectors is a genome's diversity score.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DiversityDistance {
    /// The mean Euclidean distance to every other genome among parents and children.
    #[default]
    Mean,
    /// The Euclidean distance to the nearest other genome.
    Nearest,
}

/// Fresh evaluations per final parent in a run's fresh check (`fresh_episodes`), and per genome
/// in `mmevo evaluate --genome`, when none are asked for.
pub const DEFAULT_FRESH_EPISODES: usize = 10;

/// The name of the diversity objective in records.
pub const DIVERSITY_OBJECTIVE: &str = "diversity";

/// A run: everything that, with the seed, determines its result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Shown in reports.
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub seed: u64,
    /// The generation cap.
    #[serde(default = "default_generations")]
    pub generations: u32,
    /// `mu = lambda`: parents kept and children made per generation.
    #[serde(default = "default_population")]
    pub population: usize,
    pub teams: Teams,
    #[serde(default)]
    pub credit: Credit,
    /// Evaluations (teams or trials) per individual.
    #[serde(default = "default_evaluations")]
    pub evaluations: usize,
    /// Fresh evaluations per final parent in the fresh check at the end of the run (see
    /// `fresh`): not part of any training trial.
    #[serde(default = "default_fresh_episodes")]
    pub fresh_episodes: usize,
    pub selection: Selection,
    #[serde(default)]
    pub children: Children,
    /// Whether parents are played again every generation [reevaluate] or keep their scores
    /// within a level [keep].
    #[serde(default)]
    pub parents: Parents,
    /// Tasks of one evaluation: `[fight]` is the Battle domain, `[fight, flight]` Fight or Flight.
    #[serde(default = "default_tasks")]
    pub tasks: Vec<Task>,
    /// Opponent speeds of the incremental levels, as fractions of the monsters' speed.
    #[serde(default = "default_levels")]
    pub levels: Vec<f32>,
    /// Weight of the newest generation in the recency-weighted averages.
    #[serde(default = "default_alpha")]
    pub alpha: f64,
    /// Objective management: off, TUG or open-ended TUG.
    #[serde(default)]
    pub tug: Tug,
    /// The optional behavioural-diversity objective.
    #[serde(default)]
    pub diversity: Diversity,
    #[serde(default)]
    pub mutation: MutationRates,
    /// How genomes start: modes, arbitration, preference outputs (default: one mode).
    #[serde(default)]
    pub network: NetworkConfig,
    #[serde(default)]
    pub battle: BattleConfig,
}

fn default_generations() -> u32 {
    1000
}
fn default_population() -> usize {
    52
}
fn default_fresh_episodes() -> usize {
    DEFAULT_FRESH_EPISODES
}
fn default_evaluations() -> usize {
    3
}
fn default_tasks() -> Vec<Task> {
    vec![Task::Fight]
}
fn default_levels() -> Vec<f32> {
    vec![0.0, 0.4, 0.8, 0.9, 0.95, 1.0]
}
fn default_alpha() -> f64 {
    0.15
}
/// Largest population with a diversity objective (see [`RunConfig::validate`]).
pub const MAX_DIVERSITY_POPULATION: u64 = 8_192;
/// Largest population^2 x syllabus x tasks with a diversity objective: about a minute of
/// distance arithmetic per generation on one core.
pub const MAX_DIVERSITY_WORK: u64 = 100_000_000_000;

fn default_syllabus() -> usize {
    10
}

impl RunConfig {
    /// The objectives of one evaluation: each task's objectives in task order.
    pub fn objectives(&self) -> Vec<ObjectiveSpec> {
        self.tasks
            .iter()
            .flat_map(|t| t.objectives(&self.battle))
            .collect()
    }

    /// The names of every objective selection sees: the task objectives, then `diversity` if
    /// it is on (it has no goal).
    pub fn objective_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.objectives().into_iter().map(|o| o.name).collect();
        if self.diversity != Diversity::Off {
            names.push(DIVERSITY_OBJECTIVE.to_string());
        }
        names
    }

    pub fn validate(&self) -> Result<(), FieldError> {
        self.battle
            .validate()
            .map_err(|e| FieldError::new(format!("battle.{}", e.field), e.message))?;
        self.mutation
            .validate()
            .map_err(|e| FieldError::new(format!("mutation.{}", e.field), e.message))?;
        self.network.validate(&self.mutation)?;
        check_int(
            "generations",
            self.generations as i128,
            0,
            MAX_GENERATIONS as i64,
        )?;
        check_int("population", self.population as i128, 1, 1_000_000)?;
        check_int("evaluations", self.evaluations as i128, 1, 10_000)?;
        check_int("fresh_episodes", self.fresh_episodes as i128, 1, 10_000)?;
        if self.teams != Teams::Homogeneous && !self.population.is_multiple_of(4) {
            return Err(FieldError::new(
                "population",
                format!(
                    "{} does not divide into teams of 4: {} teams need a multiple of 4",
                    self.population,
                    if self.teams == Teams::Heterogeneous {
                        "heterogeneous"
                    } else {
                        "subpopulation"
                    }
                ),
            ));
        }
        if self.tasks.is_empty() {
            return Err(FieldError::new("tasks", "at least one task is needed"));
        }
        for (i, t) in self.tasks.iter().enumerate() {
            if self.tasks[..i].contains(t) {
                return Err(FieldError::new(
                    format!("tasks[{i}]"),
                    format!("`{}` is listed twice", t.name()),
                ));
            }
        }
        if self.levels.is_empty() {
            return Err(FieldError::new("levels", "at least one level is needed"));
        }
        for (i, &l) in self.levels.iter().enumerate() {
            check_range(&format!("levels[{i}]"), l, 0.0, 1.0)?;
        }
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(FieldError::new(
                "alpha",
                format!("{} is out of range: allowed (0, 1]", self.alpha),
            ));
        }
        self.validate_objective_management()?;
        if let Selection::ZScores { weights } = &self.selection {
            let n = self.objective_names().len();
            if weights.len() != n {
                let default = if *weights == source_z_weights() {
                    " (the default weights, the source's 2.0, 1.0 and 0.5, are for the three \
                     Fight objectives)"
                } else {
                    ""
                };
                return Err(FieldError::new(
                    "selection.weights",
                    format!(
                        "{} weights for {n} objectives{default}: give one weight per objective, \
                         in the order {}",
                        weights.len(),
                        self.objective_names().join(", ")
                    ),
                ));
            }
            for (i, w) in weights.iter().enumerate() {
                if !w.is_finite() {
                    return Err(FieldError::new(
                        format!("selection.weights[{i}]"),
                        format!("{w} is not a finite number"),
                    ));
                }
                if w.abs() > MAX_Z_WEIGHT {
                    return Err(FieldError::new(
                        format!("selection.weights[{i}]"),
                        format!(
                            "{w:e} is beyond 1e300 in magnitude: the weighted sum of z-scores \
                             would overflow; only the weights' ratios matter, so scale them \
                             all down"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The `tug` and `diversity` fields.
    fn validate_objective_management(&self) -> Result<(), FieldError> {
        match self.tug.raise() {
            Some(GoalRaise::TowardBest { fraction }) if !(*fraction > 0.0 && *fraction <= 1.0) => {
                return Err(FieldError::new(
                    "tug.raise.fraction",
                    format!("{fraction} is out of range: allowed (0, 1]"),
                ));
            }
            Some(GoalRaise::Fixed { increments }) => {
                let n = self.objectives().len();
                if increments.len() != n {
                    return Err(FieldError::new(
                        "tug.raise.increments",
                        format!(
                            "{} increments for {n} task objectives: give one increment per task objective",
                            increments.len()
                        ),
                    ));
                }
                for (i, v) in increments.iter().enumerate() {
                    if !(v.is_finite() && *v >= 0.0) {
                        return Err(FieldError::new(
                            format!("tug.raise.increments[{i}]"),
                            format!("{v} is not allowed: an increment is a finite number >= 0"),
                        ));
                    }
                }
            }
            _ => {}
        }
        if let Diversity::Behaviour { syllabus, .. } = &self.diversity {
            check_int("diversity.syllabus", *syllabus as i128, 1, 10_000)?;
            // Each generation compares every pair of the pool (parents and children: twice
            // the population), keeping the (2 p)^2 distances: bounded so that a generation
            // fits in memory (2 GiB) and in minutes, not hours.
            let p = self.population as u64;
            if p > MAX_DIVERSITY_POPULATION {
                return Err(FieldError::new(
                    "population",
                    format!(
                        "{p} with a diversity objective: at most {MAX_DIVERSITY_POPULATION} (the \
                         pool's pairwise distances take (2 x population)^2 x 8 bytes)"
                    ),
                ));
            }
            let work = p * p * *syllabus as u64 * self.tasks.len() as u64;
            if work > MAX_DIVERSITY_WORK {
                return Err(FieldError::new(
                    "diversity.syllabus",
                    format!(
                        "{syllabus} input vectors for a population of {p} and {} task(s): \
                         population^2 x syllabus x tasks is {work}, at most \
                         {MAX_DIVERSITY_WORK} (each generation compares every pair of \
                         behaviours); use a shorter syllabus or a smaller population",
                        self.tasks.len()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// What in a valid configuration is most likely a mistake: a goal no trial can reach (so no
    /// level is ever beaten), levels that do not rise, z-score weights that are all 0. The
    /// run is made as configured; `mmevo run` and `mmevo experiment` print these first.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        let goals = &self.battle.goals;
        if self.tasks.contains(&Task::Fight) {
            if goals.time_alive > self.battle.steps as f32 {
                w.push(format!(
                    "battle.goals.time_alive is {}, but a trial lasts battle.steps = {} steps: \
                     no trial can reach the goal, so no level can be beaten",
                    goals.time_alive, self.battle.steps
                ));
            }
            if goals.damage_received > 0.0 {
                w.push(format!(
                    "battle.goals.damage_received is {}, but the objective is at most 0 (minus \
                     the damage taken): no level can be beaten",
                    goals.damage_received
                ));
            }
        }
        if let Some(i) = (1..self.levels.len()).find(|&i| self.levels[i] <= self.levels[i - 1]) {
            w.push(format!(
                "levels[{i}] is {} after {}: the levels do not rise, as incremental evolution's \
                 speeds usually do",
                self.levels[i],
                self.levels[i - 1]
            ));
        }
        if let Selection::ZScores { weights } = &self.selection
            && weights.iter().all(|&x| x == 0.0)
        {
            w.push("selection.weights are all 0: selection has no objective to prefer".into());
        }
        if self.parents == Parents::Keep {
            w.push(
                "parents is keep: a parent keeps the scores of its last evaluation within a \
                 level, so selection is biased toward genomes with lucky trials and the recorded \
                 means overstate what the parents do (they are played again only when the level \
                 changes); the spec's method is parents: reevaluate"
                    .into(),
            );
        }
        if self.credit == Credit::Own && self.teams == Teams::Homogeneous {
            w.push(
                "credit is own, but teams are homogeneous: one genome fills the team, so it is \
                 credited with the team's scores whatever credit says"
                    .into(),
            );
        }
        w
    }

    /// Prints [`RunConfig::warnings`] to standard error, each naming the file `path`.
    pub fn print_warnings(&self, path: &Path) {
        use std::io::Write as _;
        for w in self.warnings() {
            let _ = writeln!(std::io::stderr(), "warning: {}: {w}", path.display());
        }
    }

    /// Reads, parses and validates a run configuration.
    pub fn load(path: &Path) -> Result<RunConfig, UserError> {
        let text = read_text(path)?;
        let cfg: RunConfig = parse_ron(path, &text)?;
        cfg.validate().map_err(|e| UserError::field(path, &e))?;
        Ok(cfg)
    }

    /// The configuration as RON, as written into a run's folder.
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .expect("a run configuration serialises")
    }
}
