//! An experiment: several configurations ("conditions") times seeds `1..=runs`, one run folder
//! each (`DIR/<config file stem>/seed-<k>`), run in parallel, one run per worker thread and each
//! run single-threaded inside. Rerunning the same command skips finished runs (their
//! `summary.json` exists) and resumes unfinished ones from their checkpoints.
//!
//! `DIR/experiment.ron` lists the conditions and their runs; `mmevo report DIR` reads it.

use crate::config::RunConfig;
use crate::load::{UserError, load_ron, write_atomic};
use crate::run::{self, RunOptions};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The name of the experiment's index file.
pub const EXPERIMENT_FILE: &str = "experiment.ron";

/// The folder `mmevo report DIR` writes into by default (`DIR/report`): no condition may use it.
pub const REPORT_FOLDER: &str = "report";

/// One condition of an experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    /// The configuration's `name` (its file stem when the name is empty): shown in reports.
    pub name: String,
    /// The folder of its runs under the experiment's folder: the configuration file's stem.
    pub folder: String,
    /// The configuration file it was made from, as given on the command line.
    pub config: String,
    /// Its runs' folders, relative to the experiment's folder (`<folder>/seed-<k>`), by seed.
    pub runs: Vec<String>,
}

/// `DIR/experiment.ron`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// The generation cap given with `--generations`, if any (otherwise each configuration's).
    #[serde(default)]
    pub generations: Option<u32>,
    pub conditions: Vec<Condition>,
}

impl Experiment {
    /// Reads `DIR/experiment.ron`.
    pub fn load(dir: &Path) -> Result<Experiment, UserError> {
        load_ron(&dir.join(EXPERIMENT_FILE))
    }

    fn write(&self, dir: &Path) -> Result<(), UserError> {
        let path = dir.join(EXPERIMENT_FILE);
        let text = ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .expect("an experiment serialises")
            + "\n";
        write_atomic(&path, text.as_bytes())
            .map_err(|e| UserError::in_file(&path, format!("cannot write: {e}")))
    }
}

/// How an experiment is driven.
#[derive(Clone, Debug)]
pub struct ExperimentOptions {
    /// Runs per configuration: seeds `1..=runs`.
    pub runs: u32,
    /// Runs played at once (0: one per core).
    pub jobs: usize,
    /// Override every configuration's generation cap.
    pub generations: Option<u32>,
    /// Show the overall progress bar.
    pub progress: bool,
    /// Play only this run of the plan (0-based, conditions in order, seeds 1..=runs within
    /// each), resuming it if it has a checkpoint; the experiment's folder is not locked (only
    /// the run's folder is), so processes with different indices share it.
    pub index: Option<usize>,
}

/// The lock file taken while an experiment's index (`experiment.ron`) is merged and written:
/// waited for, and held only for that.
pub const INDEX_LOCK_FILE: &str = ".mmevo-index.lock";

/// What became of one run.
#[derive(Clone, Debug, PartialEq)]
pub enum RunStatus {
    /// Its `summary.json` was there already: not touched.
    Skipped,
    /// Started from the beginning and finished.
    Started,
    /// Resumed from its checkpoint and finished.
    Resumed,
    /// Failed with this message.
    Failed(String),
}

/// One run of the experiment.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub condition: usize,
    pub seed: u64,
    pub dir: PathBuf,
    pub status: RunStatus,
    /// Whether every level was beaten (for runs that ended).
    pub success: Option<bool>,
    /// Generations the run lasted (for runs that ended).
    pub generations: Option<u32>,
}

/// The result of `run_experiment`.
#[derive(Clone, Debug)]
pub struct ExperimentOutcome {
    /// The index as written (this command's conditions merged into any earlier ones).
    pub experiment: Experiment,
    /// This command's conditions, in command-line order (`RunResult::condition` indexes them).
    pub conditions: Vec<Condition>,
    pub runs: Vec<RunResult>,
    pub jobs: usize,
    pub seconds: f64,
}

struct Job {
    condition: usize,
    seed: u64,
    dir: PathBuf,
    cfg: RunConfig,
    resume: bool,
    finished: bool,
}

fn stem_of(path: &Path) -> Result<String, UserError> {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty() && s != "." && s != "..")
        .ok_or_else(|| UserError::in_file(path, "has no file name to name its condition folder"))
}

/// Reads `summary.json`'s success flag and generation count.
pub fn read_summary_brief(dir: &Path) -> Option<(bool, u32)> {
    let text = crate::load::read_text(&dir.join(run::SUMMARY_FILE)).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some((
        v.get("success")?.as_bool()?,
        v.get("generations_run")?.as_u64()? as u32,
    ))
}

/// Plans the runs: loads and checks every configuration, and refuses run folders that hold a
/// run of another configuration.
fn plan(
    configs: &[PathBuf],
    dir: &Path,
    opts: &ExperimentOptions,
) -> Result<(Vec<Condition>, Vec<Job>), UserError> {
    if configs.is_empty() {
        return Err(UserError("give at least one configuration file".into()));
    }
    if opts.runs == 0 {
        return Err(UserError("--runs: must be at least 1".into()));
    }
    let mut conditions = Vec::new();
    let mut jobs = Vec::new();
    for (c, path) in configs.iter().enumerate() {
        let base = RunConfig::load(path)?;
        base.print_warnings(path);
        let folder = stem_of(path)?;
        if let Some(other) = conditions
            .iter()
            .position(|x: &Condition| x.folder == folder)
        {
            return Err(UserError(format!(
                "{} and {} have the same file name `{folder}`: their run folders would be the same; rename one",
                configs[other].display(),
                path.display()
            )));
        }
        // Names the experiment's own files and folders take beside the condition folders.
        let taken = if folder == REPORT_FOLDER {
            Some("where `mmevo report DIR` writes its report".to_string())
        } else if folder == EXPERIMENT_FILE || folder == run::LOCK_FILE {
            Some("where the experiment keeps its own file of that name".to_string())
        } else if folder.starts_with('.') {
            Some("a hidden folder (a condition's folder name cannot start with `.`)".to_string())
        } else {
            None
        };
        if let Some(why) = taken {
            let shown = folder.escape_debug();
            return Err(UserError::in_file(
                path,
                format!(
                    "its file name `{shown}` would name its run folder DIR/{shown}, {why}; \
                     rename the file"
                ),
            ));
        }
        let name = if base.name.is_empty() {
            folder.clone()
        } else {
            base.name.clone()
        };
        if let Some(other) = conditions.iter().position(|x: &Condition| x.name == name) {
            return Err(UserError(format!(
                "{} and {} are both named `{name}`: reports tell conditions apart by name; give \
                 each configuration its own `name`",
                configs[other].display(),
                path.display()
            )));
        }
        let mut runs = Vec::new();
        for k in 1..=opts.runs as u64 {
            let mut cfg = base.clone();
            cfg.seed = k;
            if let Some(g) = opts.generations {
                cfg.generations = g;
            }
            cfg.validate().map_err(|e| {
                UserError(format!(
                    "{} after the command-line overrides: {e}",
                    path.display()
                ))
            })?;
            let rel = format!("{folder}/seed-{k}");
            let run_dir = dir.join(&rel);
            let cfg_path = run_dir.join(run::CONFIG_FILE);
            let mut resume = false;
            if cfg_path.exists() {
                let existing = RunConfig::load(&cfg_path)?;
                if existing != cfg {
                    return Err(UserError(format!(
                        "{}: holds a run of another configuration than {} with seed {k}{}; remove the folder or choose another --out",
                        run_dir.display(),
                        path.display(),
                        if existing.generations != cfg.generations {
                            format!(
                                " (its generation cap is {}, this command's {})",
                                existing.generations, cfg.generations
                            )
                        } else {
                            String::new()
                        }
                    )));
                }
                resume = true;
            }
            let finished = run_dir.join(run::SUMMARY_FILE).exists();
            jobs.push(Job {
                condition: c,
                seed: k,
                dir: run_dir,
                cfg,
                resume,
                finished,
            });
            runs.push(rel);
        }
        conditions.push(Condition {
            name,
            folder,
            config: path.display().to_string(),
            runs,
        });
    }
    Ok((conditions, jobs))
}

/// Merges this command's conditions into an existing experiment index: conditions it does not
/// name are kept, runs listed before whose folders still exist are kept.
fn merge(
    dir: &Path,
    mut new: Vec<Condition>,
    generations: Option<u32>,
) -> Result<Experiment, UserError> {
    let path = dir.join(EXPERIMENT_FILE);
    if !path.exists() {
        return Ok(Experiment {
            generations,
            conditions: new,
        });
    }
    // An index that cannot be read is not overwritten: the conditions it lists would be lost.
    let old = Experiment::load(dir).map_err(|e| {
        UserError(format!(
            "{e}\n(the experiment's index cannot be read; mend or remove it, and the runs it \
             lists are found again when their configurations are given)"
        ))
    })?;
    if old.generations != generations {
        let cap =
            |g: Option<u32>| g.map_or("each configuration's own".to_string(), |g| g.to_string());
        return Err(UserError::in_file(
            &path,
            format!(
                "field `generations`: the experiment was run with a cap of {} generations, this \
                 command asks for {}; use the same cap, or another folder",
                cap(old.generations),
                cap(generations)
            ),
        ));
    }
    for c in &new {
        if let Some(oc) = old
            .conditions
            .iter()
            .find(|oc| oc.name == c.name && oc.folder != c.folder)
        {
            return Err(UserError::in_file(
                &path,
                format!(
                    "already holds a condition named `{}` (from {}, runs in {}/): reports tell \
                     conditions apart by name; give {} another `name`",
                    c.name, oc.config, oc.folder, c.config
                ),
            ));
        }
    }
    let mut conditions = Vec::new();
    for oc in old.conditions {
        if let Some(i) = new.iter().position(|c| c.folder == oc.folder) {
            let mut c = new.remove(i);
            let mut seen: BTreeSet<String> = c.runs.iter().cloned().collect();
            for r in oc.runs {
                if dir.join(&r).is_dir() && seen.insert(r.clone()) {
                    c.runs.push(r);
                }
            }
            c.runs.sort_by_key(|r| seed_of(r).unwrap_or(u64::MAX));
            conditions.push(c);
        } else {
            conditions.push(oc);
        }
    }
    conditions.extend(new);
    Ok(Experiment {
        generations,
        conditions,
    })
}

/// The seed in a run folder's name `.../seed-<k>`.
pub fn seed_of(rel: &str) -> Option<u64> {
    rel.rsplit('/').next()?.strip_prefix("seed-")?.parse().ok()
}

/// The last generation recorded in a run folder (for the progress display).
fn last_generation(dir: &Path) -> Option<u64> {
    run::recorded_rows(&dir.join(run::GENERATIONS_FILE))
        .ok()?
        .checked_sub(1)
}

/// Merges this command's conditions into `DIR/experiment.ron` and writes it, holding
/// [`INDEX_LOCK_FILE`] so that processes playing single runs of the experiment (`--index`)
/// write it one at a time.
fn write_index(
    dir: &Path,
    conditions: &[Condition],
    generations: Option<u32>,
) -> Result<Experiment, UserError> {
    let _index_lock = run::wait_for_lock(dir, INDEX_LOCK_FILE)?;
    // An experiment killed while it wrote its index left the index's temporary file.
    run::remove_stale_temporaries_of(dir, EXPERIMENT_FILE);
    let experiment = merge(dir, conditions.to_vec(), generations)?;
    experiment.write(dir)?;
    Ok(experiment)
}

/// Plans the experiment and writes its index (`DIR/experiment.ron`) without playing a run, as
/// a submission to a cluster does before its tasks start.
pub fn write_index_of(
    configs: &[PathBuf],
    dir: &Path,
    opts: &ExperimentOptions,
) -> Result<Experiment, UserError> {
    let (conditions, _) = plan(configs, dir, opts)?;
    std::fs::create_dir_all(dir)
        .map_err(|e| UserError::in_file(dir, format!("cannot create the folder: {e}")))?;
    write_index(dir, &conditions, opts.generations)
}

/// The planned runs of an experiment, in the order `--index` counts them: each condition's
/// seeds `1..=runs`, conditions in the order given. Returns (condition folder, seed, run
/// folder, finished) for each.
pub fn planned_runs(
    configs: &[PathBuf],
    dir: &Path,
    opts: &ExperimentOptions,
) -> Result<Vec<(String, u64, PathBuf, bool)>, UserError> {
    let (conditions, jobs) = plan(configs, dir, opts)?;
    Ok(jobs
        .into_iter()
        .map(|j| {
            (
                conditions[j.condition].folder.clone(),
                j.seed,
                j.dir,
                j.finished,
            )
        })
        .collect())
}

/// `--index`: plays the `index`-th run of the plan and nothing else.
fn run_one(
    configs: &[PathBuf],
    dir: &Path,
    opts: &ExperimentOptions,
    index: usize,
    t0: Instant,
) -> Result<ExperimentOutcome, UserError> {
    let (conditions, jobs) = plan(configs, dir, opts)?;
    let Some(job) = jobs.get(index) else {
        return Err(UserError(format!(
            "--index {index}: the experiment has {} runs ({} conditions x {} seeds), numbered \
             0 to {}",
            jobs.len(),
            conditions.len(),
            opts.runs,
            jobs.len().saturating_sub(1)
        )));
    };
    std::fs::create_dir_all(dir)
        .map_err(|e| UserError::in_file(dir, format!("cannot create the folder: {e}")))?;
    let experiment = write_index(dir, &conditions, opts.generations)?;
    let run_opts = RunOptions {
        parallel: false,
        progress: false,
        ..RunOptions::default()
    };
    let status = if job.finished {
        RunStatus::Skipped
    } else {
        let r = if job.resume {
            run::resume(&job.dir, &run_opts)
        } else {
            run::start(&job.cfg, &job.dir, &run_opts)
        };
        match r {
            Ok(o) if o.finished => {
                if job.resume {
                    RunStatus::Resumed
                } else {
                    RunStatus::Started
                }
            }
            Ok(_) => RunStatus::Failed("stopped before the end".into()),
            Err(e) => RunStatus::Failed(e.0),
        }
    };
    let brief = read_summary_brief(&job.dir);
    Ok(ExperimentOutcome {
        experiment,
        conditions,
        runs: vec![RunResult {
            condition: job.condition,
            seed: job.seed,
            dir: job.dir.clone(),
            status,
            success: brief.map(|b| b.0),
            generations: brief.map(|b| b.1),
        }],
        jobs: 1,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Runs (or continues) an experiment in `dir`.
pub fn run_experiment(
    configs: &[PathBuf],
    dir: &Path,
    opts: &ExperimentOptions,
) -> Result<ExperimentOutcome, UserError> {
    let t0 = Instant::now();
    // One experiment process per folder: a second one would plan the same runs and fail on
    // each run the first is playing, or race it on `experiment.ron`. An experiment's folder is
    // locked before its runs are planned; a new one only once the configurations are valid, so
    // a mistake in them leaves nothing behind.
    if dir.exists() && !dir.is_dir() {
        return Err(UserError::in_file(
            dir,
            "is a file, not a folder: --out names the folder that holds the experiment's runs",
        ));
    }
    if let Some(index) = opts.index {
        return run_one(configs, dir, opts, index, t0);
    }
    let existed = dir.join(EXPERIMENT_FILE).exists();
    let mut lock = None;
    if existed {
        lock = Some(run::lock_folder(dir, "experiment")?);
    }
    let (conditions, jobs) = plan(configs, dir, opts)?;
    std::fs::create_dir_all(dir)
        .map_err(|e| UserError::in_file(dir, format!("cannot create the folder: {e}")))?;
    if !existed {
        lock = Some(run::lock_folder(dir, "experiment")?);
    }
    let _lock = lock;
    let experiment = write_index(dir, &conditions, opts.generations)?;

    let n_jobs = if opts.jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        opts.jobs
    };
    let total = jobs.len();
    let results: Vec<Mutex<Option<RunStatus>>> = jobs
        .iter()
        .map(|j| Mutex::new(j.finished.then_some(RunStatus::Skipped)))
        .collect();
    let todo: Vec<usize> = (0..total).filter(|&i| !jobs[i].finished).collect();
    let next = AtomicUsize::new(0);
    let running: Mutex<Vec<usize>> = Mutex::new(Vec::new());
    let done = AtomicUsize::new(total - todo.len());

    let pb = crate::out::progress_bar(
        total as u64,
        "{elapsed_precise} [{bar:30}] runs {pos}/{len} (eta {eta}) {wide_msg}",
        opts.progress,
    );
    pb.set_position(done.load(Ordering::SeqCst) as u64);
    let workers = n_jobs.min(todo.len()).max(1);
    let run_opts = RunOptions {
        parallel: false,
        progress: false,
        ..RunOptions::default()
    };
    // Workers the system would not start (too many threads) are done without: the others play
    // every run; with none at all, the experiment stops with the system's reason.
    let mut spawn_error = None;
    std::thread::scope(|s| {
        let mut spawned = 0;
        for _ in 0..workers {
            let worker = std::thread::Builder::new().spawn_scoped(s, || {
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&i) = todo.get(k) else { break };
                    let job = &jobs[i];
                    running.lock().expect("lock").push(i);
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        if job.resume {
                            run::resume(&job.dir, &run_opts)
                        } else {
                            run::start(&job.cfg, &job.dir, &run_opts)
                        }
                    }));
                    let status = match r {
                        Ok(Ok(o)) if o.finished => {
                            if job.resume {
                                RunStatus::Resumed
                            } else {
                                RunStatus::Started
                            }
                        }
                        Ok(Ok(_)) => RunStatus::Failed("stopped before the end".into()),
                        Ok(Err(e)) => RunStatus::Failed(e.0),
                        Err(p) => RunStatus::Failed(format!(
                            "internal error: {}",
                            p.downcast_ref::<String>()
                                .cloned()
                                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                                .unwrap_or_else(|| "panic".into())
                        )),
                    };
                    *results[i].lock().expect("lock") = Some(status);
                    running.lock().expect("lock").retain(|&x| x != i);
                    done.fetch_add(1, Ordering::SeqCst);
                }
            });
            match worker {
                Ok(_) => spawned += 1,
                Err(e) => {
                    spawn_error = Some(e);
                    break;
                }
            }
        }
        // The progress display: runs done, and what each running run is at.
        while spawned > 0 && done.load(Ordering::SeqCst) < total {
            let now: Vec<usize> = running.lock().expect("lock").clone();
            let msg: Vec<String> = now
                .iter()
                .map(|&i| {
                    let j = &jobs[i];
                    let g = last_generation(&j.dir).map_or("-".into(), |g| g.to_string());
                    format!(
                        "{}/seed-{} gen {g}/{}",
                        conditions[j.condition].folder, j.seed, j.cfg.generations
                    )
                })
                .collect();
            pb.set_position(done.load(Ordering::SeqCst) as u64);
            pb.set_message(if msg.is_empty() {
                String::new()
            } else {
                format!("running: {}", msg.join(", "))
            });
            std::thread::sleep(Duration::from_millis(250));
        }
    });
    pb.set_position(total as u64);
    pb.finish_and_clear();
    if let Some(e) = spawn_error
        && done.load(Ordering::SeqCst) < total
    {
        return Err(UserError(format!(
            "--jobs: cannot start a thread to play runs: {e}; give fewer --jobs"
        )));
    }

    let runs = jobs
        .iter()
        .zip(results)
        .map(|(j, r)| {
            let status = r
                .into_inner()
                .expect("lock")
                .unwrap_or_else(|| RunStatus::Failed("not run".into()));
            let brief = read_summary_brief(&j.dir);
            RunResult {
                condition: j.condition,
                seed: j.seed,
                dir: j.dir.clone(),
                status,
                success: brief.map(|b| b.0),
                generations: brief.map(|b| b.1),
            }
        })
        .collect();
    Ok(ExperimentOutcome {
        experiment,
        conditions,
        runs,
        jobs: workers,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
