//! The reference episode: one episode played by a plain, scalar loop that follows battle.md line
//! by line, with no ECS, no episode row and its own network activation (two arrays, previous and
//! current). It shares with the engine only the elementary functions of [`crate::base::math`],
//! the geometry of [`crate::base::geometry`], the configuration and the trace types. The batched
//! world must match it bit for bit: `systems/tests/batch_matches_reference.rs` plays random
//! batches both ways ([`play_spec`] for each episode) and compares every outcome and trace.
//!
//! Read it as the spec in code: [`play`] runs the nine steps of "One step, in order" in order.

// The reference follows the spec's wording: slots by index, and the swing rule's cases one by
// one even where two of them do the same thing.
#![allow(clippy::needless_range_loop, clippy::if_same_then_else)]

use crate::base::components::monster_seed;
use crate::base::config::{BattleConfig, Task};
use crate::base::episode::EpisodeSpec;
use crate::base::geometry::{bearing, segment_meets_disc, segments_meet, wrap};
use crate::base::table::EndReason;
use crate::base::trace::{Frame, MonsterFrame, OpponentFrame, Trace, TraceEvent};
use crate::rules::network::{Arbitration, NetworkDesc};
use glam::Vec2;
use rand::{Rng, SeedableRng};
use std::f32::consts::{FRAC_PI_2, PI, TAU};

/// A network activated the obvious way: values of the previous step and of this pass.
pub struct RefNet {
    desc: NetworkDesc,
    order: Vec<u32>,
    prev: Vec<f32>,
    cur: Vec<f32>,
}

impl RefNet {
    pub fn new(desc: &NetworkDesc) -> Self {
        let n = desc.nodes.len();
        RefNet {
            desc: desc.clone(),
            order: desc.nodes.iter().map(|n| n.id).collect(),
            prev: vec![0.0; n],
            cur: vec![0.0; n],
        }
    }
    fn pos(&self, id: u32) -> usize {
        self.order.iter().position(|&x| x == id).unwrap()
    }
    pub fn reset(&mut self) {
        self.prev.iter_mut().for_each(|v| *v = 0.0);
        self.cur.iter_mut().for_each(|v| *v = 0.0);
    }
    pub fn activate(&mut self, inputs: &[f32]) {
        let n_in = inputs.len();
        self.cur[..n_in].copy_from_slice(inputs);
        for t in n_in..self.order.len() {
            let mut sum = 0.0f32;
            for l in &self.desc.links {
                if self.pos(l.target) != t {
                    continue;
                }
                let s = self.pos(l.source);
                // A forward link reads this pass; a recurrent one (source not before target) the previous step.
                let v = if s < t { self.cur[s] } else { self.prev[s] };
                // Each product added with one rounding, as the engine defines it.
                sum = l.weight.mul_add(v, sum);
            }
            self.cur[t] = crate::base::math::tanh(sum);
        }
        self.prev.copy_from_slice(&self.cur);
    }
    fn value(&self, id: u32) -> f32 {
        self.cur[self.pos(id)]
    }
    /// The driving mode: the task's under multitask arbitration; under softmax arbitration a
    /// draw of one uniform `u` in [0, 1) from the monster's generator (more than one mode only),
    /// weights `exp((pref - max) / temperature)` and the first mode whose running sum passes
    /// `u * total`; otherwise the highest preference.
    pub fn mode(&self, task: Task, rng: &mut impl Rng) -> usize {
        let modes = &self.desc.modes;
        match self.desc.arbitration {
            Arbitration::Multitask => return task.index().min(modes.len() - 1),
            Arbitration::Softmax { temperature } => {
                if modes.len() == 1 {
                    return 0;
                }
                let u: f64 = rng.random();
                let prefs: Vec<f32> = modes
                    .iter()
                    .map(|m| self.value(m.preference.unwrap()))
                    .collect();
                if prefs.iter().all(|p| p.is_nan()) {
                    return 0;
                }
                let max = prefs
                    .iter()
                    .filter(|p| !p.is_nan())
                    .fold(f32::NEG_INFINITY, |a, &b| if b > a { b } else { a });
                let w: Vec<f64> = prefs
                    .iter()
                    .map(|&p| {
                        if p.is_nan() {
                            0.0
                        } else {
                            crate::base::math::exp((p as f64 - max as f64) / temperature as f64)
                        }
                    })
                    .collect();
                let total: f64 = w.iter().sum();
                let r = u * total;
                let mut running = 0.0;
                let mut chosen = None;
                for (m, &wm) in w.iter().enumerate() {
                    if wm > 0.0 {
                        running += wm;
                        if r < running {
                            return m;
                        }
                        chosen = Some(m);
                    }
                }
                return chosen.unwrap();
            }
            Arbitration::Preference => {}
        }
        let mut best = 0;
        for m in 1..self.desc.modes.len() {
            let p = self.value(self.desc.modes[m].preference.unwrap());
            let b = self.value(self.desc.modes[best].preference.unwrap());
            if p > b || (b.is_nan() && !p.is_nan()) {
                best = m;
            }
        }
        best
    }
    pub fn outputs(&self) -> Vec<f32> {
        let mut v = Vec::new();
        for m in &self.desc.modes {
            v.push(self.value(m.turn));
            v.push(self.value(m.thrust));
            if let Some(p) = m.preference {
                v.push(self.value(p));
            }
        }
        v
    }
    pub fn action(&self, m: usize) -> (f32, f32) {
        let clean = |x: f32| {
            if x.is_finite() {
                x.clamp(-1.0, 1.0)
            } else {
                0.0
            }
        };
        (
            clean(self.value(self.desc.modes[m].turn)),
            clean(self.value(self.desc.modes[m].thrust)),
        )
    }
}

#[derive(Clone, Copy)]
struct Agent {
    pos: Vec2,
    heading: f32,
    hp: i32,
    kb: u8,
    alive: bool,
}

fn dir(h: f32) -> Vec2 {
    let (s, c) = crate::base::math::sin_cos(h);
    Vec2::new(c, s)
}

fn d2(a: Vec2, b: Vec2) -> f32 {
    let d = b - a;
    d.x.mul_add(d.x, d.y * d.y)
}

/// `pos + d * len`, each coordinate rounded once (the engine's move).
fn along(pos: Vec2, d: Vec2, len: f32) -> Vec2 {
    Vec2::new(d.x.mul_add(len, pos.x), d.y.mul_add(len, pos.y))
}

fn at(d: Vec2) -> f32 {
    crate::base::math::atan2(d.y, d.x)
}

fn b01(b: bool) -> f32 {
    if b { 1.0 } else { 0.0 }
}

/// What [`play`] returns: the fields of a batch's `EpisodeOutcome` the reference computes, and
/// the episode's full trace.
pub struct RefOutcome {
    pub steps_run: u32,
    pub end: EndReason,
    pub objectives: Vec<f32>,
    pub damage_taken: [i32; 4],
    pub time_alive: [u32; 4],
    pub mode_usage: [Vec<u32>; 4],
    pub trace: Trace,
}

fn frame(t: u32, opp: &Agent, phase: u8, ms: &[Agent; 4]) -> Frame {
    Frame {
        t,
        opponent: OpponentFrame {
            x: opp.pos.x,
            y: opp.pos.y,
            heading: opp.heading,
            hp: opp.hp,
            knockback: opp.kb,
            swing_phase: phase,
        },
        monsters: (0..4)
            .map(|s| MonsterFrame {
                slot: s as u8,
                alive: ms[s].alive,
                x: ms[s].pos.x,
                y: ms[s].pos.y,
                heading: ms[s].heading,
                hp: ms[s].hp,
                knockback: ms[s].kb,
                inputs: None,
                outputs: None,
                mode: None,
            })
            .collect(),
        events: vec![],
    }
}

fn ev(kind: &str, slot: Option<usize>) -> TraceEvent {
    TraceEvent {
        kind: kind.into(),
        slot: slot.map(|s| s as u8),
    }
}

/// Plays one episode the plain way.
pub fn play(
    cfg: &BattleConfig,
    nets: &[&NetworkDesc; 4],
    task: Task,
    level: f32,
    seed: u64,
) -> RefOutcome {
    let fight = task == Task::Fight;
    let r = cfg.radius;
    let w = cfg.turn_rate;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut brains: Vec<RefNet> = nets.iter().map(|d| RefNet::new(d)).collect();
    // Each monster's own generator, seeded from the episode seed and its slot.
    let mut monster_rngs: Vec<rand_pcg::Pcg64Mcg> = (0..4)
        .map(|s| rand_pcg::Pcg64Mcg::seed_from_u64(monster_seed(seed, s)))
        .collect();
    let start = |s: usize| {
        let a = s as f32 * FRAC_PI_2;
        let (s, c) = crate::base::math::sin_cos(a);
        let p = Vec2::new(c, s) * cfg.spawn_distance;
        (p, at(-p))
    };
    let mut opp = Agent {
        pos: Vec2::ZERO,
        heading: rng.random::<f32>() * TAU,
        hp: cfg.health,
        kb: 0,
        alive: true,
    };
    let mut phase: u8 = 0;
    let mut ms = [opp; 4];
    for s in 0..4 {
        let (p, h) = start(s);
        ms[s] = Agent {
            pos: p,
            heading: h,
            hp: cfg.health,
            kb: 0,
            alive: true,
        };
    }
    let mut prev_bat = [false; 4];
    let mut prev_contact: Option<usize> = None;
    let mut damage_dealt = 0;
    let mut taken = [0i32; 4];
    let mut death: [Option<u32>; 4] = [None; 4];
    let mut usage: [Vec<u32>; 4] = std::array::from_fn(|s| vec![0; nets[s].modes.len()]);
    let mut frames = Vec::new();
    let bat_angle = |k: u8| -PI / 2.0 + k as f32 * (PI / (cfg.swing_phases - 1) as f32);
    let reach = cfg.bat_length + r;
    let mut t = 0u32;
    let end;
    loop {
        let mut fr = frame(t, &opp, phase, &ms);
        // 1. Sense.
        let mut inputs = [[0.0f32; 38]; 4];
        for s in 0..4 {
            if !ms[s].alive {
                continue;
            }
            let me = ms[s];
            let x = &mut inputs[s];
            x[0] = 1.0;
            x[1] = wrap(opp.heading - me.heading) / PI;
            x[2] = bearing(me.pos, me.heading, opp.pos) / PI;
            x[3] = b01(prev_bat.iter().any(|&b| b));
            x[4] = b01(prev_bat[s]);
            x[5] = b01(prev_contact.is_some());
            x[6] = b01(prev_contact == Some(s));
            x[7] = b01(opp.kb > 0);
            x[8] = b01(bearing(opp.pos, opp.heading, me.pos).abs() < FRAC_PI_2);
            let dd = d2(me.pos, opp.pos);
            x[9] = b01(fight && dd <= reach * reach);
            x[10] = b01(fight && dd <= (2.0 * reach) * (2.0 * reach));
            for j in 0..4 {
                if j == s || !ms[j].alive {
                    continue;
                }
                x[11 + j] = wrap(ms[j].heading - me.heading) / PI;
                x[15 + j] = bearing(me.pos, me.heading, ms[j].pos) / PI;
                x[19 + j] = b01(prev_contact == Some(j));
            }
            let tip = opp.pos + dir(opp.heading + bat_angle(phase)) * cfg.bat_length;
            let a = cfg.ray_spacing;
            for (k, ang) in [0.0, a, -a, 2.0 * a, -2.0 * a].into_iter().enumerate() {
                // The facing turned by the ray's angle, sums of products rounded once.
                let (f, a) = (dir(me.heading), dir(ang));
                let d = Vec2::new(f.x.mul_add(a.x, -(f.y * a.y)), f.y.mul_add(a.x, f.x * a.y));
                let end = along(me.pos, d, cfg.ray_length);
                x[23 + k] = b01(segment_meets_disc(me.pos, end, opp.pos, r));
                x[28 + k] = b01((0..4).any(|j| {
                    j != s && ms[j].alive && segment_meets_disc(me.pos, end, ms[j].pos, r)
                }));
                x[33 + k] = b01(fight && segments_meet(me.pos, end, opp.pos, tip));
            }
        }
        // 2. Think.
        let mut acts = [(0.0f32, 0.0f32); 4];
        for s in 0..4 {
            if !ms[s].alive {
                continue;
            }
            brains[s].activate(&inputs[s]);
            let m = brains[s].mode(task, &mut monster_rngs[s]);
            acts[s] = brains[s].action(m);
            if ms[s].kb == 0 {
                usage[s][m] += 1;
            }
            let f = &mut fr.monsters[s];
            f.inputs = Some(inputs[s].to_vec());
            f.outputs = Some(brains[s].outputs());
            f.mode = Some(m as u8);
        }
        // 3. Decide the opponent's action.
        let nearest = |front: bool| {
            let mut best: Option<(usize, f32)> = None;
            for j in 0..4 {
                if !ms[j].alive
                    || (front && bearing(opp.pos, opp.heading, ms[j].pos).abs() >= FRAC_PI_2)
                {
                    continue;
                }
                let d = d2(opp.pos, ms[j].pos);
                if best.is_none() || d < best.unwrap().1 {
                    best = Some((j, d));
                }
            }
            best.map(|b| b.0)
        };
        let target = if fight {
            nearest(true).or_else(|| nearest(false))
        } else {
            nearest(false)
        };
        let opp_turn = target.map_or(0.0, |j| {
            (bearing(opp.pos, opp.heading, ms[j].pos) / w).clamp(-1.0, 1.0)
        });
        let opp_thrust = if fight { 1.0 } else { -1.0 };
        // 4. Move.
        let mut inv = [false; 4];
        for s in 0..4 {
            if !ms[s].alive {
                continue;
            }
            let m = &mut ms[s];
            if m.kb > 0 {
                inv[s] = true;
                m.pos = along(m.pos, dir(m.heading), -cfg.knockback_speed);
                m.kb -= 1;
            } else {
                m.heading = wrap(acts[s].0.mul_add(w, m.heading));
                m.pos = along(m.pos, dir(m.heading), acts[s].1 * cfg.monster_speed);
            }
        }
        let opp_inv = opp.kb > 0;
        if opp_inv {
            opp.pos = along(opp.pos, dir(opp.heading), -cfg.knockback_speed);
            opp.kb -= 1;
        } else {
            opp.heading = wrap(opp_turn.mul_add(w, opp.heading));
            opp.pos = along(
                opp.pos,
                dir(opp.heading),
                opp_thrust * (level * cfg.monster_speed),
            );
        }
        let mut sweep = None;
        if fight {
            if opp_inv {
                phase = 0;
            } else if phase as u32 + 1 >= cfg.swing_phases {
                phase = 0;
            } else {
                sweep = Some((phase, phase + 1));
                phase += 1;
            }
        }
        // 5. Bat.
        let mut bat = [false; 4];
        if let Some((k0, k1)) = sweep {
            for s in 0..4 {
                if !ms[s].alive || inv[s] {
                    continue;
                }
                let d = (ms[s].pos - opp.pos).length();
                let hit = if d > reach {
                    false
                } else if d <= r {
                    true
                } else {
                    let delta = (r / d).min(1.0).asin();
                    let b = bearing(opp.pos, opp.heading, ms[s].pos);
                    b >= bat_angle(k0) - delta && b <= bat_angle(k1) + delta
                };
                if hit {
                    bat[s] = true;
                    fr.events.push(ev("bat_hit", Some(s)));
                }
            }
        }
        // 6. Contact.
        let mut contact = None;
        if !opp_inv {
            let mut best: Option<(usize, f32)> = None;
            for s in 0..4 {
                if !ms[s].alive || inv[s] || bat[s] {
                    continue;
                }
                let d = d2(opp.pos, ms[s].pos);
                if d < (2.0 * r) * (2.0 * r) && (best.is_none() || d < best.unwrap().1) {
                    best = Some((s, d));
                }
            }
            if let Some((s, _)) = best {
                contact = Some(s);
                fr.events.push(ev("contact_hit", Some(s)));
                opp.hp -= cfg.damage;
                damage_dealt += cfg.damage;
                opp.kb = cfg.knockback_steps as u8;
                opp.heading = at(ms[s].pos - opp.pos);
                phase = 0;
            }
        }
        for s in 0..4 {
            if bat[s] {
                ms[s].hp -= cfg.damage;
                taken[s] += cfg.damage;
                ms[s].kb = cfg.knockback_steps as u8;
                ms[s].heading = at(opp.pos - ms[s].pos);
            }
        }
        // 7. Deaths and respawn.
        for s in 0..4 {
            if ms[s].alive && ms[s].hp <= 0 {
                ms[s].alive = false;
                death[s] = Some(t);
                fr.events.push(ev("monster_death", Some(s)));
            }
        }
        if opp.hp <= 0 {
            fr.events.push(ev("respawn", None));
            opp = Agent {
                pos: Vec2::ZERO,
                heading: rng.random::<f32>() * TAU,
                hp: cfg.health,
                kb: 0,
                alive: true,
            };
            phase = 0;
            for s in 0..4 {
                if ms[s].alive {
                    let (p, h) = start(s);
                    ms[s].pos = p;
                    ms[s].heading = h;
                    ms[s].kb = 0;
                    brains[s].reset();
                }
            }
        }
        t += 1;
        // 8. End checks.
        let alive: Vec<&Agent> = ms.iter().filter(|m| m.alive).collect();
        let mut this_end = None;
        if fight && alive.is_empty() {
            this_end = Some(EndReason::AllDead);
        } else if !fight {
            let g = cfg.escape_margin;
            let inside = !alive.is_empty()
                && opp.pos.x > alive.iter().map(|m| m.pos.x).fold(f32::INFINITY, f32::min) - g
                && opp.pos.x
                    < alive
                        .iter()
                        .map(|m| m.pos.x)
                        .fold(f32::NEG_INFINITY, f32::max)
                        + g
                && opp.pos.y > alive.iter().map(|m| m.pos.y).fold(f32::INFINITY, f32::min) - g
                && opp.pos.y
                    < alive
                        .iter()
                        .map(|m| m.pos.y)
                        .fold(f32::NEG_INFINITY, f32::max)
                        + g;
            if !inside {
                fr.events.push(ev("escape", None));
                this_end = Some(EndReason::Escape);
            }
        }
        if this_end.is_none() && t >= cfg.steps {
            this_end = Some(EndReason::Time);
        }
        frames.push(fr);
        // 9. Flags.
        prev_bat = bat;
        prev_contact = contact;
        if let Some(e) = this_end {
            end = e;
            break;
        }
    }
    frames.push(frame(t, &opp, phase, &ms));
    let time_alive: [u32; 4] = std::array::from_fn(|s| death[s].unwrap_or(cfg.steps));
    let objectives = if fight {
        vec![
            damage_dealt as f32,
            -(taken.iter().sum::<i32>() as f32) / 4.0,
            time_alive.iter().sum::<u32>() as f32 / 4.0,
        ]
    } else {
        vec![damage_dealt as f32]
    };
    let mut obj = serde_json::Map::new();
    for (spec, v) in task.objectives(cfg).iter().zip(&objectives) {
        obj.insert(spec.name.clone(), serde_json::json!(*v));
    }
    let trace = Trace {
        task: task.name().into(),
        level_speed: level,
        seed,
        steps_run: t,
        end: end.name().into(),
        frames,
        objectives: obj,
    };
    RefOutcome {
        steps_run: t,
        end,
        objectives,
        damage_taken: taken,
        time_alive,
        mode_usage: usage,
        trace,
    }
}

/// Plays the episode `spec` asks for, with the network descriptions its slots name
/// (`spec.networks[s]` indexes `descs`), the plain way: what a batch of that one episode returns
/// for it, outcome and trace.
pub fn play_spec(cfg: &BattleConfig, spec: &EpisodeSpec, descs: &[NetworkDesc]) -> RefOutcome {
    let d = spec.networks.map(|n| &descs[n as usize]);
    play(cfg, &d, spec.task, spec.level_speed, spec.seed)
}
