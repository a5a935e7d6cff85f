//! `mmevo episode`: one episode of one network in all four slots, its objectives printed and
//! its trace written on request.

use crate::bench::evolved_size_network;
use crate::flags::seed_arg;
use crate::load::{UserError, load_ron, write_atomic};
use crate::out::outln;
use clap::Args;
use mmevo_systems::{BattleConfig, EpisodeSpec, N_INPUTS, Task, init_threads, run_batch};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The episode to play: task, opponent speed, seed.
#[derive(Args, Debug, Clone, Copy)]
pub struct TrialArgs {
    /// fight or flight [default: fight; replay --run: the task of the chosen objective].
    #[arg(long)]
    pub task: Option<Task>,
    /// The opponent's speed as a fraction of the monsters' (0 to 1).
    #[arg(long, default_value_t = 1.0)]
    pub level: f32,
    /// The episode's seed.
    #[arg(long, default_value_t = 0, value_parser = seed_arg)]
    pub seed: u64,
}

#[derive(Args, Debug)]
#[command(group = clap::ArgGroup::new("brain").required(true).args(["network", "genome", "random_network"]))]
pub struct EpisodeArgs {
    /// A network description (RON).
    #[arg(long)]
    pub network: Option<PathBuf>,
    /// A saved genome (RON), for example a run's best_damage_dealt.ron.
    #[arg(long)]
    pub genome: Option<PathBuf>,
    /// Use a random evolved-size network made from this seed.
    #[arg(long, value_name = "SEED")]
    pub random_network: Option<u64>,
    #[command(flatten)]
    pub trial: TrialArgs,
    /// Write the trace as JSON here.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// A task configuration (RON); defaults are the spec's.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

fn load_config(path: Option<&Path>) -> Result<BattleConfig, UserError> {
    let cfg: BattleConfig = match path {
        Some(p) => load_ron(p)?,
        None => BattleConfig::default(),
    };
    cfg.validate().map_err(|e| match path {
        Some(p) => UserError::field(p, &e),
        None => UserError(e.to_string()),
    })?;
    Ok(cfg)
}

pub fn episode(a: EpisodeArgs) -> Result<(), UserError> {
    let cfg = load_config(a.config.as_deref())?;
    mmevo_systems::check_level_speed(a.trial.level)
        .map_err(|e| UserError(format!("--level: {}", e.message)))?;
    let net = match (&a.network, &a.genome, a.random_network) {
        (Some(p), _, _) => crate::genome_loader::load_network(p)?,
        (None, Some(p), _) => crate::genome_loader::load_genome(p)?
            .to_desc()
            .compile(N_INPUTS)
            .map_err(|e| UserError::field(p, &e))?,
        (None, None, Some(seed)) => evolved_size_network(seed, 8, 60, 10)
            .compile(N_INPUTS)
            .map_err(|e| UserError(e.to_string()))?,
        _ => {
            return Err(UserError(
                "give --network FILE, --genome FILE or --random-network SEED".into(),
            ));
        }
    };
    init_threads(1);
    let spec = EpisodeSpec {
        task: a.trial.task.unwrap_or(Task::Fight),
        level_speed: a.trial.level,
        networks: [0; 4],
        seed: a.trial.seed,
        trace: a.trace.is_some(),
    };
    let (mut outs, _) = run_batch(&cfg, Arc::new(vec![net]), &[spec], false)
        .map_err(|e| UserError(e.to_string()))?;
    let out = outs.pop().expect("one outcome");
    outln!(
        "task {}  level {}  seed {}  steps {}  end {}",
        a.trial.task.unwrap_or(Task::Fight).name(),
        a.trial.level,
        a.trial.seed,
        out.steps_run,
        out.end.name()
    );
    for (spec, v) in a
        .trial
        .task
        .unwrap_or(Task::Fight)
        .objectives(&cfg)
        .iter()
        .zip(&out.objectives)
    {
        // `+ 0.0`: no damage received is 0, not "-0.000" (the objective is minus a sum).
        outln!(
            "  {:<20} {:>9.3}   (goal {})",
            spec.name,
            v + 0.0,
            spec.goal + 0.0
        );
    }
    if let (Some(path), Some(trace)) = (&a.trace, &out.trace) {
        let json = serde_json::to_vec(trace)
            .map_err(|e| UserError(format!("cannot encode the trace: {e}")))?;
        // Its folder is made if need be, as `replay --out` does.
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| {
                UserError::in_file(dir, format!("cannot make the trace's folder: {e}"))
            })?;
        }
        write_atomic(path, &json)
            .map_err(|e| UserError::in_file(path, format!("cannot write: {e}")))?;
        outln!("trace: {} ({} frames)", path.display(), trace.frames.len());
    }
    Ok(())
}
