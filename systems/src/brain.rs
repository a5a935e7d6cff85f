//! The think stage: every living monster's network is activated and a mode chosen.

use crate::components::{
    Action, Brain, EpisodeId, Knockback, Monster, MonsterRecord, MonsterRng, Senses,
};
use crate::network::{CompiledNetwork, NetCode};
use crate::table::EpisodeTable;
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

/// A knocked-back monster's network still runs (its state advances) but its outputs are
/// ignored by the move stage, and its mode is not counted as having driven it.
pub fn think(
    mut q: Query<
        (
            &EpisodeId,
            &Senses,
            &mut Brain,
            &mut Action,
            &mut MonsterRecord,
            &Knockback,
            &mut MonsterRng,
        ),
        With<Monster>,
    >,
    nets: Res<Networks>,
    table: Res<EpisodeTable>,
    par: Res<Parallel>,
) {
    let nets = &*nets;
    let rows = &table.rows;
    each_mut!(q, par, |(
        ep,
        senses,
        mut brain,
        mut action,
        mut record,
        kb,
        mut rng,
    )| {
        let brain = &mut *brain;
        let net = nets.code(brain.net);
        let (a, bad) = think_one(
            net,
            &mut brain.state,
            &senses.0,
            rows[ep.0 as usize].task.index(),
            // Nothing watches the generator for changes: skip the change tick on the hot path.
            &mut rng.bypass_change_detection().0,
        );
        *action = a;
        if kb.counter == 0 {
            record.mode_usage[a.mode as usize] += 1;
            record.non_finite_outputs += bad;
        }
    });
}
