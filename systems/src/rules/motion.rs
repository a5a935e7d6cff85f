//! "Motion": an agent in control turns, then moves along its new heading; a knocked-back agent
//! is pushed backward and ignores its controller. Its block form is `fast::act` (`move_lanes`).

use crate::base::components::{Action, Body, Knockback};
use crate::base::config::BattleConfig;
use crate::base::geometry::{unit, wrap};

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
        // One rounding a coordinate (`mul_add`), as the move blocks compute it.
        let len = if self.backwards {
            -self.length
        } else {
            self.length
        };
        body.pos = glam::Vec2::new(
            dir.x.mul_add(len, body.pos.x),
            dir.y.mul_add(len, body.pos.y),
        );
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
        body.heading = wrap(turn.mul_add(cfg.turn_rate, body.heading));
        Stride {
            length: thrust * speed,
            backwards: false,
        }
    }
}

/// A non-finite output counts as 0; outputs are clamped to [-1, 1].
#[inline]
pub fn sanitize(x: f32) -> (f32, bool) {
    if x.is_finite() {
        (x.clamp(-1.0, 1.0), false)
    } else {
        (0.0, true)
    }
}
