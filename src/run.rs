//! A run on disk: its folder, the per-generation records, checkpoints, resume and final outputs.
//!
//! Crash safety: after every generation the row is appended to `generations.csv` (and synced),
//! then the checkpoint is written atomically (temporary file, then rename). The checkpoint
//! records how long `generations.csv` was, so a resume cuts off a row written after it.
//! `goals.csv` (goal raises of open-ended TUG: generation, objective, old goal, new goal) is
//! appended and cut the same way.

use crate::config::RunConfig;
use crate::evolve::{GenerationReport, RunState};
use crate::load::{UserError, write_atomic};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub const CONFIG_FILE: &str = "config.ron";
pub const CHECKPOINT_FILE: &str = "checkpoint.json";
pub const GENERATIONS_FILE: &str = "generations.csv";
pub const GOALS_FILE: &str = "goals.csv";
const GOALS_HEADER: &str = "generation,objective,old_goal,new_goal\n";
pub const TIMING_FILE: &str = "timing.csv";
const TIMING_HEADER: &str = "generation,seconds,peak_rss_kb,sim_seconds\n";
pub const SUMMARY_FILE: &str = "summary.json";
const CHECKPOINT_MAGIC: &str = "mmevo-checkpoint-v1";

/// What a checkpoint holds besides the evolving state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub state: RunState,
    /// Bytes of `generations.csv` that belong to the checkpointed generations. (`timing.csv` is
    /// cut by generation number instead: its byte length depends on the machine's timings, and
    /// the checkpoint must be the same bytes on every machine and thread count.)
    pub generations_len: u64,
    /// Bytes of `goals.csv` that belong to the checkpointed generations (0: none recorded).
    #[serde(default)]
    pub goals_len: u64,
    /// FNV-1a of those `generations.csv` and `goals.csv` bytes, so a resumed run refuses
    /// record files that were replaced or damaged without changing their length. Absent in
    /// checkpoints written before it existed: those files are then taken as they are.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generations_fnv: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goals_fnv: Option<u64>,
    /// FNV-1a of `config.ron`'s bytes (the resolved configuration as the run wrote it), so a
    /// run resumes only with the configuration it started with: another seed, episode length,
    /// goal or rate would make a run that is neither the one begun nor a new one. (Absent in
    /// older checkpoints.)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config_fnv: Option<u64>,
}

/// The running checksums of the record files the checkpoint covers ([`Checkpoint`]): updated
/// with every row appended, so no file is read again to checkpoint it.
#[derive(Clone, Copy, Debug)]
struct Ledger {
    generations: u64,
    goals: u64,
    config: u64,
}

/// The FNV-1a offset basis: the checksum of no bytes.
const FNV_START: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a, 64 bits: the checkpoint's checksum.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    fnv1a_extend(FNV_START, bytes)
}

/// FNV-1a of bytes that follow bytes whose checksum is `h`.
fn fnv1a_extend(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The FNV-1a of the first `len` bytes of a file (all of it if shorter), and how many bytes
/// that was; read in blocks, so a file of any length costs no more memory than one block.
fn fnv1a_of_file(path: &Path, len: u64) -> Result<(u64, u64), UserError> {
    use std::io::Read;
    let cannot = |e: std::io::Error| UserError::in_file(path, format!("cannot read: {e}"));
    let mut f = std::fs::File::open(path).map_err(cannot)?.take(len);
    let (mut h, mut read) = (FNV_START, 0u64);
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf).map_err(cannot)?;
        if n == 0 {
            return Ok((read, h));
        }
        h = fnv1a_extend(h, &buf[..n]);
        read += n as u64;
    }
}

/// The checksum of the first `len` bytes of a record file, checked against the one the
/// checkpoint recorded (if it recorded one). A file shorter than `len`, or whose bytes differ,
/// was damaged or replaced after the checkpoint.
fn check_prefix(path: &Path, len: u64, recorded: Option<u64>) -> Result<u64, UserError> {
    let damaged = |why: &str| {
        UserError::in_file(
            path,
            format!("{why} than the checkpoint records: the run folder was damaged"),
        )
    };
    // Streamed, with no size limit: `len` comes from the checksummed checkpoint, and a run of
    // millions of generations writes a record file of hundreds of megabytes.
    let (read, h) = if len == 0 {
        (0, FNV_START)
    } else {
        fnv1a_of_file(path, len)?
    };
    if read < len {
        return Err(damaged("shorter"));
    }
    if recorded.is_some_and(|r| r != h) {
        return Err(UserError::in_file(
            path,
            format!(
                "its first {len} bytes are not the ones the checkpoint recorded (checksum \
                 mismatch): the file was edited or replaced, so the run cannot be resumed"
            ),
        ));
    }
    Ok(h)
}

/// The rows of the first `len` bytes of `generations.csv` are generations 0 to `generation`,
/// in order, as the run wrote them before the checkpoint of `generation`. Streamed, like
/// [`check_prefix`]: the file may be hundreds of megabytes.
fn check_rows_match(path: &Path, len: u64, generation: u32) -> Result<(), UserError> {
    use std::io::{BufRead, Read};
    let misfit = |what: String| {
        UserError::in_file(
            path,
            format!(
                "{what}, but the checkpoint is of generation {generation}, written after rows \
                 0 to {generation}: the checkpoint does not fit the records (was one of them \
                 edited?), so the run cannot be resumed"
            ),
        )
    };
    let file = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let mut reader = std::io::BufReader::new(file.take(len));
    let mut line = Vec::new();
    let mut row = 0u64;
    let mut header = true;
    loop {
        line.clear();
        if reader
            .read_until(b'\n', &mut line)
            .map_err(|e| io_err(path, e))?
            == 0
        {
            break;
        }
        if std::mem::take(&mut header) {
            continue;
        }
        let cell = line.split(|&b| b == b',').next().unwrap_or(&[]);
        if cell != row.to_string().as_bytes() {
            return Err(misfit(format!(
                "row {} of its rows up to the checkpoint is generation `{}`, not {row}",
                row + 1,
                String::from_utf8_lossy(cell).escape_debug()
            )));
        }
        row += 1;
    }
    if row != generation as u64 + 1 {
        return Err(misfit(match row {
            0 => "it has no rows up to the checkpoint".to_string(),
            r => format!(
                "its rows up to the checkpoint are generations 0 to {}",
                r - 1
            ),
        }));
    }
    Ok(())
}

/// Writes a checkpoint: a first line with a magic word and the body's checksum, then the body.
pub fn write_checkpoint(dir: &Path, cp: &Checkpoint) -> std::io::Result<()> {
    let body = serde_json::to_vec(cp).map_err(std::io::Error::other)?;
    let mut bytes =
        format!("{CHECKPOINT_MAGIC} {:016x} {}\n", fnv1a(&body), body.len()).into_bytes();
    bytes.extend_from_slice(&body);
    write_atomic(&dir.join(CHECKPOINT_FILE), &bytes)
}

/// Reads a checkpoint, refusing a corrupt or truncated one.
pub fn read_checkpoint(dir: &Path) -> Result<Checkpoint, UserError> {
    let path = dir.join(CHECKPOINT_FILE);
    let bytes = crate::load::read_bytes(&path)?;
    let corrupt = |why: &str| {
        UserError::in_file(
            &path,
            format!("corrupt checkpoint ({why}); it was not used"),
        )
    };
    let nl = bytes
        .iter()
        .position(|&b| b == b'\n')
        .ok_or_else(|| corrupt("no header line"))?;
    let header = std::str::from_utf8(&bytes[..nl]).map_err(|_| corrupt("header is not text"))?;
    let mut parts = header.split(' ');
    if parts.next() != Some(CHECKPOINT_MAGIC) {
        return Err(corrupt("not an mmevo checkpoint"));
    }
    let sum = parts
        .next()
        .and_then(|s| u64::from_str_radix(s, 16).ok())
        .ok_or_else(|| corrupt("bad checksum field"))?;
    let len: usize = parts
        .next()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| corrupt("bad length field"))?;
    let body = &bytes[nl + 1..];
    if body.len() != len {
        return Err(corrupt(&format!(
            "{} bytes of body, the header says {len}: truncated",
            body.len()
        )));
    }
    if fnv1a(body) != sum {
        return Err(corrupt("checksum mismatch"));
    }
    serde_json::from_slice(body).map_err(|e| corrupt(&format!("cannot decode: {e}")))
}

/// The header of `generations.csv`. Per objective (the task objectives, then `diversity`):
/// the parents' mean, minimum and maximum, the recency-weighted average, whether the goal is
/// achieved, whether the objective was active in this generation's selection, and the goal
/// the generation was judged against. Diversity has no goal: its `avg`, `achieved` and `goal`
/// cells are empty.
pub fn csv_header(cfg: &RunConfig) -> String {
    let mut h = String::from("generation,level,level_speed");
    for name in cfg.objective_names() {
        for f in ["mean", "min", "max", "avg", "achieved", "active", "goal"] {
            let _ = write!(h, ",{name}_{f}");
        }
    }
    h.push_str(",nodes_mean,nodes_max,links_mean,links_max,modes_mean,modes_max,modes_used_mean,modes_used_max");
    h.push_str(",episodes,monster_steps,non_finite_outputs\n");
    h
}

/// One row of `generations.csv`: what experiments.md asks a run to record.
pub fn csv_row(
    cfg: &RunConfig,
    st: &RunState,
    rep: &GenerationReport,
    level_played: usize,
) -> String {
    let p = &st.parents;
    let n = p.len().max(1) as f64;
    let mut r = format!(
        "{},{},{}",
        st.generation, level_played, cfg.levels[level_played]
    );
    for j in 0..st.active.len() {
        let vals = p.iter().map(|i| i.scores[j]);
        let min = vals.clone().fold(f64::INFINITY, f64::min);
        let max = vals.clone().fold(f64::NEG_INFINITY, f64::max);
        let active = rep.active.get(j).copied().unwrap_or(true) as u8;
        if j < st.goals.goals.len() {
            let _ = write!(
                r,
                ",{},{min},{max},{},{},{active},{}",
                st.goals.means[j],
                rep.averages.get(j).copied().unwrap_or(st.goals.averages[j]),
                st.goals.achieved[j] as u8,
                rep.goals.get(j).copied().unwrap_or(st.goals.goals[j])
            );
        } else {
            let mean = vals.sum::<f64>() / n;
            let _ = write!(r, ",{mean},{min},{max},,,{active},");
        }
    }
    let stat = |f: &dyn Fn(&crate::evolve::Individual) -> usize| {
        let v: Vec<usize> = p.iter().map(f).collect();
        (
            v.iter().sum::<usize>() as f64 / n,
            v.iter().copied().max().unwrap_or(0),
        )
    };
    let (nm, nx) = stat(&|i| i.genome.nodes.len());
    let (lm, lx) = stat(&|i| i.genome.n_enabled_links());
    let (mm, mx) = stat(&|i| i.genome.modes.len());
    let (um, ux) = stat(&|i| i.mode_usage.iter().filter(|&&u| u > 0).count());
    let _ = writeln!(
        r,
        ",{nm},{nx},{lm},{lx},{mm},{mx},{um},{ux},{},{},{}",
        rep.episodes, rep.monster_steps, rep.non_finite_outputs
    );
    r
}

/// Appends `text` to the file at `path` (made if missing). Not yet on disk: see [`sync_file`].
fn append(path: &Path, text: &str) -> std::io::Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)?;
    f.write_all(text.as_bytes())
}

/// Flushes the data of the file at `path` to disk.
fn sync_file(path: &Path) -> std::io::Result<()> {
    std::fs::OpenOptions::new()
        .append(true)
        .open(path)?
        .sync_data()
}

fn truncate_to(path: &Path, len: u64) -> std::io::Result<()> {
    let f = std::fs::OpenOptions::new().write(true).open(path)?;
    f.set_len(len)?;
    f.sync_data()
}

/// Keeps the header of `timing.csv` and its rows up to generation `generation`, dropping rows
/// of generations after the checkpoint and any torn last line. A missing or garbled file is
/// made again with its header. Read line by line, with no size limit (a run of millions of
/// generations writes a long one).
fn truncate_timing(path: &Path, generation: u32) -> Result<(), UserError> {
    use std::io::BufRead;
    let fresh = || write_atomic(path, TIMING_HEADER.as_bytes()).map_err(|e| io_err(path, e));
    if !path.exists() {
        // Deleted since: a new one, with its header (readers skip the first line).
        return fresh();
    }
    let cannot = |e: std::io::Error| UserError::in_file(path, format!("cannot read: {e}"));
    let file = std::fs::File::open(path).map_err(cannot)?;
    let total = file.metadata().map_err(cannot)?.len();
    let mut lines = std::io::BufReader::new(file);
    let (mut keep, mut line) = (0u64, Vec::new());
    for i in 0.. {
        line.clear();
        if lines.read_until(b'\n', &mut line).map_err(cannot)? == 0 {
            break;
        }
        if i == 0 && line != TIMING_HEADER.as_bytes() {
            // Garbled since: the timings (machine data, not part of the run's results) start
            // again from a new header rather than carry on under a wrong one.
            return fresh();
        }
        let complete = line.ends_with(b"\n");
        let in_range = i == 0
            || line
                .split(|&b| b == b',')
                .next()
                .and_then(|g| std::str::from_utf8(g).ok()?.parse::<u32>().ok())
                .is_some_and(|g| g <= generation);
        if !complete || !in_range {
            break;
        }
        keep += line.len() as u64;
    }
    if keep == 0 {
        return fresh();
    }
    if keep < total {
        truncate_to(path, keep).map_err(|e| io_err(path, e))?;
    }
    Ok(())
}

/// The complete rows of a record file (lines ended by a line break), its header aside.
pub fn recorded_rows(path: &Path) -> Result<u64, UserError> {
    let bytes = crate::load::read_bytes(path)?;
    Ok((bytes.iter().filter(|&&b| b == b'\n').count() as u64).saturating_sub(1))
}

fn file_len(path: &Path) -> u64 {
    std::fs::metadata(path).map_or(0, |m| m.len())
}

/// How a run is driven.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub parallel: bool,
    /// Episodes per world (0: the default). Changes no result.
    pub world_episodes: usize,
    pub progress: bool,
    /// Stop (resumably) after this many generations of this session.
    pub stop_after: Option<u32>,
}

impl RunOptions {
    /// How each generation's batch is played.
    pub fn execution(&self) -> crate::evaluate::Execution {
        let mut e = crate::evaluate::Execution::from(self.parallel);
        if self.world_episodes > 0 {
            e.world_episodes = self.world_episodes;
        }
        e
    }
}

/// The result of driving a run.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    pub dir: PathBuf,
    pub finished: bool,
    pub state: RunState,
    /// The fresh check of the final parents, once the run has finished.
    pub fresh: Option<crate::fresh::FreshCheck>,
}

fn io_err(path: &Path, e: std::io::Error) -> UserError {
    UserError::in_file(path, format!("cannot write: {e}"))
}

/// Removes temporary files that an interrupted atomic write left behind.
fn remove_stale_temporaries(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if is_own_temporary(&name) {
            let _ = std::fs::remove_file(e.path());
        }
    }
    let parents = dir.join("parents");
    if parents.is_dir() && parents != dir {
        remove_stale_temporaries(&parents);
    }
}

/// The file whose temporary `name` is, if `name` is one of [`write_atomic`]'s temporary files
/// (`.<file>.tmp<pid>`).
fn temporary_of(name: &str) -> Option<&str> {
    let (file, pid) = name.strip_prefix('.')?.rsplit_once(".tmp")?;
    (!pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit())).then_some(file)
}

/// Removes the temporary files of `file` in `dir` that an interrupted atomic write left
/// behind (an experiment's folder: its index, `experiment.ron`); nothing else is removed.
pub(crate) fn remove_stale_temporaries_of(dir: &Path, file: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        if temporary_of(&e.file_name().to_string_lossy()) == Some(file) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Whether `name` is a temporary file of [`write_atomic`] (`.<file>.tmp<pid>`) for one of the
/// files a run writes; nothing else in a run folder is ever removed.
fn is_own_temporary(name: &str) -> bool {
    let Some(file) = temporary_of(name) else {
        return false;
    };
    [
        CONFIG_FILE,
        GENERATIONS_FILE,
        GOALS_FILE,
        TIMING_FILE,
        SUMMARY_FILE,
        CHECKPOINT_FILE,
        "scores.csv",
    ]
    .contains(&file)
        || (file.ends_with(".ron") && (file.starts_with("best_") || file.starts_with("parent_")))
}

/// The lock file of a run folder (or an experiment's folder): held for as long as a process
/// plays the run (or the experiment).
pub const LOCK_FILE: &str = ".mmevo.lock";

/// A held folder lock. Dropping it releases the lock explicitly, not only by closing the file:
/// a child process that another thread is starting at that moment holds a copy of every open
/// file until it executes its program, and a lock would stay with that copy. (A run that ended
/// could then be refused by the next command in the same process as "another process is
/// playing it".) Releasing through any copy releases it for all of them.
#[derive(Debug)]
pub struct FolderLock(std::fs::File);

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = self.0.unlock();
    }
}

/// Takes the run folder's lock, so two processes never write one run at once (their rows
/// would interleave and their temporary files collide). The lock goes with the returned guard,
/// when it is dropped or the process ends, however it ends. On a file system without locks
/// (some network mounts) the run goes on unlocked, with a warning.
fn lock_run(dir: &Path) -> Result<Option<FolderLock>, UserError> {
    lock_folder(dir, "run")
}

/// Waits for the lock file `name` in `dir` (created if missing) and holds it: for short
/// critical sections several processes pass through in turn, such as writing an experiment's
/// index. `None` on a file system without locks.
pub fn wait_for_lock(dir: &Path, name: &str) -> Result<Option<FolderLock>, UserError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let path = dir.join(name);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| io_err(&path, e))?;
    match file.lock() {
        Ok(()) => Ok(Some(FolderLock(file))),
        Err(e) if e.kind() == std::io::ErrorKind::Unsupported => Ok(None),
        Err(e) => Err(UserError::in_file(&path, format!("cannot lock: {e}"))),
    }
}

/// Whether a process holds the lock of the run folder `dir` now (it is being played). Takes
/// nothing and creates nothing.
pub fn is_being_played(dir: &Path) -> bool {
    let Ok(file) = std::fs::OpenOptions::new()
        .write(true)
        .open(dir.join(LOCK_FILE))
    else {
        return false;
    };
    match file.try_lock() {
        Ok(()) => {
            let _ = file.unlock();
            false
        }
        Err(std::fs::TryLockError::WouldBlock) => true,
        Err(_) => false,
    }
}

/// [`lock_run`] for a folder holding `what` (`run` or `experiment`), named in the messages.
pub fn lock_folder(dir: &Path, what: &str) -> Result<Option<FolderLock>, UserError> {
    if dir.exists() && !dir.is_dir() {
        return Err(UserError::in_file(
            dir,
            format!(
                "is a file, not a folder: --out names the folder that holds the {what}'s files"
            ),
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let path = dir.join(LOCK_FILE);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| io_err(&path, e))?;
    match file.try_lock() {
        Ok(()) => Ok(Some(FolderLock(file))),
        Err(std::fs::TryLockError::Error(e)) if e.kind() == std::io::ErrorKind::Unsupported => {
            use std::io::Write as _;
            let _ = writeln!(
                std::io::stderr(),
                "warning: {}: this file system has no file locks, so nothing stops another \
                 process from playing this {what} at the same time",
                dir.display()
            );
            Ok(None)
        }
        Err(std::fs::TryLockError::WouldBlock) => Err(UserError(format!(
            "{}: another mmevo process is playing this {what} now; wait for it to end, or \
             choose another --out",
            dir.display()
        ))),
        Err(std::fs::TryLockError::Error(e)) => Err(UserError::in_file(
            &path,
            format!("cannot lock the {what} folder: {e}"),
        )),
    }
}

/// Starts a new run in `dir` (which must not hold one already).
pub fn start(cfg: &RunConfig, dir: &Path, opts: &RunOptions) -> Result<RunOutcome, UserError> {
    if crate::load::present(&dir.join(CHECKPOINT_FILE))? {
        return Err(already_holds_a_run(dir));
    }
    let _lock = lock_run(dir)?;
    start_locked(cfg, dir, opts)
}

fn already_holds_a_run(dir: &Path) -> UserError {
    UserError(format!(
        "{}: already holds a run; continue it with `mmevo run --resume {}` or choose another --out",
        dir.display(),
        dir.display()
    ))
}

/// [`start`], the run folder's lock held.
fn start_locked(cfg: &RunConfig, dir: &Path, opts: &RunOptions) -> Result<RunOutcome, UserError> {
    remove_stale_temporaries(dir);
    if crate::load::present(&dir.join(CHECKPOINT_FILE))? {
        return Err(already_holds_a_run(dir));
    }
    if crate::load::present(&dir.join(SUMMARY_FILE))? {
        return Err(UserError(format!(
            "{}: holds a finished run ({SUMMARY_FILE}) but no {CHECKPOINT_FILE}, so it cannot be \
             resumed, and starting again would mix two runs' files; choose another --out or \
             remove the folder",
            dir.display()
        )));
    }
    let cfg_path = dir.join(CONFIG_FILE);
    let cfg_text = cfg.to_ron();
    write_atomic(&cfg_path, cfg_text.as_bytes()).map_err(|e| io_err(&cfg_path, e))?;
    let gen_path = dir.join(GENERATIONS_FILE);
    let header = csv_header(cfg);
    write_atomic(&gen_path, header.as_bytes()).map_err(|e| io_err(&gen_path, e))?;
    let timing_path = dir.join(TIMING_FILE);
    write_atomic(&timing_path, TIMING_HEADER.as_bytes()).map_err(|e| io_err(&timing_path, e))?;
    let goals_path = dir.join(GOALS_FILE);
    write_atomic(&goals_path, GOALS_HEADER.as_bytes()).map_err(|e| io_err(&goals_path, e))?;
    let mut ledger = Ledger {
        generations: fnv1a(header.as_bytes()),
        goals: fnv1a(GOALS_HEADER.as_bytes()),
        config: fnv1a(cfg_text.as_bytes()),
    };
    let t = Instant::now();
    let (state, rep) =
        RunState::initial(cfg, opts.execution()).map_err(|e| UserError(e.to_string()))?;
    let secs = t.elapsed().as_secs_f64();
    record_in_background(cfg, dir, &state, &rep, 0, secs, &mut ledger)?.wait()?;
    drive(cfg, dir, state, opts, ledger)
}

/// Continues a stopped run from its checkpoint. A run stopped before its first checkpoint (in
/// generation 0) starts again from the start: nothing of it was recorded yet.
pub fn resume(dir: &Path, opts: &RunOptions) -> Result<RunOutcome, UserError> {
    if !dir.join(CONFIG_FILE).exists() {
        return Err(UserError(format!(
            "{}: not a run folder (it has no {CONFIG_FILE}); give the --out folder of a run",
            dir.display()
        )));
    }
    let cfg = RunConfig::load(&dir.join(CONFIG_FILE))?;
    let _lock = lock_run(dir)?;
    remove_stale_temporaries(dir);
    if !crate::load::present(&dir.join(CHECKPOINT_FILE))? {
        // A run writes each generation's row, then its checkpoint: a run killed before its
        // first checkpoint holds one row at most. More rows mean the checkpoint was removed,
        // and starting again would silently throw them away.
        let gen_path = dir.join(GENERATIONS_FILE);
        let rows = if gen_path.is_file() {
            recorded_rows(&gen_path)?
        } else {
            0
        };
        // (A finished run has its own message, from `start_locked`.)
        if rows > 1 && !crate::load::present(&dir.join(SUMMARY_FILE))? {
            return Err(UserError::in_file(
                &dir.join(CHECKPOINT_FILE),
                format!(
                    "is missing, but {GENERATIONS_FILE} records {rows} generations: the \
                     checkpoint was removed, so the run cannot go on where it stopped; to play \
                     it again from generation 0, remove {GENERATIONS_FILE} (or the whole folder)"
                ),
            ));
        }
        return start_locked(&cfg, dir, opts);
    }
    let cp = read_checkpoint(dir)?;
    cp.state.check(&cfg).map_err(|(field, what)| {
        UserError::in_file(
            &dir.join(CHECKPOINT_FILE),
            format!(
                "field `{field}`: {what}; the checkpoint does not fit the run's {CONFIG_FILE} \
                 (was one of them edited?), so the run cannot be resumed"
            ),
        )
    })?;
    // The file's bytes, as the run wrote them at its start (not the configuration written out
    // again, which a later mmevo with more fields would write differently).
    let config = fnv1a(&crate::load::read_bytes(&dir.join(CONFIG_FILE))?);
    if cp.config_fnv.is_some_and(|h| h != config) {
        return Err(UserError::in_file(
            &dir.join(CONFIG_FILE),
            format!(
                "differs from the configuration the run was checkpointed with (checksum \
                 mismatch: was it edited, or {CHECKPOINT_FILE} copied from another run?); a run \
                 resumes only with the configuration it started with"
            ),
        ));
    }
    let gen_path = dir.join(GENERATIONS_FILE);
    let timing_path = dir.join(TIMING_FILE);
    // Every file is checked before any is cut back.
    if !crate::load::present(&gen_path)? && cp.generations_len > 0 {
        return Err(UserError::in_file(
            &gen_path,
            format!(
                "is missing, but the checkpoint records {} bytes of it (generations 0 to {}): \
                 the run folder was damaged, so the run cannot be resumed",
                cp.generations_len, cp.state.generation
            ),
        ));
    }
    let generations = check_prefix(&gen_path, cp.generations_len, cp.generations_fnv)?;
    check_rows_match(&gen_path, cp.generations_len, cp.state.generation)?;
    let goals_path = dir.join(GOALS_FILE);
    let goals = if !crate::load::present(&goals_path)? {
        if cp.goals_len > 0 {
            return Err(UserError::in_file(
                &goals_path,
                "is missing, but the checkpoint records its rows: the run folder was damaged",
            ));
        }
        // A run from before goals.csv existed.
        None
    } else if cp.goals_len > 0 {
        Some(check_prefix(&goals_path, cp.goals_len, cp.goals_fnv)?)
    } else {
        // A checkpoint from before goals.csv's length was recorded: the file as it is.
        Some(fnv1a_of_file(&goals_path, u64::MAX)?.1)
    };
    truncate_to(&gen_path, cp.generations_len).map_err(|e| io_err(&gen_path, e))?;
    truncate_timing(&timing_path, cp.state.generation)?;
    let goals = match goals {
        Some(h) => {
            if cp.goals_len > 0 {
                truncate_to(&goals_path, cp.goals_len).map_err(|e| io_err(&goals_path, e))?;
            }
            h
        }
        None => {
            write_atomic(&goals_path, GOALS_HEADER.as_bytes())
                .map_err(|e| io_err(&goals_path, e))?;
            fnv1a(GOALS_HEADER.as_bytes())
        }
    };
    let ledger = Ledger {
        generations,
        goals,
        config,
    };
    drive(&cfg, dir, cp.state, opts, ledger)
}

/// A generation's records being made durable, then its checkpoint written, on a thread of its
/// own while the run goes on ([`record_in_background`]).
struct Recording(Option<std::thread::JoinHandle<Result<(), UserError>>>);

impl Recording {
    /// Waits until the generation's records and checkpoint are on disk.
    fn wait(mut self) -> Result<(), UserError> {
        match self.0.take() {
            Some(h) => h
                .join()
                .unwrap_or_else(|_| Err(UserError("the checkpoint writer panicked".into()))),
            None => Ok(()),
        }
    }
}

impl Drop for Recording {
    /// A recording not waited for (an error on the way out) still finishes: a run never leaves
    /// while a checkpoint is half written.
    fn drop(&mut self) {
        if let Some(h) = self.0.take() {
            let _ = h.join();
        }
    }
}

/// Appends the generation's rows to the record files (`generations.csv`, `timing.csv`,
/// `goals.csv`), then hands the rest to a thread: flush the record files to disk, then write
/// the checkpoint ([`write_atomic`]: a temporary file flushed to disk, then renamed). The order
/// on disk is the same as writing them one after the other, so a crash at any moment leaves
/// the last complete checkpoint and record files holding at least its rows (a resume cuts the
/// rows after it). The caller waits ([`Recording::wait`]) before it appends the next
/// generation's rows, so the disk's time is spent while the next generation plays: in the
/// source's homogeneous configuration the rows' and checkpoint's flushes took about 1.3 ms of
/// a 13 ms generation on two threads.
fn record_in_background(
    cfg: &RunConfig,
    dir: &Path,
    st: &RunState,
    rep: &GenerationReport,
    level: usize,
    secs: f64,
    ledger: &mut Ledger,
) -> Result<Recording, UserError> {
    let gen_path = dir.join(GENERATIONS_FILE);
    let row = csv_row(cfg, st, rep, level);
    append(&gen_path, &row).map_err(|e| io_err(&gen_path, e))?;
    ledger.generations = fnv1a_extend(ledger.generations, row.as_bytes());
    let timing_path = dir.join(TIMING_FILE);
    let peak_kb = crate::memory::peak_memory_bytes().map_or(0, |b| b / 1024);
    append(
        &timing_path,
        &format!(
            "{},{secs:.6},{peak_kb},{:.6}\n",
            st.generation, rep.sim_seconds
        ),
    )
    .map_err(|e| io_err(&timing_path, e))?;
    let goals_path = dir.join(GOALS_FILE);
    let mut synced = vec![gen_path.clone(), timing_path];
    if !rep.goal_changes.is_empty() {
        let mut rows = String::new();
        let objs = cfg.objectives();
        for c in &rep.goal_changes {
            let _ = writeln!(
                rows,
                "{},{},{},{}",
                st.generation, objs[c.objective].name, c.old, c.new
            );
        }
        append(&goals_path, &rows).map_err(|e| io_err(&goals_path, e))?;
        ledger.goals = fnv1a_extend(ledger.goals, rows.as_bytes());
        synced.push(goals_path.clone());
    }
    let cp = Checkpoint {
        state: st.clone(),
        generations_len: file_len(&gen_path),
        goals_len: file_len(&goals_path),
        generations_fnv: Some(ledger.generations),
        goals_fnv: Some(ledger.goals),
        config_fnv: Some(ledger.config),
    };
    let dir = dir.to_path_buf();
    let writer = std::thread::Builder::new()
        .name("mmevo-checkpoint".into())
        .spawn(move || {
            for path in &synced {
                sync_file(path).map_err(|e| io_err(path, e))?;
            }
            write_checkpoint(&dir, &cp).map_err(|e| io_err(&dir.join(CHECKPOINT_FILE), e))
        })
        .map_err(|e| UserError(format!("cannot start the checkpoint writer: {e}")))?;
    Ok(Recording(Some(writer)))
}

fn progress_bar(cfg: &RunConfig, st: &RunState, show: bool) -> indicatif::ProgressBar {
    let pb = crate::out::progress_bar(
        cfg.generations as u64,
        "{elapsed_precise} [{bar:30}] gen {pos}/{len} {msg}",
        show,
    );
    pb.set_position(st.generation as u64);
    pb
}

fn progress_message(cfg: &RunConfig, st: &RunState, eps_per_s: f64) -> String {
    let objs = cfg.objectives();
    let mut m = format!(
        "level {}/{} (speed {}) goals {}/{}",
        st.goals.level + 1,
        cfg.levels.len(),
        cfg.levels[st.goals.level],
        st.goals.achieved.iter().filter(|&&a| a).count(),
        objs.len()
    );
    for (o, x) in objs.iter().zip(&st.goals.means) {
        let _ = write!(m, " {}={:.1}", o.name, x);
    }
    let _ = write!(m, " {eps_per_s:.0} episodes/s");
    m
}

fn drive(
    cfg: &RunConfig,
    dir: &Path,
    mut st: RunState,
    opts: &RunOptions,
    mut ledger: Ledger,
) -> Result<RunOutcome, UserError> {
    let pb = progress_bar(cfg, &st, opts.progress);
    let mut session = 0;
    // The last generation's records and checkpoint, going to disk while the next one plays.
    let mut recording = Recording(None);
    while !st.done(cfg) {
        if opts.stop_after.is_some_and(|n| session >= n) {
            recording.wait()?;
            pb.abandon_with_message(format!(
                "stopped after generation {}; resume with --resume",
                st.generation
            ));
            return Ok(RunOutcome {
                dir: dir.to_path_buf(),
                finished: false,
                state: st,
                fresh: None,
            });
        }
        let level = st.goals.level;
        let t = Instant::now();
        let rep = st
            .step(cfg, opts.execution())
            .map_err(|e| UserError(e.to_string()))?;
        let secs = t.elapsed().as_secs_f64();
        std::mem::replace(&mut recording, Recording(None)).wait()?;
        recording = record_in_background(cfg, dir, &st, &rep, level, secs, &mut ledger)?;
        session += 1;
        pb.set_position(st.generation as u64);
        pb.set_message(progress_message(
            cfg,
            &st,
            rep.episodes as f64 / secs.max(1e-9),
        ));
    }
    recording.wait()?;
    pb.finish_with_message(progress_message(cfg, &st, 0.0));
    let fresh = finish(cfg, dir, &st, opts)?;
    Ok(RunOutcome {
        dir: dir.to_path_buf(),
        finished: true,
        state: st,
        fresh: Some(fresh),
    })
}

/// A run folder's configuration and its last recorded state (its final parents once it has
/// finished), checked against each other; `what` says what the parents are wanted for, in the
/// error when the run has recorded no generation yet.
pub fn read_run_state(dir: &Path, what: &str) -> Result<(RunConfig, RunState), UserError> {
    let cfg_path = dir.join(CONFIG_FILE);
    if !cfg_path.exists() {
        return Err(UserError(format!(
            "{}: not a run folder (it has no {CONFIG_FILE}); give the --out folder of a run",
            dir.display()
        )));
    }
    let cfg = RunConfig::load(&cfg_path)?;
    if !dir.join(CHECKPOINT_FILE).exists() {
        return Err(UserError(format!(
            "{}: holds no {CHECKPOINT_FILE} yet (the run has not recorded its first generation), \
             so it has no parents to {what}",
            dir.display()
        )));
    }
    let st = read_checkpoint(dir)?.state;
    st.check(&cfg).map_err(|(field, problem)| {
        UserError(format!(
            "{}: {field}: {problem}",
            dir.join(CHECKPOINT_FILE).display()
        ))
    })?;
    Ok((cfg, st))
}

/// The fresh check of a finished run's final parents: `cfg.fresh_episodes` fresh evaluations
/// each at the last level played, teamed as in training.
pub fn final_fresh_check(
    cfg: &RunConfig,
    st: &RunState,
    exec: crate::evaluate::Execution,
) -> Result<crate::fresh::FreshCheck, UserError> {
    let genomes: Vec<&crate::genome::Genome> = st.parents.iter().map(|p| &p.genome).collect();
    let recorded: Vec<Vec<f64>> = st.parents.iter().map(|p| p.scores.clone()).collect();
    crate::fresh::fresh_check(
        cfg,
        &genomes,
        Some(&recorded),
        &st.goals.goals,
        st.level_speed(cfg),
        cfg.seed,
        st.generation,
        cfg.fresh_episodes,
        exec,
    )
    .map_err(|e| UserError(e.to_string()))
}

/// The final outputs: parents, the best genome of each objective, the fresh check, then the
/// summary.
fn finish(
    cfg: &RunConfig,
    dir: &Path,
    st: &RunState,
    opts: &RunOptions,
) -> Result<crate::fresh::FreshCheck, UserError> {
    let fresh = final_fresh_check(cfg, st, opts.execution())?;
    let objs = cfg.objective_names();
    let levels: Vec<serde_json::Value> = cfg
        .levels
        .iter()
        .zip(&st.goals.beaten_at)
        .map(|(s, b)| serde_json::json!({"speed": s, "beaten_at": b}))
        .collect();
    let summary = serde_json::json!({
        "name": cfg.name,
        "seed": cfg.seed,
        "success": st.goals.success,
        "generations_run": st.generation,
        "final_level": st.goals.level,
        "levels": levels,
        "goal_raises": st.goals.raises,
        "final_goals": st.goals.goals,
        "episodes": st.episodes_total,
        "monster_steps": st.monster_steps_total,
        "fresh_check": fresh,
    });
    let pdir = dir.join("parents");
    std::fs::create_dir_all(&pdir).map_err(|e| io_err(&pdir, e))?;
    let mut scores = String::from("parent");
    for name in &objs {
        let _ = write!(scores, ",{name}");
    }
    scores.push('\n');
    for (i, p) in st.parents.iter().enumerate() {
        let path = pdir.join(format!("parent_{i:03}.ron"));
        write_atomic(&path, genome_ron(&p.genome).as_bytes()).map_err(|e| io_err(&path, e))?;
        let _ = write!(scores, "{i}");
        for s in &p.scores {
            let _ = write!(scores, ",{s}");
        }
        scores.push('\n');
    }
    let path = pdir.join("scores.csv");
    write_atomic(&path, scores.as_bytes()).map_err(|e| io_err(&path, e))?;
    for (j, name) in objs.iter().enumerate() {
        let best = st
            .parents
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.scores[j].total_cmp(&b.1.scores[j]).then(b.0.cmp(&a.0)))
            .map(|(_, p)| p)
            .expect("at least one parent");
        let path = dir.join(format!("best_{name}.ron"));
        write_atomic(&path, genome_ron(&best.genome).as_bytes()).map_err(|e| io_err(&path, e))?;
    }
    // Last: summary.json marks the run as finished, so a run killed while writing the files
    // above is resumed (and finishes them) rather than taken as done.
    let path = dir.join(SUMMARY_FILE);
    let text = serde_json::to_string_pretty(&summary).expect("summary serialises") + "\n";
    write_atomic(&path, text.as_bytes()).map_err(|e| io_err(&path, e))?;
    Ok(fresh)
}

/// A genome as RON, as saved in a run folder.
pub fn genome_ron(g: &crate::genome::Genome) -> String {
    ron::ser::to_string_pretty(g, ron::ser::PrettyConfig::default()).expect("a genome serialises")
        + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A copy of the lock's file (what a child process being started holds until it executes
    /// its program) must not keep the folder locked once the guard is dropped.
    #[test]
    fn a_dropped_folder_lock_is_released_even_while_a_copy_of_its_file_is_open() {
        let dir = std::env::temp_dir().join(format!("mmevo-lock-{}", std::process::id()));
        let first = lock_folder(&dir, "run")
            .unwrap()
            .expect("this file system has locks");
        let copy = first.0.try_clone().unwrap();
        let err = lock_folder(&dir, "run").unwrap_err();
        assert!(err.0.contains("another mmevo process"), "{err}");
        drop(first);
        let again = lock_folder(&dir, "run").unwrap();
        assert!(again.is_some());
        drop(copy);
        drop(again);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
