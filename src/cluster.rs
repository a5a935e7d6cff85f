//! Experiments on a cluster: an experiment's status read from its run folders, and its runs
//! submitted to Slurm as a job array whose tasks each play one run (`mmevo experiment
//! --index`). Every run is a pure function of its configuration and seed and resumes from its
//! checkpoint, so a task may run on any node, be killed and be submitted again: the run
//! folders, and the report made from them, are the same bytes as an experiment played on one
//! machine.

use crate::experiment::{
    Experiment, ExperimentOptions, planned_runs, read_summary_brief, write_index_of,
};
use crate::load::{UserError, write_atomic};
use crate::run;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The folder of an experiment's Slurm files: scripts, job ids, task logs.
pub const SLURM_FOLDER: &str = "slurm";
/// The job ids of every submission, one a line.
pub const JOBS_FILE: &str = "jobs.txt";
/// Slurm's default `MaxArraySize` (array task ids must be below it), used when `scontrol`
/// cannot tell.
pub const DEFAULT_MAX_ARRAY_SIZE: usize = 1001;

/// Where one run stands, from its folder alone.
#[derive(Clone, Debug, PartialEq)]
pub enum RunStanding {
    Finished {
        success: bool,
        generations: u32,
    },
    /// A process holds the run's lock: it is being played.
    Running {
        generation: u64,
        speed: String,
    },
    /// It has a checkpoint but nobody plays it: killed or stopped; the next play resumes it.
    Stopped {
        generation: u64,
        speed: String,
    },
    NotStarted,
}

/// One condition's runs.
#[derive(Clone, Debug)]
pub struct ConditionStanding {
    pub name: String,
    pub runs: Vec<(String, RunStanding)>,
}

/// The last recorded generation of a run folder and the speed it played.
fn last_row(dir: &Path) -> Option<(u64, String)> {
    let text = crate::load::read_text(&dir.join(run::GENERATIONS_FILE)).ok()?;
    let line = text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .last()?;
    let cells: Vec<&str> = line.split(',').collect();
    Some((cells.first()?.parse().ok()?, cells.get(2)?.to_string()))
}

/// Where each run of the experiment in `dir` stands, from `experiment.ron` and the run folders.
pub fn standing(dir: &Path) -> Result<Vec<ConditionStanding>, UserError> {
    if !dir.join(crate::experiment::EXPERIMENT_FILE).exists() {
        return Err(UserError(format!(
            "{}: not an experiment's folder (it has no {}); give the --out folder of `mmevo \
             experiment`",
            dir.display(),
            crate::experiment::EXPERIMENT_FILE
        )));
    }
    let exp = Experiment::load(dir)?;
    Ok(exp
        .conditions
        .iter()
        .map(|c| ConditionStanding {
            name: c.name.clone(),
            runs: c
                .runs
                .iter()
                .map(|rel| {
                    let d = dir.join(rel);
                    let s = if let Some((success, generations)) = read_summary_brief(&d) {
                        RunStanding::Finished {
                            success,
                            generations,
                        }
                    } else if run::is_being_played(&d) {
                        let (generation, speed) = last_row(&d).unwrap_or((0, "-".into()));
                        RunStanding::Running { generation, speed }
                    } else if d.join(run::CHECKPOINT_FILE).exists() {
                        let (generation, speed) = last_row(&d).unwrap_or((0, "-".into()));
                        RunStanding::Stopped { generation, speed }
                    } else {
                        RunStanding::NotStarted
                    };
                    (rel.clone(), s)
                })
                .collect(),
        })
        .collect())
}

/// The Slurm states of the experiment's submitted array tasks (`squeue`, which lists tasks
/// pending or running), as (task, state) pairs; `None` when there is no submission or no
/// `squeue`.
pub fn slurm_states(dir: &Path) -> Option<Vec<(String, String)>> {
    let ids = std::fs::read_to_string(dir.join(SLURM_FOLDER).join(JOBS_FILE)).ok()?;
    let ids: Vec<&str> = ids
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    if ids.is_empty() {
        return None;
    }
    let out = std::process::Command::new("squeue")
        .args(["-h", "-r", "-o", "%i %T", "-j", &ids.join(",")])
        .output()
        .ok()?;
    if !out.status.success() {
        // Jobs that ended long ago are unknown to squeue: nothing of them is pending.
        return Some(Vec::new());
    }
    Some(
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| {
                let mut w = l.split_whitespace();
                Some((w.next()?.to_string(), w.next()?.to_string()))
            })
            .collect(),
    )
}

/// How to submit an experiment to Slurm.
#[derive(Clone, Debug, Default)]
pub struct SlurmOptions {
    pub partition: Option<String>,
    /// `HH:MM:SS` (or any form `sbatch --time` takes) for each task.
    pub time: Option<String>,
    /// Memory per run (`sbatch --mem`), e.g. `500M`.
    pub mem_per_run: Option<String>,
    /// At most this many tasks at once (`%K` in the array).
    pub max_running: Option<usize>,
    /// Further `sbatch` arguments, each written into the script as an `#SBATCH` line.
    pub sbatch_args: Vec<String>,
    /// Only write the scripts.
    pub dry_run: bool,
}

/// One script written (and submitted unless a dry run).
#[derive(Clone, Debug)]
pub struct Submission {
    pub script: PathBuf,
    /// The run indices its tasks play.
    pub indices: Vec<usize>,
    pub job_id: Option<String>,
}

/// `0-3,5,7-9`: a sorted list of array task ids in Slurm's range form.
pub fn array_ranges(ids: &[usize]) -> String {
    let mut s = String::new();
    let mut i = 0;
    while i < ids.len() {
        let mut j = i;
        while j + 1 < ids.len() && ids[j + 1] == ids[j] + 1 {
            j += 1;
        }
        if !s.is_empty() {
            s.push(',');
        }
        if j > i {
            let _ = write!(s, "{}-{}", ids[i], ids[j]);
        } else {
            let _ = write!(s, "{}", ids[i]);
        }
        i = j + 1;
    }
    s
}

/// A word for a POSIX shell, single-quoted.
fn shell_word(w: &str) -> String {
    format!("'{}'", w.replace('\'', r"'\''"))
}

fn absolute(p: &Path) -> Result<PathBuf, UserError> {
    std::path::absolute(p).map_err(|e| UserError::in_file(p, format!("cannot make absolute: {e}")))
}

/// The cluster's `MaxArraySize` (`scontrol show config`), or Slurm's default.
fn max_array_size() -> usize {
    std::process::Command::new("scontrol")
        .args(["show", "config"])
        .output()
        .ok()
        .and_then(|o| {
            String::from_utf8_lossy(&o.stdout).lines().find_map(|l| {
                let (k, v) = l.split_once('=')?;
                (k.trim() == "MaxArraySize").then(|| v.trim().parse().ok())?
            })
        })
        .filter(|&n: &usize| n > 0)
        .unwrap_or(DEFAULT_MAX_ARRAY_SIZE)
}

/// Writes `DIR/slurm/experiment.sbatch` (and `experiment-2.sbatch`, ... when the unfinished
/// runs' indices reach past the cluster's `MaxArraySize`: task ids must stay below it, so each
/// script covers one block of indices and adds its block's start), one array task per run not
/// yet finished, and submits each with `sbatch` unless a dry run. Nothing unfinished: nothing
/// written, nothing submitted.
pub fn submit(
    configs: &[PathBuf],
    dir: &Path,
    opts: &ExperimentOptions,
    s: &SlurmOptions,
) -> Result<Vec<Submission>, UserError> {
    let runs = planned_runs(configs, dir, opts)?;
    write_index_of(configs, dir, opts)?;
    let todo: Vec<usize> = runs
        .iter()
        .enumerate()
        .filter(|(_, r)| !r.3)
        .map(|(i, _)| i)
        .collect();
    if todo.is_empty() {
        return Ok(Vec::new());
    }
    let exe = std::env::current_exe()
        .map_err(|e| UserError(format!("cannot find the mmevo binary's path: {e}")))?;
    let out = absolute(dir)?;
    let slurm = out.join(SLURM_FOLDER);
    std::fs::create_dir_all(&slurm)
        .map_err(|e| UserError::in_file(&slurm, format!("cannot create: {e}")))?;
    let mut command = vec![
        shell_word(&exe.display().to_string()),
        "experiment".to_string(),
    ];
    for c in configs {
        command.push(shell_word(&absolute(c)?.display().to_string()));
    }
    command.push(format!("--runs {}", opts.runs));
    command.push(format!("--out {}", shell_word(&out.display().to_string())));
    if let Some(g) = opts.generations {
        command.push(format!("--generations {g}"));
    }
    command.push("--quiet".into());
    let block = if s.dry_run {
        DEFAULT_MAX_ARRAY_SIZE
    } else {
        max_array_size()
    };
    let mut blocks: Vec<(usize, Vec<usize>)> = Vec::new();
    for &i in &todo {
        let start = i / block * block;
        match blocks.last_mut() {
            Some((b, ids)) if *b == start => ids.push(i - start),
            _ => blocks.push((start, vec![i - start])),
        }
    }
    let name: String = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "experiment".into())
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    let mut subs = Vec::new();
    for (k, (start, ids)) in blocks.iter().enumerate() {
        let mut text = String::from("#!/bin/bash\n");
        let _ = writeln!(
            text,
            "# Written by `mmevo experiment --slurm`: each array task plays one run of the \
             experiment\n# in {} (run index = {start} + the task id), resuming it from its \
             checkpoint.",
            out.display()
        );
        let _ = writeln!(text, "#SBATCH --job-name=mmevo-{name}");
        let mut array = array_ranges(ids);
        if let Some(m) = s.max_running {
            let _ = write!(array, "%{m}");
        }
        let _ = writeln!(text, "#SBATCH --array={array}");
        let _ = writeln!(text, "#SBATCH --ntasks=1");
        let _ = writeln!(text, "#SBATCH --cpus-per-task=1");
        let _ = writeln!(text, "#SBATCH --output={}/%A_%a.out", slurm.display());
        if let Some(p) = &s.partition {
            let _ = writeln!(text, "#SBATCH --partition={p}");
        }
        if let Some(t) = &s.time {
            let _ = writeln!(text, "#SBATCH --time={t}");
        }
        if let Some(m) = &s.mem_per_run {
            let _ = writeln!(text, "#SBATCH --mem={m}");
        }
        for a in &s.sbatch_args {
            let _ = writeln!(text, "#SBATCH {a}");
        }
        let _ = writeln!(text, "set -eu");
        let _ = writeln!(
            text,
            "exec {} --index $(( {start} + SLURM_ARRAY_TASK_ID ))",
            command.join(" ")
        );
        let file = if k == 0 {
            "experiment.sbatch".to_string()
        } else {
            format!("experiment-{}.sbatch", k + 1)
        };
        let path = slurm.join(&file);
        write_atomic(&path, text.as_bytes())
            .map_err(|e| UserError::in_file(&path, format!("cannot write: {e}")))?;
        let indices: Vec<usize> = ids.iter().map(|i| start + i).collect();
        let job_id = if s.dry_run {
            None
        } else {
            Some(sbatch(&path, &slurm)?)
        };
        subs.push(Submission {
            script: path,
            indices,
            job_id,
        });
    }
    Ok(subs)
}

/// Submits one script and records its job id in `slurm/jobs.txt`.
fn sbatch(script: &Path, slurm: &Path) -> Result<String, UserError> {
    let out = std::process::Command::new("sbatch")
        .arg("--parsable")
        .arg(script)
        .output()
        .map_err(|e| {
            UserError(format!(
                "cannot run sbatch ({e}): is Slurm installed here? `--dry-run` only writes {}",
                script.display()
            ))
        })?;
    if !out.status.success() {
        return Err(UserError(format!(
            "sbatch {} failed: {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    let id = String::from_utf8_lossy(&out.stdout)
        .trim()
        .split(';')
        .next()
        .unwrap_or("")
        .to_string();
    if id.is_empty() {
        return Err(UserError(format!(
            "sbatch {} printed no job id",
            script.display()
        )));
    }
    let jobs = slurm.join(JOBS_FILE);
    use std::io::Write as _;
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&jobs)
        .and_then(|mut f| writeln!(f, "{id}"))
        .map_err(|e| UserError::in_file(&jobs, format!("cannot record the job id: {e}")))?;
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_ranges_are_slurms_range_form() {
        assert_eq!(array_ranges(&[0, 1, 2, 3, 5, 7, 8, 9]), "0-3,5,7-9");
        assert_eq!(array_ranges(&[4]), "4");
        assert_eq!(array_ranges(&[]), "");
    }

    #[test]
    fn shell_words_survive_quotes() {
        assert_eq!(shell_word("a b"), "'a b'");
        assert_eq!(shell_word("it's"), r"'it'\''s'");
    }
}
