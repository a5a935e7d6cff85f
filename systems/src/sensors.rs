//! The 38 sensors. Each sensor is a function that writes a declared slice of a living monster's
//! input vector from its own body and its episode's row (the start-of-step state). The sense
//! stage runs every declared sensor of the task for each monster in one parallel pass: the
//! stage is bound by memory traffic, and one pass over the monsters costs a quarter of four.

use crate::components::{Body, EpisodeId, Team, TeamSenses};
use crate::config::BattleConfig;
use crate::geometry::{
    bearing, dist2, rotate, rotation, segment_meets_disc, segments_meet, unit, wrap,
};
use crate::lanes::{self, F4};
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

/// What a team's sensor sees: the task configuration, the episode's row, and the four
/// monsters' start-of-step bodies, one lane per slot.
pub struct TeamContext<'a> {
    pub cfg: &'a BattleConfig,
    pub rays: &'a [Vec2; 5],
    pub row: &'a EpisodeRow,
    pub x: F4,
    pub y: F4,
    pub heading: F4,
}

/// A sensor: its name, the input indices it writes, and the function that writes them for one
/// monster. `lanes`, if given, writes the same indices for all four slots of a team at once
/// (lane per slot, see [`crate::lanes`]); for every living monster it must give exactly the
/// bits of `sense` (tested), and the lanes of dead monsters are ignored. Without it the sense
/// stage calls `sense` once per living monster.
pub struct SensorDecl {
    pub name: &'static str,
    pub ranges: &'static [Range<usize>],
    pub sense: fn(&SenseContext, &mut [f32]),
    pub lanes: Option<fn(&TeamContext, &mut [[f32; 4]; crate::N_INPUTS])>,
}

/// The Battle sensors in order; together they write every index 0..38 exactly once.
#[allow(clippy::single_range_in_vec_init)] // a sensor's slice is a list of ranges; some have one
pub const BATTLE_SENSORS: [SensorDecl; 4] = [
    SensorDecl {
        name: "opponent",
        ranges: &[0..3, 7..11],
        sense: |c, out| opponent_inputs(c.cfg, c.row, c.me, out),
        lanes: Some(opponent_lanes),
    },
    SensorDecl {
        name: "flags",
        ranges: &[3..7, 19..23],
        sense: |c, out| flag_inputs(c.row, c.slot, out),
        lanes: Some(flag_lanes),
    },
    SensorDecl {
        name: "teammates",
        ranges: &[11..19],
        sense: |c, out| teammate_inputs(c.row, c.slot, c.me, out),
        lanes: Some(teammate_lanes),
    },
    SensorDecl {
        name: "rays",
        ranges: &[23..38],
        sense: |c, out| ray_inputs(c.cfg, c.rays, c.row, c.slot, c.me, out),
        lanes: Some(ray_lanes),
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

/// [`opponent_inputs`] for the four slots of a team.
pub fn opponent_lanes(c: &TeamContext, out: &mut [[f32; 4]; crate::N_INPUTS]) {
    let opp = &c.row.opponent;
    let (ox, oy, oh) = (
        F4::splat(opp.pos.x),
        F4::splat(opp.pos.y),
        F4::splat(opp.heading),
    );
    let pi = F4::splat(PI);
    out[0] = [1.0; 4];
    out[1] = (lanes::wrap(oh - c.heading) / pi).to_array();
    out[2] = (lanes::bearing(c.x, c.y, c.heading, ox, oy) / pi).to_array();
    out[7] = [flag(opp.knockback > 0); 4];
    let facing = lanes::bearing(ox, oy, oh, c.x, c.y).abs();
    out[8] = facing.lt(F4::splat(FRAC_PI_2)).flag().to_array();
    let reach = c.cfg.bat_length + c.cfg.radius;
    let d2 = lanes::dist2(c.x, c.y, ox, oy);
    let bat = if opp.has_bat { 1.0 } else { 0.0 };
    out[9] = (d2.le(F4::splat(reach * reach)).flag() * F4::splat(bat)).to_array();
    let far = (2.0 * reach) * (2.0 * reach);
    out[10] = (d2.le(F4::splat(far)).flag() * F4::splat(bat)).to_array();
}

/// [`teammate_inputs`] for the four slots of a team.
pub fn teammate_lanes(c: &TeamContext, out: &mut [[f32; 4]; crate::N_INPUTS]) {
    let pi = F4::splat(PI);
    for j in 0..4 {
        let m = &c.row.monsters[j];
        if !m.alive {
            out[11 + j] = [0.0; 4];
            out[15 + j] = [0.0; 4];
            continue;
        }
        let mut heading = (lanes::wrap(F4::splat(m.heading) - c.heading) / pi).to_array();
        let mut angle =
            (lanes::bearing(c.x, c.y, c.heading, F4::splat(m.pos.x), F4::splat(m.pos.y)) / pi)
                .to_array();
        // A monster is not its own teammate.
        heading[j] = 0.0;
        angle[j] = 0.0;
        out[11 + j] = heading;
        out[15 + j] = angle;
    }
}

/// [`flag_inputs`] for the four slots of a team.
pub fn flag_lanes(c: &TeamContext, out: &mut [[f32; 4]; crate::N_INPUTS]) {
    let row = c.row;
    let ev = &row.events;
    out[3] = [flag(ev.bat_hit.iter().any(|&h| h)); 4];
    out[4] = ev.bat_hit.map(flag);
    out[5] = [flag(ev.contact.is_some()); 4];
    for (s, v) in out[6].iter_mut().enumerate() {
        *v = flag(ev.contact == Some(s as u8));
    }
    for j in 0..4 {
        let hit = row.monsters[j].alive && ev.contact == Some(j as u8);
        let mut lane = [flag(hit); 4];
        lane[j] = 0.0;
        out[19 + j] = lane;
    }
}

/// [`ray_inputs`] for the four slots of a team. Lanes whose monster is dead are skipped like
/// lanes with nothing in reach.
pub fn ray_lanes(c: &TeamContext, out: &mut [[f32; 4]; crate::N_INPUTS]) {
    use crate::lanes::{M4, P4, segment_meets_disc, segments_meet};
    let (cfg, row) = (c.cfg, c.row);
    let opp = &row.opponent;
    let me = P4 { x: c.x, y: c.y };
    let alive = M4::from_bools(row.monsters.each_ref().map(|m| m.alive));
    let reach = cfg.ray_length + cfg.radius + 1.0;
    let near = |p: Vec2| {
        lanes::dist2(c.x, c.y, F4::splat(p.x), F4::splat(p.y)).le(F4::splat(reach * reach))
    };
    let opp_near = alive.and(near(opp.pos));
    let bat_reach = cfg.ray_length + cfg.bat_length + 1.0;
    let bat_near = if opp.has_bat {
        let d2 = lanes::dist2(c.x, c.y, F4::splat(opp.pos.x), F4::splat(opp.pos.y));
        alive.and(d2.le(F4::splat(bat_reach * bat_reach)))
    } else {
        M4::none()
    };
    let mut mates = [M4::none(); 4];
    let mut any = opp_near.or(bat_near);
    for (j, m) in row.monsters.iter().enumerate() {
        if m.alive {
            mates[j] = alive.and(M4::all_but(j)).and(near(m.pos));
            any = any.or(mates[j]);
        }
    }
    for v in &mut out[23..38] {
        *v = [0.0; 4];
    }
    if !any.any() {
        return;
    }
    let bat_tip = if bat_near.any() {
        P4::splat(opp.pos + unit(opp.heading + cfg.bat_angle(opp.swing_phase)) * cfg.bat_length)
    } else {
        P4::splat(opp.pos)
    };
    let (mut fx, mut fy) = ([1.0f32; 4], [0.0f32; 4]);
    for s in 0..4 {
        if any.lane(s) {
            let f = unit(c.heading.lane(s));
            fx[s] = f.x;
            fy[s] = f.y;
        }
    }
    let (fx, fy) = (F4::new(fx), F4::new(fy));
    let opp_p = P4::splat(opp.pos);
    let len = F4::splat(cfg.ray_length);
    for (k, r) in c.rays.iter().enumerate() {
        // `rotate(facing, r) * ray_length`, added to the position, lane by lane.
        let (rx, ry) = (F4::splat(r.x), F4::splat(r.y));
        let end = P4 {
            x: c.x + (fx * rx - fy * ry) * len,
            y: c.y + (fy * rx + fx * ry) * len,
        };
        if opp_near.any() {
            out[23 + k] = opp_near
                .and(segment_meets_disc(me, end, opp_p, cfg.radius))
                .flag()
                .to_array();
        }
        let mut mate = M4::none();
        for (j, m) in row.monsters.iter().enumerate() {
            if mates[j].any() {
                mate = mate.or(mates[j].and(segment_meets_disc(
                    me,
                    end,
                    P4::splat(m.pos),
                    cfg.radius,
                )));
            }
        }
        out[28 + k] = mate.flag().to_array();
        if bat_near.any() {
            out[33 + k] = bat_near
                .and(segments_meet(me, end, opp_p, bat_tip))
                .flag()
                .to_array();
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
/// monsters' views in the row (their start-of-step state). Sensors with a lane version run once
/// for the team; the others once per living monster.
pub fn sense_team(cfg: &BattleConfig, rays: &[Vec2; 5], row: &EpisodeRow, senses: &mut TeamSenses) {
    sense_team_with(&BATTLE_SENSORS, cfg, rays, row, senses)
}

/// [`sense_team`] with a given list of sensors.
pub fn sense_team_with(
    sensors: &[SensorDecl],
    cfg: &BattleConfig,
    rays: &[Vec2; 5],
    row: &EpisodeRow,
    senses: &mut TeamSenses,
) {
    let ms = &row.monsters;
    let (mut x, mut y, mut heading) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    for s in 0..4 {
        x[s] = ms[s].pos.x;
        y[s] = ms[s].pos.y;
        heading[s] = ms[s].heading;
    }
    let team = TeamContext {
        cfg,
        rays,
        row,
        x: F4::new(x),
        y: F4::new(y),
        heading: F4::new(heading),
    };
    let mut scalar = false;
    for sensor in sensors {
        match sensor.lanes {
            Some(f) => f(&team, &mut senses.0),
            None => scalar = true,
        }
    }
    if !scalar {
        return;
    }
    for (slot, m) in ms.iter().enumerate() {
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
        for sensor in sensors.iter().filter(|s| s.lanes.is_none()) {
            (sensor.sense)(&ctx, &mut out);
            for r in sensor.ranges {
                for i in r.clone() {
                    senses.0[i][slot] = out[i];
                }
            }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::StepEvents;
    use crate::config::Task;
    use crate::table::{MonsterView, OpponentView};
    use rand::{Rng, SeedableRng};

    fn random_row(rng: &mut impl Rng) -> EpisodeRow {
        // Mostly close together, so rays and ranges fire; sometimes far apart or on top of
        // each other; headings sometimes outside (-pi, pi] before wrapping.
        let spread = [5.0, 60.0, 400.0][rng.random_range(0..3)];
        let coord = |rng: &mut dyn rand::RngCore| -> f32 {
            if rng.random_bool(0.05) {
                0.0
            } else {
                rng.random_range(-spread..spread)
            }
        };
        let monsters = std::array::from_fn(|_| MonsterView {
            pos: Vec2::new(coord(rng), coord(rng)),
            heading: rng.random_range(-3.2..3.2),
            alive: rng.random_bool(0.8),
            hp: 50,
            knockback: rng.random_range(0..3),
            invulnerable: false,
        });
        let contact = rng.random_bool(0.3).then(|| rng.random_range(0..4u8));
        let task = if rng.random_bool(0.5) {
            Task::Fight
        } else {
            Task::Flight
        };
        let opponent = OpponentView {
            pos: Vec2::new(coord(rng), coord(rng)),
            heading: rng.random_range(-3.2..3.2),
            hp: 50,
            knockback: rng.random_range(0..2),
            invulnerable: false,
            has_bat: rng.random_bool(0.5),
            swing_phase: rng.random_range(0..4),
            sweep: None,
        };
        let mut row = EpisodeRow::new(task, monsters, opponent);
        row.steps_run = 1;
        row.events = StepEvents {
            bat_hit: std::array::from_fn(|_| rng.random_bool(0.2)),
            contact,
            ..StepEvents::default()
        };
        row
    }

    #[test]
    fn lane_sensors_give_every_living_monster_the_bits_of_its_scalar_sensors() {
        let cfg = BattleConfig::default();
        let rays = ray_rotations(&cfg);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(9);
        let mut checked = 0;
        let mut scalar_checked = 0;
        let mut fired = [0u32; 3];
        for _ in 0..20_000 {
            let row = random_row(&mut rng);
            let mut senses = TeamSenses::default();
            sense_team(&cfg, &rays, &row, &mut senses);
            // The same sensors declared without their team versions: the per-monster path a
            // new sensor takes.
            let scalar_only = BATTLE_SENSORS.map(|d| SensorDecl { lanes: None, ..d });
            let mut by_monster = TeamSenses::default();
            sense_team_with(&scalar_only, &cfg, &rays, &row, &mut by_monster);
            for slot in (0..4).filter(|&s| row.monsters[s].alive) {
                let me = Body {
                    pos: row.monsters[slot].pos,
                    heading: row.monsters[slot].heading,
                };
                let want = all_inputs(&cfg, &row, slot, &me);
                let got = senses.slot(slot);
                let one_by_one = by_monster.slot(slot);
                assert!(
                    want.iter()
                        .zip(one_by_one)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "the per-monster path differs for slot {slot}"
                );
                scalar_checked += 1;
                for i in 0..crate::N_INPUTS {
                    assert_eq!(
                        got[i].to_bits(),
                        want[i].to_bits(),
                        "input {i} of slot {slot}: {} vs {}",
                        got[i],
                        want[i]
                    );
                }
                checked += 1;
                for (k, hits) in fired.iter_mut().enumerate() {
                    *hits += (want[23 + 5 * k..28 + 5 * k].iter().sum::<f32>() > 0.0) as u32;
                }
            }
        }
        assert!(checked > 50_000);
        assert_eq!(scalar_checked, checked);
        // Every kind of ray input fired often: the opponent, a teammate, the bat.
        assert!(fired.iter().all(|&n| n > 1000), "{fired:?}");
    }
}
