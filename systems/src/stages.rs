//! The step's ECS systems, in the order of battle.md ("One step, in order"), and the only place
//! that chooses between a rule ([`crate::rules`]) and its fast form ([`crate::fast`]). Stepped
//! on the pool, a system runs the rules (or their four-lane forms) episode by episode; stepped
//! on one thread, it runs the fast blocks, many episodes at once. Both give the same bits
//! (tested against the reference episode, [`crate::rules::reference`]).
//!
//! The world ([`crate::world`]) schedules them: stage by stage when timed, else fused
//! ([`sense_think`], then [`act`]).

use crate::base::components::{
    EpisodeId, Registered, Team, TeamBrain, TeamSenses, TeamState, Traced,
};
use crate::base::config::BattleConfig;
use crate::base::episode::{EpisodeOutcome, blank_outcome};
use crate::base::resources::{Config, Parallel, each_mut};
use crate::base::table::{EndReason, EpisodeRow};
use crate::base::trace::{Trace, state_frame, step_events};
use crate::fast::arena::{InputReads, Networks};
use crate::fast::group::GroupScratch;
use crate::fast::opponents::{fighter_action_lanes, prey_action_lanes};
use crate::fast::sense::{
    BATTLE_SENSORS, BLOCK, Block, Rays, battle_block_on, blocks_cover, put_lanes, sense_team,
};
use crate::fast::think::*;
use crate::rules::bat::swing_after_move;
use crate::rules::contact::strike_row;
use crate::rules::motion::move_body;
use crate::rules::network::LANES;
use crate::rules::settle::{end_check, objectives, settle_deaths};
use bevy_ecs::prelude::*;

/// What the settle stage leaves of ended episodes: each one's outcome, by episode index, and
/// the counts of a batch run.
#[derive(Resource, Default)]
pub(crate) struct Finished {
    pub(crate) outcomes: Vec<Option<EpisodeOutcome>>,
    pub(crate) running: usize,
    pub(crate) monster_steps: u64,
}

/// The traces being recorded, by episode index.
#[derive(Resource, Default)]
pub(crate) struct Traces {
    pub(crate) traces: Vec<Option<Trace>>,
    /// Traces still being recorded.
    pub(crate) active: usize,
}

// 1. Sense.

/// The sense stage: every declared sensor, for every living monster. (The untimed step of a
/// world on one thread runs it fused with the think stage, [`sense_think`].) Stepped on
/// one thread, the blocks compute only the inputs some team of the block reads
/// ([`InputReads`]); the others are left with any value, and no network reads them. (On the
/// pool every input is computed, team by team: reading less there changes the code the
/// compiler makes for the one-thread blocks and slows them, for a path that only a world
/// stepped on the pool takes.) Stepped on one thread, the
/// Battle sensors run for four teams at a time ([`battle_block_on`], on the widest vectors the
/// processor has), as long as [`BATTLE_SENSORS`] holds just them ([`blocks_cover`]); otherwise,
/// and on the pool, team by team ([`sense_team`]). Both give the same bits (tested).
pub fn sense(
    mut q: Query<(&EpisodeId, &mut TeamSenses, &EpisodeRow), With<Team>>,
    cfg: Res<crate::base::resources::Config>,
    rays: Res<Rays>,
    par: Res<Parallel>,
    vectors: Res<crate::fast::wide::Vectors>,
    reads: Res<InputReads>,
) {
    let cfg = &cfg.0;
    let rays = &rays.0;
    if par.0 {
        each_mut!(q, par, |(_, mut senses, row)| {
            sense_team(cfg, rays, row, &mut senses);
        });
        return;
    }
    if !blocks_cover(&BATTLE_SENSORS) {
        // A sensor the blocks do not compute: team by team, through the declarations.
        for (_, mut senses, row) in q.iter_mut() {
            sense_team(cfg, rays, row, &mut senses);
        }
        return;
    }
    const TEAMS: usize = BLOCK / 4;
    let path = vectors.0;
    let mut out = [[0.0f32; BLOCK]; crate::base::N_INPUTS];
    // Filled again for each block, in place.
    let mut b = Block::<BLOCK>::dead(cfg, rays);
    let mut it = q.iter_mut();
    loop {
        let mut block: [Option<(&EpisodeRow, Mut<TeamSenses>)>; TEAMS] = Default::default();
        let mut n = 0;
        let mut block_reads = 0;
        for slot in &mut block {
            let Some((ep, senses, row)) = it.next() else {
                break;
            };
            *slot = Some((row, senses));
            block_reads |= reads.row(ep.0);
            n += 1;
        }
        if n == 0 {
            break;
        }
        let team_rows: [&EpisodeRow; TEAMS] =
            std::array::from_fn(|g| block[g.min(n - 1)].as_ref().expect("filled").0);
        b.refill_teams(&team_rows[..n], block_reads);
        battle_block_on(path, &b, &mut out);
        for (g, entry) in block.iter_mut().take(n).enumerate() {
            put_lanes(&out, g, &mut entry.as_mut().expect("filled").1);
        }
    }
}

// 2. Think.

/// The think stage: every team with a monster alive. (The untimed step of a world on one thread
/// runs it fused with the sense stage, [`sense_think`].) Stepped on one thread, teams whose four
/// slots share a network are activated [`THINK_GROUP`] at a time with others of the same
/// network ([`NetCode::activate_group`]); each team's values are those of [`think_team`], bit
/// for bit, whatever its group (tested), so the grouping is only a matter of speed.
pub fn think(
    mut q: Query<(&TeamSenses, &mut TeamBrain, &EpisodeRow), With<Team>>,
    nets: Res<Networks>,
    par: Res<Parallel>,
    vectors: Res<crate::fast::wide::Vectors>,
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

/// The sense and think stages fused, group by group, for a world stepped on one thread whose
/// sensors the blocks compute ([`crate::fast::sense::blocks_cover`]); the fused step runs it in
/// place of [`crate::fast::sense::sense`] and [`think`], and the timed stages run those two (the
/// same bits, tested). Sense reads only the start-of-step table, which think does not change,
/// so sensing one group after another has thought changes nothing.
///
/// Why fused: a group of up to [`THINK_GROUP`] teams of one network is sensed four teams at a
/// time ([`crate::fast::sense::battle_block_on`]) straight into the group's rows and activated at
/// once, while those rows are still in the core's first-level cache. Stage by stage, the
/// whole world's senses (608 bytes a team) are written in one pass and read back in the next,
/// from the second-level cache. Teams of mixed networks are sensed in blocks into their
/// [`TeamSenses`] and think slot by slot; traced teams also get their [`TeamSenses`] (the
/// trace reports them).
///
/// The living only: a group with dead monsters holds the running teams of one network with
/// up to 64 living monsters among them, sensed sixteen a block whatever their teams
/// ([`crate::fast::sense::Block::reading_slots`]) and activated one a lane (its node values copied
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
    cfg: Res<crate::base::resources::Config>,
    rays: Res<crate::fast::sense::Rays>,
    vectors: Res<crate::fast::wide::Vectors>,
    nets: Res<Networks>,
    order: Res<GroupOrder>,
    input_reads: Res<crate::fast::arena::InputReads>,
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
    let mut list: Vec<GroupedTeam<'_>> = recycle(std::mem::take(&mut held.list));
    list.reserve(order.order.len());
    let mut mixed: Vec<(u64, &EpisodeRow, &mut TeamSenses, &mut TeamBrain)> = Vec::new();
    for (ep, senses, brain, row) in q.iter_mut() {
        let senses = senses.into_inner();
        let brain = brain.into_inner();
        match order.place[ep.0 as usize] {
            u32::MAX => mixed.push((input_reads.row(ep.0), row, senses, brain)),
            at => {
                let (net, _, traced) = order.order[at as usize];
                list.push(GroupedTeam {
                    net,
                    row,
                    traced,
                    senses,
                    brain,
                    place: at,
                });
            }
        }
    }
    // In group order (the table's order but where despawns moved rows).
    in_place_order(
        &mut list,
        |m| m.place,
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
    let living = |m: &GroupedTeam<'_>| m.row.monsters.iter().filter(|m| m.alive).count();
    ranges.clear();
    let mut i = 0;
    let mut old = 0;
    while i < list.len() {
        let (net, traced) = (list[i].net, list[i].traced);
        // A group held the step before that started here ends where it ended, as long as it
        // keeps at least KEEP_LIVING living monsters: groups then stay the same when a death
        // elsewhere leaves room for one more team.
        while old < held.len() && held[old].key[0].0 < list[i].place {
            old += 1;
        }
        let end = (old < held.len() && held[old].key[0].0 == list[i].place)
            .then(|| held[old].key[held[old].key.len() - 1].0);
        let mut j = i + 1;
        let mut n_living = living(&list[i]);
        if let Some(end) = end {
            while j < list.len()
                && list[j].net == net
                && list[j].traced == traced
                && list[j].place <= end
            {
                n_living += living(&list[j]);
                j += 1;
            }
            if n_living >= KEEP_LIVING {
                ranges.push((i, j, n_living));
                i = j;
                continue;
            }
        }
        while j < list.len() && list[j].net == net && list[j].traced == traced {
            let more = living(&list[j]);
            if (traced && j - i == THINK_GROUP) || n_living + more > crate::fast::wide::WIDE {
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
        let (net, traced) = (list[i].net, list[i].traced);
        if traced || !nets.code(net).group_chooses() {
            plans.push(Plan::Scratch);
            continue;
        }
        key.clear();
        key.extend(list[i..j].iter().map(|m| (m.place, living_bits(m.row))));
        let first = list[i].place;
        while let Some(h) = last.next_if(|h| h.key[0].0 < first) {
            spare.push(h.written_back(&mut list, &mut at));
        }
        let mut same = None;
        if let Some(h) = last.next_if(|h| h.key[0].0 == first) {
            let respawn = list[i..j].iter().any(|m| m.row.events.respawn);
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
        reset_on_respawn(m.row, m.brain);
    }
    for m in mixed.iter_mut() {
        reset_on_respawn(m.1, m.3);
    }
    let Some(filler) = list.first().map(|m| m.row) else {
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

/// The sensors registered beyond the Battle 38 ([`crate::fast::sense::register_sensor`]), as
/// the world was built with them.
#[derive(Resource, Default)]
pub(crate) struct ExtraSensors(pub(crate) Vec<&'static crate::fast::sense::ExtraSensor>);

/// The sense and think stages of a world whose networks have more inputs than the Battle 38:
/// team by team, the Battle sensors by [`sense_team`], then each registered sensor once per
/// living monster, then the team's activation from all its inputs. This per-team path is
/// slower than the fused groups of [`sense_think`] (`docs/extending.md` has the measurement),
/// and only worlds of such networks take it, so Fight and Flight with the Battle sensors keep
/// theirs. The trace reports the Battle 38 inputs.
pub(crate) fn sense_think_extra(
    mut q: Query<(&mut TeamSenses, &mut TeamBrain, &EpisodeRow), With<Team>>,
    cfg: Res<Config>,
    rays: Res<Rays>,
    nets: Res<Networks>,
    extra: Res<ExtraSensors>,
    vectors: Res<crate::fast::wide::Vectors>,
) {
    use crate::fast::sense::{SenseContext, extra_inputs};
    use crate::rules::network::Lane;
    let (cfg, rays, extra, path) = (&cfg.0, &rays.0, &extra.0, vectors.0);
    let n = crate::base::N_INPUTS + extra.iter().map(|s| s.width).sum::<usize>();
    let mut lanes = vec![[0.0f32; LANES]; n];
    let mut one = vec![0.0f32; n];
    for (mut senses, mut brain, row) in q.iter_mut() {
        sense_team(cfg, rays, row, &mut senses);
        let brain = &mut *brain;
        reset_on_respawn(row, brain);
        let alive = |slot: &usize| row.monsters[*slot].alive;
        for slot in (0..4).filter(alive) {
            let me = row.monsters[slot].body();
            let ctx = SenseContext {
                cfg,
                rays,
                row,
                slot,
                me: &me,
            };
            extra_inputs(extra, &ctx, &senses, &mut one);
            for (lane, v) in lanes.iter_mut().zip(&one) {
                lane[slot] = *v;
            }
        }
        let task_index = row.task.index();
        let TeamBrain {
            nets: slots,
            state,
            rngs,
            actions,
            mode_usage,
            non_finite_outputs,
        } = brain;
        match state {
            TeamState::Lanes(s) => {
                let k = nets.nets[slots[0] as usize].n_inputs();
                let net = nets.code(slots[0]);
                crate::fast::wide::activate_team_on(path, net, s, &lanes[..k]);
                for slot in (0..4).filter(alive) {
                    let (a, bad) =
                        crate::fast::think::act(net, Lane(s, slot), task_index, &mut rngs[slot].0);
                    chosen(row, slot, a, bad, actions, mode_usage, non_finite_outputs);
                }
            }
            TeamState::Slots(s) => {
                for slot in (0..4).filter(alive) {
                    let k = nets.nets[slots[slot] as usize].n_inputs();
                    let inputs: Vec<f32> = lanes[..k].iter().map(|l| l[slot]).collect();
                    let net = nets.code(slots[slot]);
                    let rng = &mut rngs[slot].0;
                    let (a, bad) = think_one(net, &mut s[slot], &inputs, task_index, rng);
                    chosen(row, slot, a, bad, actions, mode_usage, non_finite_outputs);
                }
            }
        }
    }
}

/// 1 and 2 for traced episodes: the frame of the step opens with what each monster sensed and chose.
/// Opens this step's trace frame: the start-of-step state and what each monster sensed and chose.
pub(crate) fn trace_inputs(
    teams: Query<(&EpisodeId, &TeamSenses, &TeamBrain, &EpisodeRow), With<Traced>>,
    nets: Res<Networks>,
    mut traces: ResMut<Traces>,
) {
    if traces.active == 0 {
        return;
    }
    for (ep, senses, brain, row) in &teams {
        let Some(tr) = traces.traces[ep.0 as usize].as_mut() else {
            continue;
        };
        let mut f = state_frame(row);
        for slot in (0..4).filter(|&s| row.monsters[s].alive) {
            let m = &mut f.monsters[slot];
            let net = &nets.nets[brain.nets[slot] as usize];
            m.inputs = Some(senses.slot(slot).to_vec());
            m.outputs = Some(brain.reported_outputs(net, slot));
            m.mode = Some(brain.actions[slot].mode);
        }
        tr.frames.push(f);
    }
}

// 3. Decide.

/// The decide stage: every opponent's action from its episode's start-of-step state, a
/// fighter's ([`fighter_action`]: the opponent holds a bat) or a prey's ([`prey_action`]). On one
/// thread, sixteen episodes at a time ([`crate::fast::act::decide_block`]); on the pool, episode by
/// episode.
pub fn decide(
    mut q: Query<&mut EpisodeRow, Without<Registered>>,
    cfg: Res<crate::base::resources::Config>,
    par: Res<Parallel>,
    vectors: Res<crate::fast::wide::Vectors>,
) {
    let cfg = &cfg.0;
    if !par.0 {
        crate::fast::act::decide_rows(cfg, vectors.0, q.iter_mut());
        return;
    }
    each_mut!(q, par, |mut row| {
        let row = &mut *row;
        let me = row.opponent.body();
        row.opponent_action = if row.opponent.has_bat {
            fighter_action_lanes(cfg, &me, &row.monsters)
        } else {
            prey_action_lanes(cfg, &me, &row.monsters)
        };
    });
}

// 4. Move.

/// The move stage: every living monster moves by the action its team's think stage chose for
/// its slot, the opponent by the action its decide stage wrote ([`move_body`]), and the
/// fighter's swing advances ([`crate::rules::opponents::advance_swing`]). Stepped on one thread,
/// sixteen episodes at a time in vector lanes ([`crate::fast::act::move_block`]); on the pool, agent
/// by agent.
pub fn move_agents(
    mut q: Query<(&mut EpisodeRow, &TeamBrain), Without<Registered>>,
    cfg: Res<crate::base::resources::Config>,
    par: Res<Parallel>,
    vectors: Res<crate::fast::wide::Vectors>,
) {
    let cfg = &cfg.0;
    if par.0 {
        each_mut!(q, par, |(mut row, brain)| {
            let row = &mut *row;
            for (m, action) in row.monsters.iter_mut().zip(&brain.actions) {
                if m.alive {
                    let (mut body, mut kb) = (m.body(), m.knockback());
                    move_body(cfg, &mut body, &mut kb, action, cfg.monster_speed);
                    (m.pos, m.heading) = (body.pos, body.heading);
                    (m.knockback, m.invulnerable) = (kb.counter, kb.invulnerable);
                }
            }
            let o = &mut row.opponent;
            let (mut body, mut kb) = (o.body(), o.knockback());
            move_body(
                cfg,
                &mut body,
                &mut kb,
                &row.opponent_action,
                row.opponent_speed,
            );
            (o.pos, o.heading) = (body.pos, body.heading);
            (o.knockback, o.invulnerable) = (kb.counter, kb.invulnerable);
            let swing = swing_after_move(cfg, o, kb.invulnerable);
            (o.swing_phase, o.sweep) = (swing.phase, swing.sweep);
        });
        return;
    }
    crate::fast::act::move_rows(cfg, vectors.0, q.iter_mut());
}

// 5-7. Bat, contact, respawn.

/// The strike stage, for every running episode: the opponent's side ([`strike_one`]), whose
/// events become the step's, then the monsters' side ([`take_hit_one`]) for each living monster
/// that the bat hit or that the respawn sends back to its slot. Both read the row as the move
/// stage left it, so the hits face the opponent where it moved to.
pub fn strike(
    mut q: Query<&mut EpisodeRow, Without<Registered>>,
    cfg: Res<crate::base::resources::Config>,
    par: Res<Parallel>,
    vectors: Res<crate::fast::wide::Vectors>,
) {
    let cfg = &cfg.0;
    if !par.0 {
        crate::fast::act::strike_rows(cfg, vectors.0, q.iter_mut());
        return;
    }
    each_mut!(q, par, |mut row| strike_row(cfg, &mut row));
}

// 7-9. Deaths, end checks, flags for the next step.

/// Deaths, damage accounting, end checks, traces; leaves each row holding the next step's start
/// state. Ended episodes give their results and are despawned, so they stop costing time.
pub(crate) fn settle(mut rows: SettleRows<Without<Registered>>) {
    rows.settle(end_check);
}

/// [`settle`] for the episodes of registered tasks ([`crate::base::task::TaskDef`]), after their
/// task's systems: the same deaths, damage accounting, traces and outcomes, with the task's own
/// end condition.
pub(crate) fn settle_registered(mut rows: SettleRows<With<Registered>>) {
    rows.settle(|cfg: &BattleConfig, row: &mut EpisodeRow| {
        let crate::base::config::Task::Registered(t) = row.task else {
            unreachable!("only registered tasks' episodes carry `Registered`")
        };
        crate::base::task::def(t).end_check(cfg, row)
    });
}

/// What a settle stage reads and writes: the episodes its filter `F` picks, and where ended
/// episodes go.
#[derive(bevy_ecs::system::SystemParam)]
pub(crate) struct SettleRows<'w, 's, F: bevy_ecs::query::QueryFilter + 'static> {
    commands: Commands<'w, 's>,
    q: Query<
        'w,
        's,
        (
            Entity,
            &'static EpisodeId,
            &'static mut EpisodeRow,
            &'static TeamBrain,
        ),
        F,
    >,
    finished: ResMut<'w, Finished>,
    traces: ResMut<'w, Traces>,
    cfg: Res<'w, Config>,
}

impl<F: bevy_ecs::query::QueryFilter + 'static> SettleRows<'_, '_, F> {
    /// Settles every row ([`settle_row_with`]) with the end condition `end`. Generic, so the
    /// built-in settle is compiled with [`end_check`] inlined.
    #[inline(always)]
    fn settle(&mut self, end: impl Fn(&BattleConfig, &mut EpisodeRow) -> Option<EndReason>) {
        let cfg = &self.cfg.0;
        let mut ended = Ended {
            commands: &mut self.commands,
            finished: &mut self.finished,
            traces: &mut self.traces,
        };
        let mut monster_steps = 0u64;
        for (e, ep, mut row, team) in self.q.iter_mut() {
            monster_steps +=
                settle_row_with(cfg, e, ep.0 as usize, &mut row, team, &mut ended, &end);
        }
        ended.finished.monster_steps += monster_steps;
    }
}

/// Where [`settle_row`] leaves what ended: the despawns, the outcomes, the traces.
struct Ended<'a, 'w, 's> {
    commands: &'a mut Commands<'w, 's>,
    finished: &'a mut Finished,
    traces: &'a mut Traces,
}

/// [`settle`] for the episode in row `i`, entity `e`; returns its monster-steps of this step
/// (its monsters alive at the start of the settle). Inlined into its two callers, the settle
/// stage and the fused act stage (a call a row is a cost of its own).
#[inline(always)]
fn settle_row(
    cfg: &BattleConfig,
    e: Entity,
    i: usize,
    row: &mut EpisodeRow,
    team: &TeamBrain,
    ended: &mut Ended,
) -> u64 {
    settle_row_with(cfg, e, i, row, team, ended, end_check)
}

/// [`settle_row`] with the end condition `end` (the built-in tasks' [`end_check`], or a
/// registered task's). Generic, so the built-in settle is compiled with `end_check` inlined.
#[inline(always)]
fn settle_row_with(
    cfg: &BattleConfig,
    e: Entity,
    i: usize,
    row: &mut EpisodeRow,
    team: &TeamBrain,
    ended: &mut Ended,
    end: impl FnOnce(&BattleConfig, &mut EpisodeRow) -> Option<EndReason>,
) -> u64 {
    let finished = &mut *ended.finished;
    let monster_steps = settle_deaths(cfg, row, |s, row| {
        let out = finished.outcomes[i].get_or_insert_with(|| blank_outcome(row.task));
        take_record(out, s, row.damage_taken[s], team);
    });
    row.end = end(cfg, row);
    row.running = row.end.is_none();
    let traces = &mut *ended.traces;
    // Most batches trace nothing: the traces are not looked at then.
    if traces.active > 0
        && let Some(tr) = traces.traces[i].as_mut()
    {
        let frame = tr.frames.last_mut().expect("trace frame of this step");
        frame.events = step_events(&row.events);
        if !row.running {
            tr.frames.push(state_frame(row));
        }
    }
    let Some(end) = row.end else {
        return monster_steps;
    };
    finished.running -= 1;
    let out = finished.outcomes[i].get_or_insert_with(|| blank_outcome(row.task));
    for s in 0..4 {
        if row.monsters[s].alive {
            take_record(out, s, row.damage_taken[s], team);
        }
        out.time_alive[s] = row.death_step[s].unwrap_or(cfg.steps);
    }
    ended.commands.entity(e).despawn();
    out.steps_run = row.steps_run;
    out.end = end;
    out.damage_dealt = row.damage_dealt;
    out.objectives = objectives(row.task, out);
    if let Some(mut tr) = traces.traces[i].take() {
        tr.steps_run = out.steps_run;
        tr.end = end.name().to_string();
        for (spec, v) in row.task.objectives(cfg).iter().zip(&out.objectives) {
            tr.objectives
                .insert(spec.name.clone(), serde_json::json!(*v));
        }
        out.trace = Some(tr);
        traces.active -= 1;
    }
    monster_steps
}

fn take_record(out: &mut EpisodeOutcome, slot: usize, damage_taken: i32, team: &TeamBrain) {
    out.damage_taken[slot] = damage_taken;
    out.mode_usage[slot] = team.mode_usage.slot(slot).to_vec();
    out.non_finite_outputs += team.non_finite_outputs[slot];
}

// 3-9 fused.

/// The stages from decide to settle in one pass, for a world stepped on one thread: sixteen
/// episodes at a time are copied into one block ([`crate::fast::act::ActBlock`]), decide, move and
/// pass the strike filter in vector lanes, and are copied back; then each strikes if a hit may
/// land, and is settled. The same operations on each episode, in the same order, as the stages
/// one by one, and episodes are independent, so the same bits (tested); each episode's fields
/// are copied into lanes once instead of three times.
pub(crate) fn act(
    mut commands: Commands,
    mut q: Query<(Entity, &EpisodeId, &mut EpisodeRow, &TeamBrain), Without<Registered>>,
    mut finished: ResMut<Finished>,
    mut traces: ResMut<Traces>,
    cfg: Res<Config>,
    vectors: Res<crate::fast::wide::Vectors>,
    mut block: Local<crate::fast::act::ActBlock>,
) {
    use crate::fast::act::{act_block, in_blocks};
    let cfg = &cfg.0;
    let path = vectors.0;
    let mut ended = Ended {
        commands: &mut commands,
        finished: &mut finished,
        traces: &mut traces,
    };
    let mut monster_steps = 0u64;
    in_blocks(
        &mut *block,
        q.iter_mut(),
        |b, l, (_, _, row, team)| b.put(l, cfg, row, team),
        |b| act_block(path, cfg, b),
        |b, l, (e, ep, mut row, team)| {
            b.take(l, path, cfg, &mut row);
            monster_steps += settle_row(cfg, e, ep.0 as usize, &mut row, team, &mut ended);
        },
    );
    ended.finished.monster_steps += monster_steps;
}
