//! Command-line interface. Bad input is reported with what to change and exit code 2.

use crate::load::{UserError, load_ron, write_atomic};
use clap::{Args, Parser, Subcommand};
use mmevo_systems::{
    BattleConfig, CompiledNetwork, EpisodeSpec, N_INPUTS, NetworkDesc, Task, init_threads,
    random_network, run_batch,
};
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Parser, Debug)]
#[command(
    name = "mmevo",
    version,
    about = "Evolving multimodal behaviour: batched Battle domain and neuroevolution"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Play one episode (the same network in all 4 slots) and print its objectives.
    Episode(EpisodeArgs),
    /// Measure the world's throughput on a batch of random evolved-size networks.
    Bench(BenchArgs),
}

#[derive(Args, Debug)]
pub struct EpisodeArgs {
    /// A network description (RON).
    #[arg(
        long,
        conflicts_with = "random_network",
        required_unless_present = "random_network"
    )]
    pub network: Option<PathBuf>,
    /// Use a random evolved-size network made from this seed.
    #[arg(long, value_name = "SEED")]
    pub random_network: Option<u64>,
    /// fight or flight.
    #[arg(long, default_value = "fight")]
    pub task: Task,
    /// The opponent's speed as a fraction of the monsters' (0 to 1).
    #[arg(long, default_value_t = 1.0)]
    pub level: f32,
    /// The episode's seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write the trace as JSON here.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// A task configuration (RON); defaults are the spec's.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    #[arg(long, default_value_t = 10_000)]
    pub episodes: usize,
    #[arg(long, default_value_t = 600)]
    pub steps: u32,
    #[arg(long, default_value = "fight")]
    pub task: Task,
    /// Opponent level speed.
    #[arg(long, default_value_t = 1.0)]
    pub level: f32,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Hidden nodes per random network.
    #[arg(long, default_value_t = 8)]
    pub hidden: usize,
    /// Links per random network.
    #[arg(long, default_value_t = 60)]
    pub links: usize,
    /// Recurrent links among them.
    #[arg(long, default_value_t = 10)]
    pub recurrent: usize,
    /// Seed of the random networks and episodes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs the CLI; returns the process exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    let result = match cli.command {
        Command::Episode(a) => episode(a),
        Command::Bench(a) => bench(a),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            2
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

/// Loads and compiles a network description for the Battle tasks.
pub fn load_network(path: &Path) -> Result<CompiledNetwork, UserError> {
    let desc: NetworkDesc = load_ron(path)?;
    desc.compile(N_INPUTS)
        .map_err(|e| UserError::field(path, &e))
}

/// The bench's default network shape: 8 hidden nodes, 60 links, 10 recurrent.
pub fn evolved_size_network(
    seed: u64,
    hidden: usize,
    links: usize,
    recurrent: usize,
) -> NetworkDesc {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    random_network(&mut rng, N_INPUTS, hidden, links, recurrent)
}

fn episode(a: EpisodeArgs) -> Result<(), UserError> {
    let cfg = load_config(a.config.as_deref())?;
    mmevo_systems::check_level_speed(a.level)
        .map_err(|e| UserError(format!("--level: {}", e.message)))?;
    let net = match (&a.network, a.random_network) {
        (Some(p), _) => load_network(p)?,
        (None, Some(seed)) => evolved_size_network(seed, 8, 60, 10)
            .compile(N_INPUTS)
            .map_err(|e| UserError(e.to_string()))?,
        (None, None) => {
            return Err(UserError(
                "give --network FILE or --random-network SEED".into(),
            ));
        }
    };
    init_threads(1);
    let spec = EpisodeSpec {
        task: a.task,
        level_speed: a.level,
        networks: [0; 4],
        seed: a.seed,
        trace: a.trace.is_some(),
    };
    let (mut outs, _) = run_batch(&cfg, Arc::new(vec![net]), &[spec], false)
        .map_err(|e| UserError(e.to_string()))?;
    let out = outs.pop().expect("one outcome");
    println!(
        "task {}  level {}  seed {}  steps {}  end {}",
        a.task.name(),
        a.level,
        a.seed,
        out.steps_run,
        out.end.name()
    );
    for (spec, v) in a.task.objectives(&cfg).iter().zip(&out.objectives) {
        println!("  {:<20} {:>9.3}   (goal {})", spec.name, v, spec.goal);
    }
    if let (Some(path), Some(trace)) = (&a.trace, &out.trace) {
        let json = serde_json::to_vec(trace)
            .map_err(|e| UserError(format!("cannot encode the trace: {e}")))?;
        write_atomic(path, &json)
            .map_err(|e| UserError::in_file(path, format!("cannot write: {e}")))?;
        println!("trace: {} ({} frames)", path.display(), trace.frames.len());
    }
    Ok(())
}

/// Peak resident memory of this process in bytes (Linux), if known.
pub fn peak_memory_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

fn bench(a: BenchArgs) -> Result<(), UserError> {
    if a.episodes == 0 {
        return Err(UserError("--episodes: must be at least 1".into()));
    }
    mmevo_systems::check_level_speed(a.level)
        .map_err(|e| UserError(format!("--level: {}", e.message)))?;
    let cfg = BattleConfig {
        steps: a.steps,
        ..BattleConfig::default()
    };
    cfg.validate()
        .map_err(|e| UserError(format!("--steps: {}", e.message)))?;
    let threads = init_threads(a.threads);
    let nets: Vec<CompiledNetwork> = (0..a.episodes)
        .map(|i| {
            evolved_size_network(
                a.seed.wrapping_mul(1_000_003).wrapping_add(i as u64),
                a.hidden,
                a.links,
                a.recurrent,
            )
            .compile(N_INPUTS)
            .map_err(|e| UserError(e.to_string()))
        })
        .collect::<Result<_, _>>()?;
    let specs: Vec<EpisodeSpec> = (0..a.episodes)
        .map(|i| EpisodeSpec {
            task: a.task,
            level_speed: a.level,
            networks: [i as u32; 4],
            seed: a.seed ^ (i as u64) << 1,
            trace: false,
        })
        .collect();
    let (_, stats) = run_batch(&cfg, Arc::new(nets), &specs, threads > 1)
        .map_err(|e| UserError(e.to_string()))?;
    let rate = stats.monster_steps as f64 / stats.run_seconds;
    let peak = peak_memory_bytes();
    if a.json {
        let stages: serde_json::Map<String, serde_json::Value> = stats
            .stage_seconds
            .iter()
            .map(|(n, s)| (n.to_string(), serde_json::json!(s)))
            .collect();
        let obj = serde_json::json!({
            "episodes": stats.episodes,
            "steps": stats.steps,
            "monster_steps": stats.monster_steps,
            "seconds": stats.run_seconds,
            "build_seconds": stats.build_seconds,
            "monster_steps_per_s": rate,
            "threads": threads,
            "peak_memory_bytes": peak,
            "bytes_per_episode": stats.bytes_per_episode,
            "stage_seconds": stages,
        });
        println!("{obj}");
    } else {
        println!("episodes        {}", stats.episodes);
        println!("steps           {}", stats.steps);
        println!("monster-steps   {}", stats.monster_steps);
        println!("threads         {threads}");
        println!("build           {:.3} s", stats.build_seconds);
        println!("run             {:.3} s", stats.run_seconds);
        println!("throughput      {:.3} million monster-steps/s", rate / 1e6);
        if let Some(p) = peak {
            println!("peak memory     {:.1} MiB", p as f64 / (1024.0 * 1024.0));
        }
        println!(
            "per episode     {} bytes of components and table (networks aside)",
            stats.bytes_per_episode
        );
        println!("time per stage:");
        for (name, s) in &stats.stage_seconds {
            println!(
                "  {name:<16} {s:>8.3} s  {:>5.1}%",
                100.0 * s / stats.run_seconds.max(1e-12)
            );
        }
    }
    Ok(())
}
