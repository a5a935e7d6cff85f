//! `mmevo episode`: one episode of one network in all four slots, its objectives printed and
//! its trace written on request.

use crate::bench::evolved_size_network;
use crate::flags::seed_arg;
use crate::load::{UserError, load_ron, write_atomic};
use crate::out::outln;
use clap::Args;
use mmevo_systems::{
    BattleConfig, EndReason, EpisodeSpec, N_INPUTS, Task, Trace, init_threads, run_batch_on,
};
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
    /// Who plays the episode: `reference` (the plain scalar episode of
    /// `mmevo_systems::rules::reference`, battle.md line by line) or the batched world on a
    /// vector path, `baseline` (SSE2), `avx2` or `avx512` [default: the batched world on the
    /// widest path this processor runs]. Every one gives the same bits.
    #[arg(long)]
    pub path: Option<String>,
}

/// Who plays an episode: the reference or the batched world on a vector path.
enum Player {
    Reference,
    World(mmevo_systems::wide::Path),
}

impl Player {
    fn parse(name: Option<&str>) -> Result<Player, UserError> {
        match name {
            None => Ok(Player::World(mmevo_systems::wide::path())),
            Some("reference") => Ok(Player::Reference),
            Some(name) => mmevo_systems::wide::Path::parse(name)
                .map(Player::World)
                .map_err(|e| UserError(format!("--path: {e}, or `reference`"))),
        }
    }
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
    let player = Player::parse(a.path.as_deref())?;
    let (desc, net) = match (&a.network, &a.genome, a.random_network) {
        (Some(p), _, _) => {
            let desc = crate::genome_loader::load_network_desc(p)?;
            let net = desc
                .compile(N_INPUTS)
                .map_err(|e| UserError::field(p, &e))?;
            (desc, net)
        }
        (None, Some(p), _) => {
            let desc = crate::genome_loader::load_genome(p)?.to_desc();
            let net = desc
                .compile(N_INPUTS)
                .map_err(|e| UserError::field(p, &e))?;
            (desc, net)
        }
        (None, None, Some(seed)) => {
            let desc = evolved_size_network(seed, 8, 60, 10);
            let net = desc
                .compile(N_INPUTS)
                .map_err(|e| UserError(e.to_string()))?;
            (desc, net)
        }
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
    let out = match player {
        Player::World(path) => {
            let (mut outs, _) = run_batch_on(
                &cfg,
                Arc::new(vec![net]),
                &[spec],
                false,
                mmevo_systems::MAX_WORLD_EPISODES,
                false,
                path,
            )
            .map_err(|e| UserError(e.to_string()))?;
            let out = outs.pop().expect("one outcome");
            Played {
                steps_run: out.steps_run,
                end: out.end,
                objectives: out.objectives,
                trace: out.trace,
            }
        }
        Player::Reference => {
            let r = mmevo_systems::rules::reference::play_spec(&cfg, &spec, &[desc]);
            Played {
                steps_run: r.steps_run,
                end: r.end,
                objectives: r.objectives,
                trace: spec.trace.then_some(r.trace),
            }
        }
    };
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

/// What `episode` prints and writes, whoever played it.
struct Played {
    steps_run: u32,
    end: EndReason,
    objectives: Vec<f32>,
    trace: Option<Trace>,
}
