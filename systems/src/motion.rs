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

/// [`move_body`] for every agent of a query's items, sixteen at a time: each is steered, then
/// the sixteen new headings' directions come from one vector [`crate::wide::sin_cos_on`] (the bits
/// of `unit`, tested), then each moves.
#[inline]
fn move_in_blocks<'a>(
    cfg: &BattleConfig,
    path: crate::wide::Path,
    mut items: impl Iterator<Item = (Mut<'a, Body>, Mut<'a, Knockback>, &'a Action, f32)>,
) {
    const N: usize = crate::wide::NARROW;
    loop {
        let mut bodies: [Option<(Mut<'a, Body>, Stride)>; N] = Default::default();
        let mut headings = [0.0f32; N];
        let mut n = 0;
        for (slot, heading) in bodies.iter_mut().zip(&mut headings) {
            let Some((mut body, mut kb, action, speed)) = items.next() else {
                break;
            };
            let stride = steer(cfg, &mut body, &mut kb, action, speed);
            *heading = body.heading;
            *slot = Some((body, stride));
            n += 1;
        }
        if n == 0 {
            return;
        }
        let (sin, cos) = crate::wide::sin_cos_on(path, headings);
        for (i, entry) in bodies.iter_mut().take(n).enumerate() {
            let (body, stride) = entry.as_mut().expect("filled");
            stride.apply(body, glam::Vec2::new(cos[i], sin[i]));
        }
        if n < N {
            return;
        }
    }
}

/// Opponents move by the action their decide stage wrote.
pub fn move_opponents(
    mut q: Query<(&mut Body, &mut Knockback, &Action, &Speed), With<Opponent>>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
    vectors: Res<crate::Vectors>,
) {
    let cfg = &cfg.0;
    if par.0 {
        each_mut!(q, par, |(mut body, mut kb, action, speed)| {
            move_body(cfg, &mut body, &mut kb, action, speed.0);
        });
        return;
    }
    move_in_blocks(
        cfg,
        vectors.0,
        q.iter_mut()
            .map(|(body, kb, action, speed)| (body, kb, action, speed.0)),
    );
}

/// Monsters move by the action their team's think stage chose for their slot (copied into the
/// episode's row).
pub fn move_monsters(
    mut q: Query<(&EpisodeId, &TeamSlot, &mut Body, &mut Knockback, &Speed), With<Monster>>,
    table: Res<EpisodeTable>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
    vectors: Res<crate::Vectors>,
) {
    let cfg = &cfg.0;
    let rows = &table.rows;
    if par.0 {
        each_mut!(q, par, |(ep, slot, mut body, mut kb, speed)| {
            let action = &rows[ep.0 as usize].actions[slot.0 as usize];
            move_body(cfg, &mut body, &mut kb, action, speed.0);
        });
        return;
    }
    move_in_blocks(
        cfg,
        vectors.0,
        q.iter_mut().map(|(ep, slot, body, kb, speed)| {
            (
                body,
                kb,
                &rows[ep.0 as usize].actions[slot.0 as usize],
                speed.0,
            )
        }),
    );
}
