//! The binary as users meet it: bad input gives a clear message and exit code 2, never a panic.

mod common;
use common::{mmevo, play_run};

use std::path::PathBuf;

fn write(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mmevo-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A valid network: 38 inputs, two outputs fed by the bias.
fn net(extra_link: &str, inputs: usize) -> String {
    let mut nodes: Vec<String> = (0..inputs)
        .map(|i| format!("(id: {i}, kind: input)"))
        .collect();
    nodes.push("(id: 100, kind: output)".into());
    nodes.push("(id: 101, kind: output)".into());
    format!(
        "(nodes: [{}], links: [(source: 0, target: 100, weight: 0.5), (source: 2, target: 101, weight: 1.0){extra_link}], modes: [(turn: 100, thrust: 101)])",
        nodes.join(", ")
    )
}

/// `episode --path reference` plays the plain scalar episode of `rules::reference`; the batched
/// world on every vector path prints the same lines and writes the same trace, byte for byte.
#[test]
fn episode_on_the_reference_path_is_the_worlds_episode() {
    let dir = std::env::temp_dir().join(format!("mmevo-cli-paths-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (task, level, seed) in [("fight", "0.8", "3"), ("flight", "1", "11")] {
        let play = |path: Option<&str>| {
            let trace = dir.join(format!("{task}-{}.json", path.unwrap_or("default")));
            let t = trace.to_str().unwrap().to_string();
            let mut args = vec![
                "episode",
                "--random-network",
                "5",
                "--task",
                task,
                "--level",
                level,
                "--seed",
                seed,
                "--trace",
                &t,
            ];
            if let Some(p) = path {
                args.extend(["--path", p]);
            }
            let (code, out, err) = mmevo(&args);
            assert_eq!(code, 0, "{path:?}: {err}");
            // The last line names the trace file, which differs by path.
            let shown: Vec<&str> = out.lines().filter(|l| !l.starts_with("trace:")).collect();
            (shown.join("\n"), std::fs::read(&trace).unwrap())
        };
        let reference = play(Some("reference"));
        assert!(reference.0.contains("damage_dealt"), "{}", reference.0);
        for path in [None, Some("baseline")] {
            let world = play(path);
            assert_eq!(world.0, reference.0, "{task}, {path:?}");
            assert!(world.1 == reference.1, "{task}, {path:?}: traces differ");
        }
    }
    let (code, _, err) = mmevo(&["episode", "--random-network", "1", "--path", "scalar"]);
    assert_eq!(code, 2);
    assert!(err.contains("--path") && err.contains("reference"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn episode_plays_a_network_file_and_writes_a_trace() {
    let p = write("ok.ron", &net("", 38));
    let trace = p.with_extension("json");
    let (code, out, err) = mmevo(&[
        "episode",
        "--network",
        p.to_str().unwrap(),
        "--task",
        "fight",
        "--level",
        "0.9",
        "--seed",
        "7",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("damage_dealt"), "{out}");
    let t: serde_json::Value = serde_json::from_slice(&std::fs::read(&trace).unwrap()).unwrap();
    for k in [
        "task",
        "level_speed",
        "seed",
        "steps_run",
        "end",
        "frames",
        "objectives",
    ] {
        assert!(t.get(k).is_some(), "trace lacks {k}");
    }
    let frames = t["frames"].as_array().unwrap();
    assert_eq!(frames.len() as u64, t["steps_run"].as_u64().unwrap() + 1);
    assert_eq!(
        frames[0]["monsters"][0]["inputs"].as_array().unwrap().len(),
        38
    );
}

#[test]
fn bad_network_files_name_the_field_and_exit_2() {
    let cases = [
        (
            net(", (source: 0, target: 999, weight: 1.0)", 38),
            "links[2].target",
        ),
        (net("", 37), "input nodes"),
        (
            net(", (source: 0, target: 100, weight: 1e30)", 38),
            "links[2].weight",
        ),
        (
            net("", 38).replace("weight: 0.5", "weight: \"heavy\""),
            "weight",
        ),
        (
            net("", 38).replace(
                "(turn: 100, thrust: 101)",
                "(turn: 100, thrust: 101, colour: 3)",
            ),
            "colour",
        ),
        ("(nodes: [".to_string(), "bad5.ron:1:"),
        (String::new(), "bad6.ron:1:1"),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let p = write(&format!("bad{i}.ron"), text);
        let (code, _, err) = mmevo(&["episode", "--network", p.to_str().unwrap()]);
        assert_eq!(code, 2, "case {i}: {err}");
        assert!(
            err.contains("error:") && !err.contains("panicked"),
            "case {i}: {err}"
        );
        if *needle != "ok.ron" {
            assert!(
                err.contains(needle),
                "case {i}: expected `{needle}` in {err}"
            );
        }
    }
}

#[test]
fn bad_task_options_and_files_exit_2() {
    let (code, _, err) = mmevo(&["episode", "--random-network", "1", "--level", "1.5"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("level_speed") || err.contains("level"),
        "{err}"
    );
    let (code, _, err) = mmevo(&["episode", "--random-network", "1", "--task", "dance"]);
    assert_eq!(code, 2, "{err}");
    let cfg = write("task.ron", "(radius: -10.0)");
    let (code, _, err) = mmevo(&[
        "episode",
        "--random-network",
        "1",
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("radius"), "{err}");
    let cfg = write("task2.ron", "(monster_speed: \"fast\")");
    let (code, _, err) = mmevo(&[
        "episode",
        "--random-network",
        "1",
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("task2.ron:1:"), "{err}");
    let (code, _, err) = mmevo(&["episode", "--network", "/nonexistent/net.ron"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent/net.ron"), "{err}");
}

#[test]
fn bench_prints_the_json_fields() {
    let (code, out, err) = mmevo(&[
        "bench",
        "--episodes",
        "20",
        "--steps",
        "50",
        "--json",
        "--threads",
        "2",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    for k in [
        "episodes",
        "steps",
        "monster_steps",
        "seconds",
        "monster_steps_per_s",
        "threads",
    ] {
        assert!(v.get(k).is_some(), "bench json lacks {k}: {out}");
    }
    assert_eq!(v["episodes"], 20);
    assert_eq!(v["steps"], 50);
}

#[test]
fn bench_refuses_zero_episodes_or_worlds_naming_the_flag() {
    for (flag, args) in [
        ("--episodes", vec!["bench", "--episodes", "0"]),
        (
            "--world-episodes",
            vec!["bench", "--episodes", "10", "--world-episodes", "0"],
        ),
        (
            "--repeat",
            vec!["bench", "--episodes", "10", "--repeat", "0"],
        ),
    ] {
        let (code, _, err) = mmevo(&args);
        assert_eq!(code, 2, "{flag}: {err}");
        assert!(err.contains(flag) && err.contains("at least 1"), "{err}");
    }
    // Any world size plays the same episodes: the monster-steps agree.
    let steps = |w: &str| {
        let (code, out, err) = mmevo(&[
            "bench",
            "--episodes",
            "30",
            "--steps",
            "80",
            "--json",
            "--world-episodes",
            w,
        ]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        v["monster_steps"].as_u64().unwrap()
    };
    assert_eq!(steps("1"), steps("64"));
}

#[test]
fn bench_runs_on_each_vector_path_with_the_same_monster_steps_and_refuses_unknown_ones() {
    let run = |extra: &[&str]| {
        let mut args = vec!["bench", "--episodes", "24", "--steps", "60", "--json"];
        args.extend_from_slice(extra);
        let (code, out, err) = mmevo(&args);
        assert_eq!(code, 0, "{extra:?}: {err}");
        serde_json::from_str::<serde_json::Value>(out.trim()).unwrap()
    };
    let widest = run(&[]);
    let baseline = run(&["--path", "baseline", "--repeat", "3"]);
    assert_eq!(baseline["path"], "baseline");
    assert_eq!(baseline["monster_steps"], widest["monster_steps"]);
    assert_eq!(
        baseline["runs_monster_steps_per_s"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    let (code, _, err) = mmevo(&["bench", "--episodes", "4", "--path", "avx1024"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--path") && err.contains("allowed: baseline, avx2, avx512"),
        "{err}"
    );
}

#[test]
fn likely_mistakes_in_a_valid_configuration_are_warned_about_and_shipped_ones_have_none() {
    use mmevo::config::RunConfig;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut files = vec![root.join("quickstart.ron")];
    for e in std::fs::read_dir(root.join("seed")).unwrap() {
        files.push(e.unwrap().path());
    }
    for f in &files {
        let cfg = RunConfig::load(f).unwrap();
        assert!(
            cfg.warnings().is_empty(),
            "{}: {:?}",
            f.display(),
            cfg.warnings()
        );
    }
    let p = write(
        "warn.ron",
        "(teams: homogeneous, selection: z_scores(weights: [0.0, 0.0, 0.0]), credit: own, \
         levels: [0.5, 0.5], battle: (steps: 30, goals: (damage_received: 5.0)))",
    );
    let w = RunConfig::load(&p).unwrap().warnings().join("\n");
    for needle in [
        "battle.goals.time_alive",
        "battle.goals.damage_received",
        "levels[1]",
        "selection.weights",
        "credit is own",
    ] {
        assert!(w.contains(needle), "`{needle}` in: {w}");
    }
    // The run prints them and goes on as configured.
    let out = std::env::temp_dir().join(format!("mmevo-cli-warn-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let err = play_run(&p, &out, &["--generations", "0"]);
    assert!(
        err.contains("warning:") && err.contains("levels[1]"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_network_description_and_a_genome_given_for_each_other_say_which_they_are() {
    let desc = write("desc.ron", &net("", 38));
    let (code, _, err) = mmevo(&["inspect", desc.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is a network description"), "{err}");
    let (code, _, err) = mmevo(&["episode", "--genome", desc.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is a network description"), "{err}");
    // A genome, as a run saves it, given as a network description.
    let dir = std::env::temp_dir().join(format!("mmevo-cli-genome-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let cfg = write(
        "tiny-run.ron",
        "(name: \"t\", seed: 1, generations: 0, population: 4, teams: homogeneous, \
         evaluations: 1, selection: nsga2, levels: [0.0], battle: (steps: 5))",
    );
    play_run(&cfg, &dir, &[]);
    let genome = dir.join("best_damage_dealt.ron");
    let (code, _, err) = mmevo(&["episode", "--network", genome.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("is a genome, not a network description"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_command_without_its_network_or_source_names_every_choice() {
    let (code, _, err) = mmevo(&["episode"]);
    assert_eq!(code, 2, "{err}");
    for flag in ["--network", "--genome", "--random-network"] {
        assert!(err.contains(flag), "{flag}: {err}");
    }
    let (code, _, err) = mmevo(&["replay", "--out", "x.html"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--genome") && err.contains("--run"), "{err}");
    let (code, _, err) = mmevo(&["pareto", "-"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("standard input is not supported"), "{err}");
}

#[test]
fn a_run_name_with_control_characters_is_printed_escaped() {
    let cfg = write(
        "escape-name.ron",
        "(name: \"a\\u{1b}[31mred\\nline2\", seed: 1, generations: 1, population: 8, \
         teams: homogeneous, evaluations: 1, selection: nsga2, tasks: [fight], \
         levels: [0.0], battle: (steps: 20))",
    );
    let out = common::tmp("escape-name");
    let (code, stdout, err) = mmevo(&[
        "run",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!stdout.contains('\u{1b}'), "{stdout:?}");
    assert!(stdout.contains("a\\u{1b}[31mred\\nline2:"), "{stdout:?}");
    let _ = std::fs::remove_dir_all(&out);
}
