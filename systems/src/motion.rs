//! The move stage: agents in control turn then move; knocked-back agents are pushed; the
//! fighter's swing advances.

use crate::components::{Action, Body, Knockback, TeamBrain};
use crate::config::BattleConfig;
use crate::geometry::{unit, wrap};
use crate::table::EpisodeRow;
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
    let stride = steer(cfg, body, kb, action, speed);
    stride.apply(body, unit(body.heading));
}

/// How far an agent moves this step along its (new) heading, once [`steer`] has turned it.
#[derive(Clone, Copy, Debug, Default)]
pub struct Stride {
    length: f32,
    backwards: bool,
}

impl Stride {
    /// Moves `body` by this stride along `dir`, `unit(body.heading)`.
    #[inline(always)]
    pub fn apply(self, body: &mut Body, dir: glam::Vec2) {
        if self.backwards {
            body.pos -= dir * self.length;
        } else {
            body.pos += dir * self.length;
        }
    }
}

/// The first half of [`move_body`]: the knockback counter and invulnerability, the turn, and
/// the stride to take along the new heading.
#[inline]
pub fn steer(
    cfg: &BattleConfig,
    body: &mut Body,
    kb: &mut Knockback,
    action: &Action,
    speed: f32,
) -> Stride {
    if kb.counter > 0 {
        kb.invulnerable = true;
        kb.counter -= 1;
        Stride {
            length: cfg.knockback_speed,
            backwards: true,
        }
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
        Stride {
            length: thrust * speed,
            backwards: false,
        }
    }
}

/// Agent `k` of an episode row: slots 0-3 are its monsters, [`OPPONENT`] its opponent.
const OPPONENT: usize = 4;

/// The first half of the move of agent `k` of `row` (see [`steer`]), on its view in the row,
/// for a living monster or the opponent: the monster drives by its team's chosen action, the
/// opponent by its decided one. The opponent's swing advances once it has steered.
#[inline(always)]
fn steer_agent(cfg: &BattleConfig, row: &mut EpisodeRow, brain: &TeamBrain, k: usize) -> Stride {
    if k == OPPONENT {
        let o = &mut row.opponent;
        let (mut body, mut kb) = (o.body(), o.knockback());
        let stride = steer(
            cfg,
            &mut body,
            &mut kb,
            &row.opponent_action,
            row.opponent_speed,
        );
        o.heading = body.heading;
        o.knockback = kb.counter;
        o.invulnerable = kb.invulnerable;
        let swing = crate::opponents::swing_after_move(cfg, o, kb.invulnerable);
        (o.swing_phase, o.sweep) = (swing.phase, swing.sweep);
        return stride;
    }
    let m = &mut row.monsters[k];
    let (mut body, mut kb) = (m.body(), m.knockback());
    let stride = steer(
        cfg,
        &mut body,
        &mut kb,
        &brain.actions[k],
        cfg.monster_speed,
    );
    m.heading = body.heading;
    m.knockback = kb.counter;
    m.invulnerable = kb.invulnerable;
    stride
}

/// Moves agent `k` of `row` by `stride` along `dir`, `unit` of its new heading.
#[inline(always)]
fn stride_agent(row: &mut EpisodeRow, k: usize, stride: Stride, dir: glam::Vec2) {
    let (pos, heading) = if k == OPPONENT {
        (&mut row.opponent.pos, row.opponent.heading)
    } else {
        (&mut row.monsters[k].pos, row.monsters[k].heading)
    };
    let mut body = Body { pos: *pos, heading };
    stride.apply(&mut body, dir);
    *pos = body.pos;
}

/// The agents of `row` that move this step: its living monsters, then its opponent, as bits.
#[inline(always)]
fn movers(row: &EpisodeRow) -> u32 {
    let mut bits = 1 << OPPONENT;
    for (s, m) in row.monsters.iter().enumerate() {
        bits |= (m.alive as u32) << s;
    }
    bits
}

/// The move stage: every living monster moves by the action its team's think stage chose for
/// its slot, the opponent by the action its decide stage wrote ([`move_body`]), and the
/// fighter's swing advances ([`crate::opponents::advance_swing`]). Stepped on one thread, the
/// agents of consecutive episodes are steered, then the sixteen new headings' directions come
/// from one vector [`crate::wide::sin_cos_on`] (the bits of `unit`, tested), then each moves.
pub fn move_agents(
    mut q: Query<(&mut EpisodeRow, &TeamBrain)>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
    vectors: Res<crate::Vectors>,
) {
    let cfg = &cfg.0;
    if par.0 {
        each_mut!(q, par, |(mut row, brain)| {
            let row = &mut *row;
            let mut bits = movers(row);
            while bits != 0 {
                let k = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let stride = steer_agent(cfg, row, brain, k);
                let heading = if k == OPPONENT {
                    row.opponent.heading
                } else {
                    row.monsters[k].heading
                };
                stride_agent(row, k, stride, unit(heading));
            }
        });
        return;
    }
    crate::act::move_rows(cfg, vectors.0, q.iter_mut());
}
