//! "Scripted opponents": the fighter's and the prey's decisions, from the start-of-step state.
//! Their lane form, which the pool's decide stage uses, is `fast::opponents`; the one-thread
//! blocks decide sixteen episodes at once in `fast::act`.

use crate::base::components::{Action, Body};
use crate::base::config::BattleConfig;
use crate::base::geometry::{bearing, dist2};
use crate::base::table::MonsterView;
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

/// [`turn_towards`] given the target's bearing.
#[inline]
pub(crate) fn turn_from_bearing(cfg: &BattleConfig, bearing: f32) -> f32 {
    if cfg.turn_rate == 0.0 {
        return 0.0;
    }
    (bearing / cfg.turn_rate).clamp(-1.0, 1.0)
}
