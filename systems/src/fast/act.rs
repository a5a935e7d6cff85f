//! The decide, move and strike stages of sixteen episodes at a time, one vector lane per
//! episode, for a world stepped on one thread.
//!
//! Each stage copies the fields it reads from sixteen rows into a block ([`DecideBlock`],
//! [`MoveBlock`], [`StrikeBlock`]: one array per field, one lane per episode), runs a kernel on
//! the block on the widest vectors the processor has ([`crate::fast::wide`]), and copies the results
//! back (`in_blocks`). The decide and move kernels do the operations of the scalar rules
//! ([`crate::fighter_action`], [`crate::prey_action`], [`crate::move_body`]) lane by lane, each
//! choice computed both ways and selected after, so every lane gets the scalar rule's bits
//! (tested here against the rules, and on whole batches against the reference). The strike
//! kernel is a filter: it finds the episodes where a hit may land, and only those strike by the
//! scalar rule (`strike_rows`; tested never to miss a hit). The untimed step runs the three
//! kernels as one ([`ActBlock`], [`act_block`]), so each episode is copied into lanes once. A
//! world stepped on the pool keeps the rules' scalar form.
//!
//! Why: with the episode's agents in its row, the per-episode stages were scalar code that
//! spent most of its instructions on branches and on one agent at a time: 230 instructions an
//! episode-step for the decision, 345 for the move (callgrind, AVX2 path).
//!
//! Kernels use plain loops, not `array::map` or `array::from_fn`: a closure the compiler leaves
//! out of line is compiled without the kernel's vector features.

use crate::base::components::{Swing, TeamBrain};
use crate::base::config::BattleConfig;
use crate::base::table::EpisodeRow;
use crate::fast::lanes::{self, Lanes, Mask, WideF32, WideMask};
use crate::fast::wide::{NARROW, multiversion};
use crate::rules::contact::strike_row;
use bevy_ecs::prelude::*;
use std::f32::consts::FRAC_PI_2;

/// Episodes in a block: one per lane.
pub const ROWS: usize = NARROW;

/// Plays `items` through `block` sixteen at a time: `put` copies item `l` of a block into lane
/// `l`, `kernel` runs on the filled block, `take` hands each item its lane's results, in order.
/// The items are taken by `for_each`, which a query's iterator runs as one loop over its table
/// (faster than `next` item by item); the kernel and the takes are one closure, called for full
/// blocks and the last one, since written twice they cost more (docs/performance.md, "The act
/// stage in lanes").
#[inline(always)]
pub(crate) fn in_blocks<B, T>(
    block: &mut B,
    items: impl Iterator<Item = T>,
    mut put: impl FnMut(&mut B, usize, &T),
    mut kernel: impl FnMut(&mut B),
    mut take: impl FnMut(&B, usize, T),
) {
    let mut held: [Option<T>; ROWS] = std::array::from_fn(|_| None);
    let mut n = 0;
    let mut flush = |block: &mut B, held: &mut [Option<T>; ROWS], n: usize| {
        kernel(block);
        for (l, slot) in held.iter_mut().take(n).enumerate() {
            take(block, l, slot.take().expect("filled"));
        }
    };
    items.for_each(|item| {
        put(block, n, &item);
        held[n] = Some(item);
        n += 1;
        if n == ROWS {
            flush(block, &mut held, n);
            n = 0;
        }
    });
    if n > 0 {
        flush(block, &mut held, n);
    }
}

/// What the decide stage reads of up to [`ROWS`] episodes, one lane per episode. Lanes past the
/// last episode hold whatever the previous block left, and are not read back.
#[derive(Clone, Copy, Debug)]
pub struct DecideBlock {
    pub ox: [f32; ROWS],
    pub oy: [f32; ROWS],
    pub oh: [f32; ROWS],
    /// Monster `j`'s position in `mx[j]`, `my[j]`; whether it is alive in `alive[j]`.
    pub mx: [[f32; ROWS]; 4],
    pub my: [[f32; ROWS]; 4],
    pub alive: [[u32; ROWS]; 4],
    /// The opponent is a prey (Flight), else a fighter.
    pub prey: [u32; ROWS],
    /// The decision: the opponent's turn and thrust.
    pub turn: [f32; ROWS],
    pub thrust: [f32; ROWS],
}

impl Default for DecideBlock {
    fn default() -> Self {
        DecideBlock {
            ox: [0.0; ROWS],
            oy: [0.0; ROWS],
            oh: [0.0; ROWS],
            mx: [[0.0; ROWS]; 4],
            my: [[0.0; ROWS]; 4],
            alive: [[0; ROWS]; 4],
            prey: [0; ROWS],
            turn: [0.0; ROWS],
            thrust: [0.0; ROWS],
        }
    }
}

impl DecideBlock {
    /// Lane `l` from `row`'s start-of-step state.
    #[inline(always)]
    pub fn put(&mut self, l: usize, row: &EpisodeRow) {
        let o = &row.opponent;
        (self.ox[l], self.oy[l], self.oh[l]) = (o.pos.x, o.pos.y, o.heading);
        self.prey[l] = if o.has_bat { 0 } else { u32::MAX };
        for (j, m) in row.monsters.iter().enumerate() {
            (self.mx[j][l], self.my[j][l]) = (m.pos.x, m.pos.y);
            self.alive[j][l] = if m.alive { u32::MAX } else { 0 };
        }
    }
}

/// Lanes where `m` does not hold.
#[inline(always)]
fn not(m: WideMask<ROWS>) -> WideMask<ROWS> {
    let mut r = m.0;
    for x in &mut r {
        *x = !*x;
    }
    WideMask(r)
}

/// `crate::rules::opponents::nearest_of` in every lane: of the monsters in `candidates` (alive, and in
/// front if asked), the nearest (ties: the lowest slot; a NaN distance never beats the best, and
/// the first candidate is taken whatever its distance). Returns whether there was one and its
/// bearing.
#[inline(always)]
fn nearest(
    candidates: &[WideMask<ROWS>; 4],
    bearing: &[WideF32<ROWS>; 4],
    d2: &[WideF32<ROWS>; 4],
) -> (WideMask<ROWS>, WideF32<ROWS>) {
    let mut found = WideMask::none();
    let mut best_d = WideF32::splat(0.0);
    let mut best_b = WideF32::splat(0.0);
    for j in 0..4 {
        let take = candidates[j].and(not(found).or(d2[j].lt(best_d)));
        best_d = take.select(d2[j], best_d);
        best_b = take.select(bearing[j], best_b);
        found = found.or(candidates[j]);
    }
    (found, best_b)
}

/// The decisions of a block's opponents ([`crate::fighter_action`], [`crate::prey_action`]).
#[inline(always)]
fn decide_lanes(cfg: &BattleConfig, b: &mut DecideBlock) {
    let (ox, oy, oh) = (WideF32(b.ox), WideF32(b.oy), WideF32(b.oh));
    let half = WideF32::splat(FRAC_PI_2);
    let mut bearing = [WideF32::splat(0.0); 4];
    let mut d2 = [WideF32::splat(0.0); 4];
    let mut alive = [WideMask::none(); 4];
    let mut front = [WideMask::none(); 4];
    for j in 0..4 {
        let (mx, my) = (WideF32(b.mx[j]), WideF32(b.my[j]));
        bearing[j] = lanes::bearing(ox, oy, oh, mx, my);
        d2[j] = lanes::dist2(ox, oy, mx, my);
        alive[j] = WideMask(b.alive[j]);
        // "In front": `!(|bearing| >= pi/2)`, so a NaN bearing counts as in front, as in the
        // rule.
        front[j] = alive[j].and(not(bearing[j].abs().ge(half)));
    }
    let (any_found, any_b) = nearest(&alive, &bearing, &d2);
    let (front_found, front_b) = nearest(&front, &bearing, &d2);
    let prey = WideMask(b.prey);
    // A fighter turns to the nearest in front, else the nearest; a prey to the nearest.
    let use_front = not(prey).and(front_found);
    let target_b = use_front.select(front_b, any_b);
    let found = use_front.or(any_found);
    for l in 0..ROWS {
        let turn = if cfg.turn_rate == 0.0 {
            0.0
        } else {
            (target_b.0[l] / cfg.turn_rate).clamp(-1.0, 1.0)
        };
        b.turn[l] = if found.0[l] != 0 { turn } else { 0.0 };
        b.thrust[l] = if prey.0[l] != 0 { -1.0 } else { 1.0 };
    }
}

multiversion! {
    /// `decide_lanes` on `path` (see [`crate::fast::wide`]).
    pub fn decide_block(cfg: &BattleConfig, b: &mut DecideBlock) {
        decide_lanes(cfg, b)
    }
}

/// The decide stage on one thread: every episode's opponent decides, sixteen at a time.
pub(crate) fn decide_rows<'w>(
    cfg: &BattleConfig,
    path: crate::fast::wide::Path,
    rows: impl Iterator<Item = Mut<'w, EpisodeRow>>,
) {
    in_blocks(
        &mut DecideBlock::default(),
        rows,
        |b, l, row| b.put(l, row),
        |b| decide_block(path, cfg, b),
        |b, l, mut row| {
            row.opponent_action = crate::base::components::Action {
                turn: b.turn[l],
                thrust: b.thrust[l],
                mode: 0,
            };
        },
    );
}

/// Agents of an episode in a [`MoveBlock`]: its monsters by slot, then its opponent.
const AGENTS: usize = 5;
const OPPONENT: usize = 4;

/// What the move stage reads and writes of up to [`ROWS`] episodes' agents, one lane per
/// episode. Lanes of dead monsters and past the last episode are computed and not read back.
#[derive(Clone, Copy, Debug)]
pub struct MoveBlock {
    pub x: [[f32; ROWS]; AGENTS],
    pub y: [[f32; ROWS]; AGENTS],
    pub heading: [[f32; ROWS]; AGENTS],
    /// The controller's wish: a monster's from its network, the opponent's from its decision.
    pub turn: [[f32; ROWS]; AGENTS],
    pub thrust: [[f32; ROWS]; AGENTS],
    pub speed: [[f32; ROWS]; AGENTS],
    /// Pushed back this step: the knockback counter was above 0 at the start of the step.
    pub pushed: [[u32; ROWS]; AGENTS],
}

impl MoveBlock {
    /// An empty block for `cfg`: the monsters' speed, the same in every lane and every step,
    /// is filled in here once, not by `put` for each episode (four stores an episode fewer);
    /// the kernels never write it.
    pub fn new(cfg: &BattleConfig) -> Self {
        let mut speed = [[cfg.monster_speed; ROWS]; AGENTS];
        speed[OPPONENT] = [0.0; ROWS];
        MoveBlock {
            x: [[0.0; ROWS]; AGENTS],
            y: [[0.0; ROWS]; AGENTS],
            heading: [[0.0; ROWS]; AGENTS],
            turn: [[0.0; ROWS]; AGENTS],
            thrust: [[0.0; ROWS]; AGENTS],
            speed,
            pushed: [[0; ROWS]; AGENTS],
        }
    }

    /// Lane `l` from `row` and its team's actions, into a block made by [`MoveBlock::new`]
    /// for `cfg`.
    #[inline(always)]
    fn put(&mut self, l: usize, cfg: &BattleConfig, row: &EpisodeRow, brain: &TeamBrain) {
        self.put_but_opponent_wish(l, cfg, row, brain);
        let act = &row.opponent_action;
        (self.turn[OPPONENT][l], self.thrust[OPPONENT][l]) = (act.turn, act.thrust);
    }

    /// [`MoveBlock::put`] but the opponent's turn and thrust, for a kernel that decides them
    /// first ([`act_block`]).
    #[inline(always)]
    fn put_but_opponent_wish(
        &mut self,
        l: usize,
        cfg: &BattleConfig,
        row: &EpisodeRow,
        brain: &TeamBrain,
    ) {
        debug_assert_eq!(self.speed[0][l], cfg.monster_speed, "a block made for cfg");
        for (a, m) in row.monsters.iter().enumerate() {
            (self.x[a][l], self.y[a][l], self.heading[a][l]) = (m.pos.x, m.pos.y, m.heading);
            let act = &brain.actions[a];
            (self.turn[a][l], self.thrust[a][l]) = (act.turn, act.thrust);
            self.pushed[a][l] = if m.knockback > 0 { u32::MAX } else { 0 };
        }
        let o = &row.opponent;
        let a = OPPONENT;
        (self.x[a][l], self.y[a][l], self.heading[a][l]) = (o.pos.x, o.pos.y, o.heading);
        self.speed[a][l] = row.opponent_speed;
        self.pushed[a][l] = if o.knockback > 0 { u32::MAX } else { 0 };
    }

    /// Lane `l`'s moved agents into `row`: the living monsters and the opponent, with their
    /// knockback counters and the fighter's swing ([`crate::rules::motion::steer`] and
    /// [`crate::rules::opponents::advance_swing`] in the rest).
    #[inline(always)]
    fn take(&self, l: usize, cfg: &BattleConfig, row: &mut EpisodeRow) {
        self.take_agents(l, row);
        let o = &mut row.opponent;
        let swing = crate::rules::bat::swing_after_move(cfg, o, o.invulnerable);
        (o.swing_phase, o.sweep) = (swing.phase, swing.sweep);
    }

    /// [`MoveBlock::take`] but the swing.
    #[inline(always)]
    fn take_agents(&self, l: usize, row: &mut EpisodeRow) {
        for (a, m) in row.monsters.iter_mut().enumerate() {
            if !m.alive {
                continue;
            }
            (m.pos.x, m.pos.y, m.heading) = (self.x[a][l], self.y[a][l], self.heading[a][l]);
            m.invulnerable = m.knockback > 0;
            m.knockback = m.knockback.saturating_sub(1);
        }
        let o = &mut row.opponent;
        let a = OPPONENT;
        (o.pos.x, o.pos.y, o.heading) = (self.x[a][l], self.y[a][l], self.heading[a][l]);
        o.invulnerable = o.knockback > 0;
        o.knockback = o.knockback.saturating_sub(1);
    }
}

/// Every agent's move in a block ([`crate::rules::motion::steer`], then the stride along the new
/// heading): pushed agents go backward at the knockback speed keeping their heading; the others
/// turn by their clamped turn and go by their clamped thrust (a non-finite wish counts as 0).
#[inline(always)]
fn move_lanes(cfg: &BattleConfig, b: &mut MoveBlock) {
    let clamped = |v: f32| {
        if v.is_finite() {
            v.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    };
    for a in 0..AGENTS {
        let mut turned = [0.0f32; ROWS];
        let mut length = [0.0f32; ROWS];
        for l in 0..ROWS {
            turned[l] = clamped(b.turn[a][l]).mul_add(cfg.turn_rate, b.heading[a][l]);
            length[l] = clamped(b.thrust[a][l]) * b.speed[a][l];
        }
        let pushed = WideMask(b.pushed[a]);
        let heading = pushed.select(WideF32(b.heading[a]), lanes::wrap(WideF32(turned)));
        b.heading[a] = heading.0;
        let (sin, cos) = crate::base::math::sin_cos_lanes(heading.0);
        for l in 0..ROWS {
            let back = b.pushed[a][l] != 0;
            let len = if back { cfg.knockback_speed } else { length[l] };
            let len = if back { -len } else { len };
            b.x[a][l] = cos[l].mul_add(len, b.x[a][l]);
            b.y[a][l] = sin[l].mul_add(len, b.y[a][l]);
        }
    }
}

multiversion! {
    /// `move_lanes` on `path` (see [`crate::fast::wide`]).
    pub fn move_block(cfg: &BattleConfig, b: &mut MoveBlock) {
        move_lanes(cfg, b)
    }
}

/// The move stage on one thread: every episode's agents move, sixteen episodes at a time.
pub(crate) fn move_rows<'w>(
    cfg: &BattleConfig,
    path: crate::fast::wide::Path,
    rows: impl Iterator<Item = (Mut<'w, EpisodeRow>, &'w TeamBrain)>,
) {
    in_blocks(
        &mut MoveBlock::new(cfg),
        rows,
        |b, l, (row, brain)| b.put(l, cfg, row, brain),
        |b| move_block(path, cfg, b),
        |b, l, (mut row, _)| b.take(l, cfg, &mut row),
    );
}

/// What the strike stage's filter reads of up to [`ROWS`] episodes after the move, one lane
/// per episode (see `strike_rows`).
#[derive(Clone, Copy, Debug)]
pub struct StrikeBlock {
    pub ox: [f32; ROWS],
    pub oy: [f32; ROWS],
    pub oh: [f32; ROWS],
    /// The opponent was knocked back at the start of the step: it deals no contact hit.
    pub opp_pushed: [u32; ROWS],
    /// The bat sweeps this step, from angle `from` to angle `to` (about the heading).
    pub sweeping: [u32; ROWS],
    pub from: [f32; ROWS],
    pub to: [f32; ROWS],
    /// Monster `j`'s position, and whether it can be hit: alive and not knocked back.
    pub mx: [[f32; ROWS]; 4],
    pub my: [[f32; ROWS]; 4],
    pub open: [[u32; ROWS]; 4],
    /// The filter's answer: whether the step may have a bat or contact hit.
    pub maybe: [u32; ROWS],
}

impl Default for StrikeBlock {
    fn default() -> Self {
        StrikeBlock {
            ox: [0.0; ROWS],
            oy: [0.0; ROWS],
            oh: [0.0; ROWS],
            opp_pushed: [0; ROWS],
            sweeping: [0; ROWS],
            from: [0.0; ROWS],
            to: [0.0; ROWS],
            mx: [[0.0; ROWS]; 4],
            my: [[0.0; ROWS]; 4],
            open: [[0; ROWS]; 4],
            maybe: [0; ROWS],
        }
    }
}

impl StrikeBlock {
    /// Lane `l` from `row` as the move stage left it.
    #[inline(always)]
    fn put(&mut self, l: usize, cfg: &BattleConfig, row: &EpisodeRow) {
        let o = &row.opponent;
        (self.ox[l], self.oy[l], self.oh[l]) = (o.pos.x, o.pos.y, o.heading);
        self.opp_pushed[l] = if o.invulnerable { u32::MAX } else { 0 };
        let (sweeping, from, to) = match o.sweep {
            Some((f, t)) => (u32::MAX, cfg.bat_angle(f), cfg.bat_angle(t)),
            None => (0, 0.0, 0.0),
        };
        (self.sweeping[l], self.from[l], self.to[l]) = (sweeping, from, to);
        for (j, m) in row.monsters.iter().enumerate() {
            (self.mx[j][l], self.my[j][l]) = (m.pos.x, m.pos.y);
            self.open[j][l] = if m.alive && !m.invulnerable {
                u32::MAX
            } else {
                0
            };
        }
    }
}

/// The strike filter: lanes where some monster that can be hit is within a contact hit's reach
/// of an opponent in control, or where the bat sweeps and might meet one. It never misses a hit
/// ([`crate::rules::contact::strike_one`] decides them): a contact needs `dist2 < (2 r)^2`, as here;
/// a bat hit needs `d <= r`, or `d <= bat_length + r` and the bearing within the sweep widened
/// by `asin(r / d)`, which is at most `(pi / 2) (r / d)` (asin is convex on [0, 1]); the filter
/// widens by that bound, grown by a margin far above the rounding of either side.
#[inline(always)]
fn strike_filter_lanes(cfg: &BattleConfig, b: &mut StrikeBlock) {
    let (ox, oy, oh) = (WideF32(b.ox), WideF32(b.oy), WideF32(b.oh));
    let r = cfg.radius;
    let contact2 = WideF32::splat((2.0 * r) * (2.0 * r));
    let reach = WideF32::splat(cfg.bat_length + r);
    let (from, to) = (WideF32(b.from), WideF32(b.to));
    let can_contact = not(WideMask(b.opp_pushed));
    let sweeping = WideMask(b.sweeping);
    let mut maybe = WideMask::none();
    for j in 0..4 {
        let (mx, my) = (WideF32(b.mx[j]), WideF32(b.my[j]));
        let open = WideMask(b.open[j]);
        let d2 = lanes::dist2(ox, oy, mx, my);
        maybe = maybe.or(open.and(can_contact).and(d2.lt(contact2)));
        // A bat hit needs the bat to sweep with this monster open to it and in its reach;
        // where no lane has that, the bearing is not worked out (it could change no lane).
        let swept = open.and(sweeping);
        if !swept.any() {
            continue;
        }
        let mut d = d2;
        for x in &mut d.0 {
            *x = x.sqrt();
        }
        let near = swept.and(not(d.gt(reach)));
        if !near.any() {
            continue;
        }
        let close = d.le(WideF32::splat(r));
        let widen = WideF32::splat(r * FRAC_PI_2 * 1.001) / d + WideF32::splat(1e-4);
        let bearing = lanes::bearing(ox, oy, oh, mx, my);
        let within = bearing.ge(from - widen).and(bearing.le(to + widen));
        maybe = maybe.or(near.and(close.or(within)));
    }
    b.maybe = maybe.0;
}

multiversion! {
    /// `strike_filter_lanes` on `path` (see [`crate::fast::wide`]).
    pub fn strike_filter(cfg: &BattleConfig, b: &mut StrikeBlock) {
        strike_filter_lanes(cfg, b)
    }
}

/// The strike stage on one thread, sixteen episodes at a time: the filter
/// ([`strike_filter`]) finds the episodes where a hit may land, and those strike one by one
/// ([`crate::rules::contact::strike_row`]); in the others nothing happens this step but their events
/// are cleared, as the strike would find them.
pub(crate) fn strike_rows<'w>(
    cfg: &BattleConfig,
    path: crate::fast::wide::Path,
    rows: impl Iterator<Item = Mut<'w, EpisodeRow>>,
) {
    in_blocks(
        &mut StrikeBlock::default(),
        rows,
        |b, l, row| b.put(l, cfg, row),
        |b| strike_filter(path, cfg, b),
        |b, l, mut row| {
            if b.maybe[l] != 0 {
                strike_row_fast(path, cfg, &mut row);
            } else {
                row.events = crate::base::components::StepEvents::default();
            }
        },
    );
}

/// Up to [`ROWS`] episodes for the fused stages of a world stepped on one thread (see
/// `world.rs`, `act`): the decide, move and strike filter blocks of the same lanes. Each
/// episode's fields are copied in once ([`ActBlock::put`]); the kernel ([`act_block`]) passes
/// the decisions to the move and the moved agents to the filter in vector registers.
#[derive(Clone, Copy, Debug)]
pub struct ActBlock {
    pub decide: DecideBlock,
    pub moves: MoveBlock,
    pub strike: StrikeBlock,
    /// Each lane's swing as the move advances it, worked out once (`put`) for the filter and
    /// the row.
    pub swing: [Swing; ROWS],
    /// The configuration's bat angles, for the sweep.
    angles: crate::base::config::BatAngles,
}

/// The act stage's block, made once for the world's configuration and kept from one step to
/// the next (lanes past a step's last episode are never read back, as in a step's later
/// blocks), so a step does not clear about 5 KB again.
impl bevy_ecs::world::FromWorld for ActBlock {
    fn from_world(world: &mut bevy_ecs::world::World) -> Self {
        ActBlock::new(&world.resource::<crate::base::resources::Config>().0)
    }
}

impl ActBlock {
    /// An empty block for `cfg` (see [`MoveBlock::new`]).
    pub fn new(cfg: &BattleConfig) -> Self {
        ActBlock {
            decide: DecideBlock::default(),
            moves: MoveBlock::new(cfg),
            strike: StrikeBlock::default(),
            swing: [Swing::default(); ROWS],
            angles: cfg.bat_angles(),
        }
    }

    /// Lane `l` from `row`'s start-of-step state and its team's actions.
    #[inline(always)]
    pub fn put(&mut self, l: usize, cfg: &BattleConfig, row: &EpisodeRow, brain: &TeamBrain) {
        // The kernel decides the opponent's wish before it moves.
        self.moves.put_but_opponent_wish(l, cfg, row, brain);
        let o = &row.opponent;
        self.decide.prey[l] = if o.has_bat { 0 } else { u32::MAX };
        let s = &mut self.strike;
        // The filter's `opp_pushed` and `open` (alive and not knocked back at the start of
        // the step) are worked out in the kernel from `alive` and `pushed`, in whole vectors.
        for (j, m) in row.monsters.iter().enumerate() {
            self.decide.alive[j][l] = if m.alive { u32::MAX } else { 0 };
        }
        // The swing as the move will advance it.
        self.swing[l] = crate::rules::bat::swing_after_move(cfg, o, o.knockback > 0);
        let angles = self.angles;
        (s.sweeping[l], s.from[l], s.to[l]) = match self.swing[l].sweep {
            Some((f, t)) => (u32::MAX, angles.angle(f), angles.angle(t)),
            None => (0, 0.0, 0.0),
        };
    }

    /// Lane `l` back into `row`: the opponent's decision, the moved agents and the swing, then
    /// the strike if the filter let the lane through (else the step's events are cleared), on
    /// `path`.
    #[inline(always)]
    pub fn take(
        &self,
        l: usize,
        path: crate::fast::wide::Path,
        cfg: &BattleConfig,
        row: &mut EpisodeRow,
    ) {
        row.opponent_action = crate::base::components::Action {
            turn: self.decide.turn[l],
            thrust: self.decide.thrust[l],
            mode: 0,
        };
        self.moves.take_agents(l, row);
        let o = &mut row.opponent;
        (o.swing_phase, o.sweep) = (self.swing[l].phase, self.swing[l].sweep);
        if self.strike.maybe[l] != 0 {
            strike_row_fast(path, cfg, row);
        } else {
            row.events = crate::base::components::StepEvents::default();
        }
    }
}

/// Decide, move and the strike filter of a block, lanes handed from one to the next.
#[inline(always)]
fn act_lanes(cfg: &BattleConfig, b: &mut ActBlock) {
    let (d, m, s) = (&mut b.decide, &mut b.moves, &mut b.strike);
    // What `StrikeBlock::put` would take from the row: the opponent knocked back, and each
    // monster open to hits (alive, and not knocked back: `pushed` is a knockback counter above
    // zero).
    s.opp_pushed = m.pushed[OPPONENT];
    for j in 0..4 {
        s.open[j] = WideMask(d.alive[j]).and(not(WideMask(m.pushed[j]))).0;
    }
    (d.ox, d.oy, d.oh) = (m.x[OPPONENT], m.y[OPPONENT], m.heading[OPPONENT]);
    for j in 0..4 {
        (d.mx[j], d.my[j]) = (m.x[j], m.y[j]);
    }
    decide_lanes(cfg, d);
    (m.turn[OPPONENT], m.thrust[OPPONENT]) = (d.turn, d.thrust);
    move_lanes(cfg, m);
    (s.ox, s.oy, s.oh) = (m.x[OPPONENT], m.y[OPPONENT], m.heading[OPPONENT]);
    for j in 0..4 {
        (s.mx[j], s.my[j]) = (m.x[j], m.y[j]);
    }
    strike_filter_lanes(cfg, s);
}

multiversion! {
    /// `act_lanes` on `path` (see [`crate::fast::wide`]).
    pub fn act_block(cfg: &BattleConfig, b: &mut ActBlock) {
        act_lanes(cfg, b)
    }
}

multiversion! {
    /// [`strike_row`] compiled for `path` (with the rules it calls inlined), so that its
    /// `mul_add`s are FMA instructions where the processor has them; the same bits on every
    /// path.
    fn strike_row_on(cfg: &BattleConfig, row: &mut EpisodeRow) {
        strike_row(cfg, row)
    }
}

/// [`strike_row`] on `path`: the one-thread step strikes the episodes its filter lets through
/// with it. Out of line, so the dispatch does not grow the callers' loops.
#[inline(never)]
pub(crate) fn strike_row_fast(
    path: crate::fast::wide::Path,
    cfg: &BattleConfig,
    row: &mut EpisodeRow,
) {
    strike_row_on(path, cfg, row)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::components::{Action, Body, Knockback};
    use crate::base::config::Task;
    use crate::base::table::{MonsterView, OpponentView};
    use crate::fast::wide::available_paths;
    use rand::{Rng, SeedableRng};

    /// A row with agents mostly close together (so "in front", ties and reach vary), sometimes
    /// far or on top of each other, headings sometimes outside (-pi, pi], some knocked back.
    fn random_row(rng: &mut impl Rng) -> EpisodeRow {
        // On a small grid of whole numbers, so equal distances (ties) are common.
        let grid = rng.random_bool(0.3);
        let spread = [3.0, 50.0, 500.0][rng.random_range(0..3)];
        let coord = |rng: &mut dyn rand::RngCore| -> f32 {
            if grid {
                rng.random_range(-3..=3) as f32
            } else if rng.random_bool(0.05) {
                0.0
            } else {
                rng.random_range(-spread..spread)
            }
        };
        let v = |rng: &mut rand_pcg::Pcg64Mcg| glam::Vec2::new(coord(rng), coord(rng));
        let mut rng2 = rand_pcg::Pcg64Mcg::seed_from_u64(rng.random());
        let monsters = std::array::from_fn(|_| MonsterView {
            pos: v(&mut rng2),
            heading: rng2.random_range(-3.3..3.3),
            alive: rng2.random_bool(0.8),
            hp: 50,
            knockback: if rng2.random_bool(0.2) {
                rng2.random_range(1..4)
            } else {
                0
            },
            invulnerable: rng2.random_bool(0.1),
        });
        let fight = rng.random_bool(0.6);
        let opponent = OpponentView {
            pos: v(&mut rng2),
            heading: rng2.random_range(-3.3..3.3),
            hp: 50,
            knockback: if rng2.random_bool(0.2) {
                rng2.random_range(1..4)
            } else {
                0
            },
            invulnerable: false,
            has_bat: fight,
            swing_phase: rng2.random_range(0..4),
            sweep: None,
        };
        let task = if fight { Task::Fight } else { Task::Flight };
        let mut row = EpisodeRow::new(task, monsters, opponent);
        row.opponent_speed = rng.random_range(0.0..4.0);
        row.opponent_action = Action {
            turn: rng.random_range(-1.5..1.5),
            thrust: rng.random_range(-1.5..1.5),
            mode: 0,
        };
        row
    }

    /// Wishes a network may give: in range, beyond it, and not finite.
    fn random_wish(rng: &mut impl Rng) -> f32 {
        match rng.random_range(0..20) {
            0 => f32::NAN,
            1 => f32::INFINITY,
            2 => f32::NEG_INFINITY,
            _ => rng.random_range(-1.5..1.5),
        }
    }

    #[test]
    fn decide_blocks_give_every_opponent_the_bits_of_its_rule_on_every_path() {
        let cfg = BattleConfig::default();
        let still = BattleConfig {
            turn_rate: 0.0,
            ..BattleConfig::default()
        };
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(11);
        let mut checked = 0;
        for case in 0..4_000 {
            let cfg = if case % 40 == 0 { &still } else { &cfg };
            let rows: Vec<EpisodeRow> =
                (0..1 + case % ROWS).map(|_| random_row(&mut rng)).collect();
            for &path in available_paths() {
                let mut b = DecideBlock::default();
                for (l, row) in rows.iter().enumerate() {
                    b.put(l, row);
                }
                decide_block(path, cfg, &mut b);
                for (l, row) in rows.iter().enumerate() {
                    let me = row.opponent.body();
                    let want = if row.opponent.has_bat {
                        crate::fighter_action(cfg, &me, &row.monsters)
                    } else {
                        crate::prey_action(cfg, &me, &row.monsters)
                    };
                    assert_eq!(
                        (b.turn[l].to_bits(), b.thrust[l].to_bits()),
                        (want.turn.to_bits(), want.thrust.to_bits()),
                        "lane {l} on the {} path",
                        path.name()
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 30_000);
    }

    #[test]
    fn move_blocks_give_every_agent_the_bits_of_move_body_on_every_path() {
        let cfg = BattleConfig::default();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(12);
        let mut moved = 0;
        for case in 0..4_000 {
            let rows: Vec<(EpisodeRow, TeamBrain)> = (0..1 + case % ROWS)
                .map(|_| {
                    let row = random_row(&mut rng);
                    let mut brain = test_brain();
                    for a in &mut brain.actions {
                        (a.turn, a.thrust) = (random_wish(&mut rng), random_wish(&mut rng));
                    }
                    (row, brain)
                })
                .collect();
            for &path in available_paths() {
                let mut b = MoveBlock::new(&cfg);
                for (l, (row, brain)) in rows.iter().enumerate() {
                    b.put(l, &cfg, row, brain);
                }
                move_block(path, &cfg, &mut b);
                for (l, (row, brain)) in rows.iter().enumerate() {
                    let mut got = row.clone();
                    b.take(l, &cfg, &mut got);
                    let mut want = row.clone();
                    for (s, m) in want.monsters.iter_mut().enumerate() {
                        if !m.alive {
                            continue;
                        }
                        let (mut body, mut kb) = (m.body(), m.knockback());
                        crate::move_body(
                            &cfg,
                            &mut body,
                            &mut kb,
                            &brain.actions[s],
                            cfg.monster_speed,
                        );
                        (m.pos, m.heading, m.knockback, m.invulnerable) =
                            (body.pos, body.heading, kb.counter, kb.invulnerable);
                        moved += 1;
                    }
                    let o = &mut want.opponent;
                    let (mut body, mut kb): (Body, Knockback) = (o.body(), o.knockback());
                    crate::move_body(
                        &cfg,
                        &mut body,
                        &mut kb,
                        &row.opponent_action,
                        row.opponent_speed,
                    );
                    (o.pos, o.heading, o.knockback, o.invulnerable) =
                        (body.pos, body.heading, kb.counter, kb.invulnerable);
                    if o.has_bat {
                        let mut swing = Swing {
                            phase: o.swing_phase,
                            sweep: o.sweep,
                        };
                        crate::advance_swing(&cfg, &mut swing, kb.invulnerable);
                        (o.swing_phase, o.sweep) = (swing.phase, swing.sweep);
                    }
                    let bits = |r: &EpisodeRow| {
                        let mut v: Vec<u32> = Vec::new();
                        for m in &r.monsters {
                            v.extend([m.pos.x.to_bits(), m.pos.y.to_bits(), m.heading.to_bits()]);
                            v.extend([m.knockback as u32, m.invulnerable as u32]);
                        }
                        let o = &r.opponent;
                        v.extend([o.pos.x.to_bits(), o.pos.y.to_bits(), o.heading.to_bits()]);
                        v.extend([
                            o.knockback as u32,
                            o.invulnerable as u32,
                            o.swing_phase as u32,
                        ]);
                        v.push(
                            o.sweep
                                .map_or(u32::MAX, |(a, b)| (a as u32) << 8 | b as u32),
                        );
                        v
                    };
                    assert_eq!(
                        bits(&got),
                        bits(&want),
                        "lane {l} on the {} path",
                        path.name()
                    );
                }
            }
        }
        assert!(moved > 50_000);
    }

    #[test]
    fn the_strike_filter_never_misses_a_hit_on_every_path() {
        let cfg = BattleConfig::default();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(13);
        let (mut hits, mut passed, mut lanes) = (0, 0, 0);
        for case in 0..6_000 {
            let rows: Vec<EpisodeRow> = (0..1 + case % ROWS)
                .map(|_| {
                    let mut row = random_row(&mut rng);
                    // Close to the opponent, where the bat and contacts reach; swinging.
                    let o = row.opponent.pos;
                    for m in &mut row.monsters {
                        if rng.random_bool(0.7) {
                            let (a, d) = (
                                rng.random_range(-3.3..3.3f32),
                                rng.random_range(0.0..12.0f32),
                            );
                            m.pos = o + glam::Vec2::new(a.cos(), a.sin()) * d;
                        }
                    }
                    row.opponent.invulnerable = rng.random_bool(0.2);
                    if row.opponent.has_bat && rng.random_bool(0.8) {
                        let from = rng.random_range(0..cfg.swing_phases as u8 - 1);
                        row.opponent.sweep = Some((from, from + 1));
                    }
                    row
                })
                .collect();
            for &path in available_paths() {
                let mut b = StrikeBlock::default();
                for (l, row) in rows.iter().enumerate() {
                    b.put(l, &cfg, row);
                }
                strike_filter(path, &cfg, &mut b);
                for (l, row) in rows.iter().enumerate() {
                    let o = &row.opponent;
                    let (mut body, mut hp, mut kb) = (o.body(), crate::Health(o.hp), o.knockback());
                    let mut swing = o.has_bat.then_some(Swing {
                        phase: o.swing_phase,
                        sweep: o.sweep,
                    });
                    let mut r = row.rng.clone();
                    let ev = crate::strike_one(
                        &cfg,
                        row,
                        &mut body,
                        &mut hp,
                        &mut kb,
                        swing.as_mut(),
                        &mut r,
                    );
                    let hit = ev.contact.is_some() || ev.bat_hit.iter().any(|&h| h);
                    assert!(
                        !hit || b.maybe[l] != 0,
                        "lane {l} on the {} path: a hit the filter missed",
                        path.name()
                    );
                    hits += hit as u32;
                    passed += (b.maybe[l] != 0) as u32;
                    lanes += 1;
                }
            }
        }
        // Hits of both kinds were tried, and the filter lets through far from every lane.
        assert!(hits > 5_000, "{hits} hits");
        assert!(passed < lanes * 9 / 10, "{passed} of {lanes} lanes passed");
    }

    fn test_brain() -> TeamBrain {
        use crate::base::components::{ModeUsage, MonsterRng, TeamState};
        TeamBrain {
            nets: [0; 4],
            state: TeamState::Lanes(Vec::new()),
            rngs: std::array::from_fn(|s| MonsterRng::new(0, s)),
            actions: Default::default(),
            mode_usage: ModeUsage::new([1; 4]),
            non_finite_outputs: [0; 4],
        }
    }
}
