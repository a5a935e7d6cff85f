//! The behaviour detectors: each of the source's named behaviours computed from one Fight
//! episode's trace (positions, headings, knockback, modes and events), by the definitions and
//! thresholds of `docs/behaviours.md`. Every threshold is a named constant here, derived from
//! the task's geometry where it can be; the tests (`tests/behaviours.rs`) play scripted
//! policies that do and do not show each behaviour.

use mmevo_systems::{BattleConfig, Trace};
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

/// The behaviours the census looks for, in the order it reports them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Behaviour {
    Cowardly,
    AggressiveRushing,
    Baiting,
    SideSwipe,
    TakingTurns,
    FixedCurvedPath,
    ModeSwitching,
}

impl Behaviour {
    pub const ALL: [Behaviour; 7] = [
        Behaviour::Cowardly,
        Behaviour::AggressiveRushing,
        Behaviour::Baiting,
        Behaviour::SideSwipe,
        Behaviour::TakingTurns,
        Behaviour::FixedCurvedPath,
        Behaviour::ModeSwitching,
    ];

    /// The name in reports and on the command line (`snake_case`).
    pub fn name(self) -> &'static str {
        match self {
            Behaviour::Cowardly => "cowardly",
            Behaviour::AggressiveRushing => "aggressive_rushing",
            Behaviour::Baiting => "baiting",
            Behaviour::SideSwipe => "side_swipe",
            Behaviour::TakingTurns => "taking_turns",
            Behaviour::FixedCurvedPath => "fixed_curved_path",
            Behaviour::ModeSwitching => "mode_switching",
        }
    }

    /// The name in tables and captions.
    pub fn title(self) -> &'static str {
        match self {
            Behaviour::Cowardly => "Cowardly",
            Behaviour::AggressiveRushing => "Aggressive rushing",
            Behaviour::Baiting => "Baiting",
            Behaviour::SideSwipe => "Side-swipe",
            Behaviour::TakingTurns => "Taking turns (CCW)",
            Behaviour::FixedCurvedPath => "Fixed curved path",
            Behaviour::ModeSwitching => "Mode switching",
        }
    }
}

// Thresholds (docs/behaviours.md gives the reason for each).

/// Cowardly: the share of its alive steps a monster spends out of the bat's reach.
pub const COWARD_AWAY_SHARE: f64 = 0.95;
/// Aggressive rushing: an approach closes at least this far (a quarter of the spawn distance).
pub const RUSH_MIN_CLOSING: f64 = 15.0;
/// Aggressive rushing: an approach turns at most this much in all (straight in).
pub const RUSH_MAX_TURN: f64 = FRAC_PI_4;
/// Aggressive rushing: each step of an approach moves the monster within this of the direction
/// to the fighter (it closes in itself; a retreat the fighter runs down is no rush).
pub const RUSH_AIM_CONE: f64 = FRAC_PI_4;
/// Aggressive rushing: an approach's mean speed, as a share of the monsters' top speed.
pub const RUSH_MIN_SPEED_SHARE: f64 = 0.75;
/// Aggressive rushing: the straight approaches a rushing monster makes in an episode.
pub const RUSH_MIN_APPROACHES: usize = 2;
/// Aggressive rushing: the bat hits it takes in the episode.
pub const RUSH_MIN_BAT_HITS: u32 = 1;
/// Baiting: the steps a bait runs while pursued.
pub const BAIT_MIN_STEPS: usize = 15;
/// Baiting: the most the bait turns in one step, as a share of the top turn rate ("very small").
pub const BAIT_MAX_TURN_SHARE: f64 = 0.5;
/// Baiting: the least the bait's heading turns over its run (the path curves).
pub const BAIT_MIN_CURVE: f64 = PI / 12.0;
/// Baiting: the fighter's heading points within this of the bait (it pursues it).
pub const BAIT_PURSUIT_CONE: f64 = FRAC_PI_4;
/// Baiting: a teammate's hit from behind counts this many steps after the bait's run.
pub const BAIT_FOLLOW_STEPS: u32 = 20;
/// Side-swipe: the contact hits of one chain.
pub const SWIPE_MIN_HITS: usize = 3;
/// Side-swipe: how far left of the fighter's heading line a hit's monster centre lies at least
/// (`d sin b`). A monster aimed at the fighter's centre meets it on that line to within the
/// rounding of single-precision positions (about 1e-5 at the arena's scale), on either side;
/// this is a thousand times that.
pub const SWIPE_MIN_OFFSET: f64 = 0.01;
/// Side-swipe: the share of the monster's quick hits (each within the chain gap of its hit
/// before) in the episode that land on the left (a side it keeps, not the luck of a chain).
pub const SWIPE_MIN_LEFT_SHARE: f64 = 0.75;
/// Taking turns: the contact hits of one run of turns.
pub const TURNS_MIN_HITS: usize = 3;
/// Taking turns: the most steps between two turns.
pub const TURNS_MAX_GAP: u32 = 100;
/// Fixed curved path: the controlled steps a monster must have.
pub const ARC_MIN_STEPS: usize = 100;
/// Fixed curved path: the share of steps whose turn and speed are within tolerance.
pub const ARC_SHARE: f64 = 0.9;
/// Fixed curved path: tolerance of a step's turn around the median, over the top turn rate.
pub const ARC_TURN_TOL_SHARE: f64 = 0.1;
/// Fixed curved path: tolerance of a step's speed around the median, over the top speed.
pub const ARC_SPEED_TOL_SHARE: f64 = 0.1;
/// Fixed curved path: the median turn, over the top turn rate (a curve, not a line).
pub const ARC_MIN_TURN_SHARE: f64 = 0.05;
/// Fixed curved path: the median speed, over the top speed (it travels the arc).
pub const ARC_MIN_SPEED_SHARE: f64 = 0.5;
/// Fixed curved path: the controlled steps just before and just after a bat hit whose median
/// turn and speed are compared (does it react to being hit?).
pub const ARC_REACTION_STEPS: usize = 10;
/// Fixed curved path: the fewest steps on each side of a hit for the comparison to count.
pub const ARC_REACTION_MIN_STEPS: usize = 3;
/// Mode switching: the share of its alive steps each of two modes must drive.
pub const MODE_MIN_SHARE: f64 = 0.05;
/// Mode switching: the switches a monster must make.
pub const MODE_MIN_SWITCHES: usize = 2;
/// Mode switching: a switch lines up with an event of the monster in the steps before it.
pub const SWITCH_EVENT_WINDOW: u32 = 3;
/// A run shows a behaviour seen in at least this many of its census episodes.
pub const RUN_MIN_EPISODES: usize = 2;

/// Where a behaviour was seen in one episode: the monsters (slots) that show it and the steps
/// that define it (for pictures).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Sighting {
    pub slots: Vec<u8>,
    /// (step, slot) of the defining moments: a bait's run start and the hit from behind, the
    /// hits of a chain or of the turns, an approach's arrival, a mode switch.
    pub moments: Vec<(u32, u8)>,
}

/// How a monster's driving mode changed in one episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ModeStats {
    pub slot: u8,
    /// Distinct modes that drove it.
    pub modes: usize,
    pub switches: usize,
    /// Switches per 100 alive steps.
    pub switches_per_100: f64,
    /// Share of switches within [`SWITCH_EVENT_WINDOW`] steps after one of its events (a bat
    /// hit taken, a contact hit dealt, a respawn, a teammate's death).
    pub after_event: f64,
    /// Share of its alive steps that lie in such a window: what `after_event` is by chance.
    pub after_event_by_chance: f64,
}

impl ModeStats {
    /// Its switches follow its events more than twice as often as chance would have them.
    pub fn event_driven(&self) -> bool {
        self.switches > 0 && self.after_event > 2.0 * self.after_event_by_chance
    }
}

/// The census of one episode: every behaviour seen, and the monsters' mode statistics.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EpisodeCensus {
    pub seen: Vec<(Behaviour, Sighting)>,
    pub modes: Vec<ModeStats>,
}

impl EpisodeCensus {
    pub fn has(&self, b: Behaviour) -> bool {
        self.seen.iter().any(|(x, _)| *x == b)
    }

    pub fn sighting(&self, b: Behaviour) -> Option<&Sighting> {
        self.seen.iter().find(|(x, _)| *x == b).map(|(_, s)| s)
    }
}

/// One monster at the start of one step, and what happened to it in the step.
#[derive(Clone, Copy, Debug)]
struct M {
    alive: bool,
    x: f64,
    y: f64,
    heading: f64,
    knockback: u8,
    mode: Option<u8>,
    bat_hit: bool,
    contact: bool,
    died: bool,
}

/// The trace as arrays: step `t`'s start-of-step state, its events, and the state after it.
struct Steps {
    n: usize,
    ox: Vec<f64>,
    oy: Vec<f64>,
    oh: Vec<f64>,
    oknock: Vec<u8>,
    respawn: Vec<bool>,
    /// `m[t][s]`, for `t` in `0..=n` (the last is the end state, with no events).
    m: Vec<[M; 4]>,
}

fn wrap(a: f64) -> f64 {
    let mut x = a % TAU;
    if x > PI {
        x -= TAU;
    } else if x <= -PI {
        x += TAU;
    }
    x
}

impl Steps {
    fn of(trace: &Trace) -> Option<Steps> {
        if trace.frames.len() < 2 || trace.frames.iter().any(|f| f.monsters.len() != 4) {
            return None;
        }
        let n = trace.frames.len() - 1;
        let mut s = Steps {
            n,
            ox: Vec::with_capacity(n + 1),
            oy: Vec::with_capacity(n + 1),
            oh: Vec::with_capacity(n + 1),
            oknock: Vec::with_capacity(n + 1),
            respawn: Vec::with_capacity(n + 1),
            m: Vec::with_capacity(n + 1),
        };
        for f in &trace.frames {
            s.ox.push(f.opponent.x as f64);
            s.oy.push(f.opponent.y as f64);
            s.oh.push(f.opponent.heading as f64);
            s.oknock.push(f.opponent.knockback);
            let mut ms = [M {
                alive: false,
                x: 0.0,
                y: 0.0,
                heading: 0.0,
                knockback: 0,
                mode: None,
                bat_hit: false,
                contact: false,
                died: false,
            }; 4];
            for (k, m) in f.monsters.iter().enumerate() {
                ms[k] = M {
                    alive: m.alive,
                    x: m.x as f64,
                    y: m.y as f64,
                    heading: m.heading as f64,
                    knockback: m.knockback,
                    mode: m.mode,
                    bat_hit: false,
                    contact: false,
                    died: false,
                };
            }
            let mut respawn = false;
            for e in &f.events {
                let slot = e.slot.map(|x| x as usize).filter(|&x| x < 4);
                match (e.kind.as_str(), slot) {
                    ("bat_hit", Some(k)) => ms[k].bat_hit = true,
                    ("contact_hit", Some(k)) => ms[k].contact = true,
                    ("monster_death", Some(k)) => ms[k].died = true,
                    ("respawn", _) => respawn = true,
                    _ => {}
                }
            }
            s.respawn.push(respawn);
            s.m.push(ms);
        }
        Some(s)
    }

    fn dist(&self, t: usize, k: usize) -> f64 {
        let m = &self.m[t][k];
        (m.x - self.ox[t]).hypot(m.y - self.oy[t])
    }

    /// The monster's bearing from the opponent's heading (positive: to its left).
    fn bearing_from_opponent(&self, t: usize, k: usize) -> f64 {
        let m = &self.m[t][k];
        wrap((m.y - self.oy[t]).atan2(m.x - self.ox[t]) - self.oh[t])
    }

    /// Its polar angle about the opponent's centre.
    fn angle_about_opponent(&self, t: usize, k: usize) -> f64 {
        let m = &self.m[t][k];
        (m.y - self.oy[t]).atan2(m.x - self.ox[t])
    }

    /// The monster moved under its own control in step `t`: alive and not knocked back at its
    /// start, not hit in it, and no respawn put it back in its slot.
    fn controlled(&self, t: usize, k: usize) -> bool {
        let m = &self.m[t][k];
        m.alive && m.knockback == 0 && !m.bat_hit && !self.respawn[t] && self.m[t + 1][k].alive
    }

    /// Its heading change and distance moved in step `t`.
    fn motion(&self, t: usize, k: usize) -> (f64, f64) {
        let (a, b) = (&self.m[t][k], &self.m[t + 1][k]);
        (wrap(b.heading - a.heading), (b.x - a.x).hypot(b.y - a.y))
    }

    /// The fighter's target at the start of step `t` (battle.md, Scripted opponents): the
    /// nearest living monster in front, else the nearest.
    fn fighter_target(&self, t: usize) -> Option<usize> {
        let alive = (0..4).filter(|&k| self.m[t][k].alive);
        let nearest = |it: &mut dyn Iterator<Item = usize>| {
            it.min_by(|&a, &b| self.dist(t, a).total_cmp(&self.dist(t, b)))
        };
        let mut front = alive
            .clone()
            .filter(|&k| self.bearing_from_opponent(t, k).abs() < FRAC_PI_2);
        nearest(&mut front).or_else(|| nearest(&mut alive.clone()))
    }

    /// Contact hits in step order: (step, slot).
    fn contacts(&self) -> Vec<(usize, usize)> {
        (0..self.n)
            .flat_map(|t| {
                (0..4)
                    .filter(move |&k| self.m[t][k].contact)
                    .map(move |k| (t, k))
            })
            .collect()
    }
}

/// The census of one Fight episode's trace (a Flight trace has no fighter: nothing is seen).
pub fn census(trace: &Trace, cfg: &BattleConfig) -> EpisodeCensus {
    let mut out = EpisodeCensus::default();
    if trace.task != "fight" {
        return out;
    }
    let Some(st) = Steps::of(trace) else {
        return out;
    };
    let found: [(Behaviour, Option<Sighting>); 6] = [
        (Behaviour::Cowardly, cowardly(&st, cfg)),
        (Behaviour::AggressiveRushing, rushing(&st, cfg)),
        (Behaviour::Baiting, baiting(&st, cfg)),
        (Behaviour::SideSwipe, side_swipe(&st, cfg)),
        (Behaviour::TakingTurns, taking_turns(&st, cfg)),
        (Behaviour::FixedCurvedPath, fixed_curved_path(&st, cfg)),
    ];
    for (b, s) in found {
        if let Some(s) = s {
            out.seen.push((b, s));
        }
    }
    let (switching, stats) = mode_switching(&st);
    if let Some(s) = switching {
        out.seen.push((Behaviour::ModeSwitching, s));
    }
    out.modes = stats;
    out
}

/// Collects per-monster sightings into one, or none if no monster shows it.
fn per_monster(found: impl Iterator<Item = (usize, Vec<(u32, u8)>)>) -> Option<Sighting> {
    let mut s = Sighting::default();
    for (k, moments) in found {
        s.slots.push(k as u8);
        s.moments.extend(moments);
    }
    (!s.slots.is_empty()).then_some(s)
}

/// The bat's reach from the fighter's centre to a monster's centre: `L + r`.
fn reach(cfg: &BattleConfig) -> f64 {
    (cfg.bat_length + cfg.radius) as f64
}

/// Cowardly: never hit by the bat, never hits the fighter, and out of the bat's reach in at
/// least [`COWARD_AWAY_SHARE`] of its alive steps.
fn cowardly(st: &Steps, cfg: &BattleConfig) -> Option<Sighting> {
    per_monster((0..4).filter_map(|k| {
        let alive: Vec<usize> = (0..st.n).filter(|&t| st.m[t][k].alive).collect();
        if alive.is_empty() {
            return None;
        }
        if alive
            .iter()
            .any(|&t| st.m[t][k].bat_hit || st.m[t][k].contact)
        {
            return None;
        }
        let away = alive
            .iter()
            .filter(|&&t| st.dist(t, k) > reach(cfg))
            .count();
        (away as f64 >= COWARD_AWAY_SHARE * alive.len() as f64).then(|| (k, Vec::new()))
    }))
}

/// Aggressive rushing: at least [`RUSH_MIN_APPROACHES`] straight, fast approaches into the
/// bat's reach, and at least [`RUSH_MIN_BAT_HITS`] bat hits taken. An approach is a run of
/// controlled steps in each of which the monster's distance to the fighter falls and its own
/// move points within [`RUSH_AIM_CONE`] of the fighter, from outside the reach to within it (or
/// to a bat hit in the step after the run), closing at least [`RUSH_MIN_CLOSING`], turning at most
/// [`RUSH_MAX_TURN`] in all, at a mean speed of at least [`RUSH_MIN_SPEED_SHARE`] of the top.
fn rushing(st: &Steps, cfg: &BattleConfig) -> Option<Sighting> {
    let v = cfg.monster_speed as f64;
    per_monster((0..4).filter_map(|k| {
        let hits = (0..st.n).filter(|&t| st.m[t][k].bat_hit).count() as u32;
        if hits < RUSH_MIN_BAT_HITS {
            return None;
        }
        // The monster closes in itself in step `t`: the distance falls and its own move points
        // within RUSH_AIM_CONE of the fighter.
        let closing = |t: usize| {
            if !st.controlled(t, k) || st.dist(t + 1, k) >= st.dist(t, k) {
                return false;
            }
            let (m0, m1) = (&st.m[t][k], &st.m[t + 1][k]);
            let (mx, my) = (m1.x - m0.x, m1.y - m0.y);
            let (fx, fy) = (st.ox[t] - m0.x, st.oy[t] - m0.y);
            mx * fx + my * fy >= RUSH_AIM_CONE.cos() * mx.hypot(my) * fx.hypot(fy)
        };
        let mut arrivals = Vec::new();
        let mut t = 0;
        while t < st.n {
            if !closing(t) {
                t += 1;
                continue;
            }
            let start = t;
            let (mut turn, mut path) = (0.0, 0.0);
            while t < st.n && closing(t) {
                let (dh, ds) = st.motion(t, k);
                turn += dh.abs();
                path += ds;
                t += 1;
            }
            let (d0, d1) = (st.dist(start, k), st.dist(t, k));
            let steps = (t - start) as f64;
            // A bat hit in the step that ends the run is an arrival: the monster moved into the
            // reach in it and was hit there, before the next start of a step could show it.
            let batted = t < st.n && st.m[t][k].bat_hit;
            if d0 > reach(cfg)
                && (d1 <= reach(cfg) || batted)
                && d0 - d1 >= RUSH_MIN_CLOSING
                && turn <= RUSH_MAX_TURN
                && path / steps >= RUSH_MIN_SPEED_SHARE * v
            {
                arrivals.push((t as u32, k as u8));
            }
        }
        (arrivals.len() >= RUSH_MIN_APPROACHES).then_some((k, arrivals))
    }))
}

/// Baiting: a monster the fighter pursues runs away from it for at least [`BAIT_MIN_STEPS`]
/// steps, turning slightly every step (at most [`BAIT_MAX_TURN_SHARE`] of the top turn rate,
/// and at least [`BAIT_MIN_CURVE`] in all, one way), and during that run or within
/// [`BAIT_FOLLOW_STEPS`] after it a teammate hits the fighter from behind (its bearing from the
/// fighter's heading beyond a right angle). Pursued: the bait is the fighter's target, within
/// [`BAIT_PURSUIT_CONE`] of its heading, and the fighter moves under its own control. The bait
/// is the monster credited; the hitter is among the moments.
fn baiting(st: &Steps, cfg: &BattleConfig) -> Option<Sighting> {
    let w = cfg.turn_rate as f64;
    let contacts = st.contacts();
    let pursued_away = |t: usize, k: usize| -> Option<f64> {
        if !st.controlled(t, k) || st.oknock[t] > 0 || st.fighter_target(t) != Some(k) {
            return None;
        }
        if st.bearing_from_opponent(t, k).abs() <= BAIT_PURSUIT_CONE {
            let fighter_moved = (st.ox[t + 1] - st.ox[t]).hypot(st.oy[t + 1] - st.oy[t]) > 1e-6;
            let m0 = &st.m[t][k];
            let m1 = &st.m[t + 1][k];
            let (rx, ry) = (m0.x - st.ox[t], m0.y - st.oy[t]);
            let away = (m1.x - m0.x) * rx + (m1.y - m0.y) * ry > 0.0;
            let (dh, _) = st.motion(t, k);
            (fighter_moved && away && dh.abs() <= BAIT_MAX_TURN_SHARE * w).then_some(dh)
        } else {
            None
        }
    };
    per_monster((0..4).filter_map(|k| {
        let mut moments = Vec::new();
        let mut t = 0;
        while t < st.n {
            if pursued_away(t, k).is_none() {
                t += 1;
                continue;
            }
            let start = t;
            // One way: the first turn that is not zero sets the way, and a turn the other way
            // ends the run (a zero turn continues it).
            let mut sign = 0.0;
            let mut curve = 0.0;
            while t < st.n {
                match pursued_away(t, k) {
                    Some(dh) if dh * sign >= 0.0 => {
                        if sign == 0.0 && dh != 0.0 {
                            sign = dh.signum();
                        }
                        curve += dh;
                    }
                    _ => break,
                }
                t += 1;
            }
            if t - start < BAIT_MIN_STEPS || curve.abs() < BAIT_MIN_CURVE {
                continue;
            }
            // `t - 1` is the run's last step.
            let until = (t - 1) as u32 + BAIT_FOLLOW_STEPS;
            let behind = contacts.iter().find(|&&(h, j)| {
                j != k
                    && h >= start
                    && (h as u32) <= until
                    && st.bearing_from_opponent(h, j).abs() > FRAC_PI_2
            });
            if let Some(&(h, j)) = behind {
                moments.push((start as u32, k as u8));
                moments.push((h as u32, j as u8));
            }
        }
        (!moments.is_empty()).then_some((k, moments))
    }))
}

/// Side-swipe: a chain of at least [`SWIPE_MIN_HITS`] contact hits by one monster, each from
/// the fighter's left front (bearing from its heading in (0, pi/2] at the start of the hitting
/// step, its centre at least [`SWIPE_MIN_OFFSET`] left of the fighter's heading line: the
/// fighter swings from its right, so the left is where the bat arrives last), each within
/// `knockback_steps + swing_phases - 1` steps of the one before (while the restarted swing has
/// not come round: knocked back for `knockback_steps`, it sweeps in the next
/// `swing_phases - 1` steps), with no bat hit on the monster between them; and at least
/// [`SWIPE_MIN_LEFT_SHARE`] of the monster's quick hits (each within that gap of its hit before)
/// land on the left.
fn side_swipe(st: &Steps, cfg: &BattleConfig) -> Option<Sighting> {
    let gap = (cfg.knockback_steps + cfg.swing_phases).saturating_sub(1) as usize;
    let contacts = st.contacts();
    per_monster((0..4).filter_map(|k| {
        let left = |t: usize| {
            let b = st.bearing_from_opponent(t, k);
            b > 0.0 && b <= FRAC_PI_2 && st.dist(t, k) * b.sin() >= SWIPE_MIN_OFFSET
        };
        let mine: Vec<usize> = contacts
            .iter()
            .filter(|&&(_, j)| j == k)
            .map(|&(t, _)| t)
            .collect();
        let quick: Vec<usize> = mine
            .windows(2)
            .filter(|w| w[1] - w[0] <= gap)
            .map(|w| w[1])
            .collect();
        let quick_left = quick.iter().filter(|&&t| left(t)).count();
        if (quick_left as f64) < SWIPE_MIN_LEFT_SHARE * quick.len() as f64 {
            return None;
        }
        let mut moments = Vec::new();
        let mut chain: Vec<usize> = Vec::new();
        let flush = |chain: &mut Vec<usize>, moments: &mut Vec<(u32, u8)>| {
            if chain.len() >= SWIPE_MIN_HITS {
                moments.extend(chain.iter().map(|&t| (t as u32, k as u8)));
            }
            chain.clear();
        };
        for &t in &mine {
            if !left(t) {
                flush(&mut chain, &mut moments);
                continue;
            }
            if let Some(&last) = chain.last() {
                let hit_between = (last..t).any(|u| st.m[u][k].bat_hit);
                if t - last > gap || hit_between {
                    flush(&mut chain, &mut moments);
                }
            }
            chain.push(t);
        }
        flush(&mut chain, &mut moments);
        (!moments.is_empty()).then_some((k, moments))
    }))
}

/// Taking turns: at least [`TURNS_MIN_HITS`] successive contact hits in which each hit after
/// the first is by the next living monster counter-clockwise around the fighter from the one
/// before (by their angles about its centre when the earlier hit landed, with at least three
/// monsters alive then), within [`TURNS_MAX_GAP`] steps of it and with no respawn from its
/// step to the hit (a respawn puts every monster back in its slot), while every other living
/// monster holds back out of the bat's reach at the step of the hit.
fn taking_turns(st: &Steps, cfg: &BattleConfig) -> Option<Sighting> {
    let contacts = st.contacts();
    let next_ccw = |t: usize, from: usize| -> Option<usize> {
        let alive: Vec<usize> = (0..4).filter(|&j| st.m[t][j].alive).collect();
        if alive.len() < 3 {
            return None;
        }
        let a0 = st.angle_about_opponent(t, from);
        alive.into_iter().filter(|&j| j != from).min_by(|&a, &b| {
            let da = (st.angle_about_opponent(t, a) - a0).rem_euclid(TAU);
            let db = (st.angle_about_opponent(t, b) - a0).rem_euclid(TAU);
            da.total_cmp(&db)
        })
    };
    let others_back = |t: usize, hitter: usize| {
        (0..4)
            .filter(|&j| j != hitter && st.m[t][j].alive)
            .all(|j| st.dist(t, j) > reach(cfg))
    };
    let mut sighting = Sighting::default();
    let mut run: Vec<(usize, usize)> = Vec::new();
    let mut flush = |run: &mut Vec<(usize, usize)>| {
        if run.len() >= TURNS_MIN_HITS {
            for &(t, k) in run.iter() {
                if !sighting.slots.contains(&(k as u8)) {
                    sighting.slots.push(k as u8);
                }
                sighting.moments.push((t as u32, k as u8));
            }
        }
        run.clear();
    };
    for &(t, k) in &contacts {
        let continues = run.last().is_some_and(|&(t0, k0)| {
            k != k0
                && (t - t0) as u32 <= TURNS_MAX_GAP
                && !st.respawn[t0..t].iter().any(|&r| r)
                && next_ccw(t0, k0) == Some(k)
                && others_back(t, k)
        });
        if !continues {
            flush(&mut run);
        }
        // A run starts at any hit (the first attacker only needs the others to wait).
        if run.is_empty() && !others_back(t, k) {
            continue;
        }
        run.push((t, k));
    }
    flush(&mut run);
    sighting.slots.sort_unstable();
    (!sighting.slots.is_empty()).then_some(sighting)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Fixed curved path: over at least [`ARC_MIN_STEPS`] controlled steps, the monster's turn and
/// speed per step stay within [`ARC_TURN_TOL_SHARE`] of the top turn rate and
/// [`ARC_SPEED_TOL_SHARE`] of the top speed of their medians in [`ARC_SHARE`] of its steps,
/// whatever happens (bat hits, the fighter's moves), with a median turn of at least
/// [`ARC_MIN_TURN_SHARE`] of the top rate (a curve) and a median speed of at least
/// [`ARC_MIN_SPEED_SHARE`] of the top (it travels it); and it does not react to being hit:
/// around no bat hit do the median turn and speed of its [`ARC_REACTION_STEPS`] controlled
/// steps before and after the hit (at least [`ARC_REACTION_MIN_STEPS`] each) differ by more
/// than those tolerances.
fn fixed_curved_path(st: &Steps, cfg: &BattleConfig) -> Option<Sighting> {
    let (w, v) = (cfg.turn_rate as f64, cfg.monster_speed as f64);
    per_monster((0..4).filter_map(|k| {
        let controlled: Vec<usize> = (0..st.n).filter(|&t| st.controlled(t, k)).collect();
        let steps: Vec<(f64, f64)> = controlled.iter().map(|&t| st.motion(t, k)).collect();
        if steps.len() < ARC_MIN_STEPS {
            return None;
        }
        let mut turns: Vec<f64> = steps.iter().map(|s| s.0).collect();
        let mut speeds: Vec<f64> = steps.iter().map(|s| s.1).collect();
        let (mt, ms) = (median(&mut turns), median(&mut speeds));
        if mt.abs() < ARC_MIN_TURN_SHARE * w || ms < ARC_MIN_SPEED_SHARE * v {
            return None;
        }
        let steady = steps
            .iter()
            .filter(|(dh, ds)| {
                (dh - mt).abs() <= ARC_TURN_TOL_SHARE * w
                    && (ds - ms).abs() <= ARC_SPEED_TOL_SHARE * v
            })
            .count();
        if (steady as f64) < ARC_SHARE * steps.len() as f64 {
            return None;
        }
        let reacts = (0..st.n).filter(|&h| st.m[h][k].bat_hit).any(|h| {
            let at = controlled.partition_point(|&t| t < h);
            let before = &steps[at.saturating_sub(ARC_REACTION_STEPS)..at];
            let after = &steps[at..(at + ARC_REACTION_STEPS).min(steps.len())];
            if before.len() < ARC_REACTION_MIN_STEPS || after.len() < ARC_REACTION_MIN_STEPS {
                return false;
            }
            let med = |s: &[(f64, f64)], f: fn(&(f64, f64)) -> f64| {
                median(&mut s.iter().map(f).collect::<Vec<_>>())
            };
            (med(before, |s| s.0) - med(after, |s| s.0)).abs() > ARC_TURN_TOL_SHARE * w
                || (med(before, |s| s.1) - med(after, |s| s.1)).abs() > ARC_SPEED_TOL_SHARE * v
        });
        (!reacts).then(|| (k, Vec::new()))
    }))
}

/// Mode switching: a monster driven by at least two modes, each in at least [`MODE_MIN_SHARE`]
/// of its alive steps, that switches at least [`MODE_MIN_SWITCHES`] times. The statistics of
/// every monster that has a mode in the trace come with it: how often it switches and how many
/// of its switches follow one of its events within [`SWITCH_EVENT_WINDOW`] steps, beside the
/// share of its steps that do by chance.
fn mode_switching(st: &Steps) -> (Option<Sighting>, Vec<ModeStats>) {
    let mut stats = Vec::new();
    let seen = per_monster((0..4).filter_map(|k| {
        let alive: Vec<usize> = (0..st.n)
            .filter(|&t| st.m[t][k].alive && st.m[t][k].mode.is_some())
            .collect();
        if alive.is_empty() {
            return None;
        }
        let mut counts = std::collections::BTreeMap::new();
        for &t in &alive {
            *counts.entry(st.m[t][k].mode).or_insert(0usize) += 1;
        }
        // Its events: a bat hit taken, a contact hit dealt, a respawn, a teammate's death.
        let event = |t: usize| {
            let m = &st.m[t][k];
            m.bat_hit || m.contact || st.respawn[t] || (0..4).any(|j| j != k && st.m[t][j].died)
        };
        let after_event = |t: usize| {
            (t.saturating_sub(SWITCH_EVENT_WINDOW as usize)..t).any(|u| u < st.n && event(u))
        };
        let switch_steps: Vec<usize> = alive
            .windows(2)
            .filter(|w| w[1] == w[0] + 1 && st.m[w[1]][k].mode != st.m[w[0]][k].mode)
            .map(|w| w[1])
            .collect();
        let switches = switch_steps.len();
        let aligned = switch_steps.iter().filter(|&&t| after_event(t)).count();
        let chance = alive.iter().filter(|&&t| after_event(t)).count();
        stats.push(ModeStats {
            slot: k as u8,
            modes: counts.len(),
            switches,
            switches_per_100: 100.0 * switches as f64 / alive.len() as f64,
            after_event: if switches > 0 {
                aligned as f64 / switches as f64
            } else {
                0.0
            },
            after_event_by_chance: chance as f64 / alive.len() as f64,
        });
        let driving = counts
            .values()
            .filter(|&&c| c as f64 >= MODE_MIN_SHARE * alive.len() as f64)
            .count();
        (driving >= 2 && switches >= MODE_MIN_SWITCHES).then(|| {
            (
                k,
                switch_steps
                    .iter()
                    .map(|&t| (t as u32, k as u8))
                    .collect::<Vec<_>>(),
            )
        })
    }));
    (seen, stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A trace that is not a whole Fight episode (Flight, no steps, a frame without its four
    /// monsters) shows nothing, and nothing panics on it.
    #[test]
    fn traces_that_are_not_whole_fight_episodes_show_nothing() {
        let cfg = BattleConfig::default();
        let mut t = Trace {
            task: "fight".into(),
            level_speed: 1.0,
            seed: 0,
            steps_run: 0,
            end: String::new(),
            frames: Vec::new(),
            objectives: Default::default(),
        };
        assert_eq!(census(&t, &cfg), EpisodeCensus::default());
        let frame = mmevo_systems::Frame {
            t: 0,
            opponent: mmevo_systems::OpponentFrame {
                x: 0.0,
                y: 0.0,
                heading: 0.0,
                hp: 50,
                knockback: 0,
                swing_phase: 0,
            },
            monsters: Vec::new(),
            events: Vec::new(),
        };
        t.frames = vec![frame.clone(), frame];
        assert_eq!(census(&t, &cfg), EpisodeCensus::default());
        t.task = "flight".into();
        assert_eq!(census(&t, &cfg), EpisodeCensus::default());
    }

    /// A frame of the synthetic traces below: the fighter at `fx` facing +x, monster 0 at `mx`
    /// facing it, the other monsters far off and still.
    fn frame(t: u32, fx: f32, mx: f32, knockback: u8, events: &[&str]) -> mmevo_systems::Frame {
        let monster =
            |slot: u8, x: f32, y: f32, heading: f32, knockback: u8| mmevo_systems::MonsterFrame {
                slot,
                alive: true,
                x,
                y,
                heading,
                hp: 50,
                knockback,
                inputs: None,
                outputs: None,
                mode: None,
            };
        let mut monsters = vec![monster(0, mx, 0.0, PI as f32, knockback)];
        monsters.extend((1..4).map(|s| monster(s, -1000.0, 1000.0 * s as f32, 0.0, 0)));
        mmevo_systems::Frame {
            t,
            opponent: mmevo_systems::OpponentFrame {
                x: fx,
                y: 0.0,
                heading: 0.0,
                hp: 50,
                knockback: 0,
                swing_phase: 0,
            },
            monsters,
            events: events
                .iter()
                .map(|k| mmevo_systems::TraceEvent {
                    kind: k.to_string(),
                    slot: Some(0),
                })
                .collect(),
        }
    }

    /// Two approaches of monster 0 from 80 away, the fighter moving `fighter_step` and the
    /// monster `monster_step` along +x each step; the bat hits it in the step that starts at a
    /// distance of at most `hit_at`, and it is knocked back to 80 away.
    fn approaches(fighter_step: f32, monster_step: f32, hit_at: f64) -> Trace {
        let (mut fx, mut mx) = (0.0f32, 80.0f32);
        let mut frames = Vec::new();
        for _ in 0..2 {
            while (mx - fx) as f64 > hit_at {
                frames.push(frame(frames.len() as u32, fx, mx, 0, &[]));
                fx += fighter_step;
                mx += monster_step;
            }
            frames.push(frame(frames.len() as u32, fx, mx, 0, &["bat_hit"]));
            mx = fx + 80.0;
            for k in (1..=5).rev() {
                frames.push(frame(frames.len() as u32, fx, mx, k, &[]));
            }
        }
        frames.push(frame(frames.len() as u32, fx, mx, 0, &[]));
        Trace {
            task: "fight".into(),
            level_speed: 1.0,
            seed: 0,
            steps_run: frames.len() as u32 - 1,
            end: "time".into(),
            frames,
            objectives: Default::default(),
        }
    }

    /// Rushing is a monster's own closing in: one that drives at the fighter and is batted is
    /// seen, also when the bat catches it in the step it crosses into the reach; one that backs
    /// away slower than the fighter pursues it, so the distance falls as fast, is not.
    #[test]
    fn aggressive_rushing_is_the_monsters_own_closing_in() {
        let cfg = BattleConfig::default();
        let rush = census(&approaches(0.0, -1.6, reach(&cfg)), &cfg);
        assert!(rush.has(Behaviour::AggressiveRushing), "{rush:?}");
        let edge = census(&approaches(0.0, -1.6, reach(&cfg) + 1.6), &cfg);
        assert!(edge.has(Behaviour::AggressiveRushing), "{edge:?}");
        let run_down = census(&approaches(2.0, 1.6, reach(&cfg)), &cfg);
        assert!(!run_down.has(Behaviour::AggressiveRushing), "{run_down:?}");
    }

    /// Three contact hits in counter-clockwise order around a standing fighter (slots 0, 1, 2
    /// at 0, 90 and 180 degrees), each hitter closing in for its hit while the others hold back
    /// 60 away; `respawn_at` puts a respawn between the first two hits.
    fn turns(respawn_at: Option<u32>) -> Trace {
        let hits = [(10u32, 0usize), (20, 1), (30, 2)];
        let frames = (0..=40u32)
            .map(|t| {
                let mut f = frame(t, 0.0, 0.0, 0, &[]);
                for (k, m) in f.monsters.iter_mut().enumerate() {
                    let a = k as f32 * std::f32::consts::FRAC_PI_2;
                    let d = if hits.contains(&(t, k)) { 15.0 } else { 60.0 };
                    (m.x, m.y, m.heading) = (d * a.cos(), d * a.sin(), a + std::f32::consts::PI);
                }
                if let Some(&(_, k)) = hits.iter().find(|h| h.0 == t) {
                    f.events.push(mmevo_systems::TraceEvent {
                        kind: "contact_hit".into(),
                        slot: Some(k as u8),
                    });
                }
                if respawn_at == Some(t) {
                    f.events.push(mmevo_systems::TraceEvent {
                        kind: "respawn".into(),
                        slot: None,
                    });
                }
                f
            })
            .collect();
        Trace {
            task: "fight".into(),
            level_speed: 0.0,
            seed: 0,
            steps_run: 40,
            end: "time".into(),
            frames,
            objectives: Default::default(),
        }
    }

    /// Turns taken counter-clockwise are seen; the same hits with a respawn between two of them
    /// (every monster back in its slot, a new fight) are not one run of turns.
    #[test]
    fn taking_turns_is_not_carried_across_a_respawn() {
        let cfg = BattleConfig::default();
        let seen = census(&turns(None), &cfg);
        assert!(seen.has(Behaviour::TakingTurns), "{seen:?}");
        let split = census(&turns(Some(15)), &cfg);
        assert!(!split.has(Behaviour::TakingTurns), "{split:?}");
    }
}
