//! Evolution end to end: z-scores, goals and levels on hand-made sequences, teams, determinism
//! across thread counts, resume after a stop.

mod common;
use common::{files, tmp};

use mmevo::config::{RunConfig, Selection, Teams};
use mmevo::evaluate::evaluate;
use mmevo::evolve::{GoalState, z_fitness};
use mmevo::genome::{Genome, Innovations};
use mmevo::run::{RunOptions, resume, start};
use mmevo::world::{BattleConfig, N_INPUTS, Task, init_threads};
use rand::SeedableRng;

fn small(teams: Teams, selection: Selection) -> RunConfig {
    let text = format!(
        "(name: \"t\", seed: 5, generations: 4, population: 8, teams: {}, selection: {}, levels: [0.0, 0.4], battle: (steps: 60))",
        if teams == Teams::Homogeneous {
            "homogeneous"
        } else {
            "heterogeneous"
        },
        match selection {
            Selection::Nsga2 => "nsga2".to_string(),
            Selection::ZScores { .. } => "z_scores(weights: [2.0, 1.0, 0.5])".to_string(),
        }
    );
    let cfg: RunConfig = ron::from_str(&text).unwrap();
    cfg.validate().unwrap();
    cfg
}

#[test]
fn z_score_fitness_is_the_weighted_sum_of_per_objective_z_scores() {
    // Objective 0: 1, 2, 3 (mean 2, sd sqrt(2/3)); objective 1 constant (spread 0: z = 0).
    let scores = vec![vec![1.0, 5.0], vec![2.0, 5.0], vec![3.0, 5.0]];
    let f = z_fitness(&scores, &[2.0, 1.0], &[true, true]);
    let sd = (2.0f64 / 3.0).sqrt();
    assert!((f[0] - 2.0 * (-1.0 / sd)).abs() < 1e-12);
    assert!(f[1].abs() < 1e-12);
    assert!((f[2] - 2.0 / sd).abs() < 1e-12);
    // An inactive objective does not count.
    let f = z_fitness(&scores, &[2.0, 1.0], &[false, true]);
    assert!(f.iter().all(|v| v.abs() < 1e-12));
}

#[test]
fn goals_are_achieved_when_mean_and_recency_weighted_average_both_reach_them() {
    let cfg = BattleConfig::default();
    let objs = Task::Fight.objectives(&cfg);
    let mut g = GoalState::new(&objs, 2);
    assert_eq!(g.averages, vec![0.0, -50.0, 0.0]);
    // x above every goal: r climbs as r += 0.15 (x - r). Damage dealt's r passes 50 at the 12th
    // update, damage received's passes -20 at the 9th, time alive's passes 540 at the 15th.
    let x = [60.0, -10.0, 600.0];
    for generation in 1..=14 {
        assert!(
            !g.update(&x, 0.15, generation),
            "level rose too early at {generation}"
        );
        assert_eq!(
            g.achieved,
            vec![generation >= 12, generation >= 9, false],
            "generation {generation}"
        );
    }
    let before = g.averages.clone();
    let up = g.advance(&x, &[], None, 0.15, 15);
    assert!(up.level_beaten);
    assert_eq!(g.beaten_at, vec![Some(15), None]);
    assert_eq!(g.level, 1);
    // The averages reset to the minimums; the update reports the ones that achieved the goals
    // (what the generation's record shows).
    assert_eq!(g.averages, vec![0.0, -50.0, 0.0]);
    let judged: Vec<f64> = before
        .iter()
        .zip(&x)
        .map(|(r, x)| r + 0.15 * (x - r))
        .collect();
    assert_eq!(up.averages, judged);
    assert!(up.averages.iter().zip(&g.goals).all(|(r, goal)| r >= goal));
    // A mean below its goal is never achieved, whatever the average.
    g.update(&[40.0, -10.0, 600.0], 0.15, 16);
    assert!(!g.achieved[0]);
    // At the last level, all goals achieved is success.
    for generation in 17..60 {
        g.update(&x, 0.15, generation);
    }
    assert!(g.success);
    assert_eq!(g.beaten_at[1], Some(30));
}

#[test]
fn every_heterogeneous_individual_plays_exactly_three_teams() {
    init_threads(2);
    let cfg = small(Teams::Heterogeneous, Selection::Nsga2);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let mut innov = Innovations::new(N_INPUTS);
    let genomes: Vec<Genome> = (0..8)
        .map(|_| {
            Genome::feature_selective(N_INPUTS, 1, false, Default::default(), &mut rng, &mut innov)
        })
        .collect();
    let refs: Vec<&Genome> = genomes.iter().collect();
    let ev = evaluate(&cfg, &refs, 0.0, 1, true).unwrap();
    assert_eq!(ev.trials, vec![3; 8]);
    assert_eq!(ev.episodes, 3 * 8 / 4);
    // Usage sums over every slot the genome filled: 3 trials of at most 60 steps.
    for u in &ev.mode_usage {
        assert!(u.iter().sum::<u64>() <= 3 * 60);
    }
    let cfg = small(Teams::Homogeneous, Selection::Nsga2);
    let ev = evaluate(&cfg, &refs, 0.0, 1, true).unwrap();
    assert_eq!(ev.trials, vec![3; 8]);
    assert_eq!(ev.episodes, 3 * 8);
}

#[test]
fn same_seed_gives_byte_identical_runs_with_one_and_two_threads() {
    init_threads(2);
    for (teams, sel) in [
        (Teams::Homogeneous, Selection::Nsga2),
        (
            Teams::Heterogeneous,
            Selection::ZScores {
                weights: vec![2.0, 1.0, 0.5],
            },
        ),
    ] {
        let cfg = small(teams, sel);
        let a = tmp("one");
        let b = tmp("two");
        start(
            &cfg,
            &a,
            &RunOptions {
                parallel: false,
                ..Default::default()
            },
        )
        .unwrap();
        start(
            &cfg,
            &b,
            &RunOptions {
                parallel: true,
                ..Default::default()
            },
        )
        .unwrap();
        let fa = files(&a);
        assert!(fa.iter().any(|(n, _)| n == "generations.csv"));
        assert!(fa.iter().any(|(n, _)| n == "summary.json"));
        assert!(fa.iter().any(|(n, _)| n.starts_with("best_")));
        assert_eq!(fa, files(&b));
        let csv = String::from_utf8(
            fa.iter()
                .find(|(n, _)| n == "generations.csv")
                .unwrap()
                .1
                .clone(),
        )
        .unwrap();
        assert_eq!(
            csv.lines().count(),
            1 + 1 + 4,
            "header, generation 0, 4 generations"
        );
        let _ = std::fs::remove_dir_all(&a);
        let _ = std::fs::remove_dir_all(&b);
    }
}

#[test]
fn resume_after_a_stop_equals_an_uninterrupted_run() {
    init_threads(2);
    let cfg = small(Teams::Homogeneous, Selection::Nsga2);
    let whole = tmp("whole");
    start(
        &cfg,
        &whole,
        &RunOptions {
            parallel: true,
            ..Default::default()
        },
    )
    .unwrap();
    let parts = tmp("parts");
    let o = start(
        &cfg,
        &parts,
        &RunOptions {
            parallel: true,
            stop_after: Some(1),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!o.finished);
    let o = resume(
        &parts,
        &RunOptions {
            parallel: false,
            stop_after: Some(2),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!o.finished);
    // A row written after the last checkpoint (as if killed in between) is cut off on resume.
    let csv = parts.join("generations.csv");
    let mut text = std::fs::read_to_string(&csv).unwrap();
    text.push_str("99,torn row");
    std::fs::write(&csv, text).unwrap();
    let o = resume(
        &parts,
        &RunOptions {
            parallel: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(o.finished);
    assert_eq!(files(&whole), files(&parts));
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&parts);
}

#[test]
fn a_corrupt_checkpoint_is_detected_and_never_used() {
    init_threads(2);
    let cfg = small(Teams::Homogeneous, Selection::Nsga2);
    let dir = tmp("corrupt");
    start(
        &cfg,
        &dir,
        &RunOptions {
            parallel: true,
            stop_after: Some(1),
            ..Default::default()
        },
    )
    .unwrap();
    let cp = dir.join("checkpoint.json");
    let bytes = std::fs::read(&cp).unwrap();
    std::fs::write(&cp, &bytes[..bytes.len() - 10]).unwrap();
    let err = resume(&dir, &RunOptions::default()).unwrap_err();
    assert!(err.0.contains("corrupt checkpoint"), "{err}");
    let mut flipped = bytes.clone();
    let k = flipped.len() - 20;
    flipped[k] ^= 1;
    std::fs::write(&cp, &flipped).unwrap();
    let err = resume(&dir, &RunOptions::default()).unwrap_err();
    assert!(err.0.contains("corrupt checkpoint"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn configuration_errors_name_the_field() {
    let bad = [
        (
            "(teams: heterogeneous, selection: nsga2, population: 10)",
            "population",
        ),
        (
            "(teams: homogeneous, selection: z_scores(weights: [1.0, 2.0]))",
            "selection.weights",
        ),
        (
            "(teams: homogeneous, selection: nsga2, levels: [0.0, 1.5])",
            "levels[1]",
        ),
        (
            "(teams: homogeneous, selection: nsga2, battle: (radius: -1.0))",
            "battle.radius",
        ),
        (
            "(teams: homogeneous, selection: nsga2, mutation: (splice: 2.0))",
            "mutation.splice",
        ),
    ];
    for (text, field) in bad {
        let cfg: RunConfig = ron::from_str(text).unwrap();
        let e = cfg.validate().unwrap_err();
        assert_eq!(e.field, field, "{text}");
    }
    let e = ron::from_str::<RunConfig>("(teams: homogeneous, selection: nsga2, colour: 3)")
        .unwrap_err();
    assert!(e.to_string().contains("colour"), "{e}");
}

#[test]
fn z_score_weights_default_to_the_source_weights() {
    // evolution.md: 2.0 * z(damage dealt) + 1.0 * z(damage received) + 0.5 * z(time alive),
    // "weights configurable": left out, they are the source's.
    let cfg: RunConfig = ron::from_str("(teams: homogeneous, selection: z_scores())").unwrap();
    cfg.validate().unwrap();
    assert_eq!(
        cfg.selection,
        Selection::ZScores {
            weights: vec![2.0, 1.0, 0.5]
        }
    );
    let cfg: RunConfig =
        ron::from_str("(teams: homogeneous, selection: z_scores(weights: [1.0, 1.0, 1.0]))")
            .unwrap();
    assert_eq!(
        cfg.selection,
        Selection::ZScores {
            weights: vec![1.0; 3]
        }
    );
}
