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
        // One rounding a coordinate (`mul_add`), as the move blocks compute it.
        let len = if self.backwards {
            -self.length
        } else {
            self.length
        };
        body.pos = glam::Vec2::new(
            dir.x.mul_add(len, body.pos.x),
            dir.y.mul_add(len, body.pos.y),
        );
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
        body.heading = wrap(turn.mul_add(cfg.turn_rate, body.heading));
        Stride {
            length: thrust * speed,
            backwards: false,
        }
    }
}

/// The move stage: every living monster moves by the action its team's think stage chose for
/// its slot, the opponent by the action its decide stage wrote ([`move_body`]), and the
/// fighter's swing advances ([`crate::opponents::advance_swing`]). Stepped on one thread,
/// sixteen episodes at a time in vector lanes ([`crate::act::move_block`]); on the pool, agent
/// by agent.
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
            for (m, action) in row.monsters.iter_mut().zip(&brain.actions) {
                if m.alive {
                    let (mut body, mut kb) = (m.body(), m.knockback());
                    move_body(cfg, &mut body, &mut kb, action, cfg.monster_speed);
                    (m.pos, m.heading) = (body.pos, body.heading);
                    (m.knockback, m.invulnerable) = (kb.counter, kb.invulnerable);
                }
            }
            let o = &mut row.opponent;
            let (mut body, mut kb) = (o.body(), o.knockback());
            move_body(
                cfg,
                &mut body,
                &mut kb,
                &row.opponent_action,
                row.opponent_speed,
            );
            (o.pos, o.heading) = (body.pos, body.heading);
            (o.knockback, o.invulnerable) = (kb.counter, kb.invulnerable);
            let swing = crate::opponents::swing_after_move(cfg, o, kb.invulnerable);
            (o.swing_phase, o.sweep) = (swing.phase, swing.sweep);
        });
        return;
    }
    crate::act::move_rows(cfg, vectors.0, q.iter_mut());
}
