//! Command-line interface: parses the arguments and dispatches to the command. Bad input is
//! reported with what to change and exit code 2.

mod args;

pub use args::*;

use crate::config::RunConfig;
use crate::load::UserError;
use crate::out::{out, outln, shown_name, stdout_outcome};
use crate::run::RunOptions;
use clap::Parser;
use mmevo_systems::init_threads;
use std::path::{Path, PathBuf};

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
        Command::Episode(a) => crate::episode::episode(a),
        Command::Bench(a) => crate::bench::bench(a),
        Command::Experiment(a) => experiment(a),
        Command::Report(a) => report(a),
        Command::Replay(a) => replay(a),
        Command::Inspect(a) => inspect(a),
        Command::Evaluate(a) => evaluate(a),
        Command::Behaviours(a) => behaviours(a),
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
    let threads = init_threads(a.play.threads);
    let source = match (&a.genome, &a.run) {
        (Some(g), _) => crate::check::Source::Genome(g),
        (None, Some(r)) => crate::check::Source::Run(r),
        (None, None) => unreachable!("clap requires --genome or --run"),
    };
    let req = crate::check::Request {
        speed: a.play.level,
        episodes: a.episodes,
        task: a.task,
        seed: a.play.seed,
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

fn behaviours(a: BehavioursArgs) -> Result<(), UserError> {
    use crate::behaviours as b;
    let threads = init_threads(a.play.threads);
    let req = b::Request {
        level: a.play.level,
        episodes: a.episodes,
        seed: a.play.seed,
    };
    let mut examples = Vec::new();
    if let Some(dir) = &a.experiment {
        let total = b::experiment_runs(dir)?;
        let pb = crate::out::progress_bar(
            total as u64,
            "{elapsed_precise} [{bar:30}] runs censused {pos}/{len} (eta {eta})",
            !(a.quiet || a.json),
        );
        let census = b::census_experiment(dir, req, threads > 1, &mut examples, || pb.inc(1))?;
        pb.finish_and_clear();
        if a.json {
            outln!(
                "{}",
                serde_json::to_string_pretty(&census).expect("a census serialises")
            );
        } else {
            outln!(
                "{}: {} episodes of each run's parents at its last level played; a run shows a \
                 behaviour seen in at least {} of its episodes",
                dir.display(),
                census.episodes_per_run,
                b::RUN_MIN_EPISODES
            );
            out!("{}", b::markdown_table(&census));
        }
    } else {
        let r = match (&a.genome, &a.run) {
            (Some(g), _) => b::census_genome(g, req, threads > 1, &mut examples)?,
            (None, Some(dir)) => b::census_run(
                dir,
                &dir.display().to_string(),
                req,
                threads > 1,
                &mut examples,
            )?,
            (None, None) => unreachable!("clap requires --genome, --run or --experiment"),
        };
        if a.json {
            outln!(
                "{}",
                serde_json::to_string_pretty(&r).expect("a census serialises")
            );
        } else {
            out!("{}", b::run_text(&r));
        }
    }
    if let Some(dir) = &a.pictures {
        for p in b::write_pictures(&examples, dir, "")? {
            if !a.json {
                outln!("  {}", p.display());
            }
        }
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
