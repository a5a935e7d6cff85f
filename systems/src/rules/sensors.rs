//! "Sensors: 38 inputs per monster": each sensor writes its slice of a living monster's input
//! vector from its own body and its episode's row (the start-of-step state), one monster at a
//! time. The sense stage computes the same bits for many teams at once with the blocks of
//! `fast::sense`; the sensor declarations that tie each rule here to its block form live there
//! too (`BATTLE_SENSORS`).

use crate::base::N_INPUTS;
use crate::base::components::Body;
use crate::base::config::BattleConfig;
use crate::base::geometry::{
    bearing, dist2, ray_end, rotation, segment_meets_disc, segments_meet, unit, wrap,
};
use crate::base::table::EpisodeRow;
use glam::Vec2;
use std::f32::consts::{FRAC_PI_2, PI};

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
        let end = ray_end(me.pos, facing, *r, cfg.ray_length);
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

/// All 38 inputs of one monster at once: the four Battle sensors in order, each writing its
/// own indices.
pub fn all_inputs(cfg: &BattleConfig, row: &EpisodeRow, slot: usize, me: &Body) -> [f32; N_INPUTS] {
    let mut out = [0.0; N_INPUTS];
    let rays = ray_rotations(cfg);
    opponent_inputs(cfg, row, me, &mut out);
    flag_inputs(row, slot, &mut out);
    teammate_inputs(row, slot, me, &mut out);
    ray_inputs(cfg, &rays, row, slot, me, &mut out);
    out
}
