//! The behaviour detectors on hand-written policies played in the world: for each behaviour a
//! scripted monster policy that does it is detected, and one that does not is not. The
//! thresholds are the detectors' own (`mmevo::behaviours::detect`, docs/behaviours.md).
//!
//! A policy is a function of what a monster's sensors could see (the episode's row at the start
//! of the step) to its turn and thrust. It reaches the world through a registered sensor that
//! writes every policy's `atanh(turn)` and `atanh(thrust)` as inputs, and a network per policy
//! that links its two inputs to its two outputs with weight 1, so the outputs are the policy's
//! (`tanh(atanh(x)) = x`). Policies that remember (taking turns) keep their state per episode,
//! keyed by its seed.

mod common;

use common::{mmevo, tmp};
use mmevo::behaviours::{Behaviour, census};
use mmevo::world::geometry::{angle_of, bearing, wrap};
use mmevo::world::rules::network::{LinkDesc, ModeDesc, NetworkDesc, NodeDesc, NodeKind};
use mmevo::world::sensors::SenseContext;
use mmevo::world::{
    BattleConfig, CompiledNetwork, EpisodeSpec, ExtraSensor, N_INPUTS, Task, Trace, Vec2, run_batch,
};
use std::collections::HashMap;
use std::f32::consts::PI;
use std::sync::{Arc, Mutex};

/// The policies, by index: the order of their inputs in the script sensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Policy {
    /// Faces the fighter and backs away from it at full speed.
    Coward,
    /// Turns straight at the fighter and closes at full speed.
    Rusher,
    /// Closes on the fighter at 0.4 of full speed.
    Creeper,
    /// A constant turn of 0.3 at full thrust, whatever happens.
    Arc,
    /// Straight ahead at full thrust, whatever happens.
    Straight,
    /// The constant arc of `Arc`, turning the other way after each bat hit it takes.
    ArcFlip,
    /// The monster the fighter pursues backs away keeping the fighter 25 degrees to its left (so
    /// the line between them turns and its path curves); the others close on the fighter.
    Bait,
    /// The same, but the bait backs straight away (the fighter dead ahead: a straight path).
    StraightBait,
    /// Goes for the point just off the fighter's left front, hitting it there again and again.
    LeftSwiper,
    /// The same on the fighter's right front, where its swing starts.
    RightSwiper,
    /// The swipers' aim and timing, three hits on the left edge, then three on the right, and so
    /// on: chains of three on the left, but no side kept.
    Weaver,
    /// The swipers' timing aimed at the fighter's centre: head-on hits, as often left of its
    /// heading as right.
    HeadOn,
    /// One attacker at a time closes on the fighter while the others hold a ring out of its
    /// reach; after each hit the next monster counter-clockwise around the fighter attacks.
    TurnsCcw,
    /// The same, handing over clockwise.
    TurnsCw,
}

const POLICIES: [Policy; 14] = [
    Policy::Coward,
    Policy::Rusher,
    Policy::Creeper,
    Policy::Arc,
    Policy::Straight,
    Policy::ArcFlip,
    Policy::Bait,
    Policy::StraightBait,
    Policy::LeftSwiper,
    Policy::RightSwiper,
    Policy::Weaver,
    Policy::HeadOn,
    Policy::TurnsCcw,
    Policy::TurnsCw,
];

fn index(p: Policy) -> usize {
    POLICIES.iter().position(|&q| q == p).expect("a policy")
}

static SCRIPT: ExtraSensor = ExtraSensor {
    name: "behaviour_test_script",
    width: 2 * POLICIES.len(),
    sense: script_inputs,
};

/// Taking turns, per episode and direction: (seed, counter-clockwise) to the slot that attacks
/// now and the step it was last looked at.
type Turns = HashMap<(u64, bool), (usize, u32)>;
static TURNS: Mutex<Option<Turns>> = Mutex::new(None);

/// The turn command that heads toward bearing `b` (radians from the heading).
fn steer(cfg: &BattleConfig, b: f32) -> f32 {
    (b / cfg.turn_rate).clamp(-1.0, 1.0)
}

/// The fighter's target (battle.md): the nearest living monster in front, else the nearest.
fn fighter_target(c: &SenseContext) -> Option<usize> {
    let o = &c.row.opponent;
    let alive: Vec<usize> = (0..4).filter(|&j| c.row.monsters[j].alive).collect();
    let d = |j: usize| c.row.monsters[j].pos.distance(o.pos);
    let nearest = |v: &mut dyn Iterator<Item = usize>| v.min_by(|&a, &b| d(a).total_cmp(&d(b)));
    let mut front = alive
        .iter()
        .copied()
        .filter(|&j| bearing(o.pos, o.heading, c.row.monsters[j].pos).abs() < PI / 2.0);
    nearest(&mut front).or_else(|| nearest(&mut alive.iter().copied()))
}

/// Taking turns: the attacker now, handing over to the next living monster counter-clockwise
/// (or clockwise) around the fighter after the attacker's hit of the step before.
fn attacker(c: &SenseContext, ccw: bool) -> usize {
    let key = (c.row.seed, ccw);
    let mut all = TURNS.lock().unwrap_or_else(|e| e.into_inner());
    let map = all.get_or_insert_with(HashMap::new);
    let (mut who, mut at) = *map.get(&key).unwrap_or(&(usize::MAX, u32::MAX));
    let t = c.row.steps_run;
    if t == 0 || who == usize::MAX || at > t {
        // A new episode of this seed: slot 0 starts.
        who = 0;
        at = 0;
    }
    let o = c.row.opponent.pos;
    let angle = |j: usize| angle_of(c.row.monsters[j].pos - o);
    if at != t && (c.row.events.contact == Some(who as u8) || !c.row.monsters[who].alive) {
        let a0 = angle(who);
        let next = (0..4)
            .filter(|&j| j != who && c.row.monsters[j].alive)
            .min_by(|&a, &b| {
                let turn = |j: usize| {
                    let d = (angle(j) - a0).rem_euclid(2.0 * PI);
                    if ccw { d } else { 2.0 * PI - d }
                };
                turn(a).total_cmp(&turn(b))
            });
        if let Some(n) = next {
            who = n;
        }
    }
    map.insert(key, (who, t));
    who
}

/// Policy `p`'s turn and thrust for the monster of `c`.
fn act(p: Policy, c: &SenseContext) -> (f32, f32) {
    let cfg = c.cfg;
    let o = &c.row.opponent;
    let me = c.me;
    let to_fighter = bearing(me.pos, me.heading, o.pos);
    let d = me.pos.distance(o.pos);
    let reach = cfg.bat_length + cfg.radius;
    match p {
        Policy::Coward => (steer(cfg, to_fighter), -1.0),
        Policy::Rusher => (steer(cfg, to_fighter), 1.0),
        Policy::Creeper => (steer(cfg, to_fighter), 0.4),
        Policy::Arc => (0.3, 1.0),
        Policy::Straight => (0.0, 1.0),
        Policy::ArcFlip => {
            let hits_taken = c.row.damage_taken[c.slot] / cfg.damage;
            (if hits_taken % 2 == 0 { 0.3 } else { -0.3 }, 1.0)
        }
        Policy::Bait | Policy::StraightBait => {
            if fighter_target(c) == Some(c.slot) {
                let offset = if p == Policy::Bait {
                    25f32.to_radians()
                } else {
                    0.0
                };
                (steer(cfg, wrap(to_fighter - offset)), -1.0)
            } else {
                (steer(cfg, to_fighter), 1.0)
            }
        }
        Policy::LeftSwiper | Policy::RightSwiper | Policy::Weaver => {
            // Aims at the edge of the fighter on its left (right); the weaver's hits so far are
            // the team's (its teammates never hit).
            let hits = c.row.damage_dealt / cfg.damage;
            let left = match p {
                Policy::LeftSwiper => true,
                Policy::RightSwiper => false,
                _ => (hits / 3) % 2 == 0,
            };
            let side = if left { 1.0 } else { -1.0 };
            let a = o.heading + side * PI / 2.0;
            let spot = o.pos + Vec2::new(a.cos(), a.sin()) * cfg.radius;
            (steer(cfg, bearing(me.pos, me.heading, spot)), timed(c, d))
        }
        Policy::HeadOn => (steer(cfg, to_fighter), timed(c, d)),
        Policy::TurnsCcw | Policy::TurnsCw => {
            if attacker(c, p == Policy::TurnsCcw) == c.slot {
                (steer(cfg, to_fighter), timed(c, d))
            } else {
                // Hold a ring 20 beyond the bat's reach.
                (
                    steer(cfg, to_fighter),
                    ((d - reach - 20.0) / 4.0).clamp(-1.0, 1.0),
                )
            }
        }
    }
}

/// An attacker's thrust, timed by the swing: close in from afar; just outside the bat's reach,
/// back off while the bat is on its way to the front (phases 3 to 5, or 1 and 2 unless the
/// attacker is close enough to hit first); otherwise (the bat has passed, or the fighter is
/// knocked back, or the attacker is behind it) rush in.
fn timed(c: &SenseContext, d: f32) -> f32 {
    let cfg = c.cfg;
    let o = &c.row.opponent;
    let reach = cfg.bat_length + cfg.radius;
    let p = o.swing_phase;
    let in_front = bearing(o.pos, o.heading, c.me.pos).abs() < PI / 2.0 + 0.3;
    let bat_coming = o.knockback == 0
        && in_front
        && ((3..=5).contains(&p) || ((1..=2).contains(&p) && d > 3.0 * cfg.radius));
    if d <= reach + 10.0 && bat_coming {
        -1.0
    } else {
        1.0
    }
}

fn script_inputs(c: &SenseContext, out: &mut [f32]) {
    for (k, &p) in POLICIES.iter().enumerate() {
        let (turn, thrust) = act(p, c);
        let enc = |x: f32| x.clamp(-0.999_999, 0.999_999).atanh();
        out[2 * k] = enc(turn);
        out[2 * k + 1] = enc(thrust);
    }
}

/// The inputs the script sensor writes (registered once per process).
fn script_at() -> usize {
    mmevo::world::register_sensor(&SCRIPT).start
}

/// The network that plays policy `p`: its two script inputs linked to turn and thrust.
fn policy_network(p: Policy) -> NetworkDesc {
    let n_in = mmevo::world::n_inputs() as u32;
    let at = script_at() as u32 + 2 * index(p) as u32;
    let mut nodes: Vec<NodeDesc> = (0..n_in)
        .map(|id| NodeDesc {
            id,
            kind: NodeKind::Input,
        })
        .collect();
    nodes.extend([n_in, n_in + 1].map(|id| NodeDesc {
        id,
        kind: NodeKind::Output,
    }));
    NetworkDesc {
        nodes,
        links: vec![
            LinkDesc {
                source: at,
                target: n_in,
                weight: 1.0,
            },
            LinkDesc {
                source: at + 1,
                target: n_in + 1,
                weight: 1.0,
            },
        ],
        modes: vec![ModeDesc {
            turn: n_in,
            thrust: n_in + 1,
            preference: None,
        }],
        arbitration: Default::default(),
    }
}

/// Two modes over the Battle inputs: mode 0 rushes the fighter, mode 1 backs away from it; a
/// hidden node remembers a bat hit (input 4, "just received hit") and fades, and mode 1's
/// preference is up while it is high. With `switching` false, mode 1's preference never rises.
fn two_mode_network(switching: bool) -> NetworkDesc {
    let n_in = mmevo::world::n_inputs() as u32;
    let (hidden, turn, rush, back, p0, p1) =
        (n_in, n_in + 1, n_in + 2, n_in + 3, n_in + 4, n_in + 5);
    let mut nodes: Vec<NodeDesc> = (0..n_in)
        .map(|id| NodeDesc {
            id,
            kind: NodeKind::Input,
        })
        .collect();
    nodes.push(NodeDesc {
        id: hidden,
        kind: NodeKind::Hidden,
    });
    for id in [turn, rush, back, p0, p1] {
        nodes.push(NodeDesc {
            id,
            kind: NodeKind::Output,
        });
    }
    let link = |source: u32, target: u32, weight: f32| LinkDesc {
        source,
        target,
        weight,
    };
    let links = vec![
        // The memory of a hit: set by input 4, kept by its own link, fading.
        link(4, hidden, if switching { 5.0 } else { 0.0 }),
        link(hidden, hidden, 0.95),
        // Both modes steer at the fighter (input 2 is the bearing over pi).
        link(2, turn, 12.0),
        link(0, rush, 5.0),
        link(0, back, -5.0),
        // Mode 1 is preferred while the memory is above a quarter.
        link(hidden, p1, 4.0),
        link(0, p1, -1.0),
    ];
    NetworkDesc {
        nodes,
        links,
        modes: vec![
            ModeDesc {
                turn,
                thrust: rush,
                preference: Some(p0),
            },
            ModeDesc {
                turn,
                thrust: back,
                preference: Some(p1),
            },
        ],
        arbitration: Default::default(),
    }
}

/// `n` traced Fight episodes at `level` of the team `slots` (a network per slot), seeds
/// `first..first + n`.
fn play(nets: &[NetworkDesc], slots: [u32; 4], level: f32, first: u64, n: u64) -> Vec<Trace> {
    let cfg = BattleConfig::default();
    let all = mmevo::world::n_inputs();
    let compiled: Vec<CompiledNetwork> = nets
        .iter()
        .map(|d| d.compile(all).expect("a valid network"))
        .collect();
    let specs: Vec<EpisodeSpec> = (first..first + n)
        .map(|seed| EpisodeSpec {
            task: Task::Fight,
            level_speed: level,
            networks: slots,
            seed,
            trace: true,
        })
        .collect();
    let (outs, _) = run_batch(&cfg, Arc::new(compiled), &specs, false).expect("plays");
    outs.into_iter().map(|o| o.trace.expect("traced")).collect()
}

/// In how many of the episodes of policy `p` in all four slots `b` is seen.
fn seen(b: Behaviour, p: Policy, level: f32) -> usize {
    seen_in(b, &[policy_network(p)], [0; 4], level)
}

/// In how many of [`EPISODES`] episodes of the team `slots` of `nets` `b` is seen. Episodes of
/// the turn-taking policies use seeds of their own (their state is kept by seed, and every
/// policy is computed in every episode).
fn seen_in(b: Behaviour, nets: &[NetworkDesc], slots: [u32; 4], level: f32) -> usize {
    script_at();
    assert!(mmevo::world::n_inputs() > N_INPUTS);
    let cfg = BattleConfig::default();
    let first = if b == Behaviour::TakingTurns {
        TURN_SEEDS
    } else {
        1
    };
    play(nets, slots, level, first, EPISODES)
        .iter()
        .filter(|t| census(t, &cfg).has(b))
        .count()
}

const EPISODES: u64 = 10;
/// The first seed of the taking-turns tests' episodes; no other test plays these seeds.
const TURN_SEEDS: u64 = 1_000_000;

#[test]
fn cowardly_is_seen_in_monsters_that_back_away_and_not_in_rushers() {
    script_at();
    assert_eq!(seen(Behaviour::Cowardly, Policy::Coward, 1.0), 10);
    assert_eq!(seen(Behaviour::Cowardly, Policy::Rusher, 1.0), 0);
}

#[test]
fn aggressive_rushing_is_seen_in_rushers_and_not_in_cowards_or_creepers() {
    script_at();
    assert_eq!(seen(Behaviour::AggressiveRushing, Policy::Rusher, 1.0), 10);
    assert_eq!(seen(Behaviour::AggressiveRushing, Policy::Coward, 1.0), 0);
    assert_eq!(seen(Behaviour::AggressiveRushing, Policy::Creeper, 1.0), 0);
}

#[test]
fn baiting_is_seen_when_a_curving_bait_draws_the_fighter_and_not_otherwise() {
    script_at();
    let bait = seen(Behaviour::Baiting, Policy::Bait, 0.8);
    assert!(bait >= 8, "baiting seen in {bait} of {EPISODES}");
    assert_eq!(seen(Behaviour::Baiting, Policy::StraightBait, 0.8), 0);
    assert_eq!(seen(Behaviour::Baiting, Policy::Rusher, 0.8), 0);
    // The curving bait with teammates that never hit: no hit from behind, no baiting.
    let alone = [policy_network(Policy::Bait), policy_network(Policy::Coward)];
    assert_eq!(seen_in(Behaviour::Baiting, &alone, [0, 1, 1, 1], 0.8), 0);
}

#[test]
fn side_swipe_is_seen_in_hits_on_the_left_front_and_not_on_the_right_head_on_or_weaving() {
    script_at();
    // One swiper; the others keep out of its way.
    let team = |p: Policy| [policy_network(p), policy_network(Policy::Coward)];
    let left = seen_in(
        Behaviour::SideSwipe,
        &team(Policy::LeftSwiper),
        [0, 1, 1, 1],
        0.8,
    );
    // The scripted swiper's timing is not perfect: now and then the bat catches it between two
    // hits, which ends its chain; it keeps a chain of three in most episodes.
    assert!(left >= 6, "side-swipe seen in {left} of {EPISODES}");
    let right = seen_in(
        Behaviour::SideSwipe,
        &team(Policy::RightSwiper),
        [0, 1, 1, 1],
        0.8,
    );
    assert_eq!(right, 0);
    // Head-on hits at the fighter's centre fall on its heading line, either side by rounding;
    // at this level they would show side-swipe in 2 of the 10 episodes, were the offset not
    // required.
    let head_on = team(Policy::HeadOn);
    assert_eq!(
        seen_in(Behaviour::SideSwipe, &head_on, [0, 1, 1, 1], 0.8),
        0
    );
    // Three hits on the left edge, three on the right: at full speed it makes chains of three
    // on the left in 4 of the 10 episodes, but it keeps no side.
    let weaver = team(Policy::Weaver);
    assert_eq!(seen_in(Behaviour::SideSwipe, &weaver, [0, 1, 1, 1], 1.0), 0);
}

#[test]
fn taking_turns_is_seen_when_attackers_hand_over_counter_clockwise_and_not_clockwise() {
    script_at();
    let ccw = seen(Behaviour::TakingTurns, Policy::TurnsCcw, 0.8);
    assert!(ccw >= 8, "taking turns seen in {ccw} of {EPISODES}");
    assert_eq!(seen(Behaviour::TakingTurns, Policy::TurnsCw, 0.8), 0);
    assert_eq!(seen(Behaviour::TakingTurns, Policy::Rusher, 0.8), 0);
}

#[test]
fn fixed_curved_path_is_seen_in_a_constant_arc_and_not_in_lines_steering_or_reacting_to_hits() {
    script_at();
    assert_eq!(seen(Behaviour::FixedCurvedPath, Policy::Arc, 1.0), 10);
    assert_eq!(seen(Behaviour::FixedCurvedPath, Policy::Straight, 1.0), 0);
    assert_eq!(seen(Behaviour::FixedCurvedPath, Policy::Rusher, 1.0), 0);
    // The same arc, turning the other way after each bat hit: steady in most of its steps,
    // but it reacts to being hit.
    assert_eq!(seen(Behaviour::FixedCurvedPath, Policy::ArcFlip, 1.0), 0);
}

#[test]
fn mode_switching_is_seen_in_a_network_that_retreats_after_hits_and_not_in_one_mode() {
    script_at();
    let nets = [two_mode_network(true)];
    assert_eq!(seen_in(Behaviour::ModeSwitching, &nets, [0; 4], 1.0), 10);
    // The switches follow the hits that cause them.
    let cfg = BattleConfig::default();
    for t in play(&nets, [0; 4], 1.0, 1, 3) {
        let c = census(&t, &cfg);
        for m in c.modes.iter().filter(|m| m.switches > 0) {
            assert!(m.event_driven(), "{m:?}");
        }
    }
    assert_eq!(
        seen_in(
            Behaviour::ModeSwitching,
            &[two_mode_network(false)],
            [0; 4],
            1.0
        ),
        0
    );
    assert_eq!(seen(Behaviour::ModeSwitching, Policy::Rusher, 1.0), 0);
}

/// `mmevo behaviours` on a run, an experiment and a genome: the same bytes on 1 thread or 2,
/// every behaviour reported, the experiment's table per condition, pictures written, and bad
/// input refused with exit code 2 and what is allowed.
#[test]
fn behaviours_command_censuses_runs_experiments_and_genomes() {
    let dir = tmp("behaviours-cli");
    std::fs::create_dir_all(&dir).unwrap();
    let homo = dir.join("homo.ron");
    std::fs::write(
        &homo,
        "(name: \"H\", seed: 2, generations: 3, population: 8, teams: homogeneous, \
         selection: nsga2, fresh_episodes: 2, battle: (steps: 120))",
    )
    .unwrap();
    let hetero = dir.join("hetero.ron");
    std::fs::write(
        &hetero,
        "(name: \"E\", seed: 2, generations: 3, population: 8, teams: heterogeneous, \
         selection: nsga2, fresh_episodes: 2, battle: (steps: 120))",
    )
    .unwrap();
    let exp = dir.join("exp");
    let (code, _, err) = mmevo(&[
        "experiment",
        homo.to_str().unwrap(),
        hetero.to_str().unwrap(),
        "--runs",
        "2",
        "--out",
        exp.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let run = exp.join("homo/seed-1");
    let run = run.to_str().unwrap();
    let mut jsons = Vec::new();
    for threads in ["1", "2"] {
        let (code, text, err) = mmevo(&[
            "behaviours",
            "--run",
            run,
            "--episodes",
            "4",
            "--json",
            "--threads",
            threads,
        ]);
        assert_eq!(code, 0, "{err}");
        jsons.push(text);
    }
    assert_eq!(jsons[0], jsons[1], "the census on 1 thread and on 2");
    let v: serde_json::Value = serde_json::from_str(&jsons[0]).unwrap();
    // 4 parents' episodes and, for each of the 3 best genomes, 2.
    assert_eq!(v["episodes"].as_array().unwrap().len(), 4 + 3 * 2);
    assert_eq!(v["seen_in"].as_array().unwrap().len(), Behaviour::ALL.len());
    assert_eq!(v["level"], 0.0);
    let (code, text, err) = mmevo(&["behaviours", "--run", run, "--episodes", "4"]);
    assert_eq!(code, 0, "{err}");
    for b in Behaviour::ALL {
        assert!(text.contains(b.title()), "{b:?} in {text}");
    }
    let pictures = dir.join("pictures");
    let (code, text, err) = mmevo(&[
        "behaviours",
        "--experiment",
        exp.to_str().unwrap(),
        "--episodes",
        "4",
        "--quiet",
        "--pictures",
        pictures.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(text.contains("| H |") && text.contains("| E |"), "{text}");
    for line in text
        .lines()
        .filter(|l| l.starts_with("| H ") || l.starts_with("| E "))
    {
        assert_eq!(
            line.matches('|').count(),
            3 + Behaviour::ALL.len(),
            "{line}"
        );
    }
    for p in text.lines().filter(|l| l.trim_start().ends_with(".png")) {
        let (w, h, _) = common::png_pixels(std::path::Path::new(p.trim()));
        assert!(w > 100 && h > 100);
    }
    let genome = exp.join("homo/seed-1/best_damage_dealt.ron");
    let (code, text, err) = mmevo(&[
        "behaviours",
        "--genome",
        genome.to_str().unwrap(),
        "--episodes",
        "2",
        "--level",
        "0.5",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let g: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(g["episodes"].as_array().unwrap().len(), 8);
    assert_eq!(g["level"], 0.5);
    for (args, says) in [
        (vec!["behaviours", "--run", run, "--level", "1.5"], "level"),
        (vec!["behaviours", "--run", run, "--episodes", "0"], "1"),
        (
            vec!["behaviours", "--run", dir.to_str().unwrap()],
            "not a run folder",
        ),
        (
            vec!["behaviours", "--experiment", dir.to_str().unwrap()],
            "experiment.ron",
        ),
        (vec!["behaviours"], "required"),
    ] {
        let (code, _, err) = mmevo(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
