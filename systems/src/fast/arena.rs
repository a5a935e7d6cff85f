//! The code arena: every compiled network of a batch packed into one run of words, in index
//! order, with the inputs each network and each episode's team reads.

use crate::fast::sense::ALL_INPUTS;
use crate::rules::network::{CompiledNetwork, NetCode};
use bevy_ecs::prelude::*;
use std::sync::Arc;

/// The compiled networks of the batch, shared by every agent that uses them. Their code is
/// packed into one arena in index order, so agents that run in spawn order stream through it.
#[derive(Resource, Clone)]
pub struct Networks {
    pub nets: Arc<Vec<CompiledNetwork>>,
    arena: Vec<u32>,
    offsets: Vec<usize>,
    /// Each network's [`CompiledNetwork::input_reads`].
    reads: Vec<u64>,
}

impl Networks {
    pub fn new(nets: Arc<Vec<CompiledNetwork>>) -> Self {
        let mut arena = Vec::with_capacity(nets.iter().map(|n| n.code_words().len()).sum());
        let mut offsets = Vec::with_capacity(nets.len());
        for n in nets.iter() {
            offsets.push(arena.len());
            arena.extend_from_slice(n.code_words());
        }
        let reads = nets.iter().map(|n| n.input_reads()).collect();
        Networks {
            nets,
            arena,
            offsets,
            reads,
        }
    }

    /// The inputs network `i` reads, as bits ([`CompiledNetwork::input_reads`]).
    #[inline]
    pub fn reads(&self, i: u32) -> u64 {
        self.reads[i as usize]
    }

    /// The code of network `i`.
    #[inline]
    pub fn code(&self, i: u32) -> NetCode<'_> {
        NetCode(&self.arena[self.offsets[i as usize]..])
    }
}

/// The inputs each episode row's team reads, as bits ([`Block::reading`]): the union of the
/// inputs its networks read ([`Networks::reads`]), or every input when the
/// episode is traced (its trace reports them all). Made once, with the world; the blocks of the
/// sense stages compute the union over their teams.
#[derive(Resource)]
pub struct InputReads(Vec<u64>);

impl InputReads {
    /// The reads of a world whose episode rows run teams of these networks, traced or not.
    pub fn new(episodes: impl IntoIterator<Item = ([u32; 4], bool)>, nets: &Networks) -> Self {
        InputReads(
            episodes
                .into_iter()
                .map(|(team, traced)| {
                    if traced {
                        ALL_INPUTS
                    } else {
                        team.iter().fold(0, |r, &n| r | nets.reads(n))
                    }
                })
                .collect(),
        )
    }

    /// The inputs row `row`'s team reads.
    #[inline]
    pub fn row(&self, row: u32) -> u64 {
        self.0[row as usize]
    }
}
