//! A group of agents that share a network, activated together in many lanes: the scratch rows
//! of the think stage ([`GroupScratch`], [`GroupInputs`]), the choices read back from them
//! ([`Choices`]), and [`NetCode::activate_group`]. Each lane computes exactly what the scalar
//! activation of [`crate::rules::network`] computes for its agent (tested here).

use crate::fast::sense::{Inputs, WideInputs};
use crate::fast::wide::{NARROW, Path, WIDE};
use crate::rules::motion::sanitize;
use crate::rules::network::{LANES, NetCode};

/// The values of one group of agents that share a network, in rows of 8, 16, 24, 32, 40, 48 or 64
/// lanes (the fewest that hold the group), row `i` for node `i` (inputs first): up to sixteen whole
/// teams, lane `4 * g + slot` for slot `slot` of team `g` ([`GroupScratch::prepare`]), or up to
/// 64 monsters of any teams, one a lane ([`GroupScratch::prepare_lanes`]). Inputs and node
/// values are put in (inputs by a sense block, [`GroupScratch::put_team`],
/// [`GroupScratch::put_slots`]), the whole group is activated at once
/// ([`GroupScratch::activate`]) and the node values taken back ([`GroupScratch::take_team`],
/// [`GroupScratch::take_slot`]). Kept between calls so activations allocate nothing. The fused
/// think stage leaves the input rows alone: it senses every group into one set of shared rows
/// and activates it from there ([`GroupInputs`], [`GroupScratch::activate_from`]).
#[derive(Default)]
pub struct GroupScratch {
    /// Rows of 8 lanes (one AVX2 vector), for groups of one to eight lanes (one or two teams,
    /// or the last monsters of a network in a world).
    eight: Vec<[f32; 8]>,
    narrow: Vec<[f32; NARROW]>,
    middle: Vec<[f32; 2 * NARROW]>,
    three: Vec<[f32; 3 * NARROW]>,
    /// Rows of 24 lanes, for groups of 17 to 24 lanes (ten to twelve teams of a small batch).
    two_halves: Vec<[f32; 24]>,
    /// Rows of 40 lanes, for groups of 33 to 40 lanes (a network's ten teams of a 1,000-episode
    /// batch of the bench's 104 networks).
    forty: Vec<[f32; 40]>,
    wide: Vec<[f32; WIDE]>,
    /// Lanes of the rows in use (set by [`GroupScratch::prepare`]).
    width: usize,
}

/// The input rows of the think stage's groups, shared by all of them: each group is sensed
/// into them and activated from them in turn ([`GroupScratch::sense_into`],
/// [`GroupScratch::activate_from`]), lanes `0..` for the group's lanes, so they stay in the
/// core's cache, and no group's own input rows are written or read. 64 lanes a row whatever
/// the group's width, so every row is a constant stride from the next.
pub struct GroupInputs(Box<WideInputs>);

impl Default for GroupInputs {
    fn default() -> Self {
        GroupInputs(Box::new([[0.0; WIDE]; crate::base::N_INPUTS]))
    }
}

impl GroupInputs {
    /// The rows, 64 lanes of each input.
    #[inline]
    pub fn rows(&self) -> &WideInputs {
        &self.0
    }
}

/// `$body` with `$rows` bound to the rows of `$scratch` in use, whatever their width.
macro_rules! with_rows {
    ($scratch:expr, |$rows:ident| $body:expr) => {
        match $scratch.width {
            8 => {
                let $rows = &mut $scratch.eight;
                $body
            }
            w if w == NARROW => {
                let $rows = &mut $scratch.narrow;
                $body
            }
            w if w == 2 * NARROW => {
                let $rows = &mut $scratch.middle;
                $body
            }
            w if w == 3 * NARROW => {
                let $rows = &mut $scratch.three;
                $body
            }
            24 => {
                let $rows = &mut $scratch.two_halves;
                $body
            }
            40 => {
                let $rows = &mut $scratch.forty;
                $body
            }
            w if w == WIDE => {
                let $rows = &mut $scratch.wide;
                $body
            }
            _ => panic!("GroupScratch::prepare was not called"),
        }
    };
}

impl GroupScratch {
    /// Makes room for `teams` teams (1 to 16) of a network of `n_nodes` values. Rows left from
    /// an earlier group keep their values until overwritten; no lane of a team reads another's.
    pub fn prepare(&mut self, teams: usize, n_nodes: usize) {
        assert!(
            (1..=WIDE / LANES).contains(&teams),
            "1 to 16 teams, not {teams}"
        );
        self.prepare_lanes(teams * LANES, n_nodes);
    }

    /// The width of the rows that hold `lanes` lanes (1 to 64): the fewest of 8, 16, 24, 32,
    /// 40, 48 and 64.
    pub fn width_for(lanes: usize) -> usize {
        if lanes <= 8 {
            8
        } else if lanes <= NARROW {
            NARROW
        } else if lanes <= 24 {
            24
        } else if lanes <= 2 * NARROW {
            2 * NARROW
        } else if lanes <= 40 {
            40
        } else if lanes <= 3 * NARROW {
            3 * NARROW
        } else {
            WIDE
        }
    }

    /// The width of the rows in use (0 before [`GroupScratch::prepare_lanes`]).
    pub fn width(&self) -> usize {
        self.width
    }

    /// The bytes its rows take, all widths.
    pub fn bytes(&self) -> usize {
        4 * (self.eight.capacity() * 8
            + self.narrow.capacity() * NARROW
            + self.middle.capacity() * 2 * NARROW
            + self.three.capacity() * 3 * NARROW
            + self.two_halves.capacity() * 24
            + self.forty.capacity() * 40
            + self.wide.capacity() * WIDE)
    }

    /// Makes room for `lanes` lanes (1 to 64) of a network of `n_nodes` values, for monsters
    /// one a lane, whatever their teams ([`GroupScratch::put_slots`]).
    pub fn prepare_lanes(&mut self, lanes: usize, n_nodes: usize) {
        assert!((1..=WIDE).contains(&lanes), "1 to 64 lanes, not {lanes}");
        self.width = Self::width_for(lanes);
        with_rows!(self, |rows| if rows.len() < n_nodes {
            rows.resize(n_nodes, [0.0; _]);
        })
    }

    /// The rows `i` of `0..rows.len()` whose bit is set in `reads` (bit `i` for row `i`), in
    /// the `W` lanes from `4 * first_team` on: one sense block of up to `W / 4` teams (or `W`
    /// monsters), where the group's teams `first_team..` read them (lanes past the group's last
    /// team are overwritten too, and never read; lanes past the rows' width are dropped). The
    /// other rows keep what they held: the sense stage passes the inputs the network's links
    /// read, and nothing else reads input rows. (The think stage senses into shared rows
    /// instead, [`GroupScratch::sense_into`]; the tests put blocks in with this.)
    #[cfg(test)]
    pub fn put_block<const W: usize>(&mut self, first_team: usize, rows: &[[f32; W]], reads: u64) {
        let at = first_team * LANES;
        with_rows!(self, |dst| put_rows(dst, at, rows, reads))
    }

    /// `sense` given the `W` lanes from `4 * first_team` on of `inputs`, to write one sense
    /// block's inputs straight there ([`crate::fast::sense::battle_block_into_on`]), with no
    /// copy from a block's own rows into the group's rows; inputs the network
    /// does not read may be written too (nothing reads input rows but the links). Panics if
    /// the lanes do not fit in the width in use.
    #[inline(always)]
    pub fn sense_into<const W: usize>(
        &mut self,
        inputs: &mut GroupInputs,
        first_team: usize,
        sense: impl FnOnce(&mut Inputs<'_, W>),
    ) {
        let at = first_team * LANES;
        assert!(at + W <= self.width, "a block's lanes inside the group's");
        sense(&mut Inputs::new(&mut inputs.0, at))
    }

    /// [`GroupScratch::activate`] with the inputs read from lanes `0..` of `inputs`
    /// ([`crate::fast::wide::activate_split_on`]): the group's own input rows are neither read nor
    /// written. Each lane gets the bits it would get with the inputs in the group's rows.
    #[inline]
    pub fn activate_from(&mut self, path: Path, net: NetCode<'_>, inputs: &GroupInputs) {
        let (n_inputs, n_nodes, _, _) = net.layout();
        with_rows!(self, |rows| crate::fast::wide::activate_split_on(
            path,
            net,
            &inputs.0[..n_inputs],
            &mut rows[n_inputs..n_nodes]
        ))
    }

    /// Rows `from..from + rows.len()` of team `team`'s four lanes.
    #[inline]
    pub fn put_team(&mut self, team: usize, from: usize, rows: &[[f32; LANES]]) {
        with_rows!(self, |dst| put_lanes_of(dst, team, from, rows))
    }

    /// Rows `from..from + rows.len()` of team `team`'s four lanes, copied out.
    #[inline]
    pub fn take_team(&mut self, team: usize, from: usize, rows: &mut [[f32; LANES]]) {
        with_rows!(self, |src| take_lanes_of(src, team, from, rows))
    }

    /// Rows `from..from + rows.len()` of lane `lane`, into slot `slot` of a team's rows.
    #[inline]
    pub fn take_slot(&mut self, lane: usize, from: usize, rows: &mut [[f32; LANES]], slot: usize) {
        with_rows!(self, |src| {
            for (d, s) in rows.iter_mut().zip(&src[from..]) {
                d[slot] = s[lane];
            }
        })
    }

    /// Rows `from..from + rows.len()` of lanes `0, 1, ...` in turn, each from its slot of its
    /// team's rows (the items of `lanes`), with the width of the rows settled once, not lane by
    /// lane (docs/performance.md, "Living monsters only, in lanes").
    #[inline]
    pub fn put_slots<'r>(
        &mut self,
        from: usize,
        lanes: impl Iterator<Item = (&'r [[f32; LANES]], usize)>,
    ) {
        with_rows!(self, |dst| {
            for (lane, (rows, slot)) in lanes.enumerate() {
                for (d, s) in dst[from..].iter_mut().zip(rows) {
                    d[lane] = s[slot];
                }
            }
        })
    }

    /// [`GroupScratch::put_team`] for teams `0, 1, ...` in turn, one set of rows each.
    #[inline]
    pub fn put_teams<'r>(&mut self, from: usize, teams: impl Iterator<Item = &'r [[f32; LANES]]>) {
        with_rows!(self, |dst| {
            for (team, rows) in teams.enumerate() {
                put_lanes_of(dst, team, from, rows);
            }
        })
    }

    /// [`GroupScratch::take_team`] for teams `0, 1, ...` in turn, one set of rows each.
    #[inline]
    pub fn take_teams<'r>(
        &mut self,
        from: usize,
        teams: impl Iterator<Item = &'r mut [[f32; LANES]]>,
    ) {
        with_rows!(self, |src| {
            for (team, rows) in teams.enumerate() {
                take_lanes_of(src, team, from, rows);
            }
        })
    }

    /// One activation of `net` in every lane ([`crate::fast::wide::activate_on`] on `path`): each
    /// lane computes exactly what [`NetCode::activate`] computes for it, from the inputs and
    /// node values in its rows.
    #[inline]
    pub fn activate(&mut self, path: Path, net: NetCode<'_>) {
        let (_, n_nodes, _, _) = net.layout();
        with_rows!(self, |rows| crate::fast::wide::activate_on(
            path,
            net,
            &mut rows[..n_nodes]
        ))
    }
}

/// What each lane's monster of an activated group does ([`GroupScratch::choose`]): its mode,
/// its turn and thrust sanitised ([`sanitize`]), and how many of the two were not
/// finite.
pub struct Choices {
    pub mode: [u8; WIDE],
    pub turn: [f32; WIDE],
    pub thrust: [f32; WIDE],
    pub bad: [u8; WIDE],
}

impl Default for Choices {
    fn default() -> Self {
        Choices {
            mode: [0; WIDE],
            turn: [0.0; WIDE],
            thrust: [0.0; WIDE],
            bad: [0; WIDE],
        }
    }
}

impl GroupScratch {
    /// Every lane's choice after [`GroupScratch::activate`], as the think stage makes it one
    /// monster at a time ([`NetCode::draw_mode`], [`NetCode::mode_outputs`], sanitised), for a
    /// network whose mode needs no draw and no task: preference arbitration, or a single mode.
    /// Returns false (and leaves `out` as it was) for the others: softmax or multitask
    /// arbitration with several modes.
    pub fn choose(&self, net: NetCode<'_>, out: &mut Choices) -> bool {
        if !net.group_chooses() {
            return false;
        }
        match self.width {
            8 => choose_rows(&self.eight, net, out),
            w if w == NARROW => choose_rows(&self.narrow, net, out),
            w if w == 2 * NARROW => choose_rows(&self.middle, net, out),
            w if w == 3 * NARROW => choose_rows(&self.three, net, out),
            24 => choose_rows(&self.two_halves, net, out),
            40 => choose_rows(&self.forty, net, out),
            w if w == WIDE => choose_rows(&self.wide, net, out),
            _ => panic!("GroupScratch::prepare was not called"),
        }
        true
    }
}

#[cfg(test)]
impl GroupScratch {
    /// Every row of every width NaN: leftovers a test's group must not read.
    fn fill_nan(&mut self) {
        self.eight.iter_mut().for_each(|v| *v = [f32::NAN; _]);
        self.narrow.iter_mut().for_each(|v| *v = [f32::NAN; _]);
        self.middle.iter_mut().for_each(|v| *v = [f32::NAN; _]);
        self.three.iter_mut().for_each(|v| *v = [f32::NAN; _]);
        self.two_halves.iter_mut().for_each(|v| *v = [f32::NAN; _]);
        self.forty.iter_mut().for_each(|v| *v = [f32::NAN; _]);
        self.wide.iter_mut().for_each(|v| *v = [f32::NAN; _]);
    }
}

/// [`GroupScratch::choose`] on rows of `W` lanes: lane by lane, the mode with the highest
/// preference (ties: the lower mode; NaN never wins; no preference counts as 0), then its
/// outputs, sanitised.
#[inline]
fn choose_rows<const W: usize>(rows: &[[f32; W]], net: NetCode<'_>, out: &mut Choices) {
    let n_modes = net.0[2] as usize;
    if n_modes == 1 {
        // One mode: its outputs in every lane.
        let (t, th, _) = net.mode(0);
        let (turn, thrust) = (&rows[t], &rows[th]);
        for l in 0..W {
            let (t, bad_t) = sanitize(turn[l]);
            let (th, bad_th) = sanitize(thrust[l]);
            out.mode[l] = 0;
            out.turn[l] = t;
            out.thrust[l] = th;
            out.bad[l] = bad_t as u8 + bad_th as u8;
        }
        return;
    }
    // Several modes, in one pass: a mode takes a lane where its preference beats the best so
    // far (strictly, so ties go to the lower mode and NaN never wins), with its outputs. Where
    // none beats -inf, mode 0 drives.
    let mut best = [0u32; W];
    let mut best_pref = [f32::NEG_INFINITY; W];
    let (mut turn, mut thrust) = ([0.0f32; W], [0.0f32; W]);
    if n_modes > 0 {
        let (t, th, _) = net.mode(0);
        (turn, thrust) = (rows[t], rows[th]);
    }
    let zeros = [0.0f32; W];
    for m in 0..n_modes {
        let (t, th, pref) = net.mode(m);
        // No preference counts as 0.
        let p = pref.map_or(&zeros, |p| &rows[p]);
        let (t, th) = (&rows[t], &rows[th]);
        for l in 0..W {
            let take = p[l] > best_pref[l];
            best_pref[l] = if take { p[l] } else { best_pref[l] };
            best[l] = if take { m as u32 } else { best[l] };
            turn[l] = if take { t[l] } else { turn[l] };
            thrust[l] = if take { th[l] } else { thrust[l] };
        }
    }
    for l in 0..W {
        let (t, bad_t) = sanitize(turn[l]);
        let (th, bad_th) = sanitize(thrust[l]);
        out.mode[l] = best[l] as u8;
        out.turn[l] = t;
        out.thrust[l] = th;
        out.bad[l] = bad_t as u8 + bad_th as u8;
    }
}

/// `GroupScratch::put_block` on rows of `D` lanes: the lanes of `rows` past the rows' width
/// are lanes past the group's last, and are not copied.
#[cfg(test)]
fn put_rows<const W: usize, const D: usize>(
    dst: &mut [[f32; D]],
    at: usize,
    rows: &[[f32; W]],
    reads: u64,
) {
    let n = W.min(D.saturating_sub(at));
    let mut bits = reads;
    while bits != 0 {
        let i = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        if i >= rows.len() {
            break;
        }
        if n == W {
            dst[i][at..at + W].copy_from_slice(&rows[i]);
        } else {
            dst[i][at..at + n].copy_from_slice(&rows[i][..n]);
        }
    }
}

/// Rows `from..` of `dst`, team `team`'s four lanes, from `rows`.
#[inline(always)]
fn put_lanes_of<const W: usize>(
    dst: &mut [[f32; W]],
    team: usize,
    from: usize,
    rows: &[[f32; LANES]],
) {
    let at = team * LANES;
    for (d, s) in dst[from..].iter_mut().zip(rows) {
        d[at..at + LANES].copy_from_slice(s);
    }
}

/// Rows `from..` of `src`, team `team`'s four lanes, into `rows`.
#[inline(always)]
fn take_lanes_of<const W: usize>(
    src: &[[f32; W]],
    team: usize,
    from: usize,
    rows: &mut [[f32; LANES]],
) {
    let at = team * LANES;
    for (d, s) in rows.iter_mut().zip(&src[from..]) {
        d.copy_from_slice(&s[at..at + LANES]);
    }
}

impl<'a> NetCode<'a> {
    /// [`NetCode::activate_lanes`] for up to sixteen teams that share this network, in one
    /// many-lane activation ([`crate::fast::wide::activate_on`] on `path`, the same bits on every
    /// path): the teams' inputs and node values are gathered into `scratch`, lane `4 * g + slot`
    /// for team `g`, activated, and the node values scattered back. Each lane computes exactly
    /// what `activate` computes for it, so the bits are the same (tested); unused lanes compute
    /// from leftovers and are dropped. The input rows of `states` are left as they were: the
    /// inputs are read from `inputs`, never from the state.
    pub fn activate_group(
        self,
        path: Path,
        states: &mut [&mut [[f32; LANES]]],
        inputs: &[&[[f32; LANES]]],
        scratch: &mut GroupScratch,
    ) {
        let teams = states.len();
        assert!(inputs.len() == teams, "every team with its inputs");
        let (n_inputs, n_nodes, _, _) = self.layout();
        scratch.prepare(teams, n_nodes);
        for (g, (state, input)) in states.iter().zip(inputs).enumerate() {
            debug_assert_eq!(state.len(), n_nodes);
            scratch.put_team(g, 0, &input[..n_inputs]);
            scratch.put_team(g, n_inputs, &state[n_inputs..]);
        }
        scratch.activate(path, self);
        for (g, state) in states.iter_mut().enumerate() {
            scratch.take_team(g, n_inputs, &mut state[n_inputs..]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rules::network::tests::{compiled_random_networks, rng, three_modes, tiny};
    use crate::rules::network::{Arbitration, Lane};

    #[test]
    fn group_choices_are_each_lanes_own_choice() {
        use rand::Rng;
        let mut r = rng(41);
        let nets = [
            three_modes(Arbitration::Preference),
            tiny().compile(2).unwrap(),
            three_modes(Arbitration::Multitask),
            three_modes(Arbitration::Softmax { temperature: 1.0 }),
        ];
        let value = |r: &mut rand_pcg::Pcg64Mcg| match r.random_range(0..12) {
            0 => f32::NAN,
            1 => f32::INFINITY,
            2 => f32::NEG_INFINITY,
            // Ties: the same few values often.
            3..=5 => [0.25, -0.5, 1.0][r.random_range(0..3)],
            _ => r.random_range(-2.0..2.0),
        };
        let mut scratch = GroupScratch::default();
        let mut checked = 0;
        for case in 0..3_000 {
            let net = &nets[case % nets.len()];
            let code = net.code();
            let teams = 1 + case % 16;
            let n = net.n_nodes();
            scratch.prepare(teams, n);
            let states: Vec<Vec<[f32; LANES]>> = (0..teams)
                .map(|_| {
                    (0..n)
                        .map(|_| std::array::from_fn(|_| value(&mut r)))
                        .collect()
                })
                .collect();
            for (g, st) in states.iter().enumerate() {
                scratch.put_team(g, 0, st);
            }
            let mut c = Choices::default();
            let vector = scratch.choose(code, &mut c);
            assert_eq!(
                vector,
                case % nets.len() < 2,
                "which networks the group path takes"
            );
            if !vector {
                continue;
            }
            for (g, st) in states.iter().enumerate() {
                for slot in 0..LANES {
                    let lane = Lane(st, slot);
                    let mode = code.draw_mode(lane, 0, &mut rng(0));
                    let (t, th) = code.mode_outputs(lane, mode);
                    let ((t, bt), (th, bth)) = (sanitize(t), sanitize(th));
                    let l = LANES * g + slot;
                    assert_eq!(c.mode[l] as usize, mode, "case {case} lane {l}");
                    assert_eq!(
                        (c.turn[l].to_bits(), c.thrust[l].to_bits()),
                        (t.to_bits(), th.to_bits())
                    );
                    assert_eq!(c.bad[l], bt as u8 + bth as u8);
                    checked += 1;
                }
            }
        }
        assert!(checked > 10_000);
    }

    #[test]
    fn a_group_of_1_to_16_teams_gives_each_team_the_bits_of_its_own_activation() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(17);
        // Networks of different sizes, used in turn with one scratch, so stale rows of a larger
        // network or an earlier group would show.
        let nets = compiled_random_networks(&mut rng, 6, |k| (1 + 3 * k, 10 + 25 * k, 2 * k));
        let mut scratch = GroupScratch::default();
        for (case, teams) in (1..=16).chain((1..=16).rev()).enumerate() {
            let net = &nets[case % nets.len()];
            let code = NetCode(net.code_words());
            let n = net.n_nodes();
            let random = |rng: &mut rand_pcg::Pcg64Mcg| -> Vec<[f32; LANES]> {
                (0..n)
                    .map(|_| std::array::from_fn(|_| rng.random_range(-2.0..2.0)))
                    .collect()
            };
            let inputs: Vec<Vec<[f32; LANES]>> = (0..teams).map(|_| random(&mut rng)).collect();
            let mut grouped: Vec<Vec<[f32; LANES]>> =
                (0..teams).map(|_| random(&mut rng)).collect();
            let mut alone = grouped.clone();
            // Leftovers the group must not read.
            scratch.fill_nan();
            for _ in 0..2 {
                let mut states: Vec<&mut [[f32; LANES]]> =
                    grouped.iter_mut().map(|s| &mut s[..]).collect();
                let ins: Vec<&[[f32; LANES]]> = inputs.iter().map(|x| &x[..]).collect();
                code.activate_group(crate::fast::wide::path(), &mut states, &ins, &mut scratch);
                for (s, x) in alone.iter_mut().zip(&inputs) {
                    code.activate_lanes(s, x);
                }
                for (t, (g, a)) in grouped.iter().zip(&alone).enumerate() {
                    // The input rows are scratch (see `TeamState`); every node after them counts.
                    for node in net.n_inputs()..n {
                        for l in 0..LANES {
                            assert_eq!(
                                g[node][l].to_bits(),
                                a[node][l].to_bits(),
                                "{teams} teams: team {t} node {node} lane {l}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_group_of_monsters_one_a_lane_gives_each_living_slot_the_bits_of_its_own_activation() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(23);
        let nets = compiled_random_networks(&mut rng, 5, |k| (2 + 3 * k, 15 + 20 * k, 3 * k));
        let mut scratch = GroupScratch::default();
        let mut checked = 0u64;
        let mut widths = std::collections::BTreeSet::new();
        for case in 0..300 {
            let net = &nets[case % nets.len()];
            let code = NetCode(net.code_words());
            let (n, n_in) = (net.n_nodes(), net.n_inputs());
            let random = |rng: &mut rand_pcg::Pcg64Mcg| -> Vec<[f32; LANES]> {
                (0..n)
                    .map(|_| std::array::from_fn(|_| rng.random_range(-2.0..2.0)))
                    .collect()
            };
            // Teams with one to four living slots, as many as 64 lanes hold.
            let (mut teams, mut lanes) = (Vec::new(), Vec::new());
            while lanes.len() < 64 {
                let alive: Vec<usize> = (0..LANES).filter(|_| rng.random_bool(0.6)).collect();
                if alive.is_empty() || lanes.len() + alive.len() > 64 || rng.random_bool(0.1) {
                    if !alive.is_empty() || lanes.is_empty() {
                        break;
                    }
                    continue;
                }
                lanes.extend(alive.iter().map(|&s| (teams.len(), s)));
                teams.push((random(&mut rng), random(&mut rng)));
            }
            if lanes.is_empty() {
                continue;
            }
            // Leftovers the group must not read.
            scratch.fill_nan();
            let mut alone: Vec<Vec<[f32; LANES]>> = teams.iter().map(|t| t.1.clone()).collect();
            scratch.prepare_lanes(lanes.len(), n);
            widths.insert(scratch.width());
            // Each lane's inputs, as a sense block puts them: rows of sixteen lanes.
            for (c, chunk) in lanes.chunks(NARROW).enumerate() {
                let mut rows = vec![[f32::NAN; NARROW]; n_in];
                for (l, &(t, s)) in chunk.iter().enumerate() {
                    for (i, row) in rows.iter_mut().enumerate() {
                        row[l] = teams[t].0[i][s];
                    }
                }
                scratch.put_block(LANES * c, &rows, u64::MAX);
            }
            let states = lanes.iter().map(|&(t, s)| (&teams[t].1[n_in..], s));
            scratch.put_slots(n_in, states);
            scratch.activate(crate::fast::wide::path(), code);
            for (k, &(t, s)) in lanes.iter().enumerate() {
                scratch.take_slot(k, n_in, &mut teams[t].1[n_in..], s);
            }
            for (t, a) in alone.iter_mut().enumerate() {
                code.activate_lanes(a, &teams[t].0);
            }
            for &(t, s) in &lanes {
                let nodes = teams[t].1.iter().zip(&alone[t]).enumerate().skip(n_in);
                for (node, (grouped, own)) in nodes {
                    assert_eq!(
                        grouped[s].to_bits(),
                        own[s].to_bits(),
                        "case {case}: team {t} slot {s} node {node}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 40_000, "{checked}");
        // Every width of rows was used.
        assert_eq!(
            widths.into_iter().collect::<Vec<_>>(),
            [8, 16, 24, 32, 40, 48, 64]
        );
    }
}
