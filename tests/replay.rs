//! Pictures of behaviour and genomes through the binary: `mmevo replay` to PNG, SVG, GIF and
//! HTML, `mmevo inspect` with and without `--dot`, and bad input to the experiment commands
//! (a clear message and exit code 2).

mod common;
use common::{mmevo, play_run, png_colours};

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// This test process's scratch folder, emptied once when first used: a folder left by an
/// earlier process of the same id must not hold runs already.
fn scratch() -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("mmevo-replay-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    })
    .clone()
}

/// A finished run of the configuration `text`, in the scratch folder `name`.
fn finished_run(name: &str, text: &str) -> PathBuf {
    let dir = scratch().join(name);
    let cfg = scratch().join(format!("{name}.ron"));
    std::fs::write(&cfg, text).unwrap();
    play_run(&cfg, &dir, &["--threads", "1"]);
    dir
}

/// A finished tiny run (made once per test process).
fn run_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        finished_run(
            "run",
            "(name: \"tiny\", seed: 2, generations: 2, population: 8, teams: homogeneous, selection: nsga2, levels: [0.0], battle: (steps: 120))",
        )
    })
}

fn replay(out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec![
        "replay",
        "--run",
        run_dir().to_str().unwrap(),
        "--level",
        "0.8",
        "--seed",
        "5",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    mmevo(&args)
}

#[test]
fn replay_draws_trajectories_as_png_and_svg() {
    let png = scratch().join("traj.png");
    let (code, out, err) = replay(&png, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("120 steps") || out.contains("end"), "{out}");
    let (w, h, colours) = png_colours(&png);
    assert_eq!((w, h), (1000, 900));
    assert!(colours > 20, "{colours} colours");
    let svg = scratch().join("traj.svg");
    let (code, _, err) = replay(&svg, &["--objective", "time_alive", "--task", "flight"]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("monster 3") && text.contains("prey"));
    // Any saved genome plays with --genome.
    let genome = run_dir().join("best_damage_received.ron");
    let svg = scratch().join("genome.svg");
    let (code, out, err) = mmevo(&[
        "replay",
        "--genome",
        genome.to_str().unwrap(),
        "--level",
        "0.4",
        "--out",
        svg.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("600 steps") || out.contains("end all_dead"),
        "{out}"
    );
}

#[test]
fn replay_animates_a_gif_frame_by_frame() {
    let gif_path = scratch().join("anim.gif");
    let (code, _, err) = replay(&gif_path, &[]);
    assert_eq!(code, 0, "{err}");
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts
        .read_info(std::fs::File::open(&gif_path).unwrap())
        .unwrap();
    let mut frames = 0;
    let mut distinct = std::collections::HashSet::new();
    while let Some(f) = d.read_next_frame().unwrap() {
        frames += 1;
        distinct.insert(f.buffer.to_vec());
    }
    // 121 frames of trace (0..=120 when the episode runs to the end), all drawn.
    assert!(frames >= 2, "{frames} frames");
    assert!(distinct.len() > frames / 2, "frames do not change");
}

#[test]
fn replay_writes_one_self_contained_html_page() {
    let page = scratch().join("ep.html");
    let (code, _, err) = replay(&page, &[]);
    assert_eq!(code, 0, "{err}");
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.contains("id=\"trace-data\"") && html.contains("\"frames\""));
    assert!(html.contains("window.mmevoDone"));
    assert!(!html.contains("http://") && !html.contains("https://"));
    // The embedded JSON is the trace: it parses back.
    let start = html.find("id=\"trace-data\">").unwrap() + "id=\"trace-data\">".len();
    let end = start + html[start..].find("</script>").unwrap();
    let trace: mmevo::world::Trace = serde_json::from_str(&html[start..end]).unwrap();
    assert_eq!(trace.frames.len() as u32, trace.steps_run + 1);
}

#[test]
fn replay_refuses_bad_input_with_exit_2() {
    let out = scratch().join("x.txt");
    let (code, _, err) = replay(&out, &[]);
    assert_eq!(code, 2);
    assert!(err.contains(".html, .png, .svg or .gif"), "{err}");
    let (code, _, err) = replay(&scratch().join("x.png"), &["--objective", "nope"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--objective nope") && err.contains("damage_dealt"),
        "{err}"
    );
    let (code, _, err) = mmevo(&[
        "replay",
        "--run",
        scratch().join("no-such-run").to_str().unwrap(),
        "--out",
        "x.png",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("not a run folder"), "{err}");
    let (code, _, err) = replay(&scratch().join("y.png"), &["--level", "1.5"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn inspect_summarises_and_draws_the_network() {
    let g = run_dir().join("best_damage_dealt.ron");
    let (code, out, err) = mmevo(&["inspect", g.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("nodes") && out.contains("38 inputs"), "{out}");
    assert!(
        out.contains("enabled") && out.contains("recurrent"),
        "{out}"
    );
    assert!(out.contains("modes  1"), "{out}");
    let (code, dot, err) = mmevo(&["inspect", g.to_str().unwrap(), "--dot", "--all-inputs"]);
    assert_eq!(code, 0, "{err}");
    assert!(dot.starts_with("digraph genome {"), "{dot}");
    assert!(dot.contains("angle to opponent"), "{dot}");
    assert!(dot.contains("bat ray -pi/4"), "{dot}");
    assert!(
        dot.contains("mode 0 turn") && dot.contains("mode 0 thrust"),
        "{dot}"
    );
    assert!(dot.trim_end().ends_with('}'));
    let (code, _, err) = mmevo(&["inspect", "no-such-genome.ron"]);
    assert_eq!(code, 2);
    assert!(err.contains("no-such-genome.ron"), "{err}");
}

#[test]
fn experiment_and_report_refuse_bad_input_with_exit_2() {
    let dir = scratch().join("bad-exp");
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::create_dir_all(dir.join("b")).unwrap();
    let good = "(name: \"x\", seed: 1, generations: 1, population: 8, teams: homogeneous, selection: nsga2, levels: [0.0], battle: (steps: 30))";
    std::fs::write(dir.join("a/same.ron"), good).unwrap();
    std::fs::write(dir.join("b/same.ron"), good).unwrap();
    std::fs::write(dir.join("broken.ron"), "(name: 3)").unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let (code, _, err) = mmevo(&[
        "experiment",
        dir.join("a/same.ron").to_str().unwrap(),
        "--runs",
        "0",
        "--out",
        o,
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--runs"), "{err}");
    let (code, _, err) = mmevo(&[
        "experiment",
        dir.join("a/same.ron").to_str().unwrap(),
        dir.join("b/same.ron").to_str().unwrap(),
        "--runs",
        "1",
        "--out",
        o,
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("same file name `same`"), "{err}");
    let (code, _, err) = mmevo(&[
        "experiment",
        dir.join("broken.ron").to_str().unwrap(),
        "--runs",
        "1",
        "--out",
        o,
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("broken.ron"), "{err}");
    let (code, _, err) = mmevo(&["experiment", "missing.ron", "--runs", "1", "--out", o]);
    assert_eq!(code, 2);
    assert!(err.contains("missing.ron"), "{err}");
    let (code, _, err) = mmevo(&["report", dir.join("nothing-here").to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("does not exist"), "{err}");
    let (code, _, err) = mmevo(&["report", dir.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("no runs found"), "{err}");
}

#[test]
fn replay_of_a_run_plays_the_task_of_the_chosen_objective_unless_told() {
    let dir = finished_run(
        "flight-run",
        "(name: \"tiny-flight\", seed: 2, generations: 1, population: 8, teams: homogeneous, selection: nsga2, tasks: [flight], levels: [0.0], battle: (steps: 60))",
    );
    let out = scratch().join("flight.png");
    let play = |extra: &[&str]| {
        let mut args = vec![
            "replay",
            "--run",
            dir.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        mmevo(&args)
    };
    let (code, text, err) = play(&[]);
    assert_eq!(code, 0, "{err}");
    assert!(text.contains("a flight episode"), "{text}");
    // Asked for, the other task is played.
    let (code, text, err) = play(&["--task", "fight"]);
    assert_eq!(code, 0, "{err}");
    assert!(text.contains("a fight episode"), "{text}");
}

#[test]
fn the_html_player_refuses_episodes_too_long_for_a_page() {
    let dir = finished_run(
        "long-run",
        "(name: \"tiny-long\", seed: 2, generations: 1, population: 4, evaluations: 1, teams: homogeneous, selection: nsga2, levels: [0.0], battle: (steps: 25000, goals: (time_alive: 1.0)))",
    );
    let page = scratch().join("long.html");
    let (code, _, err) = mmevo(&[
        "replay",
        "--run",
        dir.to_str().unwrap(),
        "--out",
        page.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("battle.steps") && err.contains(".png"),
        "{err}"
    );
    assert!(!page.exists());
}
