//! "World and agents": where a trial (and each respawn) puts the agents.

use crate::base::config::BattleConfig;
use crate::base::geometry::angle_of;
use glam::Vec2;
use rand::Rng;
use std::f32::consts::{FRAC_PI_2, TAU};

/// Start position of team slot `i`.
#[inline]
pub fn start_pos(cfg: &BattleConfig, slot: usize) -> Vec2 {
    let a = slot as f32 * FRAC_PI_2;
    crate::base::geometry::unit(a) * cfg.spawn_distance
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
