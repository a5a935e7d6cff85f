//! Bat hits, contact hits, opponent respawn (the opponent's side), then hits and respawn
//! applied to the monsters (their side).

use crate::components::{Body, Health, Knockback, MonsterRecord, StepEvents, Swing};
use crate::config::BattleConfig;
use crate::geometry::{angle_of, bearing, dist2};
use crate::table::{EpisodeRow, OpponentView};
use crate::{Parallel, each_mut};
use bevy_ecs::prelude::*;
use glam::Vec2;
use rand::Rng;
use std::f32::consts::{FRAC_PI_2, TAU};

/// Whether the bat sweeping from phase `from` to `to` hits a monster at `m`.
#[inline(always)]
pub fn bat_sweeps(cfg: &BattleConfig, opp: &OpponentView, (from, to): (u8, u8), m: Vec2) -> bool {
    let d = (m - opp.pos).length();
    if d > cfg.bat_length + cfg.radius {
        return false;
    }
    if d <= cfg.radius {
        return true;
    }
    let delta = (cfg.radius / d).min(1.0).asin();
    let b = bearing(opp.pos, opp.heading, m);
    b >= cfg.bat_angle(from) - delta && b <= cfg.bat_angle(to) + delta
}

/// Start position of team slot `i`.
#[inline]
pub fn start_pos(cfg: &BattleConfig, slot: usize) -> Vec2 {
    let a = slot as f32 * FRAC_PI_2;
    crate::geometry::unit(a) * cfg.spawn_distance
}

/// Start heading of team slot `i`: straight at the opponent's start (0, 0).
#[inline]
pub fn start_heading(cfg: &BattleConfig, slot: usize) -> f32 {
    angle_of(-start_pos(cfg, slot))
}

/// A fresh opponent heading from the episode's generator, uniform in [0, 2pi).
#[inline]
pub fn draw_heading(rng: &mut impl Rng) -> f32 {
    rng.random::<f32>() * TAU
}

/// The opponent's side of the step, after movement: who the bat hits, which monster deals a
/// contact hit, and the opponent's death and respawn.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn strike_one(
    cfg: &BattleConfig,
    row: &EpisodeRow,
    body: &mut Body,
    hp: &mut Health,
    kb: &mut Knockback,
    swing: Option<&mut Swing>,
    rng: &mut impl Rng,
) -> StepEvents {
    let mut ev = StepEvents::default();
    let opp = &row.opponent;
    if let Some(sweep) = opp.sweep {
        for (j, m) in row.monsters.iter().enumerate() {
            if m.alive && !m.invulnerable && bat_sweeps(cfg, opp, sweep, m.pos) {
                ev.bat_hit[j] = true;
            }
        }
    }
    if kb.invulnerable {
        return ev;
    }
    let reach2 = (2.0 * cfg.radius) * (2.0 * cfg.radius);
    let mut best: Option<(usize, f32)> = None;
    for (j, m) in row.monsters.iter().enumerate() {
        // "Not knocked back": in control this step and not just hit by the bat.
        if !m.alive || m.invulnerable || ev.bat_hit[j] {
            continue;
        }
        let d = dist2(body.pos, m.pos);
        if d < reach2 && best.is_none_or(|(_, bd)| d < bd) {
            best = Some((j, d));
        }
    }
    let Some((j, _)) = best else { return ev };
    ev.contact = Some(j as u8);
    hp.0 -= cfg.damage;
    kb.counter = cfg.knockback_steps as u8;
    body.heading = angle_of(row.monsters[j].pos - body.pos);
    let mut swing = swing;
    if let Some(s) = swing.as_deref_mut() {
        s.phase = 0;
        s.sweep = None;
    }
    if hp.0 <= 0 {
        ev.respawn = true;
        hp.0 = cfg.health;
        body.pos = Vec2::ZERO;
        body.heading = draw_heading(rng);
        kb.counter = 0;
        if let Some(s) = swing {
            s.phase = 0;
        }
    }
    ev
}

/// The strike stage, for every running episode: the opponent's side ([`strike_one`]), whose
/// events become the step's, then the monsters' side ([`take_hit_one`]) for each living monster
/// that the bat hit or that the respawn sends back to its slot. Both read the row as the move
/// stage left it, so the hits face the opponent where it moved to.
pub fn strike(
    mut q: Query<&mut EpisodeRow>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
    vectors: Res<crate::Vectors>,
) {
    let cfg = &cfg.0;
    if !par.0 {
        crate::act::strike_rows(cfg, vectors.0, q.iter_mut());
        return;
    }
    each_mut!(q, par, |mut row| strike_row(cfg, &mut row));
}

crate::wide::multiversion! {
    /// [`strike_row`] compiled for `path` (with the rules it calls inlined), so that its
    /// `mul_add`s are FMA instructions where the processor has them; the same bits on every
    /// path.
    fn strike_row_on(cfg: &BattleConfig, row: &mut EpisodeRow) {
        strike_row(cfg, row)
    }
}

/// [`strike_row`] on `path`: the one-thread step strikes the episodes its filter lets through
/// with it. Out of line, so the dispatch does not grow the callers' loops.
#[inline(never)]
pub(crate) fn strike_row_fast(path: crate::wide::Path, cfg: &BattleConfig, row: &mut EpisodeRow) {
    strike_row_on(path, cfg, row)
}

/// [`strike`] for one episode.
#[inline(always)]
pub(crate) fn strike_row(cfg: &BattleConfig, row: &mut EpisodeRow) {
    let o = &row.opponent;
    let (mut body, mut hp, mut kb) = (o.body(), Health(o.hp), o.knockback());
    let mut swing = o.has_bat.then_some(Swing {
        phase: o.swing_phase,
        sweep: o.sweep,
    });
    let mut rng = row.rng.clone();
    let events = strike_one(
        cfg,
        row,
        &mut body,
        &mut hp,
        &mut kb,
        swing.as_mut(),
        &mut rng,
    );
    row.rng = rng;
    row.events = events;
    if events.respawn || events.bat_hit.iter().any(|&h| h) {
        for s in 0..4 {
            let m = &row.monsters[s];
            if !m.alive || !(events.bat_hit[s] || events.respawn) {
                continue;
            }
            let (mut b, mut mhp, mut mkb) = (m.body(), Health(m.hp), m.knockback());
            let mut record = MonsterRecord {
                damage_taken: row.damage_taken[s],
            };
            // The team brain resets its own state at its next think (see `think_team`).
            take_hit_one(
                cfg,
                row,
                s,
                &mut b,
                &mut mhp,
                &mut mkb,
                &mut [],
                &mut record,
            );
            let m = &mut row.monsters[s];
            (m.pos, m.heading, m.hp, m.knockback) = (b.pos, b.heading, mhp.0, mkb.counter);
            row.damage_taken[s] = record.damage_taken;
        }
    }
    let o = &mut row.opponent;
    (o.pos, o.heading, o.hp, o.knockback) = (body.pos, body.heading, hp.0, kb.counter);
    // The sweep of this step stays as the move stage made it; the next move makes the next.
    if let Some(swing) = swing {
        o.swing_phase = swing.phase;
    }
}

/// The monsters' side: bat hits land (damage, knockback, facing the fighter); on the opponent's
/// respawn every surviving monster returns to its start slot with its network state reset.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn take_hit_one(
    cfg: &BattleConfig,
    row: &EpisodeRow,
    slot: usize,
    body: &mut Body,
    hp: &mut Health,
    kb: &mut Knockback,
    state: &mut [f32],
    record: &mut MonsterRecord,
) {
    if row.events.bat_hit[slot] {
        hp.0 -= cfg.damage;
        record.damage_taken += cfg.damage;
        kb.counter = cfg.knockback_steps as u8;
        body.heading = angle_of(row.opponent.pos - body.pos);
    }
    if hp.0 > 0 && row.events.respawn {
        body.pos = start_pos(cfg, slot);
        body.heading = start_heading(cfg, slot);
        kb.counter = 0;
        state.fill(0.0);
    }
}
