//! Reading an experiment's run folders: every file checked against its configuration, every
//! number against what a run can write, and the conditions' data and tests computed from them.

use crate::config::RunConfig;
use crate::experiment::{EXPERIMENT_FILE, Experiment, seed_of};
use crate::load::present;
use crate::load::{UserError, read_text};
use crate::run;
use crate::stats::{self, ChiTest, MedianTest};
use crate::summary::{check_summary, parse_summary};
use std::path::{Path, PathBuf};

pub use crate::summary::RunSummary;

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

/// Reads the `generation` column and the `<objective>_mean` columns of `generations.csv`,
/// checking the `level` and `level_speed` columns against the run's levels: one row per
/// generation, 0, 1, 2, ... in order, each cell read a number. Only a last line without its
/// line break, in a run that has not `ended`, is skipped: a row being written.
///
/// A generation's level is the number of levels beaten before it (the last level once every
/// one is beaten), so with the run's summary (`ended`) each row's level must be that count of
/// its `beaten_at`; without one, levels rise by at most one a row and never fall.
pub(crate) fn parse_generations(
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
pub(crate) const MAX_SCORE: f64 = 1e15;
pub(crate) const PLAUSIBLE: &str = "at most 1e15 in magnitude";

/// Whether `v` can be a value a run wrote: finite and within [`MAX_SCORE`] (never NaN).
pub(crate) fn plausible(v: f64) -> bool {
    v.abs() <= MAX_SCORE
}

/// Reads `parents/scores.csv`: the header `parent,<objectives...>` as the run writes it, then
/// one row per parent, numbered 0, 1, ... in order, `population` rows.
pub(crate) fn parse_scores(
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
pub(crate) fn scan(dir: &Path) -> Result<Experiment, UserError> {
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
pub(crate) fn check_run_place(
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
pub(crate) fn check_same_condition(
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
pub(crate) fn first_difference(
    a: &serde_json::Value,
    b: &serde_json::Value,
    at: String,
) -> Option<String> {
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
    pub(crate) fn n_levels(&self) -> usize {
        self.conditions
            .iter()
            .map(|c| c.levels.len())
            .max()
            .unwrap_or(0)
    }

    pub(crate) fn cap(&self) -> u32 {
        self.conditions
            .iter()
            .map(|c| c.cap)
            .max()
            .unwrap_or(0)
            .max(1)
    }

    /// The label of level `l`: its speed when every condition agrees on it.
    pub(crate) fn level_label(&self, l: usize) -> String {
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
    pub(crate) fn shared_objectives(&self) -> Vec<String> {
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
