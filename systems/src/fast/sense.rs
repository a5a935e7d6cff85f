//! The sensors' fast forms, and the declarations that tie each sensor's rule
//! ([`crate::rules::sensors`]) to them. A sensor may have a team version (four lanes), and the
//! four Battle sensors have block versions that serve both: [`Block`] puts the monsters of four
//! teams in sixteen lanes, and the sense stage runs the four sensors for a block at once, on the
//! widest vectors the processor has. Every form gives the rule's bits (tested here). A sensor
//! beyond the Battle 38 is an [`ExtraSensor`] registered from outside the crate
//! ([`register_sensor`]): it takes the inputs after the 38, and worlds of networks that have
//! them sense per monster (`docs/extending.md`).

use crate::base::N_INPUTS;
use crate::base::components::{Body, TeamSenses};
use crate::base::config::BattleConfig;
use crate::base::table::EpisodeRow;
use crate::fast::lanes::{self, Lanes, Mask, TeamF32, WideF32, WideMask};
use crate::rules::sensors::{flag_inputs, opponent_inputs, ray_inputs, teammate_inputs};
use bevy_ecs::prelude::*;
use glam::Vec2;
use std::f32::consts::{FRAC_PI_2, PI};
use std::ops::Range;

/// What a sensor sees: the task configuration, the episode's row, the monster.
pub struct SenseContext<'a> {
    pub cfg: &'a BattleConfig,
    pub rays: &'a [Vec2; 5],
    pub row: &'a EpisodeRow,
    pub slot: usize,
    pub me: &'a Body,
}

/// What a team's sensor sees: the task configuration, the episode's row, and the four
/// monsters' start-of-step bodies, one lane per slot.
pub struct TeamContext<'a> {
    pub cfg: &'a BattleConfig,
    pub rays: &'a [Vec2; 5],
    pub row: &'a EpisodeRow,
    pub x: TeamF32,
    pub y: TeamF32,
    pub heading: TeamF32,
}

/// A sensor: its name, the input indices it writes, and the function that writes them for one
/// monster. `lanes`, if given, writes the same indices for all four slots of a team at once
/// (lane per slot, see [`crate::fast::lanes`]); for every living monster it must give exactly the
/// bits of `sense` (tested), and the lanes of dead monsters are ignored. Without it the sense
/// stage calls `sense` once per living monster.
pub struct SensorDecl {
    pub name: &'static str,
    pub ranges: &'static [Range<usize>],
    pub sense: fn(&SenseContext, &mut [f32]),
    pub lanes: Option<fn(&TeamContext, &mut [[f32; 4]; N_INPUTS])>,
}

/// The Battle sensors in order; together they write every index 0..38 exactly once.
#[allow(clippy::single_range_in_vec_init)] // a sensor's slice is a list of ranges; some have one
pub const BATTLE_SENSORS: [SensorDecl; 4] = [
    SensorDecl {
        name: "opponent",
        ranges: &[0..3, 7..11],
        sense: |c, out| opponent_inputs(c.cfg, c.row, c.me, out),
        lanes: Some(opponent_lanes),
    },
    SensorDecl {
        name: "flags",
        ranges: &[3..7, 19..23],
        sense: |c, out| flag_inputs(c.row, c.slot, out),
        lanes: Some(flag_lanes),
    },
    SensorDecl {
        name: "teammates",
        ranges: &[11..19],
        sense: |c, out| teammate_inputs(c.row, c.slot, c.me, out),
        lanes: Some(teammate_lanes),
    },
    SensorDecl {
        name: "rays",
        ranges: &[23..38],
        sense: |c, out| ray_inputs(c.cfg, c.rays, c.row, c.slot, c.me, out),
        lanes: Some(ray_lanes),
    },
];

/// A sensor beyond the Battle 38: its name, how many inputs it writes, and the function that
/// writes them for one monster (`out` holds exactly `width` values). Registered sensors
/// ([`register_sensor`]) take the inputs after the 38, in the order they were registered, so
/// the input count of the networks is [`n_inputs`]: 38 plus their widths.
///
/// They run by the per-monster path: a world whose networks have more than 38 inputs senses
/// each team with [`sense_team`] and then calls each registered sensor once per living monster,
/// and activates each team on its own, without the fused blocks and groups of the Battle
/// sensors (`docs/extending.md` has its measured cost). Worlds of 38-input networks are not
/// affected.
pub struct ExtraSensor {
    pub name: &'static str,
    pub width: usize,
    pub sense: fn(&SenseContext, &mut [f32]),
}

/// The registered sensors, in input order.
static EXTRA_SENSORS: std::sync::RwLock<Vec<&'static ExtraSensor>> =
    std::sync::RwLock::new(Vec::new());

/// Registers a sensor (once per process, before networks are made for it) and returns the
/// inputs it writes. Registering a sensor of the same name again returns the same inputs.
///
/// # Panics
/// If its name is a Battle sensor's or it writes no input: mistakes in the program, not in its
/// input.
pub fn register_sensor(sensor: &'static ExtraSensor) -> Range<usize> {
    assert!(
        BATTLE_SENSORS.iter().all(|d| d.name != sensor.name),
        "`{}` is a Battle sensor's name",
        sensor.name
    );
    assert!(sensor.width > 0, "sensor `{}` writes no input", sensor.name);
    let mut all = EXTRA_SENSORS.write().unwrap_or_else(|e| e.into_inner());
    let mut at = N_INPUTS;
    for s in all.iter() {
        if s.name == sensor.name {
            return at..at + s.width;
        }
        at += s.width;
    }
    all.push(sensor);
    at..at + sensor.width
}

/// The registered sensors, in input order.
pub fn extra_sensors() -> Vec<&'static ExtraSensor> {
    EXTRA_SENSORS
        .read()
        .unwrap_or_else(|e| e.into_inner())
        .clone()
}

/// Inputs of a network sensing every declared sensor: the Battle 38 and every registered one.
pub fn n_inputs() -> usize {
    N_INPUTS + extra_sensors().iter().map(|s| s.width).sum::<usize>()
}

/// Every input of one monster: the Battle 38 from its team's senses, then the registered
/// sensors' (`extra`), into `out` (at least [`n_inputs`] long).
pub fn extra_inputs(
    extra: &[&'static ExtraSensor],
    ctx: &SenseContext,
    senses: &TeamSenses,
    out: &mut [f32],
) {
    for (o, lane) in out.iter_mut().zip(&senses.0) {
        *o = lane[ctx.slot];
    }
    let mut at = N_INPUTS;
    for s in extra {
        (s.sense)(ctx, &mut out[at..at + s.width]);
        at += s.width;
    }
}

/// Defines, for each `name => block`, `name(path, b, out)`: the sensor's block of one team
/// compiled for the vector paths (so its `mul_add`s are FMA instructions where the processor
/// has them; the same bits on every path).
macro_rules! team_block_on {
    ($($name:ident => $block:ident),* $(,)?) => {$(
        crate::fast::wide::multiversion! {
            fn $name(b: &Block<4>, out: &mut [[f32; 4]; N_INPUTS]) {
                $block(b, out)
            }
        }
    )*};
}
team_block_on!(
    opponent_team_on => opponent_block,
    teammate_team_on => teammate_block,
    flag_team_on => flag_block,
    ray_team_on => ray_block,
);

/// [`opponent_inputs`] for the four slots of a team.
pub fn opponent_lanes(c: &TeamContext, out: &mut [[f32; 4]; N_INPUTS]) {
    opponent_team_on(
        crate::fast::wide::path(),
        &Block::new(c.cfg, c.rays, &[c.row]),
        out,
    )
}

/// [`teammate_inputs`] for the four slots of a team.
pub fn teammate_lanes(c: &TeamContext, out: &mut [[f32; 4]; N_INPUTS]) {
    teammate_team_on(
        crate::fast::wide::path(),
        &Block::new(c.cfg, c.rays, &[c.row]),
        out,
    )
}

/// [`flag_inputs`] for the four slots of a team.
pub fn flag_lanes(c: &TeamContext, out: &mut [[f32; 4]; N_INPUTS]) {
    flag_team_on(
        crate::fast::wide::path(),
        &Block::new(c.cfg, c.rays, &[c.row]),
        out,
    )
}

/// [`ray_inputs`] for the four slots of a team. Lanes whose monster is dead are skipped like
/// lanes with nothing in reach.
pub fn ray_lanes(c: &TeamContext, out: &mut [[f32; 4]; N_INPUTS]) {
    ray_team_on(
        crate::fast::wide::path(),
        &Block::new(c.cfg, c.rays, &[c.row]),
        out,
    )
}

/// Up to `W / 4` teams seen by the sense stage at once: lane `4 * g + s` is slot `s` of team
/// `g` (`rows[g]`), with its start-of-step body and its opponent's. Lanes past the last team are
/// dead monsters at the origin, and their inputs are dropped. Or up to `W` monsters of any
/// teams, one a lane ([`Block::reading_slots`]).
pub struct Block<'a, const W: usize> {
    pub cfg: &'a BattleConfig,
    pub rays: &'a [Vec2; 5],
    pub rows: &'a [&'a EpisodeRow],
    pub x: WideF32<W>,
    pub y: WideF32<W>,
    pub heading: WideF32<W>,
    pub alive: WideMask<W>,
    pub ox: WideF32<W>,
    pub oy: WideF32<W>,
    pub oh: WideF32<W>,
    /// The direction of the opponent's bat: its heading plus the swing's angle (the bat's tip
    /// is at `bat_length` along it). In a block of whole teams, the same in the four lanes of
    /// a team (the rays rely on it there).
    pub bat: WideF32<W>,
    /// For a block of monsters from any teams ([`Block::reading_slots`]): teammate `j`'s
    /// start-of-step `x`, `y` and heading in each lane (`mates[j]`). `None` for a block of
    /// whole teams, where a teammate is a lane of the same team.
    mates: Option<[[[f32; W]; 3]; 4]>,
    /// Each lane's flags, one bit each (the `BIT_*` constants): the conditions the sensors read
    /// from the rows, gathered once for the block so each is a vector test, not a gather.
    bits: [u32; W],
    /// Bit `i`: input `i` is read ([`Block::reading`]); the inputs of the other bits may be left
    /// with any value.
    reads: u64,
    /// `cfg`'s bat angles, for the bat's direction.
    angles: crate::base::config::BatAngles,
}

/// Every input of the Battle sensors read: what [`Block::new`] computes.
pub const ALL_INPUTS: u64 = (1 << N_INPUTS) - 1;
/// Inputs 23-27: the rays' opponent flags.
const OPP_RAYS: u64 = 0x1f << 23;
/// Inputs 28-32: the rays' teammate flags.
const MATE_RAYS: u64 = 0x1f << 28;
/// Inputs 33-37: the rays' bat flags.
const BAT_RAYS: u64 = 0x1f << 33;

/// The opponent is knocked back.
const BIT_KNOCKBACK: u32 = 1 << 0;
/// The opponent holds its bat.
const BIT_HAS_BAT: u32 = 1 << 1;
/// The bat hit some monster of the team in the previous step.
const BIT_ANY_BAT_HIT: u32 = 1 << 2;
/// The bat hit this lane's monster.
const BIT_BAT_HIT: u32 = 1 << 3;
/// The opponent touched some monster of the team.
const BIT_ANY_CONTACT: u32 = 1 << 4;
/// The opponent touched this lane's monster.
const BIT_CONTACT: u32 = 1 << 5;
/// Bit `BIT_MATE_CONTACT << j`: teammate `j` (not this lane's monster) is alive and was touched.
const BIT_MATE_CONTACT: u32 = 1 << 8;
/// Bit `BIT_MATE_SEEN << j`: teammate `j` (not this lane's monster) is alive.
const BIT_MATE_SEEN: u32 = 1 << 12;

/// What a block reads of a team once for its four slots: the flags of the team and of its
/// living members, and the bat's direction.
#[derive(Clone, Copy)]
struct TeamFlags {
    team: u32,
    mates: u32,
    bat: f32,
}

impl TeamFlags {
    #[inline(always)]
    fn of(angles: crate::base::config::BatAngles, row: &EpisodeRow) -> TeamFlags {
        let opp = &row.opponent;
        let ev = &row.events;
        let mut team = 0;
        if opp.knockback > 0 {
            team |= BIT_KNOCKBACK;
        }
        if opp.has_bat {
            team |= BIT_HAS_BAT;
        }
        if ev.bat_hit.iter().any(|&h| h) {
            team |= BIT_ANY_BAT_HIT;
        }
        if ev.contact.is_some() {
            team |= BIT_ANY_CONTACT;
        }
        let mut mates = 0;
        for (j, m) in row.monsters.iter().enumerate() {
            if m.alive {
                mates |= BIT_MATE_SEEN << j;
                if ev.contact == Some(j as u8) {
                    mates |= BIT_MATE_CONTACT << j;
                }
            }
        }
        TeamFlags {
            team,
            mates,
            bat: opp.heading + angles.angle(opp.swing_phase),
        }
    }
}

impl<'a, const W: usize> Block<'a, W> {
    #[inline(always)]
    pub fn new(cfg: &'a BattleConfig, rays: &'a [Vec2; 5], rows: &'a [&'a EpisodeRow]) -> Self {
        Self::reading(cfg, rays, rows, ALL_INPUTS)
    }

    /// The block computing only the inputs whose bits are set in `reads` (bit `i` for input
    /// `i`; [`ALL_INPUTS`] is every input, as [`Block::new`] makes it): the inputs with clear
    /// bits are left as `out` held them, with whatever values it had. The sense stages pass the
    /// inputs the block's networks read (`fast::arena::InputReads`,
    /// [`crate::rules::network::CompiledNetwork::input_reads`]), so inputs no link leaves cost
    /// nothing; the inputs that are computed keep their bits.
    #[inline(always)]
    pub fn reading(
        cfg: &'a BattleConfig,
        rays: &'a [Vec2; 5],
        rows: &'a [&'a EpisodeRow],
        reads: u64,
    ) -> Self {
        let mut b = Block::empty(cfg, rays, rows, reads);
        b.refill_teams(rows, reads);
        b
    }

    /// The block of up to `W` monsters, each lane one `(row, slot)` of `lanes`, from any teams,
    /// computing the inputs of `reads` ([`Block::reading`]): every lane of a living monster
    /// gets the bits of its scalar sensors (tested); lanes past the last are dead monsters at
    /// the origin. Its teammates come from the rows, not from neighbouring lanes.
    #[inline(always)]
    pub fn reading_slots(
        cfg: &'a BattleConfig,
        rays: &'a [Vec2; 5],
        lanes: &[(&EpisodeRow, usize)],
        reads: u64,
    ) -> Self {
        let mut b = Block::dead(cfg, rays);
        b.refill_slots(lanes, reads);
        b
    }

    /// [`Block::reading_slots`] again, in place, for the next monsters: the lanes of `lanes`
    /// get the same values, and the lanes past them are made dead (no flag, not alive) but keep
    /// the positions and headings of an earlier block, which are finite. A dead lane's inputs
    /// are never read, and no living lane's inputs depend on another lane's values (every
    /// vector operation is lane by lane, and a test of whether any lane needs some work counts
    /// only living lanes, or gives the same bits either way), so the inputs of `lanes` are
    /// those of a fresh block (tested) without zeroing the whole block first.
    #[inline(always)]
    pub fn refill_slots(&mut self, lanes: &[(&EpisodeRow, usize)], reads: u64) {
        assert!(!lanes.is_empty() && lanes.len() <= W, "1 to W monsters");
        self.reads = reads & ALL_INPUTS;
        let mut last: Option<(&EpisodeRow, TeamFlags)> = None;
        for (l, &(row, s)) in lanes.iter().enumerate() {
            let team = match last {
                Some((r, t)) if std::ptr::eq(r, row) => t,
                _ => TeamFlags::of(self.angles, row),
            };
            last = Some((row, team));
            self.fill_lane(l, row, s, &team);
        }
        for l in lanes.len()..W {
            self.alive.0[l] = 0;
            self.bits[l] = 0;
        }
        let mates = self.mates.get_or_insert([[[0.0f32; W]; 3]; 4]);
        for (l, &(row, _)) in lanes.iter().enumerate() {
            for (j, m) in row.monsters.iter().enumerate() {
                (mates[j][0][l], mates[j][1][l], mates[j][2][l]) = (m.pos.x, m.pos.y, m.heading);
            }
        }
    }

    /// [`Block::reading`] again, in place, for the next teams (in a block of whole teams, never
    /// refilled with monsters from any teams by [`Block::refill_slots`]): the lanes of `rows` get
    /// the same values, and the lanes past them are made dead but keep earlier finite values, as
    /// in [`Block::refill_slots`]. A lane's teammates are lanes of its own team, so no lane of
    /// `rows` reads a lane past them.
    #[inline(always)]
    pub fn refill_teams(&mut self, rows: &[&EpisodeRow], reads: u64) {
        assert!(
            W.is_multiple_of(4) && !rows.is_empty() && rows.len() * 4 <= W,
            "1 to W/4 teams"
        );
        debug_assert!(self.mates.is_none(), "a block of whole teams");
        self.reads = reads & ALL_INPUTS;
        for (g, row) in rows.iter().enumerate() {
            let team = TeamFlags::of(self.angles, row);
            for s in 0..4 {
                self.fill_lane(4 * g + s, row, s, &team);
            }
        }
        for l in 4 * rows.len()..W {
            self.alive.0[l] = 0;
            self.bits[l] = 0;
        }
    }

    /// A block of dead monsters at the origin, to be filled by [`Block::refill_slots`] or
    /// [`Block::refill_teams`].
    #[inline(always)]
    pub fn dead(cfg: &'a BattleConfig, rays: &'a [Vec2; 5]) -> Self {
        Self::empty(cfg, rays, &[], 0)
    }

    /// A block of dead monsters at the origin.
    #[inline(always)]
    fn empty(
        cfg: &'a BattleConfig,
        rays: &'a [Vec2; 5],
        rows: &'a [&'a EpisodeRow],
        reads: u64,
    ) -> Self {
        Block {
            cfg,
            rays,
            rows,
            x: WideF32([0.0; W]),
            y: WideF32([0.0; W]),
            heading: WideF32([0.0; W]),
            alive: WideMask::none(),
            ox: WideF32([0.0; W]),
            oy: WideF32([0.0; W]),
            oh: WideF32([0.0; W]),
            bat: WideF32([0.0; W]),
            mates: None,
            bits: [0; W],
            reads: reads & ALL_INPUTS,
            angles: cfg.bat_angles(),
        }
    }

    /// Lane `l` from slot `s` of `row`, whose team flags are `team`.
    #[inline(always)]
    fn fill_lane(&mut self, l: usize, row: &EpisodeRow, s: usize, team: &TeamFlags) {
        let (opp, ev, m) = (&row.opponent, &row.events, &row.monsters[s]);
        self.bat.0[l] = team.bat;
        self.x.0[l] = m.pos.x;
        self.y.0[l] = m.pos.y;
        self.heading.0[l] = m.heading;
        self.alive.0[l] = if m.alive { u32::MAX } else { 0 };
        self.ox.0[l] = opp.pos.x;
        self.oy.0[l] = opp.pos.y;
        self.oh.0[l] = opp.heading;
        let mut own = team.team | (team.mates & !((BIT_MATE_SEEN | BIT_MATE_CONTACT) << s));
        if ev.bat_hit[s] {
            own |= BIT_BAT_HIT;
        }
        if ev.contact == Some(s as u8) {
            own |= BIT_CONTACT;
        }
        self.bits[l] = own;
    }

    /// Whether input `i` is computed.
    #[inline(always)]
    fn reads(&self, i: usize) -> bool {
        self.reads >> i & 1 != 0
    }

    /// The lanes whose flags include `bit` (none past the last team).
    #[inline(always)]
    fn has(&self, bit: u32) -> WideMask<W> {
        WideMask(self.bits.map(|b| if b & bit != 0 { u32::MAX } else { 0 }))
    }

    /// Teammate `j`'s start-of-step position and heading in the lanes of its team: lane
    /// `4 * g + s` takes lane `4 * g + j` (past the last team, the zeros of the lanes there);
    /// in a block of monsters from any teams, each lane's from the rows.
    #[inline(always)]
    fn mate(&self, j: usize) -> (WideF32<W>, WideF32<W>, WideF32<W>) {
        if let Some(m) = &self.mates {
            return (WideF32(m[j][0]), WideF32(m[j][1]), WideF32(m[j][2]));
        }
        let (mut x, mut y, mut h) = ([0.0; W], [0.0; W], [0.0; W]);
        for l in 0..W {
            let from = (l & !3) + j;
            x[l] = self.x.0[from];
            y[l] = self.y.0[from];
            h[l] = self.heading.0[from];
        }
        (WideF32(x), WideF32(y), WideF32(h))
    }
}

/// [`opponent_inputs`] for every lane of a block.
#[inline(always)]
pub fn opponent_block<const W: usize>(b: &Block<W>, out: &mut impl InputRows<W>) {
    let pi = WideF32::splat(PI);
    out[0] = [1.0; W];
    if b.reads(1) {
        out[1] = (lanes::wrap(b.oh - b.heading) / pi).0;
    }
    // The opponent's bearing and the lane's bearing from the opponent: one angle between them
    // for the two.
    match (b.reads(2), b.reads(8)) {
        (true, true) => {
            let (to_opp, from_opp) = lanes::bearings_between(b.x, b.y, b.heading, b.ox, b.oy, b.oh);
            out[2] = (to_opp / pi).0;
            out[8] = from_opp.abs().lt(WideF32::splat(FRAC_PI_2)).flag();
        }
        (true, false) => out[2] = (lanes::bearing(b.x, b.y, b.heading, b.ox, b.oy) / pi).0,
        (false, true) => {
            let facing = lanes::bearing(b.ox, b.oy, b.oh, b.x, b.y).abs();
            out[8] = facing.lt(WideF32::splat(FRAC_PI_2)).flag();
        }
        (false, false) => {}
    }
    out[7] = b.has(BIT_KNOCKBACK).flag();
    let reach = b.cfg.bat_length + b.cfg.radius;
    let d2 = lanes::dist2(b.x, b.y, b.ox, b.oy);
    let bat = b.has(BIT_HAS_BAT);
    out[9] = bat.and(d2.le(WideF32::splat(reach * reach))).flag();
    let far = (2.0 * reach) * (2.0 * reach);
    out[10] = bat.and(d2.le(WideF32::splat(far))).flag();
}

/// [`teammate_inputs`] for every lane of a block.
#[inline(always)]
pub fn teammate_block<const W: usize>(b: &Block<W>, out: &mut impl InputRows<W>) {
    let pi = WideF32::splat(PI);
    let zero = WideF32::splat(0.0);
    for j in 0..4 {
        // A monster is not its own teammate.
        let seen = b.has(BIT_MATE_SEEN << j);
        if !seen.any() {
            out[11 + j] = [0.0; W];
            out[15 + j] = [0.0; W];
            continue;
        }
        let (mx, my, mh) = b.mate(j);
        if b.reads(11 + j) {
            out[11 + j] = seen.select(lanes::wrap(mh - b.heading) / pi, zero).0;
        }
        if b.reads(15 + j) {
            out[15 + j] = seen
                .select(lanes::bearing(b.x, b.y, b.heading, mx, my) / pi, zero)
                .0;
        }
    }
}

/// [`flag_inputs`] for every lane of a block.
#[inline(always)]
pub fn flag_block<const W: usize>(b: &Block<W>, out: &mut impl InputRows<W>) {
    out[3] = b.has(BIT_ANY_BAT_HIT).flag();
    out[4] = b.has(BIT_BAT_HIT).flag();
    out[5] = b.has(BIT_ANY_CONTACT).flag();
    out[6] = b.has(BIT_CONTACT).flag();
    for j in 0..4 {
        out[19 + j] = b.has(BIT_MATE_CONTACT << j).flag();
    }
}

/// [`ray_inputs`] for every lane of a block. Lanes whose monster is dead are skipped like lanes
/// with nothing in reach, and so are the kinds of ray input (opponent, teammate, bat) the block
/// does not read ([`Block::reading`]). A block of [`BLOCK`] lanes casts its rays eight lanes at a
/// time: a half with nothing in reach skips them, and the halves' loop, emitted once for 8
/// lanes, spills less than a 16-lane one (four lanes at a time is slower; docs/performance.md,
/// "Sense blocks" and "Tried and not kept"). Every operation is lane by lane, so the halves give the same bits (tested at every width, on every path).
#[inline(always)]
pub fn ray_block<const W: usize>(b: &Block<W>, out: &mut impl InputRows<W>) {
    use crate::fast::lanes::Point;
    let cfg = b.cfg;
    let me = Point { x: b.x, y: b.y };
    let opp = Point { x: b.ox, y: b.oy };
    let reach = cfg.ray_length + cfg.radius + 1.0;
    let reach2 = WideF32::splat(reach * reach);
    let opp_near = if b.reads & OPP_RAYS != 0 {
        b.alive.and(lanes::dist2(b.x, b.y, b.ox, b.oy).le(reach2))
    } else {
        WideMask::none()
    };
    let bat_reach = cfg.ray_length + cfg.bat_length + 1.0;
    let bat_near = if b.reads & BAT_RAYS != 0 {
        b.alive
            .and(b.has(BIT_HAS_BAT))
            .and(lanes::dist2(b.x, b.y, b.ox, b.oy).le(WideF32::splat(bat_reach * bat_reach)))
    } else {
        WideMask::none()
    };
    let mut mates = [WideMask::none(); 4];
    let mut mate_at = [Point {
        x: WideF32([0.0; W]),
        y: WideF32([0.0; W]),
    }; 4];
    let mut any = opp_near.or(bat_near);
    if b.reads & MATE_RAYS != 0 {
        for j in 0..4 {
            let seen = b.alive.and(b.has(BIT_MATE_SEEN << j));
            if seen.any() {
                let (mx, my, _) = b.mate(j);
                mates[j] = seen.and(lanes::dist2(b.x, b.y, mx, my).le(reach2));
                mate_at[j] = Point { x: mx, y: my };
                any = any.or(mates[j]);
            }
        }
    }
    for i in 23..38 {
        out[i] = [0.0; W];
    }
    if !any.any() {
        return;
    }
    // The bat's tip, for teams whose bat is in reach; the facing of lanes that look.
    // `o.pos + unit(bat) * bat_length` in every lane (read only where the bat is near).
    let tip = if bat_near.any() {
        let (s, c) = if b.mates.is_none() {
            team_sin_cos(&b.bat.0)
        } else {
            crate::base::math::sin_cos_lanes(b.bat.0)
        };
        let len = WideF32::splat(cfg.bat_length);
        Point {
            x: b.ox + WideF32(c) * len,
            y: b.oy + WideF32(s) * len,
        }
    } else {
        opp
    };
    // The rays, eight lanes at a time in a block of sixteen: a half whose lanes have nothing
    // in reach skips its rays (and holds fewer values, so fewer of them spill).
    if W == BLOCK {
        for h in 0..2 {
            let at = h * HALF_BLOCK;
            if !part_mask::<W, HALF_BLOCK>(&any, at).any() {
                continue;
            }
            let mut mates_h = [WideMask::<HALF_BLOCK>::none(); 4];
            let mut mate_h = [Point {
                x: WideF32([0.0; HALF_BLOCK]),
                y: WideF32([0.0; HALF_BLOCK]),
            }; 4];
            for j in 0..4 {
                mates_h[j] = part_mask(&mates[j], at);
                mate_h[j] = Point {
                    x: part(&mate_at[j].x, at),
                    y: part(&mate_at[j].y, at),
                };
            }
            rays_of(
                b,
                Point {
                    x: part(&me.x, at),
                    y: part(&me.y, at),
                },
                part(&b.heading, at),
                Point {
                    x: part(&opp.x, at),
                    y: part(&opp.y, at),
                },
                Point {
                    x: part(&tip.x, at),
                    y: part(&tip.y, at),
                },
                part_mask(&opp_near, at),
                part_mask(&bat_near, at),
                &mates_h,
                &mate_h,
                out,
                at,
            );
        }
        return;
    }
    rays_of(
        b, me, b.heading, opp, tip, opp_near, bat_near, &mates, &mate_at, out, 0,
    );
}

/// Lanes `at..at + H` of `v`.
#[inline(always)]
fn part<const W: usize, const H: usize>(v: &WideF32<W>, at: usize) -> WideF32<H> {
    let mut r = [0.0f32; H];
    r.copy_from_slice(&v.0[at..at + H]);
    WideF32(r)
}

/// Lanes `at..at + H` of `m`.
#[inline(always)]
fn part_mask<const W: usize, const H: usize>(m: &WideMask<W>, at: usize) -> WideMask<H> {
    let mut r = [0u32; H];
    r.copy_from_slice(&m.0[at..at + H]);
    WideMask(r)
}

/// The ray inputs (23-37) of lanes `at..at + H` of a block, into `out`: for each of the five
/// rays, the flags of the opponent, a teammate and the bat met (a kind no lane looks for, or
/// that the block does not read, is left as `out` holds it: zeros).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn rays_of<const W: usize, const H: usize>(
    b: &Block<W>,
    me: crate::fast::lanes::Point<WideF32<H>>,
    heading: WideF32<H>,
    opp: crate::fast::lanes::Point<WideF32<H>>,
    tip: crate::fast::lanes::Point<WideF32<H>>,
    opp_near: WideMask<H>,
    bat_near: WideMask<H>,
    mates: &[WideMask<H>; 4],
    mate_at: &[crate::fast::lanes::Point<WideF32<H>>; 4],
    out: &mut impl InputRows<W>,
    at: usize,
) {
    use crate::fast::lanes::{Point, segment_meets_disc, segments_meet};
    let cfg = b.cfg;
    // Every lane's facing, `unit(heading)`; lanes that see nothing drop theirs.
    let (fy, fx) = crate::base::math::sin_cos_lanes(heading.0);
    let (fx, fy) = (WideF32(fx), WideF32(fy));
    let len = WideF32::splat(cfg.ray_length);
    let (look_opp, look_bat) = (opp_near.any(), bat_near.any());
    let look_mate = mates.iter().any(|m| m.any());
    for (k, r) in b.rays.iter().enumerate() {
        let (opp_k, mate_k, bat_k) = (
            look_opp && b.reads(23 + k),
            look_mate && b.reads(28 + k),
            look_bat && b.reads(33 + k),
        );
        if !(opp_k || mate_k || bat_k) {
            continue;
        }
        // The facing turned by the ray (`r`), times `ray_length`, added to the position, lane
        // by lane, with the sums of products fused as [`crate::base::geometry::ray_end`] does.
        let (rx, ry) = (WideF32::splat(r.x), WideF32::splat(r.y));
        let end = Point {
            x: fx.mul_add(rx, -(fy * ry)).mul_add(len, me.x),
            y: fy.mul_add(rx, fx * ry).mul_add(len, me.y),
        };
        if opp_k {
            out[23 + k][at..at + H].copy_from_slice(
                &opp_near
                    .and(segment_meets_disc(me, end, opp, cfg.radius))
                    .flag(),
            );
        }
        if mate_k {
            let mut mate = WideMask::none();
            for j in 0..4 {
                if mates[j].any() {
                    mate =
                        mate.or(mates[j].and(segment_meets_disc(me, end, mate_at[j], cfg.radius)));
                }
            }
            out[28 + k][at..at + H].copy_from_slice(&mate.flag());
        }
        if bat_k {
            out[33 + k][at..at + H]
                .copy_from_slice(&bat_near.and(segments_meet(me, end, opp, tip)).flag());
        }
    }
}

/// [`crate::base::math::sin_cos`] of a value that is the same in the four lanes of each team (as the
/// bat's direction is): worked out once a team, four teams to a vector of four lanes, then
/// given to the team's lanes.
#[inline(always)]
fn team_sin_cos<const W: usize>(x: &[f32; W]) -> ([f32; W], [f32; W]) {
    let (mut s, mut c) = ([0.0f32; W], [0.0f32; W]);
    for first in (0..W).step_by(16) {
        let mut t = [0.0f32; 4];
        for g in 0..4 {
            t[g] = x[(first + 4 * g).min(W - 1)];
        }
        let (ts, tc) = crate::base::math::sin_cos_lanes(t);
        for l in first..(first + 16).min(W) {
            (s[l], c[l]) = (ts[(l - first) / 4], tc[(l - first) / 4]);
        }
    }
    (s, c)
}

/// Where a block's sensors write their inputs: row `i` of the `W` lanes of input `i`, as an
/// array of rows ([`Inputs`], or a team's `[[f32; 4]; N_INPUTS]`).
pub trait InputRows<const W: usize>: std::ops::IndexMut<usize, Output = [f32; W]> {}
impl<const W: usize, T: std::ops::IndexMut<usize, Output = [f32; W]>> InputRows<W> for T {}

/// The shared input rows of the think stage's groups: 64 lanes (the widest group) of each
/// input.
pub type WideInputs = [[f32; crate::fast::wide::WIDE]; N_INPUTS];

/// The `W` lanes from `at` on of the think stage's shared input rows ([`WideInputs`]): where
/// [`battle_block_into_on`] writes a block's inputs, for its group to be activated from there
/// (`GroupScratch::sense_into` in the think stage), with no copy from a block's own rows in
/// between. Rows of a fixed width keep every access a constant stride apart, where rows of the
/// group's width have a stride known only at run time and slow the kernel (docs/performance.md,
/// "Shared input rows").
pub struct Inputs<'a, const W: usize> {
    rows: &'a mut WideInputs,
    at: usize,
}

impl<'a, const W: usize> Inputs<'a, W> {
    /// Lanes `at..at + W` of `rows`. Panics if they do not fit.
    #[inline(always)]
    pub fn new(rows: &'a mut WideInputs, at: usize) -> Self {
        assert!(
            at + W <= crate::fast::wide::WIDE,
            "a block's lanes inside the rows"
        );
        Inputs { rows, at }
    }
}

impl<const W: usize> std::ops::Index<usize> for Inputs<'_, W> {
    type Output = [f32; W];
    #[inline(always)]
    fn index(&self, i: usize) -> &[f32; W] {
        (&self.rows[i][self.at..self.at + W])
            .try_into()
            .expect("W lanes")
    }
}

impl<const W: usize> std::ops::IndexMut<usize> for Inputs<'_, W> {
    #[inline(always)]
    fn index_mut(&mut self, i: usize) -> &mut [f32; W] {
        (&mut self.rows[i][self.at..self.at + W])
            .try_into()
            .expect("W lanes")
    }
}

/// All four Battle sensors for every lane of a block.
#[inline(always)]
fn battle_block<const W: usize>(b: &Block<W>, out: &mut impl InputRows<W>) {
    opponent_block(b, out);
    flag_block(b, out);
    teammate_block(b, out);
    ray_block(b, out);
}

/// Lanes of the sense stage's blocks: four teams.
pub const BLOCK: usize = crate::fast::wide::NARROW;

/// Lanes of the sense stage's short blocks: two teams, or the last five to eight living
/// monsters of a group (one AVX2 vector).
pub const HALF_BLOCK: usize = BLOCK / 2;

/// Lanes of the sense stage's shortest blocks: one team, or a group's last one to four living
/// monsters.
pub const QUARTER_BLOCK: usize = BLOCK / 4;

crate::fast::wide::multiversion! {
    /// All four Battle sensors for every lane of a block of `W` lanes ([`BLOCK`],
    /// [`HALF_BLOCK`] or [`QUARTER_BLOCK`]), on `path` (see [`crate::fast::wide`]; a path this
    /// processor lacks falls back to the baseline). Every lane of a living monster gets the
    /// bits of its scalar sensors, on every path and at every width (tested).
    pub fn battle_block_on<const W: usize>(b: &Block<W>, out: &mut [[f32; W]; N_INPUTS]) {
        battle_block(b, out)
    }
}

crate::fast::wide::multiversion! {
    /// [`battle_block_on`] into lanes of the think stage's shared input rows: the same bits.
    pub fn battle_block_into_on<const W: usize>(b: &Block<W>, out: &mut Inputs<'_, W>) {
        battle_block(b, out)
    }
}

/// [`ray_rotations`] of the world's configuration, worked out once with the world: the sense
/// stages then take no sines and cosines each step (a fixed cost of every world-step, which
/// the small worlds of a small batch feel most).
#[derive(Resource, Clone, Copy)]
pub struct Rays(pub [Vec2; 5]);

/// One team's senses: every declared sensor for each living monster of `row`, from the
/// monsters' views in the row (their start-of-step state). Sensors with a lane version run once
/// for the team; the others once per living monster.
pub fn sense_team(cfg: &BattleConfig, rays: &[Vec2; 5], row: &EpisodeRow, senses: &mut TeamSenses) {
    sense_team_with(&BATTLE_SENSORS, cfg, rays, row, senses)
}

/// [`sense_team`] with a given list of sensors.
pub fn sense_team_with(
    sensors: &[SensorDecl],
    cfg: &BattleConfig,
    rays: &[Vec2; 5],
    row: &EpisodeRow,
    senses: &mut TeamSenses,
) {
    if blocks_cover(sensors) {
        // The four Battle sensors of one team: one block of four lanes, built once.
        battle_block_on(
            crate::fast::wide::path(),
            &Block::new(cfg, rays, &[row]),
            &mut senses.0,
        );
        return;
    }
    let ms = &row.monsters;
    let (mut x, mut y, mut heading) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    for s in 0..4 {
        x[s] = ms[s].pos.x;
        y[s] = ms[s].pos.y;
        heading[s] = ms[s].heading;
    }
    let team = TeamContext {
        cfg,
        rays,
        row,
        x: TeamF32::new(x),
        y: TeamF32::new(y),
        heading: TeamF32::new(heading),
    };
    let mut scalar = false;
    for sensor in sensors {
        match sensor.lanes {
            Some(f) => f(&team, &mut senses.0),
            None => scalar = true,
        }
    }
    if !scalar {
        return;
    }
    for (slot, m) in ms.iter().enumerate() {
        if !m.alive {
            continue;
        }
        let me = Body {
            pos: m.pos,
            heading: m.heading,
        };
        let ctx = SenseContext {
            cfg,
            rays,
            row,
            slot,
            me: &me,
        };
        let mut out = [0.0; N_INPUTS];
        for sensor in sensors.iter().filter(|s| s.lanes.is_none()) {
            (sensor.sense)(&ctx, &mut out);
            for r in sensor.ranges {
                for i in r.clone() {
                    senses.0[i][slot] = out[i];
                }
            }
        }
    }
}

/// Whether `sensors` are exactly the four that [`battle_block_on`] computes, by name and in
/// order, each with its team version. Adding a sensor to [`BATTLE_SENSORS`] makes the sense
/// stage run team by team through the declarations until the blocks compute it too.
pub fn blocks_cover(sensors: &[SensorDecl]) -> bool {
    sensors.iter().all(|s| s.lanes.is_some())
        && sensors
            .iter()
            .map(|s| s.name)
            .eq(["opponent", "flags", "teammates", "rays"])
}

/// Lanes `4 * g..4 * g + 4` of a block's inputs (team `g` of the block), into that team's senses.
#[inline]
pub(crate) fn put_lanes<const W: usize>(
    out: &[[f32; W]; N_INPUTS],
    g: usize,
    senses: &mut TeamSenses,
) {
    for (dst, src) in senses.0.iter_mut().zip(out) {
        dst.copy_from_slice(&src[4 * g..4 * g + 4]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::components::StepEvents;
    use crate::base::config::Task;
    use crate::base::table::{MonsterView, OpponentView};
    use crate::rules::sensors::{all_inputs, ray_rotations};
    use rand::{Rng, SeedableRng};

    #[test]
    fn a_block_sensed_into_the_shared_rows_gives_its_lanes_the_bits_of_its_own_rows() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(41);
        let cfg = BattleConfig::default();
        let rays = ray_rotations(&cfg);
        for &path in crate::fast::wide::available_paths() {
            for _ in 0..50 {
                let rows: Vec<EpisodeRow> = (0..4).map(|_| random_row(&mut rng)).collect();
                let refs: Vec<&EpisodeRow> = rows.iter().collect();
                let block = Block::<BLOCK>::new(&cfg, &rays, &refs);
                let mut own = [[0.0f32; BLOCK]; N_INPUTS];
                battle_block_on(path, &block, &mut own);
                let mut wide: Box<WideInputs> = Box::new([[f32::NAN; crate::fast::wide::WIDE]; _]);
                battle_block_into_on(path, &block, &mut Inputs::new(&mut wide, 32));
                for (i, row) in wide.iter().enumerate() {
                    for (l, v) in row.iter().enumerate() {
                        if (32..48).contains(&l) {
                            let want = own[i][l - 32].to_bits();
                            assert_eq!(v.to_bits(), want, "{path:?} input {i} lane {l}");
                        } else {
                            assert!(v.is_nan(), "lane {l} of input {i} is not the block's");
                        }
                    }
                }
            }
        }
    }

    fn random_row(rng: &mut impl Rng) -> EpisodeRow {
        // Mostly close together, so rays and ranges fire; sometimes far apart or on top of
        // each other; headings sometimes outside (-pi, pi] before wrapping.
        let spread = [5.0, 60.0, 400.0][rng.random_range(0..3)];
        let coord = |rng: &mut dyn rand::RngCore| -> f32 {
            if rng.random_bool(0.05) {
                0.0
            } else {
                rng.random_range(-spread..spread)
            }
        };
        let monsters = std::array::from_fn(|_| MonsterView {
            pos: Vec2::new(coord(rng), coord(rng)),
            heading: rng.random_range(-3.2..3.2),
            alive: rng.random_bool(0.8),
            hp: 50,
            knockback: rng.random_range(0..3),
            invulnerable: false,
        });
        let contact = rng.random_bool(0.3).then(|| rng.random_range(0..4u8));
        let task = if rng.random_bool(0.5) {
            Task::Fight
        } else {
            Task::Flight
        };
        let opponent = OpponentView {
            pos: Vec2::new(coord(rng), coord(rng)),
            heading: rng.random_range(-3.2..3.2),
            hp: 50,
            knockback: rng.random_range(0..2),
            invulnerable: false,
            has_bat: rng.random_bool(0.5),
            swing_phase: rng.random_range(0..4),
            sweep: None,
        };
        let mut row = EpisodeRow::new(task, monsters, opponent);
        row.steps_run = 1;
        row.events = StepEvents {
            bat_hit: std::array::from_fn(|_| rng.random_bool(0.2)),
            contact,
            ..StepEvents::default()
        };
        row
    }

    #[test]
    fn lane_sensors_give_every_living_monster_the_bits_of_its_scalar_sensors() {
        let cfg = BattleConfig::default();
        let rays = ray_rotations(&cfg);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(9);
        let mut checked = 0;
        let mut scalar_checked = 0;
        let mut fired = [0u32; 3];
        for _ in 0..20_000 {
            let row = random_row(&mut rng);
            let mut senses = TeamSenses::default();
            sense_team(&cfg, &rays, &row, &mut senses);
            // The same sensors declared without their team versions: the per-monster path a
            // new sensor takes.
            let scalar_only = BATTLE_SENSORS.map(|d| SensorDecl { lanes: None, ..d });
            let mut by_monster = TeamSenses::default();
            sense_team_with(&scalar_only, &cfg, &rays, &row, &mut by_monster);
            for slot in (0..4).filter(|&s| row.monsters[s].alive) {
                let me = Body {
                    pos: row.monsters[slot].pos,
                    heading: row.monsters[slot].heading,
                };
                let want = all_inputs(&cfg, &row, slot, &me);
                let got = senses.slot(slot);
                let one_by_one = by_monster.slot(slot);
                assert!(
                    want.iter()
                        .zip(one_by_one)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "the per-monster path differs for slot {slot}"
                );
                scalar_checked += 1;
                for i in 0..N_INPUTS {
                    assert_eq!(
                        got[i].to_bits(),
                        want[i].to_bits(),
                        "input {i} of slot {slot}: {} vs {}",
                        got[i],
                        want[i]
                    );
                }
                checked += 1;
                for (k, hits) in fired.iter_mut().enumerate() {
                    *hits += (want[23 + 5 * k..28 + 5 * k].iter().sum::<f32>() > 0.0) as u32;
                }
            }
        }
        assert!(checked > 50_000);
        assert_eq!(scalar_checked, checked);
        // Every kind of ray input fired often: the opponent, a teammate, the bat.
        assert!(fired.iter().all(|&n| n > 1000), "{fired:?}");
    }

    /// Random blocks of 1 to 4 teams, sensed on every path with the inputs `mask` picks for
    /// each case: every input read by a living monster gets the bits of its scalar sensors.
    /// Returns how many inputs were checked and how many of them were rays that fired.
    fn blocks_match_the_scalar_sensors(
        seed: u64,
        mask: impl Fn(u64, &mut rand_pcg::Pcg64Mcg) -> u64,
    ) -> (u64, u64) {
        let cfg = BattleConfig::default();
        let rays = ray_rotations(&cfg);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let (mut checked, mut fired) = (0u64, 0u64);
        for case in 0..6_000u64 {
            let teams = 1 + case as usize % (BLOCK / 4);
            let rows: Vec<EpisodeRow> = (0..teams).map(|_| random_row(&mut rng)).collect();
            let refs: Vec<&EpisodeRow> = rows.iter().collect();
            let reads = mask(case, &mut rng);
            // Every block width that holds the teams: four, eight and sixteen lanes.
            for (c, f) in [
                team_block_matches::<QUARTER_BLOCK>(&cfg, &rays, &refs, reads),
                team_block_matches::<HALF_BLOCK>(&cfg, &rays, &refs, reads),
                team_block_matches::<BLOCK>(&cfg, &rays, &refs, reads),
            ] {
                checked += c;
                fired += f;
            }
        }
        (checked, fired)
    }

    /// One block of `W` lanes of the teams `rows` (nothing if they do not fit), on every path:
    /// [`blocks_match_the_scalar_sensors`] for one case.
    fn team_block_matches<const W: usize>(
        cfg: &BattleConfig,
        rays: &[Vec2; 5],
        rows: &[&EpisodeRow],
        reads: u64,
    ) -> (u64, u64) {
        let (mut checked, mut fired) = (0u64, 0u64);
        if 4 * rows.len() > W {
            return (0, 0);
        }
        let fresh = if reads == ALL_INPUTS {
            Block::<W>::new(cfg, rays, rows)
        } else {
            Block::<W>::reading(cfg, rays, rows, reads)
        };
        // The same teams refilled into a block that held W / 4 others first (in reverse, every
        // input read), whose lanes past these keep those teams' values.
        let before: Vec<&EpisodeRow> = rows.iter().rev().cycle().take(W / 4).copied().collect();
        let mut refilled = Block::<W>::dead(cfg, rays);
        refilled.refill_teams(&before, ALL_INPUTS);
        refilled.refill_teams(rows, reads);
        for (&path, b) in crate::fast::wide::available_paths()
            .iter()
            .flat_map(|p| [(p, &fresh), (p, &refilled)])
        {
            let mut out = [[f32::NAN; W]; N_INPUTS];
            battle_block_on(path, b, &mut out);
            for (g, row) in rows.iter().enumerate() {
                for slot in (0..4).filter(|&s| row.monsters[s].alive) {
                    let me = Body {
                        pos: row.monsters[slot].pos,
                        heading: row.monsters[slot].heading,
                    };
                    let want = all_inputs(cfg, row, slot, &me);
                    for i in (0..N_INPUTS).filter(|i| reads >> i & 1 != 0) {
                        assert_eq!(
                            out[i][4 * g + slot].to_bits(),
                            want[i].to_bits(),
                            "{path:?}, {W} lanes: input {i} of team {g} slot {slot}, reads \
                             {reads:#x}"
                        );
                        checked += 1;
                        fired += (i >= 23 && want[i] > 0.0) as u64;
                    }
                }
            }
        }
        (checked, fired)
    }

    /// One block of `W` lanes of the monsters `refs` (nothing if they do not fit), on every
    /// path: every living one gets the bits of its scalar sensors for the inputs of `reads`.
    fn slot_block_matches<const W: usize>(
        cfg: &BattleConfig,
        rays: &[Vec2; 5],
        refs: &[(&EpisodeRow, usize)],
        reads: u64,
    ) -> (u64, u64) {
        let (mut checked, mut fired) = (0u64, 0u64);
        if refs.len() > W {
            return (0, 0);
        }
        // The same monsters refilled into a block that held W others first (in reverse, with
        // every input read), whose lanes past these keep those monsters' values.
        let before: Vec<(&EpisodeRow, usize)> =
            refs.iter().rev().cycle().take(W).copied().collect();
        let mut refilled = Block::<W>::dead(cfg, rays);
        refilled.refill_slots(&before, ALL_INPUTS);
        refilled.refill_slots(refs, reads);
        let fresh = Block::<W>::reading_slots(cfg, rays, refs, reads);
        for (&path, b) in crate::fast::wide::available_paths()
            .iter()
            .flat_map(|p| [(p, &fresh), (p, &refilled)])
        {
            let mut out = [[f32::NAN; W]; N_INPUTS];
            battle_block_on(path, b, &mut out);
            for (l, &(row, slot)) in refs.iter().enumerate() {
                if !row.monsters[slot].alive {
                    continue;
                }
                let me = row.monsters[slot].body();
                let want = all_inputs(cfg, row, slot, &me);
                for i in (0..N_INPUTS).filter(|i| reads >> i & 1 != 0) {
                    assert_eq!(
                        out[i][l].to_bits(),
                        want[i].to_bits(),
                        "{path:?}, {W} lanes: input {i} of lane {l} (slot {slot}), reads {reads:#x}"
                    );
                    checked += 1;
                    fired += (i >= 23 && want[i] > 0.0) as u64;
                }
            }
        }
        (checked, fired)
    }

    #[test]
    fn block_sensors_give_every_living_monster_the_bits_of_its_scalar_sensors_on_every_path() {
        let (checked, _) = blocks_match_the_scalar_sensors(19, |_, _| ALL_INPUTS);
        assert!(checked > 30_000 * N_INPUTS as u64, "{checked}");
    }

    #[test]
    fn a_block_reading_some_inputs_gives_those_inputs_the_bits_of_the_scalar_sensors_on_every_path()
    {
        // Masks of every shape: none, one input, one kind of ray, random subsets, all. The
        // inputs read get exactly the scalar bits whatever else is skipped.
        let (checked, fired) = blocks_match_the_scalar_sensors(29, |case, rng| match case % 6 {
            0 => 0,
            1 => 1 << rng.random_range(0..N_INPUTS),
            2 => [OPP_RAYS, MATE_RAYS, BAT_RAYS][rng.random_range(0..3)],
            3 => ALL_INPUTS,
            _ => rng.random::<u64>() & rng.random::<u64>(),
        });
        assert!(checked > 200_000, "{checked}");
        assert!(fired > 1_000, "{fired}");
    }

    #[test]
    fn blocks_of_monsters_from_any_teams_give_each_living_one_the_bits_of_its_scalar_sensors_on_every_path()
     {
        // Lanes of living and dead monsters from up to sixteen teams, a team's slots side by side
        // or apart, some teams in more lanes than others, with masks of every shape.
        let cfg = BattleConfig::default();
        let rays = ray_rotations(&cfg);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(31);
        let (mut checked, mut fired, mut small) = (0u64, 0u64, 0u64);
        for case in 0..6_000u64 {
            let rows: Vec<EpisodeRow> = (0..1 + case as usize % 16)
                .map(|_| random_row(&mut rng))
                .collect();
            let n = 1 + rng.random_range(0..BLOCK);
            let mut lanes: Vec<(usize, usize)> = (0..n)
                .map(|_| (rng.random_range(0..rows.len()), rng.random_range(0..4)))
                .collect();
            if case % 2 == 0 {
                lanes.sort_unstable();
            }
            let refs: Vec<(&EpisodeRow, usize)> =
                lanes.iter().map(|&(r, s)| (&rows[r], s)).collect();
            let reads = match case % 4 {
                0 => ALL_INPUTS,
                1 => [OPP_RAYS, MATE_RAYS, BAT_RAYS][rng.random_range(0..3)] | 0xff_ffff,
                _ => rng.random::<u64>() & rng.random::<u64>(),
            };
            // Every block width that holds the lanes: four, eight and sixteen.
            for (c, f) in [
                slot_block_matches::<QUARTER_BLOCK>(&cfg, &rays, &refs, reads),
                slot_block_matches::<HALF_BLOCK>(&cfg, &rays, &refs, reads),
                slot_block_matches::<BLOCK>(&cfg, &rays, &refs, reads),
            ] {
                checked += c;
                fired += f;
            }
            small += (n <= HALF_BLOCK) as u64;
        }
        assert!(checked > 200_000 && fired > 1_000, "{checked} {fired}");
        assert!(small > 2_000, "{small} cases of at most eight lanes");
    }

    #[test]
    fn reading_keeps_only_battle_inputs() {
        let cfg = BattleConfig::default();
        let rays = ray_rotations(&cfg);
        let row = EpisodeRow::new(Task::Fight, Default::default(), Default::default());
        let rows = [&row];
        assert_eq!(Block::<BLOCK>::new(&cfg, &rays, &rows).reads, ALL_INPUTS);
        let all = Block::<BLOCK>::reading(&cfg, &rays, &rows, u64::MAX);
        assert_eq!(all.reads, ALL_INPUTS);
        assert_eq!(ALL_INPUTS.count_ones() as usize, N_INPUTS);
        assert_eq!(
            OPP_RAYS | MATE_RAYS | BAT_RAYS,
            ALL_INPUTS & !((1 << 23) - 1)
        );
    }

    #[test]
    fn blocks_cover_exactly_the_battle_sensors() {
        assert!(blocks_cover(&BATTLE_SENSORS));
        assert!(!blocks_cover(&BATTLE_SENSORS[..3]));
        let renamed = BATTLE_SENSORS.map(|d| SensorDecl {
            name: if d.name == "rays" { "rays2" } else { d.name },
            ..d
        });
        assert!(!blocks_cover(&renamed));
        let per_monster = BATTLE_SENSORS.map(|d| SensorDecl { lanes: None, ..d });
        assert!(!blocks_cover(&per_monster));
    }
}
