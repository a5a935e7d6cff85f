//! The think stage: every living monster's network is activated and a mode chosen.

use crate::components::{Action, EpisodeId, Team, TeamBrain, TeamSenses, TeamState};
use crate::network::{CompiledNetwork, LANES, Lane, NetCode, NodeValues};
use crate::table::{EpisodeRow, EpisodeTable};
use crate::{Parallel, each_mut};
use bevy_ecs::prelude::*;
use std::sync::Arc;

/// The compiled networks of the batch, shared by every agent that uses them. Their code is
/// packed into one arena in index order, so agents that run in spawn order stream through it.
#[derive(Resource, Clone)]
pub struct Networks {
    pub nets: Arc<Vec<CompiledNetwork>>,
    arena: Vec<u32>,
    offsets: Vec<usize>,
}

impl Networks {
    pub fn new(nets: Arc<Vec<CompiledNetwork>>) -> Self {
        let mut arena = Vec::with_capacity(nets.iter().map(|n| n.code_words().len()).sum());
        let mut offsets = Vec::with_capacity(nets.len());
        for n in nets.iter() {
            offsets.push(arena.len());
            arena.extend_from_slice(n.code_words());
        }
        Networks {
            nets,
            arena,
            offsets,
        }
    }

    /// The code of network `i`.
    #[inline]
    pub fn code(&self, i: u32) -> NetCode<'_> {
        NetCode(&self.arena[self.offsets[i as usize]..])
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

/// One monster's think: activate, arbitrate (drawing from the monster's generator under softmax
/// arbitration), write the action. Returns the action, with the mode that produced it, and the
/// number of non-finite outputs it replaced by 0.
#[inline]
pub fn think_one(
    net: NetCode<'_>,
    state: &mut [f32],
    inputs: &[f32],
    task_index: usize,
    rng: &mut impl rand::Rng,
) -> (Action, u32) {
    net.activate(state, inputs);
    act(net, &*state, task_index, rng)
}

/// Writes the action of lane `slot` from its activated state: arbitration, sanitising.
#[inline]
fn act(
    net: NetCode<'_>,
    state: impl NodeValues,
    task_index: usize,
    rng: &mut impl rand::Rng,
) -> (Action, u32) {
    let mode = net.draw_mode(state, task_index, rng);
    let (turn, thrust) = net.mode_outputs(state, mode);
    let (turn, bad_turn) = sanitize(turn);
    let (thrust, bad_thrust) = sanitize(thrust);
    (
        Action {
            turn,
            thrust,
            mode: mode as u8,
        },
        bad_turn as u32 + bad_thrust as u32,
    )
}

/// One team's think, for the monsters of `row` that are alive. On the step after the opponent's
/// respawn the brains start again from zero (battle.md: respawn resets the surviving monsters'
/// network state; the dead are gone). Knocked-back monsters still think (their state advances)
/// but their outputs are ignored by the move stage and their mode is not counted.
pub fn think_team(nets: &Networks, row: &EpisodeRow, senses: &TeamSenses, brain: &mut TeamBrain) {
    let task_index = row.task.index();
    let TeamBrain {
        nets: slots,
        state,
        rngs,
        actions,
        mode_usage,
        non_finite_outputs,
    } = brain;
    if row.events.respawn {
        match state {
            TeamState::Lanes(s) => s.fill([0.0; LANES]),
            TeamState::Slots(s) => s.iter_mut().for_each(|s| s.fill(0.0)),
        }
    }
    // The monster in `slot` drives with `a`; its mode counts only in steps it is in control.
    let mut chose = |slot: usize, (a, bad): (Action, u32)| {
        actions[slot] = a;
        if row.monsters[slot].knockback == 0 {
            mode_usage[slot][a.mode as usize] += 1;
            non_finite_outputs[slot] += bad;
        }
    };
    let alive = |slot: &usize| row.monsters[*slot].alive;
    match state {
        TeamState::Lanes(s) => {
            let net = nets.code(slots[0]);
            net.activate_lanes(s, &senses.0);
            for slot in (0..4).filter(alive) {
                chose(slot, act(net, Lane(s, slot), task_index, &mut rngs[slot].0));
            }
        }
        TeamState::Slots(s) => {
            for slot in (0..4).filter(alive) {
                let net = nets.code(slots[slot]);
                let inputs = senses.slot(slot);
                let rng = &mut rngs[slot].0;
                chose(slot, think_one(net, &mut s[slot], &inputs, task_index, rng));
            }
        }
    }
}

/// The think stage: every team with a monster alive.
pub fn think(
    mut q: Query<(&EpisodeId, &TeamSenses, &mut TeamBrain), With<Team>>,
    nets: Res<Networks>,
    table: Res<EpisodeTable>,
    par: Res<Parallel>,
) {
    let nets = &*nets;
    let rows = &table.rows;
    each_mut!(q, par, |(ep, senses, mut brain)| {
        think_team(nets, &rows[ep.0 as usize], senses, &mut brain);
    });
}
