//! Hostile input: a corpus of broken configurations and genomes (tests/bad/, expectations in
//! tests/bad/EXPECT), each of which must give a clear message naming what is wrong and exit
//! code 2, never a panic; plus generated monsters (huge networks, huge files).

use std::path::{Path, PathBuf};
use std::process::Command;

fn mmevo(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mmevo"))
        .args(args)
        .output()
        .expect("run mmevo");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad")
}

fn check(kind: &str, file: &Path) -> (i32, String) {
    let f = file.to_str().unwrap();
    let out = std::env::temp_dir().join(format!("mmevo-hostile-{}", std::process::id()));
    match kind {
        "config" => mmevo(&[
            "run",
            f,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--generations",
            "0",
        ]),
        "genome" => mmevo(&["episode", "--genome", f]),
        "network" => mmevo(&["episode", "--network", f]),
        other => panic!("unknown kind {other}"),
    }
}

#[test]
fn every_file_of_the_hostile_corpus_is_refused_with_a_message_naming_the_problem_and_exit_2() {
    let expect = std::fs::read_to_string(corpus().join("EXPECT")).unwrap();
    let mut listed = 0;
    for line in expect.lines().filter(|l| !l.trim().is_empty()) {
        let mut parts = line.splitn(3, '\t');
        let (name, kind, needle) = (
            parts.next().unwrap(),
            parts.next().unwrap(),
            parts.next().unwrap(),
        );
        let (code, err) = check(kind, &corpus().join(name));
        assert_eq!(code, 2, "{name}: exit {code}: {err}");
        assert!(!err.contains("panicked"), "{name} panicked: {err}");
        assert!(err.starts_with("error: "), "{name}: {err}");
        assert!(
            err.contains(needle),
            "{name}: expected `{needle}` in: {err}"
        );
        listed += 1;
    }
    // Every file of the corpus is listed.
    let files = std::fs::read_dir(corpus())
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name() != "EXPECT")
        .count();
    assert_eq!(files, listed, "a file of tests/bad has no line in EXPECT");
}

#[test]
fn a_genome_of_millions_of_nodes_is_refused() {
    let dir = std::env::temp_dir().join(format!("mmevo-hostile-big-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut text = String::from("(nodes: [");
    for i in 0..38 {
        text.push_str(&format!("(id: {i}, kind: input), "));
    }
    for i in 0..1_200_000u32 {
        text.push_str(&format!("(id: {}, kind: hidden), ", 1000 + i));
    }
    text.push_str("(id: 100, kind: output), (id: 101, kind: output)], links: [], modes: [(turn: 100, thrust: 101)])");
    let p = dir.join("huge.ron");
    std::fs::write(&p, text).unwrap();
    let (code, err) = check("genome", &p);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("nodes") && err.contains("at most"), "{err}");
    // A file larger than mmevo reads at all (sparse: it costs no disk).
    let big = dir.join("big.ron");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(mmevo::load::MAX_FILE_BYTES + 1).unwrap();
    let (code, err) = check("config", &big);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("at most"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn an_endless_device_is_refused_as_not_a_regular_file() {
    // `/dev/zero` never ends: it is refused before any read.
    for kind in ["config", "genome"] {
        let (code, err) = check(kind, Path::new("/dev/zero"));
        assert_eq!(code, 2, "{kind}: {err}");
        assert!(
            err.contains("/dev/zero") && err.contains("not a regular file"),
            "{kind}: {err}"
        );
    }
}

#[cfg(unix)]
#[test]
fn a_pipe_with_no_writer_is_refused_at_once_instead_of_blocking() {
    let dir = fresh_dir("fifo");
    let fifo = dir.join("config.ron");
    let made = Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("no mkfifo on this machine: nothing to test");
        return;
    }
    for kind in ["config", "genome"] {
        let f = fifo.to_str().unwrap();
        let args: Vec<&str> = match kind {
            "config" => vec!["run", f, "--out", "/nonexistent/x", "--quiet"],
            _ => vec!["episode", "--genome", f],
        };
        let mut child = Command::new(env!("CARGO_BIN_EXE_mmevo"))
            .args(&args)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let t = std::time::Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if t.elapsed().as_secs() > 30 {
                let _ = child.kill();
                panic!("{kind}: mmevo blocked on a pipe with no writer");
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        let mut err = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(2), "{kind}: {err}");
        assert!(err.contains("not a regular file"), "{kind}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_folder_given_as_a_file_is_refused_naming_it() {
    let dir = fresh_dir("folder");
    let (code, err) = check("config", &dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("a folder"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn count_flags_beyond_their_bounds_are_usage_errors_naming_the_flag() {
    // The bounds of the bench's network flags are the networks' own limits.
    assert_eq!(
        99_960 + mmevo_systems::N_INPUTS + 2,
        mmevo_systems::MAX_NODES
    );
    assert_eq!(1_000_000, mmevo_systems::MAX_LINKS);
    for (args, flag) in [
        (vec!["bench", "--threads", "100000"], "--threads"),
        (
            vec!["bench", "--episodes", "18446744073709551615"],
            "--episodes",
        ),
        (vec!["bench", "--episodes", "1000000000"], "--episodes"),
        (vec!["bench", "--repeat", "99999999"], "--repeat"),
        (vec!["bench", "--networks=-3"], "--networks"),
        (
            vec!["experiment", "x.ron", "--runs", "4294967295", "--out", "x"],
            "--runs",
        ),
        (vec!["run", "x.ron", "--threads", "5000"], "--threads"),
        (vec!["bench", "--links", "10000000"], "--links"),
        (vec!["bench", "--hidden", "100000"], "--hidden"),
        (vec!["bench", "--recurrent", "99999999"], "--recurrent"),
        (
            vec!["bench", "--links", "5", "--recurrent", "6"],
            "--recurrent",
        ),
        (
            vec!["bench", "--generation", "x.ron", "--generations", "0"],
            "--generations",
        ),
        (
            vec![
                "bench",
                "--generation",
                "x.ron",
                "--generations",
                "4294967295",
            ],
            "--generations",
        ),
        (
            vec!["bench", "--generation", "x.ron", "--episodes", "5"],
            "--episodes",
        ),
    ] {
        let (code, err) = mmevo(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(flag), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// A fresh, empty scratch folder for one test.
fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mmevo-hostile-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes a tiny configuration (a population of 8, episodes of `steps` steps) at `path`, after
/// `prefix`.
fn tiny_config(path: &Path, prefix: &str, generations: u32, steps: u32) {
    std::fs::write(
        path,
        format!(
            "{prefix}(name: \"tiny\", seed: 1, generations: {generations}, population: 8, \
             teams: homogeneous, evaluations: 1, selection: nsga2, tasks: [fight], \
             levels: [0.0, 1.0], battle: (steps: {steps}))"
        ),
    )
    .unwrap();
}

/// `mmevo experiment CFG --runs RUNS --out OUT --quiet`: (exit code, standard error).
fn experiment(cfg: &Path, runs: &str, out: &Path) -> (i32, String) {
    mmevo(&[
        "experiment",
        cfg.to_str().unwrap(),
        "--runs",
        runs,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ])
}

/// An experiment of `runs` runs of the tiny configuration (`generations`, 20-step episodes),
/// played to the end in `dir/exp`; returns that folder.
fn tiny_experiment(dir: &Path, generations: u32, runs: u32) -> PathBuf {
    let cfg = dir.join("tiny.ron");
    tiny_config(&cfg, "", generations, 20);
    let out = dir.join("exp");
    let (code, err) = experiment(&cfg, &runs.to_string(), &out);
    assert_eq!(code, 0, "{err}");
    out
}

#[test]
fn an_experiment_index_left_half_written_by_a_kill_is_cleaned_up_on_the_next_start() {
    // A kill between writing `experiment.ron`'s temporary file and renaming it leaves the
    // temporary behind; the next `mmevo experiment` in that folder removes it, and nothing else.
    let dir = fresh_dir("experiment-temporary");
    let out = tiny_experiment(&dir, 2, 1);
    std::fs::write(out.join(".experiment.ron.tmp4242"), "half").unwrap();
    std::fs::write(out.join(".experiment.ron.tmp.txt"), "mine").unwrap();
    let (code, err) = experiment(&dir.join("tiny.ron"), "1", &out);
    assert_eq!(code, 0, "{err}");
    assert!(!out.join(".experiment.ron.tmp4242").exists());
    assert!(out.join(".experiment.ron.tmp.txt").exists());
    assert!(out.join("experiment.ron").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A stopped run of a tiny configuration, ready to resume.
fn stopped_run(name: &str) -> PathBuf {
    stopped_run_of_seed(name, 1)
}

/// [`stopped_run`] with another seed.
fn stopped_run_of_seed(name: &str, seed: u64) -> PathBuf {
    let dir = fresh_dir(name).join("run");
    let cfg = dir.with_extension("ron");
    tiny_config(&cfg, "", 5, 30);
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(&cfg, text.replace("seed: 1,", &format!("seed: {seed},"))).unwrap();
    let (code, err) = mmevo(&[
        "run",
        cfg.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
        "--stop-after",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    dir
}

/// Resumes the stopped run in `dir` (made by [`stopped_run`]), which must succeed, then removes
/// its scratch folder.
fn resumes_and_is_removed(dir: &Path) {
    let (code, err) = resume(dir);
    assert_eq!(code, 0, "the run resumes: {err}");
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

fn resume(dir: &Path) -> (i32, String) {
    mmevo(&["run", "--resume", dir.to_str().unwrap(), "--quiet"])
}

#[test]
fn a_run_whose_config_was_edited_after_its_checkpoint_is_refused_on_resume() {
    let dir = stopped_run("edited-config");
    let cfg = dir.join("config.ron");
    let text = std::fs::read_to_string(&cfg).unwrap();
    // The run writes its configuration out in full, one value a line.
    for (from, to, field) in [
        ("population: 8,", "population: 12,", "state.parents"),
        (
            "        fight,\n    ],",
            "        fight,\n        flight,\n    ],",
            "scores",
        ),
        (
            "        0.0,\n        1.0,\n    ],",
            "        1.0,\n    ],",
            "state.goals",
        ),
    ] {
        assert!(text.contains(from), "`{from}` in {text}");
        std::fs::write(&cfg, text.replace(from, to)).unwrap();
        let (code, err) = resume(&dir);
        assert_eq!(code, 2, "{to}: {err}");
        assert!(!err.contains("panicked"), "{to}: {err}");
        assert!(
            err.contains(field) && err.contains("checkpoint.json"),
            "{to}: {err}"
        );
    }
    std::fs::write(&cfg, &text).unwrap();
    resumes_and_is_removed(&dir);
}

#[test]
fn a_checkpoint_edited_by_hand_with_a_valid_checksum_is_refused_naming_the_field() {
    let dir = stopped_run("edited-checkpoint");
    let path = dir.join("checkpoint.json");
    let bytes = std::fs::read(&path).unwrap();
    let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
    let magic = std::str::from_utf8(&bytes[..nl])
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .to_string();
    let original: serde_json::Value = serde_json::from_slice(&bytes[nl + 1..]).unwrap();
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit); 10] = [
        ("state.goals.level", |v| {
            v["state"]["goals"]["level"] = 7.into()
        }),
        ("state.parents", |v| {
            v["state"]["parents"] = serde_json::json!([])
        }),
        ("state.active", |v| {
            v["state"]["active"] = serde_json::json!([true])
        }),
        ("mode_usage", |v| {
            v["state"]["parents"][0]["mode_usage"] = serde_json::json!([1, 2, 3, 4])
        }),
        ("scores", |v| {
            v["state"]["parents"][0]["scores"] = serde_json::json!([1.0, 2.0])
        }),
        ("state.generation", |v| {
            v["state"]["generation"] = 4_000_000_000u32.into()
        }),
        ("state.innovations.next_node", |v| {
            v["state"]["innovations"]["next_node"] = u32::MAX.into()
        }),
        // The checkpoint of generation 1 made to say 0: its rows say 0 and 1.
        (
            "generations.csv: its rows up to the checkpoint are generations 0 to 1",
            |v| v["state"]["generation"] = 0.into(),
        ),
        ("state.goals.success", |v| {
            v["state"]["goals"]["success"] = true.into()
        }),
        ("state.goals.raises", |v| {
            v["state"]["goals"]["raises"] = 5.into()
        }),
    ];
    for (field, edit) in edits {
        let mut v = original.clone();
        edit(&mut v);
        let body = serde_json::to_vec(&v).unwrap();
        let mut out =
            format!("{magic} {:016x} {}\n", mmevo::run::fnv1a(&body), body.len()).into_bytes();
        out.extend_from_slice(&body);
        std::fs::write(&path, out).unwrap();
        let (code, err) = resume(&dir);
        assert_eq!(code, 2, "{field}: {err}");
        assert!(!err.contains("panicked"), "{field}: {err}");
        assert!(err.contains(field), "{field}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_record_file_replaced_by_other_bytes_of_its_length_is_refused_on_resume() {
    let dir = stopped_run("replaced-records");
    for file in ["generations.csv", "goals.csv"] {
        let path = dir.join(file);
        let original = std::fs::read(&path).unwrap();
        // The same length, one byte changed: only the checksum can tell.
        let mut edited = original.clone();
        let last = edited.len() - 2;
        edited[last] = if edited[last] == b'7' { b'8' } else { b'7' };
        std::fs::write(&path, &edited).unwrap();
        let (code, err) = resume(&dir);
        assert_eq!(code, 2, "{file}: {err}");
        assert!(!err.contains("panicked"), "{file}: {err}");
        assert!(
            err.contains(file) && err.contains("checksum mismatch"),
            "{file}: {err}"
        );
        // Nothing was cut or written: the edited file is still there as it was.
        assert_eq!(std::fs::read(&path).unwrap(), edited, "{file}");
        std::fs::write(&path, &original).unwrap();
    }
    resumes_and_is_removed(&dir);
}

#[test]
fn an_experiment_index_that_cannot_be_read_is_refused_not_overwritten() {
    let dir = fresh_dir("index");
    let cfg = dir.join("tiny.ron");
    tiny_config(&cfg, "", 1, 20);
    let out = dir.join("exp");
    std::fs::create_dir_all(&out).unwrap();
    let index = out.join("experiment.ron");
    std::fs::write(&index, "garbage").unwrap();
    let (code, err) = experiment(&cfg, "1", &out);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("experiment.ron"), "{err}");
    assert_eq!(std::fs::read_to_string(&index).unwrap(), "garbage");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_report_on_run_files_with_impossible_numbers_is_refused_not_hung() {
    let dir = fresh_dir("report");
    let out = tiny_experiment(&dir, 1, 2);
    let runs: Vec<PathBuf> = walk(&out)
        .into_iter()
        .filter(|p| p.ends_with("parents/scores.csv"))
        .map(|p| p.parent().unwrap().parent().unwrap().to_path_buf())
        .collect();
    assert_eq!(runs.len(), 2, "{runs:?}");
    let (code, err) = mmevo(&["report", out.to_str().unwrap()]);
    assert_eq!(code, 0, "the untouched experiment reports: {err}");
    for (file, from, to, needle) in [
        ("parents/scores.csv", "\n0,", "\n0,1.7e308,", "scores.csv"),
        ("parents/scores.csv", "\n0,", "\n0,NaN,", "scores.csv"),
        (
            "generations.csv",
            "\n1,",
            "\n4000000000,",
            "generations.csv",
        ),
    ] {
        for run in &runs {
            let p = run.join(file);
            let text = std::fs::read_to_string(&p).unwrap();
            assert!(text.contains(from), "{file}: {text}");
            std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        }
        let started = std::time::Instant::now();
        let (code, err) = mmevo(&["report", out.to_str().unwrap()]);
        assert_eq!(code, 2, "{file} {to}: {err}");
        assert!(err.contains(needle) && !err.contains("panicked"), "{err}");
        assert!(started.elapsed().as_secs() < 30, "the report took too long");
        for run in &runs {
            let p = run.join(file);
            let text = std::fs::read_to_string(&p).unwrap();
            std::fs::write(&p, text.replacen(to, from, 1)).unwrap();
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every file under `dir`.
fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn a_byte_order_mark_before_a_configuration_is_ignored() {
    let dir = fresh_dir("bom");
    let cfg = dir.join("bom.ron");
    tiny_config(&cfg, "\u{feff}", 0, 20);
    let out = dir.join("out");
    let (code, err) = mmevo(&[
        "run",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn output_to_a_closed_pipe_or_a_full_disk_is_no_panic() {
    let dir = fresh_dir("closed-stdout");
    let csv = dir.join("points.csv");
    let mut text = String::from("a,b\n");
    for i in 0..20_000 {
        text.push_str(&format!("{i},{}\n", 20_000 - i));
    }
    std::fs::write(&csv, text).unwrap();
    let f = csv.to_str().unwrap();
    // A reader that has all it wanted (`| head -1`): the read end is closed at once.
    let mut child = Command::new(env!("CARGO_BIN_EXE_mmevo"))
        .args(["pareto", f])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.is_empty(),
        "a closed pipe ends the command quietly: {err}"
    );
    // ... and the command still does everything else it was asked: here, write its trace.
    let trace = dir.join("t.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_mmevo"))
        .args(["episode", "--random-network", "1", "--level", "0.5"])
        .args(["--trace", trace.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    assert!(
        trace.exists(),
        "the trace is written though nobody reads the printout"
    );
    // A full disk is an error that says so.
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full");
    if let Ok(full) = full {
        let out = Command::new(env!("CARGO_BIN_EXE_mmevo"))
            .args(["pareto", f])
            .stdout(full)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains("cannot write to standard output"), "{err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_resumes_only_with_the_configuration_and_the_checkpoint_it_started_with() {
    let dir = stopped_run("config-checksum");
    let cfg = dir.join("config.ron");
    let text = std::fs::read_to_string(&cfg).unwrap();
    // Edits that still fit the checkpoint's shape: another seed, another episode length.
    for (from, to) in [("seed: 1,", "seed: 99,"), ("steps: 30,", "steps: 600,")] {
        assert!(text.contains(from), "`{from}` in {text}");
        std::fs::write(&cfg, text.replace(from, to)).unwrap();
        let (code, err) = resume(&dir);
        assert_eq!(code, 2, "{to}: {err}");
        assert!(
            err.contains("config.ron") && err.contains("checksum mismatch"),
            "{to}: {err}"
        );
    }
    std::fs::write(&cfg, &text).unwrap();
    // The checkpoint and records of another run (another seed) copied in.
    let other = stopped_run_of_seed("config-checksum-other", 2);
    for f in ["checkpoint.json", "generations.csv", "goals.csv"] {
        std::fs::copy(dir.join(f), other.join(f)).unwrap();
    }
    let (code, err) = resume(&other);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("checksum mismatch"), "{err}");
    resumes_and_is_removed(&dir);
    let _ = std::fs::remove_dir_all(other.parent().unwrap());
}

#[test]
fn a_run_folder_damaged_between_stop_and_resume_is_refused_or_mended() {
    let dir = stopped_run("damaged-folder");
    // goals.csv deleted: its rows are lost, so the run cannot go on.
    let goals = dir.join("goals.csv");
    let kept = std::fs::read(&goals).unwrap();
    std::fs::remove_file(&goals).unwrap();
    let (code, err) = resume(&dir);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("goals.csv") && err.contains("missing"),
        "{err}"
    );
    std::fs::write(&goals, kept).unwrap();
    // timing.csv deleted: machine data, made again with its header.
    std::fs::remove_file(dir.join("timing.csv")).unwrap();
    // Users' own files that look like temporaries stay; mmevo's own stale ones go.
    std::fs::write(dir.join(".notes.tmp.txt"), "mine").unwrap();
    std::fs::write(dir.join(".x.tmp"), "mine").unwrap();
    std::fs::write(dir.join(".generations.csv.tmp123"), "stale").unwrap();
    let (code, err) = resume(&dir);
    assert_eq!(code, 0, "{err}");
    let timing = std::fs::read_to_string(dir.join("timing.csv")).unwrap();
    assert!(timing.starts_with("generation,seconds,"), "{timing}");
    assert!(dir.join(".notes.tmp.txt").exists() && dir.join(".x.tmp").exists());
    assert!(!dir.join(".generations.csv.tmp123").exists());
    // A finished run whose checkpoint is gone is not started again over its old files.
    std::fs::remove_file(dir.join("checkpoint.json")).unwrap();
    let (code, err) = resume(&dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("finished run"), "{err}");
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

#[test]
fn a_run_folder_another_process_is_playing_is_refused() {
    let dir = stopped_run("locked");
    let lock = std::fs::OpenOptions::new()
        .write(true)
        .open(dir.join(".mmevo.lock"))
        .unwrap();
    lock.lock().unwrap();
    let (code, err) = resume(&dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("another mmevo process"), "{err}");
    lock.unlock().unwrap();
    drop(lock);
    resumes_and_is_removed(&dir);
}

#[test]
fn an_experiment_folder_another_process_is_playing_is_refused() {
    let root = fresh_dir("exp-locked");
    let cfg = root.join("tiny.ron");
    tiny_config(&cfg, "", 2, 30);
    let exp = root.join("exp");
    let args = [
        "experiment",
        cfg.to_str().unwrap(),
        "--runs",
        "1",
        "--out",
        exp.to_str().unwrap(),
    ];
    std::fs::create_dir_all(&exp).unwrap();
    let lock = std::fs::File::create(exp.join(".mmevo.lock")).unwrap();
    lock.lock().unwrap();
    let (code, err) = mmevo(&args);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("another mmevo process is playing this experiment"),
        "{err}"
    );
    // Nothing was planned or written while the lock was held.
    assert!(!exp.join("experiment.ron").exists());
    lock.unlock().unwrap();
    drop(lock);
    let (code, err) = mmevo(&args);
    assert_eq!(code, 0, "{err}");
    assert!(exp.join("experiment.ron").exists(), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn an_experiment_with_a_bad_configuration_leaves_no_folder() {
    let root = fresh_dir("exp-bad");
    let cfg = root.join("bad.ron");
    std::fs::write(&cfg, "(name: 3)").unwrap();
    let exp = root.join("exp");
    let (code, err) = mmevo(&[
        "experiment",
        cfg.to_str().unwrap(),
        "--runs",
        "1",
        "--out",
        exp.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("bad.ron"), "{err}");
    assert!(!exp.exists(), "{err}");
    // A folder that is not an experiment's yet is left as it was.
    std::fs::create_dir_all(&exp).unwrap();
    std::fs::write(exp.join("notes.txt"), "mine").unwrap();
    let (code, err) = mmevo(&[
        "experiment",
        cfg.to_str().unwrap(),
        "--runs",
        "1",
        "--out",
        exp.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    let names: Vec<_> = std::fs::read_dir(&exp)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["notes.txt"], "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_stopped_run_whose_checkpoint_was_removed_is_not_started_over_its_rows() {
    let dir = stopped_run("no-checkpoint");
    // Two generations recorded (0 and 1), then the checkpoint removed.
    let (code, err) = mmevo(&[
        "run",
        "--resume",
        dir.to_str().unwrap(),
        "--quiet",
        "--stop-after",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    std::fs::remove_file(dir.join("checkpoint.json")).unwrap();
    let rows = std::fs::read_to_string(dir.join("generations.csv")).unwrap();
    let (code, err) = resume(&dir);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("checkpoint.json") && err.contains("is missing") && err.contains("records"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("generations.csv")).unwrap(),
        rows
    );
    // With the rows removed too, the run plays again from generation 0, as the message says.
    std::fs::remove_file(dir.join("generations.csv")).unwrap();
    resumes_and_is_removed(&dir);
}

#[test]
fn resuming_a_folder_that_holds_no_run_says_so() {
    let dir = fresh_dir("no-run");
    let (code, err) = resume(&dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a run folder"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn counts_that_must_be_at_least_one_say_so_in_the_usage_error() {
    for (args, needle) in [
        (vec!["bench", "--repeat", "0"], "at least 1"),
        (vec!["bench", "--episodes", "0"], "at least 1"),
        (
            vec!["experiment", "x.ron", "--runs=-1", "--out", "x"],
            "from 1 to 100000",
        ),
        (
            vec!["experiment", "x.ron", "--runs", "0", "--out", "x"],
            "at least 1",
        ),
        (
            vec!["experiment", "x.ron", "--jobs", "3000", "--out", "x"],
            "at most 1024",
        ),
        (vec!["bench", "--world-episodes", "0"], "at least 1"),
        (
            vec!["bench", "--world-episodes", "99999999999"],
            "at most 256",
        ),
        // Counts whose product is what costs memory: refused before anything is built.
        (
            vec![
                "bench",
                "--episodes",
                "1000000",
                "--networks",
                "0",
                "--links",
                "1000000",
            ],
            "at most 100000000",
        ),
        (
            vec![
                "bench",
                "--networks",
                "1000",
                "--links",
                "1000000",
                "--episodes",
                "1000",
            ],
            "--networks, --hidden and --links",
        ),
        // A flag of another mode of the bench.
        (
            vec!["bench", "--generations", "5", "--episodes", "10"],
            "--generation CONFIG, which was not given",
        ),
    ] {
        let (code, err) = mmevo(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[cfg(unix)]
#[test]
fn outputs_write_through_links_devices_and_pipes_instead_of_replacing_them() {
    use std::os::unix::fs::FileTypeExt;
    let dir = fresh_dir("out-kinds");
    let trace = |to: &Path| {
        mmevo(&[
            "episode",
            "--random-network",
            "1",
            "--level",
            "0.5",
            "--trace",
            to.to_str().unwrap(),
        ])
    };
    // A link to a file: the file gets the trace, the link stays a link.
    let real = dir.join("real.json");
    std::fs::write(&real, "old").unwrap();
    let link = dir.join("link.json");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let (code, err) = trace(&link);
    assert_eq!(code, 0, "{err}");
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(std::fs::read_to_string(&real).unwrap().starts_with('{'));
    // A link to nothing yet: the file it names is made.
    let later = dir.join("later.json");
    let dangling = dir.join("dangling.json");
    std::os::unix::fs::symlink(&later, &dangling).unwrap();
    let (code, err) = trace(&dangling);
    assert_eq!(code, 0, "{err}");
    assert!(
        std::fs::symlink_metadata(&dangling)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(std::fs::read_to_string(&later).unwrap().starts_with('{'));
    // A device, through a link (so a regression replaces the link, never the device).
    let null = dir.join("null.json");
    std::os::unix::fs::symlink("/dev/null", &null).unwrap();
    let (code, err) = trace(&null);
    assert_eq!(code, 0, "{err}");
    assert!(
        std::fs::symlink_metadata(&null)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
    // Standard output by name, redirected to a file by the caller: the file keeps what was
    // there and gets the objectives and the trace in order, not a new file in its place.
    let log = dir.join("log.txt");
    std::fs::write(&log, "precious line\n").unwrap();
    let append = std::fs::OpenOptions::new().append(true).open(&log).unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_mmevo"))
        .args(["episode", "--random-network", "1", "--trace", "/dev/stdout"])
        .stdout(append)
        .status()
        .unwrap();
    assert!(status.success());
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.starts_with("precious line\n"), "{text}");
    let (objectives, json) = (
        text.find("damage_dealt").unwrap(),
        text.find("{\"").unwrap(),
    );
    assert!(objectives < json, "{text}");
    assert!(text.trim_end().ends_with("frames)"), "{text}");
    // A named pipe nobody reads: refused at once, not waited on, and left a pipe.
    let fifo = dir.join("pipe.json");
    let made = Command::new("mkfifo").arg(&fifo).status();
    if made.is_ok_and(|s| s.success()) {
        let (code, err) = trace(&fifo);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("no process reads"), "{err}");
        assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    }
    // A folder where the file should be.
    let folder = dir.join("folder.json");
    std::fs::create_dir(&folder).unwrap();
    let (code, err) = trace(&folder);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("folder"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_experiment_refuses_conditions_a_report_could_not_tell_apart() {
    let root = fresh_dir("exp-names");
    let a = root.join("a.ron");
    let b = root.join("b.ron");
    tiny_config(&a, "", 1, 10);
    tiny_config(&b, "", 1, 10);
    let exp = root.join("exp");
    let run = |cfgs: &[&Path]| {
        let mut args = vec!["experiment".to_string()];
        args.extend(cfgs.iter().map(|p| p.to_str().unwrap().to_string()));
        args.extend(["--runs", "1", "--quiet", "--out"].map(String::from));
        args.push(exp.to_str().unwrap().to_string());
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        mmevo(&args)
    };
    // Two configurations of one name, in one command.
    let (code, err) = run(&[&a, &b]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("both named `tiny`"), "{err}");
    // ... or one now, one added later to the same experiment.
    let (code, err) = run(&[&a]);
    assert_eq!(code, 0, "{err}");
    let (code, err) = run(&[&b]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("already holds a condition named `tiny`"),
        "{err}"
    );
    // A configuration whose file would name its runs' folder `report`.
    let r = root.join("report.ron");
    tiny_config(&r, "", 1, 10);
    let text = std::fs::read_to_string(&r).unwrap();
    std::fs::write(&r, text.replace("\"tiny\"", "\"other\"")).unwrap();
    let (code, err) = run(&[&r]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("`mmevo report DIR` writes"), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn paths_of_the_wrong_kind_say_what_they_are() {
    let dir = fresh_dir("path-kinds");
    let file = dir.join("afile");
    std::fs::write(&file, "x").unwrap();
    let cfg = dir.join("tiny.ron");
    tiny_config(&cfg, "", 1, 10);
    let (f, c) = (file.to_str().unwrap(), cfg.to_str().unwrap());
    let missing = dir.join("missing");
    for (args, needle) in [
        (vec!["run", c, "--out", f], "is a file, not a folder"),
        (
            vec!["experiment", c, "--runs", "1", "--out", f],
            "is a file, not a folder",
        ),
        (vec!["report", f], "is a file, not a folder"),
        (vec!["report", missing.to_str().unwrap()], "does not exist"),
        (
            vec!["run", c, "--generations", "40000000", "--out", "x"],
            "at most 10000000",
        ),
    ] {
        let (code, err) = mmevo(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    // A trace into a folder not made yet: the folder is made, as replay --out does.
    let trace = dir.join("new/deeper/t.json");
    let (code, err) = mmevo(&[
        "episode",
        "--random-network",
        "1",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(trace.is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_report_refuses_nan_means_and_parent_scores_that_do_not_fit_the_run() {
    let dir = fresh_dir("report-fit");
    let out = tiny_experiment(&dir, 2, 1);
    let run = out.join("tiny/seed-1");
    let (code, err) = mmevo(&["report", out.to_str().unwrap()]);
    assert_eq!(code, 0, "the untouched experiment reports: {err}");
    let gens = run.join("generations.csv");
    let scores = run.join("parents/scores.csv");
    let index = out.join("experiment.ron");
    type Edit = fn(&str) -> String;
    let nan_mean: Edit = |t| {
        let mut lines: Vec<String> = t.lines().map(String::from).collect();
        let mut cells: Vec<&str> = lines[2].split(',').collect();
        cells[3] = "NaN";
        lines[2] = cells.join(",");
        lines.join("\n") + "\n"
    };
    let permuted: Edit = |t| {
        t.replacen(
            "damage_dealt,damage_received",
            "damage_received,damage_dealt",
            1,
        )
    };
    let row_gone: Edit = |t| {
        let mut lines: Vec<&str> = t.lines().collect();
        lines.pop();
        lines.join("\n") + "\n"
    };
    let renumbered: Edit = |t| t.replacen("\n1,", "\n0,", 1);
    let header_only: Edit = |t| t.lines().next().unwrap().to_string() + "\n";
    let renamed: Edit = |t| t.replacen("name: \"tiny\"", "name: \"other\"", 1);
    for (path, edit, needle) in [
        (&gens, nan_mean, "`damage_dealt_mean` is NaN"),
        (&scores, permuted, "the header is"),
        (&scores, row_gone, "the run's population is 8"),
        (&scores, header_only, "has 0 parents"),
        (&scores, renumbered, "the rows number the parents"),
        (
            &index,
            renamed,
            "is named `other`, but its runs' config.ron name it `tiny`",
        ),
    ] {
        let text = std::fs::read_to_string(path).unwrap();
        let edited = edit(&text);
        assert_ne!(edited, text, "{needle}: the edit changed nothing");
        std::fs::write(path, &edited).unwrap();
        let (code, err) = mmevo(&["report", out.to_str().unwrap()]);
        assert_eq!(code, 2, "{needle}: {err}");
        assert!(
            err.contains(needle) && !err.contains("panicked"),
            "{needle}: {err}"
        );
        std::fs::write(path, text).unwrap();
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn condition_files_named_like_the_experiments_own_files_are_refused_before_anything_is_written() {
    let dir = fresh_dir("clash");
    for name in [".mmevo.lock.ron", "experiment.ron.ron", ".hidden.ron"] {
        let cfg = dir.join(name);
        tiny_config(&cfg, "", 1, 10);
        let out = dir.join("exp");
        let (code, err) = experiment(&cfg, "1", &out);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains("rename the file"), "{name}: {err}");
        assert!(!out.exists(), "{name}: nothing is written");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn numbers_out_of_range_name_what_was_written_and_what_is_allowed() {
    let dir = fresh_dir("ranges");
    let cfg = dir.join("tiny.ron");
    tiny_config(&cfg, "", 1, 10);
    let c = cfg.to_str().unwrap();
    let huge_evals = dir.join("evals.ron");
    std::fs::write(
        &huge_evals,
        std::fs::read_to_string(&cfg)
            .unwrap()
            .replace("evaluations: 1", "evaluations: 18446744073709551615"),
    )
    .unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["run", c, "--out", o, "--world-episodes", "257"],
            "257 is too large: at most 256",
        ),
        (
            vec!["run", c, "--out", o, "--seed", "18446744073709551616"],
            "is not a whole number from 0 to 18446744073709551615",
        ),
        (
            vec!["episode", "--random-network", "1", "--seed=-1"],
            "`-1` is not a whole number",
        ),
        (vec!["bench", "--steps", "0"], "0 is too small: at least 1"),
        (vec!["bench", "--steps", "99999999999"], "at most 1000000"),
        (
            vec!["run", huge_evals.to_str().unwrap(), "--out", o],
            "18446744073709551615 is out of range",
        ),
    ] {
        let (code, err) = mmevo(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn a_record_that_is_a_symbolic_link_loop_is_an_error_not_a_missing_file() {
    let dir = stopped_run("link-loop");
    let cp = dir.join("checkpoint.json");
    std::fs::remove_file(&cp).unwrap();
    std::os::unix::fs::symlink("checkpoint.json", &cp).unwrap();
    let (code, err) = resume(&dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("checkpoint.json: cannot read"), "{err}");
    assert!(!err.contains("missing"), "{err}");
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}
