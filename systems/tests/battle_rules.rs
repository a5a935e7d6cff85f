//! One test per rule of `spec/battle.md`, each named after its rule.
//!
//! Pure rules are tested on hand-built rows and bodies with values worked out by hand (or by
//! the spec's formula written out again here, in f64). Whole-episode rules play short episodes
//! with hand-made networks whose behaviour is known in advance, and check the trace against
//! expectations derived from the spec, not from the engine's own code paths.

// Slot-indexed loops read closest to the spec's tables.
#![allow(clippy::needless_range_loop)]

use glam::Vec2;
use mmevo_systems::geometry::{angle_of, bearing, segment_meets_disc, segments_meet, unit, wrap};
use mmevo_systems::sensors::{all_inputs, flag_inputs, opponent_inputs};
use mmevo_systems::*;
use rand::SeedableRng;
use std::f32::consts::{FRAC_PI_2, PI, TAU};
use std::f64::consts::{PI as PI64, TAU as TAU64};
use std::sync::Arc;

// ---------------------------------------------------------------------------------------------
// Helpers: hand-built rows
// ---------------------------------------------------------------------------------------------

fn v(x: f32, y: f32) -> Vec2 {
    Vec2::new(x, y)
}

fn monster(x: f32, y: f32, heading: f32) -> MonsterView {
    MonsterView {
        pos: v(x, y),
        heading,
        alive: true,
        hp: 50,
        knockback: 0,
        invulnerable: false,
    }
}

fn dead(mut m: MonsterView) -> MonsterView {
    m.alive = false;
    m.hp = 0;
    m
}

/// A living monster far from everything of interest.
fn far(slot: usize) -> MonsterView {
    monster(1000.0 + 100.0 * slot as f32, 1000.0, 0.0)
}

fn opponent(x: f32, y: f32, heading: f32) -> OpponentView {
    OpponentView {
        pos: v(x, y),
        heading,
        hp: 50,
        knockback: 0,
        invulnerable: false,
        has_bat: true,
        swing_phase: 0,
        sweep: None,
    }
}

fn row(task: Task, monsters: [MonsterView; 4], mut opponent: OpponentView) -> EpisodeRow {
    opponent.has_bat = task == Task::Fight;
    EpisodeRow::new(task, monsters, opponent)
}

fn body_of(m: &MonsterView) -> Body {
    Body {
        pos: m.pos,
        heading: m.heading,
    }
}

fn inputs(cfg: &BattleConfig, r: &EpisodeRow, slot: usize) -> [f32; N_INPUTS] {
    all_inputs(cfg, r, slot, &body_of(&r.monsters[slot]))
}

#[track_caller]
fn close(got: f32, expected: f64, tol: f64, what: &str) {
    assert!(
        (got as f64 - expected).abs() <= tol,
        "{what}: got {got}, expected {expected}"
    );
}

/// Difference of two angles, wrapped, in f64.
fn angle_diff(a: f64, b: f64) -> f64 {
    w64(a - b).abs()
}

fn w64(a: f64) -> f64 {
    let x = a.rem_euclid(TAU64);
    if x > PI64 { x - TAU64 } else { x }
}

fn rng(seed: u64) -> rand_pcg::Pcg64Mcg {
    rand_pcg::Pcg64Mcg::seed_from_u64(seed)
}

/// The spec's ray angles, in input order.
const RAYS: [f64; 5] = [0.0, PI64 / 8.0, -PI64 / 8.0, PI64 / 4.0, -PI64 / 4.0];

fn u64v(a: f64) -> (f64, f64) {
    (a.cos(), a.sin())
}

// ---------------------------------------------------------------------------------------------
// Helpers: networks and episodes
// ---------------------------------------------------------------------------------------------

/// A one-mode network over the 38 inputs: output 38 is `turn`, output 39 `thrust`; each output
/// is `tanh` of the weighted inputs given (input 0 is the bias, so `(0, 20.0)` gives exactly 1).
fn net(turn: &[(u32, f32)], thrust: &[(u32, f32)]) -> CompiledNetwork {
    let mut nodes: Vec<NodeDesc> = (0..N_INPUTS as u32)
        .map(|id| NodeDesc {
            id,
            kind: NodeKind::Input,
        })
        .collect();
    for id in [38, 39] {
        nodes.push(NodeDesc {
            id,
            kind: NodeKind::Output,
        });
    }
    let mut links = Vec::new();
    for &(source, weight) in turn {
        links.push(LinkDesc {
            source,
            target: 38,
            weight,
        });
    }
    for &(source, weight) in thrust {
        links.push(LinkDesc {
            source,
            target: 39,
            weight,
        });
    }
    NetworkDesc {
        nodes,
        links,
        modes: vec![ModeDesc {
            turn: 38,
            thrust: 39,
            preference: None,
        }],
        arbitration: Arbitration::Preference,
    }
    .compile(N_INPUTS)
    .unwrap()
}

/// Outputs 0: the monster never moves on its own.
fn still() -> CompiledNetwork {
    net(&[], &[])
}

/// Thrust exactly 1, turn 0: the monster runs straight ahead.
fn charge() -> CompiledNetwork {
    net(&[], &[(0, 20.0)])
}

/// Full thrust, turning towards the opponent (input 2 is the angle to it).
fn homing() -> CompiledNetwork {
    net(&[(2, 6.0)], &[(0, 20.0)])
}

/// Full thrust and full turn: the monster runs in circles.
fn circling() -> CompiledNetwork {
    net(&[(0, 20.0)], &[(0, 20.0)])
}

/// Two modes, multitask (Fight drives with mode 0 = `charge`). Mode 1's turn output is a
/// recurrent accumulator `a = tanh(0.5 + a_prev)`, reported in the trace as outputs[2].
fn charge_with_memory() -> CompiledNetwork {
    let mut nodes: Vec<NodeDesc> = (0..N_INPUTS as u32)
        .map(|id| NodeDesc {
            id,
            kind: NodeKind::Input,
        })
        .collect();
    for id in 38..42 {
        nodes.push(NodeDesc {
            id,
            kind: NodeKind::Output,
        });
    }
    let link = |source, target, weight| LinkDesc {
        source,
        target,
        weight,
    };
    NetworkDesc {
        nodes,
        links: vec![link(0, 39, 20.0), link(0, 40, 0.5), link(40, 40, 1.0)],
        modes: vec![
            ModeDesc {
                turn: 38,
                thrust: 39,
                preference: None,
            },
            ModeDesc {
                turn: 40,
                thrust: 41,
                preference: None,
            },
        ],
        arbitration: Arbitration::Multitask,
    }
    .compile(N_INPUTS)
    .unwrap()
}

fn spec(task: Task, level: f32, networks: [u32; 4], seed: u64) -> EpisodeSpec {
    EpisodeSpec {
        task,
        level_speed: level,
        networks,
        seed,
        trace: true,
    }
}

fn play(
    cfg: &BattleConfig,
    nets: Vec<CompiledNetwork>,
    task: Task,
    level: f32,
    networks: [u32; 4],
    seed: u64,
) -> EpisodeOutcome {
    let (mut outs, _) = run_batch(
        cfg,
        Arc::new(nets),
        &[spec(task, level, networks, seed)],
        false,
    )
    .unwrap();
    outs.remove(0)
}

fn trace(o: &EpisodeOutcome) -> &Trace {
    o.trace.as_ref().expect("traced episode")
}

fn has(f: &Frame, kind: &str, slot: Option<u8>) -> bool {
    f.events.iter().any(|e| e.kind == kind && e.slot == slot)
}

fn contact(f: &Frame) -> Option<u8> {
    f.events
        .iter()
        .find(|e| e.kind == "contact_hit")
        .and_then(|e| e.slot)
}

fn mp(f: &Frame, s: usize) -> (f64, f64) {
    (f.monsters[s].x as f64, f.monsters[s].y as f64)
}

fn op(f: &Frame) -> (f64, f64) {
    (f.opponent.x as f64, f.opponent.y as f64)
}

fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
    ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
}

fn brg(p: (f64, f64), h: f64, q: (f64, f64)) -> f64 {
    w64((q.1 - p.1).atan2(q.0 - p.0) - h)
}

fn add(a: (f64, f64), b: (f64, f64), k: f64) -> (f64, f64) {
    (a.0 + k * b.0, a.1 + k * b.1)
}

#[track_caller]
fn close_pt(got: (f64, f64), expected: (f64, f64), tol: f64, what: &str) {
    assert!(
        dist(got, expected) <= tol,
        "{what}: got {got:?}, expected {expected:?}"
    );
}

/// Fight, fighter standing still (level 0), bat of length 0 (it only reaches monsters within
/// `r` of the fighter's centre), every monster running straight at it. Worked out by hand:
/// the monsters are at distance 60 - 2f in frame f; contacts at steps 20 (slot 0, a four-way
/// tie), 26 (slot 2), 40, 50, 60 (slot 0; the fifth hit kills: respawn), then 81 (slot 0) and
/// 87 (slot 2). Slot 3 drives with `charge_with_memory` (same motion).
fn fight_charge() -> EpisodeOutcome {
    let cfg = BattleConfig {
        bat_length: 0.0,
        steps: 100,
        ..Default::default()
    };
    play(
        &cfg,
        vec![charge(), charge_with_memory()],
        Task::Fight,
        0.0,
        [0, 0, 0, 1],
        1,
    )
}

/// Flight, prey standing still (level 0), every monster running straight at it. Contacts at
/// steps 20 (slot 0) and 26 (slot 2); the prey is pushed to x = -24 at step 27 while the
/// monsters' box is x in [-4, 4], grown to [-24, 24]: it escapes at step 27.
fn flight_charge() -> EpisodeOutcome {
    let cfg = BattleConfig {
        steps: 100,
        ..Default::default()
    };
    play(&cfg, vec![charge()], Task::Flight, 0.0, [0; 4], 1)
}

/// Lively episodes for the audits: homing and circling monsters against fighters and prey.
fn lively(task: Task) -> Vec<(BattleConfig, EpisodeOutcome, f32)> {
    let mut out = Vec::new();
    let cfg = BattleConfig::default();
    for (level, networks) in [
        (1.0, [0, 0, 0, 0]),
        (0.4, [0, 0, 0, 0]),
        (0.8, [1, 1, 1, 1]),
        (1.0, [0, 1, 2, 0]),
        (0.0, [0, 1, 0, 1]),
    ] {
        for seed in 0..3 {
            let o = play(
                &cfg,
                vec![homing(), circling(), still()],
                task,
                level,
                networks,
                seed,
            );
            out.push((cfg.clone(), o, level));
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// World and agents
// ---------------------------------------------------------------------------------------------

#[test]
fn world_parameters_default_to_the_spec_table() {
    let c = BattleConfig::default();
    assert_eq!(c.steps, 600);
    assert_eq!(c.radius, 10.0);
    assert_eq!(c.monster_speed, 2.0);
    close(c.turn_rate, PI64 / 12.0, 1e-7, "turn rate");
    assert_eq!(c.health, 50);
    assert_eq!(c.damage, 10);
    assert_eq!(c.knockback_steps, 5);
    assert_eq!(c.knockback_speed, 4.0);
    assert_eq!(c.spawn_distance, 60.0);
    assert_eq!(c.bat_length, 35.0);
    assert_eq!(c.swing_phases, 11);
    assert_eq!(c.ray_length, 40.0);
    close(c.ray_spacing, PI64 / 8.0, 1e-7, "ray spacing");
    assert_eq!(c.escape_margin, 20.0);
}

#[test]
fn monsters_start_on_their_slots_heading_at_the_opponent() {
    let cfg = BattleConfig::default();
    let expected = [(60.0, 0.0), (0.0, 60.0), (-60.0, 0.0), (0.0, -60.0)];
    let facing = [(-1.0, 0.0), (0.0, -1.0), (1.0, 0.0), (0.0, 1.0)];
    for s in 0..4 {
        let p = start_pos(&cfg, s);
        close_pt(
            (p.x as f64, p.y as f64),
            expected[s],
            1e-4,
            &format!("slot {s}"),
        );
        let h = start_heading(&cfg, s) as f64;
        close_pt(u64v(h), facing[s], 1e-6, &format!("slot {s} heading"));
    }
    // And in an episode: frame 0 holds the start of the trial.
    let o = play(&cfg, vec![still()], Task::Fight, 1.0, [0; 4], 3);
    let f0 = &trace(&o).frames[0];
    assert_eq!(f0.t, 0);
    close_pt(op(f0), (0.0, 0.0), 0.0, "opponent start");
    assert_eq!(f0.opponent.hp, 50);
    assert_eq!(f0.opponent.knockback, 0);
    assert_eq!(f0.opponent.swing_phase, 0);
    for s in 0..4 {
        let m = &f0.monsters[s];
        assert!(m.alive);
        assert_eq!(m.hp, 50);
        assert_eq!(m.knockback, 0);
        close_pt(mp(f0, s), expected[s], 1e-4, "monster start");
        close_pt(u64v(m.heading as f64), facing[s], 1e-6, "monster heading");
    }
}

#[test]
fn opponent_starts_at_origin_with_a_uniform_random_heading() {
    let cfg = BattleConfig {
        steps: 1,
        ..Default::default()
    };
    let n = 400;
    let specs: Vec<EpisodeSpec> = (0..n)
        .map(|i| spec(Task::Fight, 1.0, [0; 4], 1000 + i as u64))
        .collect();
    let (outs, _) = run_batch(&cfg, Arc::new(vec![still()]), &specs, false).unwrap();
    let mut quarters = [0usize; 4];
    let mut sum = 0.0f64;
    for o in &outs {
        let f0 = &trace(o).frames[0];
        assert_eq!((f0.opponent.x, f0.opponent.y), (0.0, 0.0));
        let h = f0.opponent.heading;
        assert!((0.0..TAU).contains(&h), "heading {h} outside [0, 2pi)");
        sum += h as f64;
        quarters[((h as f64 / (TAU64 / 4.0)) as usize).min(3)] += 1;
    }
    let mean = sum / n as f64;
    assert!((mean - PI64).abs() < 0.35, "mean heading {mean}");
    for q in quarters {
        assert!((60..=140).contains(&q), "quarters {quarters:?}");
    }
    // The same seed gives the same heading; the generator is the episode's own.
    let again = play(&cfg, vec![still()], Task::Fight, 1.0, [0; 4], 1000);
    assert_eq!(
        trace(&again).frames[0].opponent.heading,
        trace(&outs[0]).frames[0].opponent.heading
    );
}

#[test]
fn agents_pass_through_each_other() {
    // Monsters run straight through the opponent's start and through each other.
    let o = fight_charge();
    let tr = trace(&o);
    // Frame 30: all four monsters are at the origin, overlapping completely.
    for s in 0..4 {
        close_pt(mp(&tr.frames[30], s), (0.0, 0.0), 1e-3, "frame 30");
    }
    // ... and they carry on: slot 1 (from (0, 60), heading -y) is at (0, -10) in frame 35,
    // slot 0 (from (60, 0), heading -x) at (-10, 0).
    close_pt(mp(&tr.frames[35], 1), (0.0, -10.0), 1e-3, "slot 1 frame 35");
    close_pt(mp(&tr.frames[35], 0), (-10.0, 0.0), 1e-3, "slot 0 frame 35");
    // They passed through the fighter too: contact at step 20 with slot 0 at distance 18.
    close_pt(mp(&tr.frames[21], 0), (18.0, 0.0), 1e-3, "slot 0 frame 21");
    close_pt(mp(&tr.frames[22], 0), (16.0, 0.0), 1e-3, "slot 0 frame 22");
}

// ---------------------------------------------------------------------------------------------
// Motion
// ---------------------------------------------------------------------------------------------

fn act(turn: f32, thrust: f32) -> Action {
    Action {
        turn,
        thrust,
        mode: 0,
    }
}

#[test]
fn motion_turns_first_then_moves_along_the_new_heading() {
    let cfg = BattleConfig::default();
    let mut b = Body {
        pos: v(1.0, 2.0),
        heading: 0.0,
    };
    let mut kb = Knockback::default();
    move_body(&cfg, &mut b, &mut kb, &act(1.0, 1.0), 2.0);
    let h = PI64 / 12.0;
    close(b.heading, h, 1e-6, "heading");
    close_pt(
        (b.pos.x as f64, b.pos.y as f64),
        (1.0 + 2.0 * h.cos(), 2.0 + 2.0 * h.sin()),
        1e-5,
        "pos",
    );
    assert!(!kb.invulnerable);
    // Half turn, half thrust backward.
    let mut b = Body {
        pos: v(0.0, 0.0),
        heading: 1.0,
    };
    move_body(&cfg, &mut b, &mut kb, &act(0.5, -0.5), 2.0);
    let h = 1.0 + PI64 / 24.0;
    close(b.heading, h, 1e-6, "heading");
    close_pt(
        (b.pos.x as f64, b.pos.y as f64),
        (-h.cos(), -h.sin()),
        1e-5,
        "pos",
    );
}

#[test]
fn motion_turn_is_capped_at_turn_rate() {
    let cfg = BattleConfig::default();
    for (turn, expected) in [
        (1.0, PI64 / 12.0),
        (-1.0, -PI64 / 12.0),
        (0.25, PI64 / 48.0),
        (3.0, PI64 / 12.0),
        (-7.0, -PI64 / 12.0),
    ] {
        let mut b = Body {
            pos: Vec2::ZERO,
            heading: 0.0,
        };
        move_body(
            &cfg,
            &mut b,
            &mut Knockback::default(),
            &act(turn, 0.0),
            2.0,
        );
        close(b.heading, expected, 1e-6, &format!("turn {turn}"));
        assert_eq!(b.pos, Vec2::ZERO, "no thrust, no motion");
    }
    // A different turn rate is honoured.
    let cfg = BattleConfig {
        turn_rate: 0.5,
        ..Default::default()
    };
    let mut b = Body {
        pos: Vec2::ZERO,
        heading: 0.0,
    };
    move_body(&cfg, &mut b, &mut Knockback::default(), &act(2.0, 0.0), 2.0);
    close(b.heading, 0.5, 1e-6, "turn rate 0.5");
}

#[test]
fn motion_thrust_moves_forward_or_backward_at_top_speed() {
    let cfg = BattleConfig::default();
    for (thrust, dx) in [(1.0, 2.0), (-1.0, -2.0), (0.5, 1.0), (0.0, 0.0), (4.0, 2.0)] {
        let mut b = Body {
            pos: v(3.0, -1.0),
            heading: 0.0,
        };
        move_body(
            &cfg,
            &mut b,
            &mut Knockback::default(),
            &act(0.0, thrust),
            2.0,
        );
        close_pt(
            (b.pos.x as f64, b.pos.y as f64),
            (3.0 + dx, -1.0),
            1e-6,
            &format!("thrust {thrust}"),
        );
    }
    // In an episode: a charging monster covers 2 u per step.
    let o = fight_charge();
    let tr = trace(&o);
    for f in 0..20 {
        close_pt(
            mp(&tr.frames[f], 2),
            (-60.0 + 2.0 * f as f64, 0.0),
            1e-3,
            &format!("slot 2 frame {f}"),
        );
    }
}

#[test]
fn motion_heading_is_wrapped() {
    let cfg = BattleConfig::default();
    let mut b = Body {
        pos: Vec2::ZERO,
        heading: 3.1,
    };
    move_body(&cfg, &mut b, &mut Knockback::default(), &act(1.0, 0.0), 2.0);
    close(b.heading, 3.1 + PI64 / 12.0 - TAU64, 1e-5, "wrapped up");
    let mut b = Body {
        pos: Vec2::ZERO,
        heading: -3.1,
    };
    move_body(
        &cfg,
        &mut b,
        &mut Knockback::default(),
        &act(-1.0, 0.0),
        2.0,
    );
    close(b.heading, -3.1 - PI64 / 12.0 + TAU64, 1e-5, "wrapped down");
    // wrap maps into (-pi, pi].
    assert_eq!(wrap(PI), PI);
    assert_eq!(wrap(-PI), PI);
    close(wrap(5.0), 5.0 - TAU64, 1e-6, "wrap(5)");
}

#[test]
fn non_finite_outputs_count_as_0() {
    let cfg = BattleConfig::default();
    for (turn, thrust) in [
        (f32::NAN, f32::NAN),
        (f32::INFINITY, f32::NEG_INFINITY),
        (f32::NAN, 1.0),
        (1.0, f32::INFINITY),
    ] {
        let mut b = Body {
            pos: v(5.0, 5.0),
            heading: 0.5,
        };
        move_body(
            &cfg,
            &mut b,
            &mut Knockback::default(),
            &act(turn, thrust),
            2.0,
        );
        let t = if turn.is_finite() { turn as f64 } else { 0.0 };
        let th = if thrust.is_finite() {
            thrust as f64
        } else {
            0.0
        };
        let h = 0.5 + t * PI64 / 12.0;
        close(b.heading, h, 1e-6, &format!("heading ({turn}, {thrust})"));
        close_pt(
            (b.pos.x as f64, b.pos.y as f64),
            add((5.0, 5.0), u64v(h), 2.0 * th),
            1e-5,
            &format!("pos ({turn}, {thrust})"),
        );
    }
    assert_eq!(sanitize(f32::NAN), (0.0, true));
    assert_eq!(sanitize(f32::INFINITY), (0.0, true));
    assert_eq!(sanitize(f32::NEG_INFINITY), (0.0, true));
    assert_eq!(sanitize(0.25), (0.25, false));
}

#[test]
fn opponent_speed_is_level_speed_times_monster_speed() {
    let cfg = BattleConfig {
        steps: 6,
        ..Default::default()
    };
    for level in [0.0f32, 0.4, 0.8, 0.9, 0.95, 1.0] {
        for task in [Task::Fight, Task::Flight] {
            let o = play(&cfg, vec![still()], task, level, [0; 4], 5);
            let tr = trace(&o);
            assert!(tr.frames.len() >= 6);
            for t in 0..5 {
                let step = dist(op(&tr.frames[t]), op(&tr.frames[t + 1]));
                close(
                    step as f32,
                    2.0 * level as f64,
                    1e-4,
                    &format!("{task:?} level {level} step {t}"),
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Damage, knockback, death and respawn
// ---------------------------------------------------------------------------------------------

#[test]
fn bat_hit_deals_damage_and_knocks_the_monster_back_facing_the_fighter() {
    let cfg = BattleConfig::default();
    let mut r = row(
        Task::Fight,
        [far(0), monster(30.0, 30.0, 0.0), far(2), far(3)],
        opponent(0.0, 0.0, 1.0),
    );
    r.events.bat_hit[1] = true;
    let mut b = Body {
        pos: v(30.0, 30.0),
        heading: 0.0,
    };
    let mut hp = Health(50);
    let mut kb = Knockback::default();
    let mut state = vec![0.3; 4];
    let mut rec = MonsterRecord::default();
    take_hit_one(&cfg, &r, 1, &mut b, &mut hp, &mut kb, &mut state, &mut rec);
    assert_eq!(hp.0, 40);
    assert_eq!(rec.damage_taken, 10);
    assert_eq!(kb.counter, 5);
    close(
        b.heading,
        -3.0 * PI64 / 4.0,
        1e-6,
        "faces the fighter's centre",
    );
    assert_eq!(b.pos, v(30.0, 30.0), "the hit itself does not move it");
    assert_eq!(state, vec![0.3; 4], "no respawn: state kept");
    // A monster not hit is untouched.
    let mut b2 = Body {
        pos: v(1000.0, 1000.0),
        heading: 0.0,
    };
    let mut hp2 = Health(50);
    let mut kb2 = Knockback::default();
    take_hit_one(
        &cfg,
        &r,
        0,
        &mut b2,
        &mut hp2,
        &mut kb2,
        &mut state,
        &mut MonsterRecord::default(),
    );
    assert_eq!((hp2.0, kb2.counter, b2.heading), (50, 0, 0.0));
}

#[test]
fn knocked_back_agent_is_pushed_backward_for_5_steps_ignoring_its_controller() {
    let cfg = BattleConfig::default();
    let mut b = Body {
        pos: v(0.0, 0.0),
        heading: FRAC_PI_2,
    };
    let mut kb = Knockback {
        counter: 5,
        invulnerable: false,
    };
    let a = act(1.0, 1.0);
    for k in 1..=5 {
        move_body(&cfg, &mut b, &mut kb, &a, 2.0);
        assert!(kb.invulnerable, "step {k}");
        assert_eq!(kb.counter, 5 - k as u8);
        close(b.heading, FRAC_PI_2 as f64, 1e-7, "heading kept");
        close_pt(
            (b.pos.x as f64, b.pos.y as f64),
            (0.0, -4.0 * k as f64),
            1e-4,
            &format!("push {k}"),
        );
    }
    // Sixth step: back in control.
    move_body(&cfg, &mut b, &mut kb, &a, 2.0);
    assert!(!kb.invulnerable);
    let h = FRAC_PI_2 as f64 + PI64 / 12.0;
    close(b.heading, h, 1e-6, "turns again");
    close_pt(
        (b.pos.x as f64, b.pos.y as f64),
        add((0.0, -20.0), u64v(h), 2.0),
        1e-4,
        "moves again",
    );
}

#[test]
fn knocked_back_opponent_is_pushed_backward_4_units_for_5_steps() {
    let o = fight_charge();
    let tr = trace(&o);
    // Contact by slot 0 (at (18, 0)) at step 20: the fighter faces +x, then is pushed to -x.
    assert_eq!(contact(&tr.frames[20]), Some(0));
    close(
        tr.frames[21].opponent.heading,
        0.0,
        1e-5,
        "faces the monster",
    );
    for k in 0..=5 {
        let f = &tr.frames[21 + k];
        assert_eq!(f.opponent.knockback, 5 - k as u8, "frame {}", 21 + k);
        close_pt(
            op(f),
            (-4.0 * k as f64, 0.0),
            1e-3,
            &format!("frame {}", f.t),
        );
        close(f.opponent.heading, 0.0, 1e-5, "heading held while pushed");
    }
    // Level 0: once back in control it stays where it was pushed to.
    close_pt(op(&tr.frames[27]), (-20.0, 0.0), 1e-3, "frame 27");
    assert_eq!(tr.frames[26].opponent.hp, 40);
}

#[test]
fn knocked_back_agent_is_invulnerable() {
    let cfg = BattleConfig::default();
    // A monster invulnerable this step is not hit by a sweep over it; the next one is.
    let mut o = opponent(0.0, 0.0, 0.0);
    o.sweep = Some((4, 5));
    let mut m0 = monster(30.0, -2.0, 0.0);
    m0.invulnerable = true;
    m0.knockback = 4;
    let r = row(
        Task::Fight,
        [m0, monster(30.0, 2.0, 0.0), far(2), far(3)],
        o,
    );
    let mut body = Body {
        pos: Vec2::ZERO,
        heading: 0.0,
    };
    let ev = strike_one(
        &cfg,
        &r,
        &mut body,
        &mut Health(50),
        &mut Knockback::default(),
        Some(&mut Swing {
            phase: 5,
            sweep: Some((4, 5)),
        }),
        &mut rng(1),
    );
    assert_eq!(ev.bat_hit, [false, true, false, false]);
    // An invulnerable opponent takes no contact hit from an overlapping monster in control.
    let r = row(
        Task::Fight,
        [monster(5.0, 0.0, PI), far(1), far(2), far(3)],
        opponent(0.0, 0.0, 0.0),
    );
    let mut hp = Health(50);
    let mut kb = Knockback {
        counter: 3,
        invulnerable: true,
    };
    let ev = strike_one(&cfg, &r, &mut body, &mut hp, &mut kb, None, &mut rng(1));
    assert_eq!(ev.contact, None);
    assert_eq!(hp.0, 50);
    assert_eq!(kb.counter, 3);
    // In an episode (Flight charge): during steps 21-25 slot 2 overlaps the pushed prey
    // (distance 12) but the prey is knocked back, so no contact until step 26.
    let o = flight_charge();
    let tr = trace(&o);
    for t in 21..=25 {
        let f = &tr.frames[t + 1];
        assert!(dist(mp(f, 2), op(f)) < 20.0, "slot 2 overlaps at step {t}");
        assert_eq!(contact(&tr.frames[t]), None, "no contact at step {t}");
    }
    assert_eq!(contact(&tr.frames[26]), Some(2));
}

#[test]
fn monster_dies_when_health_reaches_0_and_is_removed() {
    // One bat hit kills (damage 50); the monsters stand still; the fighter hunts them.
    let cfg = BattleConfig {
        damage: 50,
        ..Default::default()
    };
    let o = play(&cfg, vec![still()], Task::Fight, 1.0, [0; 4], 1);
    let tr = trace(&o);
    let mut deaths = 0;
    for t in 0..tr.frames.len() - 1 {
        for s in 0..4 {
            let f = &tr.frames[t];
            if !has(f, "monster_death", Some(s as u8)) {
                continue;
            }
            deaths += 1;
            assert!(has(f, "bat_hit", Some(s as u8)), "died of a bat hit");
            assert!(f.monsters[s].alive, "alive at the start of its death step");
            let at_death = mp(&tr.frames[t + 1], s);
            for g in &tr.frames[t + 1..] {
                let m = &g.monsters[s];
                assert!(!m.alive, "dead for the rest of the trial");
                assert!(m.hp <= 0);
                assert_eq!(mp(g, s), at_death, "does not move");
                assert!(m.inputs.is_none(), "does not sense");
                assert!(!g.events.iter().any(|e| e.slot == Some(s as u8)));
            }
            assert_eq!(o.time_alive[s], t as u32);
            assert_eq!(o.damage_taken[s], 50);
        }
    }
    assert_eq!(deaths, 4);
}

#[test]
fn dead_monsters_are_unseen_by_teammates() {
    let cfg = BattleConfig::default();
    // Slot 1 stands 20 u straight ahead of slot 0 (on its ray 0) and is the subject of every
    // teammate input; alive, it is seen; dead, it reads 0.
    let me = monster(0.0, 0.0, 0.0);
    let mate = monster(20.0, 0.0, 1.0);
    let mut alive = row(
        Task::Fight,
        [me, mate, far(2), far(3)],
        opponent(500.0, 500.0, 0.0),
    );
    alive.events.contact = Some(1);
    let a = inputs(&cfg, &alive, 0);
    assert_eq!(a[28], 1.0);
    close(a[12], 1.0 / PI64, 1e-6, "mate heading");
    assert_eq!(a[16], 0.0);
    assert_eq!(a[20], 1.0);
    let mut gone = alive.clone();
    gone.monsters[1] = dead(mate);
    let d = inputs(&cfg, &gone, 0);
    assert_eq!(d[12], 0.0);
    assert_eq!(d[16], 0.0);
    assert_eq!(d[20], 0.0);
    for k in 28..33 {
        assert_eq!(d[k], 0.0, "monster ray {k}");
    }
    // In an episode: once a monster died, its teammate inputs read 0 for everyone.
    let cfg = BattleConfig {
        damage: 50,
        ..Default::default()
    };
    let o = play(&cfg, vec![still()], Task::Fight, 1.0, [0; 4], 1);
    let mut checked = 0;
    for f in &trace(&o).frames {
        for s in 0..4 {
            let Some(inp) = &f.monsters[s].inputs else {
                continue;
            };
            for j in 0..4 {
                if !f.monsters[j].alive {
                    assert_eq!(inp[11 + j], 0.0, "t {} slot {s} sees dead {j}", f.t);
                    assert_eq!(inp[15 + j], 0.0, "t {} slot {s} sees dead {j}", f.t);
                    assert_eq!(inp[19 + j], 0.0);
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 0);
}

#[test]
fn dead_monsters_are_not_targeted_hit_or_counted() {
    let cfg = BattleConfig::default();
    let me = Body {
        pos: Vec2::ZERO,
        heading: 0.0,
    };
    let ms = [
        dead(monster(5.0, 0.0, 0.0)),
        monster(30.0, 0.0, 0.0),
        far(2),
        far(3),
    ];
    assert_eq!(nearest_monster(&me, &ms, true), Some(1));
    assert_eq!(nearest_monster(&me, &ms, false), Some(1));
    let mut o = opponent(0.0, 0.0, 0.0);
    o.sweep = Some((4, 5));
    let r = row(Task::Fight, ms, o);
    let mut body = me;
    let mut hp = Health(50);
    let ev = strike_one(
        &cfg,
        &r,
        &mut body,
        &mut hp,
        &mut Knockback::default(),
        None,
        &mut rng(1),
    );
    assert!(!ev.bat_hit[0], "a dead monster is not hit");
    assert_eq!(ev.contact, None, "a dead monster does not collide");
    assert_eq!(hp.0, 50);
    // The escape box counts only the living.
    let box_ms = [
        monster(-50.0, -50.0, 0.0),
        monster(50.0, 50.0, 0.0),
        dead(monster(500.0, 500.0, 0.0)),
        monster(0.0, 0.0, 0.0),
    ];
    assert!(escaped(&cfg, &v(200.0, 200.0), &box_ms));
    assert!(!escaped(&cfg, &v(60.0, 60.0), &box_ms));
}

#[test]
fn respawn_resets_opponent_and_living_monsters() {
    // Pure: the opponent's killing contact.
    let cfg = BattleConfig::default();
    let o = opponent(7.0, 3.0, 0.0);
    let r = row(
        Task::Fight,
        [monster(20.0, 3.0, PI), far(1), far(2), far(3)],
        o,
    );
    let mut body = Body {
        pos: v(7.0, 3.0),
        heading: 0.0,
    };
    let mut hp = Health(10);
    let mut kb = Knockback::default();
    let mut swing = Swing {
        phase: 6,
        sweep: Some((5, 6)),
    };
    let ev = strike_one(
        &cfg,
        &r,
        &mut body,
        &mut hp,
        &mut kb,
        Some(&mut swing),
        &mut rng(9),
    );
    assert_eq!(ev.contact, Some(0));
    assert!(ev.respawn);
    assert_eq!(hp.0, 50, "full health");
    assert_eq!(body.pos, Vec2::ZERO, "back at (0, 0)");
    assert!((0.0..TAU).contains(&body.heading));
    assert_eq!(kb.counter, 0, "no knockback");
    assert_eq!(swing.phase, 0, "swing restarted");
    // Pure: a living monster, knocked back and far from its slot, returns to it.
    let mut r = row(
        Task::Fight,
        [far(0), far(1), monster(13.0, -7.0, 1.0), far(3)],
        opponent(0.0, 0.0, 0.0),
    );
    r.events.respawn = true;
    let mut b = Body {
        pos: v(13.0, -7.0),
        heading: 1.0,
    };
    let mut hp = Health(30);
    let mut kb = Knockback {
        counter: 3,
        invulnerable: true,
    };
    let mut state = vec![0.5; 6];
    take_hit_one(
        &cfg,
        &r,
        2,
        &mut b,
        &mut hp,
        &mut kb,
        &mut state,
        &mut MonsterRecord::default(),
    );
    close_pt(
        (b.pos.x as f64, b.pos.y as f64),
        (-60.0, 0.0),
        1e-4,
        "slot 2",
    );
    close_pt(
        u64v(b.heading as f64),
        (1.0, 0.0),
        1e-6,
        "facing the opponent",
    );
    assert_eq!(kb.counter, 0);
    assert_eq!(hp.0, 30, "monsters keep their health");
    assert_eq!(state, vec![0.0; 6], "network state reset");
    // In an episode: the fifth contact (step 60) kills the fighter.
    let o = fight_charge();
    let tr = trace(&o);
    let hits: Vec<usize> = (0..tr.frames.len())
        .filter(|&t| contact(&tr.frames[t]).is_some())
        .collect();
    assert_eq!(hits, vec![20, 26, 40, 50, 60, 81, 87]);
    assert!(has(&tr.frames[60], "respawn", None));
    assert_eq!(tr.frames[60].opponent.hp, 10);
    let f = &tr.frames[61];
    assert_eq!(f.t, 61, "the clock keeps running");
    close_pt(op(f), (0.0, 0.0), 0.0, "opponent back at (0, 0)");
    assert_eq!(f.opponent.hp, 50);
    assert_eq!(f.opponent.knockback, 0);
    assert_eq!(f.opponent.swing_phase, 0);
    assert!((0.0..TAU).contains(&f.opponent.heading));
    let expected = [(60.0, 0.0), (0.0, 60.0), (-60.0, 0.0), (0.0, -60.0)];
    let facing = [(-1.0, 0.0), (0.0, -1.0), (1.0, 0.0), (0.0, 1.0)];
    for s in 0..4 {
        close_pt(mp(f, s), expected[s], 1e-4, &format!("slot {s} back"));
        close_pt(
            u64v(f.monsters[s].heading as f64),
            facing[s],
            1e-6,
            "facing the opponent",
        );
        assert_eq!(f.monsters[s].knockback, 0);
    }
    // The fighter was not knocked back: in control the very next step (swing advances).
    assert_eq!(tr.frames[62].opponent.swing_phase, 1);
    close_pt(op(&tr.frames[62]), (0.0, 0.0), 0.0, "level 0");
    // The new heading is drawn by the episode's generator: it varies with the seed (nothing
    // else in this episode does), within [0, 2pi).
    let cfg = BattleConfig {
        bat_length: 0.0,
        steps: 62,
        ..Default::default()
    };
    let mut headings = Vec::new();
    for seed in 0..8 {
        let o = play(&cfg, vec![charge()], Task::Fight, 0.0, [0; 4], seed);
        let f = &trace(&o).frames[61];
        assert_eq!(f.opponent.hp, 50, "seed {seed}: respawned at step 60");
        assert!((0.0..TAU).contains(&f.opponent.heading));
        headings.push(f.opponent.heading);
    }
    headings.sort_by(|a, b| a.partial_cmp(b).unwrap());
    headings.dedup();
    assert!(headings.len() >= 6, "respawn headings {headings:?}");
}

#[test]
fn respawn_resets_the_network_state() {
    // Slot 3's mode-1 accumulator a = tanh(0.5 + a_prev) restarts from 0 after the respawn of
    // step 60: frame 61 reports tanh(0.5) again, as frame 0 did.
    let o = fight_charge();
    let tr = trace(&o);
    let acc = |t: usize| tr.frames[t].monsters[3].outputs.as_ref().unwrap()[2] as f64;
    // The engine's tanh is an approximation within 7e-6 of the exact one.
    let a0 = 0.5f64.tanh();
    close(acc(0) as f32, a0, 1e-4, "frame 0");
    close(acc(1) as f32, (0.5 + a0).tanh(), 1e-4, "frame 1");
    let mut a = a0;
    for _ in 1..=60 {
        a = (0.5 + a).tanh();
    }
    close(acc(60) as f32, a, 1e-4, "frame 60: converged");
    assert!((a - a0).abs() > 0.3, "a reset is visible");
    close(acc(61) as f32, a0, 1e-4, "frame 61: reset");
    close(acc(62) as f32, (0.5 + a0).tanh(), 1e-4, "frame 62");
}

#[test]
fn respawn_keeps_dead_monsters_dead() {
    // Homing monsters against a fast fighter: find an episode in which a monster dies before
    // the fighter respawns.
    let cfg = BattleConfig::default();
    let mut found = false;
    for seed in 0..20 {
        let o = play(&cfg, vec![homing()], Task::Fight, 1.0, [0; 4], seed);
        let tr = trace(&o);
        let Some(tr_resp) = tr.frames.iter().position(|f| has(f, "respawn", None)) else {
            continue;
        };
        let dead_before: Vec<usize> = (0..4)
            .filter(|&s| !tr.frames[tr_resp].monsters[s].alive)
            .collect();
        if dead_before.is_empty() {
            continue;
        }
        found = true;
        let after = &tr.frames[tr_resp + 1];
        for s in 0..4 {
            if dead_before.contains(&s) {
                assert!(!after.monsters[s].alive, "seed {seed}: slot {s} stays dead");
                assert_eq!(mp(after, s), mp(&tr.frames[tr_resp], s), "not moved back");
            } else if after.monsters[s].alive {
                close_pt(mp(after, s), mp(&trace(&o).frames[0], s), 1e-4, "reset");
            }
        }
        break;
    }
    assert!(found, "no episode with a death before a respawn");
}

#[test]
fn bat_hits_a_monster_while_opponent_respawns() {
    // Steps where a contact kills the fighter while the bat hits another monster: the hit
    // lands (damage) and the monster still returns to its slot with knockback cleared.
    let cfg = BattleConfig::default();
    let mut r = row(
        Task::Fight,
        [far(0), monster(30.0, 0.0, PI), far(2), far(3)],
        opponent(0.0, 0.0, 0.0),
    );
    r.events.bat_hit[1] = true;
    r.events.respawn = true;
    let mut b = Body {
        pos: v(30.0, 0.0),
        heading: PI,
    };
    let mut hp = Health(50);
    let mut kb = Knockback::default();
    let mut rec = MonsterRecord::default();
    take_hit_one(&cfg, &r, 1, &mut b, &mut hp, &mut kb, &mut [], &mut rec);
    assert_eq!(hp.0, 40);
    assert_eq!(rec.damage_taken, 10);
    assert_eq!(kb.counter, 0);
    close_pt(
        (b.pos.x as f64, b.pos.y as f64),
        (0.0, 60.0),
        1e-4,
        "slot 1",
    );
    // A monster killed by that hit is not living: it is not sent back.
    let mut b = Body {
        pos: v(30.0, 0.0),
        heading: PI,
    };
    let mut hp = Health(10);
    take_hit_one(
        &cfg,
        &r,
        1,
        &mut b,
        &mut hp,
        &mut Knockback::default(),
        &mut [],
        &mut MonsterRecord::default(),
    );
    assert_eq!(hp.0, 0);
    assert_eq!(b.pos, v(30.0, 0.0));
}

// ---------------------------------------------------------------------------------------------
// The bat
// ---------------------------------------------------------------------------------------------

#[test]
fn bat_swing_has_11_phases_from_right_to_left() {
    let cfg = BattleConfig::default();
    for k in 0..=10u8 {
        close(
            cfg.bat_angle(k),
            -PI64 / 2.0 + k as f64 * PI64 / 10.0,
            1e-6,
            &format!("phi_{k}"),
        );
    }
    let mut s = Swing::default();
    let mut seen = Vec::new();
    for _ in 0..23 {
        advance_swing(&cfg, &mut s, false);
        seen.push((s.phase, s.sweep));
    }
    let mut expected = Vec::new();
    for _ in 0..2 {
        for k in 1..=10u8 {
            expected.push((k, Some((k - 1, k))));
        }
        // After phase 10 the bat is brought back: that step sweeps nothing.
        expected.push((0, None));
    }
    expected.push((1, Some((0, 1))));
    assert_eq!(seen, expected);
}

#[test]
fn bat_return_step_sweeps_nothing() {
    let cfg = BattleConfig::default();
    let mut s = Swing {
        phase: 10,
        sweep: Some((9, 10)),
    };
    advance_swing(&cfg, &mut s, false);
    assert_eq!(s, Swing::default());
    // A monster anywhere in reach is not hit on that step.
    let o = opponent(0.0, 0.0, 0.0);
    let r = row(
        Task::Fight,
        [monster(25.0, 0.0, PI), far(1), far(2), far(3)],
        o,
    );
    let ev = strike_one(
        &cfg,
        &r,
        &mut Body {
            pos: Vec2::ZERO,
            heading: 0.0,
        },
        &mut Health(50),
        &mut Knockback::default(),
        Some(&mut s),
        &mut rng(1),
    );
    assert_eq!(ev.bat_hit, [false; 4]);
}

#[test]
fn bat_hits_only_within_reach_and_arc() {
    let cfg = BattleConfig::default();
    let o = opponent(0.0, 0.0, 0.7);
    let at = |d: f32, b: f32| unit(0.7 + b) * d;
    // Sweep phi_4 -> phi_5 = [-pi/10, 0]; at d = 40 it is grown by asin(10/40) = 0.25268.
    let sw = (4, 5);
    assert!(bat_sweeps(&cfg, &o, sw, at(40.0, -0.1)));
    assert!(bat_sweeps(&cfg, &o, sw, at(40.0, 0.25)));
    assert!(!bat_sweeps(&cfg, &o, sw, at(40.0, 0.256)));
    assert!(bat_sweeps(&cfg, &o, sw, at(40.0, -0.56)));
    assert!(!bat_sweeps(&cfg, &o, sw, at(40.0, -0.575)));
    // At d = 20 the growth is asin(1/2) = pi/6 = 0.5236.
    assert!(bat_sweeps(&cfg, &o, sw, at(20.0, 0.52)));
    assert!(!bat_sweeps(&cfg, &o, sw, at(20.0, 0.53)));
    assert!(!bat_sweeps(&cfg, &o, sw, at(20.0, FRAC_PI_2)));
    // Reach: d <= L + r = 45.
    let o0 = opponent(0.0, 0.0, 0.0);
    assert!(bat_sweeps(&cfg, &o0, sw, v(45.0, 0.0)));
    assert!(!bat_sweeps(&cfg, &o0, sw, v(45.01, 0.0)));
    assert!(!bat_sweeps(&cfg, &o0, sw, v(60.0, -1.0)));
    // Any monster with d <= r is hit, whatever its bearing.
    assert!(bat_sweeps(&cfg, &o, sw, at(5.0, PI)));
    assert!(bat_sweeps(&cfg, &o, sw, at(9.99, 2.0)));
    assert!(!bat_sweeps(&cfg, &o, sw, at(10.5, PI)));
    // The first sweep is on the right side, the last on the left.
    assert!(bat_sweeps(&cfg, &o, (0, 1), at(40.0, -FRAC_PI_2)));
    assert!(!bat_sweeps(&cfg, &o, (0, 1), at(40.0, FRAC_PI_2)));
    assert!(bat_sweeps(&cfg, &o, (9, 10), at(40.0, FRAC_PI_2)));
    assert!(!bat_sweeps(&cfg, &o, (9, 10), at(40.0, -FRAC_PI_2)));
    // The bat sweeps the sector between two consecutive phases only.
    assert!(!bat_sweeps(&cfg, &o, (0, 1), at(40.0, 0.0)));
    assert!(bat_sweeps(&cfg, &o, (5, 6), at(40.0, 0.2)));
}

#[test]
fn bat_hits_every_qualifying_monster_in_the_step() {
    let cfg = BattleConfig::default();
    let mut o = opponent(0.0, 0.0, 0.0);
    o.sweep = Some((4, 5));
    let at = |d: f32, b: f32| {
        let p = unit(b) * d;
        monster(p.x, p.y, 0.0)
    };
    let r = row(
        Task::Fight,
        [at(30.0, -0.1), at(40.0, 0.1), at(40.0, 1.0), at(60.0, 0.0)],
        o,
    );
    let ev = strike_one(
        &cfg,
        &r,
        &mut Body {
            pos: Vec2::ZERO,
            heading: 0.0,
        },
        &mut Health(50),
        &mut Knockback::default(),
        Some(&mut Swing {
            phase: 5,
            sweep: Some((4, 5)),
        }),
        &mut rng(1),
    );
    assert_eq!(ev.bat_hit, [true, true, false, false]);
}

#[test]
fn swing_is_suspended_at_phase_0_while_fighter_knocked_back() {
    let cfg = BattleConfig::default();
    let mut s = Swing {
        phase: 7,
        sweep: Some((6, 7)),
    };
    advance_swing(&cfg, &mut s, true);
    assert_eq!(s, Swing::default());
    advance_swing(&cfg, &mut s, true);
    assert_eq!(s, Swing::default());
    // Back in control: from the right side again.
    advance_swing(&cfg, &mut s, false);
    assert_eq!(
        s,
        Swing {
            phase: 1,
            sweep: Some((0, 1))
        }
    );
    // In an episode: contact at step 26, knocked back during steps 27-31 (frames 28-32 at
    // phase 0), in control from step 32: frames 33.. go 1, 2, 3, ... until the contact at 40.
    let o = fight_charge();
    let tr = trace(&o);
    for f in 27..=32 {
        assert_eq!(tr.frames[f].opponent.swing_phase, 0, "frame {f}");
    }
    for f in 33..=40 {
        assert_eq!(
            tr.frames[f].opponent.swing_phase as usize,
            f - 32,
            "frame {f}"
        );
    }
}

#[test]
fn swing_restarts_on_contact_hit() {
    let cfg = BattleConfig::default();
    let r = row(
        Task::Fight,
        [monster(15.0, 0.0, PI), far(1), far(2), far(3)],
        opponent(0.0, 0.0, 0.0),
    );
    let mut s = Swing {
        phase: 6,
        sweep: Some((5, 6)),
    };
    let ev = strike_one(
        &cfg,
        &r,
        &mut Body {
            pos: Vec2::ZERO,
            heading: 0.0,
        },
        &mut Health(50),
        &mut Knockback::default(),
        Some(&mut s),
        &mut rng(1),
    );
    assert_eq!(ev.contact, Some(0));
    assert_eq!(s, Swing::default());
    // In an episode: the swing runs phase = t mod 11 until the contact of step 20 (frame 20
    // at phase 9; step 20 advanced it to 10) and frame 21 is back at 0.
    let o = fight_charge();
    let tr = trace(&o);
    for f in 0..=20 {
        assert_eq!(tr.frames[f].opponent.swing_phase as usize, f % 11);
    }
    assert_eq!(tr.frames[21].opponent.swing_phase, 0);
    assert_eq!(tr.frames[40].opponent.swing_phase, 8);
    assert_eq!(tr.frames[41].opponent.swing_phase, 0);
}

// ---------------------------------------------------------------------------------------------
// Contact hits
// ---------------------------------------------------------------------------------------------

fn strike(
    cfg: &BattleConfig,
    ms: [MonsterView; 4],
    opp_at: Vec2,
    sweep: Option<(u8, u8)>,
) -> (StepEvents, Body, Health, Knockback) {
    let mut o = opponent(opp_at.x, opp_at.y, 2.0);
    o.sweep = sweep;
    let r = row(Task::Fight, ms, o);
    let mut body = Body {
        pos: opp_at,
        heading: 2.0,
    };
    let mut hp = Health(50);
    let mut kb = Knockback::default();
    let ev = strike_one(cfg, &r, &mut body, &mut hp, &mut kb, None, &mut rng(1));
    (ev, body, hp, kb)
}

#[test]
fn contact_hit_is_dealt_by_the_nearest_monster_ties_lowest_slot() {
    let cfg = BattleConfig::default();
    let ms = [
        far(0),
        monster(15.0, 0.0, 0.0),
        monster(0.0, 12.0, 0.0),
        monster(-12.0, 0.0, 0.0),
    ];
    let (ev, body, hp, kb) = strike(&cfg, ms, Vec2::ZERO, None);
    assert_eq!(ev.contact, Some(2), "tie at 12 between slots 2 and 3");
    assert_eq!(hp.0, 40);
    assert_eq!(kb.counter, 5);
    close(body.heading, PI64 / 2.0, 1e-6, "faces slot 2");
    let mut ms2 = ms;
    ms2[3] = monster(-11.0, 0.0, 0.0);
    let (ev, body, ..) = strike(&cfg, ms2, Vec2::ZERO, None);
    assert_eq!(ev.contact, Some(3), "strictly nearest");
    close(body.heading, PI64, 1e-6, "faces slot 3");
    // One hit per step, whatever the number of candidates.
    let (_, _, hp, _) = strike(&cfg, ms, Vec2::ZERO, None);
    assert_eq!(hp.0, 40);
    // In an episode: the four monsters reach distance 18 together at step 20; slot 0 hits.
    let o = fight_charge();
    let tr = trace(&o);
    let f = &tr.frames[21];
    for s in 0..4 {
        close(dist(mp(f, s), op(f)) as f32, 18.0, 1e-3, "four-way tie");
    }
    assert_eq!(contact(&tr.frames[20]), Some(0));
}

#[test]
fn contact_hit_damages_and_knocks_back_the_opponent_facing_the_monster() {
    let cfg = BattleConfig::default();
    let ms = [far(0), far(1), monster(5.0, 20.0, 0.0), far(3)];
    let (ev, body, hp, kb) = strike(&cfg, ms, v(5.0, 5.0), None);
    assert_eq!(ev.contact, Some(2));
    assert!(!ev.respawn);
    assert_eq!(hp.0, 40);
    assert_eq!(kb.counter, 5);
    close(body.heading, PI64 / 2.0, 1e-6, "faces the monster");
    assert_eq!(body.pos, v(5.0, 5.0));
}

#[test]
fn contact_requires_centre_distance_below_two_radii() {
    let cfg = BattleConfig::default();
    let (ev, ..) = strike(
        &cfg,
        [monster(20.0, 0.0, 0.0), far(1), far(2), far(3)],
        Vec2::ZERO,
        None,
    );
    assert_eq!(ev.contact, None, "touching at 2r is not overlapping");
    let (ev, ..) = strike(
        &cfg,
        [monster(19.99, 0.0, 0.0), far(1), far(2), far(3)],
        Vec2::ZERO,
        None,
    );
    assert_eq!(ev.contact, Some(0));
    let (ev, ..) = strike(
        &cfg,
        [monster(0.0, 0.0, 0.0), far(1), far(2), far(3)],
        Vec2::ZERO,
        None,
    );
    assert_eq!(ev.contact, Some(0), "full overlap");
}

#[test]
fn contact_candidates_exclude_knocked_back_and_bat_hit_monsters() {
    let cfg = BattleConfig::default();
    // Slot 0 is nearest but knocked back (counter > 0 at the start of the step).
    let mut m0 = monster(5.0, 0.0, 0.0);
    m0.invulnerable = true;
    m0.knockback = 2;
    let (ev, ..) = strike(
        &cfg,
        [m0, monster(15.0, 0.0, 0.0), far(2), far(3)],
        Vec2::ZERO,
        None,
    );
    assert_eq!(ev.contact, Some(1));
    // Slot 0 is nearest but the bat hits it this step (sweep 4 -> 5 covers bearing 0 relative
    // to a fighter heading 2.0; put slot 0 at bearing -0.1, slot 1 behind the fighter).
    let p0 = unit(2.0 - 0.1) * 8.0 + v(50.0, 0.0);
    let p1 = unit(2.0 + PI) * 15.0 + v(50.0, 0.0);
    let (ev, ..) = strike(
        &cfg,
        [
            monster(p0.x, p0.y, 0.0),
            monster(p1.x, p1.y, 0.0),
            far(2),
            far(3),
        ],
        v(50.0, 0.0),
        Some((4, 5)),
    );
    assert_eq!(ev.bat_hit, [true, false, false, false]);
    assert_eq!(ev.contact, Some(1));
    // Only a bat-hit monster overlaps: no contact.
    let (ev, _, hp, _) = strike(
        &cfg,
        [monster(p0.x, p0.y, 0.0), far(1), far(2), far(3)],
        v(50.0, 0.0),
        Some((4, 5)),
    );
    assert!(ev.bat_hit[0]);
    assert_eq!(ev.contact, None);
    assert_eq!(hp.0, 50);
}

// ---------------------------------------------------------------------------------------------
// Scripted opponents
// ---------------------------------------------------------------------------------------------

#[test]
fn fighter_targets_nearest_in_front_else_nearest() {
    let cfg = BattleConfig::default();
    let me = Body {
        pos: Vec2::ZERO,
        heading: 0.0,
    };
    // Slot 0 is nearest but behind; slots 1 and 2 are in front; slot 3 at exactly pi/2.
    let ms = [
        monster(-15.0, 0.0, 0.0),
        monster(30.0, 3.0, 0.0),
        monster(40.0, 0.0, 0.0),
        monster(0.0, -100.0, 0.0),
    ];
    assert_eq!(nearest_monster(&me, &ms, true), Some(1));
    assert_eq!(nearest_monster(&me, &ms, false), Some(0));
    let a = fighter_action(&cfg, &me, &ms);
    close(
        a.turn,
        (0.1f64).atan() / (PI64 / 12.0),
        1e-5,
        "towards slot 1",
    );
    assert_eq!(a.thrust, 1.0);
    // Tie in front: the lower slot.
    let ms = [
        far(0),
        monster(20.0, 10.0, 0.0),
        monster(20.0, -10.0, 0.0),
        far(3),
    ];
    assert_eq!(nearest_monster(&me, &ms, true), Some(1));
    assert_eq!(fighter_action(&cfg, &me, &ms).turn, 1.0);
    // None in front (slot 3 is at bearing exactly pi/2, slot 2 dead): the nearest overall,
    // slot 0, behind on the right: full right turn.
    let ms = [
        monster(-20.0, -1.0, 0.0),
        monster(-30.0, 5.0, 0.0),
        dead(monster(10.0, 0.0, 0.0)),
        monster(0.0, 25.0, 0.0),
    ];
    assert_eq!(nearest_monster(&me, &ms, true), None);
    assert_eq!(nearest_monster(&me, &ms, false), Some(0));
    let a = fighter_action(&cfg, &me, &ms);
    assert_eq!((a.turn, a.thrust), (-1.0, 1.0));
}

#[test]
fn fighter_turn_is_bearing_over_turn_rate_clamped() {
    let cfg = BattleConfig::default();
    let me = Body {
        pos: v(10.0, 10.0),
        heading: 1.0,
    };
    for (b, expected) in [
        (0.1f64, 0.1 / (PI64 / 12.0)),
        (-0.2, -0.2 / (PI64 / 12.0)),
        (0.3, 1.0),
        (-1.2, -1.0),
    ] {
        let p = me.pos + unit(1.0 + b as f32) * 30.0;
        let ms = [monster(p.x, p.y, 0.0), far(1), far(2), far(3)];
        close(
            fighter_action(&cfg, &me, &ms).turn,
            expected,
            1e-5,
            &format!("bearing {b}"),
        );
        close(
            turn_towards(&cfg, &me, p),
            expected,
            1e-5,
            &format!("bearing {b}"),
        );
    }
}

#[test]
fn fighter_always_moves_forward() {
    let cfg = BattleConfig::default();
    let me = Body {
        pos: Vec2::ZERO,
        heading: 0.3,
    };
    let ms = [monster(-10.0, 0.0, 0.0), far(1), far(2), far(3)];
    assert_eq!(fighter_action(&cfg, &me, &ms).thrust, 1.0);
    let none = [dead(far(0)), dead(far(1)), dead(far(2)), dead(far(3))];
    let a = fighter_action(&cfg, &me, &none);
    assert_eq!((a.turn, a.thrust), (0.0, 1.0));
}

#[test]
fn prey_faces_nearest_monster_and_moves_backward() {
    let cfg = BattleConfig::default();
    let me = Body {
        pos: Vec2::ZERO,
        heading: 0.0,
    };
    // The nearest is behind (the fighter would pick slot 1, in front): the prey turns to it.
    let ms = [
        monster(-15.0, 1.0, 0.0),
        monster(20.0, 1.0, 0.0),
        far(2),
        far(3),
    ];
    let a = prey_action(&cfg, &me, &ms);
    assert_eq!((a.turn, a.thrust), (1.0, -1.0));
    let ms = [
        monster(15.0, 1.0, 0.0),
        monster(-20.0, 1.0, 0.0),
        far(2),
        far(3),
    ];
    let a = prey_action(&cfg, &me, &ms);
    close(a.turn, (1.0f64 / 15.0).atan() / (PI64 / 12.0), 1e-5, "turn");
    assert_eq!(a.thrust, -1.0);
    // Dead monsters are ignored.
    let ms = [
        dead(monster(1.0, 1.0, 0.0)),
        monster(15.0, 1.0, 0.0),
        far(2),
        far(3),
    ];
    close(
        prey_action(&cfg, &me, &ms).turn,
        (1.0f64 / 15.0).atan() / (PI64 / 12.0),
        1e-5,
        "turn",
    );
}

/// The scripted opponent's turn replayed from a frame's state (fighter: nearest in front, else
/// nearest; prey: nearest), or `None` when the choice is too close to call in f32.
fn scripted_turn(cfg: &BattleConfig, f: &Frame, fighter: bool) -> Option<f64> {
    let o = op(f);
    let h = f.opponent.heading as f64;
    let mut cands: Vec<(f64, usize)> = Vec::new();
    for s in 0..4 {
        if !f.monsters[s].alive {
            continue;
        }
        cands.push((dist(o, mp(f, s)), s));
    }
    if cands.is_empty() {
        return Some(0.0);
    }
    if fighter {
        for &(_, s) in &cands {
            if (brg(o, h, mp(f, s)).abs() - PI64 / 2.0).abs() < 1e-4 {
                return None;
            }
        }
        let front: Vec<(f64, usize)> = cands
            .iter()
            .copied()
            .filter(|&(_, s)| brg(o, h, mp(f, s)).abs() < PI64 / 2.0)
            .collect();
        if !front.is_empty() {
            cands = front;
        }
    }
    cands.sort_by(|a, b| a.partial_cmp(b).unwrap());
    if cands.len() > 1 && cands[1].0 - cands[0].0 < 1e-3 {
        return None;
    }
    let b = brg(o, h, mp(f, cands[0].1));
    if (b.abs() - PI64).abs() < 1e-4 {
        return None;
    }
    Some((b / cfg.turn_rate as f64).clamp(-1.0, 1.0))
}

#[test]
fn fighter_decides_from_start_of_step_state() {
    // In every step where the fighter is in control and is not hit, its new heading and
    // position follow the fighter rule applied to the state at the start of the step.
    let mut checked = 0;
    let mut unclamped = 0;
    for (cfg, o, level) in lively(Task::Fight) {
        let tr = trace(&o);
        for t in 0..tr.frames.len() - 1 {
            let (f, g) = (&tr.frames[t], &tr.frames[t + 1]);
            if f.opponent.knockback > 0 || contact(f).is_some() || has(f, "respawn", None) {
                continue;
            }
            let Some(turn) = scripted_turn(&cfg, f, true) else {
                continue;
            };
            let h = w64(f.opponent.heading as f64 + turn * cfg.turn_rate as f64);
            assert!(
                angle_diff(g.opponent.heading as f64, h) < 1e-4,
                "step {t}: heading {} expected {h}",
                g.opponent.heading
            );
            let p = add(op(f), u64v(h), 2.0 * level as f64);
            close_pt(op(g), p, 1e-3, &format!("step {t} forward"));
            checked += 1;
            if turn.abs() < 0.99 {
                unclamped += 1;
            }
        }
    }
    assert!(checked > 500 && unclamped > 100, "{checked} {unclamped}");
}

#[test]
fn prey_moves_backward() {
    // Every step the prey is in control and not hit, it turns towards the nearest monster of
    // the start-of-step state and moves backward at its level speed.
    let mut checked = 0;
    for (cfg, o, level) in lively(Task::Flight) {
        let tr = trace(&o);
        for t in 0..tr.frames.len() - 1 {
            let (f, g) = (&tr.frames[t], &tr.frames[t + 1]);
            if f.opponent.knockback > 0 || contact(f).is_some() || has(f, "respawn", None) {
                continue;
            }
            let Some(turn) = scripted_turn(&cfg, f, false) else {
                continue;
            };
            let h = w64(f.opponent.heading as f64 + turn * cfg.turn_rate as f64);
            assert!(angle_diff(g.opponent.heading as f64, h) < 1e-4, "step {t}");
            let p = add(op(f), u64v(h), -2.0 * level as f64);
            close_pt(op(g), p, 1e-3, &format!("step {t} backward"));
            checked += 1;
        }
    }
    assert!(checked > 30, "{checked}");
}

#[test]
fn monsters_cannot_be_damaged_in_flight() {
    let mut overlaps = 0;
    for (_, o, _) in lively(Task::Flight) {
        assert_eq!(o.damage_taken, [0; 4]);
        let tr = trace(&o);
        for f in &tr.frames {
            assert!(!f.events.iter().any(|e| e.kind == "bat_hit"));
            for s in 0..4 {
                assert!(f.monsters[s].alive);
                assert_eq!(f.monsters[s].hp, 50);
                if dist(mp(f, s), op(f)) <= 45.0 {
                    overlaps += 1;
                }
            }
        }
    }
    // The charge: monsters run right through the prey.
    let o = flight_charge();
    assert_eq!(o.damage_taken, [0; 4]);
    assert!(overlaps > 0);
    // No bat-hit can be made without a bat: a prey row has no sweep.
    let cfg = BattleConfig::default();
    let r = row(
        Task::Flight,
        [monster(5.0, 0.0, 0.0), far(1), far(2), far(3)],
        opponent(0.0, 0.0, 0.0),
    );
    let ev = strike_one(
        &cfg,
        &r,
        &mut Body {
            pos: Vec2::ZERO,
            heading: 0.0,
        },
        &mut Health(50),
        &mut Knockback::default(),
        None,
        &mut rng(1),
    );
    assert_eq!(ev.bat_hit, [false; 4]);
}

// ---------------------------------------------------------------------------------------------
// Escape and end of trial
// ---------------------------------------------------------------------------------------------

#[test]
fn flight_escape_when_prey_leaves_grown_box() {
    let cfg = BattleConfig::default();
    // Box [0, 100] x [0, 50], grown by 20: (-20, 120) x (-20, 70), strictly.
    let ms = [
        monster(0.0, 0.0, 0.0),
        monster(100.0, 0.0, 0.0),
        monster(0.0, 50.0, 0.0),
        monster(100.0, 50.0, 0.0),
    ];
    assert!(!escaped(&cfg, &v(50.0, 25.0), &ms));
    assert!(!escaped(&cfg, &v(-19.9, 25.0), &ms));
    assert!(!escaped(&cfg, &v(119.9, 69.9), &ms));
    assert!(escaped(&cfg, &v(-20.0, 25.0), &ms), "on the edge is out");
    assert!(escaped(&cfg, &v(50.0, 70.0), &ms));
    assert!(escaped(&cfg, &v(121.0, 25.0), &ms));
    assert!(escaped(&cfg, &v(50.0, -25.0), &ms));
    let tight = BattleConfig {
        escape_margin: 0.0,
        ..Default::default()
    };
    assert!(!escaped(&tight, &v(50.0, 25.0), &ms));
    assert!(escaped(&tight, &v(-0.5, 25.0), &ms));
    // In an episode (worked out by hand, see `flight_charge`): escape at step 27, with the
    // prey exactly on the grown box's edge x = -24.
    let o = flight_charge();
    assert_eq!(o.end, EndReason::Escape);
    assert_eq!(o.steps_run, 28);
    let tr = trace(&o);
    assert_eq!(tr.end, "escape");
    assert!(has(&tr.frames[27], "escape", None));
    for f in &tr.frames[..27] {
        assert!(!has(f, "escape", None), "step {}", f.t);
    }
    let last = tr.frames.last().unwrap();
    assert_eq!(last.t, 28);
    close_pt(op(last), (-24.0, 0.0), 1e-4, "prey");
    close_pt(mp(last, 2), (-4.0, 0.0), 1e-4, "slot 2");
}

/// Flight with turn rate 0 and monsters standing still: the prey backs straight along its
/// start heading `h` at speed `s` and leaves the box (-80, 80)^2 after `ceil(80 / (s m))` steps,
/// `m = max(|cos h|, |sin h|)`. Headings too close to an axis (it would run into a monster)
/// or with the exit too close to a step boundary are skipped.
fn straight_escape(level: f32) -> usize {
    let cfg = BattleConfig {
        turn_rate: 0.0,
        ..Default::default()
    };
    let mut checked = 0;
    for seed in 0..40 {
        let o = play(&cfg, vec![still()], Task::Flight, level, [0; 4], seed);
        let tr = trace(&o);
        let h = tr.frames[0].opponent.heading as f64;
        let (c, s) = (h.cos().abs(), h.sin().abs());
        let off_axis = s.atan2(c);
        if !(0.45..1.12).contains(&off_axis) {
            continue;
        }
        let steps = 80.0 / (2.0 * level as f64 * c.max(s));
        if (steps - steps.round()).abs() < 1e-3 {
            continue;
        }
        assert_eq!(o.end, EndReason::Escape, "seed {seed}");
        assert_eq!(o.steps_run, steps.ceil() as u32, "seed {seed}, h = {h}");
        assert_eq!(o.damage_dealt, 0);
        checked += 1;
    }
    checked
}

#[test]
fn flight_escape_ends_the_trial() {
    assert!(straight_escape(1.0) >= 5);
}

#[test]
fn flight_escape_holds_when_prey_is_slower() {
    assert!(straight_escape(0.4) >= 5);
    assert!(straight_escape(0.8) >= 5);
}

#[test]
fn fight_ends_after_t_steps() {
    let o = fight_charge();
    assert_eq!(o.end, EndReason::Time);
    assert_eq!(o.steps_run, 100);
    let tr = trace(&o);
    assert_eq!(tr.end, "time");
    assert_eq!(tr.frames.len(), 101);
    // The default T = 600.
    let o = play(
        &BattleConfig::default(),
        vec![still()],
        Task::Fight,
        0.0,
        [0; 4],
        2,
    );
    assert_eq!((o.end, o.steps_run), (EndReason::Time, 600));
}

#[test]
fn fight_ends_when_all_monsters_dead() {
    let cfg = BattleConfig {
        damage: 50,
        ..Default::default()
    };
    let o = play(&cfg, vec![still()], Task::Fight, 1.0, [0; 4], 1);
    assert_eq!(o.end, EndReason::AllDead);
    let tr = trace(&o);
    assert_eq!(tr.end, "all_dead");
    let last_death = tr
        .frames
        .iter()
        .filter(|f| f.events.iter().any(|e| e.kind == "monster_death"))
        .map(|f| f.t)
        .max()
        .unwrap();
    assert_eq!(
        o.steps_run,
        last_death + 1,
        "ends on the step of the last death"
    );
    assert!(o.steps_run < 600);
    let last = tr.frames.last().unwrap();
    assert!(last.monsters.iter().all(|m| !m.alive));
    // The trial does not end while one monster lives.
    let before = &tr.frames[last_death as usize];
    assert_eq!(before.monsters.iter().filter(|m| m.alive).count(), 1);
}

#[test]
fn trace_frames_hold_start_of_step_state_and_that_steps_events() {
    let o = flight_charge();
    let tr = trace(&o);
    assert_eq!(tr.frames.len() as u32, o.steps_run + 1);
    for (i, f) in tr.frames.iter().enumerate() {
        assert_eq!(f.t as usize, i);
    }
    let last = tr.frames.last().unwrap();
    assert!(last.events.is_empty());
    assert!(last.monsters.iter().all(|m| m.inputs.is_none()));
    // The contact of step 20 is in frame 20; its effect (hp 40) in frame 21.
    assert_eq!(contact(&tr.frames[20]), Some(0));
    assert_eq!(tr.frames[20].opponent.hp, 50);
    assert_eq!(tr.frames[21].opponent.hp, 40);
}

// ---------------------------------------------------------------------------------------------
// One step, in order
// ---------------------------------------------------------------------------------------------

#[test]
fn sensors_read_start_of_step_state_and_previous_step_flags() {
    // Flight charge: slot 0 hits the prey at step 20. Frame 21's inputs carry the flags,
    // frame 20's and 22's do not.
    let o = flight_charge();
    let tr = trace(&o);
    let inp = |t: usize, s: usize| tr.frames[t].monsters[s].inputs.clone().unwrap();
    for s in 0..4 {
        assert_eq!(inp(20, s)[5], 0.0);
        assert_eq!(inp(21, s)[5], 1.0, "shout of encouragement");
        assert_eq!(inp(22, s)[5], 0.0);
        assert_eq!(inp(21, s)[6], if s == 0 { 1.0 } else { 0.0 });
        assert_eq!(inp(21, s)[19], if s == 0 { 0.0 } else { 1.0 });
        assert_eq!(inp(21, s)[21], 0.0);
    }
    // Angle to the prey from frame 21's state: slot 1 at (0, 18) heading -pi/2, prey at the
    // origin straight ahead: 0; slot 0 at (18, 0) facing -x: 0.
    close(inp(21, 1)[2], 0.0, 1e-5, "slot 1 angle");
    // Relative heading: prey facing +x after the hit, slot 1 heading -y: wrap(0 + pi/2) / pi.
    close(inp(21, 1)[1], 0.5, 1e-5, "slot 1 heading difference");
    // Inputs match the start-of-step state of every frame of lively episodes.
    for task in [Task::Fight, Task::Flight] {
        for (cfg, o, _) in lively(task) {
            audit_inputs(&cfg, trace(&o), task);
        }
    }
}

/// Recomputes every input of every living monster in every frame from that frame's state
/// (and the previous frame's events), in f64, skipping values too close to a threshold.
fn audit_inputs(cfg: &BattleConfig, tr: &Trace, task: Task) {
    let fight = task == Task::Fight;
    let r = cfg.radius as f64;
    let (ray_len, bat_len) = (cfg.ray_length as f64, cfg.bat_length as f64);
    let reach = bat_len + r;
    for (t, f) in tr.frames.iter().enumerate() {
        if t + 1 == tr.frames.len() {
            break;
        }
        let prev = (t > 0).then(|| &tr.frames[t - 1]);
        let o = op(f);
        let oh = f.opponent.heading as f64;
        for s in 0..4 {
            let m = &f.monsters[s];
            assert_eq!(
                m.inputs.is_some(),
                m.alive,
                "t {t} slot {s}: only the living sense"
            );
            let Some(inp) = &m.inputs else { continue };
            assert_eq!(inp.len(), 38);
            let me = mp(f, s);
            let mh = m.heading as f64;
            let ctx = |k: usize| format!("t {t} slot {s} input {k}");
            let ang = |k: usize, a: f64| {
                assert!(
                    angle_diff(inp[k] as f64 * PI64, a) < 1e-4,
                    "{}: got {} expected {}",
                    ctx(k),
                    inp[k],
                    a / PI64
                );
            };
            let flag = |k: usize, b: bool| {
                assert_eq!(inp[k], if b { 1.0 } else { 0.0 }, "{}", ctx(k));
            };
            // A threshold test: skip when too close to call.
            let flag_margin = |k: usize, margin: f64| {
                if margin.abs() > 1e-3 {
                    flag(k, margin < 0.0);
                }
            };
            flag(0, true);
            ang(1, oh - mh);
            ang(2, brg(me, mh, o));
            let bat_prev = |j: usize| prev.is_some_and(|p| has(p, "bat_hit", Some(j as u8)));
            let contact_prev = prev.and_then(contact);
            flag(3, (0..4).any(bat_prev));
            flag(4, bat_prev(s));
            flag(5, contact_prev.is_some());
            flag(6, contact_prev == Some(s as u8));
            flag(7, f.opponent.knockback > 0);
            flag_margin(8, brg(o, oh, me).abs() - PI64 / 2.0);
            let d = dist(me, o);
            if fight {
                flag_margin(9, d - reach);
                flag_margin(10, d - 2.0 * reach);
            } else {
                flag(9, false);
                flag(10, false);
            }
            for j in 0..4 {
                let mate = j != s && f.monsters[j].alive;
                if mate {
                    ang(11 + j, f.monsters[j].heading as f64 - mh);
                    ang(15 + j, brg(me, mh, mp(f, j)));
                } else {
                    flag(11 + j, false);
                    flag(15 + j, false);
                }
                flag(19 + j, mate && contact_prev == Some(j as u8));
            }
            let phi = -PI64 / 2.0 + f.opponent.swing_phase as f64 * PI64 / 10.0;
            let tip = add(o, u64v(oh + phi), bat_len);
            for (k, a) in RAYS.iter().enumerate() {
                let end = add(me, u64v(mh + a), ray_len);
                flag_margin(23 + k, seg_point_dist(me, end, o) - r);
                let margins: Vec<f64> = (0..4)
                    .filter(|&j| j != s && f.monsters[j].alive)
                    .map(|j| seg_point_dist(me, end, mp(f, j)) - r)
                    .collect();
                if margins.iter().all(|x| x.abs() > 1e-3) {
                    flag(28 + k, margins.iter().any(|&x| x < 0.0));
                }
                if fight {
                    if let Some(meet) = segments_cross(me, end, o, tip) {
                        flag(33 + k, meet);
                    }
                } else {
                    flag(33 + k, false);
                }
            }
        }
    }
}

fn seg_point_dist(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> f64 {
    let ab = (b.0 - a.0, b.1 - a.1);
    let ac = (c.0 - a.0, c.1 - a.1);
    let len2 = ab.0 * ab.0 + ab.1 * ab.1;
    let t = if len2 > 0.0 {
        ((ac.0 * ab.0 + ac.1 * ab.1) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(add(a, ab, t), c)
}

/// Whether two segments meet, or `None` when too close to call.
fn segments_cross(p1: (f64, f64), p2: (f64, f64), q1: (f64, f64), q2: (f64, f64)) -> Option<bool> {
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let lp = dist(p1, p2).max(1e-9);
    let lq = dist(q1, q2).max(1e-9);
    // Signed distances of each endpoint from the other segment's line.
    let d1 = cross(q1, q2, p1) / lq;
    let d2 = cross(q1, q2, p2) / lq;
    let d3 = cross(p1, p2, q1) / lp;
    let d4 = cross(p1, p2, q2) / lp;
    let eps = 1e-3;
    if [d1, d2, d3, d4].iter().any(|d| d.abs() < eps) {
        return None;
    }
    Some(d1.signum() != d2.signum() && d3.signum() != d4.signum())
}

#[test]
fn knocked_back_monsters_network_still_runs_but_outputs_ignored() {
    // turn = tanh(input 4), thrust = tanh(20 * input 4): the monster would move only on the
    // step after a bat hit, when it is knocked back. Its network runs (the trace reports the
    // outputs of that step, then 0 the step after) but it is pushed backward regardless.
    let net = net(&[(4, 1.0)], &[(4, 20.0)]);
    let cfg = BattleConfig::default();
    let mut checked = 0;
    for seed in 0..4 {
        let o = play(&cfg, vec![net.clone()], Task::Fight, 1.0, [0; 4], seed);
        let tr = trace(&o);
        for t in 0..tr.frames.len().saturating_sub(3) {
            for s in 0..4 {
                if !has(&tr.frames[t], "bat_hit", Some(s as u8))
                    || has(&tr.frames[t], "respawn", None)
                    || has(&tr.frames[t + 1], "respawn", None)
                    || !tr.frames[t + 1].monsters[s].alive
                {
                    continue;
                }
                let (g, h) = (&tr.frames[t + 1], &tr.frames[t + 2]);
                let outs = g.monsters[s].outputs.clone().unwrap();
                close(outs[0], 1.0f64.tanh(), 1e-4, "turn output computed");
                assert_eq!(outs[1], 1.0, "thrust output computed");
                assert_eq!(g.monsters[s].knockback, 5);
                let hd = g.monsters[s].heading as f64;
                close(h.monsters[s].heading, hd, 1e-6, "turn ignored");
                close_pt(mp(h, s), add(mp(g, s), u64v(hd), -4.0), 1e-3, "pushed");
                let outs2 = h.monsters[s].outputs.clone().unwrap();
                assert_eq!(outs2, vec![0.0, 0.0], "network ran again");
                checked += 1;
            }
        }
    }
    assert!(checked >= 5, "{checked}");
}

// ---------------------------------------------------------------------------------------------
// Whole-episode audits of hits and knockback
// ---------------------------------------------------------------------------------------------

#[test]
fn bat_hits_in_an_episode_follow_the_sweep_rule() {
    let mut hits = 0;
    for (cfg, o, _) in lively(Task::Fight) {
        let tr = trace(&o);
        let reach = (cfg.bat_length + cfg.radius) as f64;
        for t in 0..tr.frames.len() - 1 {
            let (f, g) = (&tr.frames[t], &tr.frames[t + 1]);
            for s in 0..4 {
                let hit = has(f, "bat_hit", Some(s as u8));
                hits += hit as usize;
                if !f.monsters[s].alive || f.monsters[s].knockback > 0 {
                    assert!(!hit, "t {t}: slot {s} is dead or invulnerable");
                    continue;
                }
                if f.opponent.knockback > 0 {
                    assert!(!hit, "t {t}: the swing is suspended");
                    continue;
                }
                if contact(f).is_some() || has(f, "respawn", None) {
                    continue; // post-move state not in the next frame
                }
                let k = f.opponent.swing_phase as f64;
                if f.opponent.swing_phase == 10 {
                    assert!(!hit, "t {t}: the return step sweeps nothing");
                    continue;
                }
                let lo = -PI64 / 2.0 + k * PI64 / 10.0;
                let hi = lo + PI64 / 10.0;
                let p = mp(g, s);
                let d = dist(p, op(g));
                let b = brg(op(g), g.opponent.heading as f64, p);
                let r = cfg.radius as f64;
                if (d - reach).abs() < 1e-3 || (d - r).abs() < 1e-3 {
                    continue;
                }
                let delta = (r / d).min(1.0).asin();
                if (b - (lo - delta)).abs() < 1e-4 || (b - (hi + delta)).abs() < 1e-4 {
                    continue;
                }
                let expected = d <= reach && (d <= r || (b >= lo - delta && b <= hi + delta));
                assert_eq!(hit, expected, "t {t} slot {s}: d {d} b {b} sweep {k}");
            }
        }
    }
    assert!(hits > 50, "{hits}");
}

#[test]
fn contact_hits_in_an_episode_follow_the_nearest_rule() {
    let mut contacts = 0;
    for task in [Task::Fight, Task::Flight] {
        for (cfg, o, _) in lively(task) {
            let tr = trace(&o);
            let reach = 2.0 * cfg.radius as f64;
            for t in 0..tr.frames.len() - 1 {
                let (f, g) = (&tr.frames[t], &tr.frames[t + 1]);
                let c = contact(f);
                contacts += c.is_some() as usize;
                if f.opponent.knockback > 0 {
                    assert_eq!(c, None, "t {t}: the opponent is invulnerable");
                    continue;
                }
                if has(f, "respawn", None) {
                    continue;
                }
                let mut cands: Vec<(f64, usize)> = (0..4)
                    .filter(|&s| {
                        f.monsters[s].alive
                            && f.monsters[s].knockback == 0
                            && !has(f, "bat_hit", Some(s as u8))
                    })
                    .map(|s| (dist(mp(g, s), op(g)), s))
                    .collect();
                if cands.iter().any(|&(d, _)| (d - reach).abs() < 1e-3) {
                    continue;
                }
                cands.retain(|&(d, _)| d < reach);
                cands.sort_by(|a, b| a.partial_cmp(b).unwrap());
                if cands.len() > 1 && cands[1].0 - cands[0].0 < 1e-4 {
                    continue;
                }
                let expected = cands.first().map(|&(_, s)| s as u8);
                assert_eq!(c, expected, "{task:?} t {t}");
            }
        }
    }
    assert!(contacts > 20, "{contacts}");
}

#[test]
fn knockback_in_an_episode_faces_the_attacker_and_lasts_5_steps() {
    let mut checked = 0;
    for (cfg, o, _) in lively(Task::Fight) {
        let tr = trace(&o);
        let n = tr.frames.len();
        let mut bat_count = [0; 4];
        for t in 0..n - 1 {
            let (f, g) = (&tr.frames[t], &tr.frames[t + 1]);
            let respawn = has(f, "respawn", None);
            // Monsters hit by the bat.
            for s in 0..4 {
                if !has(f, "bat_hit", Some(s as u8)) {
                    continue;
                }
                bat_count[s] += 1;
                assert_eq!(g.monsters[s].hp, f.monsters[s].hp - cfg.damage);
                if !g.monsters[s].alive || respawn {
                    continue;
                }
                assert_eq!(g.monsters[s].knockback, 5);
                let face = brg(mp(g, s), g.monsters[s].heading as f64, op(g));
                assert!(face.abs() < 1e-4, "t {t}: slot {s} faces the fighter");
                let hd = g.monsters[s].heading as f64;
                let mut p = mp(g, s);
                for k in 1..=5 {
                    if t + 1 + k >= n || has(&tr.frames[t + k], "respawn", None) {
                        break;
                    }
                    let h = &tr.frames[t + 1 + k];
                    assert!(!has(&tr.frames[t + k], "bat_hit", Some(s as u8)));
                    if !h.monsters[s].alive {
                        break;
                    }
                    p = add(p, u64v(hd), -cfg.knockback_speed as f64);
                    close_pt(mp(h, s), p, 1e-3, &format!("t {t} push {k}"));
                    assert_eq!(h.monsters[s].knockback, 5 - k as u8);
                    close(h.monsters[s].heading, hd, 1e-6, "heading held");
                }
                checked += 1;
            }
            // The opponent hit by contact.
            if let Some(c) = contact(f) {
                let c = c as usize;
                if respawn {
                    assert_eq!(f.opponent.hp, cfg.damage);
                    continue;
                }
                assert_eq!(g.opponent.hp, f.opponent.hp - cfg.damage);
                assert_eq!(g.opponent.knockback, 5);
                assert_eq!(g.opponent.swing_phase, 0);
                let face = brg(op(g), g.opponent.heading as f64, mp(g, c));
                assert!(face.abs() < 1e-4, "t {t}: the fighter faces slot {c}");
                let hd = g.opponent.heading as f64;
                let mut p = op(g);
                for k in 1..=5 {
                    if t + 1 + k >= n {
                        break;
                    }
                    let h = &tr.frames[t + 1 + k];
                    assert_eq!(contact(&tr.frames[t + k]), None);
                    p = add(p, u64v(hd), -cfg.knockback_speed as f64);
                    close_pt(op(h), p, 1e-3, &format!("t {t} fighter push {k}"));
                    assert_eq!(h.opponent.knockback, 5 - k as u8);
                    assert_eq!(h.opponent.swing_phase, 0);
                }
                checked += 1;
            }
        }
        for s in 0..4 {
            assert_eq!(o.damage_taken[s], cfg.damage * bat_count[s]);
        }
    }
    assert!(checked > 50, "{checked}");
}

// ---------------------------------------------------------------------------------------------
// Sensors: 38 inputs per monster
// ---------------------------------------------------------------------------------------------

/// A Fight row with the opponent at `o` and slot 0 at `me`, everyone else far away.
fn solo(task: Task, me: MonsterView, o: OpponentView) -> EpisodeRow {
    row(task, [me, far(1), far(2), far(3)], o)
}

#[test]
fn input_0_bias() {
    let cfg = BattleConfig::default();
    for task in [Task::Fight, Task::Flight] {
        let r = solo(task, monster(3.0, 4.0, 1.0), opponent(0.0, 0.0, 0.0));
        for s in 0..4 {
            assert_eq!(inputs(&cfg, &r, s)[0], 1.0);
        }
    }
}

#[test]
fn input_1_difference_from_opponent_heading() {
    let cfg = BattleConfig::default();
    for (mine, theirs, expected) in [
        (0.5f32, -2.5f32, -3.0 / PI64),
        (3.0, -3.0, (-6.0 + TAU64) / PI64),
        (-3.0, 3.0, (6.0 - TAU64) / PI64),
        (0.0, 5.0, (5.0 - TAU64) / PI64),
        (1.0, 1.0, 0.0),
    ] {
        let r = solo(
            Task::Fight,
            monster(10.0, 0.0, mine),
            opponent(0.0, 0.0, theirs),
        );
        close(
            inputs(&cfg, &r, 0)[1],
            expected,
            1e-5,
            &format!("{mine} vs {theirs}"),
        );
    }
}

#[test]
fn input_2_angle_to_opponent() {
    let cfg = BattleConfig::default();
    for (x, y, h, expected) in [
        (10.0f32, 0.0f32, FRAC_PI_2, 0.5),
        (3.0, 4.0, PI, (4.0f64 / 3.0).atan() / PI64),
        (0.0, 5.0, 0.0, -0.5),
        (-10.0, 0.0, 0.0, 0.0),
    ] {
        let r = solo(Task::Fight, monster(x, y, h), opponent(0.0, 0.0, 2.0));
        close(
            inputs(&cfg, &r, 0)[2],
            expected,
            1e-5,
            &format!("({x}, {y}) heading {h}"),
        );
    }
}

#[test]
fn input_3_yelp_of_pain() {
    let cfg = BattleConfig::default();
    let mut r = row(
        Task::Fight,
        [far(0), far(1), far(2), far(3)],
        opponent(0.0, 0.0, 0.0),
    );
    for s in 0..4 {
        assert_eq!(inputs(&cfg, &r, s)[3], 0.0);
    }
    r.events.bat_hit[2] = true;
    for s in 0..4 {
        assert_eq!(inputs(&cfg, &r, s)[3], 1.0, "slot {s}");
    }
}

#[test]
fn input_4_just_received_hit() {
    let cfg = BattleConfig::default();
    let mut r = row(
        Task::Fight,
        [far(0), far(1), far(2), far(3)],
        opponent(0.0, 0.0, 0.0),
    );
    r.events.bat_hit[2] = true;
    for s in 0..4 {
        assert_eq!(
            inputs(&cfg, &r, s)[4],
            if s == 2 { 1.0 } else { 0.0 },
            "slot {s}"
        );
    }
}

#[test]
fn input_5_shout_of_encouragement() {
    let cfg = BattleConfig::default();
    let mut r = row(
        Task::Fight,
        [far(0), far(1), far(2), far(3)],
        opponent(0.0, 0.0, 0.0),
    );
    for s in 0..4 {
        assert_eq!(inputs(&cfg, &r, s)[5], 0.0);
    }
    r.events.contact = Some(1);
    for s in 0..4 {
        assert_eq!(inputs(&cfg, &r, s)[5], 1.0, "slot {s}");
    }
}

#[test]
fn input_6_just_delivered_hit() {
    let cfg = BattleConfig::default();
    let mut r = row(
        Task::Fight,
        [far(0), far(1), far(2), far(3)],
        opponent(0.0, 0.0, 0.0),
    );
    r.events.contact = Some(1);
    for s in 0..4 {
        let mut out = [0.0; N_INPUTS];
        flag_inputs(&r, s, &mut out);
        assert_eq!(out[6], if s == 1 { 1.0 } else { 0.0 }, "slot {s}");
        assert_eq!(inputs(&cfg, &r, s)[6], out[6]);
    }
}

#[test]
fn input_7_opponent_out_of_control() {
    let cfg = BattleConfig::default();
    for (kb, expected) in [(0u8, 0.0), (1, 1.0), (3, 1.0), (5, 1.0)] {
        let mut o = opponent(0.0, 0.0, 0.0);
        o.knockback = kb;
        let r = solo(Task::Fight, monster(30.0, 0.0, 0.0), o);
        assert_eq!(inputs(&cfg, &r, 0)[7], expected, "knockback {kb}");
    }
    // In an episode (Flight charge): the prey is knocked back during steps 21-25 and 27.
    let o = flight_charge();
    let tr = trace(&o);
    for t in 15..28 {
        let expected = if (21..=25).contains(&t) || t == 27 {
            1.0
        } else {
            0.0
        };
        for s in 0..4 {
            assert_eq!(
                tr.frames[t].monsters[s].inputs.as_ref().unwrap()[7],
                expected,
                "t {t} slot {s}"
            );
        }
    }
}

#[test]
fn input_8_in_front_of_opponent() {
    let cfg = BattleConfig::default();
    for (x, y, oh, expected) in [
        (10.0f32, 5.0f32, 0.0f32, 1.0),
        (-10.0, 5.0, 0.0, 0.0),
        (0.0, 10.0, 0.0, 0.0), // exactly abeam: not in front
        (-10.0, 0.5, PI, 1.0),
        (10.0, 0.5, PI, 0.0),
        (1.0, 30.0, FRAC_PI_2, 1.0),
    ] {
        let r = solo(Task::Fight, monster(x, y, 0.0), opponent(0.0, 0.0, oh));
        assert_eq!(
            inputs(&cfg, &r, 0)[8],
            expected,
            "({x}, {y}), opponent heading {oh}"
        );
    }
}

#[test]
fn input_9_very_close_bat() {
    let cfg = BattleConfig::default();
    for (x, y, expected) in [
        (45.0f32, 0.0f32, 1.0),
        (45.01, 0.0, 0.0),
        (0.0, -20.0, 1.0),
        (27.0, 36.0, 1.0), // distance 45
        (60.0, 0.0, 0.0),
    ] {
        let r = solo(Task::Fight, monster(x, y, 0.0), opponent(0.0, 0.0, 1.0));
        assert_eq!(inputs(&cfg, &r, 0)[9], expected, "({x}, {y})");
    }
    let r = solo(
        Task::Flight,
        monster(10.0, 0.0, 0.0),
        opponent(0.0, 0.0, 1.0),
    );
    assert_eq!(inputs(&cfg, &r, 0)[9], 0.0, "no bat in Flight");
}

#[test]
fn input_10_close_bat() {
    let cfg = BattleConfig::default();
    for (x, expected9, expected10) in [
        (90.0f32, 0.0, 1.0),
        (90.01, 0.0, 0.0),
        (45.01, 0.0, 1.0),
        (30.0, 1.0, 1.0),
    ] {
        let r = solo(Task::Fight, monster(x, 0.0, 0.0), opponent(0.0, 0.0, 1.0));
        let i = inputs(&cfg, &r, 0);
        assert_eq!((i[9], i[10]), (expected9, expected10), "x {x}");
    }
    let r = solo(
        Task::Flight,
        monster(20.0, 0.0, 0.0),
        opponent(0.0, 0.0, 1.0),
    );
    assert_eq!(inputs(&cfg, &r, 0)[10], 0.0, "no bat in Flight");
}

/// Slot 1 at the origin heading pi/4; slot 0 at (10, 10) heading pi; slot 2 at (-10, 0)
/// heading -pi/2; slot 3 at (0, -10) heading 0, dead or alive.
fn team(slot3_alive: bool) -> EpisodeRow {
    let q = PI / 4.0;
    let m3 = monster(0.0, -10.0, 0.0);
    row(
        Task::Fight,
        [
            monster(10.0, 10.0, PI),
            monster(0.0, 0.0, q),
            monster(-10.0, 0.0, -FRAC_PI_2),
            if slot3_alive { m3 } else { dead(m3) },
        ],
        opponent(500.0, 0.0, 0.0),
    )
}

#[test]
fn input_11_14_difference_from_teammate_heading() {
    let cfg = BattleConfig::default();
    let i = inputs(&cfg, &team(true), 1);
    close(i[11], 0.75, 1e-5, "slot 0");
    assert_eq!(i[12], 0.0, "own slot");
    close(i[13], -0.75, 1e-5, "slot 2");
    close(i[14], -0.25, 1e-5, "slot 3");
    let i = inputs(&cfg, &team(false), 1);
    assert_eq!(i[14], 0.0, "dead teammate");
    close(i[11], 0.75, 1e-5, "slot 0");
}

#[test]
fn input_15_18_angle_to_teammate() {
    let cfg = BattleConfig::default();
    let i = inputs(&cfg, &team(true), 1);
    close(i[15], 0.0, 1e-5, "slot 0 straight ahead");
    assert_eq!(i[16], 0.0, "own slot");
    close(i[17], 0.75, 1e-5, "slot 2");
    close(i[18], -0.75, 1e-5, "slot 3");
    let i = inputs(&cfg, &team(false), 1);
    assert_eq!(i[18], 0.0, "dead teammate");
    close(i[17], 0.75, 1e-5, "slot 2");
}

#[test]
fn input_19_22_teammate_just_delivered_hit() {
    let cfg = BattleConfig::default();
    let mut r = team(true);
    r.events.contact = Some(2);
    for s in 0..4 {
        let i = inputs(&cfg, &r, s);
        for j in 0..4 {
            let expected = if j == 2 && s != 2 { 1.0 } else { 0.0 };
            assert_eq!(i[19 + j], expected, "slot {s} sees {j}");
        }
    }
    // A dead teammate's slot reads 0.
    let mut r = team(false);
    r.events.contact = Some(3);
    assert_eq!(inputs(&cfg, &r, 1)[22], 0.0);
    r.events.contact = None;
    assert_eq!(inputs(&cfg, &r, 1)[19..23], [0.0; 4]);
}

#[test]
fn input_23_27_opponent_rays() {
    let cfg = BattleConfig::default();
    let h = 0.3f32;
    let me = monster(0.0, 0.0, h);
    for k in 0..5 {
        let p = unit(h + RAYS[k] as f32) * 35.0;
        let r = solo(Task::Fight, me, opponent(p.x, p.y, 0.0));
        let i = inputs(&cfg, &r, 0);
        for j in 0..5 {
            assert_eq!(i[23 + j], (j == k) as u8 as f32, "opponent on ray {k}: {j}");
        }
        assert_eq!(i[28..33], [0.0; 5], "no monster on the rays");
    }
    // Ray 0 has length 40: it reaches a disc of radius 10 centred 49.5 ahead, not 50.5.
    let me0 = monster(0.0, 0.0, 0.0);
    let at = |x: f32, y: f32| inputs(&cfg, &solo(Task::Flight, me0, opponent(x, y, 0.0)), 0)[23];
    assert_eq!(at(49.5, 0.0), 1.0);
    assert_eq!(at(50.5, 0.0), 0.0);
    assert_eq!(at(20.0, 9.5), 1.0);
    assert_eq!(at(20.0, 10.5), 0.0);
    assert_eq!(at(-5.0, 0.0), 1.0, "the ray starts inside the disc");
    assert_eq!(at(-15.0, 0.0), 0.0, "rays point forward only");
}

#[test]
fn input_28_32_monster_rays() {
    let cfg = BattleConfig::default();
    let h = -1.0f32;
    let me = monster(0.0, 0.0, h);
    for k in 0..5 {
        let p = unit(h + RAYS[k] as f32) * 35.0;
        let mate = monster(p.x, p.y, 0.0);
        let r = row(
            Task::Fight,
            [me, far(1), mate, far(3)],
            opponent(500.0, 500.0, 0.0),
        );
        let i = inputs(&cfg, &r, 0);
        for j in 0..5 {
            assert_eq!(i[28 + j], (j == k) as u8 as f32, "teammate on ray {k}: {j}");
        }
        assert_eq!(i[23..28], [0.0; 5]);
        // Seen by another monster's rays only: slot 2's own disc does not count for itself.
        let mut alone = r.clone();
        alone.monsters[0] = far(0);
        assert_eq!(inputs(&cfg, &alone, 2)[28..33], [0.0; 5]);
        // Dead, it is not seen.
        let mut gone = r.clone();
        gone.monsters[2] = dead(mate);
        assert_eq!(inputs(&cfg, &gone, 0)[28..33], [0.0; 5]);
    }
}

#[test]
fn input_33_37_bat_rays() {
    let cfg = BattleConfig::default();
    let h = 0.3f32;
    let me = monster(0.0, 0.0, h);
    for k in 0..5 {
        // The bat crosses ray k at right angles, 39 from the monster, where no other ray
        // reaches (they would need length 39 / cos(pi/8) = 42.2).
        let a = h + RAYS[k] as f32;
        let p = unit(a) * 39.0;
        let n = unit(a + FRAC_PI_2);
        let at = p + n * 17.5;
        let mut o = opponent(at.x, at.y, a - FRAC_PI_2);
        o.swing_phase = 5; // bat straight ahead of the fighter: towards -n
        let r = solo(Task::Fight, me, o);
        let i = inputs(&cfg, &r, 0);
        for j in 0..5 {
            assert_eq!(i[33 + j], (j == k) as u8 as f32, "bat on ray {k}: {j}");
        }
        // Phase 10: the bat points along +u, away from every ray.
        let mut o10 = o;
        o10.swing_phase = 10;
        let i = inputs(&cfg, &solo(Task::Fight, me, o10), 0);
        assert_eq!(i[33..38], [0.0; 5], "phase 10");
        // Flight: no bat.
        let i = inputs(&cfg, &solo(Task::Flight, me, o), 0);
        assert_eq!(i[33..38], [0.0; 5], "Flight");
    }
}

#[test]
fn sensor_slices_cover_every_input_once() {
    let mut seen = [0; N_INPUTS];
    for d in sensors::BATTLE_SENSORS.iter() {
        for r in d.ranges {
            for k in r.clone() {
                seen[k] += 1;
            }
        }
    }
    assert_eq!(seen, [1; N_INPUTS]);
    // opponent_inputs writes 0-2 and 7-10 only.
    let cfg = BattleConfig::default();
    let r = solo(
        Task::Fight,
        monster(10.0, 0.0, 0.0),
        opponent(0.0, 0.0, 0.0),
    );
    let mut out = [9.0; N_INPUTS];
    opponent_inputs(&cfg, &r, &body_of(&r.monsters[0]), &mut out);
    for k in 3..7 {
        assert_eq!(out[k], 9.0);
    }
    assert_eq!(out[11], 9.0);
}

#[test]
fn geometry_helpers_match_their_definitions() {
    // bearing(A, q) = wrap(atan2(q - A.pos) - A.heading)
    close(
        bearing(v(1.0, 1.0), 0.5, v(1.0, 3.0)),
        PI64 / 2.0 - 0.5,
        1e-6,
        "bearing",
    );
    close(angle_of(v(-1.0, 0.0)), PI64, 1e-6, "angle_of");
    assert!(segment_meets_disc(
        Vec2::ZERO,
        v(40.0, 0.0),
        v(45.0, 0.0),
        10.0
    ));
    assert!(!segments_meet(
        Vec2::ZERO,
        v(40.0, 0.0),
        v(41.0, -5.0),
        v(41.0, 5.0)
    ));
}

// ---------------------------------------------------------------------------------------------
// Objectives and goals
// ---------------------------------------------------------------------------------------------

#[test]
fn task_objectives_have_spec_minimum_and_goal() {
    let cfg = BattleConfig::default();
    let fight = Task::Fight.objectives(&cfg);
    let names: Vec<&str> = fight.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["damage_dealt", "damage_received", "time_alive"]);
    let mm: Vec<(f32, f32)> = fight.iter().map(|o| (o.minimum, o.goal)).collect();
    assert_eq!(mm, [(0.0, 50.0), (-50.0, -20.0), (0.0, 540.0)]);
    let flight = Task::Flight.objectives(&cfg);
    assert_eq!(flight.len(), 1);
    assert_eq!(flight[0].name, "flight_damage_dealt");
    assert_eq!((flight[0].minimum, flight[0].goal), (0.0, 100.0));
}

fn outcome(task: Task) -> EpisodeOutcome {
    EpisodeOutcome {
        task,
        steps_run: 600,
        end: EndReason::Time,
        objectives: vec![],
        damage_dealt: 0,
        damage_taken: [0; 4],
        time_alive: [0; 4],
        mode_usage: Default::default(),
        non_finite_outputs: 0,
        trace: None,
    }
}

#[test]
fn objective_damage_dealt_is_total_damage_to_the_fighter() {
    let mut out = outcome(Task::Fight);
    out.damage_dealt = 70;
    assert_eq!(objectives(Task::Fight, &out)[0], 70.0);
    // In an episode: seven contact hits, one respawn in between: 70 (more than 50).
    let o = fight_charge();
    assert_eq!(o.damage_dealt, 70);
    assert_eq!(o.objectives[0], 70.0);
    assert_eq!(trace(&o).objectives["damage_dealt"], 70.0);
}

#[test]
fn objective_damage_received_is_minus_mean_damage_taken() {
    let mut out = outcome(Task::Fight);
    out.damage_taken = [10, 20, 50, 0];
    assert_eq!(objectives(Task::Fight, &out)[1], -20.0);
    // In an episode: each bat hit costs 10; the objective is minus the mean over 4.
    let cfg = BattleConfig::default();
    let mut total_hits = 0;
    for seed in 0..4 {
        let o = play(&cfg, vec![homing()], Task::Fight, 1.0, [0; 4], seed);
        let tr = trace(&o);
        let mut hits = [0i32; 4];
        for f in &tr.frames {
            for s in 0..4 {
                hits[s] += has(f, "bat_hit", Some(s as u8)) as i32;
            }
        }
        assert_eq!(o.damage_taken, hits.map(|h| 10 * h));
        let expected = -(hits.iter().sum::<i32>() as f32 * 10.0) / 4.0;
        assert_eq!(o.objectives[1], expected, "seed {seed}");
        total_hits += hits.iter().sum::<i32>();
    }
    assert!(total_hits > 0);
    // No bat hit: 0.
    assert_eq!(fight_charge().objectives[1], 0.0);
}

#[test]
fn objective_time_alive_is_mean_steps_alive_t_if_alive_at_end() {
    let mut out = outcome(Task::Fight);
    out.time_alive = [600, 300, 120, 600];
    assert_eq!(objectives(Task::Fight, &out)[2], 405.0);
    // Everyone alive at the end: T.
    let o = fight_charge();
    assert_eq!(o.time_alive, [100; 4]);
    assert_eq!(o.objectives[2], 100.0);
    // A monster dying in step t (0-based) was alive for t steps.
    let cfg = BattleConfig {
        damage: 50,
        ..Default::default()
    };
    let o = play(&cfg, vec![still()], Task::Fight, 1.0, [0; 4], 1);
    let tr = trace(&o);
    let mut expected = [cfg.steps; 4];
    for f in &tr.frames {
        for s in 0..4 {
            if has(f, "monster_death", Some(s as u8)) {
                expected[s] = f.t;
            }
        }
    }
    assert_eq!(o.time_alive, expected);
    let mean = expected.iter().sum::<u32>() as f32 / 4.0;
    assert_eq!(o.objectives[2], mean);
    // Some alive at the end, some dead: search homing episodes that run to T.
    let cfg = BattleConfig {
        steps: 120,
        ..Default::default()
    };
    let mut mixed = false;
    for seed in 0..10 {
        let o = play(&cfg, vec![homing()], Task::Fight, 1.0, [0; 4], seed);
        let tr = trace(&o);
        let last = tr.frames.last().unwrap();
        let mut expected = [0u32; 4];
        for s in 0..4 {
            expected[s] = if last.monsters[s].alive {
                120
            } else {
                tr.frames
                    .iter()
                    .find(|f| has(f, "monster_death", Some(s as u8)))
                    .unwrap()
                    .t
            };
        }
        assert_eq!(o.time_alive, expected, "seed {seed}");
        mixed |= expected.contains(&120) && expected.iter().any(|&x| x < 120);
    }
    assert!(mixed);
}

#[test]
fn objective_flight_damage_dealt_is_total_damage_to_the_prey() {
    let out = EpisodeOutcome {
        damage_dealt: 30,
        ..outcome(Task::Flight)
    };
    assert_eq!(objectives(Task::Flight, &out), vec![30.0]);
    let o = flight_charge();
    assert_eq!(o.damage_dealt, 20);
    assert_eq!(o.objectives, vec![20.0]);
    assert_eq!(trace(&o).objectives["flight_damage_dealt"], 20.0);
}
