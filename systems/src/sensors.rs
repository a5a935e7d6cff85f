//! The 38 sensors. Each sensor is a function that writes a declared slice of a living monster's
//! input vector from its own body and its episode's row (the start-of-step state). The sense
//! stage runs every declared sensor of the task for each monster in one parallel pass: the
//! stage is bound by memory traffic, and one pass over the monsters costs a quarter of four.

use crate::components::{Body, EpisodeId, Team, TeamSenses};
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

/// What a sensor sees: the task configuration, the episode's row, the monster.
pub struct SenseContext<'a> {
    pub cfg: &'a BattleConfig,
    pub rays: &'a [Vec2; 5],
    pub row: &'a EpisodeRow,
    pub slot: usize,
    pub me: &'a Body,
}

/// A sensor: its name, the input indices it writes, and the function that writes them.
pub struct SensorDecl {
    pub name: &'static str,
    pub ranges: &'static [Range<usize>],
    pub sense: fn(&SenseContext, &mut [f32]),
}

/// The Battle sensors in order; together they write every index 0..38 exactly once.
#[allow(clippy::single_range_in_vec_init)] // a sensor's slice is a list of ranges; some have one
pub const BATTLE_SENSORS: [SensorDecl; 4] = [
    SensorDecl {
        name: "opponent",
        ranges: &[0..3, 7..11],
        sense: |c, out| opponent_inputs(c.cfg, c.row, c.me, out),
    },
    SensorDecl {
        name: "flags",
        ranges: &[3..7, 19..23],
        sense: |c, out| flag_inputs(c.row, c.slot, out),
    },
    SensorDecl {
        name: "teammates",
        ranges: &[11..19],
        sense: |c, out| teammate_inputs(c.row, c.slot, c.me, out),
    },
    SensorDecl {
        name: "rays",
        ranges: &[23..38],
        sense: |c, out| ray_inputs(c.cfg, c.rays, c.row, c.slot, c.me, out),
    },
];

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
        let mate = mates
            .iter()
            .zip(&row.monsters)
            .any(|(&near, m)| near && segment_meets_disc(me.pos, end, m.pos, cfg.radius));
        out[28 + k] = flag(mate);
        out[33 + k] = flag(bat_near && segments_meet(me.pos, end, opp.pos, bat_tip));
    }
}

/// The rotations from a monster's heading to each of its rays.
pub fn ray_rotations(cfg: &BattleConfig) -> [Vec2; 5] {
    cfg.ray_angles().map(rotation)
}

/// All 38 inputs of one monster at once.
pub fn all_inputs(
    cfg: &BattleConfig,
    row: &EpisodeRow,
    slot: usize,
    me: &Body,
) -> [f32; crate::N_INPUTS] {
    let mut out = [0.0; crate::N_INPUTS];
    let rays = ray_rotations(cfg);
    let ctx = SenseContext {
        cfg,
        rays: &rays,
        row,
        slot,
        me,
    };
    for sensor in &BATTLE_SENSORS {
        (sensor.sense)(&ctx, &mut out);
    }
    out
}

/// One team's senses: every declared sensor for each living monster of `row`, from the
/// monster's view in the row (its start-of-step state), written into its lane.
pub fn sense_team(cfg: &BattleConfig, rays: &[Vec2; 5], row: &EpisodeRow, senses: &mut TeamSenses) {
    for slot in 0..4 {
        let m = &row.monsters[slot];
        if !m.alive {
            continue;
        }
        let me = Body {
            pos: m.pos,
            heading: m.heading,
        };
        let ctx = SenseContext {
            cfg,
            rays,
            row,
            slot,
            me: &me,
        };
        let mut out = [0.0; crate::N_INPUTS];
        for sensor in &BATTLE_SENSORS {
            (sensor.sense)(&ctx, &mut out);
        }
        for (lane, v) in senses.0.iter_mut().zip(out) {
            lane[slot] = v;
        }
    }
}

/// The sense stage: every declared sensor, for every living monster, team by team.
pub fn sense(
    mut q: Query<(&EpisodeId, &mut TeamSenses), With<Team>>,
    table: Res<EpisodeTable>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
) {
    let rows = &table.rows;
    let cfg = &cfg.0;
    let rays = &ray_rotations(cfg);
    each_mut!(q, par, |(ep, mut senses)| {
        sense_team(cfg, rays, &rows[ep.0 as usize], &mut senses);
    });
}
