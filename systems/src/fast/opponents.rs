//! The scripted opponents' decisions with the four bearings and distances computed in lanes:
//! the same bits as the rules of [`crate::rules::opponents`] (tested here), fewer instructions.

use crate::base::components::{Action, Body};
use crate::base::config::BattleConfig;
use crate::base::table::MonsterView;
use crate::rules::opponents::turn_from_bearing;
use std::f32::consts::FRAC_PI_2;

/// The bearings and squared distances from `me` to each of the four monsters, in lanes.
#[inline]
fn monster_lanes(me: &Body, monsters: &[MonsterView; 4]) -> ([f32; 4], [f32; 4]) {
    use crate::fast::lanes::{self, TeamF32};
    let mut mx = [0.0; 4];
    let mut my = [0.0; 4];
    for (j, m) in monsters.iter().enumerate() {
        mx[j] = m.pos.x;
        my[j] = m.pos.y;
    }
    let (mx, my) = (TeamF32::new(mx), TeamF32::new(my));
    let (x, y) = (TeamF32::splat(me.pos.x), TeamF32::splat(me.pos.y));
    let b = lanes::bearing(x, y, TeamF32::splat(me.heading), mx, my);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rules::opponents::{fighter_action, prey_action};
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
