//! A run's `summary.json` as the tools read it (reports, the behaviour census): what it says
//! about the levels and the fresh check, checked against the run's configuration.

use crate::config::RunConfig;
use crate::load::{UserError, read_text};
use crate::run;
use serde::Deserialize;
use std::path::Path;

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

pub fn parse_summary(path: &Path, cfg: &RunConfig) -> Result<RunSummary, UserError> {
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
pub fn check_summary(path: &Path, s: &RunSummary, cfg: &RunConfig) -> Result<(), UserError> {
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
