//! The 38 sensors. Each sensor is a system that writes a declared slice of every living
//! monster's input vector from its own body and its episode's row (start-of-step state).

use crate::components::{Body, EpisodeId, Monster, Senses, TeamSlot};
use crate::config::BattleConfig;
use crate::geometry::{
    bearing, dist2, rotate, rotation, segment_meets_disc, segments_meet, unit, wrap,
};
use crate::table::{EpisodeRow, EpisodeTable};
use crate::{Parallel, each_mut};
use bevy_ecs::prelude::*;
use glam::Vec2;
use std::f32::consts::{FRAC_PI_2, PI};
use std::ops::Range;

/// A sensor's name and the input indices it writes.
pub struct SensorDecl {
    pub name: &'static str,
    pub ranges: &'static [Range<usize>],
}

/// The Battle sensors in schedule order; together they write every index 0..38 exactly once.
pub const BATTLE_SENSORS: [SensorDecl; 4] = [
    SensorDecl {
        name: "sense_opponent",
        ranges: &[0..3, 7..11],
    },
    SensorDecl {
        name: "sense_flags",
        ranges: &[3..7, 19..23],
    },
    SensorDecl {
        name: "sense_teammates",
        ranges: &[11..19],
    },
    SensorDecl {
        name: "sense_rays",
        ranges: &[23..38],
    },
];

type SenseQuery<'w, 's> = Query<
    'w,
    's,
    (
        &'static EpisodeId,
        &'static TeamSlot,
        &'static Body,
        &'static mut Senses,
    ),
    With<Monster>,
>;

#[inline]
fn flag(b: bool) -> f32 {
    if b { 1.0 } else { 0.0 }
}

/// Inputs 0-2 and 7-10: bias, the opponent's relative heading and angle, its state, bat range.
pub fn opponent_inputs(cfg: &BattleConfig, row: &EpisodeRow, me: &Body, out: &mut [f32]) {
    let opp = &row.opponent;
    out[0] = 1.0;
    out[1] = wrap(opp.heading - me.heading) / PI;
    out[2] = bearing(me.pos, me.heading, opp.pos) / PI;
    out[7] = flag(opp.knockback > 0);
    out[8] = flag(bearing(opp.pos, opp.heading, me.pos).abs() < FRAC_PI_2);
    let reach = cfg.bat_length + cfg.radius;
    let d2 = dist2(me.pos, opp.pos);
    out[9] = flag(opp.has_bat && d2 <= reach * reach);
    out[10] = flag(opp.has_bat && d2 <= (2.0 * reach) * (2.0 * reach));
}

/// Inputs 3-6 and 19-22: hits of the previous step.
pub fn flag_inputs(row: &EpisodeRow, slot: usize, out: &mut [f32]) {
    let ev = &row.events;
    out[3] = flag(ev.bat_hit.iter().any(|&h| h));
    out[4] = flag(ev.bat_hit[slot]);
    out[5] = flag(ev.contact.is_some());
    out[6] = flag(ev.contact == Some(slot as u8));
    for j in 0..4 {
        let mate = j != slot && row.monsters[j].alive;
        out[19 + j] = flag(mate && ev.contact == Some(j as u8));
    }
}

/// Inputs 11-18: relative heading and angle of each living teammate, by slot.
pub fn teammate_inputs(row: &EpisodeRow, slot: usize, me: &Body, out: &mut [f32]) {
    for j in 0..4 {
        let m = &row.monsters[j];
        if j != slot && m.alive {
            out[11 + j] = wrap(m.heading - me.heading) / PI;
            out[15 + j] = bearing(me.pos, me.heading, m.pos) / PI;
        } else {
            out[11 + j] = 0.0;
            out[15 + j] = 0.0;
        }
    }
}

/// Inputs 23-37: what each of the 5 rays meets: the opponent, another monster, the bat.
/// Objects too far for any ray to reach are skipped (the margin keeps rounding on the safe side).
pub fn ray_inputs(
    cfg: &BattleConfig,
    rays: &[Vec2; 5],
    row: &EpisodeRow,
    slot: usize,
    me: &Body,
    out: &mut [f32],
) {
    let opp = &row.opponent;
    let reach = cfg.ray_length + cfg.radius + 1.0;
    let near = |p| dist2(me.pos, p) <= reach * reach;
    let opp_near = near(opp.pos);
    let bat_reach = cfg.ray_length + cfg.bat_length + 1.0;
    let bat_near = opp.has_bat && dist2(me.pos, opp.pos) <= bat_reach * bat_reach;
    let mut mates = [false; 4];
    for (j, m) in row.monsters.iter().enumerate() {
        mates[j] = j != slot && m.alive && near(m.pos);
    }
    out[23..38].fill(0.0);
    if !opp_near && !bat_near && !mates.iter().any(|&m| m) {
        return;
    }
    let bat_tip = opp.pos + unit(opp.heading + cfg.bat_angle(opp.swing_phase)) * cfg.bat_length;
    let facing = unit(me.heading);
    for (k, r) in rays.iter().enumerate() {
        let end = me.pos + rotate(facing, *r) * cfg.ray_length;
        out[23 + k] = flag(opp_near && segment_meets_disc(me.pos, end, opp.pos, cfg.radius));
        let mut mate = false;
        for j in 0..4 {
            if mates[j] && segment_meets_disc(me.pos, end, row.monsters[j].pos, cfg.radius) {
                mate = true;
                break;
            }
        }
        out[28 + k] = flag(mate);
        out[33 + k] = flag(bat_near && segments_meet(me.pos, end, opp.pos, bat_tip));
    }
}

/// The rotations from a monster's heading to each of its rays.
pub fn ray_rotations(cfg: &BattleConfig) -> [Vec2; 5] {
    cfg.ray_angles().map(rotation)
}

/// All 38 inputs of one monster at once (used by the reference and by tests).
pub fn all_inputs(
    cfg: &BattleConfig,
    row: &EpisodeRow,
    slot: usize,
    me: &Body,
) -> [f32; crate::N_INPUTS] {
    let mut out = [0.0; crate::N_INPUTS];
    opponent_inputs(cfg, row, me, &mut out);
    flag_inputs(row, slot, &mut out);
    teammate_inputs(row, slot, me, &mut out);
    ray_inputs(cfg, &ray_rotations(cfg), row, slot, me, &mut out);
    out
}

pub fn sense_opponent(
    mut q: SenseQuery,
    table: Res<EpisodeTable>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
) {
    let rows = &table.rows;
    let cfg = &cfg.0;
    each_mut!(q, par, |(ep, _slot, body, mut senses)| {
        opponent_inputs(cfg, &rows[ep.0 as usize], body, &mut senses.0);
    });
}

pub fn sense_flags(mut q: SenseQuery, table: Res<EpisodeTable>, par: Res<Parallel>) {
    let rows = &table.rows;
    each_mut!(q, par, |(ep, slot, _body, mut senses)| {
        flag_inputs(&rows[ep.0 as usize], slot.0 as usize, &mut senses.0);
    });
}

pub fn sense_teammates(mut q: SenseQuery, table: Res<EpisodeTable>, par: Res<Parallel>) {
    let rows = &table.rows;
    each_mut!(q, par, |(ep, slot, body, mut senses)| {
        teammate_inputs(&rows[ep.0 as usize], slot.0 as usize, body, &mut senses.0);
    });
}

pub fn sense_rays(
    mut q: SenseQuery,
    table: Res<EpisodeTable>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
) {
    let rows = &table.rows;
    let cfg = &cfg.0;
    let rays = &ray_rotations(cfg);
    each_mut!(q, par, |(ep, slot, body, mut senses)| {
        ray_inputs(
            cfg,
            rays,
            &rows[ep.0 as usize],
            slot.0 as usize,
            body,
            &mut senses.0,
        );
    });
}
