//! Multimodal networks end to end: Fight or Flight evaluation (both team kinds, incremental
//! evolution), multitask and softmax arbitration in the world, exact mode usage and the trace's
//! mode field, the restriction fed by a real evaluation, runs with new-mode mutation (determinism
//! across thread counts, the modes columns of generations.csv), and the seed configurations.

mod common;
use common::{files, tmp};

use mmevo::config::{RunConfig, Teams};
use mmevo::evaluate::evaluate;
use mmevo::evolve::RunState;
use mmevo::genome::{
    Genome, LinkGene, MutationRates, NetworkConfig, NodeGene, least_used_share_allows_new_mode,
};
use mmevo::run::{RunOptions, read_checkpoint, start};
use mmevo::world::*;
use rand::SeedableRng;
use std::path::Path;
use std::sync::Arc;

fn config(text: &str) -> RunConfig {
    let cfg: RunConfig = ron::from_str(text).unwrap();
    cfg.validate().unwrap();
    cfg
}

/// A two-mode genome whose monsters stand still (nothing feeds turn or thrust): each mode's
/// preference output reads the bias with the given weight.
fn still_genome(arbitration: Arbitration, pref_weights: [f32; 2]) -> Genome {
    let mut nodes: Vec<NodeGene> = (0..N_INPUTS as u32)
        .map(|id| NodeGene {
            id,
            kind: NodeKind::Input,
        })
        .collect();
    for id in 38..44 {
        nodes.push(NodeGene {
            id,
            kind: NodeKind::Output,
        });
    }
    let link = |innovation, target, weight| LinkGene {
        innovation,
        source: 0,
        target,
        weight,
        enabled: true,
    };
    let g = Genome {
        nodes,
        links: vec![link(0, 40, pref_weights[0]), link(1, 43, pref_weights[1])],
        modes: vec![
            ModeDesc {
                turn: 38,
                thrust: 39,
                preference: Some(40),
            },
            ModeDesc {
                turn: 41,
                thrust: 42,
                preference: Some(43),
            },
        ],
        arbitration,
    };
    g.validate(N_INPUTS).unwrap();
    g
}

/// Plays `genome` in all four slots of one episode and returns the outcome.
fn play(cfg: &BattleConfig, genome: &Genome, task: Task, level: f32, seed: u64) -> EpisodeOutcome {
    let nets = Arc::new(vec![genome.to_desc().compile(N_INPUTS).unwrap()]);
    let spec = EpisodeSpec {
        task,
        level_speed: level,
        networks: [0; 4],
        seed,
        trace: true,
    };
    let (mut outs, _) = run_batch(cfg, nets, &[spec], false).unwrap();
    outs.pop().unwrap()
}

fn csv(dir: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(dir.join("generations.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

#[test]
fn fight_or_flight_evaluation_is_one_fight_and_one_flight_trial_with_four_objectives() {
    init_threads(2);
    for teams in ["homogeneous", "heterogeneous"] {
        let cfg = config(&format!(
            "(teams: {teams}, selection: nsga2, population: 8, tasks: [fight, flight], battle: (steps: 80))"
        ));
        let objs = cfg.objectives();
        let names: Vec<&str> = objs.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "damage_dealt",
                "damage_received",
                "time_alive",
                "flight_damage_dealt"
            ]
        );
        let goals: Vec<f32> = objs.iter().map(|o| o.goal).collect();
        assert_eq!(goals, [50.0, -20.0, 540.0, 100.0]);
        let (st, _) = RunState::initial(&cfg, true).unwrap();
        let refs: Vec<&Genome> = st.parents.iter().map(|p| &p.genome).collect();
        let ev = evaluate(&cfg, &refs, 0.0, 1, true).unwrap();
        // Each evaluation is a team playing one Fight trial and one Flight trial.
        let teams_played = if cfg.teams == Teams::Homogeneous {
            8 * 3
        } else {
            3 * 8 / 4
        };
        assert_eq!(ev.episodes, 2 * teams_played, "{teams}");
        assert_eq!(ev.trials, vec![3; 8]);
        for s in &ev.scores {
            assert_eq!(s.len(), 4);
            assert!(s[1] <= 0.0 && s[1] >= -50.0);
            assert!(s[2] >= 0.0 && s[2] <= 80.0);
            assert!(s[3] >= 0.0);
        }
    }
}

#[test]
fn fight_or_flight_runs_climb_the_levels_of_opponent_speed_with_both_team_kinds() {
    init_threads(2);
    for teams in ["homogeneous", "heterogeneous"] {
        // Goals at the objectives' minimums are achieved at once: a level per generation.
        let cfg = config(&format!(
            "(seed: 3, generations: 10, teams: {teams}, selection: nsga2, population: 8, \
             tasks: [fight, flight], levels: [0.0, 0.4, 0.8], \
             battle: (steps: 40, goals: (damage_dealt: 0.0, damage_received: -50.0, time_alive: 0.0, flight_damage_dealt: 0.0)))"
        ));
        let dir = tmp(&format!("levels-{teams}"));
        let out = start(&cfg, &dir, &RunOptions::default()).unwrap();
        assert!(out.finished && out.state.goals.success, "{teams}");
        assert_eq!(out.state.goals.beaten_at, vec![Some(0), Some(1), Some(2)]);
        let (header, rows) = csv(&dir);
        let speed = column(&header, "level_speed");
        let played: Vec<&str> = rows.iter().map(|r| r[speed].as_str()).collect();
        assert_eq!(played, ["0", "0.4", "0.8"]);
        // Every row beats its level and shows the averages that achieved the goals (they reset
        // to the minimums only after the row): one update from the minimum (0, -50, 0) each,
        // r = min + 0.15 (mean - min), so `achieved` and `avg >= goal` agree.
        for (obj, min) in [
            ("damage_dealt", 0.0),
            ("damage_received", -50.0),
            ("time_alive", 0.0),
        ] {
            let col = |what: &str| column(&header, &format!("{obj}_{what}"));
            let (mean, avg, goal, achieved) =
                (col("mean"), col("avg"), col("goal"), col("achieved"));
            for r in &rows {
                let num = |k: usize| r[k].parse::<f64>().unwrap();
                let (m, a, g) = (num(mean), num(avg), num(goal));
                assert_eq!(r[achieved], "1", "{teams} {obj}");
                assert_eq!(a, min + 0.15 * (m - min), "{teams} {obj}");
                assert!(a >= g, "{teams} {obj}: average {a} below goal {g}");
            }
        }
        for name in [
            "damage_dealt_mean",
            "damage_received_mean",
            "time_alive_mean",
            "flight_damage_dealt_mean",
        ] {
            column(&header, name);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn multitask_networks_start_with_one_mode_per_task_and_the_task_picks_the_mode() {
    init_threads(2);
    let cfg = config(
        "(teams: homogeneous, selection: nsga2, population: 4, tasks: [fight, flight], \
         network: (modes: 2, arbitration: multitask), battle: (steps: 100))",
    );
    let (st, _) = RunState::initial(&cfg, false).unwrap();
    for p in &st.parents {
        let g = &p.genome;
        assert_eq!(g.arbitration, Arbitration::Multitask);
        assert_eq!(g.modes.len(), 2);
        // Multitask reads no preference: two outputs per task.
        assert!(g.modes.iter().all(|m| m.preference.is_none()));
        assert_eq!(g.nodes.len(), N_INPUTS + 4);
        // Fight drives only mode 0, Flight only mode 1.
        for (task, mode) in [(Task::Fight, 0), (Task::Flight, 1)] {
            let out = play(&cfg.battle, g, task, 0.4, 9);
            for usage in &out.mode_usage {
                assert!(usage[mode] > 0);
                assert_eq!(usage[1 - mode], 0, "{task:?}");
            }
            for f in &out.trace.unwrap().frames {
                for m in f.monsters.iter().filter(|m| m.inputs.is_some()) {
                    assert_eq!(m.mode, Some(mode as u8));
                }
            }
        }
    }
    // The preference outputs of a hand-made multitask genome are ignored as well.
    let h = still_genome(Arbitration::Multitask, [-3.0, 3.0]);
    assert_eq!(
        play(&cfg.battle, &h, Task::Fight, 0.0, 1).mode_usage,
        std::array::from_fn(|_| vec![100, 0])
    );
    // Validation: multitask needs two modes and no mode mutations.
    let bad: RunConfig =
        ron::from_str("(teams: homogeneous, selection: nsga2, network: (arbitration: multitask))")
            .unwrap();
    assert_eq!(bad.validate().unwrap_err().field, "network.modes");
    let bad: RunConfig = ron::from_str(
        "(teams: homogeneous, selection: nsga2, network: (modes: 2, arbitration: multitask), \
         mutation: (new_mode_previous: 0.1))",
    )
    .unwrap();
    assert_eq!(
        bad.validate().unwrap_err().field,
        "mutation.new_mode_previous"
    );
}

#[test]
fn usage_sums_are_exact_in_hand_made_episodes_and_evaluations() {
    init_threads(2);
    let t = 100u64;
    // A still team at level 0: nothing happens, every monster is in control for all T steps,
    // always in mode 0 (its preference is higher).
    let g = still_genome(Arbitration::Preference, [0.5, 0.2]);
    let battle = BattleConfig {
        steps: t as u32,
        ..BattleConfig::default()
    };
    for task in [Task::Fight, Task::Flight] {
        let out = play(&battle, &g, task, 0.0, 4);
        assert_eq!(out.steps_run, t as u32);
        assert_eq!(out.mode_usage, std::array::from_fn(|_| vec![t as u32, 0]));
    }
    // Evaluations sum over team members and trials: homogeneous 3 evaluations x 2 tasks x 4
    // slots; heterogeneous 3 teams x 2 tasks x 1 slot.
    for (teams, per_genome) in [("homogeneous", 3 * 2 * 4 * t), ("heterogeneous", 3 * 2 * t)] {
        let cfg = config(&format!(
            "(teams: {teams}, selection: nsga2, population: 4, tasks: [fight, flight], levels: [0.0], battle: (steps: {t}))"
        ));
        let genomes = [g.clone(), g.clone(), g.clone(), g.clone()];
        let refs: Vec<&Genome> = genomes.iter().collect();
        let ev = evaluate(&cfg, &refs, 0.0, 0, true).unwrap();
        assert_eq!(ev.mode_usage, vec![vec![per_genome, 0]; 4], "{teams}");
    }
    // Under softmax both modes drive, and the counts still add up to the steps in control;
    // mode 1's share matches its probability 1 / (1 + exp((tanh 0.5 - tanh 0.2) / 0.25)).
    let s = still_genome(Arbitration::softmax(), [0.5, 0.2]);
    let p1 = 1.0 / (1.0 + ((0.5f64.tanh() - 0.2f64.tanh()) / 0.25).exp());
    let (mut ones, mut all) = (0u64, 0u64);
    for seed in 0..25 {
        let out = play(&battle, &s, Task::Flight, 0.0, seed);
        for u in &out.mode_usage {
            assert_eq!(u[0] as u64 + u[1] as u64, t);
            ones += u[1] as u64;
            all += t;
        }
    }
    let f = ones as f64 / all as f64;
    let tol = 4.0 * (p1 * (1.0 - p1) / all as f64).sqrt();
    assert!((f - p1).abs() < tol, "{f} vs {p1}");
}

#[test]
fn usage_counts_the_steps_in_control_and_the_trace_shows_the_mode_that_drove_each_monster() {
    init_threads(2);
    // Random charging networks under softmax: monsters get hit, knocked back, die, respawn.
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
    let cfg = BattleConfig::default();
    let mut knocked = 0;
    for k in 0..30 {
        let mut innov = mmevo::genome::Innovations::new(N_INPUTS);
        let mut g = Genome::feature_selective(
            N_INPUTS,
            3,
            false,
            Arbitration::softmax(),
            &mut rng,
            &mut innov,
        );
        // Charge: turn towards the opponent, full thrust, in every mode.
        for (i, m) in g.modes.clone().iter().enumerate() {
            for (source, target, weight) in [(2, m.turn, 6.0), (0, m.thrust, 2.0)] {
                g.links.retain(|l| l.target != target);
                g.links.push(LinkGene {
                    innovation: 1000 + 2 * i as u64 + (target == m.thrust) as u64,
                    source,
                    target,
                    weight,
                    enabled: true,
                });
            }
        }
        g.validate(N_INPUTS).unwrap();
        let task = if k % 2 == 0 {
            Task::Fight
        } else {
            Task::Flight
        };
        let out = play(&cfg, &g, task, 0.9, k);
        let frames = &out.trace.as_ref().unwrap().frames;
        for slot in 0..4 {
            let mut counted = vec![0u32; 3];
            for f in frames {
                let m = &f.monsters[slot];
                if m.inputs.is_none() {
                    continue;
                }
                let mode = m.mode.expect("a thinking monster reports its mode") as usize;
                assert!(mode < 3);
                if m.knockback == 0 {
                    counted[mode] += 1;
                } else {
                    knocked += 1;
                }
            }
            assert_eq!(out.mode_usage[slot], counted, "episode {k} slot {slot}");
        }
    }
    assert!(knocked > 0, "no knocked-back step was exercised");
}

#[test]
fn the_restriction_reads_the_usage_of_the_genomes_evaluation() {
    init_threads(2);
    let cfg = config(
        "(teams: homogeneous, selection: nsga2, population: 1, tasks: [fight, flight], levels: [0.0], battle: (steps: 50))",
    );
    let rates = MutationRates {
        new_mode_previous: 1.0,
        restrict_new_mode: true,
        weight: 0.0,
        add_link: 0.0,
        splice: 0.0,
        ..MutationRates::default()
    };
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let mut innov = mmevo::genome::Innovations::new(N_INPUTS);
    innov.next_node = 100;
    innov.next_link = 100;
    // Mode 1 never drives: under its share of 1 / 20, no new mode.
    let never = still_genome(Arbitration::Preference, [0.5, 0.2]);
    let ev = evaluate(&cfg, &[&never], 0.0, 0, false).unwrap();
    assert_eq!(ev.mode_usage[0][1], 0);
    assert!(!least_used_share_allows_new_mode(&ev.mode_usage[0], 10));
    let mut child = never.clone();
    let m = child.mutate(&rates, &ev.mode_usage[0], &mut rng, &mut innov);
    assert!(m.new_mode_blocked);
    assert_eq!(child, never);
    // Both modes drive about equally under softmax with equal preferences: allowed.
    let even = still_genome(Arbitration::softmax(), [0.3, 0.3]);
    let ev = evaluate(&cfg, &[&even], 0.0, 0, false).unwrap();
    assert_eq!(ev.mode_usage[0].iter().sum::<u64>(), 3 * 2 * 4 * 50);
    assert!(least_used_share_allows_new_mode(&ev.mode_usage[0], 10));
    let mut child = even.clone();
    let m = child.mutate(&rates, &ev.mode_usage[0], &mut rng, &mut innov);
    assert!(m.new_mode_previous);
    assert_eq!(child.modes.len(), 3);
}

#[test]
fn runs_with_new_mode_mutation_are_byte_identical_with_one_and_two_threads() {
    init_threads(2);
    for (name, extra) in [
        ("mmp", "mutation: (new_mode_previous: 0.5)"),
        (
            "softmax",
            "mutation: (new_mode_previous: 0.3, new_mode_random: 0.3, new_mode_duplicate: 0.3, delete_mode: 0.2, restrict_new_mode: true, max_modes: 4), network: (arbitration: softmax())",
        ),
    ] {
        for teams in ["homogeneous", "heterogeneous"] {
            let cfg = config(&format!(
                "(seed: 11, generations: 5, teams: {teams}, selection: nsga2, population: 8, tasks: [fight, flight], battle: (steps: 60), {extra})"
            ));
            let a = tmp(&format!("{name}-{teams}-one"));
            let b = tmp(&format!("{name}-{teams}-two"));
            for (dir, parallel) in [(&a, false), (&b, true)] {
                start(
                    &cfg,
                    dir,
                    &RunOptions {
                        parallel,
                        ..Default::default()
                    },
                )
                .unwrap();
            }
            let fa = files(&a);
            assert_eq!(fa, files(&b), "{name} {teams}");
            // Modes grew.
            let (header, rows) = csv(&a);
            let mx = column(&header, "modes_max");
            assert!(
                rows.iter().any(|r| r[mx].parse::<usize>().unwrap() > 1),
                "{name} {teams}: no network grew a mode"
            );
            let _ = std::fs::remove_dir_all(&a);
            let _ = std::fs::remove_dir_all(&b);
        }
    }
}

#[test]
fn generations_csv_reports_modes_per_network_and_modes_used() {
    init_threads(2);
    let cfg = config(
        "(seed: 2, generations: 6, teams: homogeneous, selection: nsga2, population: 8, tasks: [fight, flight], \
         battle: (steps: 60), mutation: (new_mode_previous: 0.5, new_mode_random: 0.5), network: (arbitration: softmax()))",
    );
    let dir = tmp("columns");
    start(&cfg, &dir, &RunOptions::default()).unwrap();
    let (header, rows) = csv(&dir);
    let last = rows.last().unwrap();
    let parents = read_checkpoint(&dir).unwrap().state.parents;
    let n = parents.len() as f64;
    let modes: Vec<usize> = parents.iter().map(|p| p.genome.modes.len()).collect();
    let used: Vec<usize> = parents
        .iter()
        .map(|p| p.mode_usage.iter().filter(|&&u| u > 0).count())
        .collect();
    for p in &parents {
        assert_eq!(p.mode_usage.len(), p.genome.modes.len());
    }
    let get = |name: &str| last[column(&header, name)].parse::<f64>().unwrap();
    assert_eq!(get("modes_mean"), modes.iter().sum::<usize>() as f64 / n);
    assert_eq!(get("modes_max"), *modes.iter().max().unwrap() as f64);
    assert_eq!(
        get("modes_used_mean"),
        used.iter().sum::<usize>() as f64 / n
    );
    assert_eq!(get("modes_used_max"), *used.iter().max().unwrap() as f64);
    assert!(get("modes_max") > 1.0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn seed_configs_cover_fight_or_flight_with_one_mode_multitask_and_each_new_mode_mutation() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/seed");
    for teams in ["homo", "hetero"] {
        for variant in ["1mode", "multitask", "mmp", "mmr", "mmd"] {
            let path = dir.join(format!("fof-{teams}-{variant}.ron"));
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(
                text.starts_with("// "),
                "{} needs a comment line",
                path.display()
            );
            let cfg = RunConfig::load(&path).unwrap();
            assert_eq!(cfg.tasks, [Task::Fight, Task::Flight]);
            assert_eq!(cfg.objectives().len(), 4);
            assert_eq!(
                cfg.teams,
                if teams == "homo" {
                    Teams::Homogeneous
                } else {
                    Teams::Heterogeneous
                }
            );
            let m = &cfg.mutation;
            let rates = [m.new_mode_previous, m.new_mode_random, m.new_mode_duplicate];
            let multitask = NetworkConfig {
                modes: 2,
                arbitration: Arbitration::Multitask,
                preference: false,
            };
            match variant {
                "1mode" => {
                    assert_eq!(cfg.network, NetworkConfig::default());
                    assert_eq!(rates, [0.0; 3]);
                }
                "multitask" => {
                    assert_eq!(cfg.network, multitask);
                    assert_eq!(rates, [0.0; 3]);
                }
                _ => {
                    assert_eq!(cfg.network, NetworkConfig::default());
                    let k = ["mmp", "mmr", "mmd"]
                        .iter()
                        .position(|v| *v == variant)
                        .unwrap();
                    for (i, r) in rates.iter().enumerate() {
                        assert_eq!(*r > 0.0, i == k, "{variant}");
                    }
                }
            }
        }
    }
}
