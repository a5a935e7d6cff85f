//! Objective management and team structure: TUG's active set on hand-made score sequences,
//! NSGA-II with an inactive objective, open-ended goal raises, behavioural diversity on
//! hand-made networks, subpopulations by role, and whole runs with these features on
//! (determinism across thread counts, resume after a stop).

mod common;
use common::{files, tmp};

use mmevo::config::{Diversity, DiversityDistance, GoalRaise, RunConfig, Selection, Teams, Tug};
use mmevo::diversity::{pool_diversity, syllabus};
use mmevo::evaluate::{evaluate, make_teams};
use mmevo::evolve::{GoalState, RunState, next_active, select, survive};
use mmevo::genome::{Genome, Innovations, LinkGene, NodeGene};
use mmevo::run::{RunOptions, resume, start};
use mmevo::world::{BattleConfig, ModeDesc, N_INPUTS, NodeKind, Task, init_threads, math::tanh};
use rand::{Rng, SeedableRng};
use std::path::Path;

fn cfg(text: &str) -> RunConfig {
    let cfg: RunConfig = ron::from_str(text).unwrap();
    cfg.validate().unwrap();
    cfg
}

fn fight_goals() -> GoalState {
    GoalState::new(&Task::Fight.objectives(&BattleConfig::default()), 2)
}

/// A small run's configuration with `extra` fields (which may set `generations` and `battle`).
fn small(extra: &str) -> RunConfig {
    let gens = if extra.contains("generations:") {
        ""
    } else {
        "generations: 6, "
    };
    let battle = if extra.contains("battle:") {
        ""
    } else {
        "battle: (steps: 60), "
    };
    cfg(&format!(
        "(name: \"t\", seed: 9, {gens}population: 8, levels: [0.0, 0.4], {battle}{extra})"
    ))
}

// ---------------------------------------------------------------- TUG's active set

#[test]
fn tug_deactivates_an_objective_when_its_goal_is_achieved_and_reactivates_it_when_it_falls_back() {
    let c = small("teams: homogeneous, selection: nsga2, tug: on");
    let mut g = fight_goals();
    // Goals 50, -20, 540. Averages start at 0, -50, 0; alpha 1 makes r = x, so a goal is
    // achieved exactly when x reaches it.
    let seq: [([f64; 3], [bool; 3]); 5] = [
        ([10.0, -30.0, 100.0], [true, true, true]),
        // damage received reaches its goal: it leaves selection
        ([10.0, -20.0, 100.0], [true, false, true]),
        // damage dealt too
        ([60.0, -15.0, 300.0], [false, false, true]),
        // damage received falls back below -20: active again
        ([60.0, -25.0, 300.0], [false, true, true]),
        ([40.0, -25.0, 550.0], [true, true, false]),
    ];
    for (k, (x, mask)) in seq.iter().enumerate() {
        assert!(!g.update(x, 1.0, k as u32));
        assert_eq!(next_active(&c, &g), mask.to_vec(), "step {k}");
    }
    // The recency-weighted average counts too: with alpha 0.5 a mean at the goal is not enough
    // until r gets there.
    let mut g = fight_goals();
    g.update(&[0.0, -20.0, 0.0], 0.5, 0); // r = -35
    assert_eq!(next_active(&c, &g), vec![true, true, true]);
    g.update(&[0.0, 0.0, 0.0], 0.5, 1); // x = 0, r = -17.5: achieved
    assert_eq!(next_active(&c, &g), vec![true, false, true]);
    g.update(&[0.0, -22.0, 0.0], 0.5, 2); // x below the goal: back in
    assert_eq!(next_active(&c, &g), vec![true, true, true]);
}

#[test]
fn tug_reactivates_every_objective_when_all_goals_are_achieved_and_the_level_rises() {
    let c = small("teams: homogeneous, selection: nsga2, tug: on");
    let mut g = fight_goals();
    g.update(&[60.0, -10.0, 100.0], 1.0, 1);
    assert_eq!(next_active(&c, &g), vec![false, false, true]);
    // The last goal is reached: the level rises and everything counts again.
    assert!(g.update(&[60.0, -10.0, 600.0], 1.0, 2));
    assert_eq!(g.level, 1);
    assert_eq!(g.averages, vec![0.0, -50.0, 0.0]);
    assert_eq!(next_active(&c, &g), vec![true, true, true]);
    // At the new level the averages start again from the minimums: nothing is achieved at once.
    g.update(&[60.0, -10.0, 600.0], 0.15, 3);
    assert_eq!(next_active(&c, &g), vec![true, true, true]);
    // Every goal achieved in the same generation (from none): the same, never an empty mask.
    let mut g = fight_goals();
    assert!(g.update(&[60.0, -10.0, 600.0], 1.0, 1));
    assert_eq!(next_active(&c, &g), vec![true, true, true]);
    // All achieved at the last level ends the run; the mask is full.
    assert!(g.update(&[60.0, -10.0, 600.0], 1.0, 2));
    assert!(g.success);
    assert_eq!(next_active(&c, &g), vec![true, true, true]);
}

#[test]
fn without_tug_every_objective_is_always_active_and_diversity_always_is() {
    let off = small("teams: homogeneous, selection: nsga2");
    let with_div = small("teams: homogeneous, selection: nsga2, tug: on, diversity: behaviour()");
    let mut g = fight_goals();
    g.update(&[60.0, -10.0, 100.0], 1.0, 1);
    assert_eq!(next_active(&off, &g), vec![true, true, true]);
    assert_eq!(next_active(&with_div, &g), vec![false, false, true, true]);
}

// ---------------------------------------------------------------- NSGA-II and the mask

#[test]
fn nsga2_with_objective_j_inactive_selects_the_same_parents_as_without_j() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(42);
    for case in 0..200 {
        let m = rng.random_range(2..5);
        let n = rng.random_range(4..40);
        let k = rng.random_range(1..=n);
        // Small integer values make ties and duplicate points common.
        let scores: Vec<Vec<f64>> = (0..n)
            .map(|_| (0..m).map(|_| rng.random_range(0..6) as f64).collect())
            .collect();
        let j = rng.random_range(0..m);
        let mut active = vec![true; m];
        active[j] = false;
        let without: Vec<Vec<f64>> = scores
            .iter()
            .map(|s| {
                s.iter()
                    .enumerate()
                    .filter(|&(i, _)| i != j)
                    .map(|(_, &v)| v)
                    .collect()
            })
            .collect();
        assert_eq!(
            survive(&Selection::Nsga2, &scores, &active, k),
            survive(&Selection::Nsga2, &without, &vec![true; m - 1], k),
            "case {case}: m {m}, n {n}, k {k}, j {j}"
        );
        // The same through the run-level selection, and for z-scores.
        let c = small("teams: homogeneous, selection: nsga2");
        assert_eq!(
            select(&c, &scores, &active, k),
            survive(&Selection::Nsga2, &without, &vec![true; m - 1], k)
        );
        let w: Vec<f64> = (0..m).map(|i| 1.0 + i as f64).collect();
        let w_without: Vec<f64> = w
            .iter()
            .enumerate()
            .filter(|&(i, _)| i != j)
            .map(|(_, &v)| v)
            .collect();
        assert_eq!(
            survive(&Selection::ZScores { weights: w }, &scores, &active, k),
            survive(
                &Selection::ZScores { weights: w_without },
                &without,
                &vec![true; m - 1],
                k
            )
        );
    }
}

// ---------------------------------------------------------------- open-ended TUG

fn at_last_level() -> GoalState {
    let mut g = fight_goals();
    assert!(g.update(&[60.0, -10.0, 600.0], 1.0, 1));
    assert_eq!(g.level, 1);
    g
}

#[test]
fn open_ended_tug_raises_each_goal_by_three_tenths_of_the_best_parent_score_minus_the_goal() {
    let mut g = at_last_level();
    let raise = GoalRaise::TowardBest { fraction: 0.3 };
    let best = [80.0, -4.0, 600.0];
    let up = g.advance(&[60.0, -10.0, 560.0], &best, Some(&raise), 1.0, 2);
    assert!(up.level_beaten, "the last level is beaten the first time");
    assert_eq!(g.beaten_at, vec![Some(1), Some(2)]);
    let want = [
        50.0 + 0.3 * (80.0 - 50.0),
        -20.0 + 0.3 * (-4.0 + 20.0),
        540.0 + 0.3 * (600.0 - 540.0),
    ];
    assert_eq!(g.goals, want.to_vec());
    let changes: Vec<(usize, f64, f64)> = up
        .raised
        .iter()
        .map(|c| (c.objective, c.old, c.new))
        .collect();
    assert_eq!(
        changes,
        vec![(0, 50.0, want[0]), (1, -20.0, want[1]), (2, 540.0, want[2])]
    );
    assert_eq!(g.averages, vec![0.0, -50.0, 0.0], "the averages reset");
    assert_eq!(g.raises, 1);
    assert_eq!(g.level, 1);
    // The new goals are judged from the next update on: time alive 550 is below its new goal
    // 558, so nothing rises; once every new goal is reached a second raise starts from them.
    let up = g.advance(&[70.0, -5.0, 550.0], &best, Some(&raise), 1.0, 3);
    assert!(up.raised.is_empty() && !up.level_beaten);
    assert_eq!(g.achieved, vec![true, true, false]);
    let best2 = [90.0, 0.0, 600.0];
    let up = g.advance(&[70.0, -5.0, 590.0], &best2, Some(&raise), 1.0, 4);
    assert!(!up.level_beaten, "the last level was beaten already");
    let want2: Vec<f64> = (0..3)
        .map(|j| want[j] + 0.3 * (best2[j] - want[j]))
        .collect();
    assert_eq!(g.goals, want2);
    assert_eq!(up.raised[2].old, want[2]);
    assert_eq!(g.raises, 2);
    assert_eq!(g.beaten_at, vec![Some(1), Some(2)]);
}

#[test]
fn open_ended_tug_raises_each_goal_by_its_fixed_increment() {
    let mut g = at_last_level();
    let raise = GoalRaise::Fixed {
        increments: vec![10.0, 2.0, 0.0],
    };
    let up = g.advance(&[60.0, -10.0, 600.0], &[99.0; 3], Some(&raise), 1.0, 2);
    assert_eq!(g.goals, vec![60.0, -18.0, 540.0]);
    assert_eq!(up.raised.len(), 3);
    assert_eq!(g.averages, vec![0.0, -50.0, 0.0]);
    // Next generation, alpha 1: r = x = goals: all achieved again, another raise.
    let up = g.advance(&[60.0, -18.0, 540.0], &[99.0; 3], Some(&raise), 1.0, 3);
    assert!(!up.level_beaten);
    assert_eq!(g.goals, vec![70.0, -16.0, 540.0]);
    assert_eq!(up.raised[0].old, 60.0);
    assert_eq!(g.raises, 2);
    assert_eq!(g.beaten_at, vec![Some(1), Some(2)]);
}

#[test]
fn an_open_ended_run_goes_on_after_the_last_level_and_logs_every_goal_raise() {
    init_threads(2);
    // Goals at the minimums: each level is beaten at once, then goals rise.
    let c = small(
        "teams: homogeneous, selection: nsga2, tug: open_ended(), battle: (steps: 60, goals: (damage_dealt: 0.0, damage_received: -50.0, time_alive: 0.0))",
    );
    let dir = tmp("open");
    let o = start(&c, &dir, &RunOptions::default()).unwrap();
    assert!(o.finished);
    assert_eq!(o.state.generation, c.generations, "ran to the cap");
    assert!(o.state.goals.success);
    assert!(o.state.goals.raises >= 1);
    let gens = read_csv(&dir.join("generations.csv"));
    let goals = read_csv(&dir.join("goals.csv"));
    assert_eq!(
        goals.header,
        vec!["generation", "objective", "old_goal", "new_goal"]
    );
    assert_eq!(goals.rows.len() as u32, 3 * o.state.goals.raises);
    let names = ["damage_dealt", "damage_received", "time_alive"];
    let mut current = [0.0, -50.0, 0.0];
    for row in &goals.rows {
        let g: usize = row[0].parse().unwrap();
        let j = names.iter().position(|n| *n == row[1]).unwrap();
        let old: f64 = row[2].parse().unwrap();
        let new: f64 = row[3].parse().unwrap();
        assert_eq!(old, current[j], "old goal is the previous new goal");
        // The best parent's score of that generation is its row's maximum.
        let best = gens.get(g, &format!("{}_max", names[j]));
        assert_eq!(new, old + 0.3 * (best - old), "generation {g} {}", names[j]);
        // The generation judged against the old goal; the next one against the new.
        assert_eq!(gens.get(g, &format!("{}_goal", names[j])), old);
        if g < c.generations as usize {
            assert_eq!(gens.get(g + 1, &format!("{}_goal", names[j])), new);
        }
        current[j] = new;
    }
    assert_eq!(o.state.goals.goals, current.to_vec());
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- behavioural diversity

/// A genome with one mode (turn = node 38, thrust = node 39) and the given links
/// `(source, target, weight)`.
fn tiny(links: &[(u32, u32, f32)]) -> Genome {
    let mut nodes: Vec<NodeGene> = (0..N_INPUTS as u32)
        .map(|id| NodeGene {
            id,
            kind: NodeKind::Input,
        })
        .collect();
    for id in [38, 39] {
        nodes.push(NodeGene {
            id,
            kind: NodeKind::Output,
        });
    }
    Genome {
        nodes,
        links: links
            .iter()
            .enumerate()
            .map(|(i, &(source, target, weight))| LinkGene {
                innovation: i as u64,
                source,
                target,
                weight,
                enabled: true,
            })
            .collect(),
        modes: vec![ModeDesc {
            turn: 38,
            thrust: 39,
            preference: None,
        }],
        arbitration: Default::default(),
    }
}

#[test]
fn behavioural_diversity_of_hand_made_networks_matches_a_computation_by_hand() {
    // A: constant outputs tanh(0.5), tanh(-0.5). B: turn follows flag input 3, thrust 0.
    // C: turn has a self-link (memory from a reset state), thrust follows angle input 1.
    let a = tiny(&[(0, 38, 0.5), (0, 39, -0.5)]);
    let b = tiny(&[(3, 38, 1.0)]);
    let c = tiny(&[(0, 38, 0.4), (38, 38, 0.8), (1, 39, -1.0)]);
    let mean = small("teams: homogeneous, selection: nsga2, diversity: behaviour()");
    let generation = 3;
    let syl = syllabus(mean.seed, generation, 10);
    let mut ba = Vec::new();
    let mut bb = Vec::new();
    let mut bc = Vec::new();
    let mut c_turn = 0.0f32;
    for v in &syl {
        ba.extend([tanh(0.5) as f64, tanh(-0.5) as f64]);
        bb.extend([tanh(v[3]) as f64, 0.0]);
        // The engine adds each link with one rounding (`mul_add`).
        c_turn = tanh(0.8f32.mul_add(c_turn, 0.4));
        bc.extend([c_turn as f64, tanh(-v[1]) as f64]);
    }
    let dist = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .map(|(p, q)| (p - q) * (p - q))
            .sum::<f64>()
            .sqrt()
    };
    let (ab, ac, bc_) = (dist(&ba, &bb), dist(&ba, &bc), dist(&bb, &bc));
    let got = pool_diversity(&mean, &[&a, &b, &c], generation)
        .unwrap()
        .unwrap();
    let want = [(ab + ac) / 2.0, (ab + bc_) / 2.0, (ac + bc_) / 2.0];
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-9, "{got:?} vs {want:?}");
    }
    let near = small(
        "teams: homogeneous, selection: nsga2, diversity: behaviour(syllabus: 10, distance: nearest)",
    );
    let got = pool_diversity(&near, &[&a, &b, &c], generation)
        .unwrap()
        .unwrap();
    let want = [ab.min(ac), ab.min(bc_), ac.min(bc_)];
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-9, "{got:?} vs {want:?}");
    }
    // Identical networks are at distance 0; no diversity objective: nothing to compute.
    let same = pool_diversity(&mean, &[&a, &a.clone()], generation)
        .unwrap()
        .unwrap();
    assert_eq!(same, vec![0.0, 0.0]);
    let off = small("teams: homogeneous, selection: nsga2");
    assert_eq!(pool_diversity(&off, &[&a], generation).unwrap(), None);
    assert_eq!(
        mean.diversity,
        Diversity::Behaviour {
            syllabus: 10,
            distance: DiversityDistance::Mean
        }
    );
}

#[test]
fn diversity_is_an_extra_objective_after_the_task_objectives_and_is_logged() {
    init_threads(2);
    let c = small(
        "teams: homogeneous, selection: z_scores(weights: [2.0, 1.0, 0.5, 1.0]), tug: on, diversity: behaviour()",
    );
    assert_eq!(
        c.objective_names(),
        vec!["damage_dealt", "damage_received", "time_alive", "diversity"]
    );
    let dir = tmp("div");
    let o = start(&c, &dir, &RunOptions::default()).unwrap();
    for p in &o.state.parents {
        assert_eq!(p.scores.len(), 4);
        assert!(p.scores[3] >= 0.0 && p.scores[3].is_finite());
    }
    let gens = read_csv(&dir.join("generations.csv"));
    for g in 0..=c.generations as usize {
        assert_eq!(gens.get(g, "diversity_active"), 1.0);
        assert!(gens.get(g, "diversity_max") >= gens.get(g, "diversity_min"));
        assert_eq!(gens.cell(g, "diversity_goal"), "");
    }
    let scores = std::fs::read_to_string(dir.join("parents/scores.csv")).unwrap();
    assert!(scores.starts_with("parent,damage_dealt,damage_received,time_alive,diversity\n"));
    assert!(dir.join("best_diversity.ron").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------- subpopulations

#[test]
fn every_subpopulation_member_plays_the_configured_number_of_teams_with_random_partners() {
    init_threads(2);
    let c = cfg(
        "(seed: 4, population: 16, evaluations: 5, teams: subpopulations, selection: nsga2, battle: (steps: 30))",
    );
    let teams = make_teams(&c, 16, 2).unwrap();
    assert_eq!(teams.len(), 5 * 4);
    let mut plays = [0; 16];
    for t in &teams {
        for (slot, &m) in t.iter().enumerate() {
            assert_eq!(
                m / 4,
                slot,
                "slot {slot} takes a member of subpopulation {slot}"
            );
            plays[m] += 1;
        }
    }
    assert_eq!(plays, [5; 16]);
    // Partners are random: member 0 does not always meet the same team.
    let partners: std::collections::HashSet<[usize; 4]> =
        teams.iter().filter(|t| t[0] == 0).copied().collect();
    assert!(partners.len() > 1);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let mut innov = Innovations::new(N_INPUTS);
    let genomes: Vec<Genome> = (0..16)
        .map(|_| {
            Genome::feature_selective(N_INPUTS, 1, false, Default::default(), &mut rng, &mut innov)
        })
        .collect();
    let refs: Vec<&Genome> = genomes.iter().collect();
    let ev = evaluate(&c, &refs, 0.0, 2, true).unwrap();
    assert_eq!(ev.trials, vec![5; 16]);
    assert_eq!(ev.episodes, 5 * 4);
    assert!(make_teams(&c, 10, 2).is_err());
}

#[test]
fn subpopulations_are_selected_separately_on_their_own_members_scores() {
    let c = cfg("(population: 8, teams: subpopulations, selection: nsga2)");
    // A pool of 16 in 4 blocks of 4 (parents then children of each subpopulation). Block s
    // scores 100 s plus a member's own value, so one global selection would keep block 3 only.
    let own = [
        [3.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [2.0, 2.0, 0.0],
        [0.0, 0.0, 0.0],
    ];
    let scores: Vec<Vec<f64>> = (0..16)
        .map(|i| {
            own[i % 4]
                .iter()
                .map(|v| v + 100.0 * (i / 4) as f64)
                .collect()
        })
        .collect();
    let active = [true; 3];
    let kept = select(&c, &scores, &active, 8);
    let global = survive(&c.selection, &scores, &active, 8);
    assert!(
        global.iter().all(|&i| i >= 8),
        "global keeps the best blocks"
    );
    // Each block keeps 2 of its own: its non-dominated pair (member 0 and 2).
    assert_eq!(kept.len(), 8);
    for s in 0..4 {
        let mut block: Vec<usize> = kept[2 * s..2 * s + 2].to_vec();
        block.sort();
        assert_eq!(block, vec![4 * s, 4 * s + 2], "subpopulation {s}");
    }
    // z-scores too.
    let z = cfg(
        "(population: 8, teams: subpopulations, selection: z_scores(weights: [1.0, 1.0, 1.0]))",
    );
    let kept = select(&z, &scores, &active, 8);
    for s in 0..4 {
        assert!(kept[2 * s..2 * s + 2].iter().all(|&i| i / 4 == s));
    }
}

#[test]
fn a_subpopulation_run_keeps_every_lineage_in_its_own_subpopulation() {
    init_threads(2);
    for children in ["clone_each", "tournament"] {
        let c = small(&format!(
            "teams: subpopulations, selection: nsga2, tug: on, children: {children}, parents: {}",
            if children == "tournament" {
                "reevaluate"
            } else {
                "keep"
            }
        ));
        let (mut st, _) = RunState::initial(&c, true).unwrap();
        // Initial genome i has outputs 38 + 2i and 39 + 2i, and every descendant keeps them.
        let origin = |g: &Genome| (g.modes[0].turn as usize - N_INPUTS) / 2;
        for _ in 0..5 {
            st.step(&c, true).unwrap();
            assert_eq!(st.parents.len(), 8);
            for (i, p) in st.parents.iter().enumerate() {
                assert_eq!(origin(&p.genome) / 2, i / 2, "{children}: parent {i}");
            }
        }
    }
}

// ---------------------------------------------------------------- records, determinism, resume

#[test]
fn generations_csv_records_the_mask_used_in_each_generations_selection() {
    init_threads(2);
    // Easy goals so that objectives switch off and on within a short run.
    let c = small(
        "generations: 12, teams: homogeneous, selection: nsga2, tug: on, alpha: 0.5, battle: (steps: 60, goals: (damage_dealt: 0.0, damage_received: -12.0, time_alive: 58.0))",
    );
    let dir = tmp("mask");
    start(&c, &dir, &RunOptions::default()).unwrap();
    let gens = read_csv(&dir.join("generations.csv"));
    let names = ["damage_dealt", "damage_received", "time_alive"];
    let mut switched = false;
    let last = gens.rows.len() - 1;
    for g in 0..=last {
        let achieved: Vec<bool> = names
            .iter()
            .map(|n| gens.get(g, &format!("{n}_achieved")) == 1.0)
            .collect();
        let active: Vec<bool> = names
            .iter()
            .map(|n| gens.get(g, &format!("{n}_active")) == 1.0)
            .collect();
        if g == 0 {
            assert_eq!(active, vec![true; 3], "generation 0 selects nothing");
        }
        if g < last {
            let next: Vec<bool> = names
                .iter()
                .map(|n| gens.get(g + 1, &format!("{n}_active")) == 1.0)
                .collect();
            let want: Vec<bool> = if achieved.iter().all(|&a| a) {
                vec![true; 3]
            } else {
                achieved.iter().map(|&a| !a).collect()
            };
            assert_eq!(next, want, "generation {}", g + 1);
            switched |= next.contains(&false);
        }
    }
    assert!(switched, "some objective was switched off in this run");
    let _ = std::fs::remove_dir_all(&dir);
}

fn feature_configs() -> Vec<RunConfig> {
    vec![
        small("teams: homogeneous, selection: nsga2, tug: on, diversity: behaviour()"),
        small(
            "teams: heterogeneous, selection: z_scores(weights: [2.0, 1.0, 0.5]), tug: on, children: tournament",
        ),
        small(
            "teams: subpopulations, selection: nsga2, tug: on, diversity: behaviour(distance: nearest)",
        ),
        small(
            "teams: homogeneous, selection: nsga2, tug: open_ended(raise: fixed(increments: [1.0, 1.0, 5.0])), battle: (steps: 60, goals: (damage_dealt: 0.0, damage_received: -50.0, time_alive: 0.0))",
        ),
    ]
}

#[test]
fn same_seed_gives_byte_identical_runs_with_one_and_two_threads_with_tug_diversity_and_subpopulations()
 {
    init_threads(2);
    for (k, c) in feature_configs().iter().enumerate() {
        let a = tmp(&format!("one-{k}"));
        let b = tmp(&format!("two-{k}"));
        let opts = |parallel| RunOptions {
            parallel,
            ..Default::default()
        };
        start(c, &a, &opts(false)).unwrap();
        start(c, &b, &opts(true)).unwrap();
        let fa = files(&a);
        assert!(fa.iter().any(|(n, _)| n == "goals.csv"));
        assert_eq!(fa, files(&b), "config {k}");
        let _ = std::fs::remove_dir_all(&a);
        let _ = std::fs::remove_dir_all(&b);
    }
}

#[test]
fn resume_after_a_stop_equals_an_uninterrupted_run_with_tug_on() {
    init_threads(2);
    for (k, c) in feature_configs().iter().enumerate() {
        let whole = tmp(&format!("whole-{k}"));
        let parts = tmp(&format!("parts-{k}"));
        start(
            c,
            &whole,
            &RunOptions {
                parallel: true,
                ..Default::default()
            },
        )
        .unwrap();
        let o = start(
            c,
            &parts,
            &RunOptions {
                parallel: true,
                stop_after: Some(2),
                ..Default::default()
            },
        )
        .unwrap();
        assert!(!o.finished);
        // Rows written after the last checkpoint (as if killed in between) are cut off.
        for (file, torn) in [("generations.csv", "99,torn row"), ("goals.csv", "99,torn")] {
            let p = parts.join(file);
            let mut text = std::fs::read_to_string(&p).unwrap();
            text.push_str(torn);
            std::fs::write(&p, text).unwrap();
        }
        let o = resume(
            &parts,
            &RunOptions {
                parallel: false,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(o.finished);
        assert_eq!(files(&whole), files(&parts), "config {k}");
        let _ = std::fs::remove_dir_all(&whole);
        let _ = std::fs::remove_dir_all(&parts);
    }
}

// ---------------------------------------------------------------- configuration

#[test]
fn objective_management_errors_name_the_field() {
    let bad = [
        (
            "(teams: subpopulations, selection: nsga2, population: 10)",
            "population",
        ),
        (
            "(teams: homogeneous, selection: nsga2, tug: open_ended(raise: toward_best(fraction: 1.5)))",
            "tug.raise.fraction",
        ),
        (
            "(teams: homogeneous, selection: nsga2, tug: open_ended(raise: fixed(increments: [1.0])))",
            "tug.raise.increments",
        ),
        (
            "(teams: homogeneous, selection: nsga2, tug: open_ended(raise: fixed(increments: [1.0, -1.0, 2.0])))",
            "tug.raise.increments[1]",
        ),
        (
            "(teams: homogeneous, selection: nsga2, diversity: behaviour(syllabus: 0))",
            "diversity.syllabus",
        ),
        (
            "(teams: homogeneous, selection: z_scores(weights: [2.0, 1.0, 0.5]), diversity: behaviour())",
            "selection.weights",
        ),
    ];
    for (text, field) in bad {
        let c: RunConfig = ron::from_str(text).unwrap();
        let e = c.validate().unwrap_err();
        assert_eq!(e.field, field, "{text}");
    }
    let c: RunConfig =
        ron::from_str("(teams: homogeneous, selection: nsga2, tug: open_ended())").unwrap();
    assert_eq!(
        c.tug,
        Tug::OpenEnded {
            raise: GoalRaise::TowardBest { fraction: 0.3 }
        }
    );
    assert!(
        ron::from_str::<RunConfig>("(teams: homogeneous, selection: nsga2, tug: sometimes)")
            .is_err()
    );
    assert_eq!(
        small("teams: subpopulations, selection: nsga2").teams,
        Teams::Subpopulations
    );
}

#[test]
fn the_objective_management_seed_configs_load() {
    for name in [
        "battle-homo-tug",
        "battle-hetero-tug",
        "battle-homo-nsga2-diversity",
        "battle-hetero-subpops",
        "battle-homo-open-tug",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("configs/seed/{name}.ron"));
        let c = RunConfig::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("//"), "{name} opens with a comment line");
        assert_eq!(c.population, 52);
    }
}

// ---------------------------------------------------------------- helpers

struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Csv {
    fn cell(&self, row: usize, col: &str) -> &str {
        let j = self
            .header
            .iter()
            .position(|h| h == col)
            .unwrap_or_else(|| panic!("no column {col}"));
        &self.rows[row][j]
    }
    fn get(&self, row: usize, col: &str) -> f64 {
        self.cell(row, col).parse().unwrap()
    }
}

fn read_csv(path: &Path) -> Csv {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let split = |l: &str| l.split(',').map(str::to_string).collect::<Vec<_>>();
    Csv {
        header: split(lines.next().unwrap()),
        rows: lines.map(split).collect(),
    }
}

#[test]
fn a_run_whose_node_ids_run_out_stops_before_playing_a_repeated_id() {
    let c = small("teams: homogeneous, selection: nsga2, mutation: (splice: 1.0)");
    let (mut st, _) = RunState::initial(&c, false).unwrap();
    // Room for a few more ids, fewer than the splices of one generation of 8 children.
    st.innovations.next_node = Innovations::NODE_ROOM - 3;
    let parents: Vec<Genome> = st.parents.iter().map(|p| p.genome.clone()).collect();
    let err = st.step(&c, false).unwrap_err().to_string();
    assert!(err.contains("node ids are exhausted"), "{err}");
    // Nothing was selected: the parents are those of the generation before.
    let after: Vec<Genome> = st.parents.iter().map(|p| p.genome.clone()).collect();
    assert_eq!(after, parents);
    // The counter never wraps round to ids already used.
    let mut innov = Innovations {
        next_node: u32::MAX - 1,
        next_link: u64::MAX - 1,
    };
    let mut g = parents[0].clone();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    for _ in 0..4 {
        g.mutate(&c.mutation, &[1], &mut rng, &mut innov);
    }
    assert_eq!(innov.next_node, u32::MAX);
    assert!(innov.exhausted().is_some());
    // Well within room, nothing is reported.
    assert!(Innovations::new(N_INPUTS).exhausted().is_none());
}

#[test]
fn a_homogeneous_genome_gets_the_team_s_scores_whatever_credit_says() {
    let team = small("teams: homogeneous, selection: nsga2, credit: team");
    let own = small("teams: homogeneous, selection: nsga2, credit: own");
    let scores = |c: &RunConfig| -> Vec<Vec<f64>> {
        let (st, _) = RunState::initial(c, false).unwrap();
        st.parents.iter().map(|p| p.scores.clone()).collect()
    };
    assert_eq!(scores(&team), scores(&own));
    // Heterogeneous members are credited with their own scores: there it matters.
    let team = small("teams: heterogeneous, selection: nsga2, credit: team");
    let own = small("teams: heterogeneous, selection: nsga2, credit: own");
    assert_ne!(scores(&team), scores(&own));
}
