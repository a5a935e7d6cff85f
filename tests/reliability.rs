//! Reliability: runs are byte-identical across thread counts and processes, and a run killed
//! with SIGKILL at random moments and resumed ends byte-identical to one never stopped.

mod common;
use common::{files, tmp};

use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_mmevo")
}

fn config(name: &str, text: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("mmevo-rel-{}-{name}.ron", std::process::id()));
    std::fs::write(&p, text).unwrap();
    p
}

/// How long to let a process run before killing it, in milliseconds, given how long the whole
/// job took uninterrupted: between a twelfth and a third of it, so every job is killed several
/// times at different moments however fast this machine is, and still finishes.
fn kill_window(whole: Duration) -> std::ops::Range<u64> {
    let ms = whole.as_millis() as u64;
    let lo = (ms / 12).max(5);
    lo..(ms / 3).max(lo + 1)
}

fn run_to_end(cfg: &Path, out: &Path, threads: usize) {
    let st = Command::new(bin())
        .args([
            "run",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--threads",
            &threads.to_string(),
        ])
        .status()
        .unwrap();
    assert!(st.success());
}

#[test]
fn runs_are_byte_identical_across_one_two_and_four_threads_in_separate_processes() {
    // The third configuration's 1,080 episodes a generation are cut into many worlds, shared
    // out to the threads in a different order on each thread count.
    const _: () = assert!(1080 >= 4 * mmevo::world::MAX_WORLD_EPISODES);
    for (i, text) in [
        "(seed: 3, generations: 5, population: 12, teams: homogeneous, selection: nsga2, battle: (steps: 120))",
        "(seed: 4, generations: 5, population: 16, teams: heterogeneous, selection: z_scores(weights: [2.0, 1.0, 0.5]), battle: (steps: 120))",
        // 1,080 episodes a generation: many worlds on every thread.
        "(seed: 5, generations: 2, population: 360, teams: homogeneous, selection: nsga2, battle: (steps: 60))",
    ]
    .iter()
    .enumerate()
    {
        let cfg = config(&format!("threads{i}"), text);
        let dirs: Vec<PathBuf> = [1, 2, 4].iter().map(|t| tmp(&format!("threads{i}-{t}"))).collect();
        for (d, t) in dirs.iter().zip([1, 2, 4]) {
            run_to_end(&cfg, d, t);
        }
        let a = files(&dirs[0]);
        assert!(a.len() >= 6, "{:?}", a.iter().map(|f| &f.0).collect::<Vec<_>>());
        assert_eq!(a, files(&dirs[1]), "1 vs 2 threads");
        assert_eq!(a, files(&dirs[2]), "1 vs 4 threads");
        for d in dirs {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

#[test]
fn killed_at_random_moments_and_resumed_a_run_is_byte_identical_to_an_uninterrupted_one() {
    let cfg = config(
        "kill",
        "(seed: 9, generations: 25, population: 24, teams: homogeneous, selection: nsga2, battle: (steps: 300))",
    );
    let whole = tmp("kill-whole");
    let t0 = Instant::now();
    run_to_end(&cfg, &whole, 2);
    let window = kill_window(t0.elapsed());
    let parts = tmp("kill-parts");
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(77);
    let mut kills = 0;
    let started = Instant::now();
    loop {
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "the run never finished"
        );
        let mut cmd = Command::new(bin());
        // Until the run has written its config, there is nothing to resume: a process killed that
        // early is started again, as a user would.
        if !parts.join("config.ron").exists() {
            cmd.args([
                "run",
                cfg.to_str().unwrap(),
                "--out",
                parts.to_str().unwrap(),
            ]);
        } else {
            cmd.args(["run", "--resume", parts.to_str().unwrap()]);
        }
        let mut child = cmd
            .args(["--quiet", "--threads", "2"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let wait = Duration::from_millis(rng.random_range(window.clone()));
        std::thread::sleep(wait);
        match child.try_wait().unwrap() {
            Some(status) => {
                assert!(status.success(), "run failed: {status}");
                break;
            }
            None => {
                child.kill().unwrap(); // SIGKILL
                child.wait().unwrap();
                kills += 1;
                // The checkpoint, if one was written yet, is never half-written.
                if parts.join("checkpoint.json").exists() {
                    mmevo::run::read_checkpoint(&parts)
                        .expect("a checkpoint after SIGKILL is whole");
                }
                // generations.csv may end in a torn row only past the checkpointed length.
                if let Ok(cp) = mmevo::run::read_checkpoint(&parts) {
                    let csv = std::fs::read(parts.join("generations.csv")).unwrap();
                    assert!(csv.len() as u64 >= cp.generations_len);
                    assert_eq!(csv[cp.generations_len as usize - 1], b'\n');
                }
            }
        }
    }
    assert!(
        kills >= 3,
        "only {kills} kills: the run is too short for this test to mean anything"
    );
    // timing.csv holds machine timings, so its bytes differ; but after the resumes it still has
    // one row per generation, in order, like the uninterrupted run's.
    let generations = |d: &Path| -> Vec<String> {
        std::fs::read_to_string(d.join("timing.csv"))
            .unwrap()
            .lines()
            .map(|l| l.split(',').next().unwrap().to_string())
            .collect()
    };
    assert_eq!(generations(&whole), generations(&parts), "timing.csv rows");
    let (a, b) = (files(&whole), files(&parts));
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    let differ: Vec<&String> = a
        .iter()
        .zip(&b)
        .filter(|(x, y)| x.1 != y.1)
        .map(|(x, _)| &x.0)
        .collect();
    assert!(
        differ.is_empty(),
        "after {kills} kills these files differ: {differ:?}"
    );
    let csv = String::from_utf8(
        b.iter()
            .find(|f| f.0 == "generations.csv")
            .unwrap()
            .1
            .clone(),
    )
    .unwrap();
    let gens: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(
        gens,
        (0..=25).map(|g| g.to_string()).collect::<Vec<_>>(),
        "no torn or duplicated rows"
    );
    eprintln!("killed {kills} times; resumed to a byte-identical run");
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&parts);
}

#[test]
#[ignore = "long: a 1000-generation run (about a minute); reports its peak memory at generations 10, 100 and 1000"]
fn memory_stays_flat_over_a_thousand_generation_run() {
    let cfg = config(
        "long",
        // A goal out of reach, so the run goes all the way to the cap.
        "(seed: 2, generations: 1000, population: 52, teams: heterogeneous, selection: nsga2, levels: [1.0], battle: (goals: (damage_dealt: 1e6)))",
    );
    let out = tmp("long");
    run_to_end(&cfg, &out, 2);
    let timing = std::fs::read_to_string(out.join("timing.csv")).unwrap();
    let peak = |g: u32| -> u64 {
        let line = timing
            .lines()
            .find(|l| l.split(',').next() == Some(&g.to_string()))
            .unwrap();
        line.split(',').nth(2).unwrap().parse().unwrap()
    };
    let (p10, p100, p1000) = (peak(10), peak(100), peak(1000));
    eprintln!("peak RSS: generation 10: {p10} KiB, 100: {p100} KiB, 1000: {p1000} KiB");
    assert!(
        p1000 <= p100 + p100 / 4,
        "memory grew from {p100} KiB at 100 to {p1000} KiB at 1000"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn runs_are_byte_identical_whatever_the_number_of_episodes_per_world() {
    use mmevo::run::{RunOptions, start};
    mmevo::world::init_threads(2);
    let cfg: mmevo::config::RunConfig = ron::from_str(
        "(seed: 6, generations: 3, population: 12, teams: heterogeneous, selection: nsga2, battle: (steps: 100))",
    )
    .unwrap();
    let mut folders = Vec::new();
    for (i, world_episodes) in [0, 1, 5].into_iter().enumerate() {
        let d = tmp(&format!("worlds-{i}"));
        start(
            &cfg,
            &d,
            &RunOptions {
                parallel: i % 2 == 0,
                world_episodes,
                ..Default::default()
            },
        )
        .unwrap();
        folders.push(d);
    }
    let a = files(&folders[0]);
    for d in &folders[1..] {
        assert_eq!(a, files(d), "{}", d.display());
    }
    for d in folders {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_killed_experiment_rerun_to_the_end_is_byte_identical_to_an_uninterrupted_one() {
    let a = config(
        "exp-a",
        "(seed: 1, generations: 12, population: 16, teams: homogeneous, selection: nsga2, battle: (steps: 200))",
    );
    let b = config(
        "exp-b",
        "(seed: 1, generations: 12, population: 16, teams: heterogeneous, selection: z_scores(weights: [2.0, 1.0, 0.5]), battle: (steps: 200))",
    );
    let args = |out: &Path| -> Vec<String> {
        vec![
            "experiment".into(),
            a.display().to_string(),
            b.display().to_string(),
            "--runs".into(),
            "2".into(),
            "--out".into(),
            out.display().to_string(),
            "--jobs".into(),
            "2".into(),
            "--quiet".into(),
        ]
    };
    let whole = tmp("exp-whole");
    let t0 = Instant::now();
    assert!(
        Command::new(bin())
            .args(args(&whole))
            .status()
            .unwrap()
            .success()
    );
    let window = kill_window(t0.elapsed());
    let parts = tmp("exp-parts");
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
    let mut kills = 0;
    let started = Instant::now();
    loop {
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "the experiment never finished"
        );
        let mut child = Command::new(bin())
            .args(args(&parts))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(rng.random_range(window.clone())));
        match child.try_wait().unwrap() {
            Some(status) => {
                assert!(status.success(), "experiment failed: {status}");
                break;
            }
            None => {
                child.kill().unwrap();
                child.wait().unwrap();
                kills += 1;
            }
        }
    }
    assert!(kills >= 2, "only {kills} kills: too short to mean anything");
    let (x, y) = (files(&whole), files(&parts));
    let timing = |v: &Vec<(String, Vec<u8>)>| {
        v.iter()
            .filter(|f| !f.0.ends_with("timing.csv"))
            .cloned()
            .collect::<Vec<_>>()
    };
    let (x, y) = (timing(&x), timing(&y));
    assert_eq!(
        x.iter().map(|f| &f.0).collect::<Vec<_>>(),
        y.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    let differ: Vec<&String> = x
        .iter()
        .zip(&y)
        .filter(|(p, q)| p.1 != q.1)
        .map(|(p, _)| &p.0)
        .collect();
    assert!(
        differ.is_empty(),
        "after {kills} kills these files differ: {differ:?}"
    );
    eprintln!("experiment killed {kills} times; rerun to a byte-identical result");
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&parts);
}
