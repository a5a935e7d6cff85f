//! The think stage: every living monster's network is activated and a mode chosen.

use crate::base::components::{Action, EpisodeId, Team, TeamBrain, TeamSenses, TeamState};
use crate::base::table::EpisodeRow;
use crate::fast::arena::Networks;
use crate::fast::group::{Choices, GroupInputs, GroupScratch};
use crate::rules::motion::sanitize;
use crate::rules::network::{LANES, Lane, NetCode, NodeValues};
use bevy_ecs::prelude::*;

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
    crate::fast::wide::activate_one_on(crate::fast::wide::path(), net, state, inputs);
    act(net, &*state, task_index, rng)
}

/// Writes the action of lane `slot` from its activated state: arbitration, sanitising.
#[inline(always)]
pub(crate) fn act(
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
        crate::fast::wide::activate_team_on(crate::fast::wide::path(), net, s, &senses.0);
    }
    choose_actions(nets, row, senses, brain);
}

/// On the step after the opponent's respawn, every node value goes back to zero.
#[inline]
pub(crate) fn reset_on_respawn(row: &EpisodeRow, brain: &mut TeamBrain) {
    if row.events.respawn {
        match &mut brain.state {
            TeamState::Lanes(s) => s.fill([0.0; LANES]),
            TeamState::Slots(s) => s.iter_mut().for_each(|s| s.fill(0.0)),
        }
    }
}

/// The rest of a team's think once a shared-network team is activated (a team of mixed
/// networks activates slot by slot here): each living monster's mode and action.
pub(crate) fn choose_actions(
    nets: &Networks,
    row: &EpisodeRow,
    senses: &TeamSenses,
    brain: &mut TeamBrain,
) {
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
pub(crate) fn take_choices(row: &EpisodeRow, brain: &mut TeamBrain, c: &Choices, base: usize) {
    for slot in (0..4).filter(|&s| row.monsters[s].alive) {
        take_choice(row, brain, c, base + slot, slot);
    }
}

/// [`take_choices`] for one living monster, the one in `slot`, from lane `l` of the choices.
#[inline]
pub(crate) fn take_choice(
    row: &EpisodeRow,
    brain: &mut TeamBrain,
    c: &Choices,
    l: usize,
    slot: usize,
) {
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
pub(crate) fn chosen(
    row: &EpisodeRow,
    slot: usize,
    a: Action,
    bad: u32,
    actions: &mut [Action; 4],
    mode_usage: &mut crate::base::components::ModeUsage,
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
pub const THINK_GROUP: usize = crate::fast::wide::WIDE / LANES;

/// A team waiting in the think stage for others of its network.
pub(crate) struct Waiting<'a> {
    pub(crate) net: u32,
    pub(crate) row: &'a EpisodeRow,
    pub(crate) senses: &'a TeamSenses,
    pub(crate) brain: &'a mut TeamBrain,
}

pub(crate) fn lane_state(brain: &mut TeamBrain) -> &mut [[f32; LANES]] {
    match &mut brain.state {
        TeamState::Lanes(s) => s,
        TeamState::Slots(_) => unreachable!("only shared-network teams wait to be grouped"),
    }
}

/// Activates up to [`THINK_GROUP`] teams of one network together.
pub(crate) fn activate_together<'a>(
    path: crate::fast::wide::Path,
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

/// The world's shared-network teams in the order the fused sense-and-think stage groups them:
/// by network, then by episode row; made once, with the world.
#[derive(Resource)]
pub struct GroupOrder {
    /// (network, episode row, traced) of each shared-network team.
    pub(crate) order: Vec<(u32, u32, bool)>,
    /// Each episode row's place in `order` (`u32::MAX`: a team of mixed networks).
    pub(crate) place: Vec<u32>,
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

/// A team of the fused stage: its network, its row, whether it is traced, its senses and
/// brain, and its place in the [`GroupOrder`].
pub(crate) struct GroupedTeam<'a> {
    pub(crate) net: u32,
    pub(crate) row: &'a EpisodeRow,
    pub(crate) traced: bool,
    pub(crate) senses: &'a mut TeamSenses,
    pub(crate) brain: &'a mut TeamBrain,
    pub(crate) place: u32,
}

/// `v` emptied and given another item type of the same size and alignment, keeping its
/// allocation: the standard library collects a vector's `into_iter().map(..)` in place. With
/// it a list of items that borrow one step's data (as [`sense_think`]'s list does) is kept from
/// step to step as an empty vector of the same items with other lifetimes, not allocated and
/// freed each step (a world-step's fixed cost, which small batches pay most).
pub(crate) fn recycle<T, U>(mut v: Vec<T>) -> Vec<U> {
    v.clear();
    v.into_iter()
        .map(|_| unreachable!("the vector is empty"))
        .collect()
}

/// The inputs of one sense block of whole teams, in the shared input rows from team
/// `first_team` on (team `g` of the block in lanes `4 * (first_team + g)..`), into the senses
/// of the block's traced teams (a trace reads them there).
#[inline(always)]
pub(crate) fn put_traced_senses(
    inputs: &GroupInputs,
    first_team: usize,
    block: &mut [GroupedTeam<'_>],
) {
    for (g, m) in block.iter_mut().enumerate() {
        if m.traced {
            crate::fast::sense::put_lanes(inputs.rows(), first_team + g, m.senses);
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
    /// the plans every step, and moving their bookkeeping by value (memmove) slows the source's
    /// homogeneous configuration (three teams a network), whose groups are many and small
    /// (docs/performance.md, "Held groups and `KEEP_LIVING`").
    #[allow(clippy::vec_box)]
    pub(crate) groups: Vec<Box<Held>>,
    /// The groups held the step before, while the step's are found: a second vector kept
    /// between steps, so neither list grows from nothing each step.
    #[allow(clippy::vec_box)]
    pub(crate) last: Vec<Box<Held>>,
    /// The allocation of [`sense_think`]'s list of teams, kept empty between steps
    /// ([`recycle`]).
    pub(crate) list: Vec<GroupedTeam<'static>>,
    /// Rows and keys of groups that ended, to be used again.
    #[allow(clippy::vec_box)]
    pub(crate) spare: Vec<Box<Held>>,
    /// Each group of the step in turn: how its rows are had.
    pub(crate) plans: Vec<Plan>,
    /// Each group of the step: its range of the list and its living monsters.
    pub(crate) ranges: Vec<(usize, usize, usize)>,
    pub(crate) key: Vec<(u32, u8)>,
    /// The most bytes the rows of held and spare groups took after a step.
    pub peak_bytes: usize,
    /// Buffers of [`in_place_order`].
    pub(crate) order_buffers: (Vec<u32>, Vec<usize>),
}

/// `items` sorted by `place` (distinct, each below `places`): the order a sort by place gives,
/// found by counting (each item's rank among the places), and the items moved there in place
/// by swaps. It costs one pass over the places and one over the items, less than a comparison
/// sort of the fused stage's list (despawns keep moving rows out of order, so the list is
/// seldom sorted already; docs/performance.md, "Living monsters only, in lanes"). `buffers` are kept
/// between calls.
pub(crate) fn in_place_order<T>(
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
    crate::base::order::move_to(items, dest);
}

/// One held group: its key, its network's layout and its rows.
#[derive(Default)]
pub(crate) struct Held {
    /// The group's teams (their places in [`GroupOrder`]) with the bits of their living slots.
    pub(crate) key: Vec<(u32, u8)>,
    /// Rows before the node values: the network's inputs.
    pub(crate) n_inputs: usize,
    /// Lanes of whole teams, four a team (else the living monsters, one a lane).
    pub(crate) whole: bool,
    pub(crate) rows: GroupScratch,
}

/// How a group of the step gets its rows ([`HeldGroups`]). Held rows are boxed, so a plan
/// moves a pointer, not the rows' bookkeeping.
pub(crate) enum Plan {
    /// The stage's one scratch: node values put in from the teams and taken back out.
    Scratch,
    /// The rows the same group had the step before, node values and all.
    Held(Box<Held>),
    /// New held rows: node values put in from the teams, then kept.
    New(Box<Held>),
}

impl Held {
    /// Team `t` of the group's node values (rows `n_inputs..`) into `state`.
    pub(crate) fn write_team(&mut self, t: usize, state: &mut [[f32; LANES]]) {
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
    pub(crate) fn written_back(
        mut self: Box<Self>,
        list: &mut [GroupedTeam<'_>],
        at: &mut usize,
    ) -> Box<Self> {
        for t in 0..self.key.len() {
            let place = self.key[t].0;
            while *at < list.len() && list[*at].place < place {
                *at += 1;
            }
            if *at < list.len() && list[*at].place == place {
                self.write_team(t, lane_state(list[*at].brain));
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
pub(crate) const KEEP_LIVING: usize = 28;

/// The living slots of a row, one bit each.
#[inline(always)]
pub(crate) fn living_bits(row: &EpisodeRow) -> u8 {
    (0..4).fold(0, |b, s| b | u8::from(row.monsters[s].alive) << s)
}

/// The buffers of [`GroupThinker`] that borrow nothing: kept from step to step in the system,
/// not made (and cleared) again each step.
pub struct ThinkBuffers {
    // A group's living monsters, as (team in the group, slot), with room for the slots of the
    // last team written past them.
    pub(crate) lane_at: [(usize, usize); crate::fast::wide::WIDE + 3],
    pub(crate) choices: Choices,
    /// The input rows every group is sensed into and activated from.
    pub(crate) inputs: GroupInputs,
}

impl Default for ThinkBuffers {
    fn default() -> Self {
        ThinkBuffers {
            lane_at: [(0usize, 0usize); crate::fast::wide::WIDE + 3],
            choices: Choices::default(),
            inputs: GroupInputs::default(),
        }
    }
}

/// The blocks and buffers of [`sense_think`]'s groups, kept for the whole stage.
pub(crate) struct GroupThinker<'a, 'r, 'b> {
    pub(crate) path: crate::fast::wide::Path,
    pub(crate) nets: &'a Networks,
    // The blocks, of whole teams and of monsters from any teams, filled again for each block
    // in place.
    pub(crate) teams: crate::fast::sense::Block<'a, { crate::fast::sense::BLOCK }>,
    pub(crate) half_teams: crate::fast::sense::Block<'a, { crate::fast::sense::HALF_BLOCK }>,
    pub(crate) quarter_teams: crate::fast::sense::Block<'a, { crate::fast::sense::QUARTER_BLOCK }>,
    pub(crate) slots: crate::fast::sense::Block<'a, { crate::fast::sense::BLOCK }>,
    pub(crate) half_slots: crate::fast::sense::Block<'a, { crate::fast::sense::HALF_BLOCK }>,
    pub(crate) quarter_slots: crate::fast::sense::Block<'a, { crate::fast::sense::QUARTER_BLOCK }>,
    // A group's living monsters as (row, slot), beside `buf.lane_at`.
    pub(crate) row_at: [(&'r EpisodeRow, usize); crate::fast::wide::WIDE + 3],
    pub(crate) buf: &'b mut ThinkBuffers,
}

impl<'a, 'r, 'b> GroupThinker<'a, 'r, 'b> {
    // Inlined, so the blocks are made where they stay, not copied there.
    #[inline(always)]
    pub(crate) fn new(
        cfg: &'a crate::base::config::BattleConfig,
        rays: &'a [glam::Vec2; 5],
        path: crate::fast::wide::Path,
        nets: &'a Networks,
        filler: &'r EpisodeRow,
        buf: &'b mut ThinkBuffers,
    ) -> Self {
        use crate::fast::sense::Block;
        GroupThinker {
            path,
            nets,
            teams: Block::dead(cfg, rays),
            half_teams: Block::dead(cfg, rays),
            quarter_teams: Block::dead(cfg, rays),
            slots: Block::dead(cfg, rays),
            half_slots: Block::dead(cfg, rays),
            quarter_slots: Block::dead(cfg, rays),
            row_at: [(filler, 0usize); crate::fast::wide::WIDE + 3],
            buf,
        }
    }

    /// One group's sense and think in `rows`: its node values put in from its teams if `put`,
    /// taken back out if `take` (else they stay in `rows`, [`HeldGroups`]). Returns the
    /// network's inputs and whether the lanes are whole teams.
    #[inline(always)]
    pub(crate) fn think(
        &mut self,
        rows: &mut GroupScratch,
        group: &mut [GroupedTeam<'r>],
        n_living: usize,
        put: bool,
        take: bool,
    ) -> (usize, bool) {
        use crate::fast::sense::{BLOCK, HALF_BLOCK, QUARTER_BLOCK, battle_block_into_on};
        const TEAMS: usize = BLOCK / 4;
        let (path, nets) = (self.path, self.nets);
        let (net, traced) = (group[0].net, group[0].traced);
        let code = nets.code(net);
        let (n_inputs, n_nodes, _, _) = code.layout();
        // Only the inputs the network reads, unless a trace reports them all: the rule of
        // `InputReads`, for a group's one network. (Carrying each member's row mask here
        // instead is slower: docs/performance.md, "Tried and not kept".)
        let net_reads = nets.reads(net);
        let whole = traced || n_living == LANES * group.len();
        if whole {
            // Whole teams, four lanes each (a trace reports every slot's inputs).
            rows.prepare(group.len(), n_nodes);
            let reads = if traced {
                crate::fast::sense::ALL_INPUTS
            } else {
                net_reads
            };
            for (k, block) in group.chunks_mut(TEAMS).enumerate() {
                let n = block.len();
                let team_rows: [&EpisodeRow; TEAMS] =
                    std::array::from_fn(|g| block[g.min(n - 1)].row);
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
                let states = group.iter_mut().map(|m| &lane_state(m.brain)[n_inputs..]);
                rows.put_teams(n_inputs, states);
            }
            rows.activate_from(path, code, &self.buf.inputs);
            if take {
                let states = group
                    .iter_mut()
                    .map(|m| &mut lane_state(m.brain)[n_inputs..]);
                rows.take_teams(n_inputs, states);
            }
            if rows.choose(code, &mut self.buf.choices) {
                for (g, m) in group.iter_mut().enumerate() {
                    take_choices(m.row, m.brain, &self.buf.choices, LANES * g);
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
                    self.row_at[n] = (m.row, s);
                    n += usize::from(m.row.monsters[s].alive);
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
                let states = lanes.iter().map(|&(g, s)| match &group_ref[g].brain.state {
                    TeamState::Lanes(v) => (&v[n_inputs..], s),
                    TeamState::Slots(_) => unreachable!("only shared-network teams are grouped"),
                });
                rows.put_slots(n_inputs, states);
            }
            rows.activate_from(path, code, &self.buf.inputs);
            if take {
                for (k, &(g, s)) in lanes.iter().enumerate() {
                    rows.take_slot(k, n_inputs, &mut lane_state(group[g].brain)[n_inputs..], s);
                }
            }
            if rows.choose(code, &mut self.buf.choices) {
                for (k, &(g, s)) in lanes.iter().enumerate() {
                    let m = &mut group[g];
                    take_choice(m.row, m.brain, &self.buf.choices, k, s);
                }
                return (n_inputs, whole);
            }
        }
        for m in group.iter_mut() {
            choose_actions(nets, m.row, m.senses, m.brain);
        }
        (n_inputs, whole)
    }
}

/// The fused stage's teams of mixed networks ([`sense_think`]): sensed in blocks into their
/// senses, then slot by slot.
pub(crate) fn sense_mixed(
    cfg: &crate::base::config::BattleConfig,
    rays: &[glam::Vec2; 5],
    path: crate::fast::wide::Path,
    nets: &Networks,
    mixed: &mut [(u64, &EpisodeRow, &mut TeamSenses, &mut TeamBrain)],
) {
    use crate::fast::sense::{BLOCK, Block, battle_block_on, put_lanes};
    const TEAMS: usize = BLOCK / 4;
    if mixed.is_empty() {
        // Most worlds have none: their block is not even cleared.
        return;
    }
    let mut teams = Block::<BLOCK>::dead(cfg, rays);
    let mut out = [[0.0f32; BLOCK]; crate::base::N_INPUTS];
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
