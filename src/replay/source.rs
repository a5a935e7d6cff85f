//! Where a replay's episode comes from: a genome file or a run's best genome for an objective,
//! with the run's task configuration, played once with a trace.

use crate::config::RunConfig;
use crate::genome::Genome;
use crate::load::UserError;
use mmevo_systems::{BattleConfig, EpisodeSpec, N_INPUTS, Task, Trace, run_batch};
use std::path::Path;
use std::sync::Arc;

/// The genome to replay and the task configuration to play it in.
#[derive(Clone, Debug)]
pub struct ReplaySource {
    pub genome: Genome,
    pub battle: BattleConfig,
    /// Where the genome came from, for titles.
    pub label: String,
    /// The task the genome is played in when none is asked for: with `--run`, the task of the
    /// chosen objective (the run's first task for objectives of no task, like diversity);
    /// otherwise Fight.
    pub task: Task,
}

/// Finds the genome: a genome file, or a run folder's `best_<objective>.ron` (default: the
/// run's first objective), played with that run's task configuration.
pub fn resolve(
    genome: Option<&Path>,
    run: Option<&Path>,
    objective: Option<&str>,
) -> Result<ReplaySource, UserError> {
    match (genome, run) {
        (Some(path), None) => {
            if objective.is_some() {
                return Err(UserError(
                    "--objective picks a run's best genome: use it with --run DIR".into(),
                ));
            }
            Ok(ReplaySource {
                genome: crate::genome_loader::load_genome(path)?,
                battle: BattleConfig::default(),
                label: path.display().to_string(),
                task: Task::Fight,
            })
        }
        (None, Some(dir)) => {
            let cfg_path = dir.join(crate::run::CONFIG_FILE);
            if !cfg_path.exists() {
                return Err(UserError::in_file(
                    dir,
                    "is not a run folder (it has no config.ron)",
                ));
            }
            let cfg = RunConfig::load(&cfg_path)?;
            let names = cfg.objective_names();
            let name = match objective {
                Some(o) if names.iter().any(|n| n == o) => o.to_string(),
                Some(o) => {
                    return Err(UserError(format!(
                        "--objective {o}: the run's objectives are {}",
                        names.join(", ")
                    )));
                }
                None => names[0].clone(),
            };
            let task = cfg
                .tasks
                .iter()
                .copied()
                .find(|t| t.objectives(&cfg.battle).iter().any(|o| o.name == name))
                .unwrap_or(cfg.tasks[0]);
            let path = dir.join(format!("best_{name}.ron"));
            if !path.exists() {
                return Err(UserError::in_file(
                    &path,
                    "not found: the run has not finished (best genomes are written at its end)",
                ));
            }
            Ok(ReplaySource {
                task,
                genome: crate::genome_loader::load_genome(&path)?,
                battle: cfg.battle.clone(),
                label: format!(
                    "{}{} best {name}",
                    if cfg.name.is_empty() {
                        String::new()
                    } else {
                        format!("{}: ", cfg.name)
                    },
                    dir.display()
                ),
            })
        }
        _ => Err(UserError(
            "give either --genome FILE or --run DIR".to_string(),
        )),
    }
}

/// Plays one traced episode of the genome in all four slots.
pub fn play(src: &ReplaySource, task: Task, level: f32, seed: u64) -> Result<Trace, UserError> {
    mmevo_systems::check_level_speed(level)
        .map_err(|e| UserError(format!("--level: {}", e.message)))?;
    let net = src
        .genome
        .to_desc()
        .compile(N_INPUTS)
        .map_err(|e| UserError(format!("{}: {e}", src.label)))?;
    let spec = EpisodeSpec {
        task,
        level_speed: level,
        networks: [0; 4],
        seed,
        trace: true,
    };
    let (mut outs, _) = run_batch(&src.battle, Arc::new(vec![net]), &[spec], false)
        .map_err(|e| UserError(e.to_string()))?;
    outs.pop()
        .and_then(|o| o.trace)
        .ok_or_else(|| UserError("the episode produced no trace".into()))
}

/// Reads a trace written by `mmevo episode --trace`.
pub fn load_trace(path: &Path) -> Result<Trace, UserError> {
    let text = crate::load::read_text(path)?;
    serde_json::from_str(&text).map_err(|e| UserError::in_file(path, format!("not a trace: {e}")))
}
