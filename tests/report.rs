//! Experiments and reports: the statistics on hand-computed tables, the level-beaten curves and
//! median tests on hand-made run folders, and a report built from a tiny real experiment (which
//! also checks that rerunning an experiment skips finished runs and resumes stopped ones).

mod common;
use common::png_colours;

use mmevo::config::RunConfig;
use mmevo::experiment::{Experiment, ExperimentOptions, RunStatus, run_experiment};
use mmevo::report::{self, RunSummary, analyse, generations_at_levels, pair_tests};
use mmevo::run::{RunOptions, start};
use mmevo::stats::{self, Table2x2, chi2_sf_1dof, effect_size, median_test};
use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mmevo-report-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

// ---------------------------------------------------------------------------------------------
// Statistics

#[test]
fn chi_squared_p_matches_published_critical_values() {
    // Upper-tail critical values of chi-squared with 1 degree of freedom.
    assert!(close(chi2_sf_1dof(3.841), 0.05, 5e-5));
    assert!(close(chi2_sf_1dof(6.635), 0.01, 5e-6));
    assert!(close(chi2_sf_1dof(10.828), 0.001, 5e-7));
    assert!(close(chi2_sf_1dof(2.706), 0.10, 5e-5));
    assert_eq!(chi2_sf_1dof(0.0), 1.0);
}

#[test]
fn pearson_chi_squared_phi_and_effect_on_hand_computed_tables() {
    // [[10, 5], [3, 12]]: n = 30, ad - bc = 105, margins 15, 15, 13, 17:
    // chi^2 = 30 * 105^2 / (15 * 15 * 13 * 17) = 330750 / 49725 = 6.651583...
    let t = Table2x2 {
        cells: [[10, 5], [3, 12]],
    };
    let c = stats::chi_squared(t).unwrap();
    assert_eq!(c.n, 30);
    assert!(close(c.chi2, 330750.0 / 49725.0, 1e-12));
    assert!(close(c.p, 0.009906773011363754, 1e-12));
    assert!(close(c.phi, 0.4708709557974187, 1e-12));
    assert_eq!(c.effect, "medium");
    // A table with an empty column has no statistic.
    let t = Table2x2 {
        cells: [[0, 5], [0, 7]],
    };
    assert!(stats::chi_squared(t).is_err());
    assert_eq!(effect_size(0.29), "small");
    assert_eq!(effect_size(0.3), "medium");
    assert_eq!(effect_size(0.49), "medium");
    assert_eq!(effect_size(0.5), "large");
}

#[test]
fn median_test_counts_never_above_and_equal_as_not_above() {
    let inf = f64::INFINITY;
    // Pooled: 1, 2, 3, 3, 3, 8 -> median 3; a value equal to 3 is not above.
    let m = median_test(&[1.0, 3.0, inf], &[2.0, 3.0, 3.0]);
    assert_eq!(m.median, 3.0);
    assert_eq!(m.table.cells, [[1, 2], [0, 3]]);
    let c = m.test.unwrap();
    // [[1, 2], [0, 3]]: chi^2 = 6 * (3 - 0)^2 / (3 * 3 * 1 * 5) = 1.2.
    assert!(close(c.chi2, 1.2, 1e-12));
    // More than half never: could not calculate.
    let m = median_test(&[inf, inf, 5.0], &[inf, 4.0, inf]);
    assert!(m.test.unwrap_err().starts_with("could not calculate"));
}

#[test]
fn median_test_with_exactly_half_never_beaten_is_calculated() {
    // experiments.md: "could not calculate" when *more than* half never beat the level. With
    // exactly half, the runs that beat it are below the median and the others above.
    let inf = f64::INFINITY;
    let m = median_test(&[inf, inf, inf, 1.0], &[inf, 2.0, 3.0, 4.0]);
    assert_eq!(m.table.cells, [[3, 1], [1, 3]]);
    let c = m.test.unwrap();
    // [[3, 1], [1, 3]]: chi^2 = 8 * (9 - 1)^2 / (4 * 4 * 4 * 4) = 2.
    assert!(close(c.chi2, 2.0, 1e-12));
    assert_eq!(c.n, 8);
    // The same split between the conditions gives no difference, and is calculated too.
    let m = median_test(&[inf, 1.0], &[inf, 2.0]);
    assert_eq!(m.table.cells, [[1, 1], [1, 1]]);
    assert!(close(m.test.unwrap().chi2, 0.0, 1e-12));
}

// ---------------------------------------------------------------------------------------------
// Hand-made run folders

/// Writes a minimal finished run: config.ron, summary.json, generations.csv, parents/scores.csv.
fn fake_run(root: &Path, folder: &str, name: &str, seed: u64, beaten: &[Option<u32>], cap: u32) {
    let dir = root.join(folder).join(format!("seed-{seed}"));
    std::fs::create_dir_all(dir.join("parents")).unwrap();
    std::fs::write(
        dir.join("config.ron"),
        format!(
            "(name: \"{name}\", seed: {seed}, generations: {cap}, population: 8, teams: homogeneous, selection: nsga2, levels: [0.0, 0.4, 0.8])"
        ),
    )
    .unwrap();
    let success = beaten.iter().all(|b| b.is_some());
    let run = if success {
        beaten.last().unwrap().unwrap()
    } else {
        cap
    };
    let levels: Vec<serde_json::Value> = [0.0, 0.4, 0.8]
        .iter()
        .zip(beaten)
        .map(|(s, b)| serde_json::json!({"speed": s, "beaten_at": b}))
        .collect();
    std::fs::write(
        dir.join("summary.json"),
        serde_json::json!({"success": success, "generations_run": run, "levels": levels})
            .to_string(),
    )
    .unwrap();
    let mut csv = String::from(
        "generation,level,level_speed,damage_dealt_mean,damage_received_mean,time_alive_mean\n",
    );
    for g in 0..=run {
        // The level after the last one beaten before generation `g`.
        let level = beaten
            .iter()
            .filter(|b| b.is_some_and(|b| b < g))
            .count()
            .min(2);
        let speed = [0.0, 0.4, 0.8][level];
        csv.push_str(&format!(
            "{g},{level},{speed},{},{},{}\n",
            g as f64 + seed as f64,
            -(g as f64),
            10.0 * g as f64
        ));
    }
    std::fs::write(dir.join("generations.csv"), csv).unwrap();
    // One row per parent: the population of 8.
    let mut scores = format!(
        "parent,damage_dealt,damage_received,time_alive\n0,{seed},-10,300\n1,5,-{seed},400\n"
    );
    for p in 2..8 {
        scores.push_str(&format!("{p},{},-{},{}\n", p % 3, p + 10, 100 + p));
    }
    std::fs::write(dir.join("parents/scores.csv"), scores).unwrap();
}

/// Condition A beats level 0 early, condition B late or never (see the expected tables below).
fn hand_made(root: &Path) {
    let n = None;
    let a: [[Option<u32>; 3]; 6] = [
        [Some(10), Some(40), Some(100)],
        [Some(12), Some(45), n],
        [Some(14), Some(50), n],
        [Some(16), Some(55), n],
        [Some(18), Some(60), n],
        [Some(20), n, n],
    ];
    let b: [[Option<u32>; 3]; 6] = [
        [Some(30), Some(70), n],
        [Some(32), Some(80), n],
        [Some(34), Some(90), n],
        [n, n, n],
        [n, n, n],
        [Some(40), n, n],
    ];
    for (k, r) in a.iter().enumerate() {
        fake_run(root, "a", "A", k as u64 + 1, r, 200);
    }
    for (k, r) in b.iter().enumerate() {
        fake_run(root, "b", "B", k as u64 + 1, r, 200);
    }
}

#[test]
fn level_beaten_curves_and_generations_per_level_from_run_folders() {
    let root = scratch("curves");
    hand_made(&root);
    // No experiment.ron: the conditions are found by looking.
    let an = analyse(&root).unwrap();
    assert_eq!(an.conditions.len(), 2);
    let a = &an.conditions[0];
    assert_eq!((a.name.as_str(), a.runs.len(), a.successes()), ("A", 6, 1));
    let curve = a.beaten_curve(0, 200);
    assert_eq!(curve.len(), 201);
    assert_eq!(
        (curve[9], curve[10], curve[13], curve[20], curve[200]),
        (0, 1, 2, 6, 6)
    );
    let b = &an.conditions[1];
    let curve = b.beaten_curve(0, 200);
    assert_eq!((curve[29], curve[30], curve[40], curve[200]), (0, 1, 4, 4));
    assert_eq!(b.beaten_curve(2, 200)[200], 0);
    // Generations at each level: a success ends at its last level; a run that did not finish
    // spends the rest of the cap at the level it did not beat.
    let s = |beaten: Vec<Option<u32>>, run| RunSummary {
        success: beaten.iter().all(|b| b.is_some()),
        generations_run: run,
        beaten_at: beaten,
        fresh: None,
    };
    assert_eq!(
        generations_at_levels(&s(vec![Some(10), Some(40), Some(100)], 100)),
        vec![10, 30, 60]
    );
    assert_eq!(
        generations_at_levels(&s(vec![Some(12), Some(45), None], 200)),
        vec![12, 33, 155]
    );
    assert_eq!(
        generations_at_levels(&s(vec![None, None, None], 200)),
        vec![200, 0, 0]
    );
    // Objective means: condition A's damage dealt mean at generation 0 is the mean of the seeds.
    let m = a.objective_means(0);
    assert_eq!(m[0], (0, 3.5, 6));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn median_tests_of_hand_made_run_folders() {
    let root = scratch("median");
    hand_made(&root);
    let an = analyse(&root).unwrap();
    let t = pair_tests(&an, 0, 1);
    assert_eq!(t.levels.len(), 3);
    // Level 0: pooled 10..20, 30, 32, 34, 40, never, never: median (20 + 30) / 2 = 25; every A
    // run is below, every B run above: chi^2(1, 12) = 12, p = erfc(sqrt(6)), phi = 1.
    let l0 = &t.levels[0];
    assert_eq!(l0.median, 25.0);
    assert_eq!(l0.table.cells, [[0, 6], [6, 0]]);
    let c = l0.test.as_ref().unwrap();
    assert!(close(c.chi2, 12.0, 1e-12));
    assert!(close(c.p, 0.0005320055051392503, 1e-12));
    assert!(close(c.phi, 1.0, 1e-12));
    assert_eq!(c.effect, "large");
    // Level 1: pooled 40, 45, 50, 55, 60, 70, 80, 90 and 4 never: median 75.
    let l1 = &t.levels[1];
    assert_eq!(l1.median, 75.0);
    assert_eq!(l1.table.cells, [[1, 5], [5, 1]]);
    let c = l1.test.as_ref().unwrap();
    assert!(close(c.chi2, 16.0 / 3.0, 1e-12));
    assert!(close(c.p, 0.020921335337794028, 1e-12));
    assert!(close(c.phi, 2.0 / 3.0, 1e-12));
    // Level 2: 11 of 12 never beat it.
    assert!(
        t.levels[2]
            .test
            .as_ref()
            .unwrap_err()
            .contains("could not calculate")
    );
    // End: finished 1 of 6 vs 0 of 6: chi^2 = 12 * 36 / (6 * 6 * 1 * 11).
    assert_eq!(t.end.table.cells, [[1, 5], [0, 6]]);
    let c = t.end.test.as_ref().unwrap();
    assert!(close(c.chi2, 12.0 / 11.0, 1e-12));
    assert!(close(c.p, 0.29626987148428635, 1e-12));
    assert_eq!(c.effect, "medium");
    // The Markdown table says the same.
    let md = report::markdown(&an);
    assert!(
        md.contains(
            "| speed 0 | 25 | 0 / 6 | 6 / 0 | chi^2(1, 12) = 12.000 | 0.0005 | 1.000 | large |"
        ),
        "{md}"
    );
    assert!(md.contains("| speed 0.8 |"), "{md}");
    assert!(
        md.contains("could not calculate: 11 of 12 runs never beat the level"),
        "{md}"
    );
    assert!(md.contains("| End | | finished 1 / not 5 | finished 0 / not 6 | chi^2(1, 12) = 1.091 | 0.2963 | 0.302 | medium |"), "{md}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn report_refuses_a_folder_without_runs() {
    let root = scratch("empty");
    let err = analyse(&root).unwrap_err();
    assert!(err.0.contains("no runs found"), "{err}");
    let err = analyse(&root.join("missing")).unwrap_err();
    assert!(err.0.contains("does not exist"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// A tiny real experiment

fn tiny_config(dir: &Path, stem: &str, name: &str, teams: &str, selection: &str) -> PathBuf {
    let p = dir.join(format!("{stem}.ron"));
    std::fs::write(
        &p,
        format!(
            "(name: \"{name}\", seed: 1, generations: 3, population: 8, teams: {teams}, selection: {selection}, levels: [0.0, 0.4], battle: (steps: 60))"
        ),
    )
    .unwrap();
    p
}

#[test]
fn a_report_builds_from_a_tiny_real_experiment_and_reruns_skip_and_resume() {
    let root = scratch("tiny");
    let cfgs = vec![
        tiny_config(
            &root,
            "homo-z",
            "Homo Z",
            "homogeneous",
            "z_scores(weights: [2.0, 1.0, 0.5])",
        ),
        tiny_config(
            &root,
            "hetero-nsga2",
            "Hetero NSGA2",
            "heterogeneous",
            "nsga2",
        ),
    ];
    let exp = root.join("exp");
    // One run is stopped after its first generation before the experiment starts: the
    // experiment must resume it, and it must end exactly as an uninterrupted run does.
    let mut stopped = RunConfig::load(&cfgs[1]).unwrap();
    stopped.seed = 2;
    let stopped_dir = exp.join("hetero-nsga2/seed-2");
    let o = start(
        &stopped,
        &stopped_dir,
        &RunOptions {
            parallel: false,
            progress: false,
            stop_after: Some(1),
            ..RunOptions::default()
        },
    )
    .unwrap();
    assert!(!o.finished);
    let opts = ExperimentOptions {
        runs: 2,
        jobs: 2,
        generations: None,
        progress: false,
        index: None,
    };
    let out = run_experiment(&cfgs, &exp, &opts).unwrap();
    assert_eq!(out.runs.len(), 4);
    let status = |c: usize, seed: u64| {
        out.runs
            .iter()
            .find(|r| r.condition == c && r.seed == seed)
            .unwrap()
            .status
            .clone()
    };
    assert_eq!(status(0, 1), RunStatus::Started);
    assert_eq!(status(1, 2), RunStatus::Resumed);
    for r in &out.runs {
        assert!(r.dir.join("summary.json").exists(), "{}", r.dir.display());
        assert_eq!(r.generations, Some(3));
    }
    // The resumed run equals an uninterrupted one.
    let fresh = root.join("fresh");
    start(&stopped, &fresh, &RunOptions::default()).unwrap();
    assert_eq!(
        std::fs::read_to_string(fresh.join("generations.csv")).unwrap(),
        std::fs::read_to_string(stopped_dir.join("generations.csv")).unwrap()
    );
    // experiment.ron lists the conditions and runs.
    let index = Experiment::load(&exp).unwrap();
    assert_eq!(index.conditions.len(), 2);
    assert_eq!(index.conditions[0].folder, "homo-z");
    assert_eq!(index.conditions[0].name, "Homo Z");
    assert_eq!(
        index.conditions[1].runs,
        vec!["hetero-nsga2/seed-1", "hetero-nsga2/seed-2"]
    );
    // Rerunning skips every finished run.
    let again = run_experiment(&cfgs, &exp, &opts).unwrap();
    assert!(again.runs.iter().all(|r| r.status == RunStatus::Skipped));
    // A different generation cap on the same folder is refused, naming the folder.
    let err = run_experiment(
        &cfgs,
        &exp,
        &ExperimentOptions {
            generations: Some(5),
            ..opts.clone()
        },
    )
    .unwrap_err();
    assert!(
        err.0.contains("seed-1") && err.0.contains("generation cap"),
        "{err}"
    );

    // The report, through the binary.
    let run = Command::new(env!("CARGO_BIN_EXE_mmevo"))
        .args(["report", exp.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let rep = exp.join("report");
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    assert!(md.contains("## Success counts"), "{md}");
    assert!(md.contains("| Homo Z | homo-z | 2 |"), "{md}");
    assert!(md.contains("### Homo Z vs Hetero NSGA2"), "{md}");
    assert!(md.contains("| End |"), "{md}");
    for name in ["beaten", "speeds", "objectives", "pareto"] {
        assert!(
            md.contains(&format!("]({name}.png)")),
            "{name} not embedded"
        );
        let svg = std::fs::read_to_string(rep.join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("<text"),
            "{name}.svg"
        );
        let (w, h, colours) = png_colours(&rep.join(format!("{name}.png")));
        assert!(w >= 600 && h >= 300, "{name}.png is {w}x{h}");
        // Lines, text (anti-aliased glyphs) and fills: far more than a blank or one-colour image.
        assert!(colours > 20, "{name}.png has {colours} colours");
    }
    // The behaviour census: its table with a row for each condition that has runs, its JSON,
    // and a picture for every behaviour it says it saw.
    assert!(md.contains("## Behaviours"), "{md}");
    assert!(md.contains("| Homo Z | "), "{md}");
    let census: serde_json::Value =
        serde_json::from_slice(&std::fs::read(rep.join("behaviours.json")).unwrap()).unwrap();
    assert_eq!(census["episodes_per_run"], 20);
    for b in mmevo::behaviours::Behaviour::ALL {
        let picture = rep.join(format!("behaviour-{}.png", b.name()));
        assert_eq!(
            md.contains(&format!("](behaviour-{}.png)", b.name())),
            picture.exists(),
            "{b:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn experiment_index_keeps_conditions_run_by_earlier_commands() {
    let root = scratch("merge");
    let a = tiny_config(&root, "a", "A", "homogeneous", "nsga2");
    let b = tiny_config(&root, "b", "B", "homogeneous", "nsga2");
    let exp = root.join("exp");
    let opts = ExperimentOptions {
        runs: 1,
        jobs: 1,
        generations: Some(1),
        progress: false,
        index: None,
    };
    run_experiment(std::slice::from_ref(&a), &exp, &opts).unwrap();
    run_experiment(
        std::slice::from_ref(&b),
        &exp,
        &ExperimentOptions {
            runs: 2,
            ..opts.clone()
        },
    )
    .unwrap();
    let index = Experiment::load(&exp).unwrap();
    let folders: Vec<&str> = index.conditions.iter().map(|c| c.folder.as_str()).collect();
    assert_eq!(folders, ["a", "b"]);
    assert_eq!(index.conditions[1].runs, ["b/seed-1", "b/seed-2"]);
    let an = analyse(&exp).unwrap();
    assert_eq!(an.conditions[0].ended().len(), 1);
    assert_eq!(an.conditions[1].ended().len(), 2);
    let _ = std::fs::remove_dir_all(&root);
}

// ---------------------------------------------------------------------------------------------
// Run files that do not fit together

/// One hand-made ended run (cap 200, levels 0, 0.4, 0.8) with `edit` applied to its folder:
/// what `analyse` says. `Ok` is the report's condition count.
fn analyse_edited(name: &str, beaten: &[Option<u32>], edit: impl FnOnce(&Path)) -> String {
    let root = scratch(name);
    fake_run(&root, "c", "C", 1, beaten, 200);
    edit(&root.join("c/seed-1"));
    let out = match analyse(&root) {
        Ok(an) => format!("Ok({})", an.conditions.len()),
        Err(e) => e.0,
    };
    let _ = std::fs::remove_dir_all(&root);
    out
}

/// Writes `summary.json` with these fields.
fn summary(dir: &Path, success: bool, run: u32, beaten: [Option<u32>; 3]) {
    let levels: Vec<serde_json::Value> = beaten
        .iter()
        .map(|b| serde_json::json!({"beaten_at": b}))
        .collect();
    std::fs::write(
        dir.join("summary.json"),
        serde_json::json!({"success": success, "generations_run": run, "levels": levels})
            .to_string(),
    )
    .unwrap();
}

/// Replaces the first `from` in `generations.csv` by `to`.
fn edit_generations(dir: &Path, from: &str, to: &str) {
    let p = dir.join("generations.csv");
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains(from), "{text}");
    std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
}

#[test]
fn report_refuses_a_summary_that_does_not_fit_the_config_or_itself() {
    let n = None;
    let all = [Some(10), Some(40), Some(100)];
    // Untouched, both kinds of run are read.
    assert_eq!(analyse_edited("sum-ok", &all, |_| {}), "Ok(1)");
    assert_eq!(
        analyse_edited("sum-ok2", &[Some(10), n, n], |_| {}),
        "Ok(1)"
    );
    // More generations than the cap of 200 (generations.csv made to match, so only the summary
    // is wrong).
    let err = analyse_edited("sum-cap", &[Some(10), n, n], |d| {
        summary(d, false, 250, [Some(10), n, n]);
        let mut csv = std::fs::read_to_string(d.join("generations.csv")).unwrap();
        for g in 201..=250 {
            csv.push_str(&format!("{g},0,0,1,1,1\n"));
        }
        std::fs::write(d.join("generations.csv"), csv).unwrap();
    });
    assert!(
        err.contains("summary.json")
            && err.contains("`generations_run`")
            && err.contains("250")
            && err.contains("cap of 200"),
        "{err}"
    );
    // Success without every level beaten, and failure with every level beaten.
    let err = analyse_edited("sum-success", &[Some(10), Some(40), n], |d| {
        summary(d, true, 200, [Some(10), Some(40), n]);
    });
    assert!(
        err.contains("summary.json") && err.contains("`success`") && err.contains("level 2"),
        "{err}"
    );
    let err = analyse_edited("sum-failure", &all, |d| summary(d, false, 100, all));
    assert!(
        err.contains("summary.json") && err.contains("`success`") && err.contains("false"),
        "{err}"
    );
    // A level beaten after the last generation run.
    let err = analyse_edited("sum-after", &all, |d| {
        summary(d, true, 100, [Some(10), Some(40), Some(150)]);
    });
    assert!(
        err.contains("`levels[2].beaten_at`") && err.contains("150") && err.contains("100"),
        "{err}"
    );
    // Levels beaten out of order, two in one generation, or one after a level never beaten.
    for (case, beaten, field) in [
        ("sum-order", [Some(40), Some(10), Some(100)], "levels[1]"),
        ("sum-same", [Some(10), Some(10), Some(100)], "levels[1]"),
        ("sum-gap", [Some(10), n, Some(100)], "levels[2]"),
    ] {
        let err = analyse_edited(case, &all, |d| summary(d, true, 100, beaten));
        assert!(
            err.contains("summary.json")
                && err.contains(&format!("`{field}.beaten_at`"))
                && err.contains("in order"),
            "{case}: {err}"
        );
    }
}

#[test]
fn report_refuses_generation_rows_that_do_not_fit_the_config() {
    let beaten = [Some(10), None, None];
    // (case, from, to, what the message names)
    for (case, from, to, needles) in [
        // Not a level of the config (it has 3), or not that level's speed.
        (
            "gen-level",
            "\n5,0,0,",
            "\n5,3,0,",
            &["line 7", "`level`", "`3`", "0 to 2"][..],
        ),
        (
            "gen-level-text",
            "\n5,0,0,",
            "\n5,x,0,",
            &["line 7", "`level`", "`x`"],
        ),
        (
            "gen-speed",
            "\n5,0,0,",
            "\n5,1,0,",
            &["line 7", "`level_speed`", "0.4"],
        ),
        // A level that does not fit `beaten_at` (level 0 is beaten at generation 10, so
        // generations 0 to 10 play level 0 and 11 on level 1).
        (
            "gen-level-early",
            "\n5,0,0,",
            "\n5,1,0.4,",
            &[
                "line 7",
                "generation 5 is at level 1",
                "no level was beaten",
                "level 0",
            ],
        ),
        (
            "gen-level-late",
            "\n11,1,0.4,",
            "\n11,0,0,",
            &[
                "line 13",
                "generation 11 is at level 0",
                "1 level was beaten",
                "level 1",
            ],
        ),
        (
            "gen-speed-text",
            "\n5,0,0,",
            "\n5,0,fast,",
            &["line 7", "`level_speed`", "`fast`"],
        ),
        // Generation numbers: a duplicate, a gap, out of order, not a number.
        (
            "gen-dup",
            "\n5,",
            "\n4,",
            &["line 7", "`generation` is 4", "generation 4"],
        ),
        (
            "gen-gap",
            "\n5,",
            "\n6,",
            &["line 7", "`generation` is 6", "0, 1, 2"],
        ),
        (
            "gen-swap",
            "\n0,",
            "\n1,",
            &["line 2", "`generation` is 1", "first row"],
        ),
        (
            "gen-text",
            "\n5,",
            "\nfive,",
            &["line 7", "`generation`", "`five`"],
        ),
        // A mean that is not a number, a row of the wrong length.
        (
            "gen-mean",
            "\n5,0,0,6,",
            "\n5,0,0,abc,",
            &["line 7", "`damage_dealt_mean`", "`abc`"],
        ),
        ("gen-cells", "\n5,0,0,6,", "\n5,0,0,", &["line 7", "cells"]),
    ] {
        let err = analyse_edited(case, &beaten, |d| edit_generations(d, from, to));
        assert!(err.contains("generations.csv"), "{case}: {err}");
        for n in needles {
            assert!(err.contains(n), "{case}: `{n}` not in: {err}");
        }
    }
    // Rows missing at the end (or none at all) of an ended run.
    let err = analyse_edited("gen-short", &beaten, |d| {
        let p = d.join("generations.csv");
        let text = std::fs::read_to_string(&p).unwrap();
        let cut: Vec<&str> = text.lines().take(101).collect();
        std::fs::write(&p, cut.join("\n") + "\n").unwrap();
    });
    assert!(
        err.contains("generations.csv")
            && err.contains("generation 99")
            && err.contains("`generations_run` is 200"),
        "{err}"
    );
    let err = analyse_edited("gen-empty", &beaten, |d| {
        let p = d.join("generations.csv");
        let text = std::fs::read_to_string(&p).unwrap();
        std::fs::write(&p, text.lines().next().unwrap().to_string() + "\n").unwrap();
    });
    assert!(
        err.contains("generations.csv") && err.contains("no rows"),
        "{err}"
    );
}

#[test]
fn report_reads_a_running_runs_half_written_last_row_but_not_an_ended_runs() {
    // A run still going (no summary.json) may be writing its last row: it is skipped.
    let half = |d: &Path| {
        let p = d.join("generations.csv");
        let mut text = std::fs::read_to_string(&p).unwrap();
        text.push_str("201,0,0,ab");
        std::fs::write(&p, text).unwrap();
    };
    let out = analyse_edited("half-running", &[None, None, None], |d| {
        std::fs::remove_file(d.join("summary.json")).unwrap();
        half(d);
    });
    assert_eq!(out, "Ok(1)");
    let err = analyse_edited("half-ended", &[None, None, None], half);
    assert!(
        err.contains("generations.csv") && err.contains("line 203"),
        "{err}"
    );
}

#[test]
fn report_refuses_an_ended_run_without_its_generations_or_final_scores() {
    let beaten = [Some(10), Some(40), Some(100)];
    let err = analyse_edited("no-generations", &beaten, |d| {
        std::fs::remove_file(d.join("generations.csv")).unwrap();
    });
    assert!(
        err.contains("generations.csv") && err.contains("missing") && err.contains("summary.json"),
        "{err}"
    );
    let err = analyse_edited("no-scores", &beaten, |d| {
        std::fs::remove_file(d.join("parents/scores.csv")).unwrap();
    });
    assert!(
        err.contains("scores.csv") && err.contains("missing") && err.contains("summary.json"),
        "{err}"
    );
    // A run that has not ended may lack both.
    let out = analyse_edited("no-both-running", &beaten, |d| {
        for f in ["summary.json", "generations.csv", "parents/scores.csv"] {
            std::fs::remove_file(d.join(f)).unwrap();
        }
    });
    assert_eq!(out, "Ok(1)");
    // Through the binary: exit code 2 and the message, no panic.
    let root = scratch("no-generations-cli");
    fake_run(&root, "c", "C", 1, &beaten, 200);
    std::fs::remove_file(root.join("c/seed-1/generations.csv")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_mmevo"))
        .args(["report", root.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("generations.csv") && !err.contains("panicked"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn condition_names_with_line_breaks_or_hashes_cannot_break_report_headings() {
    let root = scratch("heading");
    let beaten = [Some(10), Some(40), Some(100)];
    // In config.ron's RON string, `\n` is a line break.
    fake_run(&root, "a", "First\\nline ##", 1, &beaten, 200);
    fake_run(&root, "b", "B\\r\\n# not a heading", 1, &beaten, 200);
    let an = analyse(&root).unwrap();
    assert_eq!(an.conditions[0].name, "First\nline ##");
    let md = report::markdown(&an);
    let heading = md
        .lines()
        .find(|l| l.starts_with("### First"))
        .unwrap_or_else(|| panic!("{md}"));
    assert_eq!(heading, "### First line \\#\\# vs B  \\# not a heading");
    // No line of the report starts a heading from inside a name.
    assert!(!md.lines().any(|l| l.starts_with("# not")), "{md}");
    assert!(!md.lines().any(|l| l.starts_with("line ")), "{md}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_report_on_conditions_with_different_levels_says_levels_are_compared_by_place() {
    let root = scratch("different-levels");
    hand_made(&root);
    let md = report::markdown(&analyse(&root).unwrap());
    assert!(!md.contains("levels differ"), "{md}");
    for k in 1..=6 {
        let p = root.join(format!("b/seed-{k}/config.ron"));
        let text = std::fs::read_to_string(&p).unwrap();
        std::fs::write(&p, text.replace("[0.0, 0.4, 0.8]", "[0.0, 0.5, 0.8]")).unwrap();
        let p = root.join(format!("b/seed-{k}/generations.csv"));
        let text = std::fs::read_to_string(&p).unwrap();
        std::fs::write(&p, text.replace(",1,0.4,", ",1,0.5,")).unwrap();
        let p = root.join(format!("b/seed-{k}/summary.json"));
        let text = std::fs::read_to_string(&p).unwrap();
        std::fs::write(&p, text.replace("0.4", "0.5")).unwrap();
    }
    let md = report::markdown(&analyse(&root).unwrap());
    assert!(md.contains("levels differ"), "{md}");
    assert!(md.contains("- B: 0, 0.5, 0.8"), "{md}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn report_refuses_a_running_run_whose_levels_fall_or_skip() {
    // Without summary.json the levels are checked as a run writes them: level 0 first, then
    // up by at most one a generation, never down.
    let beaten = [Some(10), Some(40), None];
    let running = |edit: fn(String) -> String| {
        move |d: &Path| {
            std::fs::remove_file(d.join("summary.json")).unwrap();
            let p = d.join("generations.csv");
            let text = std::fs::read_to_string(&p).unwrap();
            std::fs::write(&p, edit(text)).unwrap();
        }
    };
    assert_eq!(
        analyse_edited("lv-running-ok", &beaten, running(|t| t)),
        "Ok(1)"
    );
    for (case, edit, needles) in [
        (
            "lv-first",
            (|t: String| t.replacen("\n0,0,0,", "\n0,1,0.4,", 1)) as fn(String) -> String,
            &["line 2", "generation 0 is at level 1", "starts at level 0"][..],
        ),
        (
            "lv-skip",
            |t: String| t.replacen("\n11,1,0.4,", "\n11,2,0.8,", 1),
            &[
                "line 13",
                "generation 11 is at level 2",
                "level 0",
                "at most one",
            ],
        ),
        (
            "lv-fall",
            |t: String| t.replacen("\n45,2,0.8,", "\n45,0,0,", 1),
            &[
                "line 47",
                "generation 45 is at level 0",
                "level 2",
                "never fall",
            ],
        ),
    ] {
        let err = analyse_edited(case, &beaten, running(edit));
        for n in needles {
            assert!(err.contains(n), "{case}: `{n}` not in: {err}");
        }
    }
}

#[test]
fn report_refuses_runs_that_do_not_belong_to_their_condition() {
    let beaten = [Some(10), None, None];
    // A run of another configuration (another cap) beside the condition's runs.
    let root = scratch("mixed-cap");
    fake_run(&root, "c", "C", 1, &beaten, 200);
    fake_run(&root, "c", "C", 2, &beaten, 150);
    let err = analyse(&root).unwrap_err().0;
    assert!(
        err.contains("seed-2") && err.contains("field `generations`") && err.contains("c/seed-1"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&root);
    // A run whose seed is not its folder's.
    let err = analyse_edited("seed-moved", &beaten, |d| {
        let p = d.join("config.ron");
        let text = std::fs::read_to_string(&p).unwrap();
        std::fs::write(&p, text.replace("seed: 1,", "seed: 6,")).unwrap();
    });
    assert!(
        err.contains("field `seed`") && err.contains("seed-1"),
        "{err}"
    );
    // An index that lists a run twice, or one outside the experiment's folder.
    for (case, runs, needle) in [
        (
            "listed-twice",
            r#"["c/seed-1", "c/seed-1"]"#,
            "listed twice",
        ),
        (
            "outside",
            r#"["c/seed-1", "../elsewhere/seed-2"]"#,
            "not a folder inside",
        ),
        ("absolute", r#"["/tmp/seed-2"]"#, "not a folder inside"),
        ("not-a-seed", r#"["c/best"]"#, "not named seed-<k>"),
    ] {
        let root = scratch(case);
        fake_run(&root, "c", "C", 1, &beaten, 200);
        std::fs::write(
            root.join("experiment.ron"),
            format!(
                "(conditions: [(name: \"C\", folder: \"c\", config: \"c.ron\", runs: {runs})])"
            ),
        )
        .unwrap();
        let err = analyse(&root).unwrap_err().0;
        assert!(
            err.contains("experiment.ron") && err.contains(needle),
            "{case}: {err}"
        );
        let _ = std::fs::remove_dir_all(&root);
    }
}

#[test]
fn report_refuses_a_run_without_its_config_or_with_other_speeds() {
    let beaten = [Some(10), Some(40), None];
    let err = analyse_edited("no-config", &beaten, |d| {
        std::fs::remove_file(d.join("config.ron")).unwrap();
    });
    assert!(
        err.contains("config.ron") && err.contains("is missing") && err.contains("summary.json"),
        "{err}"
    );
    let err = analyse_edited("speed-edited", &beaten, |d| {
        let p = d.join("summary.json");
        let text = std::fs::read_to_string(&p).unwrap();
        std::fs::write(&p, text.replace("0.4", "0.77")).unwrap();
    });
    assert!(
        err.contains("field `levels[1].speed`") && err.contains("0.77"),
        "{err}"
    );
    // A run folder made but not started yet (no files) is listed as missing, not refused.
    let out = analyse_edited("not-started", &beaten, |d| {
        for f in std::fs::read_dir(d).unwrap() {
            let p = f.unwrap().path();
            if p.is_dir() {
                std::fs::remove_dir_all(p).unwrap();
            } else {
                std::fs::remove_file(p).unwrap();
            }
        }
    });
    assert!(
        out.starts_with("Ok(") || out.contains("no runs found"),
        "{out}"
    );
}
