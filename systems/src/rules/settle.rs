//! "Damage, knockback, death and respawn" (the deaths), the end checks ("A Fight trial ends
//! after `T` steps or when every monster is dead"; Flight's escape) and "Objectives and goals".
//!
//! Deaths: a living monster whose health is at most 0 after this step's hits dies at this step
//! (its death step is the number of steps run before it), and is removed for the rest of the
//! trial. [`settle_deaths`] applies them, with the damage dealt (one hit of damage per contact)
//! and the step count; the settle stage calls it before [`end_check`].

use crate::base::config::{BattleConfig, Task};
use crate::base::episode::EpisodeOutcome;
use crate::base::table::{EndReason, EpisodeRow, MonsterView};
use glam::Vec2;

/// This step's deaths and damage accounting: every living monster whose health is at most 0
/// dies, with its death step the steps run before this one, and `died(slot, row)` is called for
/// it; a contact hit adds one hit of damage to the damage dealt; the step is counted. Returns
/// the monsters alive at the start of the settle (the step's monster-steps).
#[inline(always)]
pub fn settle_deaths(
    cfg: &BattleConfig,
    row: &mut EpisodeRow,
    mut died: impl FnMut(usize, &EpisodeRow),
) -> u64 {
    let mut alive_at_start = 0;
    for s in 0..4 {
        if !row.monsters[s].alive {
            continue;
        }
        alive_at_start += 1;
        if row.monsters[s].hp <= 0 {
            row.monsters[s].alive = false;
            row.death_step[s] = Some(row.steps_run);
            row.events.deaths[s] = true;
            died(s, row);
        }
    }
    if row.events.contact.is_some() {
        row.damage_dealt += cfg.damage;
    }
    row.steps_run += 1;
    alive_at_start
}

/// How the episode ends after this step's deaths, if it does: every monster dead (Fight), the
/// prey escaped (Flight, which also marks the step's escape event), or `T` steps played.
#[inline(always)]
pub fn end_check(cfg: &BattleConfig, row: &mut EpisodeRow) -> Option<EndReason> {
    let alive = row.monsters.iter().filter(|m| m.alive).count();
    let prey = !row.opponent.has_bat;
    debug_assert_eq!(prey, row.task == Task::Flight);
    if alive == 0 && !prey {
        Some(EndReason::AllDead)
    } else if prey && escaped(cfg, &row.opponent.pos, &row.monsters) {
        row.events.escape = true;
        Some(EndReason::Escape)
    } else if row.steps_run >= cfg.steps {
        Some(EndReason::Time)
    } else {
        None
    }
}

/// The Flight escape rule: the prey is not strictly inside the living monsters' box grown by the margin.
pub fn escaped(cfg: &BattleConfig, prey: &Vec2, monsters: &[MonsterView; 4]) -> bool {
    let mut lo = Vec2::splat(f32::INFINITY);
    let mut hi = Vec2::splat(f32::NEG_INFINITY);
    let mut any = false;
    for m in monsters.iter().filter(|m| m.alive) {
        lo = lo.min(m.pos);
        hi = hi.max(m.pos);
        any = true;
    }
    if !any {
        return true;
    }
    let g = cfg.escape_margin;
    let inside = prey.x > lo.x - g && prey.x < hi.x + g && prey.y > lo.y - g && prey.y < hi.y + g;
    !inside
}

/// What the member of a team in `slot` is credited with for one trial (evolution.md, Teams): the
/// team's objectives; or, with own credit in Fight, the team's damage dealt beside the member's
/// own damage received and time alive. Registered tasks credit every member with the team's.
pub fn member_objectives(
    task: Task,
    own_credit: bool,
    out: &EpisodeOutcome,
    slot: usize,
) -> Vec<f64> {
    let mut v: Vec<f64> = out.objectives.iter().map(|&x| x as f64).collect();
    if task == Task::Fight && own_credit {
        v[1] = -(out.damage_taken[slot] as f64);
        v[2] = out.time_alive[slot] as f64;
    }
    v
}

/// The per-trial objectives (battle.md), in the task's order.
pub fn objectives(task: Task, out: &EpisodeOutcome) -> Vec<f32> {
    match task {
        Task::Fight => {
            let taken: i32 = out.damage_taken.iter().sum();
            let alive: u32 = out.time_alive.iter().sum();
            vec![
                out.damage_dealt as f32,
                -(taken as f32) / 4.0,
                alive as f32 / 4.0,
            ]
        }
        Task::Flight => vec![out.damage_dealt as f32],
        Task::Registered(i) => crate::base::task::def(i).scores(out),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Credit (evolution.md, Teams): team credit gives every member the team's objectives; own
    /// credit in Fight keeps the team's damage dealt and gives the member its own damage received
    /// and time alive; Flight has only the team's damage dealt either way.
    #[test]
    fn own_credit_gives_a_member_its_own_damage_received_and_time_alive() {
        let mut out = crate::base::episode::blank_outcome(Task::Fight);
        out.damage_dealt = 30;
        out.damage_taken = [0, 10, 20, 30];
        out.time_alive = [600, 500, 400, 300];
        out.objectives = objectives(Task::Fight, &out);
        assert_eq!(
            member_objectives(Task::Fight, false, &out, 2),
            vec![30.0, -15.0, 450.0]
        );
        assert_eq!(
            member_objectives(Task::Fight, true, &out, 0),
            vec![30.0, 0.0, 600.0]
        );
        assert_eq!(
            member_objectives(Task::Fight, true, &out, 3),
            vec![30.0, -30.0, 300.0]
        );
        let mut flight = crate::base::episode::blank_outcome(Task::Flight);
        flight.damage_dealt = 7;
        flight.objectives = objectives(Task::Flight, &flight);
        assert_eq!(member_objectives(Task::Flight, true, &flight, 1), vec![7.0]);
    }
}
