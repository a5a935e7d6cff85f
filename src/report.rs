//! A report of an experiment (experiments.md, "What a report shows"), made from the run folders
//! alone: nothing is re-run. `analyse` reads the folders; `write_report` writes `report.md` and
//! its figures (each as SVG and PNG).
//!
//! Only runs that ended (their `summary.json` exists) count; runs still going or stopped are
//! listed in the report and left out of every figure and test.

use crate::config::RunConfig;
use crate::experiment::{EXPERIMENT_FILE, Experiment, seed_of};
use crate::figures::{FONT, Figure, colour, panels, pe, write_both};
use crate::load::present;
use crate::load::{UserError, read_text, write_atomic};
use crate::run;
use crate::stats::{self, ChiTest, MedianTest};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What a run's `summary.json` says about its levels.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    pub success: bool,
    pub generations_run: u32,
    /// Per level: the generation at which it was beaten.
    pub beaten_at: Vec<Option<u32>>,
    /// The fresh check of the final parents (absent in summaries written without one).
    pub fresh: Option<crate::fresh::FreshCheck>,
}

impl RunSummary {
    /// The objectives whose goal the run claims (its recorded mean meets it) but whose fresh
    /// mean misses it.
    pub fn unheld_claims(&self) -> Vec<&str> {
        self.fresh
            .as_ref()
            .map_or(Vec::new(), |f| f.unheld_claims())
    }

    /// A success whose fresh means meet every goal.
    pub fn success_holds(&self) -> bool {
        self.success
            && self
                .fresh
                .as_ref()
                .is_some_and(|f| f.objectives.iter().all(|o| o.fresh_meets_goal))
    }
}

#[derive(Deserialize)]
struct SummaryFile {
    success: bool,
    generations_run: u32,
    levels: Vec<LevelFile>,
    #[serde(default)]
    fresh_check: Option<crate::fresh::FreshCheck>,
}

#[derive(Deserialize)]
struct LevelFile {
    beaten_at: Option<u32>,
    /// The level's speed (as `mmevo run` writes it; checked against the config when there).
    #[serde(default)]
    speed: Option<f64>,
}

/// One run folder as a report sees it.
#[derive(Clone, Debug)]
pub struct RunRecord {
    /// Its folder relative to the experiment's.
    pub folder: String,
    pub seed: u64,
    /// Its generation cap.
    pub cap: u32,
    /// `None` while the run has not ended.
    pub summary: Option<RunSummary>,
    /// Per row of `generations.csv`: the generation and each objective's parents' mean.
    pub means: Vec<(u32, Vec<f64>)>,
    /// The final parents' scores (`parents/scores.csv`), one row per parent.
    pub final_scores: Vec<Vec<f64>>,
}

impl RunRecord {
    pub fn ended(&self) -> bool {
        self.summary.is_some()
    }
}

/// One condition: its runs and what they share.
#[derive(Clone, Debug)]
pub struct ConditionData {
    pub name: String,
    pub folder: String,
    pub objectives: Vec<String>,
    /// The levels' opponent speeds.
    pub levels: Vec<f32>,
    /// The largest generation cap among its runs.
    pub cap: u32,
    pub runs: Vec<RunRecord>,
    /// Run folders listed in `experiment.ron` that hold no run.
    pub missing: Vec<String>,
}

impl ConditionData {
    /// The runs that ended.
    pub fn ended(&self) -> Vec<&RunRecord> {
        self.runs.iter().filter(|r| r.ended()).collect()
    }

    /// The runs that have not ended.
    pub fn unfinished(&self) -> Vec<&RunRecord> {
        self.runs.iter().filter(|r| !r.ended()).collect()
    }

    /// Ended runs that beat every level.
    pub fn successes(&self) -> usize {
        self.ended()
            .iter()
            .filter(|r| r.summary.as_ref().is_some_and(|s| s.success))
            .count()
    }

    /// The time to beat `level` of every ended run: the generation at which it was beaten, or
    /// infinity when it never was.
    pub fn times(&self, level: usize) -> Vec<f64> {
        self.ended()
            .iter()
            .map(|r| {
                r.summary
                    .as_ref()
                    .and_then(|s| s.beaten_at.get(level).copied().flatten())
                    .map_or(f64::INFINITY, |g| g as f64)
            })
            .collect()
    }

    /// How many ended runs had beaten `level` by each generation `0..=until`.
    pub fn beaten_curve(&self, level: usize, until: u32) -> Vec<u32> {
        let times = self.times(level);
        (0..=until)
            .map(|g| times.iter().filter(|&&t| t <= g as f64).count() as u32)
            .collect()
    }

    /// The mean over ended runs of the parents' mean of objective `j`, per generation, over the
    /// runs that recorded that generation.
    pub fn objective_means(&self, j: usize) -> Vec<(u32, f64, usize)> {
        let mut sums: Vec<(f64, usize)> = Vec::new();
        for r in self.ended() {
            for (g, m) in &r.means {
                let g = *g as usize;
                if sums.len() <= g {
                    sums.resize(g + 1, (0.0, 0));
                }
                if let Some(v) = m.get(j).filter(|v| v.is_finite()) {
                    sums[g].0 += v;
                    sums[g].1 += 1;
                }
            }
        }
        sums.iter()
            .enumerate()
            .filter(|(_, (_, n))| *n > 0)
            .map(|(g, (s, n))| (g as u32, s / *n as f64, *n))
            .collect()
    }

    /// Every ended run's final parents' scores, pooled.
    pub fn final_points(&self) -> Vec<Vec<f64>> {
        self.ended()
            .iter()
            .flat_map(|r| r.final_scores.iter().cloned())
            .collect()
    }
}

/// Generations spent at each level by a run that ended: the first level from generation 0 to
/// the generation it was beaten, each next one from there to its own; the level a run did not
/// beat lasts until the run ended (the cap), and the levels after it get 0.
pub fn generations_at_levels(s: &RunSummary) -> Vec<u32> {
    let mut out = Vec::with_capacity(s.beaten_at.len());
    let mut start = 0u32;
    let mut open = true;
    for b in &s.beaten_at {
        match (open, b) {
            (true, Some(g)) => {
                out.push(g.saturating_sub(start));
                start = *g;
            }
            (true, None) => {
                out.push(s.generations_run.saturating_sub(start));
                open = false;
            }
            (false, _) => out.push(0),
        }
    }
    out
}

/// All the data of a report.
#[derive(Clone, Debug)]
pub struct Analysis {
    pub dir: PathBuf,
    pub conditions: Vec<ConditionData>,
}

fn parse_summary(path: &Path, cfg: &RunConfig) -> Result<RunSummary, UserError> {
    let text = read_text(path)?;
    let s: SummaryFile = serde_json::from_str(&text)
        .map_err(|e| UserError::in_file(path, format!("not a run summary: {e}")))?;
    for (l, (level, want)) in s.levels.iter().zip(&cfg.levels).enumerate() {
        if let Some(speed) = level.speed
            && speed as f32 != *want
        {
            return Err(UserError::in_file(
                path,
                format!(
                    "field `levels[{l}].speed`: {speed}, but level {l}'s speed in the run's \
                     {} is {want}; `mmevo run` writes the config's speeds (was the file \
                     edited, or copied from another run?)",
                    run::CONFIG_FILE
                ),
            ));
        }
    }
    Ok(RunSummary {
        success: s.success,
        generations_run: s.generations_run,
        beaten_at: s.levels.iter().map(|l| l.beaten_at).collect(),
        fresh: s.fresh_check,
    })
}

/// Checks a run's `summary.json` against its `config.ron`: as `mmevo run` writes it, the run
/// stops at the generation cap at the latest, levels are beaten one after another (at most one
/// per generation, so at strictly rising generations, none after one not beaten), no level
/// after the generations run, and `success` says whether every level was beaten.
fn check_summary(path: &Path, s: &RunSummary, cfg: &RunConfig) -> Result<(), UserError> {
    let bad = |field: &str, what: String| {
        Err(UserError::in_file(
            path,
            format!(
                "field `{field}`: {what}; `mmevo run` writes no such summary (was the file \
                 edited, or copied from another run?)"
            ),
        ))
    };
    if s.beaten_at.len() != cfg.levels.len() {
        return Err(UserError::in_file(
            path,
            format!(
                "field `levels`: {} levels, but the run's config.ron has {}",
                s.beaten_at.len(),
                cfg.levels.len()
            ),
        ));
    }
    let cap = cfg.generations;
    if s.generations_run > cap {
        return bad(
            "generations_run",
            format!(
                "{} generations, beyond the run's cap of {cap} (`generations` in config.ron); \
                 a run ends at the cap at the latest",
                s.generations_run
            ),
        );
    }
    let mut previous: Option<(usize, u32)> = None;
    let mut first_unbeaten: Option<usize> = None;
    for (l, b) in s.beaten_at.iter().enumerate() {
        let field = format!("levels[{l}].beaten_at");
        match (*b, first_unbeaten) {
            (None, None) => first_unbeaten = Some(l),
            (None, Some(_)) => {}
            (Some(g), Some(u)) => {
                return bad(
                    &field,
                    format!(
                        "generation {g}, but level {u} before it was never beaten (null); \
                         levels are beaten in order"
                    ),
                );
            }
            (Some(g), None) => {
                if g > s.generations_run {
                    return bad(
                        &field,
                        format!(
                            "generation {g}, after the run's last generation \
                             (`generations_run` {})",
                            s.generations_run
                        ),
                    );
                }
                if let Some((p, at)) = previous
                    && g <= at
                {
                    return bad(
                        &field,
                        format!(
                            "generation {g}, not after level {p}'s generation {at}; levels are \
                             beaten in order, one generation after another"
                        ),
                    );
                }
                previous = Some((l, g));
            }
        }
    }
    match (s.success, first_unbeaten) {
        (true, Some(u)) => bad(
            "success",
            format!(
                "true, but level {u} was never beaten (`levels[{u}].beaten_at` is null); \
                 success means every level was beaten"
            ),
        ),
        (false, None) => bad(
            "success",
            "false, but every level has a `beaten_at`; success means every level was beaten"
                .to_string(),
        ),
        _ => Ok(()),
    }
}

/// Reads the `generation` column and the `<objective>_mean` columns of `generations.csv`,
/// checking the `level` and `level_speed` columns against the run's levels: one row per
/// generation, 0, 1, 2, ... in order, each cell read a number. Only a last line without its
/// line break, in a run that has not `ended`, is skipped: a row being written.
///
/// A generation's level is the number of levels beaten before it (the last level once every
/// one is beaten), so with the run's summary (`ended`) each row's level must be that count of
/// its `beaten_at`; without one, levels rise by at most one a row and never fall.
fn parse_generations(
    path: &Path,
    cfg: &RunConfig,
    ended: Option<&RunSummary>,
) -> Result<Vec<(u32, Vec<f64>)>, UserError> {
    let summary = ended;
    let ended = summary.is_some();
    let mut previous_level: Option<usize> = None;
    let objectives = cfg.objective_names();
    let cap = cfg.generations;
    let text = read_text(path)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| UserError::in_file(path, "empty: no header"))?
        .split(',')
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| UserError::in_file(path, format!("has no column `{name}`")))
    };
    let g_col = col("generation")?;
    let level_col = col("level")?;
    let speed_col = col("level_speed")?;
    let cols: Vec<usize> = objectives
        .iter()
        .map(|o| col(&format!("{o}_mean")))
        .collect::<Result<_, _>>()?;
    let n_lines = text.lines().count();
    let unterminated = !text.ends_with('\n');
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate() {
        let line_no = i + 2;
        if line.trim().is_empty() {
            continue;
        }
        if !ended && unterminated && line_no == n_lines {
            // The row a running (or killed) run was writing.
            continue;
        }
        let at = |what: String| Err(UserError::in_file(path, format!("line {line_no}: {what}")));
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != header.len() {
            return at(format!(
                "{} cells, but the header names {} columns",
                cells.len(),
                header.len()
            ));
        }
        let Ok(g) = cells[g_col].parse::<u32>() else {
            return at(format!(
                "`generation` is `{}`, not a generation number (a whole number from 0)",
                cells[g_col]
            ));
        };
        if g > cap {
            return Err(UserError::in_file(
                path,
                format!(
                    "line {line_no}: generation {g} is beyond the run's cap of {cap} generations"
                ),
            ));
        }
        let expected = rows.len() as u32;
        if g != expected {
            let before = match expected {
                0 => "it is the first row".to_string(),
                e => format!("the row before it is generation {}", e - 1),
            };
            return at(format!(
                "`generation` is {g}, but {before}; the rows are generations 0, 1, 2, ... in \
                 order, one row each"
            ));
        }
        let n_levels = cfg.levels.len();
        let level = match cells[level_col].parse::<usize>() {
            Ok(l) if l < n_levels => l,
            _ => {
                return at(format!(
                    "`level` is `{}`; the run's config.ron has {n_levels} levels, so it is a \
                     level index from 0 to {}",
                    cells[level_col],
                    n_levels - 1
                ));
            }
        };
        let speed = cfg.levels[level];
        if cells[speed_col].parse::<f32>() != Ok(speed) {
            return at(format!(
                "`level_speed` is `{}`, but level {level}'s speed in the run's config.ron is {speed}",
                cells[speed_col]
            ));
        }
        match summary {
            Some(s) => {
                let beaten = s
                    .beaten_at
                    .iter()
                    .filter(|b| b.is_some_and(|b| b < g))
                    .count();
                let expected = beaten.min(n_levels - 1);
                if level != expected {
                    return at(format!(
                        "generation {g} is at level {level}, but {}; a generation plays the \
                         level after the last one beaten before it, so level {expected}",
                        match beaten {
                            0 =>
                                format!("{} says no level was beaten before it", run::SUMMARY_FILE),
                            1 => format!("{} says 1 level was beaten before it", run::SUMMARY_FILE),
                            b => format!(
                                "{} says {b} levels were beaten before it",
                                run::SUMMARY_FILE
                            ),
                        }
                    ));
                }
            }
            None => match previous_level {
                None if level != 0 => {
                    return at(format!(
                        "generation {g} is at level {level}; every run starts at level 0"
                    ));
                }
                Some(p) if level < p || level > p + 1 => {
                    return at(format!(
                        "generation {g} is at level {level}, after a generation at level {p}; \
                         levels rise by at most one a generation and never fall"
                    ));
                }
                _ => {}
            },
        }
        previous_level = Some(level);
        let mut means = Vec::with_capacity(cols.len());
        for (o, &c) in objectives.iter().zip(&cols) {
            let Ok(v) = cells[c].parse::<f64>() else {
                return at(format!(
                    "`{o}_mean` is `{}`, not a number (a decimal number)",
                    cells[c]
                ));
            };
            // A run's means are over its parents, of finite scores: never NaN.
            if !plausible(v) {
                return Err(UserError::in_file(
                    path,
                    format!(
                        "line {line_no}: generation {g}: `{o}_mean` is {v}; a mean is a finite \
                         number, {PLAUSIBLE}"
                    ),
                ));
            }
            means.push(v);
        }
        rows.push((g, means));
    }
    Ok(rows)
}

/// The largest magnitude a score or mean of a run can have: objectives count damage and steps,
/// so anything near it was not written by a run (and would overflow the figures' axes).
const MAX_SCORE: f64 = 1e15;
const PLAUSIBLE: &str = "at most 1e15 in magnitude";

/// Whether `v` can be a value a run wrote: finite and within [`MAX_SCORE`] (never NaN).
fn plausible(v: f64) -> bool {
    v.abs() <= MAX_SCORE
}

/// Reads `parents/scores.csv`: the header `parent,<objectives...>` as the run writes it, then
/// one row per parent, numbered 0, 1, ... in order, `population` rows.
fn parse_scores(
    path: &Path,
    objectives: &[String],
    population: usize,
) -> Result<Vec<Vec<f64>>, UserError> {
    let text = read_text(path)?;
    let mut lines = text.lines().enumerate();
    let want = std::iter::once("parent")
        .chain(objectives.iter().map(String::as_str))
        .collect::<Vec<_>>()
        .join(",");
    match lines.next() {
        Some((_, h)) if h == want => {}
        Some((_, h)) => {
            return Err(UserError::in_file(
                path,
                format!(
                    "line 1: the header is `{}`, but this run's objectives make it `{want}`",
                    h.escape_debug()
                ),
            ));
        }
        None => {
            return Err(UserError::in_file(
                path,
                format!("is empty: it should start with the header `{want}`"),
            ));
        }
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let mut cells = line.split(',');
        let parent = cells.next().unwrap_or("");
        if parent != out.len().to_string() {
            return Err(UserError::in_file(
                path,
                format!(
                    "line {}: the parent is `{}`, but the rows number the parents 0, 1, ... \
                     in order, so this one is {}",
                    i + 1,
                    parent.escape_debug(),
                    out.len()
                ),
            ));
        }
        let mut v = Vec::with_capacity(objectives.len());
        for (k, c) in cells.enumerate() {
            let name = objectives.get(k).map_or("(no objective)", String::as_str);
            let Ok(x) = c.parse::<f64>() else {
                return Err(UserError::in_file(
                    path,
                    format!(
                        "line {}: `{name}` is `{}`, not a number",
                        i + 1,
                        c.escape_debug()
                    ),
                ));
            };
            if !plausible(x) {
                return Err(UserError::in_file(
                    path,
                    format!(
                        "line {}: `{name}` is {x}; scores are finite and {PLAUSIBLE}",
                        i + 1
                    ),
                ));
            }
            v.push(x);
        }
        if v.len() != objectives.len() {
            return Err(UserError::in_file(
                path,
                format!(
                    "line {}: {} scores, expected {} (one per objective)",
                    i + 1,
                    v.len(),
                    objectives.len()
                ),
            ));
        }
        if out.len() == population {
            return Err(UserError::in_file(
                path,
                format!(
                    "line {}: more than {population} parents, but the run's population is \
                     {population}",
                    i + 1
                ),
            ));
        }
        out.push(v);
    }
    if out.len() != population {
        return Err(UserError::in_file(
            path,
            format!(
                "has {} parents, but the run's population is {population}: a run writes one \
                 row per parent",
                out.len()
            ),
        ));
    }
    Ok(out)
}

/// Reads one run folder; `Ok(None)` when it holds no run (no `config.ron`).
pub fn read_run(root: &Path, rel: &str) -> Result<Option<(RunConfig, RunRecord)>, UserError> {
    let dir = root.join(rel);
    let cfg_path = dir.join(run::CONFIG_FILE);
    if !present(&cfg_path)? {
        // A run not started yet has no files; one with records but no config was damaged.
        let records = [
            run::SUMMARY_FILE,
            run::GENERATIONS_FILE,
            run::CHECKPOINT_FILE,
        ];
        let mut held = None;
        for f in records {
            if present(&dir.join(f))? {
                held = Some(f);
                break;
            }
        }
        if let Some(f) = held {
            return Err(UserError::in_file(
                &cfg_path,
                format!(
                    "is missing, but the run's folder holds its {f}: every run writes its \
                     configuration there first, and the report needs it to read the records; \
                     restore the file or move the run folder out of the experiment"
                ),
            ));
        }
        return Ok(None);
    }
    let cfg = RunConfig::load(&cfg_path)?;
    let objectives = cfg.objective_names();
    let summary_path = dir.join(run::SUMMARY_FILE);
    let summary = if present(&summary_path)? {
        let s = parse_summary(&summary_path, &cfg)?;
        check_summary(&summary_path, &s, &cfg)?;
        Some(s)
    } else {
        None
    };
    let gen_path = dir.join(run::GENERATIONS_FILE);
    let means = if present(&gen_path)? {
        parse_generations(&gen_path, &cfg, summary.as_ref())?
    } else if summary.is_some() {
        return Err(UserError::in_file(
            &gen_path,
            format!(
                "is missing, but the run ended ({} exists): every run records its generations \
                 there, and the report's objective means need them; restore the file or move \
                 the run folder out of the experiment",
                run::SUMMARY_FILE
            ),
        ));
    } else {
        Vec::new()
    };
    if let Some(s) = &summary {
        // An ended run recorded every generation it ran.
        let last = means.last().map(|(g, _)| *g);
        if last != Some(s.generations_run) {
            return Err(UserError::in_file(
                &gen_path,
                format!(
                    "{}, but the run's {} says `generations_run` is {}: an ended run has one \
                     row per generation, 0 to {}",
                    match last {
                        Some(g) => format!("its rows end at generation {g}"),
                        None => "it has no rows".to_string(),
                    },
                    run::SUMMARY_FILE,
                    s.generations_run,
                    s.generations_run
                ),
            ));
        }
    }
    let scores_path = dir.join("parents").join("scores.csv");
    let final_scores = if summary.is_none() {
        Vec::new()
    } else if present(&scores_path)? {
        parse_scores(&scores_path, &objectives, cfg.population)?
    } else {
        return Err(UserError::in_file(
            &scores_path,
            format!(
                "is missing, but the run ended ({} exists): every run writes its final \
                 parents' scores there before it ends, and the report's Pareto figure needs \
                 them; restore the file or move the run folder out of the experiment",
                run::SUMMARY_FILE
            ),
        ));
    };
    Ok(Some((
        cfg.clone(),
        RunRecord {
            folder: rel.to_string(),
            seed: cfg.seed,
            cap: cfg.generations,
            summary,
            means,
            final_scores,
        },
    )))
}

/// Conditions found by looking: every sub-folder of `dir` holding `seed-<k>` run folders.
fn scan(dir: &Path) -> Result<Experiment, UserError> {
    let mut conditions = Vec::new();
    let entries = std::fs::read_dir(dir)
        .map_err(|e| UserError::in_file(dir, format!("cannot read the folder: {e}")))?;
    let mut subs: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    subs.sort();
    for sub in subs {
        let folder = sub
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        let mut runs: Vec<String> = std::fs::read_dir(&sub)
            .map_err(|e| UserError::in_file(&sub, format!("cannot read the folder: {e}")))?
            .flatten()
            .filter(|e| {
                // A run folder, or one that lost its config (refused when read, not skipped).
                let p = e.path();
                [
                    run::CONFIG_FILE,
                    run::SUMMARY_FILE,
                    run::GENERATIONS_FILE,
                    run::CHECKPOINT_FILE,
                ]
                .iter()
                .any(|f| p.join(f).exists())
            })
            .map(|e| format!("{folder}/{}", e.file_name().to_string_lossy()))
            .filter(|r| seed_of(r).is_some())
            .collect();
        if runs.is_empty() {
            continue;
        }
        runs.sort_by_key(|r| seed_of(r).unwrap_or(u64::MAX));
        conditions.push(crate::experiment::Condition {
            name: folder.clone(),
            folder,
            config: String::new(),
            runs,
        });
    }
    Ok(Experiment {
        generations: None,
        conditions,
    })
}

/// Reads an experiment's folder: `experiment.ron` if it is there, otherwise every
/// `<condition>/seed-<k>` folder found.
pub fn analyse(dir: &Path) -> Result<Analysis, UserError> {
    if !dir.is_dir() {
        return Err(UserError::in_file(
            dir,
            if dir.exists() {
                "is a file, not a folder: give the experiment's folder (mmevo experiment --out)"
            } else {
                "does not exist: give the experiment's folder (mmevo experiment --out)"
            },
        ));
    }
    let index = if dir.join(EXPERIMENT_FILE).exists() {
        Experiment::load(dir)?
    } else {
        scan(dir)?
    };
    let mut conditions = Vec::new();
    let mut listed: std::collections::BTreeMap<String, String> = Default::default();
    for (i, c) in index.conditions.iter().enumerate() {
        if let Some(o) = index.conditions[..i].iter().find(|o| o.name == c.name) {
            return Err(UserError::in_file(
                dir,
                format!(
                    "the conditions of folders `{}` and `{}` are both named `{}`: a report tells \
                     conditions apart by name",
                    o.folder.escape_debug(),
                    c.folder.escape_debug(),
                    c.name.escape_debug()
                ),
            ));
        }
    }
    for c in &index.conditions {
        for rel in &c.runs {
            check_run_place(dir, rel, &c.name, &mut listed)?;
        }
    }
    for c in &index.conditions {
        // The first run's configuration, its seed aside: every run of a condition must match it.
        let mut first: Option<(String, serde_json::Value)> = None;
        let mut data = ConditionData {
            name: c.name.clone(),
            folder: c.folder.clone(),
            objectives: Vec::new(),
            levels: Vec::new(),
            cap: 0,
            runs: Vec::new(),
            missing: Vec::new(),
        };
        for rel in &c.runs {
            match read_run(dir, rel)? {
                None => data.missing.push(rel.clone()),
                Some((cfg, rec)) => {
                    check_same_condition(dir, rel, &c.name, &cfg, &mut first)?;
                    // experiment.ron names each condition as its configuration does.
                    let named = if cfg.name.is_empty() {
                        &c.folder
                    } else {
                        &cfg.name
                    };
                    if !c.config.is_empty() && *named != c.name {
                        return Err(UserError::in_file(
                            &dir.join(EXPERIMENT_FILE),
                            format!(
                                "the condition of folder `{}` is named `{}`, but its runs' {} \
                                 name it `{}`; restore the file (mmevo experiment writes the \
                                 configuration's name there)",
                                c.folder.escape_debug(),
                                c.name.escape_debug(),
                                run::CONFIG_FILE,
                                named.escape_debug()
                            ),
                        ));
                    }
                    if data.runs.is_empty() {
                        data.objectives = cfg.objective_names();
                        data.levels = cfg.levels.clone();
                        if c.config.is_empty() && !cfg.name.is_empty() {
                            data.name = cfg.name.clone();
                        }
                    } else if cfg.levels != data.levels || cfg.objective_names() != data.objectives
                    {
                        return Err(UserError(format!(
                            "{}: its levels or objectives differ from the other runs of condition `{}`",
                            dir.join(rel).display(),
                            c.name
                        )));
                    }
                    data.cap = data.cap.max(rec.cap);
                    data.runs.push(rec);
                }
            }
        }
        conditions.push(data);
    }
    if conditions.iter().all(|c| c.runs.is_empty()) {
        return Err(UserError(format!(
            "{}: no runs found; expected {EXPERIMENT_FILE} or <condition>/seed-<k>/ run folders (made by `mmevo experiment`)",
            dir.display()
        )));
    }
    Ok(Analysis {
        dir: dir.to_path_buf(),
        conditions,
    })
}

/// A run listed in an experiment must be a folder `<condition>/seed-<k>` inside it, listed once.
fn check_run_place(
    dir: &Path,
    rel: &str,
    condition: &str,
    listed: &mut std::collections::BTreeMap<String, String>,
) -> Result<(), UserError> {
    use std::path::Component;
    let path = Path::new(rel);
    let inside = !rel.is_empty() && path.components().all(|c| matches!(c, Component::Normal(_)));
    if !inside {
        return Err(UserError::in_file(
            &dir.join(EXPERIMENT_FILE),
            format!(
                "condition `{condition}` lists the run `{rel}`, which is not a folder inside the \
                 experiment's folder; runs are listed as <condition>/seed-<k>"
            ),
        ));
    }
    if seed_of(rel).is_none() {
        return Err(UserError::in_file(
            &dir.join(EXPERIMENT_FILE),
            format!(
                "condition `{condition}` lists the run `{rel}`, whose folder is not named \
                 seed-<k>; runs are listed as <condition>/seed-<k>"
            ),
        ));
    }
    if let Some(other) = listed.insert(rel.to_string(), condition.to_string()) {
        return Err(UserError::in_file(
            &dir.join(EXPERIMENT_FILE),
            format!(
                "the run `{rel}` is listed twice (in condition `{other}` and in `{condition}`); \
                 each run counts once"
            ),
        ));
    }
    Ok(())
}

/// A run's configuration must be that of the condition's first run, its seed aside, and its
/// seed the `k` of its folder `seed-<k>`: a run copied in from elsewhere is refused, naming the
/// first field that differs.
fn check_same_condition(
    dir: &Path,
    rel: &str,
    condition: &str,
    cfg: &RunConfig,
    first: &mut Option<(String, serde_json::Value)>,
) -> Result<(), UserError> {
    let path = dir.join(rel).join(run::CONFIG_FILE);
    if let Some(k) = seed_of(rel)
        && k != cfg.seed
    {
        return Err(UserError::in_file(
            &path,
            format!(
                "field `seed`: {}, but the run's folder is seed-{k}; each run of an experiment \
                 plays the seed its folder names (was the run copied in from elsewhere?)",
                cfg.seed
            ),
        ));
    }
    let mut value = serde_json::to_value(cfg).map_err(|e| UserError::in_file(&path, e))?;
    if let Some(m) = value.as_object_mut() {
        m.remove("seed");
    }
    match first {
        None => *first = Some((rel.to_string(), value)),
        Some((first_rel, want)) => {
            if let Some(field) = first_difference(want, &value, String::new()) {
                return Err(UserError::in_file(
                    &path,
                    format!(
                        "field `{field}` differs from the run `{first_rel}` of the same \
                         condition `{condition}`; the runs of a condition differ only in their \
                         seed (was the run copied in from another experiment?)"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The path of the first field where `a` and `b` differ (`None` when they are equal).
fn first_difference(a: &serde_json::Value, b: &serde_json::Value, at: String) -> Option<String> {
    use serde_json::Value;
    let join = |k: &str| {
        if at.is_empty() {
            k.to_string()
        } else {
            format!("{at}.{k}")
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, v) in x {
                match y.get(k) {
                    Some(w) => {
                        if let Some(f) = first_difference(v, w, join(k)) {
                            return Some(f);
                        }
                    }
                    None => return Some(join(k)),
                }
            }
            y.keys().find(|k| !x.contains_key(*k)).map(|k| join(k))
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (v, w))| first_difference(v, w, format!("{at}[{i}]"))),
        _ if a == b => None,
        _ => Some(if at.is_empty() { ".".into() } else { at }),
    }
}

/// The median tests of a pair of conditions, one per level they share, and the "End" test.
#[derive(Clone, Debug)]
pub struct PairTests {
    pub a: usize,
    pub b: usize,
    pub levels: Vec<MedianTest>,
    pub end: ChiTest,
}

/// The median tests of conditions `a` and `b`.
pub fn pair_tests(an: &Analysis, a: usize, b: usize) -> PairTests {
    let (ca, cb) = (&an.conditions[a], &an.conditions[b]);
    let n = ca.levels.len().min(cb.levels.len());
    let levels = (0..n)
        .map(|l| stats::median_test(&ca.times(l), &cb.times(l)))
        .collect();
    let end = stats::finished_test(
        ca.successes() as u64,
        ca.ended().len() as u64,
        cb.successes() as u64,
        cb.ended().len() as u64,
    );
    PairTests { a, b, levels, end }
}

impl Analysis {
    fn n_levels(&self) -> usize {
        self.conditions
            .iter()
            .map(|c| c.levels.len())
            .max()
            .unwrap_or(0)
    }

    fn cap(&self) -> u32 {
        self.conditions
            .iter()
            .map(|c| c.cap)
            .max()
            .unwrap_or(0)
            .max(1)
    }

    /// The label of level `l`: its speed when every condition agrees on it.
    fn level_label(&self, l: usize) -> String {
        let speeds: Vec<Option<f32>> = self
            .conditions
            .iter()
            .filter(|c| !c.runs.is_empty())
            .map(|c| c.levels.get(l).copied())
            .collect();
        match speeds.first().copied().flatten() {
            Some(s) if speeds.iter().all(|x| *x == Some(s)) => format!("speed {s}"),
            _ => format!("level {}", l + 1),
        }
    }

    /// The objectives every condition has, in the first condition's order.
    fn shared_objectives(&self) -> Vec<String> {
        let with_runs: Vec<&ConditionData> = self
            .conditions
            .iter()
            .filter(|c| !c.runs.is_empty())
            .collect();
        let Some(first) = with_runs.first() else {
            return Vec::new();
        };
        first
            .objectives
            .iter()
            .filter(|o| with_runs.iter().all(|c| c.objectives.contains(o)))
            .cloned()
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Figures

fn axis_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    if hi - lo < 1e-9 {
        return lo - 1.0..hi + 1.0;
    }
    // Halves first, so the padding cannot overflow, whatever the values.
    let pad = 0.1 * (0.5 * hi - 0.5 * lo);
    (lo - pad).max(-f64::MAX)..(hi + pad).min(f64::MAX)
}

fn title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    text: &str,
) -> Result<DrawingArea<DB, Shift>, String> {
    root.fill(&WHITE).map_err(pe)?;
    let (top, rest) = root.split_vertically(36);
    top.draw(&Text::new(
        text.to_string(),
        (12, 8),
        (FONT, 20).into_font().style(FontStyle::Bold),
    ))
    .map_err(pe)?;
    Ok(rest)
}

/// A title, then a legend of the conditions' colours in one row; returns the area below.
fn title_and_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    text: &str,
    an: &Analysis,
    dots: bool,
) -> Result<DrawingArea<DB, Shift>, String> {
    let rest = title(root, text)?;
    let (strip, rest) = rest.split_vertically(26);
    let mut x = 60i32;
    for (i, c) in an.conditions.iter().enumerate() {
        let col = colour(i);
        if dots {
            strip
                .draw(&Circle::new((x + 9, 12), 5, col.filled()))
                .map_err(pe)?;
        } else {
            strip
                .draw(&PathElement::new(
                    vec![(x, 12), (x + 20, 12)],
                    col.stroke_width(3),
                ))
                .map_err(pe)?;
        }
        let label = format!("{} ({} runs)", c.name, c.ended().len());
        strip
            .draw(&Text::new(label.clone(), (x + 26, 4), (FONT, 14)))
            .map_err(pe)?;
        let (w, _) = strip
            .estimate_text_size(&label, &(FONT, 14).into_text_style(&strip))
            .map_err(pe)?;
        x += 26 + w as i32 + 30;
    }
    Ok(rest)
}

/// Figure: runs that beat each speed by generation (the source's Figures 3 and 4).
pub struct BeatenFigure<'a>(pub &'a Analysis);

impl Figure for BeatenFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let rows = self.0.n_levels().div_ceil(3).max(1) as u32;
        (1200, 62 + 300 * rows)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let an = self.0;
        let area = title_and_legend(root, "Runs that beat each speed, by generation", an, false)?;
        let cap = an.cap();
        let y_max = an
            .conditions
            .iter()
            .map(|c| c.ended().len())
            .max()
            .unwrap_or(1)
            .max(1) as f64;
        for (l, panel) in panels(&area, an.n_levels(), 3).iter().enumerate() {
            let mut chart = ChartBuilder::on(panel)
                .caption(an.level_label(l), (FONT, 16))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(44)
                .build_cartesian_2d(0f64..cap as f64, 0f64..y_max * 1.05)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .light_line_style(LIGHT)
                .bold_line_style(BOLD)
                .x_labels(6)
                .y_labels((y_max as usize + 1).min(11))
                .x_label_formatter(&tick)
                .y_label_formatter(&|v| format!("{v:.0}"))
                .x_desc("generation")
                .y_desc("runs")
                .label_style((FONT, 12))
                .draw()
                .map_err(pe)?;
            for (i, c) in an.conditions.iter().enumerate() {
                if l >= c.levels.len() || c.ended().is_empty() {
                    continue;
                }
                let curve = c.beaten_curve(l, cap);
                // A step line: one point at each change.
                let mut pts = vec![(0.0, curve[0] as f64)];
                for g in 1..curve.len() {
                    if curve[g] != curve[g - 1] {
                        pts.push((g as f64, curve[g - 1] as f64));
                        pts.push((g as f64, curve[g] as f64));
                    }
                }
                pts.push((cap as f64, *curve.last().unwrap_or(&0) as f64));
                let col = colour(i);
                chart
                    .draw_series(LineSeries::new(pts, col.stroke_width(2)))
                    .map_err(pe)?;
            }
        }
        Ok(())
    }
}

/// The colour of level `l` of `n`: a discrete viridis ramp, light (slow) to dark (fast).
fn level_colour(l: usize, n: usize) -> RGBColor {
    const RAMP: [RGBColor; 6] = [
        RGBColor(253, 231, 37),
        RGBColor(122, 209, 81),
        RGBColor(34, 168, 132),
        RGBColor(42, 120, 142),
        RGBColor(65, 68, 135),
        RGBColor(68, 1, 84),
    ];
    if n <= RAMP.len() {
        // Spread the used colours over the whole ramp.
        let k = if n <= 1 {
            0
        } else {
            l * (RAMP.len() - 1) / (n - 1)
        };
        return RAMP[k.min(RAMP.len() - 1)];
    }
    let t = l as f64 / (n - 1) as f64 * (RAMP.len() - 1) as f64;
    let (i, f) = (t.floor() as usize, t.fract());
    let (a, b) = (RAMP[i.min(5)], RAMP[(i + 1).min(5)]);
    let lerp = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * f).round() as u8;
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// Mesh lines: faint minor, light major.
const LIGHT: RGBColor = RGBColor(246, 246, 246);
const BOLD: RGBColor = RGBColor(222, 222, 222);

/// An axis label with no more decimals than the tick spacing needs.
fn tick(v: &f64) -> String {
    let a = v.abs();
    if a >= 100.0 || v.fract().abs() < 1e-9 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// Figure: generations spent at each speed, one stacked bar per run (Figures 5 and 6).
pub struct SpeedsFigure<'a>(pub &'a Analysis);

impl Figure for SpeedsFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let n = self.0.conditions.len().max(1) as u32;
        (1200, 36 + 260 * n)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let an = self.0;
        let area = title(
            root,
            "Generations spent at each speed (one bar per run; unfinished runs reach the cap)",
        )?;
        let cap = an.cap() as f64;
        let n_levels = an.n_levels();
        let (w, _) = area.dim_in_pixel();
        let (area, legend) = area.split_horizontally(w.saturating_sub(130));
        for l in 0..n_levels {
            let y = 40 + 22 * l as i32;
            legend
                .draw(&Rectangle::new(
                    [(8, y - 7), (24, y + 7)],
                    level_colour(l, n_levels).filled(),
                ))
                .map_err(pe)?;
            legend
                .draw(&Text::new(an.level_label(l), (30, y - 7), (FONT, 13)))
                .map_err(pe)?;
        }
        for (i, panel) in panels(&area, an.conditions.len(), 1).iter().enumerate() {
            let c = &an.conditions[i];
            let runs = c.ended();
            let n = runs.len().max(1);
            let seeds: Vec<u64> = runs.iter().map(|r| r.seed).collect();
            let fmt = move |x: &f64| {
                let k = x.floor();
                if k >= 0.0 && (k as usize) < seeds.len() && (x - k - 0.5).abs() < 0.26 {
                    seeds[k as usize].to_string()
                } else {
                    String::new()
                }
            };
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!(
                        "{} ({} of {} runs succeeded)",
                        c.name,
                        c.successes(),
                        runs.len()
                    ),
                    (FONT, 16),
                )
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(50)
                .build_cartesian_2d(0f64..n as f64, 0f64..cap * 1.05)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .light_line_style(LIGHT)
                .bold_line_style(BOLD)
                .x_labels(4 * n + 1)
                .y_labels(6)
                .x_label_formatter(&fmt)
                .y_label_formatter(&tick)
                .x_desc("run (seed)")
                .y_desc("generations")
                .label_style((FONT, 11))
                .draw()
                .map_err(pe)?;
            for l in 0..n_levels {
                let col = level_colour(l, n_levels);
                let bars: Vec<Rectangle<(f64, f64)>> = runs
                    .iter()
                    .enumerate()
                    .filter_map(|(k, r)| {
                        let spent = generations_at_levels(r.summary.as_ref()?);
                        let y0: u32 = spent.iter().take(l).sum();
                        let h = *spent.get(l)?;
                        (h > 0).then(|| {
                            Rectangle::new(
                                [
                                    (k as f64 + 0.12, y0 as f64),
                                    (k as f64 + 0.88, (y0 + h) as f64),
                                ],
                                col.filled(),
                            )
                        })
                    })
                    .collect();
                chart.draw_series(bars).map_err(pe)?;
            }
        }
        Ok(())
    }
}

/// Figure: each objective's parents' mean over generations, averaged over runs, per condition.
pub struct ObjectivesFigure<'a>(pub &'a Analysis);

impl Figure for ObjectivesFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let rows = self.0.shared_objectives().len().div_ceil(3).max(1) as u32;
        (1200, 62 + 340 * rows)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let an = self.0;
        let area = title_and_legend(
            root,
            "Objective means over generations (mean over runs of the parents' mean)",
            an,
            false,
        )?;
        let objs = an.shared_objectives();
        let cap = an.cap() as f64;
        for (j, panel) in panels(&area, objs.len(), 3).iter().enumerate() {
            let series: Vec<Vec<(f64, f64)>> = an
                .conditions
                .iter()
                .map(|c| match c.objectives.iter().position(|o| *o == objs[j]) {
                    Some(k) => c
                        .objective_means(k)
                        .into_iter()
                        .map(|(g, m, _)| (g as f64, m))
                        .collect(),
                    None => Vec::new(),
                })
                .collect();
            let yr = axis_range(series.iter().flatten().map(|p| p.1));
            let mut chart = ChartBuilder::on(panel)
                .caption(objs[j].clone(), (FONT, 16))
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d(0f64..cap, yr)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .light_line_style(LIGHT)
                .bold_line_style(BOLD)
                .x_labels(6)
                .y_labels(8)
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .x_desc("generation")
                .y_desc("mean")
                .label_style((FONT, 12))
                .draw()
                .map_err(pe)?;
            for (i, pts) in series.into_iter().enumerate() {
                if pts.is_empty() {
                    continue;
                }
                let col = colour(i);
                chart
                    .draw_series(LineSeries::new(pts, col.stroke_width(2)))
                    .map_err(pe)?;
            }
        }
        Ok(())
    }
}

/// Indices of the points no other point dominates (every objective maximised).
pub fn non_dominated(points: &[Vec<f64>]) -> Vec<usize> {
    let dominates = |a: &[f64], b: &[f64]| {
        a.iter().zip(b).all(|(x, y)| x >= y) && a.iter().zip(b).any(|(x, y)| x > y)
    };
    (0..points.len())
        .filter(|&i| !points.iter().any(|q| dominates(q, &points[i])))
        .collect()
}

/// Figure: the final parents' scores, pairwise, per condition; the pooled non-dominated points
/// of each condition drawn large.
pub struct ParetoFigure<'a>(pub &'a Analysis);

impl ParetoFigure<'_> {
    fn pairs(&self) -> Vec<(usize, usize)> {
        let n = self.0.shared_objectives().len();
        (0..n)
            .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
            .collect()
    }
}

impl Figure for ParetoFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let rows = self.pairs().len().div_ceil(3).max(1) as u32;
        (1200, 62 + 380 * rows)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let an = self.0;
        let area = title_and_legend(
            root,
            "Final parents' scores (small: every final parent; large: each condition's non-dominated set)",
            an,
            true,
        )?;
        let objs = an.shared_objectives();
        let pairs = self.pairs();
        // Per condition: its points in shared-objective order, and its non-dominated set.
        let data: Vec<(Vec<Vec<f64>>, Vec<usize>)> = an
            .conditions
            .iter()
            .map(|c| {
                let idx: Vec<usize> = objs
                    .iter()
                    .filter_map(|o| c.objectives.iter().position(|x| x == o))
                    .collect();
                let pts: Vec<Vec<f64>> = c
                    .final_points()
                    .into_iter()
                    .map(|p| idx.iter().map(|&k| p[k]).collect())
                    .collect();
                let front = non_dominated(&pts);
                (pts, front)
            })
            .collect();
        for (k, panel) in panels(&area, pairs.len(), 3).iter().enumerate() {
            let (a, b) = pairs[k];
            let xr = axis_range(data.iter().flat_map(|d| d.0.iter().map(|p| p[a])));
            let yr = axis_range(data.iter().flat_map(|d| d.0.iter().map(|p| p[b])));
            let mut chart = ChartBuilder::on(panel)
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(56)
                .build_cartesian_2d(xr, yr)
                .map_err(pe)?;
            chart
                .configure_mesh()
                .light_line_style(LIGHT)
                .bold_line_style(BOLD)
                .x_labels(6)
                .y_labels(8)
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .x_desc(objs[a].clone())
                .y_desc(objs[b].clone())
                .label_style((FONT, 12))
                .draw()
                .map_err(pe)?;
            for (i, (pts, front)) in data.iter().enumerate() {
                if pts.is_empty() {
                    continue;
                }
                let col = colour(i);
                chart
                    .draw_series(
                        pts.iter()
                            .map(|p| Circle::new((p[a], p[b]), 2, col.mix(0.35).filled())),
                    )
                    .map_err(pe)?;
                chart
                    .draw_series(
                        front
                            .iter()
                            .map(|&f| Circle::new((pts[f][a], pts[f][b]), 4, col.filled())),
                    )
                    .map_err(pe)?;
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// report.md

fn fmt_num(x: f64) -> String {
    if x.is_infinite() {
        "never".into()
    } else if x.fract() == 0.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.1}")
    }
}

fn fmt_p(p: f64) -> String {
    if p < 0.0001 {
        format!("{p:.1e}")
    } else {
        format!("{p:.4}")
    }
}

/// Text for a Markdown table cell: its `|` escaped, line breaks (which would end the row) as
/// spaces.
fn md(text: &str) -> String {
    text.replace('|', "\\|").replace(['\r', '\n'], " ")
}

/// Text inside a Markdown heading: line breaks (which would end the heading and start a
/// paragraph) as spaces, and every `#` escaped, so no name can end in what Markdown takes for
/// the heading's closing `#`s.
fn heading(text: &str) -> String {
    text.replace(['\r', '\n'], " ").replace('#', "\\#")
}

fn cells(t: &stats::Table2x2, row: usize) -> String {
    format!("{} / {}", t.cells[row][0], t.cells[row][1])
}

/// The median-test table of a pair of conditions, as Markdown.
pub fn pair_table(an: &Analysis, t: &PairTests) -> String {
    let (a, b) = (md(&an.conditions[t.a].name), md(&an.conditions[t.b].name));
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| level | median | {a}: above / not | {b}: above / not | chi^2(1, n) | p | phi | effect size |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- | --- |");
    for (l, m) in t.levels.iter().enumerate() {
        let label = an.level_label(l);
        match &m.test {
            Ok(c) => {
                let _ = writeln!(
                    s,
                    "| {label} | {} | {} | {} | chi^2(1, {}) = {:.3} | {} | {:.3} | {} |",
                    fmt_num(m.median),
                    cells(&m.table, 0),
                    cells(&m.table, 1),
                    c.n,
                    c.chi2,
                    fmt_p(c.p),
                    c.phi,
                    c.effect
                );
            }
            Err(why) => {
                let (ca, cb) = if m.median.is_finite() {
                    (cells(&m.table, 0), cells(&m.table, 1))
                } else {
                    ("-".to_string(), "-".to_string())
                };
                let _ = writeln!(
                    s,
                    "| {label} | {} | {ca} | {cb} | {why} | | | |",
                    fmt_num(m.median),
                );
            }
        }
    }
    let e = &t.end;
    let (ea, eb) = (
        format!(
            "finished {} / not {}",
            e.table.cells[0][0], e.table.cells[0][1]
        ),
        format!(
            "finished {} / not {}",
            e.table.cells[1][0], e.table.cells[1][1]
        ),
    );
    match &e.test {
        Ok(c) => {
            let _ = writeln!(
                s,
                "| End | | {ea} | {eb} | chi^2(1, {}) = {:.3} | {} | {:.3} | {} |",
                c.n,
                c.chi2,
                fmt_p(c.p),
                c.phi,
                c.effect
            );
        }
        Err(why) => {
            let _ = writeln!(s, "| End | | {ea} | {eb} | {why} | | | |");
        }
    }
    s
}

/// The files a report wrote.
#[derive(Clone, Debug)]
pub struct ReportFiles {
    pub dir: PathBuf,
    pub markdown: PathBuf,
    pub figures: Vec<PathBuf>,
}

/// `report.md`'s text.
/// The fresh checks: per condition and objective, the recorded and the fresh means of the
/// final parents averaged over the runs, and in how many runs each meets its goal; then every
/// run whose fresh mean misses a goal that its recorded mean claims.
fn fresh_section(s: &mut String, an: &Analysis) {
    let _ = writeln!(s, "\n## Fresh checks\n");
    let _ = writeln!(
        s,
        "Each run's final parents played again on fresh episodes (seeds no training trial \
         used) at the last level it played (`summary.json`, `fresh_check`). Per objective: the \
         mean over the runs of the parents' recorded mean and of their fresh mean, and in how \
         many runs each meets the goal (at the run's last level).\n"
    );
    let _ = writeln!(
        s,
        "| condition | objective | runs checked | recorded mean | fresh mean | recorded meets goal | fresh meets goal |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- |");
    let mut flagged = Vec::new();
    for c in &an.conditions {
        let checks: Vec<(&RunRecord, &crate::fresh::FreshCheck)> = c
            .ended()
            .into_iter()
            .filter_map(|r| Some((r, r.summary.as_ref()?.fresh.as_ref()?)))
            .collect();
        if checks.is_empty() {
            let _ = writeln!(s, "| {} | - | 0 | - | - | - | - |", md(&c.name));
            continue;
        }
        for (j, o) in checks[0].1.objectives.iter().enumerate() {
            let of: Vec<&crate::fresh::ObjectiveCheck> = checks
                .iter()
                .filter_map(|(_, f)| f.objectives.get(j))
                .collect();
            let n = of.len() as f64;
            let recorded: Vec<f64> = of.iter().filter_map(|o| o.recorded_mean).collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} |",
                md(&c.name),
                md(&o.name),
                of.len(),
                if recorded.is_empty() {
                    "-".to_string()
                } else {
                    fmt_num(recorded.iter().sum::<f64>() / recorded.len() as f64)
                },
                fmt_num(of.iter().map(|o| o.fresh_mean).sum::<f64>() / n),
                of.iter()
                    .filter(|o| o.recorded_meets_goal == Some(true))
                    .count(),
                of.iter().filter(|o| o.fresh_meets_goal).count()
            );
        }
        for (r, f) in checks {
            let unheld = f.unheld_claims();
            if !unheld.is_empty() {
                let what: Vec<String> = f
                    .objectives
                    .iter()
                    .filter(|o| unheld.contains(&o.name.as_str()))
                    .map(|o| {
                        format!(
                            "{} recorded {} but fresh {} [{}, {}] against the goal {}",
                            o.name,
                            fmt_num(o.recorded_mean.unwrap_or(f64::NAN)),
                            fmt_num(o.fresh_mean),
                            fmt_num(o.fresh_ci95[0]),
                            fmt_num(o.fresh_ci95[1]),
                            fmt_num(o.goal)
                        )
                    })
                    .collect();
                flagged.push(format!(
                    "- **{}** {}{}: {}",
                    md(&c.name),
                    md(&r.folder),
                    if r.summary.as_ref().is_some_and(|s| s.success) {
                        " (a success)"
                    } else {
                        ""
                    },
                    md(&what.join("; "))
                ));
            }
        }
    }
    if flagged.is_empty() {
        let _ = writeln!(
            s,
            "\nNo run's fresh mean misses a goal that its recorded mean meets."
        );
    } else {
        let _ = writeln!(
            s,
            "\n**Flagged: {} runs whose fresh mean misses a goal their recorded mean claims**:\n",
            flagged.len()
        );
        for f in flagged {
            let _ = writeln!(s, "{f}");
        }
    }
}

pub fn markdown(an: &Analysis) -> String {
    let mut s = String::new();
    let total: usize = an.conditions.iter().map(|c| c.runs.len()).sum();
    let _ = writeln!(s, "# Report: {}\n", heading(&an.dir.display().to_string()));
    let _ = writeln!(
        s,
        "Made by `mmevo report` from the run folders alone (nothing was re-run): {total} runs in {} conditions. \
         Only runs that ended (`summary.json` written) count in the figures and tests.\n",
        an.conditions.len()
    );
    let with_runs: Vec<&ConditionData> = an
        .conditions
        .iter()
        .filter(|c| !c.runs.is_empty())
        .collect();
    if with_runs.windows(2).any(|w| w[0].levels != w[1].levels) {
        let _ = writeln!(
            s,
            "**The conditions' levels differ**, so levels are compared by their place in each \
             condition's list (level 1, level 2, ...), not by speed:\n"
        );
        for c in &with_runs {
            let speeds: Vec<String> = c.levels.iter().map(|v| v.to_string()).collect();
            let _ = writeln!(s, "- {}: {}", md(&c.name), speeds.join(", "));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "## Success counts\n");
    let _ = writeln!(
        s,
        "| condition | folder | runs ended | successes | successes that hold on fresh episodes | not finished by the cap | median generations (ended runs) | still running or stopped |"
    );
    let _ = writeln!(s, "| --- | --- | --- | --- | --- | --- | --- | --- |");
    for c in &an.conditions {
        let ended = c.ended();
        let gens: Vec<f64> = ended
            .iter()
            .filter_map(|r| r.summary.as_ref().map(|s| s.generations_run as f64))
            .collect();
        let holds = ended
            .iter()
            .filter(|r| r.summary.as_ref().is_some_and(|s| s.success_holds()))
            .count();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            md(&c.name),
            md(&c.folder),
            ended.len(),
            c.successes(),
            holds,
            ended.len() - c.successes(),
            stats::median(&gens).map_or("-".into(), fmt_num),
            c.unfinished().len() + c.missing.len()
        );
    }
    let n_levels = an.n_levels();
    let _ = writeln!(s, "\n### Runs that beat each level\n");
    let mut head = String::from("| condition |");
    let mut rule = String::from("| --- |");
    for l in 0..n_levels {
        let _ = write!(head, " {} |", an.level_label(l));
        rule.push_str(" --- |");
    }
    let _ = writeln!(s, "{head}\n{rule}");
    for c in &an.conditions {
        let _ = write!(s, "| {} |", md(&c.name));
        for l in 0..n_levels {
            if l < c.levels.len() && !c.ended().is_empty() {
                let beaten = c.times(l).iter().filter(|t| t.is_finite()).count();
                let _ = write!(s, " {beaten} of {} |", c.ended().len());
            } else {
                s.push_str(" - |");
            }
        }
        s.push('\n');
    }
    let unfinished: Vec<String> = an
        .conditions
        .iter()
        .flat_map(|c| {
            c.unfinished()
                .into_iter()
                .map(|r| r.folder.clone())
                .chain(c.missing.iter().map(|m| format!("{m} (not started)")))
        })
        .collect();
    if !unfinished.is_empty() {
        let _ = writeln!(
            s,
            "\nNot counted (no `summary.json` yet; continue them with `mmevo experiment` or `mmevo run --resume`): {}",
            unfinished.join(", ")
        );
    }
    fresh_section(&mut s, an);
    let _ = writeln!(s, "\n## Runs that beat each speed, by generation\n");
    let _ = writeln!(
        s,
        "![Runs that beat each speed, by generation](beaten.png)\n"
    );
    let _ = writeln!(s, "(SVG: [beaten.svg](beaten.svg))\n");
    let _ = writeln!(s, "## Generations spent at each speed\n");
    let _ = writeln!(s, "![Generations spent at each speed](speeds.png)\n");
    let _ = writeln!(s, "(SVG: [speeds.svg](speeds.svg))\n");
    let _ = writeln!(s, "## Median tests\n");
    let _ = writeln!(
        s,
        "Per level, for a pair of conditions: the time to beat the level (the generation at which it was beaten), \
         runs that never beat it counted above any median. Both conditions are pooled and their grand median found; \
         the 2x2 table counts each condition's runs above it and not above it (equal counts as not above). \
         chi^2(1, n) is Pearson's statistic without continuity correction, p its upper tail in the chi-squared \
         distribution with one degree of freedom, phi = sqrt(chi^2 / n), and the effect size small below 0.3, \
         medium below 0.5, large from 0.5. \"Could not calculate\" when more than half of the pooled runs never \
         beat the level; when exactly half never did, the median shows as \"never\" and every run that beat \
         the level counts as not above it. \"End\" is a plain chi-squared test of finished (every level beaten) vs not finished.\n"
    );
    for a in 0..an.conditions.len() {
        for b in a + 1..an.conditions.len() {
            let t = pair_tests(an, a, b);
            let _ = writeln!(
                s,
                "### {} vs {}\n",
                heading(&an.conditions[a].name),
                heading(&an.conditions[b].name)
            );
            s.push_str(&pair_table(an, &t));
            s.push('\n');
        }
    }
    let _ = writeln!(s, "## Objective means over generations\n");
    let _ = writeln!(
        s,
        "Per generation, the mean over the runs that recorded it of the parents' mean score (`generations.csv`). \
         Runs that succeeded stop early, so late generations average fewer runs.\n"
    );
    let _ = writeln!(s, "![Objective means](objectives.png)\n");
    let _ = writeln!(s, "(SVG: [objectives.svg](objectives.svg))\n");
    let _ = writeln!(s, "## Final Pareto fronts\n");
    let _ = writeln!(
        s,
        "Pairwise scatter of every ended run's final parents' scores (`parents/scores.csv`); large points are each \
         condition's non-dominated set over all objectives, pooled over its runs. Runs that did not finish were \
         scored against a slower opponent than those that did.\n"
    );
    let _ = writeln!(s, "![Final Pareto fronts](pareto.png)\n");
    let _ = writeln!(s, "(SVG: [pareto.svg](pareto.svg))");
    s
}

/// Writes `report.md` and the figures into `out`.
pub fn write_report(an: &Analysis, out: &Path) -> Result<ReportFiles, UserError> {
    std::fs::create_dir_all(out)
        .map_err(|e| UserError::in_file(out, format!("cannot create the folder: {e}")))?;
    write_both(&BeatenFigure(an), out, "beaten")?;
    write_both(&SpeedsFigure(an), out, "speeds")?;
    write_both(&ObjectivesFigure(an), out, "objectives")?;
    write_both(&ParetoFigure(an), out, "pareto")?;
    let md = out.join("report.md");
    write_atomic(&md, markdown(an).as_bytes())
        .map_err(|e| UserError::in_file(&md, format!("cannot write: {e}")))?;
    let figures = ["beaten", "speeds", "objectives", "pareto"]
        .iter()
        .flat_map(|n| [out.join(format!("{n}.svg")), out.join(format!("{n}.png"))])
        .collect();
    Ok(ReportFiles {
        dir: out.to_path_buf(),
        markdown: md,
        figures,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn table_cells_escape_bars_and_cannot_break_a_row() {
        assert_eq!(super::md("a|b\nc\r\nd"), "a\\|b c  d");
        assert_eq!(super::md("plain"), "plain");
    }

    #[test]
    fn heading_text_has_no_line_breaks_and_no_closing_hashes() {
        assert_eq!(super::heading("a\nb\r\n# c ##"), "a b  \\# c \\#\\#");
        assert_eq!(super::heading("plain"), "plain");
    }
}
