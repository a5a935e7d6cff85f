//! The think stage: every living monster's network is activated and a mode chosen.

use crate::components::{Action, EpisodeId, Team, TeamBrain, TeamSenses, TeamState};
use crate::network::{
    Choices, CompiledNetwork, GroupInputs, GroupScratch, LANES, Lane, NetCode, NodeValues,
};
use crate::table::EpisodeRow;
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
    crate::wide::activate_one_on(crate::wide::path(), net, state, inputs);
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
        let net = nets.code(brain.nets[0]);
        crate::wide::activate_team_on(crate::wide::path(), net, s, &senses.0);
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
    let mut chose = |slot: usize, (a, bad): (Action, u32)| {
        chosen(row, slot, a, bad, actions, mode_usage, non_finite_outputs);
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

/// [`choose_actions`] for a team of an activated group, from the group's choices
/// ([`GroupScratch::choose`]; the team's slots are lanes `base..base + 4`): the same actions
/// and counts.
#[inline]
fn take_choices(row: &EpisodeRow, brain: &mut TeamBrain, c: &Choices, base: usize) {
    for slot in (0..4).filter(|&s| row.monsters[s].alive) {
        take_choice(row, brain, c, base + slot, slot);
    }
}

/// [`take_choices`] for one living monster, the one in `slot`, from lane `l` of the choices.
#[inline]
fn take_choice(row: &EpisodeRow, brain: &mut TeamBrain, c: &Choices, l: usize, slot: usize) {
    let a = Action {
        turn: c.turn[l],
        thrust: c.thrust[l],
        mode: c.mode[l],
    };
    let b = &mut *brain;
    chosen(
        row,
        slot,
        a,
        c.bad[l] as u32,
        &mut b.actions,
        &mut b.mode_usage,
        &mut b.non_finite_outputs,
    );
}

/// The monster in `slot` drives with `a`, which replaced `bad` non-finite outputs; its mode and
/// those outputs count only in steps it is in control.
#[inline]
fn chosen(
    row: &EpisodeRow,
    slot: usize,
    a: Action,
    bad: u32,
    actions: &mut [Action; 4],
    mode_usage: &mut crate::components::ModeUsage,
    non_finite_outputs: &mut [u32; 4],
) {
    actions[slot] = a;
    if row.monsters[slot].knockback == 0 {
        mode_usage.count(slot, a.mode as usize);
        non_finite_outputs[slot] += bad;
    }
}

/// How many whole shared-network teams the think stage activates in one loop (the fused
/// stage's groups of living monsters hold up to 64 monsters, of any number of teams).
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
    net.activate_group(path, &mut states[..n], &inputs[..n], scratch);
}

/// The think stage: every team with a monster alive. (The untimed step of a world on one thread
/// runs it fused with the sense stage, [`sense_think`].) Stepped on one thread, teams whose four
/// slots share a network are activated [`THINK_GROUP`] at a time with others of the same
/// network ([`NetCode::activate_group`]); each team's values are those of [`think_team`], bit
/// for bit, whatever its group (tested), so the grouping is only a matter of speed.
pub fn think(
    mut q: Query<(&TeamSenses, &mut TeamBrain, &EpisodeRow), With<Team>>,
    nets: Res<Networks>,
    par: Res<Parallel>,
    vectors: Res<crate::Vectors>,
    mut scratch: Local<GroupScratch>,
) {
    let nets = &*nets;
    if par.0 {
        each_mut!(q, par, |(senses, mut brain, row)| {
            think_team(nets, row, senses, &mut brain);
        });
        return;
    }
    let mut waiting: Vec<Waiting<'_>> = Vec::with_capacity(q.iter().len());
    for (senses, brain, row) in q.iter_mut() {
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

/// The world's shared-network teams in the order the fused sense-and-think stage groups them:
/// by network, then by episode row; made once, with the world.
#[derive(Resource)]
pub struct GroupOrder {
    /// (network, episode row, traced) of each shared-network team.
    order: Vec<(u32, u32, bool)>,
    /// Each episode row's place in `order` (`u32::MAX`: a team of mixed networks).
    place: Vec<u32>,
}

impl GroupOrder {
    /// The order of a world whose episode rows run teams of these networks, traced or not.
    pub fn new(episodes: impl IntoIterator<Item = ([u32; 4], bool)>) -> Self {
        let mut order = Vec::new();
        let mut rows = 0;
        for (ep, (nets, traced)) in episodes.into_iter().enumerate() {
            if nets.iter().all(|&n| n == nets[0]) {
                order.push((nets[0], ep as u32, traced));
            }
            rows += 1;
        }
        order.sort_unstable();
        let mut place = vec![u32::MAX; rows];
        for (i, &(_, ep, _)) in order.iter().enumerate() {
            place[ep as usize] = i as u32;
        }
        GroupOrder { order, place }
    }
}

/// A team of the fused stage, in [`GroupOrder`]: its row, whether traced, its senses and brain.
type Member<'a> = (&'a EpisodeRow, bool, &'a mut TeamSenses, &'a mut TeamBrain);

/// `v` emptied and given another item type of the same size and alignment, keeping its
/// allocation: the standard library collects a vector's `into_iter().map(..)` in place. With
/// it a list of items that borrow one step's data (as [`sense_think`]'s list does) is kept from
/// step to step as an empty vector of the same items with other lifetimes, not allocated and
/// freed each step (a world-step's fixed cost, which small batches pay most).
fn recycle<T, U>(mut v: Vec<T>) -> Vec<U> {
    v.clear();
    v.into_iter()
        .map(|_| unreachable!("the vector is empty"))
        .collect()
}

/// The inputs of one sense block of whole teams, in the shared input rows from team
/// `first_team` on (team `g` of the block in lanes `4 * (first_team + g)..`), into the senses
/// of the block's traced teams (a trace reads them there).
#[inline(always)]
fn put_traced_senses(
    inputs: &GroupInputs,
    first_team: usize,
    block: &mut [(u32, Member<'_>, u32)],
) {
    for (g, m) in block.iter_mut().enumerate() {
        if m.1.1 {
            crate::sensors::put_lanes(inputs.rows(), first_team + g, m.1.2);
        }
    }
}

/// Node values of grouped teams kept in their group's rows from one step to the next
/// ([`sense_think`]): a group whose teams and living monsters are those of a group of the step
/// before is activated in the rows it was activated in, and its node values are neither put in
/// from its teams' [`TeamState`] nor taken back out. A team's [`TeamState`] is then behind its
/// group's rows; it is brought up to date (written back) as soon as its group changes (a death,
/// an episode ended, the opponent's respawn, other teams in the group), before any group reads
/// it, and by [`flush_held`] before a stage-by-stage step. Only the fused stage reads node values
/// of these teams (traced teams, whose outputs the trace reads, and networks whose mode needs a
/// draw are never held), so the values every step computes are the same (tested on whole
/// batches against the stages and the reference).
#[derive(Resource, Default)]
pub struct HeldGroups {
    /// The step's held groups, in group order. Boxed: groups move between these lists and
    /// the plans every step, and moving their bookkeeping by value (memmove) cost the source's
    /// homogeneous configuration (three teams a network) 2.5% of its simulation.
    #[allow(clippy::vec_box)]
    groups: Vec<Box<Held>>,
    /// The groups held the step before, while the step's are found: a second vector kept
    /// between steps, so neither list grows from nothing each step.
    #[allow(clippy::vec_box)]
    last: Vec<Box<Held>>,
    /// The allocation of [`sense_think`]'s list of teams, kept empty between steps
    /// ([`recycle`]).
    list: Vec<(u32, Member<'static>, u32)>,
    /// Rows and keys of groups that ended, to be used again.
    #[allow(clippy::vec_box)]
    spare: Vec<Box<Held>>,
    /// Each group of the step in turn: how its rows are had.
    plans: Vec<Plan>,
    /// Each group of the step: its range of the list and its living monsters.
    ranges: Vec<(usize, usize, usize)>,
    key: Vec<(u32, u8)>,
    /// The most bytes the rows of held and spare groups took after a step.
    pub peak_bytes: usize,
    /// Buffers of [`in_place_order`].
    order_buffers: (Vec<u32>, Vec<usize>),
}

/// `items` sorted by `place` (distinct, each below `places`): the order a sort by place gives,
/// found by counting (each item's rank among the places), and the items moved there in place
/// by swaps. It costs one pass over the places and one over the items, where a comparison
/// sort of the fused stage's list cost 1.5% of a step in worlds of a small batch (despawns
/// keep moving rows out of order, so the list is seldom sorted already). `buffers` are kept
/// between calls.
fn in_place_order<T>(
    items: &mut [T],
    place: impl Fn(&T) -> u32,
    places: usize,
    buffers: &mut (Vec<u32>, Vec<usize>),
) {
    if items.is_sorted_by_key(&place) {
        return;
    }
    let (at, dest) = buffers;
    // `at[p]`: the index of the item with place `p` (`u32::MAX`: none).
    at.clear();
    at.resize(places, u32::MAX);
    for (i, item) in items.iter().enumerate() {
        let p = place(item) as usize;
        assert!(
            p < places && at[p] == u32::MAX,
            "distinct places below {places}"
        );
        at[p] = i as u32;
    }
    // `dest[i]`: where item `i` goes.
    dest.clear();
    dest.resize(items.len(), 0);
    let mut rank = 0;
    for &i in at.iter() {
        if i != u32::MAX {
            dest[i as usize] = rank;
            rank += 1;
        }
    }
    crate::move_to(items, dest);
}

/// One held group: its key, its network's layout and its rows.
#[derive(Default)]
struct Held {
    /// The group's teams (their places in [`GroupOrder`]) with the bits of their living slots.
    key: Vec<(u32, u8)>,
    /// Rows before the node values: the network's inputs.
    n_inputs: usize,
    /// Lanes of whole teams, four a team (else the living monsters, one a lane).
    whole: bool,
    rows: GroupScratch,
}

/// How a group of the step gets its rows ([`HeldGroups`]). Held rows are boxed, so a plan
/// moves a pointer, not the rows' bookkeeping.
enum Plan {
    /// The stage's one scratch: node values put in from the teams and taken back out.
    Scratch,
    /// The rows the same group had the step before, node values and all.
    Held(Box<Held>),
    /// New held rows: node values put in from the teams, then kept.
    New(Box<Held>),
}

impl Held {
    /// Team `t` of the group's node values (rows `n_inputs..`) into `state`.
    fn write_team(&mut self, t: usize, state: &mut [[f32; LANES]]) {
        let from = self.n_inputs;
        if self.whole {
            self.rows.take_team(t, from, &mut state[from..]);
            return;
        }
        let first: usize = self.key[..t]
            .iter()
            .map(|&(_, m)| m.count_ones() as usize)
            .sum();
        let mask = self.key[t].1;
        let slots = (0..LANES).filter(|&s| mask >> s & 1 != 0);
        for (lane, s) in (first..).zip(slots) {
            self.rows.take_slot(lane, from, &mut state[from..], s);
        }
    }

    /// Every team of the group that is still in `list` (sorted by place) brought up to date;
    /// returns the group, now spare.
    /// `at` is a place in `list` at or before the group's first team, moved on past it: the
    /// groups are written back in group order, so the search goes through `list` once a step.
    fn written_back(
        mut self: Box<Self>,
        list: &mut [(u32, Member<'_>, u32)],
        at: &mut usize,
    ) -> Box<Self> {
        for t in 0..self.key.len() {
            let place = self.key[t].0;
            while *at < list.len() && list[*at].2 < place {
                *at += 1;
            }
            if *at < list.len() && list[*at].2 == place {
                self.write_team(t, lane_state(list[*at].1.3));
            }
        }
        self
    }
}

/// Writes every held group's node values back into its teams' [`TeamState`] and holds none, so
/// the stages one by one can step the world ([`HeldGroups`]).
pub fn flush_held(world: &mut World) {
    let Some(mut held) = world.get_resource_mut::<HeldGroups>() else {
        return;
    };
    if held.groups.is_empty() {
        return;
    }
    let mut groups = std::mem::take(&mut held.groups);
    let mut at = std::collections::HashMap::new();
    for (g, h) in groups.iter().enumerate() {
        for (t, &(place, _)) in h.key.iter().enumerate() {
            at.insert(place, (g, t));
        }
    }
    let place = world.resource::<GroupOrder>().place.clone();
    let mut q = world.query_filtered::<(&EpisodeId, &mut TeamBrain), With<Team>>();
    for (ep, mut brain) in q.iter_mut(world) {
        if let Some(&(g, t)) = at.get(&place[ep.0 as usize]) {
            groups[g].write_team(t, lane_state(&mut brain));
        }
    }
    world.resource_mut::<HeldGroups>().spare.extend(groups);
}

/// Fewest living monsters with which a group held the step before keeps its teams
/// ([`sense_think`]), rather than taking in the next team when a death leaves room for it:
/// at 10,000 episodes most new groups came from such shifts of the groups' bounds, each
/// changing every later group of the network. Below it, groups are formed afresh (fewer,
/// fuller groups). 28 measures best against 16 and 40 (`docs/performance.md`, "Sensing and
/// thinking in groups").
const KEEP_LIVING: usize = 28;

/// The living slots of a row, one bit each.
#[inline(always)]
fn living_bits(row: &EpisodeRow) -> u8 {
    (0..4).fold(0, |b, s| b | u8::from(row.monsters[s].alive) << s)
}

/// The sense and think stages fused, group by group, for a world stepped on one thread whose
/// sensors the blocks compute ([`crate::sensors::blocks_cover`]); the fused step runs it in
/// place of [`crate::sensors::sense`] and [`think`], and the timed stages run those two (the
/// same bits, tested). Sense reads only the start-of-step table, which think does not change,
/// so sensing one group after another has thought changes nothing.
///
/// Why fused: a group of up to [`THINK_GROUP`] teams of one network is sensed four teams at a
/// time ([`crate::sensors::battle_block_on`]) straight into the group's rows and activated at
/// once, while those rows are still in the core's first-level cache. Stage by stage, the
/// whole world's senses (608 bytes a team) are written in one pass and read back in the next,
/// from the second-level cache. Teams of mixed networks are sensed in blocks into their
/// [`TeamSenses`] and think slot by slot; traced teams also get their [`TeamSenses`] (the
/// trace reports them).
///
/// The living only: a group with dead monsters holds the running teams of one network with
/// up to 64 living monsters among them, sensed sixteen a block whatever their teams
/// ([`crate::sensors::Block::reading_slots`]) and activated one a lane (its node values copied
/// in and out slot by slot). A dead monster never comes back, and its inputs, node values and
/// outputs are never read, so leaving it out changes nothing (tested on whole batches against
/// the stages and the reference), and in Fight about a third of the lanes were dead. Groups of
/// whole teams, and traced teams, keep four lanes a team.
///
/// Held rows: a group that is the same as the step before keeps its rows, node values and all
/// ([`HeldGroups`]), so its node values are not copied in and out.
#[allow(clippy::too_many_arguments)] // a system's parameters
pub fn sense_think(
    mut q: Query<(&EpisodeId, &mut TeamSenses, &mut TeamBrain, &EpisodeRow), With<Team>>,
    cfg: Res<crate::Config>,
    rays: Res<crate::sensors::Rays>,
    vectors: Res<crate::Vectors>,
    nets: Res<Networks>,
    order: Res<GroupOrder>,
    input_reads: Res<crate::sensors::InputReads>,
    mut held: ResMut<HeldGroups>,
    mut scratch: Local<GroupScratch>,
    mut buffers: Local<Box<ThinkBuffers>>,
) {
    let cfg = &cfg.0;
    let rays = &rays.0;
    let path = vectors.0;
    let nets = &*nets;
    // Each running team with its network and its place in the group order; teams of mixed
    // networks aside.
    let mut list: Vec<(u32, Member<'_>, u32)> = recycle(std::mem::take(&mut held.list));
    list.reserve(order.order.len());
    let mut mixed: Vec<(u64, &EpisodeRow, &mut TeamSenses, &mut TeamBrain)> = Vec::new();
    for (ep, senses, brain, row) in q.iter_mut() {
        let senses = senses.into_inner();
        let brain = brain.into_inner();
        match order.place[ep.0 as usize] {
            u32::MAX => mixed.push((input_reads.row(ep.0), row, senses, brain)),
            at => {
                let (net, _, traced) = order.order[at as usize];
                list.push((net, (row, traced, senses, brain), at));
            }
        }
    }
    // In group order (the table's order but where despawns moved rows).
    in_place_order(
        &mut list,
        |m| m.2,
        order.order.len(),
        &mut held.order_buffers,
    );
    let HeldGroups {
        groups: held,
        last,
        list: list_buffer,
        spare,
        plans,
        ranges,
        key,
        peak_bytes,
        order_buffers: _,
    } = &mut *held;
    // The groups: running teams of one network, up to THINK_GROUP traced teams, or untraced
    // teams with up to 64 living monsters among them.
    let living = |m: &Member<'_>| m.0.monsters.iter().filter(|m| m.alive).count();
    ranges.clear();
    let mut i = 0;
    let mut old = 0;
    while i < list.len() {
        let (net, traced) = (list[i].0, list[i].1.1);
        // A group held the step before that started here ends where it ended, as long as it
        // keeps at least KEEP_LIVING living monsters: groups then stay the same when a death
        // elsewhere leaves room for one more team.
        while old < held.len() && held[old].key[0].0 < list[i].2 {
            old += 1;
        }
        let end = (old < held.len() && held[old].key[0].0 == list[i].2)
            .then(|| held[old].key[held[old].key.len() - 1].0);
        let mut j = i + 1;
        let mut n_living = living(&list[i].1);
        if let Some(end) = end {
            while j < list.len() && list[j].0 == net && list[j].1.1 == traced && list[j].2 <= end {
                n_living += living(&list[j].1);
                j += 1;
            }
            if n_living >= KEEP_LIVING {
                ranges.push((i, j, n_living));
                i = j;
                continue;
            }
        }
        while j < list.len() && list[j].0 == net && list[j].1.1 == traced {
            let more = living(&list[j].1);
            if (traced && j - i == THINK_GROUP) || n_living + more > crate::wide::WIDE {
                break;
            }
            n_living += more;
            j += 1;
        }
        ranges.push((i, j, n_living));
        i = j;
    }
    // Each group's rows: those it held the step before if it is the same group and no team of
    // it saw the opponent respawn; else new ones. Groups held the step before and not again
    // are written back to their teams first, before any group reads a team's node values.
    plans.clear();
    let mut at = 0;
    std::mem::swap(held, last);
    let mut last = last.drain(..).peekable();
    for &(i, j, n_living) in ranges.iter() {
        let (net, traced) = (list[i].0, list[i].1.1);
        if traced || !nets.code(net).group_chooses() {
            plans.push(Plan::Scratch);
            continue;
        }
        key.clear();
        key.extend(list[i..j].iter().map(|m| (m.2, living_bits(m.1.0))));
        let first = list[i].2;
        while let Some(h) = last.next_if(|h| h.key[0].0 < first) {
            spare.push(h.written_back(&mut list, &mut at));
        }
        let mut same = None;
        if let Some(h) = last.next_if(|h| h.key[0].0 == first) {
            let respawn = list[i..j].iter().any(|m| m.1.0.events.respawn);
            if h.key == *key && !respawn {
                same = Some(h);
            } else {
                spare.push(h.written_back(&mut list, &mut at));
            }
        }
        plans.push(match same {
            Some(h) => Plan::Held(h),
            None => {
                // Spare rows of the width the group needs, if there are any.
                let whole = n_living == LANES * (j - i);
                let width = GroupScratch::width_for(if whole { LANES * (j - i) } else { n_living });
                let mut h = match spare.iter().rposition(|h| h.rows.width() == width) {
                    Some(k) => spare.swap_remove(k),
                    None => spare.pop().unwrap_or_default(),
                };
                h.key.clone_from(key);
                Plan::New(h)
            }
        });
    }
    for h in last {
        spare.push(h.written_back(&mut list, &mut at));
    }
    // On the step after the opponent's respawn, node values go back to zero (groups with such
    // a team were written back above and are not held).
    for m in list.iter_mut() {
        reset_on_respawn(m.1.0, m.1.3);
    }
    for m in mixed.iter_mut() {
        reset_on_respawn(m.1, m.3);
    }
    let Some(filler) = list.first().map(|m| m.1.0) else {
        sense_mixed(cfg, rays, path, nets, &mut mixed);
        *list_buffer = recycle(list);
        return;
    };
    let mut thinker = GroupThinker::new(cfg, rays, path, nets, filler, &mut buffers);
    for (&(i, j, n_living), plan) in ranges.iter().zip(plans.drain(..)) {
        let group = &mut list[i..j];
        match plan {
            Plan::Scratch => {
                thinker.think(&mut scratch, group, n_living, true, true);
            }
            Plan::Held(mut h) => {
                thinker.think(&mut h.rows, group, n_living, false, false);
                held.push(h);
            }
            Plan::New(mut h) => {
                (h.n_inputs, h.whole) = thinker.think(&mut h.rows, group, n_living, true, false);
                held.push(h);
            }
        }
    }
    sense_mixed(cfg, rays, path, nets, &mut mixed);
    *list_buffer = recycle(list);
    let bytes = held
        .iter()
        .chain(spare.iter())
        .map(|h| h.rows.bytes())
        .sum();
    *peak_bytes = (*peak_bytes).max(bytes);
}

/// The buffers of [`GroupThinker`] that borrow nothing: kept from step to step in the system,
/// not made (and cleared) again each step.
pub struct ThinkBuffers {
    // A group's living monsters, as (team in the group, slot), with room for the slots of the
    // last team written past them.
    lane_at: [(usize, usize); crate::wide::WIDE + 3],
    choices: Choices,
    /// The input rows every group is sensed into and activated from.
    inputs: GroupInputs,
}

impl Default for ThinkBuffers {
    fn default() -> Self {
        ThinkBuffers {
            lane_at: [(0usize, 0usize); crate::wide::WIDE + 3],
            choices: Choices::default(),
            inputs: GroupInputs::default(),
        }
    }
}

/// The blocks and buffers of [`sense_think`]'s groups, kept for the whole stage.
struct GroupThinker<'a, 'r, 'b> {
    path: crate::wide::Path,
    nets: &'a Networks,
    // The blocks, of whole teams and of monsters from any teams, filled again for each block
    // in place.
    teams: crate::sensors::Block<'a, { crate::sensors::BLOCK }>,
    half_teams: crate::sensors::Block<'a, { crate::sensors::HALF_BLOCK }>,
    quarter_teams: crate::sensors::Block<'a, { crate::sensors::QUARTER_BLOCK }>,
    slots: crate::sensors::Block<'a, { crate::sensors::BLOCK }>,
    half_slots: crate::sensors::Block<'a, { crate::sensors::HALF_BLOCK }>,
    quarter_slots: crate::sensors::Block<'a, { crate::sensors::QUARTER_BLOCK }>,
    // A group's living monsters as (row, slot), beside `buf.lane_at`.
    row_at: [(&'r EpisodeRow, usize); crate::wide::WIDE + 3],
    buf: &'b mut ThinkBuffers,
}

impl<'a, 'r, 'b> GroupThinker<'a, 'r, 'b> {
    // Inlined, so the blocks are made where they stay, not copied there.
    #[inline(always)]
    fn new(
        cfg: &'a crate::config::BattleConfig,
        rays: &'a [glam::Vec2; 5],
        path: crate::wide::Path,
        nets: &'a Networks,
        filler: &'r EpisodeRow,
        buf: &'b mut ThinkBuffers,
    ) -> Self {
        use crate::sensors::Block;
        GroupThinker {
            path,
            nets,
            teams: Block::dead(cfg, rays),
            half_teams: Block::dead(cfg, rays),
            quarter_teams: Block::dead(cfg, rays),
            slots: Block::dead(cfg, rays),
            half_slots: Block::dead(cfg, rays),
            quarter_slots: Block::dead(cfg, rays),
            row_at: [(filler, 0usize); crate::wide::WIDE + 3],
            buf,
        }
    }

    /// One group's sense and think in `rows`: its node values put in from its teams if `put`,
    /// taken back out if `take` (else they stay in `rows`, [`HeldGroups`]). Returns the
    /// network's inputs and whether the lanes are whole teams.
    #[inline(always)]
    fn think(
        &mut self,
        rows: &mut GroupScratch,
        group: &mut [(u32, Member<'r>, u32)],
        n_living: usize,
        put: bool,
        take: bool,
    ) -> (usize, bool) {
        use crate::sensors::{BLOCK, HALF_BLOCK, QUARTER_BLOCK, battle_block_into_on};
        const TEAMS: usize = BLOCK / 4;
        let (path, nets) = (self.path, self.nets);
        let (net, traced) = (group[0].0, group[0].1.1);
        let code = nets.code(net);
        let (n_inputs, n_nodes, _, _) = code.layout();
        // Only the inputs the network reads, unless a trace reports them all: the rule of
        // `InputReads`, for a group's one network. (Carrying each member's row mask here
        // instead measured 2% to 3% slower in the fastest one-thread runs.)
        let net_reads = nets.reads(net);
        let whole = traced || n_living == LANES * group.len();
        if whole {
            // Whole teams, four lanes each (a trace reports every slot's inputs).
            rows.prepare(group.len(), n_nodes);
            let reads = if traced {
                crate::sensors::ALL_INPUTS
            } else {
                net_reads
            };
            for (k, block) in group.chunks_mut(TEAMS).enumerate() {
                let n = block.len();
                let team_rows: [&EpisodeRow; TEAMS] =
                    std::array::from_fn(|g| block[g.min(n - 1)].1.0);
                let team_rows = &team_rows[..n];
                if n * LANES <= QUARTER_BLOCK {
                    // One team left: a block of a quarter of the lanes.
                    self.quarter_teams.refill_teams(team_rows, reads);
                    let b = &self.quarter_teams;
                    let inputs = &mut self.buf.inputs;
                    rows.sense_into(inputs, TEAMS * k, |out| battle_block_into_on(path, b, out));
                    put_traced_senses(inputs, TEAMS * k, block);
                } else if n * LANES <= HALF_BLOCK {
                    // One or two teams left: a block of half the lanes.
                    self.half_teams.refill_teams(team_rows, reads);
                    let b = &self.half_teams;
                    let inputs = &mut self.buf.inputs;
                    rows.sense_into(inputs, TEAMS * k, |out| battle_block_into_on(path, b, out));
                    put_traced_senses(inputs, TEAMS * k, block);
                } else {
                    self.teams.refill_teams(team_rows, reads);
                    let b = &self.teams;
                    let inputs = &mut self.buf.inputs;
                    rows.sense_into(inputs, TEAMS * k, |out| battle_block_into_on(path, b, out));
                    put_traced_senses(inputs, TEAMS * k, block);
                }
            }
            if put {
                let states = group.iter_mut().map(|m| &lane_state(m.1.3)[n_inputs..]);
                rows.put_teams(n_inputs, states);
            }
            rows.activate_from(path, code, &self.buf.inputs);
            if take {
                let states = group.iter_mut().map(|m| &mut lane_state(m.1.3)[n_inputs..]);
                rows.take_teams(n_inputs, states);
            }
            if rows.choose(code, &mut self.buf.choices) {
                for (g, m) in group.iter_mut().enumerate() {
                    take_choices(m.1.0, m.1.3, &self.buf.choices, LANES * g);
                }
                return (n_inputs, whole);
            }
        } else {
            // The living monsters only, one a lane: the dead cost nothing.
            // Every slot written, the living kept (no branch on which are).
            let mut n = 0;
            for (g, m) in group.iter().enumerate() {
                for s in 0..4 {
                    self.buf.lane_at[n] = (g, s);
                    self.row_at[n] = (m.1.0, s);
                    n += usize::from(m.1.0.monsters[s].alive);
                }
            }
            let (lanes, lane_rows) = (&self.buf.lane_at[..n], &self.row_at[..n]);
            rows.prepare_lanes(lanes.len(), n_nodes);
            for (c, chunk) in lane_rows.chunks(BLOCK).enumerate() {
                if chunk.len() <= QUARTER_BLOCK {
                    // The last one to four monsters: a block of a quarter of the lanes.
                    self.quarter_slots.refill_slots(chunk, net_reads);
                    let b = &self.quarter_slots;
                    rows.sense_into(&mut self.buf.inputs, TEAMS * c, |out| {
                        battle_block_into_on(path, b, out)
                    });
                } else if chunk.len() <= HALF_BLOCK {
                    // The last few monsters: a block of half the lanes.
                    self.half_slots.refill_slots(chunk, net_reads);
                    let b = &self.half_slots;
                    rows.sense_into(&mut self.buf.inputs, TEAMS * c, |out| {
                        battle_block_into_on(path, b, out)
                    });
                } else {
                    self.slots.refill_slots(chunk, net_reads);
                    let b = &self.slots;
                    rows.sense_into(&mut self.buf.inputs, TEAMS * c, |out| {
                        battle_block_into_on(path, b, out)
                    });
                }
            }
            if put {
                let group_ref = &*group;
                let states = lanes.iter().map(|&(g, s)| match &group_ref[g].1.3.state {
                    TeamState::Lanes(v) => (&v[n_inputs..], s),
                    TeamState::Slots(_) => unreachable!("only shared-network teams are grouped"),
                });
                rows.put_slots(n_inputs, states);
            }
            rows.activate_from(path, code, &self.buf.inputs);
            if take {
                for (k, &(g, s)) in lanes.iter().enumerate() {
                    rows.take_slot(k, n_inputs, &mut lane_state(group[g].1.3)[n_inputs..], s);
                }
            }
            if rows.choose(code, &mut self.buf.choices) {
                for (k, &(g, s)) in lanes.iter().enumerate() {
                    let m = &mut group[g].1;
                    take_choice(m.0, m.3, &self.buf.choices, k, s);
                }
                return (n_inputs, whole);
            }
        }
        for m in group.iter_mut() {
            choose_actions(nets, m.1.0, m.1.2, m.1.3);
        }
        (n_inputs, whole)
    }
}

/// The fused stage's teams of mixed networks ([`sense_think`]): sensed in blocks into their
/// senses, then slot by slot.
fn sense_mixed(
    cfg: &crate::config::BattleConfig,
    rays: &[glam::Vec2; 5],
    path: crate::wide::Path,
    nets: &Networks,
    mixed: &mut [(u64, &EpisodeRow, &mut TeamSenses, &mut TeamBrain)],
) {
    use crate::sensors::{BLOCK, Block, battle_block_on, put_lanes};
    const TEAMS: usize = BLOCK / 4;
    if mixed.is_empty() {
        // Most worlds have none: their block is not even cleared.
        return;
    }
    let mut teams = Block::<BLOCK>::dead(cfg, rays);
    let mut out = [[0.0f32; BLOCK]; crate::N_INPUTS];
    for block in mixed.chunks_mut(TEAMS) {
        let n = block.len();
        let team_rows: [&EpisodeRow; TEAMS] = std::array::from_fn(|g| block[g.min(n - 1)].1);
        let reads = block.iter().fold(0, |r, m| r | m.0);
        teams.refill_teams(&team_rows[..n], reads);
        battle_block_on(path, &teams, &mut out);
        for (g, (_, row, senses, brain)) in block.iter_mut().enumerate() {
            put_lanes(&out, g, senses);
            choose_actions(nets, row, senses, brain);
        }
    }
}

#[cfg(test)]
mod order_tests {
    use super::{in_place_order, recycle};

    #[test]
    fn recycle_keeps_the_allocation_for_items_of_other_lifetimes() {
        let a = 7u32;
        let mut v: Vec<(u32, &u32, bool)> = Vec::with_capacity(300);
        v.extend((0..200).map(|i| (i, &a, true)));
        let (ptr, cap) = (v.as_ptr() as usize, v.capacity());
        let w: Vec<(u32, &'static u32, bool)> = recycle(v);
        assert!(w.is_empty());
        assert_eq!((w.as_ptr() as usize, w.capacity()), (ptr, cap));
    }

    use rand::seq::SliceRandom;
    use rand::{Rng, SeedableRng};

    #[test]
    fn in_place_order_gives_the_order_of_a_sort_by_place() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
        let mut buffers = (Vec::new(), Vec::new());
        for case in 0..2_000 {
            let places = rng.random_range(0..300usize);
            // Some of the places, in an order that is nearly sorted, shuffled, or sorted.
            let mut items: Vec<(u32, u64)> = Vec::new();
            for p in 0..places as u32 {
                if rng.random_bool(0.7) {
                    items.push((p, rng.random()));
                }
            }
            match case % 3 {
                0 => items.shuffle(&mut rng),
                1 => {
                    for _ in 0..rng.random_range(0..4) {
                        if items.len() > 1 {
                            let (a, b) = (rng.random_range(0..items.len()), items.len() - 1);
                            items.swap(a, b);
                        }
                    }
                }
                _ => {}
            }
            let mut want = items.clone();
            want.sort_by_key(|m| m.0);
            in_place_order(&mut items, |m| m.0, places, &mut buffers);
            assert_eq!(items, want, "case {case}");
        }
    }
}
