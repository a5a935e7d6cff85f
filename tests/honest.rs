//! Honest scores (evolution.md, "Selection"; experiments.md, "What a run records"): every
//! generation's parents are played again with the children, so a parent's score is what it did
//! in that generation's trials, at that generation's level; and a run ends with a fresh check
//! of its final parents on episodes no training trial used.

mod common;

use common::{mmevo, tmp};
use mmevo::config::{Parents, RunConfig};
use mmevo::evaluate::{evaluate, evaluate_seeded};
use mmevo::evolve::{GenerationReport, RunState, mean_scores};
use mmevo::genome::Genome;
use mmevo::seeds::{TrialSeeds, derive_seed};
use mmevo_systems::init_threads;
use std::collections::HashSet;
use std::path::Path;

fn cfg(text: &str) -> RunConfig {
    let cfg: RunConfig = ron::from_str(text).unwrap();
    cfg.validate().unwrap();
    cfg
}

/// A small run: 8 individuals, short trials.
fn small(extra: &str) -> RunConfig {
    cfg(&format!(
        "(name: \"t\", seed: 5, generations: 40, population: 8, selection: nsga2, \
         levels: [0.0, 0.4, 0.8, 1.0], {extra})"
    ))
}

/// Plays generation `st.generation + 1` and checks, by playing the same batch again, that
/// every parent kept carries the scores its genome earned in that generation's trials, at the
/// level that generation played. Returns the generation's report.
fn step_and_check(c: &RunConfig, st: &mut RunState, what: &str) -> GenerationReport {
    let before = st.clone();
    let speed = before.level_speed(c);
    let children = before.clone().breed(c).unwrap();
    let batch: Vec<Genome> = before.batch(c, &children).into_iter().cloned().collect();
    let refs: Vec<&Genome> = batch.iter().collect();
    let ev = evaluate(c, &refs, speed, before.generation + 1, false).unwrap();
    let rep = st.step(c, false).unwrap();
    let n_obj = c.objectives().len();
    for (i, p) in st.parents.iter().enumerate() {
        let played = batch
            .iter()
            .zip(&ev.scores)
            .any(|(g, s)| *g == p.genome && s[..n_obj] == p.scores[..n_obj]);
        assert!(
            played,
            "{what}, generation {}: parent {i}'s scores {:?} are none of this generation's \
             trials at speed {speed}",
            st.generation, p.scores
        );
    }
    // The recorded means are the means of those scores.
    assert_eq!(
        st.goals.means,
        mean_scores(&st.parents, n_obj),
        "{what}, generation {}",
        st.generation
    );
    rep
}

#[test]
fn every_generations_parents_carry_the_scores_of_that_generations_trials() {
    init_threads(2);
    for teams in ["homogeneous", "heterogeneous", "subpopulations"] {
        let c = small(&format!("teams: {teams}, battle: (steps: 80)"));
        assert_eq!(c.parents, Parents::Reevaluate, "the default");
        let (mut st, _) = RunState::initial(&c, false).unwrap();
        for _ in 0..6 {
            let rep = step_and_check(&c, &mut st, teams);
            // Parents and children were played: 16 genomes, alone or in teams of 4.
            let episodes = if teams == "homogeneous" {
                16 * c.evaluations
            } else {
                16 * c.evaluations / 4
            };
            assert_eq!(rep.episodes, episodes, "{teams}");
        }
    }
}

/// Goals at the objectives' minimums: every level is beaten in the generation that plays it.
const EASY: &str =
    "battle: (steps: 60, goals: (damage_dealt: 0.0, damage_received: -1000.0, time_alive: 0.0))";

#[test]
fn after_a_level_change_no_parent_score_was_earned_at_another_level() {
    init_threads(2);
    for parents in ["reevaluate", "keep"] {
        for teams in ["homogeneous", "heterogeneous"] {
            let what = format!("parents: {parents}, teams: {teams}");
            let c = small(&format!("teams: {teams}, parents: {parents}, {EASY}"));
            let (mut st, _) = RunState::initial(&c, false).unwrap();
            // Generation 0 beat the first level; every later one beats the next.
            assert_eq!(st.goals.level, 1, "{what}");
            while !st.done(&c) {
                let level = st.goals.level;
                assert!(st.replays_parents(&c), "{what}: the level just changed");
                step_and_check(&c, &mut st, &what);
                assert_eq!(
                    st.goals.beaten_at[level],
                    Some(st.generation),
                    "{what}: the level played is beaten"
                );
            }
            assert!(st.goals.success, "{what}");
        }
    }
}

#[test]
fn keep_plays_only_the_children_while_the_level_stays() {
    init_threads(2);
    // Goals no trial reaches: the level never changes.
    let c = small(
        "teams: homogeneous, parents: keep, battle: (steps: 60, goals: (damage_dealt: 1000.0, \
         damage_received: 0.0, time_alive: 60.0))",
    );
    let (mut st, _) = RunState::initial(&c, false).unwrap();
    let mut kept_old = 0;
    for _ in 0..5 {
        assert!(!st.replays_parents(&c));
        let old: Vec<(Genome, Vec<f64>)> = st
            .parents
            .iter()
            .map(|p| (p.genome.clone(), p.scores.clone()))
            .collect();
        let rep = st.step(&c, false).unwrap();
        assert_eq!(rep.episodes, 8 * c.evaluations, "children only");
        kept_old += st
            .parents
            .iter()
            .filter(|p| old.iter().any(|(g, s)| *g == p.genome && *s == p.scores))
            .count();
    }
    assert!(kept_old > 0, "some parents kept their old scores");
    // And `mmevo run` warns about it.
    let dir = tmp("keep-warns");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("keep.ron");
    std::fs::write(
        &path,
        "(seed: 1, generations: 1, population: 8, teams: homogeneous, selection: nsga2, \
         parents: keep, battle: (steps: 20))",
    )
    .unwrap();
    let out = dir.join("run");
    let err = common::play_run(&path, &out, &[]);
    assert!(
        err.contains("parents is keep") && err.contains("lucky"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fresh_episodes_are_no_training_trials_episodes() {
    // Every episode seed a 1000-generation run of 1,248 episodes a generation trains on, against
    // the seeds of a fresh check of 520 episodes (and its shuffle) after each of its generations.
    let seed = 6;
    let mut training = HashSet::new();
    for g in 0..=1000u32 {
        for e in 0..1_248u64 {
            training.insert(derive_seed(seed, g, e));
        }
        training.insert(derive_seed(seed, g, mmevo::seeds::SHUFFLE_STREAM));
    }
    for g in [0u32, 1, 154, 999, 1000] {
        let f = TrialSeeds::fresh(seed, g);
        for e in 0..520u64 {
            assert!(!training.contains(&derive_seed(f.seed, f.generation, e)));
        }
    }
}

/// The quickstart, capped: what its last generation records of its parents agrees with a fresh
/// check of them, within the noise of one generation's selection. Selection keeps the best of
/// parents and children on one generation's trials, so the parents' recorded means are above
/// what the same genomes do on average by up to what selection added over the whole pool
/// (`recorded - pool mean`), give or take the fresh mean's own 95% interval.
#[test]
fn a_capped_quickstart_runs_recorded_means_agree_with_a_fresh_evaluation() {
    init_threads(2);
    let mut c = RunConfig::load(Path::new("configs/quickstart.ron")).unwrap();
    c.generations = 200;
    let (mut st, mut last) = RunState::initial(&c, true).unwrap();
    while !st.done(&c) {
        last = st.step(&c, true).unwrap();
    }
    assert!(
        st.goals.level >= 2,
        "the capped quickstart gets past the first two speeds (level {})",
        st.goals.level
    );
    let f = mmevo::run::final_fresh_check(&c, &st, true.into()).unwrap();
    assert_eq!(f.speed, st.level_speed(&c), "the last level played");
    assert_eq!(f.episodes, 52 * 10);
    for (j, o) in f.objectives.iter().enumerate() {
        let recorded = o.recorded_mean.unwrap();
        assert_eq!(recorded, st.goals.means[j]);
        let selection = (recorded - last.pool_means[j]).abs();
        let half = (o.fresh_ci95[1] - o.fresh_ci95[0]) / 2.0;
        assert!(
            (recorded - o.fresh_mean).abs() <= selection + 2.0 * half,
            "{}: recorded {recorded}, fresh {} +- {half}, selection added {selection}",
            o.name,
            o.fresh_mean
        );
        assert!(o.fresh_ci95[0] <= o.fresh_mean && o.fresh_mean <= o.fresh_ci95[1]);
    }
}

/// The fresh check's interval for a homogeneous check is built from each genome's trials:
/// played again by hand, the same mean and the same half-width.
#[test]
fn the_fresh_checks_interval_is_the_spread_of_each_genomes_trials() {
    init_threads(2);
    let c = small("teams: homogeneous, battle: (steps: 100)");
    let (st, _) = RunState::initial(&c, false).unwrap();
    let genomes: Vec<&Genome> = st.parents.iter().map(|p| &p.genome).collect();
    let goals: Vec<f64> = c.objectives().iter().map(|o| o.goal as f64).collect();
    let k = 6;
    let f =
        mmevo::fresh::fresh_check(&c, &genomes, None, &goals, 0.4, c.seed, 0, k, false).unwrap();
    let mut one = c.clone();
    one.evaluations = k;
    let ev = evaluate_seeded(&one, &genomes, 0.4, TrialSeeds::fresh(c.seed, 0), false).unwrap();
    let n = genomes.len();
    for (j, o) in f.objectives.iter().enumerate() {
        let mean = ev.team_credits.iter().map(|t| t[j]).sum::<f64>() / (n * k) as f64;
        assert!((o.fresh_mean - mean).abs() < 1e-9, "{}", o.name);
        let mut ss = 0.0;
        for i in 0..n {
            let trials = &ev.team_credits[i * k..(i + 1) * k];
            let m = trials.iter().map(|t| t[j]).sum::<f64>() / k as f64;
            ss += trials.iter().map(|t| (t[j] - m).powi(2)).sum::<f64>();
        }
        let df = n * (k - 1);
        let se = (ss / df as f64 / (n * k) as f64).sqrt();
        let half = mmevo::fresh::t_quantile_975(df) * se;
        assert!(
            ((o.fresh_ci95[1] - o.fresh_ci95[0]) / 2.0 - half).abs() < 1e-9,
            "{}",
            o.name
        );
        assert_eq!(o.recorded_mean, None);
        assert_eq!(o.fresh_meets_goal, o.fresh_mean >= o.goal);
    }
}

/// `summary.json` holds the fresh check, `mmevo evaluate --run` plays the same one again (the
/// same bytes, on 1 thread or 2), and a genome can be checked on its own.
#[test]
fn a_finished_run_records_its_fresh_check_and_evaluate_plays_it_again() {
    let dir = tmp("fresh-summary");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("c.ron");
    std::fs::write(
        &path,
        "(name: \"f\", seed: 3, generations: 4, population: 8, teams: heterogeneous, \
         selection: nsga2, fresh_episodes: 4, battle: (steps: 80))",
    )
    .unwrap();
    let out = dir.join("run");
    common::play_run(&path, &out, &[]);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let check = &summary["fresh_check"];
    assert_eq!(check["episodes_each"], 4);
    // Heterogeneous: 8 parents in teams of 4, 4 times.
    assert_eq!(check["episodes"], 8);
    assert_eq!(check["teams"], "heterogeneous");
    let objs = check["objectives"].as_array().unwrap();
    assert_eq!(objs.len(), 3);
    let scores = std::fs::read_to_string(out.join("parents/scores.csv")).unwrap();
    for (j, o) in objs.iter().enumerate() {
        let recorded: f64 = scores
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(j + 1).unwrap().parse::<f64>().unwrap())
            .sum::<f64>()
            / 8.0;
        assert!((o["recorded_mean"].as_f64().unwrap() - recorded).abs() < 1e-9);
    }
    let run = out.to_str().unwrap();
    for threads in ["1", "2"] {
        let (code, text, err) = mmevo(&["evaluate", "--run", run, "--json", "--threads", threads]);
        assert_eq!(code, 0, "{err}");
        let again: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(&again, check, "{threads} threads");
    }
    let (code, text, err) = mmevo(&["evaluate", "--run", run]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("fresh check") && text.contains("damage_dealt"),
        "{text}"
    );
    // One genome, in all four slots.
    let genome = out.join("best_damage_dealt.ron");
    let (code, text, err) = mmevo(&[
        "evaluate",
        "--genome",
        genome.to_str().unwrap(),
        "--episodes",
        "3",
        "--level",
        "0.5",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let one: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(one["episodes"], 3);
    assert_eq!(one["teams"], "homogeneous");
    assert_eq!(one["speed"], 0.5);
    assert!(one["objectives"][0]["recorded_mean"].is_null());
    // Bad input: exit code 2 and what is allowed.
    for (args, says) in [
        (
            vec!["evaluate", "--run", run, "--level", "1.5"],
            "from 0 to 1",
        ),
        (
            vec!["evaluate", "--run", run, "--task", "flight"],
            "plays fight",
        ),
        (
            vec!["evaluate", "--run", run, "--episodes", "0"],
            "at least 1",
        ),
        (
            vec!["evaluate", "--run", dir.to_str().unwrap()],
            "not a run folder",
        ),
        (vec!["evaluate"], "required"),
    ] {
        let (code, _, err) = mmevo(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// What happens to the monsters that attack, generation by generation, in a heterogeneous run
/// (and, for comparison, a homogeneous one): how many of the pool dealt damage, how many of
/// those selection kept, how many of the kept attackers dealt damage again when played the next
/// generation, and how much of the pool scored exactly (0, 0, 600), the monsters that never
/// come near the fighter. The evidence for docs/results.md ("Why heterogeneous NSGA-II does not
/// progress"):
///
/// `cargo test --release --test honest who_survives -- --ignored --nocapture`
#[test]
#[ignore]
fn who_survives_in_heterogeneous_and_homogeneous_runs() {
    init_threads(2);
    for (file, credit) in [
        ("configs/seed/battle-hetero-nsga2.ron", "team"),
        ("configs/seed/battle-hetero-nsga2.ron", "own"),
        ("configs/seed/battle-hetero-z.ron", "team"),
        ("configs/seed/battle-homo-nsga2.ron", "team"),
    ] {
        let mut c = RunConfig::load(Path::new(file)).unwrap();
        if credit == "own" {
            c.credit = mmevo::config::Credit::Own;
        }
        println!("\n{} (credit {credit}), seed {}", c.name, c.seed);
        println!(
            "gens      pool attackers  kept  kept again attacking  pool at (0,0,600)  parents' dealt"
        );
        let (mut st, _) = RunState::initial(&c, true).unwrap();
        let n = c.population;
        // Per window of 10 generations: sums of the counts below.
        let mut w = [0usize; 5];
        let mut dealt = 0.0;
        let mut attackers_kept: Vec<bool> = vec![false; n];
        for g in 1..=200u32 {
            let before = st.clone();
            let children = before.clone().breed(&c).unwrap();
            let batch: Vec<Genome> = before.batch(&c, &children).into_iter().cloned().collect();
            let refs: Vec<&Genome> = batch.iter().collect();
            let ev = evaluate(&c, &refs, before.level_speed(&c), g, true).unwrap();
            st.step(&c, true).unwrap();
            // Last generation's kept attackers are the batch's first n (parents come first).
            let again = (0..n)
                .filter(|&i| attackers_kept[i] && ev.scores[i][0] > 0.0)
                .count();
            let was = attackers_kept.iter().filter(|&&a| a).count();
            let attackers = ev.scores.iter().filter(|s| s[0] > 0.0).count();
            let cowards = ev
                .scores
                .iter()
                .filter(|s| s[0] == 0.0 && s[1] == 0.0 && s[2] == c.battle.steps as f64)
                .count();
            attackers_kept = st.parents.iter().map(|p| p.scores[0] > 0.0).collect();
            let kept = attackers_kept.iter().filter(|&&a| a).count();
            w[0] += attackers;
            w[1] += kept;
            w[2] += again;
            w[3] += was;
            w[4] += cowards;
            dealt += st.goals.means[0];
            if g % 20 == 0 {
                println!(
                    "{:>4}-{:<4} {:>14.1}  {:>4.1}  {:>9.1} of {:>5.1}  {:>17.1}  {:>14.2}",
                    g - 19,
                    g,
                    w[0] as f64 / 20.0,
                    w[1] as f64 / 20.0,
                    w[2] as f64 / 20.0,
                    w[3] as f64 / 20.0,
                    w[4] as f64 / 20.0,
                    dealt / 20.0
                );
                w = [0; 5];
                dealt = 0.0;
            }
        }
    }
}
