//! `mmevo evaluate`: the fresh check (see [`crate::fresh`]) of a saved genome or of a run's
//! parents, on demand.

use crate::config::RunConfig;
use crate::genome::Genome;

/// What `mmevo evaluate` checks: one saved genome (in all four slots), or a run's parents.
#[derive(Clone, Copy, Debug)]
pub enum Source<'a> {
    Genome(&'a std::path::Path),
    Run(&'a std::path::Path),
}

/// `mmevo evaluate`'s choices; `None` takes the default: for a run, its last level played, its
/// `fresh_episodes` and every task it plays (so the check is the one in its `summary.json`);
/// for a genome, speed 1, 10 episodes, Fight.
#[derive(Clone, Copy, Debug, Default)]
pub struct Request {
    pub speed: Option<f32>,
    pub episodes: Option<usize>,
    pub task: Option<mmevo_systems::Task>,
    /// A genome's episodes come from this seed's fresh stream (a run's from its own seed).
    pub seed: u64,
}

/// Plays the fresh check `req` asks of `source` (see [`fresh_check`]).
pub fn check_source(
    source: Source<'_>,
    req: Request,
    exec: impl Into<crate::evaluate::Execution>,
) -> Result<crate::fresh::FreshCheck, crate::load::UserError> {
    use crate::load::UserError;
    let (mut cfg, genomes, mut recorded, mut goals, speed, seed, generation) = match source {
        Source::Genome(path) => {
            let g = crate::genome_loader::load_genome(path)?;
            let cfg: RunConfig =
                crate::load::parse_ron(path, "(teams: homogeneous, selection: nsga2)")?;
            let goals: Vec<f64> = cfg.objectives().iter().map(|o| o.goal as f64).collect();
            (cfg, vec![g], None, goals, 1.0, req.seed, 0)
        }
        Source::Run(dir) => {
            let (cfg, st) = crate::run::read_run_state(dir, "check")?;
            let genomes: Vec<Genome> = st.parents.iter().map(|p| p.genome.clone()).collect();
            let recorded: Vec<Vec<f64>> = st.parents.iter().map(|p| p.scores.clone()).collect();
            let speed = st.level_speed(&cfg);
            let goals = st.goals.goals.clone();
            let seed = cfg.seed;
            (
                cfg,
                genomes,
                Some(recorded),
                goals,
                speed,
                seed,
                st.generation,
            )
        }
    };
    if let Some(task) = req.task {
        // Keep only that task's objectives, of the recorded scores and goals too.
        let Some(t) = cfg.tasks.iter().position(|&x| x == task) else {
            return Err(UserError(format!(
                "--task {}: the run plays {}",
                task.name(),
                cfg.tasks
                    .iter()
                    .map(|t| t.name())
                    .collect::<Vec<_>>()
                    .join(" and ")
            )));
        };
        let before: usize = cfg.tasks[..t]
            .iter()
            .map(|x| x.objectives(&cfg.battle).len())
            .sum();
        let count = task.objectives(&cfg.battle).len();
        let keep = before..before + count;
        cfg.tasks = vec![task];
        recorded = recorded.map(|r| r.into_iter().map(|s| s[keep.clone()].to_vec()).collect());
        goals = goals[keep].to_vec();
    }
    let speed = req.speed.unwrap_or(speed);
    if !(0.0..=1.0).contains(&speed) {
        return Err(UserError(format!(
            "--level {speed}: the opponent's speed is a fraction of the monsters', from 0 to 1"
        )));
    }
    let episodes = req.episodes.unwrap_or(match source {
        Source::Genome(_) => crate::config::DEFAULT_FRESH_EPISODES,
        Source::Run(_) => cfg.fresh_episodes,
    });
    let refs: Vec<&Genome> = genomes.iter().collect();
    crate::fresh::fresh_check(
        &cfg,
        &refs,
        recorded.as_deref(),
        &goals,
        speed,
        seed,
        generation,
        episodes,
        exec,
    )
    .map_err(|e| UserError(e.to_string()))
}
