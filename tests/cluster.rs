//! `mmevo experiment` on a real one-node Slurm cluster started by the test: an experiment
//! submitted as a job array gives the same run folders and report, byte for byte, as the same
//! experiment played locally; a task cancelled mid-run leaves a checkpoint, and submitting again
//! plays only what is not finished, with the same result.
//!
//! Needs Debian's `slurm-wlm` and `munge` (`.ci/run` installs them) and root (slurmd runs as
//! root). Without them the test says why and passes, except under `CI`, where it fails.

mod common;

use common::{files, mmevo, tmp};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The daemons this test started, stopped when it ends however it ends.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    daemons: Vec<Child>,
    munged_pid: Option<u32>,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = self.cmd("scancel").args(["--user", "root"]).output();
        for d in self.daemons.iter_mut().rev() {
            let _ = Command::new("kill")
                .args(["-TERM", &d.id().to_string()])
                .status();
            let t = Instant::now();
            while t.elapsed() < Duration::from_secs(10) {
                if d.try_wait().ok().flatten().is_some() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            let _ = d.kill();
            let _ = d.wait();
        }
        if let Some(pid) = self.munged_pid {
            let _ = Command::new("kill")
                .args(["-TERM", &pid.to_string()])
                .status();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

impl Cluster {
    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn out(&self, program: &str, args: &[&str]) -> String {
        let o = self.cmd(program).args(args).output().expect(program);
        String::from_utf8_lossy(&o.stdout).into_owned()
    }

    /// `mmevo` with this cluster's configuration in its environment.
    fn mmevo(&self, args: &[&str]) -> (i32, String, String) {
        let o = self
            .cmd(env!("CARGO_BIN_EXE_mmevo"))
            .args(args)
            .output()
            .expect("mmevo");
        (
            o.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    }

    /// Waits until no task of `job` is pending or running.
    fn wait_for(&self, job: &str, limit: Duration) {
        let t = Instant::now();
        loop {
            let q = self.out("squeue", &["-h", "-r", "-j", job, "-o", "%i %T"]);
            if q.trim().is_empty() {
                return;
            }
            assert!(
                t.elapsed() < limit,
                "job {job} still queued after {limit:?}:\n{q}\n{}",
                std::fs::read_to_string(self.dir.join("slurmctld.log")).unwrap_or_default()
            );
            std::thread::sleep(Duration::from_millis(300));
        }
    }
}

fn which(program: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {program}")])
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Why this machine cannot run the cluster, if it cannot.
fn missing() -> Option<String> {
    for p in [
        "slurmctld",
        "slurmd",
        "sbatch",
        "squeue",
        "scancel",
        "sinfo",
        "munged",
    ] {
        if !which(p) {
            return Some(format!(
                "`{p}` is not installed (Debian: apt-get install slurm-wlm munge)"
            ));
        }
    }
    let uid = Command::new("id").arg("-u").output().ok()?;
    if String::from_utf8_lossy(&uid.stdout).trim() != "0" {
        return Some("slurmd must run as root".into());
    }
    None
}

fn start_cluster() -> Cluster {
    let dir = tmp("slurm");
    for d in ["state", "spool"] {
        std::fs::create_dir_all(dir.join(d)).unwrap();
    }
    // munge: started as the munge user, unless it runs already.
    let mut munged_pid = None;
    let running = Command::new("pgrep")
        .args(["-x", "munged"])
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !running {
        std::fs::create_dir_all("/run/munge").unwrap();
        assert!(
            Command::new("chown")
                .args(["munge:munge", "/run/munge"])
                .status()
                .unwrap()
                .success()
        );
        assert!(
            Command::new("runuser")
                .args(["-u", "munge", "--", "munged"])
                .status()
                .unwrap()
                .success(),
            "munged did not start"
        );
        std::thread::sleep(Duration::from_millis(300));
        munged_pid = std::fs::read_to_string("/run/munge/munged.pid")
            .ok()
            .and_then(|p| p.trim().parse().ok());
    }
    // The node as slurmd sees itself: its first line is `NodeName=... CPUs=...`.
    let node = String::from_utf8_lossy(&Command::new("slurmd").arg("-C").output().unwrap().stdout)
        .lines()
        .next()
        .unwrap()
        .to_string();
    let host = node
        .split_whitespace()
        .next()
        .and_then(|w| w.strip_prefix("NodeName="))
        .expect("slurmd -C names the node")
        .to_string();
    // Ports of this process's own, so two test runs do not meet.
    let port = 20_000 + (std::process::id() % 10_000) * 2;
    let d = dir.display();
    let conf_text = format!(
        "ClusterName=mmevotest\nSlurmctldHost={host}\nSlurmUser=root\nSlurmdUser=root\n\
         AuthType=auth/munge\nAuthInfo=cred_expire=10\nProctrackType=proctrack/linuxproc\n\
         TaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n\
         AccountingStorageType=accounting_storage/none\nSelectType=select/cons_tres\n\
         SelectTypeParameters=CR_Core\nMailProg=/bin/true\n\
         SchedulerParameters=sched_interval=2,bf_interval=1\nReturnToService=2\n\
         StateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\n\
         SlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\n\
         SlurmctldLogFile={d}/slurmctld.log\nSlurmdLogFile={d}/slurmd.log\n\
         SlurmctldPort={port}\nSlurmdPort={}\n{node} State=UNKNOWN\n\
         PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
        port + 1
    );
    let conf = dir.join("slurm.conf");
    std::fs::write(&conf, conf_text).unwrap();
    let mut cluster = Cluster {
        dir: dir.clone(),
        conf: conf.clone(),
        daemons: Vec::new(),
        munged_pid,
    };
    for daemon in ["slurmctld", "slurmd"] {
        let child = cluster
            .cmd(daemon)
            .args(["-D", "-f", conf.to_str().unwrap()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("{daemon}: {e}"));
        cluster.daemons.push(child);
        std::thread::sleep(Duration::from_millis(500));
    }
    let t = Instant::now();
    loop {
        let state = cluster.out("sinfo", &["-h", "-o", "%T"]);
        if state.trim() == "idle" {
            break;
        }
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the node is not idle after 30 s: `{}`\n{}",
            state.trim(),
            std::fs::read_to_string(dir.join("slurmctld.log")).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    cluster
}

/// Every file of an experiment folder that a run or report writes, relative name and bytes:
/// everything but the wall-clock timings, the lock files and the Slurm folder, with the
/// report's title (which names the folder) taken out.
fn experiment_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    files(dir)
        .into_iter()
        .filter(|(n, _)| {
            !n.starts_with("slurm/") && !n.contains(".mmevo") && !n.ends_with("timing.csv")
        })
        .map(|(n, b)| {
            if n == "report/report.md" {
                let text = String::from_utf8(b).unwrap();
                let body: String = text.lines().skip(1).collect::<Vec<_>>().join("\n");
                (n, body.into_bytes())
            } else {
                (n, b)
            }
        })
        .collect()
}

fn job_id(submitted: &str) -> String {
    submitted
        .split_whitespace()
        .nth(2)
        .unwrap_or_else(|| panic!("no job id in `{submitted}`"))
        .trim_end_matches(':')
        .to_string()
}

#[test]
fn an_experiment_played_by_slurm_is_the_same_bytes_as_one_played_locally() {
    if let Some(why) = missing() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must run the Slurm test, but {why}"
        );
        eprintln!("skipped: {why}");
        return;
    }
    let cluster = start_cluster();
    let work = cluster.dir.join("work");
    std::fs::create_dir_all(&work).unwrap();
    let a = work.join("homo.ron");
    let b = work.join("hetero.ron");
    std::fs::write(
        &a,
        "(name: \"homo\", generations: 4, population: 8, teams: homogeneous, selection: nsga2, \
         battle: (steps: 60, goals: (time_alive: 50.0)))",
    )
    .unwrap();
    std::fs::write(
        &b,
        "(name: \"hetero\", generations: 4, population: 8, teams: heterogeneous, \
         selection: z_scores(weights: [2.0, 1.0, 0.5]), battle: (steps: 60, goals: \
         (time_alive: 50.0)))",
    )
    .unwrap();
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let local = work.join("local");
    let (code, _, err) = mmevo(&[
        "experiment",
        a,
        b,
        "--runs",
        "3",
        "--out",
        local.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = mmevo(&["report", local.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");

    // 2 configurations x 3 runs through the cluster, at most 2 at once.
    let remote = work.join("slurm");
    let r = remote.to_str().unwrap();
    let (code, out, err) = cluster.mmevo(&[
        "experiment",
        a,
        b,
        "--runs",
        "3",
        "--out",
        r,
        "--slurm",
        "--max-running",
        "2",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("submitted job") && out.contains("6 tasks"),
        "{out}"
    );
    let script = std::fs::read_to_string(remote.join("slurm/experiment.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-5%2"), "{script}");
    cluster.wait_for(&job_id(&out), Duration::from_secs(120));
    let (code, status, err) = cluster.mmevo(&["experiment", "--status", r]);
    assert_eq!(code, 0, "{err}");
    assert!(
        status.contains("homo") && status.contains("hetero"),
        "{status}"
    );
    let (code, _, err) = mmevo(&["report", r]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(experiment_files(&remote), experiment_files(&local));
    // Submitted again, a finished experiment submits nothing.
    let (code, out, err) =
        cluster.mmevo(&["experiment", a, b, "--runs", "3", "--out", r, "--slurm"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("nothing to submit"), "{out}");

    // A longer experiment, one task at a time: cancelled while its first run plays, it leaves
    // a checkpoint; submitted again, it plays what is left, and the result is the same.
    let long = work.join("long.ron");
    std::fs::write(
        &long,
        "(name: \"long\", generations: 3000, population: 8, teams: homogeneous, \
         selection: nsga2, battle: (steps: 300, goals: (damage_dealt: 1000.0)))",
    )
    .unwrap();
    let long = long.to_str().unwrap();
    let local2 = work.join("local2");
    let (code, _, err) = mmevo(&[
        "experiment",
        long,
        "--runs",
        "2",
        "--out",
        local2.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = mmevo(&["report", local2.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let remote2 = work.join("slurm2");
    let r2 = remote2.to_str().unwrap();
    let (code, out, err) = cluster.mmevo(&[
        "experiment",
        long,
        "--runs",
        "2",
        "--out",
        r2,
        "--slurm",
        "--max-running",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    let job = job_id(&out);
    // Wait for the first run to record some generations, then cancel the whole array.
    let first = remote2.join("long/seed-1/generations.csv");
    let t = Instant::now();
    while std::fs::read_to_string(&first).map_or(0, |s| s.lines().count()) < 20 {
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "the first run never started"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = cluster.out("scancel", &[&job]);
    cluster.wait_for(&job, Duration::from_secs(60));
    assert!(
        !remote2.join("long/seed-1/summary.json").exists(),
        "the run finished before it was cancelled: make it longer"
    );
    assert!(remote2.join("long/seed-1/checkpoint.json").exists());
    let (_, status, _) = cluster.mmevo(&["experiment", "--status", r2]);
    assert!(status.contains("stopped at generation"), "{status}");
    let (code, out, err) =
        cluster.mmevo(&["experiment", long, "--runs", "2", "--out", r2, "--slurm"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("2 tasks"),
        "both runs are still to play: {out}"
    );
    cluster.wait_for(&job_id(&out), Duration::from_secs(180));
    let (code, _, err) = mmevo(&["report", r2]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(experiment_files(&remote2), experiment_files(&local2));
}

/// Without Slurm: every index of the plan played by its own process, two at a time on one
/// folder, gives the local experiment's bytes; a dry run's script lists only the runs not yet
/// finished; bad indices and folders are refused with exit code 2.
#[test]
fn indices_played_by_separate_processes_make_the_local_experiment() {
    let work = tmp("index");
    std::fs::create_dir_all(&work).unwrap();
    let a = work.join("a.ron");
    let b = work.join("b.ron");
    std::fs::write(
        &a,
        "(name: \"a\", generations: 3, population: 8, teams: homogeneous, selection: nsga2, \
         battle: (steps: 50, goals: (time_alive: 40.0)))",
    )
    .unwrap();
    std::fs::write(
        &b,
        "(name: \"b\", generations: 3, population: 8, teams: subpopulations, selection: nsga2, \
         battle: (steps: 50, goals: (time_alive: 40.0)))",
    )
    .unwrap();
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let local = work.join("local");
    let (code, _, err) = mmevo(&[
        "experiment",
        a,
        b,
        "--runs",
        "2",
        "--out",
        local.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let shared = work.join("shared");
    let s = shared.to_str().unwrap();
    // Index 1 first, alone; then a dry run sees three runs left.
    let (code, _, err) = mmevo(&[
        "experiment",
        a,
        b,
        "--runs",
        "2",
        "--out",
        s,
        "--index",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = mmevo(&[
        "experiment",
        a,
        b,
        "--runs",
        "2",
        "--out",
        s,
        "--slurm",
        "--dry-run",
        "--max-running",
        "3",
        "--time",
        "00:05:00",
        "--sbatch-arg=--account=lab",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("3 tasks") && out.contains("not submitted"),
        "{out}"
    );
    let script = std::fs::read_to_string(shared.join("slurm/experiment.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=0,2-3%3",
        "#SBATCH --cpus-per-task=1",
        "#SBATCH --time=00:05:00",
        "#SBATCH --account=lab",
        "--index $(( 0 + SLURM_ARRAY_TASK_ID ))",
    ] {
        assert!(script.contains(line), "{line} not in:\n{script}");
    }
    assert!(script.contains(&format!("--out '{s}'")), "{script}");
    // The other indices, two processes at once on the same folder.
    let play = |i: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_mmevo"))
            .args(["experiment", a, b, "--runs", "2", "--out", s, "--index", i])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    for pair in [["0", "2"], ["3", "1"]] {
        let mut children: Vec<Child> = pair.iter().map(|i| play(i)).collect();
        for c in children.iter_mut() {
            assert!(c.wait().unwrap().success());
        }
    }
    for d in [&local, &shared] {
        let (code, _, err) = mmevo(&["report", d.to_str().unwrap()]);
        assert_eq!(code, 0, "{err}");
    }
    assert_eq!(experiment_files(&shared), experiment_files(&local));
    let (code, status, _) = mmevo(&["experiment", "--status", s]);
    assert_eq!(code, 0);
    assert!(
        status
            .lines()
            .any(|l| l.contains(" a ") && l.contains(" 2 ")),
        "{status}"
    );
    for (args, says) in [
        (
            vec![
                "experiment",
                a,
                b,
                "--runs",
                "2",
                "--out",
                s,
                "--index",
                "4",
            ],
            "numbered 0 to 3",
        ),
        (
            vec!["experiment", "--status", work.to_str().unwrap()],
            "not an experiment's folder",
        ),
        (
            vec!["experiment", a, "--runs", "2", "--out", s, "--dry-run"],
            "--slurm",
        ),
        (
            vec![
                "experiment",
                a,
                "--runs",
                "2",
                "--out",
                s,
                "--index",
                "0",
                "--slurm",
            ],
            "cannot be used with",
        ),
    ] {
        let (code, _, err) = mmevo(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&work);
}
