//! `mmevo bench`: the world's throughput on a batch of random evolved-size networks, or with
//! `--generation` the share of a generation's wall time that is not simulation.

use crate::config::RunConfig;
use crate::flags::{at_most, bench_steps, between, seed_arg};
use crate::load::UserError;
use crate::out::outln;
use crate::run::RunOptions;
use clap::Args;
use mmevo_systems::{
    BattleConfig, CompiledNetwork, EpisodeSpec, N_INPUTS, NetworkDesc, Task, init_threads,
    random_network, run_batch_on,
};
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Instead of the world alone, time whole generations of this run configuration: how much
    /// of a generation's wall time is simulation and how much everything else (mutation,
    /// compilation, building the world, selection, records, checkpoint).
    /// (The world's flags do not apply to it and are refused with it.)
    #[arg(
        long,
        value_name = "CONFIG",
        conflicts_with_all = [
            "episodes", "steps", "task", "level", "hidden", "links", "recurrent", "networks",
            "world_episodes", "seed", "path", "repeat",
        ]
    )]
    pub generation: Option<PathBuf>,
    /// With --generation: generations to time (after generation 0), 1 to 100,000 [default: 20].
    #[arg(long, requires = "generation", value_parser = between::<1, 100_000>)]
    pub generations: Option<usize>,
    /// Episodes in the batch (at most 1,000,000: about 2.5 KB each, networks aside).
    #[arg(long, default_value_t = 10_000, value_parser = between::<1, 1_000_000>)]
    pub episodes: usize,
    #[arg(long, default_value_t = 600, value_parser = bench_steps)]
    pub steps: u32,
    #[arg(long, default_value = "fight")]
    pub task: Task,
    /// Opponent level speed.
    #[arg(long, default_value_t = 1.0)]
    pub level: f32,
    /// Worker threads (0: one per core; at most 1024).
    #[arg(long, default_value_t = 0, value_parser = at_most::<1024>)]
    pub threads: usize,
    /// Hidden nodes per random network (at most 99,960: a network has at most 100,000 nodes,
    /// 38 inputs and 2 outputs among them).
    #[arg(long, default_value_t = 8, value_parser = at_most::<99_960>)]
    pub hidden: usize,
    /// Links per random network (at most 1,000,000).
    #[arg(long, default_value_t = 60, value_parser = at_most::<1_000_000>)]
    pub links: usize,
    /// Recurrent links among them (at most --links).
    #[arg(long, default_value_t = 10, value_parser = at_most::<1_000_000>)]
    pub recurrent: usize,
    /// Distinct random networks, shared round-robin by the episodes (0: one per episode, the
    /// memory-bound worst case). The default, 104, is what one generation holds (mu + lambda).
    #[arg(long, default_value_t = 104, value_parser = at_most::<1_000_000>)]
    pub networks: usize,
    /// Most episodes in one world (1 to 256); a batch is cut into equal worlds, a multiple of
    /// the threads (with two or more a thread, the last of them cut in halves), then each cut
    /// moves by up to a quarter of this to where the networks change, so a world may hold up
    /// to a quarter more.
    #[arg(long, default_value_t = mmevo_systems::MAX_WORLD_EPISODES, value_parser = between::<1, { mmevo_systems::MAX_WORLD_EPISODES }>)]
    pub world_episodes: usize,
    /// Seed of the random networks and episodes.
    #[arg(long, default_value_t = 1, value_parser = seed_arg)]
    pub seed: u64,
    /// Vector path of the kernels: baseline (SSE2), avx2 or avx512; the default is the widest
    /// this processor runs. Results are the same bits on every path.
    #[arg(long)]
    pub path: Option<String>,
    /// Untimed runs of the batch; the throughput reported is their median (with the fastest
    /// and slowest), which is steadier on a shared machine than one run (at most 1,000).
    #[arg(long, default_value_t = 1, value_parser = between::<1, 1_000>)]
    pub repeat: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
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

/// `bench --generation`: a real run in a scratch folder, timed generation by generation.
fn bench_generation(path: &Path, a: &BenchArgs) -> Result<(), UserError> {
    let mut cfg = RunConfig::load(path)?;
    cfg.generations = u32::MAX;
    let threads = init_threads(a.threads);
    let dir = std::env::temp_dir().join(format!("mmevo-bench-generation-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let opts = RunOptions {
        parallel: threads > 1,
        stop_after: Some(a.generations.unwrap_or(20) as u32),
        ..RunOptions::default()
    };
    let t = std::time::Instant::now();
    let outcome = crate::run::start(&cfg, &dir, &opts);
    let total = t.elapsed().as_secs_f64();
    let timing = crate::load::read_text(&dir.join(crate::run::TIMING_FILE));
    let _ = std::fs::remove_dir_all(&dir);
    outcome?;
    let timing = timing?;
    // Generation 0 (the first evaluation) is left out: it is not a generation of evolution.
    // Wall time is the whole run's less generation 0, so records and checkpoints count.
    let (mut first, mut sim, mut n) = (0.0f64, 0.0f64, 0u32);
    for (i, line) in timing.lines().skip(1).enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        let cell = |k: usize| {
            cells
                .get(k)
                .and_then(|c| c.parse::<f64>().ok())
                .unwrap_or(0.0)
        };
        if i == 0 {
            first = cell(1);
        } else {
            sim += cell(3);
            n += 1;
        }
    }
    let wall = (total - first).max(0.0);
    let other = (wall - sim).max(0.0);
    let share = if wall > 0.0 { other / wall } else { 0.0 };
    if a.json {
        let obj = serde_json::json!({
            "config": path.display().to_string(),
            "generations": n,
            "threads": threads,
            "seconds_per_generation": wall / n.max(1) as f64,
            "simulation_seconds_per_generation": sim / n.max(1) as f64,
            "other_seconds_per_generation": other / n.max(1) as f64,
            "other_share": share,
        });
        outln!("{obj}");
    } else {
        outln!("config          {}", path.display());
        outln!("generations     {n} (after generation 0), threads {threads}");
        outln!("per generation  {:.4} s wall", wall / n.max(1) as f64);
        outln!("  simulation    {:.4} s", sim / n.max(1) as f64);
        outln!(
            "  everything else (mutation, compilation, world building, selection, records, checkpoint) {:.4} s = {:.1}%",
            other / n.max(1) as f64,
            100.0 * share
        );
    }
    Ok(())
}

/// Most nodes and links (hidden nodes plus links, over all networks) the bench's random networks
/// may hold: about 1.6 GB (measured: about 16 bytes each, genome and compiled network).
const MAX_BENCH_NETWORK_ELEMENTS: u64 = 100_000_000;
const BYTES_PER_NETWORK_ELEMENT: f64 = 16.0;

pub fn bench(a: BenchArgs) -> Result<(), UserError> {
    if let Some(path) = &a.generation {
        return bench_generation(path, &a);
    }
    if a.generations.is_some() {
        return Err(UserError(
            "--generations: counts the generations of --generation CONFIG, which was not given; \
             the world's bench plays one batch (see --episodes and --repeat)"
                .into(),
        ));
    }
    if a.recurrent > a.links {
        return Err(UserError(format!(
            "--recurrent: {} recurrent links, but the networks have --links {}: at most that many",
            a.recurrent, a.links
        )));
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
    let n_nets = if a.networks == 0 {
        a.episodes
    } else {
        a.networks.min(a.episodes)
    };
    // The networks' memory grows with their count times their size: bounded as a whole, since
    // each flag alone is within its limit but their product could ask for terabytes.
    let elements = n_nets as u64 * (a.hidden as u64 + a.links as u64);
    if elements > MAX_BENCH_NETWORK_ELEMENTS {
        return Err(UserError(format!(
            "--networks, --hidden and --links: {n_nets} networks{} of {} nodes and links each \
             make {elements} nodes and links in all, about {:.1} GB; at most {} (about {:.1} GB): \
             fewer or smaller networks",
            if a.networks == 0 {
                " (--networks 0: one per episode)"
            } else {
                ""
            },
            a.hidden + a.links,
            elements as f64 * BYTES_PER_NETWORK_ELEMENT / 1e9,
            MAX_BENCH_NETWORK_ELEMENTS,
            MAX_BENCH_NETWORK_ELEMENTS as f64 * BYTES_PER_NETWORK_ELEMENT / 1e9,
        )));
    }
    let nets: Vec<CompiledNetwork> = (0..n_nets)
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
            networks: [(i % n_nets) as u32; 4],
            seed: a.seed ^ (i as u64) << 1,
            trace: false,
        })
        .collect();
    let path = match &a.path {
        Some(name) => {
            mmevo_systems::wide::Path::parse(name).map_err(|e| UserError(format!("--path: {e}")))?
        }
        None => mmevo_systems::wide::path(),
    };
    // The stage table comes from a run of the batch with a timer around each stage, played
    // first: it also warms the process up (the first batch a process plays on 2 threads runs
    // about 10% slower than the next ones, whatever the batch; docs/performance.md). The
    // throughput is measured untimed after it: the median of `repeat` runs.
    let nets = Arc::new(nets);
    let play = |timed: bool| {
        run_batch_on(
            &cfg,
            nets.clone(),
            &specs,
            threads > 1,
            a.world_episodes,
            timed,
            path,
        )
        .map(|(_, stats)| stats)
        .map_err(|e| UserError(e.to_string()))
    };
    let timed = play(true)?;
    let mut runs = Vec::with_capacity(a.repeat);
    for _ in 0..a.repeat {
        runs.push(play(false)?);
    }
    let rates: Vec<f64> = runs
        .iter()
        .map(|s| s.monster_steps as f64 / s.run_seconds)
        .collect();
    // The run of median throughput (the lower middle one of an even number).
    let mut by_rate: Vec<usize> = (0..runs.len()).collect();
    by_rate.sort_by(|&i, &j| rates[i].total_cmp(&rates[j]));
    let median = by_rate[(runs.len() - 1) / 2];
    let stats = &runs[median];
    let rate = rates[median];
    let (slowest, fastest) = (rates[by_rate[0]], rates[by_rate[runs.len() - 1]]);
    let peak = crate::memory::peak_memory_bytes();
    if a.json {
        let stages: serde_json::Map<String, serde_json::Value> = timed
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
            "timed_seconds": timed.run_seconds,
            "path": path.name(),
            "runs_monster_steps_per_s": rates,
        });
        outln!("{obj}");
    } else {
        outln!("episodes        {}", stats.episodes);
        outln!("steps           {}", stats.steps);
        outln!("monster-steps   {}", stats.monster_steps);
        outln!("threads         {threads}");
        outln!("build           {:.3} s", stats.build_seconds);
        outln!("run             {:.3} s", stats.run_seconds);
        outln!("path            {}", path.name());
        if runs.len() > 1 {
            outln!(
                "throughput      {:.3} million monster-steps/s (median of {} runs; {:.3} to {:.3})",
                rate / 1e6,
                runs.len(),
                slowest / 1e6,
                fastest / 1e6
            );
        } else {
            outln!("throughput      {:.3} million monster-steps/s", rate / 1e6);
        }
        if let Some(p) = peak {
            outln!("peak memory     {:.1} MiB", p as f64 / (1024.0 * 1024.0));
        }
        outln!(
            "per episode     {} bytes of components (networks aside)",
            stats.bytes_per_episode
        );
        // Thread-seconds: each world steps on one thread, and the stages of all worlds add up.
        let staged: f64 = timed.stage_seconds.iter().map(|(_, s)| s).sum();
        outln!(
            "time per stage (a run with stage timers, played first: {:.3} s, {:+.1}% against the untimed run; thread-seconds, summed over worlds):",
            timed.run_seconds,
            100.0 * (timed.run_seconds / stats.run_seconds - 1.0)
        );
        for (name, s) in &timed.stage_seconds {
            outln!(
                "  {name:<16} {s:>8.3} s  {:>5.1}%",
                100.0 * s / staged.max(1e-12)
            );
        }
    }
    Ok(())
}
