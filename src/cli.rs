//! Command-line interface. Bad input is reported with what to change and exit code 2.

use crate::config::RunConfig;
use crate::load::{UserError, load_ron, write_atomic};
use crate::run::RunOptions;
use clap::{Args, Parser, Subcommand};
use mmevo_systems::{
    BattleConfig, CompiledNetwork, EpisodeSpec, N_INPUTS, NetworkDesc, Task, init_threads,
    random_network, run_batch, run_batch_on,
};
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// `println!` to standard output, but a failed write never panics and never stops the
/// command: `mmevo inspect g.ron --dot | head -1` or `> /dev/full` must not crash, and a command
/// whose printout nobody reads still does all it was asked (writes its trace, reports its
/// failed runs). The first failure is kept ([`stdout_write`]) and decides the exit code.
macro_rules! outln {
    ($($t:tt)*) => {
        stdout_write(|w| std::io::Write::write_fmt(w, format_args!("{}\n", format_args!($($t)*))))
    };
}

/// `print!` to standard output, like [`outln!`].
macro_rules! out {
    ($($t:tt)*) => {
        stdout_write(|w| std::io::Write::write_fmt(w, format_args!($($t)*)))
    };
}

/// The first failed write to standard output, if any; once one failed, nothing more is
/// written.
static STDOUT_FAILED: std::sync::Mutex<Option<std::io::ErrorKind>> = std::sync::Mutex::new(None);

/// Writes to standard output unless an earlier write failed; keeps the first failure.
fn stdout_write(f: impl FnOnce(&mut std::io::StdoutLock<'_>) -> std::io::Result<()>) {
    let mut failed = STDOUT_FAILED.lock().unwrap_or_else(|e| e.into_inner());
    if failed.is_some() {
        return;
    }
    if let Err(e) = f(&mut std::io::stdout().lock()) {
        *failed = Some(e.kind());
    }
}

/// What a failed write to standard output makes of a command that otherwise succeeded: a
/// closed pipe (the reader had all it wanted, as with `| head`) is no failure; any other (a full
/// disk) is an error that says so.
fn stdout_outcome() -> Result<(), UserError> {
    let failed = *STDOUT_FAILED.lock().unwrap_or_else(|e| e.into_inner());
    match failed {
        None | Some(std::io::ErrorKind::BrokenPipe) => Ok(()),
        Some(kind) => Err(UserError(format!(
            "cannot write to standard output: {}",
            std::io::Error::from(kind)
        ))),
    }
}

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
    /// Evolve: a run of multiobjective neuroevolution, written to a folder.
    Run(RunArgs),
    /// NSGA-II ranks and crowding distances of the points in a CSV file.
    Pareto(ParetoArgs),
    /// Play one episode (the same network in all 4 slots) and print its objectives.
    Episode(EpisodeArgs),
    /// Measure the world's throughput on a batch of random evolved-size networks.
    Bench(BenchArgs),
    /// Run configurations times seeds 1..=runs as independent runs, in parallel, resumably.
    Experiment(ExperimentArgs),
    /// Build a report (Markdown, SVG and PNG figures) from an experiment's run folders.
    Report(ReportArgs),
    /// Picture an episode of a genome: an HTML player, a trajectory image or a GIF.
    Replay(ReplayArgs),
    /// Summarise a genome, or draw its network as a Graphviz DOT graph.
    Inspect(InspectArgs),
    /// Fresh check: play a genome, or a run's final parents, on fresh episodes and set the
    /// fresh means (95% intervals) beside the recorded ones and the goals.
    Evaluate(EvaluateArgs),
}

#[derive(Args, Debug)]
#[command(group = clap::ArgGroup::new("source").required(true).args(["genome", "run"]))]
pub struct EvaluateArgs {
    /// A saved genome (RON): played in all 4 slots.
    #[arg(long)]
    pub genome: Option<PathBuf>,
    /// A run's folder: its parents (the final ones, once it has finished), teamed as in
    /// training; by default at its last level played with its `fresh_episodes`, which is the
    /// check in its summary.json.
    #[arg(long, value_name = "DIR")]
    pub run: Option<PathBuf>,
    /// The opponent's speed as a fraction of the monsters' (0 to 1) [run: its last level
    /// played; genome: 1].
    #[arg(long)]
    pub level: Option<f32>,
    /// Fresh evaluations per genome (1 to 10,000) [run: its fresh_episodes; genome: 10].
    #[arg(long, value_parser = between::<1, 10_000>)]
    pub episodes: Option<usize>,
    /// Only this task's trials and objectives (fight or flight) [every task the run plays;
    /// genome: fight].
    #[arg(long)]
    pub task: Option<Task>,
    /// A genome's episodes come from this seed's fresh stream (a run's from its own seed).
    #[arg(long, default_value_t = 0, value_parser = seed_arg)]
    pub seed: u64,
    /// Worker threads (0: one per core; at most 1024). Changes no result.
    #[arg(long, default_value_t = 0, value_parser = at_most::<1024>)]
    pub threads: usize,
    /// Print the check as JSON (the form of summary.json's fresh_check).
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
#[command(group = clap::ArgGroup::new("source").required(true).args(["genome", "run"]))]
pub struct ReplayArgs {
    /// A saved genome (RON).
    #[arg(long)]
    pub genome: Option<PathBuf>,
    /// A finished run's folder: its best genome of --objective is played, with its task settings.
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// With --run: whose best genome (default: the run's first objective).
    #[arg(long, requires = "run")]
    pub objective: Option<String>,
    #[command(flatten)]
    pub trial: TrialArgs,
    /// The picture: .html (a player), .png or .svg (trajectories), .gif (an animation).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// A saved genome (RON), for example a run's best_damage_dealt.ron.
    pub genome: PathBuf,
    /// Print a Graphviz DOT graph instead of the summary.
    #[arg(long)]
    pub dot: bool,
    /// With --dot: draw every input, also those no link reads.
    #[arg(long, requires = "dot")]
    pub all_inputs: bool,
}

#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// The configurations (RON), one condition each.
    #[arg(required_unless_present = "status")]
    pub configs: Vec<PathBuf>,
    /// Runs per configuration: seeds 1..=runs (at most 100,000).
    #[arg(long, value_parser = between::<1, 100_000>, required_unless_present = "status")]
    pub runs: Option<usize>,
    /// The experiment's folder: runs go to OUT/<config file stem>/seed-<k>.
    #[arg(long, required_unless_present = "status")]
    pub out: Option<PathBuf>,
    /// Runs played at once, each on one thread (0: one per core; at most 1024).
    #[arg(long, default_value_t = 0, value_parser = at_most::<1024>)]
    pub jobs: usize,
    /// Override every configuration's generation cap (0 to 10,000,000).
    #[arg(long, value_parser = generation_cap)]
    pub generations: Option<u32>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Play only the I-th run of the plan (from 0: each condition's seeds 1..=runs, conditions
    /// in the order given), resuming it if it has a checkpoint. Processes with different
    /// indices may share one --out: each locks only its run's folder.
    #[arg(long, value_name = "I", conflicts_with_all = ["slurm", "status"])]
    pub index: Option<usize>,
    /// Submit the runs not yet finished to Slurm as a job array (one task a run, one CPU a
    /// task), writing OUT/slurm/experiment.sbatch, and print the job id.
    #[arg(long, conflicts_with = "status")]
    pub slurm: bool,
    /// With --slurm: the partition.
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// With --slurm: each task's time limit (HH:MM:SS); a task killed at it leaves a
    /// checkpoint, and submitting again resumes it.
    #[arg(long, requires = "slurm", value_name = "HH:MM:SS")]
    pub time: Option<String>,
    /// With --slurm: memory per run (sbatch --mem), e.g. 500M.
    #[arg(long, requires = "slurm", value_name = "M")]
    pub mem_per_run: Option<String>,
    /// With --slurm: at most K tasks at once (%K).
    #[arg(long, requires = "slurm", value_name = "K", value_parser = between::<1, 1_000_000>)]
    pub max_running: Option<usize>,
    /// With --slurm: a further sbatch option for the script (repeatable), e.g.
    /// --sbatch-arg=--account=lab.
    #[arg(
        long,
        requires = "slurm",
        value_name = "ARG",
        allow_hyphen_values = true
    )]
    pub sbatch_arg: Vec<String>,
    /// With --slurm: write the script only, submit nothing.
    #[arg(long, requires = "slurm")]
    pub dry_run: bool,
    /// The runs of the experiment in DIR, per condition: finished, running (generation and
    /// speed), stopped and not started, from the run folders alone; and the Slurm states of
    /// its submitted tasks when squeue is there.
    #[arg(long, value_name = "DIR")]
    pub status: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The experiment's folder (made by `mmevo experiment`).
    pub dir: PathBuf,
    /// Where the report goes (default: DIR/report).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The run configuration (RON).
    #[arg(required_unless_present = "resume", conflicts_with = "resume")]
    pub config: Option<PathBuf>,
    /// The run folder (default: runs/<config file name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override the configuration's seed.
    #[arg(long, value_parser = seed_arg)]
    pub seed: Option<u64>,
    /// Override the generation cap (0 to 10,000,000).
    #[arg(long, value_parser = generation_cap)]
    pub generations: Option<u32>,
    /// Worker threads (0: one per core; at most 1024).
    #[arg(long, default_value_t = 0, value_parser = at_most::<1024>)]
    pub threads: usize,
    /// Continue the stopped run in this folder.
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// Episodes per world (0: the engine's default, 256); changes no result, only speed and
    /// memory.
    #[arg(long, default_value_t = 0, value_name = "N", value_parser = at_most::<{ mmevo_systems::MAX_WORLD_EPISODES }>)]
    pub world_episodes: usize,
    /// Stop after this many generations of this session, leaving a resumable run.
    #[arg(long, value_name = "N")]
    pub stop_after: Option<u32>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct ParetoArgs {
    /// A CSV file: a header of objective names, one row of numbers per point.
    pub file: PathBuf,
    /// The objectives are to be minimised (default: maximised).
    #[arg(long)]
    pub minimize: bool,
    /// Also mark the K points NSGA-II survival keeps.
    #[arg(long, value_name = "K")]
    pub select: Option<usize>,
}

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

/// A count flag from `MIN` to `MAX` (clap reports anything else as a usage error, exit code 2,
/// with the flag's name).
fn between<const MIN: usize, const MAX: usize>(s: &str) -> Result<usize, String> {
    let n: usize = s
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number from {MIN} to {MAX}"))?;
    if n < MIN {
        return Err(format!("{n} is too small: at least {MIN}"));
    }
    if n > MAX {
        return Err(format!("{n} is too large: at most {MAX}"));
    }
    Ok(n)
}

/// A count flag from 0 to `MAX`: a usage error (exit 2) naming the flag otherwise.
fn at_most<const MAX: usize>(s: &str) -> Result<usize, String> {
    let n: usize = s
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number from 0 to {MAX}"))?;
    if n > MAX {
        return Err(format!("{n} is too large: at most {MAX}"));
    }
    Ok(n)
}

/// A configuration's name as the terminal shows it: control characters (a line break, an
/// escape sequence) escaped, so a name cannot break a table or recolour the terminal; an empty
/// name shown as `(no name)`.
pub fn shown_name(name: &str) -> String {
    if name.is_empty() {
        "(no name)".to_string()
    } else if name.chars().any(char::is_control) {
        name.escape_default().collect()
    } else {
        name.to_string()
    }
}

/// A seed: any 64-bit whole number.
fn seed_arg(s: &str) -> Result<u64, String> {
    s.parse()
        .map_err(|_| format!("`{s}` is not a whole number from 0 to {}", u64::MAX))
}

/// The bench's episode length, as a configuration's `battle.steps` allows it.
fn bench_steps(s: &str) -> Result<u32, String> {
    between::<1, 1_000_000>(s).map(|n| n as u32)
}

/// A generation cap, as a configuration's `generations` allows it.
fn generation_cap(s: &str) -> Result<u32, String> {
    let n = at_most::<{ crate::config::MAX_GENERATIONS as usize }>(s)?;
    Ok(n as u32)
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
        Command::Run(a) => run(a),
        Command::Pareto(a) => pareto(a),
        Command::Episode(a) => episode(a),
        Command::Bench(a) => bench(a),
        Command::Experiment(a) => experiment(a),
        Command::Report(a) => report(a),
        Command::Replay(a) => replay(a),
        Command::Inspect(a) => inspect(a),
        Command::Evaluate(a) => evaluate(a),
    };
    match result.and_then(|()| stdout_outcome()) {
        Ok(()) => 0,
        Err(e) => {
            // Standard error may be closed or full too: the exit code still says it failed.
            use std::io::Write as _;
            let _ = writeln!(std::io::stderr(), "error: {e}");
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

fn run(a: RunArgs) -> Result<(), UserError> {
    let threads = init_threads(a.threads);
    let opts = RunOptions {
        parallel: threads > 1,
        progress: !a.quiet,
        stop_after: a.stop_after,
        world_episodes: a.world_episodes,
    };
    let outcome = if let Some(dir) = &a.resume {
        if a.seed.is_some() || a.generations.is_some() || a.out.is_some() {
            return Err(UserError("--resume continues a run as configured: --seed, --generations and --out cannot be changed".into()));
        }
        crate::run::resume(dir, &opts)?
    } else {
        let path = a
            .config
            .as_ref()
            .expect("clap requires CONFIG without --resume");
        let mut cfg = RunConfig::load(path)?;
        if let Some(s) = a.seed {
            cfg.seed = s;
        }
        if let Some(g) = a.generations {
            cfg.generations = g;
        }
        cfg.validate()
            .map_err(|e| UserError(format!("after the command-line overrides: {e}")))?;
        cfg.print_warnings(path);
        let dir = a.out.clone().unwrap_or_else(|| {
            let stem = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "run".into());
            PathBuf::from("runs").join(stem)
        });
        crate::run::start(&cfg, &dir, &opts)?
    };
    print_outcome(&outcome)?;
    Ok(())
}

fn print_outcome(o: &crate::run::RunOutcome) -> Result<(), UserError> {
    let cfg = RunConfig::load(&o.dir.join(crate::run::CONFIG_FILE))?;
    let st = &o.state;
    if !o.finished {
        outln!(
            "stopped after generation {} in {}; continue with `mmevo run --resume {}`",
            st.generation,
            o.dir.display(),
            o.dir.display()
        );
        return Ok(());
    }
    outln!(
        "{}: {} after {} generations ({} episodes) in {}",
        shown_name(&cfg.name),
        if st.goals.success {
            "success"
        } else {
            "not finished by the cap"
        },
        st.generation,
        st.episodes_total,
        o.dir.display()
    );
    for (speed, b) in cfg.levels.iter().zip(&st.goals.beaten_at) {
        match b {
            Some(g) => outln!("  speed {speed:<5} beaten at generation {g}"),
            None => outln!("  speed {speed:<5} not beaten"),
        }
    }
    if st.goals.raises > 0 {
        outln!(
            "  goals raised {} times after the last level (open-ended TUG)",
            st.goals.raises
        );
    }
    match &o.fresh {
        Some(f) => print_fresh_check(f),
        None => {
            for ((o, x), goal) in cfg
                .objectives()
                .iter()
                .zip(&st.goals.means)
                .zip(&st.goals.goals)
            {
                outln!(
                    "  {:<20} parents' mean {:>9.3}   (goal {})",
                    o.name,
                    x + 0.0,
                    goal + 0.0
                );
            }
        }
    }
    Ok(())
}

/// A fresh check as a table: per objective the recorded and the fresh mean with its 95%
/// interval, and whether each meets the goal.
pub fn print_fresh_check(f: &crate::fresh::FreshCheck) {
    outln!(
        "  fresh check: {} episodes ({} per genome) at speed {}, on seeds no training trial used",
        f.episodes,
        f.episodes_each,
        f.speed
    );
    outln!(
        "  {:<20} {:>9} {:>9}  {:<21} {:>8}  fresh meets it",
        "objective",
        "recorded",
        "fresh",
        "95% interval",
        "goal"
    );
    for c in &f.objectives {
        let recorded = c
            .recorded_mean
            .map_or_else(|| "-".to_string(), |m| format!("{:.3}", m + 0.0));
        let verdict = match (c.fresh_meets_goal, c.recorded_meets_goal) {
            (true, _) => "yes",
            (false, Some(true)) => "NO (the recorded mean claims it)",
            (false, _) => "no",
        };
        outln!(
            "  {:<20} {:>9} {:>9.3}  [{:>8.3}, {:>8.3}]  {:>8}  {verdict}",
            c.name,
            recorded,
            c.fresh_mean + 0.0,
            c.fresh_ci95[0] + 0.0,
            c.fresh_ci95[1] + 0.0,
            c.goal + 0.0
        );
    }
}

fn pareto(a: ParetoArgs) -> Result<(), UserError> {
    if a.file.as_os_str() == "-" {
        return Err(UserError(
            "-: reading the points from standard input is not supported; give a CSV file".into(),
        ));
    }
    let text = crate::load::read_text(&a.file)?;
    // With 4 or more objectives the sort's worst case is quadratic in the points (ENS-BS,
    // `nsga2::non_dominated_sort`): say so before a long wait.
    let mut rows = text.lines().filter(|l| !l.trim().is_empty());
    let m = rows.next().map_or(0, |h| h.split(',').count());
    let n = rows.count();
    if m >= 4 && n > 20_000 {
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr(),
            "warning: {}: {n} points of {m} objectives: with 4 or more objectives the sort can \
             take time growing with the square of the points (60,000 points of 20 objectives \
             take about half a minute on a 2-core machine)",
            a.file.display()
        );
    }
    let out = crate::pareto::annotate(&a.file.display().to_string(), &text, a.minimize, a.select)?;
    out!("{out}");
    Ok(())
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

fn bench(a: BenchArgs) -> Result<(), UserError> {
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

fn experiment(a: ExperimentArgs) -> Result<(), UserError> {
    use crate::experiment::{ExperimentOptions, RunStatus, run_experiment};
    if let Some(dir) = &a.status {
        return experiment_status(dir);
    }
    let (Some(runs), Some(out)) = (a.runs, a.out.clone()) else {
        unreachable!("clap requires --runs and --out without --status")
    };
    let opts = ExperimentOptions {
        runs: runs as u32,
        jobs: a.jobs,
        generations: a.generations,
        progress: !a.quiet && a.index.is_none(),
        index: a.index,
    };
    let out = out.as_path();
    if a.slurm {
        let s = crate::cluster::SlurmOptions {
            partition: a.partition.clone(),
            time: a.time.clone(),
            mem_per_run: a.mem_per_run.clone(),
            max_running: a.max_running,
            sbatch_args: a.sbatch_arg.clone(),
            dry_run: a.dry_run,
        };
        let subs = crate::cluster::submit(&a.configs, out, &opts, &s)?;
        if subs.is_empty() {
            outln!(
                "every run of the experiment in {} has finished: nothing to submit",
                out.display()
            );
        }
        for sub in &subs {
            match &sub.job_id {
                Some(id) => outln!(
                    "submitted job {id}: {} tasks ({})",
                    sub.indices.len(),
                    sub.script.display()
                ),
                None => outln!(
                    "wrote {} ({} tasks; --dry-run: not submitted)",
                    sub.script.display(),
                    sub.indices.len()
                ),
            }
        }
        return Ok(());
    }
    let o = run_experiment(&a.configs, out, &opts)?;
    outln!(
        "{} runs in {:.1} s with {} jobs; experiment folder {}",
        o.runs.len(),
        o.seconds,
        o.jobs,
        out.display()
    );
    outln!(
        "  {:<24} {:>5} {:>9} {:>8} {:>8} {:>7}",
        "condition",
        "runs",
        "successes",
        "skipped",
        "resumed",
        "failed"
    );
    let mut failures = Vec::new();
    for (i, c) in o.conditions.iter().enumerate() {
        let runs: Vec<_> = o.runs.iter().filter(|r| r.condition == i).collect();
        let count = |f: &dyn Fn(&RunStatus) -> bool| runs.iter().filter(|r| f(&r.status)).count();
        let name = shown_name(&c.name);
        outln!(
            "  {:<24} {:>5} {:>9} {:>8} {:>8} {:>7}",
            name,
            runs.len(),
            runs.iter().filter(|r| r.success == Some(true)).count(),
            count(&|s| *s == RunStatus::Skipped),
            count(&|s| *s == RunStatus::Resumed),
            count(&|s| matches!(s, RunStatus::Failed(_)))
        );
        for r in &runs {
            if let RunStatus::Failed(why) = &r.status {
                failures.push(format!("{}: {why}", r.dir.display()));
            }
        }
    }
    if !failures.is_empty() {
        return Err(UserError(format!(
            "{} runs failed:\n  {}",
            failures.len(),
            failures.join("\n  ")
        )));
    }
    outln!("report: mmevo report {}", out.display());
    Ok(())
}

/// `mmevo experiment --status DIR`.
fn experiment_status(dir: &Path) -> Result<(), UserError> {
    use crate::cluster::RunStanding;
    let conditions = crate::cluster::standing(dir)?;
    outln!(
        "  {:<24} {:>5} {:>9} {:>9} {:>8} {:>8} {:>12}",
        "condition",
        "runs",
        "finished",
        "successes",
        "running",
        "stopped",
        "not started"
    );
    let mut running = Vec::new();
    for c in &conditions {
        let count = |f: &dyn Fn(&RunStanding) -> bool| c.runs.iter().filter(|r| f(&r.1)).count();
        outln!(
            "  {:<24} {:>5} {:>9} {:>9} {:>8} {:>8} {:>12}",
            shown_name(&c.name),
            c.runs.len(),
            count(&|s| matches!(s, RunStanding::Finished { .. })),
            count(&|s| matches!(s, RunStanding::Finished { success: true, .. })),
            count(&|s| matches!(s, RunStanding::Running { .. })),
            count(&|s| matches!(s, RunStanding::Stopped { .. })),
            count(&|s| *s == RunStanding::NotStarted)
        );
        for (rel, s) in &c.runs {
            match s {
                RunStanding::Running { generation, speed } => {
                    running.push(format!("{rel}: running, generation {generation}, speed {speed}"))
                }
                RunStanding::Stopped { generation, speed } => running.push(format!(
                    "{rel}: stopped at generation {generation}, speed {speed} (resumes when played again)"
                )),
                _ => {}
            }
        }
    }
    for r in running {
        outln!("  {r}");
    }
    if let Some(states) = crate::cluster::slurm_states(dir) {
        let mut by: std::collections::BTreeMap<&str, usize> = Default::default();
        for (_, st) in &states {
            *by.entry(st.as_str()).or_default() += 1;
        }
        if by.is_empty() {
            outln!("  slurm: no task of the submitted jobs is pending or running");
        } else {
            let list: Vec<String> = by.iter().map(|(s, n)| format!("{n} {s}")).collect();
            outln!("  slurm tasks: {}", list.join(", "));
        }
    }
    Ok(())
}

fn report(a: ReportArgs) -> Result<(), UserError> {
    let an = crate::report::analyse(&a.dir)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| a.dir.join(crate::experiment::REPORT_FOLDER));
    let files = crate::report::write_report(&an, &out)?;
    outln!("report: {}", files.markdown.display());
    for f in &files.figures {
        outln!("  {}", f.display());
    }
    Ok(())
}

fn replay(a: ReplayArgs) -> Result<(), UserError> {
    let (path, format, trace) = crate::replay::replay(
        a.genome.as_deref(),
        a.run.as_deref(),
        a.objective.as_deref(),
        a.trial.task,
        a.trial.level,
        a.trial.seed,
        &a.out,
    )?;
    outln!(
        "{}: {:?} of a {} episode at speed {}, seed {} ({} steps, end {}; {})",
        path.display(),
        format,
        trace.task,
        trace.level_speed,
        trace.seed,
        trace.steps_run,
        trace.end,
        crate::replay::objectives_text(&trace)
    );
    Ok(())
}

fn evaluate(a: EvaluateArgs) -> Result<(), UserError> {
    let threads = init_threads(a.threads);
    let source = match (&a.genome, &a.run) {
        (Some(g), _) => crate::check::Source::Genome(g),
        (None, Some(r)) => crate::check::Source::Run(r),
        (None, None) => unreachable!("clap requires --genome or --run"),
    };
    let req = crate::check::Request {
        speed: a.level,
        episodes: a.episodes,
        task: a.task,
        seed: a.seed,
    };
    let check = crate::check::check_source(source, req, threads > 1)?;
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&check).expect("a fresh check serialises")
        );
    } else {
        match source {
            crate::check::Source::Genome(p) => outln!("{}", p.display()),
            crate::check::Source::Run(p) => outln!("{}: its parents", p.display()),
        }
        print_fresh_check(&check);
    }
    Ok(())
}

fn inspect(a: InspectArgs) -> Result<(), UserError> {
    let g = crate::genome_loader::load_genome(&a.genome)?;
    if a.dot {
        out!("{}", crate::inspect::dot(&g, a.all_inputs));
    } else {
        outln!("{}", a.genome.display());
        out!("{}", crate::inspect::summary(&g));
    }
    Ok(())
}
