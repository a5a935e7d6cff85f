//! The scripted opponents' decisions (from the start-of-step state) and the fighter's swing.

use crate::components::{Action, Body, EpisodeId, Fighter, Knockback, Prey, Swing};
use crate::config::BattleConfig;
use crate::geometry::{bearing, dist2};
use crate::table::{EpisodeTable, MonsterView};
use crate::{Parallel, each_mut};
use bevy_ecs::prelude::*;
use std::f32::consts::FRAC_PI_2;

/// The nearest living monster (ties: the lowest slot), optionally only those in front.
#[inline]
pub fn nearest_monster(
    me: &Body,
    monsters: &[MonsterView; 4],
    in_front_only: bool,
) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for (j, m) in monsters.iter().enumerate() {
        if !m.alive {
            continue;
        }
        if in_front_only && bearing(me.pos, me.heading, m.pos).abs() >= FRAC_PI_2 {
            continue;
        }
        let d = dist2(me.pos, m.pos);
        if best.is_none_or(|(_, bd)| d < bd) {
            best = Some((j, d));
        }
    }
    best.map(|(j, _)| j)
}

/// The turn that faces `target` as closely as one step allows.
#[inline]
pub fn turn_towards(cfg: &BattleConfig, me: &Body, target: glam::Vec2) -> f32 {
    if cfg.turn_rate == 0.0 {
        return 0.0;
    }
    (bearing(me.pos, me.heading, target) / cfg.turn_rate).clamp(-1.0, 1.0)
}

/// Fighter: forward at its level speed, towards the nearest monster in front, else the nearest.
pub fn fighter_action(cfg: &BattleConfig, me: &Body, monsters: &[MonsterView; 4]) -> Action {
    let target =
        nearest_monster(me, monsters, true).or_else(|| nearest_monster(me, monsters, false));
    let turn = target.map_or(0.0, |t| turn_towards(cfg, me, monsters[t].pos));
    Action {
        turn,
        thrust: 1.0,
        mode: 0,
    }
}

/// Prey: faces the nearest monster and moves backward at its level speed.
pub fn prey_action(cfg: &BattleConfig, me: &Body, monsters: &[MonsterView; 4]) -> Action {
    let target = nearest_monster(me, monsters, false);
    let turn = target.map_or(0.0, |t| turn_towards(cfg, me, monsters[t].pos));
    Action {
        turn,
        thrust: -1.0,
        mode: 0,
    }
}

pub fn decide_fighter(
    mut q: Query<(&EpisodeId, &Body, &mut Action), With<Fighter>>,
    table: Res<EpisodeTable>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
) {
    let rows = &table.rows;
    let cfg = &cfg.0;
    each_mut!(q, par, |(ep, body, mut action)| {
        *action = fighter_action(cfg, body, &rows[ep.0 as usize].monsters);
    });
}

pub fn decide_prey(
    mut q: Query<(&EpisodeId, &Body, &mut Action), With<Prey>>,
    table: Res<EpisodeTable>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
) {
    let rows = &table.rows;
    let cfg = &cfg.0;
    each_mut!(q, par, |(ep, body, mut action)| {
        *action = prey_action(cfg, body, &rows[ep.0 as usize].monsters);
    });
}

/// Advances a swing by one step; while knocked back it is held at phase 0.
#[inline]
pub fn advance_swing(cfg: &BattleConfig, swing: &mut Swing, knocked_back: bool) {
    if knocked_back {
        swing.phase = 0;
        swing.sweep = None;
        return;
    }
    let from = swing.phase;
    if from as u32 + 1 >= cfg.swing_phases {
        // The bat is brought back: this step sweeps nothing.
        swing.phase = 0;
        swing.sweep = None;
    } else {
        swing.phase = from + 1;
        swing.sweep = Some((from, from + 1));
    }
}

pub fn swing_bats(
    mut q: Query<(&Knockback, &mut Swing)>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
) {
    let cfg = &cfg.0;
    each_mut!(q, par, |(kb, mut swing)| {
        advance_swing(cfg, &mut swing, kb.invulnerable);
    });
}
