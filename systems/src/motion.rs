//! The move stage: agents in control turn then move; knocked-back agents are pushed.

use crate::components::{Action, Body, EpisodeId, Knockback, Monster, Opponent, Speed, TeamSlot};
use crate::config::BattleConfig;
use crate::geometry::{unit, wrap};
use crate::table::EpisodeTable;
use crate::{Parallel, each_mut};
use bevy_ecs::prelude::*;

/// One agent's motion for one step. Sets `invulnerable` from the counter at the start of the step.
#[inline]
pub fn move_body(
    cfg: &BattleConfig,
    body: &mut Body,
    kb: &mut Knockback,
    action: &Action,
    speed: f32,
) {
    if kb.counter > 0 {
        kb.invulnerable = true;
        body.pos -= unit(body.heading) * cfg.knockback_speed;
        kb.counter -= 1;
    } else {
        kb.invulnerable = false;
        let turn = if action.turn.is_finite() {
            action.turn.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        let thrust = if action.thrust.is_finite() {
            action.thrust.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        body.heading = wrap(body.heading + turn * cfg.turn_rate);
        body.pos += unit(body.heading) * (thrust * speed);
    }
}

/// Opponents move by the action their decide stage wrote.
pub fn move_opponents(
    mut q: Query<(&mut Body, &mut Knockback, &Action, &Speed), With<Opponent>>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
) {
    let cfg = &cfg.0;
    each_mut!(q, par, |(mut body, mut kb, action, speed)| {
        move_body(cfg, &mut body, &mut kb, action, speed.0);
    });
}

/// Monsters move by the action their team's think stage chose for their slot (copied into the
/// episode's row).
pub fn move_monsters(
    mut q: Query<(&EpisodeId, &TeamSlot, &mut Body, &mut Knockback, &Speed), With<Monster>>,
    table: Res<EpisodeTable>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
) {
    let cfg = &cfg.0;
    let rows = &table.rows;
    each_mut!(q, par, |(ep, slot, mut body, mut kb, speed)| {
        let action = &rows[ep.0 as usize].actions[slot.0 as usize];
        move_body(cfg, &mut body, &mut kb, action, speed.0);
    });
}
