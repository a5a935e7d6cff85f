//! The think stage: every living monster's network is activated and a mode chosen.

use crate::components::{Action, EpisodeId, Team, TeamBrain, TeamSenses, TeamState};
use crate::network::{CompiledNetwork, GroupScratch, LANES, Lane, NetCode, NodeValues};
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
    reset_on_respawn(row, brain);
    if let TeamState::Lanes(s) = &mut brain.state {
        nets.code(brain.nets[0]).activate_lanes(s, &senses.0);
    }
    choose_actions(nets, row, senses, brain);
}

/// On the step after the opponent's respawn, every node value goes back to zero.
#[inline]
fn reset_on_respawn(row: &EpisodeRow, brain: &mut TeamBrain) {
    if row.events.respawn {
        match &mut brain.state {
            TeamState::Lanes(s) => s.fill([0.0; LANES]),
            TeamState::Slots(s) => s.iter_mut().for_each(|s| s.fill(0.0)),
        }
    }
}

/// The rest of a team's think once a shared-network team is activated (a team of mixed
/// networks activates slot by slot here): each living monster's mode and action.
fn choose_actions(nets: &Networks, row: &EpisodeRow, senses: &TeamSenses, brain: &mut TeamBrain) {
    let task_index = row.task.index();
    let TeamBrain {
        nets: slots,
        state,
        rngs,
        actions,
        mode_usage,
        non_finite_outputs,
    } = brain;
    // The monster in `slot` drives with `a`; its mode counts only in steps it is in control.
    let mut chose = |slot: usize, (a, bad): (Action, u32)| {
        actions[slot] = a;
        if row.monsters[slot].knockback == 0 {
            mode_usage.count(slot, a.mode as usize);
            non_finite_outputs[slot] += bad;
        }
    };
    let alive = |slot: &usize| row.monsters[*slot].alive;
    match state {
        TeamState::Lanes(s) => {
            let net = nets.code(slots[0]);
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

/// How many shared-network teams the think stage activates in one loop.
pub const THINK_GROUP: usize = crate::wide::WIDE / LANES;

/// A team waiting in the think stage for others of its network.
struct Waiting<'a> {
    net: u32,
    row: &'a EpisodeRow,
    senses: &'a TeamSenses,
    brain: &'a mut TeamBrain,
}

fn lane_state(brain: &mut TeamBrain) -> &mut [[f32; LANES]] {
    match &mut brain.state {
        TeamState::Lanes(s) => s,
        TeamState::Slots(_) => unreachable!("only shared-network teams wait to be grouped"),
    }
}

/// Activates up to [`THINK_GROUP`] teams of one network together.
fn activate_together<'a>(
    path: crate::wide::Path,
    net: NetCode<'_>,
    group: &mut [Waiting<'a>],
    scratch: &mut GroupScratch,
) {
    let n = group.len();
    let mut inputs: [&'a [[f32; LANES]]; THINK_GROUP] = [&[]; THINK_GROUP];
    for (x, w) in inputs.iter_mut().zip(group.iter()) {
        let senses: &'a TeamSenses = w.senses;
        *x = &senses.0[..];
    }
    let mut states: [&mut [[f32; LANES]]; THINK_GROUP] = Default::default();
    for (s, w) in states.iter_mut().zip(group.iter_mut()) {
        *s = lane_state(w.brain);
    }
    net.activate_group_on(path, &mut states[..n], &inputs[..n], scratch);
}

/// The think stage: every team with a monster alive. Stepped on one thread, teams whose four
/// slots share a network are activated [`THINK_GROUP`] at a time with others of the same
/// network ([`NetCode::activate_group`]); each team's values are those of [`think_team`], bit
/// for bit, whatever its group (tested), so the grouping is only a matter of speed.
pub fn think(
    mut q: Query<(&EpisodeId, &TeamSenses, &mut TeamBrain), With<Team>>,
    nets: Res<Networks>,
    table: Res<EpisodeTable>,
    par: Res<Parallel>,
    vectors: Res<crate::Vectors>,
    mut scratch: Local<GroupScratch>,
) {
    let nets = &*nets;
    let rows = &table.rows;
    if par.0 {
        each_mut!(q, par, |(ep, senses, mut brain)| {
            think_team(nets, &rows[ep.0 as usize], senses, &mut brain);
        });
        return;
    }
    let mut waiting: Vec<Waiting<'_>> = Vec::with_capacity(q.iter().len());
    for (ep, senses, brain) in q.iter_mut() {
        let row = &rows[ep.0 as usize];
        let brain = brain.into_inner();
        reset_on_respawn(row, brain);
        match brain.state {
            TeamState::Lanes(_) => waiting.push(Waiting {
                net: brain.nets[0],
                row,
                senses,
                brain,
            }),
            TeamState::Slots(_) => choose_actions(nets, row, senses, brain),
        }
    }
    // Teams of one network side by side. Which teams of a network share a group changes no
    // result, so the sort need not be stable.
    waiting.sort_unstable_by_key(|w| w.net);
    let mut rest = &mut waiting[..];
    while !rest.is_empty() {
        let net = rest[0].net;
        let same = rest
            .iter()
            .take(THINK_GROUP)
            .take_while(|w| w.net == net)
            .count();
        let (group, tail) = rest.split_at_mut(same);
        activate_together(vectors.0, nets.code(net), group, &mut scratch);
        for w in group.iter_mut() {
            choose_actions(nets, w.row, w.senses, w.brain);
        }
        rest = tail;
    }
}
