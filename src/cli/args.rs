//! The commands and their flags, as clap parses them. The flags of `bench` and `episode` live
//! beside their commands.

use crate::bench::BenchArgs;
use crate::episode::{EpisodeArgs, TrialArgs};
use crate::flags::{at_most, between, generation_cap, seed_arg};
use clap::{Args, Parser, Subcommand};
use mmevo_systems::Task;
use std::path::PathBuf;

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
    /// Behaviour census: play fresh Fight episodes of a run's final parents and best genomes
    /// (or of a genome, or of every run of an experiment) and report the source's named
    /// behaviours seen in them (docs/behaviours.md).
    Behaviours(BehavioursArgs),
}

/// What `evaluate` and `behaviours` share: the level their fresh episodes are played at, a
/// genome's seed, and the threads.
#[derive(Args, Debug)]
pub struct FreshPlay {
    /// The opponent's speed as a fraction of the monsters' (0 to 1) [run: its last level
    /// played; genome: 1].
    #[arg(long)]
    pub level: Option<f32>,
    /// A genome's episodes come from this seed, through a stream of the command's own (a run's
    /// from the run's seed).
    #[arg(long, default_value_t = 0, value_parser = seed_arg)]
    pub seed: u64,
    /// Worker threads (0: one per core; at most 1024). Changes no result.
    #[arg(long, default_value_t = 0, value_parser = at_most::<1024>)]
    pub threads: usize,
}

#[derive(Args, Debug)]
#[command(group = clap::ArgGroup::new("source").required(true).args(["genome", "run", "experiment"]))]
pub struct BehavioursArgs {
    /// A saved genome (RON): played in all 4 slots.
    #[arg(long)]
    pub genome: Option<PathBuf>,
    /// A run's folder: its final parents, teamed as in training, and its best genomes.
    #[arg(long, value_name = "DIR")]
    pub run: Option<PathBuf>,
    /// An experiment's folder: every run that ended, counted per condition.
    #[arg(long, value_name = "DIR")]
    pub experiment: Option<PathBuf>,
    #[command(flatten)]
    pub play: FreshPlay,
    /// Episodes of the parents' teams per run (1 to 10,000); each best genome plays a quarter
    /// as many (at least 2); a genome plays 4 times as many.
    #[arg(long, default_value_t = crate::behaviours::DEFAULT_EPISODES, value_parser = between::<1, 10_000>)]
    pub episodes: usize,
    /// Print the census as JSON.
    #[arg(long)]
    pub json: bool,
    /// Also write each behaviour's example picture (PNG) into this folder.
    #[arg(long, value_name = "DIR")]
    pub pictures: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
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
    #[command(flatten)]
    pub play: FreshPlay,
    /// Fresh evaluations per genome (1 to 10,000) [run: its fresh_episodes; genome: 10].
    #[arg(long, value_parser = between::<1, 10_000>)]
    pub episodes: Option<usize>,
    /// Only this task's trials and objectives (fight or flight) [every task the run plays;
    /// genome: fight].
    #[arg(long)]
    pub task: Option<Task>,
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
