//! The scripted opponents' decisions (from the start-of-step state) and the fighter's swing.

use crate::components::{Action, Body, Swing};
use crate::config::BattleConfig;
use crate::geometry::{bearing, dist2};
use crate::table::{EpisodeRow, MonsterView};
use crate::{Parallel, each_mut};
use bevy_ecs::prelude::*;
use std::f32::consts::FRAC_PI_2;

/// The nearest living monster (ties: the lowest slot), optionally only those in front.
#[inline]
pub fn nearest_monster(
    me: &Body,
    monsters: &[MonsterView; 4],
    in_front_only: bool,
) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for (j, m) in monsters.iter().enumerate() {
        if !m.alive {
            continue;
        }
        if in_front_only && bearing(me.pos, me.heading, m.pos).abs() >= FRAC_PI_2 {
            continue;
        }
        let d = dist2(me.pos, m.pos);
        if best.is_none_or(|(_, bd)| d < bd) {
            best = Some((j, d));
        }
    }
    best.map(|(j, _)| j)
}

/// The turn that faces `target` as closely as one step allows.
#[inline]
pub fn turn_towards(cfg: &BattleConfig, me: &Body, target: glam::Vec2) -> f32 {
    if cfg.turn_rate == 0.0 {
        return 0.0;
    }
    (bearing(me.pos, me.heading, target) / cfg.turn_rate).clamp(-1.0, 1.0)
}

/// Fighter: forward at its level speed, towards the nearest monster in front, else the nearest.
pub fn fighter_action(cfg: &BattleConfig, me: &Body, monsters: &[MonsterView; 4]) -> Action {
    let target =
        nearest_monster(me, monsters, true).or_else(|| nearest_monster(me, monsters, false));
    let turn = target.map_or(0.0, |t| turn_towards(cfg, me, monsters[t].pos));
    Action {
        turn,
        thrust: 1.0,
        mode: 0,
    }
}

/// Prey: faces the nearest monster and moves backward at its level speed.
pub fn prey_action(cfg: &BattleConfig, me: &Body, monsters: &[MonsterView; 4]) -> Action {
    let target = nearest_monster(me, monsters, false);
    let turn = target.map_or(0.0, |t| turn_towards(cfg, me, monsters[t].pos));
    Action {
        turn,
        thrust: -1.0,
        mode: 0,
    }
}

/// The bearings and squared distances from `me` to each of the four monsters, in lanes.
#[inline]
fn monster_lanes(me: &Body, monsters: &[MonsterView; 4]) -> ([f32; 4], [f32; 4]) {
    use crate::lanes::{self, F4};
    let mut mx = [0.0; 4];
    let mut my = [0.0; 4];
    for (j, m) in monsters.iter().enumerate() {
        mx[j] = m.pos.x;
        my[j] = m.pos.y;
    }
    let (mx, my) = (F4::new(mx), F4::new(my));
    let (x, y) = (F4::splat(me.pos.x), F4::splat(me.pos.y));
    let b = lanes::bearing(x, y, F4::splat(me.heading), mx, my);
    let d = lanes::dist2(x, y, mx, my);
    (b.to_array(), d.to_array())
}

/// [`nearest_monster`] from precomputed bearings and squared distances.
#[inline]
fn nearest_of(
    monsters: &[MonsterView; 4],
    bearings: &[f32; 4],
    d2: &[f32; 4],
    in_front_only: bool,
) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for (j, m) in monsters.iter().enumerate() {
        if !m.alive || (in_front_only && bearings[j].abs() >= FRAC_PI_2) {
            continue;
        }
        if best.is_none_or(|(_, bd)| d2[j] < bd) {
            best = Some((j, d2[j]));
        }
    }
    best.map(|(j, _)| j)
}

/// [`fighter_action`] with the four bearings and distances computed in lanes: the same bits
/// (tested), fewer instructions. The decide stage uses it.
pub fn fighter_action_lanes(cfg: &BattleConfig, me: &Body, monsters: &[MonsterView; 4]) -> Action {
    let (b, d2) = monster_lanes(me, monsters);
    let target =
        nearest_of(monsters, &b, &d2, true).or_else(|| nearest_of(monsters, &b, &d2, false));
    Action {
        turn: target.map_or(0.0, |t| turn_from_bearing(cfg, b[t])),
        thrust: 1.0,
        mode: 0,
    }
}

/// [`prey_action`] with the four bearings and distances computed in lanes (same bits, tested).
pub fn prey_action_lanes(cfg: &BattleConfig, me: &Body, monsters: &[MonsterView; 4]) -> Action {
    let (b, d2) = monster_lanes(me, monsters);
    let target = nearest_of(monsters, &b, &d2, false);
    Action {
        turn: target.map_or(0.0, |t| turn_from_bearing(cfg, b[t])),
        thrust: -1.0,
        mode: 0,
    }
}

/// [`turn_towards`] given the target's bearing.
#[inline]
fn turn_from_bearing(cfg: &BattleConfig, bearing: f32) -> f32 {
    if cfg.turn_rate == 0.0 {
        return 0.0;
    }
    (bearing / cfg.turn_rate).clamp(-1.0, 1.0)
}

/// The decide stage: every opponent's action from its episode's start-of-step state, a
/// fighter's ([`fighter_action`]: the opponent holds a bat) or a prey's ([`prey_action`]). On one
/// thread, sixteen episodes at a time ([`crate::act::decide_block`]); on the pool, episode by
/// episode.
pub fn decide(
    mut q: Query<&mut EpisodeRow>,
    cfg: Res<crate::Config>,
    par: Res<Parallel>,
    vectors: Res<crate::Vectors>,
) {
    let cfg = &cfg.0;
    if !par.0 {
        crate::act::decide_rows(cfg, vectors.0, q.iter_mut());
        return;
    }
    each_mut!(q, par, |mut row| {
        let row = &mut *row;
        let me = row.opponent.body();
        row.opponent_action = if row.opponent.has_bat {
            fighter_action_lanes(cfg, &me, &row.monsters)
        } else {
            prey_action_lanes(cfg, &me, &row.monsters)
        };
    });
}

/// The opponent's swing as this step's move leaves it ([`advance_swing`]; `knocked_back`: its
/// knockback counter was above 0 at the start of the step); a prey has no bat and keeps it.
#[inline]
pub(crate) fn swing_after_move(
    cfg: &BattleConfig,
    o: &crate::table::OpponentView,
    knocked_back: bool,
) -> Swing {
    let mut swing = Swing {
        phase: o.swing_phase,
        sweep: o.sweep,
    };
    if o.has_bat {
        advance_swing(cfg, &mut swing, knocked_back);
    }
    swing
}

/// Advances a swing by one step; while knocked back it is held at phase 0.
#[inline]
pub fn advance_swing(cfg: &BattleConfig, swing: &mut Swing, knocked_back: bool) {
    if knocked_back {
        swing.phase = 0;
        swing.sweep = None;
        return;
    }
    let from = swing.phase;
    if from as u32 + 1 >= cfg.swing_phases {
        // The bat is brought back: this step sweeps nothing.
        swing.phase = 0;
        swing.sweep = None;
    } else {
        swing.phase = from + 1;
        swing.sweep = Some((from, from + 1));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;
    use rand::{Rng, SeedableRng};

    #[test]
    fn lane_opponent_decisions_give_the_scalar_actions_bit_for_bit() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        for i in 0..50_000 {
            let cfg = BattleConfig {
                turn_rate: if i % 50 == 0 { 0.0 } else { 0.2 },
                ..BattleConfig::default()
            };
            let spread = [3.0, 50.0, 500.0][i % 3];
            let p = |rng: &mut rand_pcg::Pcg64Mcg| {
                Vec2::new(
                    rng.random_range(-spread..spread),
                    rng.random_range(-spread..spread),
                )
            };
            let me = Body {
                pos: p(&mut rng),
                heading: rng.random_range(-3.2..3.2),
            };
            let monsters = std::array::from_fn(|_| MonsterView {
                pos: p(&mut rng),
                alive: rng.random_bool(0.8),
                ..MonsterView::default()
            });
            let (a, b) = (
                fighter_action(&cfg, &me, &monsters),
                fighter_action_lanes(&cfg, &me, &monsters),
            );
            assert_eq!((a.turn.to_bits(), a.thrust), (b.turn.to_bits(), b.thrust));
            let (a, b) = (
                prey_action(&cfg, &me, &monsters),
                prey_action_lanes(&cfg, &me, &monsters),
            );
            assert_eq!((a.turn.to_bits(), a.thrust), (b.turn.to_bits(), b.thrust));
        }
    }
}
