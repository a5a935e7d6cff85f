//! "Contact hits" and "Damage, knockback, death and respawn": the bat hits of this step's sweep
//! ([`crate::rules::bat::bat_sweeps`]), the contact hit and the opponent's respawn (the
//! opponent's side), then the hits and the respawn applied to the monsters (their side).

use crate::base::components::{Body, Health, Knockback, MonsterRecord, StepEvents, Swing};
use crate::base::config::BattleConfig;
use crate::base::geometry::{angle_of, dist2};
use crate::base::table::EpisodeRow;
use crate::rules::bat::bat_sweeps;
use crate::rules::start::{draw_heading, start_heading, start_pos};
use glam::Vec2;
use rand::Rng;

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

/// The step's bat hits (`row.events.bat_hit`) and the opponent's respawn land on the monsters
/// ([`take_hit_one`]): damage, knockback, back to their slots. A task whose opponent hits by
/// other means (a registered task's ram) writes its hits in `row.events.bat_hit` and calls this.
#[inline(always)]
pub fn land_hits_on_monsters(cfg: &BattleConfig, row: &mut EpisodeRow) {
    let events = row.events;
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
    land_hits_on_monsters(cfg, row);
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
