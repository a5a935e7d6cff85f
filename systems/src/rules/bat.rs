//! "The bat (Fight only)": the fighter's swing, phase by phase, and the sector each step sweeps.
//! The hits it lands are collected with the contact hit ([`crate::rules::contact::strike_one`]).

use crate::base::components::Swing;
use crate::base::config::BattleConfig;
use crate::base::geometry::bearing;
use crate::base::table::OpponentView;
use glam::Vec2;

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

/// The opponent's swing as this step's move leaves it ([`advance_swing`]; `knocked_back`: its
/// knockback counter was above 0 at the start of the step); a prey has no bat and keeps it.
#[inline]
pub(crate) fn swing_after_move(
    cfg: &BattleConfig,
    o: &crate::base::table::OpponentView,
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
