//! NSGA-II selection (spec: `evolution.md`, "Selection"): fast non-dominated sort, crowding
//! distance, (mu + lambda) survival and the crowded binary-tournament comparison.
//!
//! Conventions shared by every function here:
//!
//! - Objectives are always **maximised**. A point is a row of `m` values in a flat, row-major
//!   slice ([`Points`]).
//! - Only objectives `j` with `active[j] == true` count, in dominance and in crowding distance
//!   (TUG switches objectives off). `a` dominates `b` when `a >= b` in every active objective and
//!   `a > b` in at least one, so identical points never dominate each other and share a front.
//! - **No active objective**: every point is in front 0 and every crowding distance is 0.
//! - **NaN** is worse than any number (even `-inf`) and equal to another NaN; `-0.0` equals `0.0`.
//!   In crowding distance a term that is not a number (from NaN or infinite values) adds nothing,
//!   so no distance is ever NaN.
//! - Every tie is broken by point index, so all results are deterministic.

use std::cmp::Ordering;

/// Objective vectors: `n` points of `m` objectives, row-major (`values[i * m + j]` is objective
/// `j` of point `i`). `m` must be at least 1 and divide `values.len()`.
#[derive(Clone, Copy, Debug)]
pub struct Points<'a> {
    pub values: &'a [f64],
    pub m: usize,
}

impl<'a> Points<'a> {
    /// Wraps `values` as points of `m` objectives.
    ///
    /// # Panics
    /// If `m == 0` or `values.len()` is not a multiple of `m`.
    pub fn new(values: &'a [f64], m: usize) -> Self {
        let points = Points { values, m };
        points.check();
        points
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.check();
        self.values.len() / self.m
    }

    /// True when there is no point.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Objective `j` of point `i`.
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.values[i * self.m + j]
    }

    fn check(&self) {
        assert!(self.m > 0, "points need at least one objective");
        assert!(
            self.values.len().is_multiple_of(self.m),
            "{} values do not make rows of {} objectives",
            self.values.len(),
            self.m
        );
    }

    /// Indices of the active objectives, checking the mask's length.
    fn active_columns(&self, active: &[bool]) -> Vec<usize> {
        self.check();
        assert_eq!(active.len(), self.m, "one `active` flag per objective");
        active
            .iter()
            .enumerate()
            .filter(|&(_, &a)| a)
            .map(|(j, _)| j)
            .collect()
    }
}

/// Order-preserving integer key of an objective value: larger value, larger key. NaN gets the
/// smallest key (worse than `-inf`), and `-0.0` the key of `0.0`.
#[inline]
fn key(x: f64) -> u64 {
    if x.is_nan() {
        return 0;
    }
    // `-0.0 + 0.0 == +0.0`, every other value is unchanged.
    let bits = (x + 0.0).to_bits();
    if bits >> 63 == 1 {
        !bits
    } else {
        bits | 1 << 63
    }
}

/// Front index (0 = first, non-dominated front) of every point, considering only objectives `j`
/// with `active[j] == true`. Identical points (in the active objectives) are in the same front.
///
/// Algorithm: **ENS-BS**, Efficient Non-dominated Sort with binary search (X. Zhang, Y. Tian,
/// R. Cheng, Y. Jin, "An Efficient Approach to Nondominated Sorting for Evolutionary
/// Multiobjective Optimization", IEEE Trans. Evolutionary Computation 19(2), 2015).
/// The points are presorted lexicographically (first active objective descending, then the next,
/// ...; ties by index), so a point can only be dominated by points before it. Runs of identical
/// points are collapsed to one representative, which takes the front for all of them (a point
/// equal to one already placed is not dominated by it). Each representative, in presort order,
/// goes to the first front none of whose members dominates it, found by binary search over the
/// fronts (if a front dominates the point, so does every earlier front). As every member comes
/// before the point in the presort, a member dominates it exactly when it is at least as large in
/// the active objectives after the first, and a member whose such "tail" is covered by a newer
/// member's can never decide a test, so each front keeps only the maxima of its tails:
///
/// - 4 or more active objectives: the front's tail maxima, scanned newest first (a covered
///   member is dropped when a new one joins). Worst case O(M N^2), as for ENS-BS itself.
/// - 3 active objectives: the tail maxima form a 2-D staircase (ascending in the second
///   objective, descending in the third), kept sorted, so the test against a front is one binary
///   search: O(N log^2 N) comparisons (plus moving staircase entries on insertion).
/// - 2 active objectives: the staircase is the front's newest member alone, and the newest
///   members' second objectives fall from front to front: an O(N log N) sweep.
/// - 1 active objective: the front is the number of distinct larger values; none: front 0.
///
/// # Panics
/// If `points` is malformed or `active.len() != points.m`.
pub fn non_dominated_sort(points: Points, active: &[bool]) -> Vec<u32> {
    let cols = points.active_columns(active);
    let n = points.len();
    let d = cols.len();
    if d == 0 || n == 0 {
        return vec![0; n];
    }
    assert!(u32::try_from(n).is_ok(), "at most u32::MAX points");

    // Keys of the active objectives, row-major, then the lexicographic presort.
    let mut keys = Vec::with_capacity(n * d);
    for row in points.values.chunks_exact(points.m) {
        keys.extend(cols.iter().map(|&j| key(row[j])));
    }
    let row = |i: u32| &keys[i as usize * d..(i as usize + 1) * d];
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_unstable_by(|&a, &b| row(b).cmp(row(a)).then(a.cmp(&b)));

    // Distinct rows in presort order, stored contiguously; `group[i]` is the distinct row of the
    // point `order[i]`.
    let mut uniq: Vec<u64> = Vec::with_capacity(n * d);
    let mut group: Vec<u32> = Vec::with_capacity(n);
    for (i, &p) in order.iter().enumerate() {
        if i == 0 || row(p) != row(order[i - 1]) {
            uniq.extend_from_slice(row(p));
        }
        group.push((uniq.len() / d - 1) as u32);
    }

    let uniq_ranks = match d {
        1 => (0..(uniq.len() as u32)).collect(),
        2 => sweep_2d(&uniq),
        3 => ens_bs_3d(&uniq),
        _ => ens_bs(&uniq, d),
    };

    let mut ranks = vec![0; n];
    for (&p, &g) in order.iter().zip(&group) {
        ranks[p as usize] = uniq_ranks[g as usize];
    }
    ranks
}

/// Fronts of distinct 2-objective rows sorted lexicographically descending. A front's members
/// have rising second objectives, so an earlier row `q` (which is distinct, with a first
/// objective at least as large) dominates a row exactly when `q`'s second objective is at least
/// as large; testing a front reduces to testing its newest member, and the newest members'
/// second objectives do not rise from one front to the next.
fn sweep_2d(rows: &[u64]) -> Vec<u32> {
    let mut newest: Vec<u64> = Vec::new();
    rows.chunks_exact(2)
        .map(|r| {
            let y = r[1];
            let k = newest.partition_point(|&last| last >= y);
            match newest.get_mut(k) {
                Some(last) => *last = y,
                None => newest.push(y),
            }
            k as u32
        })
        .collect()
}

/// ENS-BS on distinct 3-objective rows sorted lexicographically descending. An earlier row
/// dominates a later one exactly when it is at least as large in objectives 1 and 2, so a front
/// dominates a row exactly when the 2-D maxima of its members in those two objectives (a
/// staircase: ascending in objective 1, descending in 2) do; the test is one binary search.
fn ens_bs_3d(rows: &[u64]) -> Vec<u32> {
    let mut stairs: Vec<Vec<(u64, u64)>> = Vec::new();
    rows.chunks_exact(3)
        .map(|r| {
            let (y, z) = (r[1], r[2]);
            let k = first_front_not_dominating(&stairs, |s| {
                // The first step at or right of `y` has the largest objective 2 of those.
                let i = s.partition_point(|&(a, _)| a < y);
                i < s.len() && s[i].1 >= z
            });
            if k == stairs.len() {
                stairs.push(Vec::new());
            }
            // Replace the steps that (y, z) dominates: just left of `y`, with objective 2 <= z.
            let s = &mut stairs[k];
            let end = s.partition_point(|&(a, _)| a <= y);
            let start = s[..end].partition_point(|&(_, b)| b > z);
            s.splice(start..end, std::iter::once((y, z)));
            k as u32
        })
        .collect()
}

/// ENS-BS on distinct rows of `d >= 4` keys sorted lexicographically descending. An earlier row
/// dominates a later one exactly when it is at least as large in objectives `1..d` (the first is
/// at least as large by the presort, and the rows differ), so each front stores only those
/// `d - 1` trailing keys, contiguously, of its members not covered by a newer member, and is
/// scanned newest first.
fn ens_bs(rows: &[u64], d: usize) -> Vec<u32> {
    match d {
        4 => ens_bs_fixed::<3>(rows),
        5 => ens_bs_fixed::<4>(rows),
        _ => {
            let t = d - 1;
            let mut fronts: Vec<Vec<u64>> = Vec::new();
            rows.chunks_exact(d)
                .map(|r| {
                    let tail = &r[1..];
                    let k = first_front_not_dominating(&fronts, |front| {
                        front
                            .chunks_exact(t)
                            .rev()
                            .any(|q| q.iter().zip(tail).all(|(a, b)| a >= b))
                    });
                    match fronts.get_mut(k) {
                        Some(front) => {
                            // Members whose tails `tail` covers can no longer decide a test.
                            let mut kept = 0;
                            for q in 0..front.len() / t {
                                let covered = (0..t).all(|j| front[q * t + j] <= tail[j]);
                                if !covered {
                                    front.copy_within(q * t..(q + 1) * t, kept * t);
                                    kept += 1;
                                }
                            }
                            front.truncate(kept * t);
                            front.extend_from_slice(tail);
                        }
                        None => fronts.push(tail.to_vec()),
                    }
                    k as u32
                })
                .collect()
        }
    }
}

/// [`ens_bs`] with the tail length `T = d - 1` known at compile time (a branch-free test).
fn ens_bs_fixed<const T: usize>(rows: &[u64]) -> Vec<u32> {
    let mut fronts: Vec<Vec<[u64; T]>> = Vec::new();
    rows.chunks_exact(T + 1)
        .map(|r| {
            let tail: [u64; T] = r[1..].try_into().expect("row of T + 1 keys");
            let k = first_front_not_dominating(&fronts, |front| {
                front
                    .iter()
                    .rev()
                    .any(|q| (0..T).fold(true, |all, j| all & (q[j] >= tail[j])))
            });
            match fronts.get_mut(k) {
                Some(front) => {
                    // Members whose tails `tail` covers can no longer decide a test.
                    front.retain(|q| !(0..T).fold(true, |all, j| all & (q[j] <= tail[j])));
                    front.push(tail);
                }
                None => fronts.push(vec![tail]),
            }
            k as u32
        })
        .collect()
}

/// The binary search of ENS-BS: the first front that does not dominate the row being placed.
/// `dominates(front)` is monotone over the fronts (if front `k` dominates the row, so does every
/// earlier front, by transitivity), true then false.
fn first_front_not_dominating<F>(fronts: &[F], dominates: impl Fn(&F) -> bool) -> usize {
    let (mut lo, mut hi) = (0, fronts.len());
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if dominates(&fronts[mid]) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Crowding distance of each member of `front` (indices into `points`), returned in the order
/// of `front`.
///
/// Per active objective the front is sorted ascending by that objective (NaN lowest; ties by
/// point index, then by position in `front`); the first and last get `f64::INFINITY`, and each
/// inner point adds `(next - previous) / (max - min)`, nothing when `max == min`. When
/// `max - min` is not finite (finite values more than `f64::MAX` apart, or an infinite end) the
/// term is computed from halved values, `(next / 2 - previous / 2) / (max / 2 - min / 2)`, so
/// an overflowing range does not make every term 0. A term that is not a number (NaN or
/// infinite values) adds nothing. With no active objective every distance is 0.
///
/// # Panics
/// If `points` is malformed, `active.len() != points.m` or an index is out of range.
pub fn crowding_distance(points: Points, front: &[usize], active: &[bool]) -> Vec<f64> {
    let cols = points.active_columns(active);
    let mut out = vec![0.0; front.len()];
    crowding_into(points, front, &cols, &mut out, &mut Vec::new());
    out
}

/// Adds the crowding distances of `front` into `out` (zeroed by the caller); `buf` is scratch.
fn crowding_into(
    points: Points,
    front: &[usize],
    cols: &[usize],
    out: &mut [f64],
    buf: &mut Vec<(u64, usize, usize)>,
) {
    let f = front.len();
    if f == 0 {
        return;
    }
    for &j in cols {
        buf.clear();
        buf.extend(
            front
                .iter()
                .enumerate()
                .map(|(pos, &i)| (key(points.get(i, j)), i, pos)),
        );
        buf.sort_unstable();
        out[buf[0].2] = f64::INFINITY;
        out[buf[f - 1].2] = f64::INFINITY;
        let value = |e: &(u64, usize, usize)| points.get(e.1, j);
        let range = value(&buf[f - 1]) - value(&buf[0]);
        // Skips `max == min` and a NaN minimum.
        if range.is_nan() || range <= 0.0 {
            continue;
        }
        if range.is_finite() {
            for w in buf.windows(3) {
                let term = (value(&w[2]) - value(&w[0])) / range;
                if !term.is_nan() {
                    out[w[1].2] += term;
                }
            }
        } else {
            // `max - min` overflowed (finite values more than `f64::MAX` apart) or an end is
            // infinite: the same ratio from halved values, whose differences cannot overflow.
            // With an infinite end this adds what the branch above adds (0, or nothing for
            // NaN); only finite ends more than `f64::MAX` apart get other (now right) terms.
            let range = value(&buf[f - 1]) / 2.0 - value(&buf[0]) / 2.0;
            for w in buf.windows(3) {
                let term = (value(&w[2]) / 2.0 - value(&w[0]) / 2.0) / range;
                if !term.is_nan() {
                    out[w[1].2] += term;
                }
            }
        }
    }
}

/// Members of every front, grouped: front `r` is `members[starts[r]..starts[r + 1]]`, ascending
/// point indices.
fn group_fronts(ranks: &[u32]) -> (Vec<usize>, Vec<usize>) {
    let fronts = ranks.iter().map(|&r| r as usize + 1).max().unwrap_or(0);
    let mut starts = vec![0; fronts + 1];
    for &r in ranks {
        starts[r as usize + 1] += 1;
    }
    for r in 0..fronts {
        starts[r + 1] += starts[r];
    }
    let mut next = starts.clone();
    let mut members = vec![0; ranks.len()];
    for (i, &r) in ranks.iter().enumerate() {
        members[next[r as usize]] = i;
        next[r as usize] += 1;
    }
    (members, starts)
}

/// Descending crowding distance, then ascending index.
fn by_crowding(a: (f64, usize), b: (f64, usize)) -> Ordering {
    b.0.total_cmp(&a.0).then(a.1.cmp(&b.1))
}

/// (mu + lambda) survival: keeps `k` points (all of them when `k >= n`), filling front by front
/// and splitting the last front needed by crowding distance (computed over that whole front),
/// largest first, ties by lower index. Returns the kept indices ordered by (rank, descending
/// crowding, index). Deterministic.
///
/// # Panics
/// If `points` is malformed or `active.len() != points.m`.
pub fn survival(points: Points, active: &[bool], k: usize) -> Vec<usize> {
    let cols = points.active_columns(active);
    let ranks = non_dominated_sort(points, active);
    let (members, starts) = group_fronts(&ranks);
    let k = k.min(ranks.len());
    let mut kept = Vec::with_capacity(k);
    let mut crowd = Vec::new();
    let mut scored = Vec::new();
    let mut buf = Vec::new();
    for w in starts.windows(2) {
        if kept.len() == k {
            break;
        }
        let front = &members[w[0]..w[1]];
        crowd.clear();
        crowd.resize(front.len(), 0.0);
        crowding_into(points, front, &cols, &mut crowd, &mut buf);
        scored.clear();
        scored.extend(crowd.iter().copied().zip(front.iter().copied()));
        let take = front.len().min(k - kept.len());
        if take < scored.len() {
            scored.select_nth_unstable_by(take - 1, |&a, &b| by_crowding(a, b));
            scored.truncate(take);
        }
        scored.sort_unstable_by(|&a, &b| by_crowding(a, b));
        kept.extend(scored.iter().map(|&(_, i)| i));
    }
    kept
}

/// Rank (0-based front) and crowding distance of every point, for reporting; each point's
/// crowding is computed within its own front.
///
/// # Panics
/// If `points` is malformed or `active.len() != points.m`.
pub fn rank_and_crowding(points: Points, active: &[bool]) -> (Vec<u32>, Vec<f64>) {
    let cols = points.active_columns(active);
    let ranks = non_dominated_sort(points, active);
    let (members, starts) = group_fronts(&ranks);
    let mut crowding = vec![0.0; ranks.len()];
    let mut crowd = Vec::new();
    let mut buf = Vec::new();
    for w in starts.windows(2) {
        let front = &members[w[0]..w[1]];
        crowd.clear();
        crowd.resize(front.len(), 0.0);
        crowding_into(points, front, &cols, &mut crowd, &mut buf);
        for (&i, &c) in front.iter().zip(&crowd) {
            crowding[i] = c;
        }
    }
    (ranks, crowding)
}

/// Binary tournament on (rank, crowding): the index of the winner of `a` against `b`. Lower rank
/// wins, then larger crowding distance (compared with [`f64::total_cmp`]), then lower index.
///
/// # Panics
/// If `a` or `b` is out of range of `rank` or `crowding`.
pub fn crowded_compare(rank: &[u32], crowding: &[f64], a: usize, b: usize) -> usize {
    let order = rank[a]
        .cmp(&rank[b])
        .then(crowding[b].total_cmp(&crowding[a]))
        .then(a.cmp(&b));
    if order == Ordering::Greater { b } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    // ---- Reference implementations: plain, textbook, independent of the code above. ----

    /// `a` at least as good as `b`, NaN worse than any number.
    fn ref_ge(a: f64, b: f64) -> bool {
        b.is_nan() || (!a.is_nan() && a >= b)
    }

    /// `a` strictly better than `b`, NaN worse than any number.
    fn ref_gt(a: f64, b: f64) -> bool {
        !a.is_nan() && (b.is_nan() || a > b)
    }

    fn ref_dominates(p: Points, a: usize, b: usize, active: &[bool]) -> bool {
        let mut better = false;
        for j in (0..p.m).filter(|&j| active[j]) {
            if !ref_ge(p.get(a, j), p.get(b, j)) {
                return false;
            }
            better |= ref_gt(p.get(a, j), p.get(b, j));
        }
        better
    }

    /// Deb's fast-non-dominated-sort (NSGA-II, 2002), plain: O(M N^2).
    fn ref_sort(p: Points, active: &[bool]) -> Vec<u32> {
        let n = p.len();
        let mut dominated: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut count = vec![0usize; n];
        for a in 0..n {
            for b in 0..n {
                if ref_dominates(p, a, b, active) {
                    dominated[a].push(b);
                } else if ref_dominates(p, b, a, active) {
                    count[a] += 1;
                }
            }
        }
        let mut rank = vec![0u32; n];
        let mut current: Vec<usize> = (0..n).filter(|&i| count[i] == 0).collect();
        let mut r = 0;
        while !current.is_empty() {
            let mut next = Vec::new();
            for &a in &current {
                rank[a] = r;
                for &b in &dominated[a] {
                    count[b] -= 1;
                    if count[b] == 0 {
                        next.push(b);
                    }
                }
            }
            r += 1;
            current = next;
        }
        rank
    }

    /// NaN lowest, then numeric order (-0 == 0).
    fn ref_cmp(a: f64, b: f64) -> Ordering {
        match (a.is_nan(), b.is_nan()) {
            (true, true) => Ordering::Equal,
            (true, false) => Ordering::Less,
            (false, true) => Ordering::Greater,
            _ => a.partial_cmp(&b).unwrap(),
        }
    }

    /// Crowding distance straight from the spec, in the order of `front`.
    fn ref_crowding(p: Points, front: &[usize], active: &[bool]) -> Vec<f64> {
        let mut dist = vec![0.0; front.len()];
        for j in (0..p.m).filter(|&j| active[j]) {
            let mut pos: Vec<usize> = (0..front.len()).collect();
            pos.sort_by(|&a, &b| {
                ref_cmp(p.get(front[a], j), p.get(front[b], j))
                    .then(front[a].cmp(&front[b]))
                    .then(a.cmp(&b))
            });
            let last = pos.len() - 1;
            dist[pos[0]] = f64::INFINITY;
            dist[pos[last]] = f64::INFINITY;
            let min = p.get(front[pos[0]], j);
            let max = p.get(front[pos[last]], j);
            if min.is_nan() || max == min {
                continue;
            }
            // Halved values when `max - min` overflows (as the spec of `crowding_distance`).
            let h = if (max - min).is_finite() { 1.0 } else { 0.5 };
            for s in 1..last {
                let term = (h * p.get(front[pos[s + 1]], j) - h * p.get(front[pos[s - 1]], j))
                    / (h * max - h * min);
                if !term.is_nan() {
                    dist[pos[s]] += term;
                }
            }
        }
        dist
    }

    /// Reference survival: whole fronts from the reference sort, last one split by crowding.
    fn ref_survival(p: Points, active: &[bool], k: usize) -> Vec<usize> {
        let rank = ref_sort(p, active);
        let mut kept = Vec::new();
        let mut r = 0;
        while kept.len() < k.min(p.len()) {
            let front: Vec<usize> = (0..p.len()).filter(|&i| rank[i] == r).collect();
            let dist = ref_crowding(p, &front, active);
            let mut by: Vec<(f64, usize)> = dist.into_iter().zip(front).collect();
            by.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap().then(a.1.cmp(&b.1)));
            let room = k - kept.len();
            kept.extend(by.iter().take(room).map(|&(_, i)| i));
            r += 1;
        }
        kept
    }

    // ---- Random inputs. ----

    /// `n * m` values: a small integer grid (many ties and duplicate points) or continuous.
    fn random_values(rng: &mut Pcg64Mcg, n: usize, m: usize) -> Vec<f64> {
        match rng.random_range(0..4) {
            0 => (0..n * m).map(|_| rng.random_range(0..3) as f64).collect(),
            1 => (0..n * m).map(|_| rng.random_range(-4..5) as f64).collect(),
            2 => {
                // Few distinct points, each repeated.
                let distinct: Vec<f64> = (0..m * rng.random_range(1..8))
                    .map(|_| rng.random_range(0..4) as f64)
                    .collect();
                let rows = distinct.len() / m;
                (0..n)
                    .flat_map(|_| {
                        let r = rng.random_range(0..rows);
                        distinct[r * m..(r + 1) * m].to_vec()
                    })
                    .collect()
            }
            _ => (0..n * m).map(|_| rng.random_range(-1.0..1.0)).collect(),
        }
    }

    fn random_mask(rng: &mut Pcg64Mcg, m: usize) -> Vec<bool> {
        (0..m).map(|_| rng.random_range(0..4) != 0).collect()
    }

    /// Replaces some values by NaN, infinities and signed zeros.
    fn sprinkle_specials(rng: &mut Pcg64Mcg, values: &mut [f64]) {
        const SPECIAL: [f64; 5] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0];
        for v in values.iter_mut() {
            if rng.random_range(0..6) == 0 {
                *v = SPECIAL[rng.random_range(0..SPECIAL.len())];
            }
        }
    }

    // ---- Dominance and fronts. ----

    #[test]
    fn fast_sort_matches_reference_on_grids_with_ties_and_duplicates_and_continuous_values() {
        let mut rng = Pcg64Mcg::seed_from_u64(1);
        for _ in 0..3000 {
            let n = rng.random_range(1..300);
            let m = rng.random_range(1..6);
            let values = random_values(&mut rng, n, m);
            let p = Points::new(&values, m);
            let all = vec![true; m];
            assert_eq!(
                non_dominated_sort(p, &all),
                ref_sort(p, &all),
                "m {m} values {values:?}"
            );
        }
    }

    #[test]
    fn fast_sort_matches_reference_with_random_active_masks() {
        let mut rng = Pcg64Mcg::seed_from_u64(2);
        for _ in 0..2000 {
            let n = rng.random_range(1..300);
            let m = rng.random_range(1..9);
            let values = random_values(&mut rng, n, m);
            let active = random_mask(&mut rng, m);
            let p = Points::new(&values, m);
            assert_eq!(
                non_dominated_sort(p, &active),
                ref_sort(p, &active),
                "{active:?}"
            );
        }
    }

    #[test]
    fn fast_sort_matches_reference_with_nan_infinities_and_signed_zeros() {
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        for _ in 0..1000 {
            let n = rng.random_range(1..200);
            let m = rng.random_range(1..6);
            let mut values = random_values(&mut rng, n, m);
            sprinkle_specials(&mut rng, &mut values);
            let active = random_mask(&mut rng, m);
            let p = Points::new(&values, m);
            assert_eq!(
                non_dominated_sort(p, &active),
                ref_sort(p, &active),
                "{values:?}"
            );
        }
    }

    #[test]
    fn fast_sort_matches_reference_on_many_fronts_of_anticorrelated_points() {
        // Points near a line/plane of constant sum: few dominations, large fronts; and points on a
        // chain: one point per front.
        let mut rng = Pcg64Mcg::seed_from_u64(4);
        for m in 2..6 {
            let mut values = Vec::new();
            for _ in 0..400 {
                let row: Vec<f64> = (0..m).map(|_| rng.random_range(0..20) as f64).collect();
                let s: f64 = row.iter().sum();
                values.extend(
                    row.iter()
                        .map(|x| x - s / m as f64 + rng.random_range(0..3) as f64),
                );
            }
            let p = Points::new(&values, m);
            let all = vec![true; m];
            assert_eq!(non_dominated_sort(p, &all), ref_sort(p, &all));
            let chain: Vec<f64> = (0..100).flat_map(|i| vec![-(i as f64); m]).collect();
            let ranks = non_dominated_sort(Points::new(&chain, m), &all);
            assert_eq!(ranks, (0..100).collect::<Vec<u32>>());
        }
    }

    #[test]
    fn domination_needs_one_strictly_better_objective() {
        let v = [
            1.0, 1.0, 1.0, // 0
            1.0, 1.0, 0.0, // 1: dominated by 0 (worse in one, equal elsewhere)
            2.0, 0.0, 0.0, // 2: trades off with 0
            1.0, 1.0, 1.0, // 3: equal to 0
        ];
        let ranks = non_dominated_sort(Points::new(&v, 3), &[true; 3]);
        assert_eq!(ranks, vec![0, 1, 0, 0]);
    }

    #[test]
    fn identical_points_share_a_front() {
        for m in 1..6 {
            let mut v = Vec::new();
            for i in 0..30 {
                v.extend(std::iter::repeat_n((i % 3) as f64, m));
            }
            let ranks = non_dominated_sort(Points::new(&v, m), &vec![true; m]);
            let want: Vec<u32> = (0..30).map(|i| 2 - (i % 3)).collect();
            assert_eq!(ranks, want, "m {m}");
        }
    }

    #[test]
    fn two_objective_fronts_by_hand() {
        let v = [
            3.0, 1.0, // 0: front 0
            1.0, 3.0, // 1: front 0
            2.0, 2.0, // 2: front 0
            2.0, 1.0, // 3: front 1 (by 0 and 2)
            1.0, 1.0, // 4: front 2 (by 3)
            1.0, 3.0, // 5: equal to 1, front 0
            0.0, 3.0, // 6: front 1 (by 1)
        ];
        let ranks = non_dominated_sort(Points::new(&v, 2), &[true, true]);
        assert_eq!(ranks, vec![0, 0, 0, 1, 2, 0, 1]);
    }

    #[test]
    fn single_active_objective_ranks_by_distinct_value() {
        let v = [5.0, 0.0, 3.0, 9.0, 5.0, 1.0, 3.0, 7.0];
        let ranks = non_dominated_sort(Points::new(&v, 2), &[true, false]);
        assert_eq!(ranks, vec![0, 1, 0, 1]);
        let ranks = non_dominated_sort(Points::new(&v, 2), &[false, true]);
        assert_eq!(ranks, vec![3, 0, 2, 1]);
    }

    #[test]
    fn nan_is_worse_than_any_number_and_negative_zero_equals_zero() {
        let v = [f64::NAN, f64::NEG_INFINITY, -0.0, 0.0, f64::NAN];
        let ranks = non_dominated_sort(Points::new(&v, 1), &[true]);
        assert_eq!(ranks, vec![2, 1, 0, 0, 2]);
        let v = [f64::NAN, 1.0, 0.0, 1.0, -0.0, 1.0];
        let ranks = non_dominated_sort(Points::new(&v, 2), &[true, true]);
        assert_eq!(ranks, vec![1, 0, 0]);
    }

    #[test]
    fn no_active_objective_puts_everything_in_front_zero_with_zero_crowding() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let p = Points::new(&v, 2);
        assert_eq!(non_dominated_sort(p, &[false, false]), vec![0, 0, 0]);
        assert_eq!(
            crowding_distance(p, &[0, 1, 2], &[false, false]),
            vec![0.0; 3]
        );
        assert_eq!(
            rank_and_crowding(p, &[false, false]),
            (vec![0; 3], vec![0.0; 3])
        );
        assert_eq!(survival(p, &[false, false], 2), vec![0, 1]);
    }

    #[test]
    fn empty_input_gives_empty_results() {
        let p = Points::new(&[], 3);
        assert!(non_dominated_sort(p, &[true; 3]).is_empty());
        assert!(crowding_distance(p, &[], &[true; 3]).is_empty());
        assert!(survival(p, &[true; 3], 5).is_empty());
        assert_eq!(rank_and_crowding(p, &[true; 3]), (vec![], vec![]));
    }

    // ---- Crowding distance. ----

    #[test]
    fn crowding_distance_by_hand() {
        // One front of 5 points in 2 objectives.
        #[rustfmt::skip]
        let v = [
            0.0, 10.0, // 0
            4.0, 6.0,  // 1
            1.0, 8.0,  // 2
            10.0, 0.0, // 3
            6.0, 3.0,  // 4
        ];
        let p = Points::new(&v, 2);
        // Objective 0 ascending: 0 (0), 2 (1), 1 (4), 4 (6), 3 (10); range 10.
        //   2: (4 - 0) / 10 = 0.4; 1: (6 - 1) / 10 = 0.5; 4: (10 - 4) / 10 = 0.6.
        // Objective 1 ascending: 3 (0), 4 (3), 1 (6), 2 (8), 0 (10); range 10.
        //   4: (6 - 0) / 10 = 0.6; 1: (8 - 3) / 10 = 0.5; 2: (10 - 6) / 10 = 0.4.
        let d = crowding_distance(p, &[0, 1, 2, 3, 4], &[true, true]);
        let want = [f64::INFINITY, 1.0, 0.8, f64::INFINITY, 1.2];
        for (got, want) in d.iter().zip(want) {
            assert!(got == &want || (got - want).abs() < 1e-12, "{d:?}");
        }
        // Only objective 1 active: 0.5, 0.4 and 0.6 for 1, 2 and 4.
        let d = crowding_distance(p, &[0, 1, 2, 3, 4], &[false, true]);
        assert_eq!(d, vec![f64::INFINITY, 0.5, 0.4, f64::INFINITY, 0.6]);
    }

    #[test]
    fn crowding_distance_is_returned_in_the_order_of_front() {
        let v = [0.0, 10.0, 4.0, 6.0, 1.0, 8.0, 10.0, 0.0, 6.0, 3.0];
        let p = Points::new(&v, 2);
        let d = crowding_distance(p, &[4, 3, 2, 1, 0], &[true, true]);
        assert_eq!(d[1], f64::INFINITY);
        assert_eq!(d[4], f64::INFINITY);
        assert!(
            (d[0] - 1.2).abs() < 1e-12 && (d[2] - 0.8).abs() < 1e-12 && (d[3] - 1.0).abs() < 1e-12
        );
    }

    #[test]
    fn crowding_extremes_are_infinite_and_inner_points_get_nothing_when_max_equals_min() {
        let v = [2.0, 2.0, 2.0, 2.0];
        let d = crowding_distance(Points::new(&v, 1), &[0, 1, 2, 3], &[true]);
        assert_eq!(d, vec![f64::INFINITY, 0.0, 0.0, f64::INFINITY]);
    }

    #[test]
    fn crowding_ties_are_broken_by_index() {
        // Ties at both ends: lowest index first among the minima, highest index last among the
        // maxima.
        let v = [1.0, 0.0, 1.0, 0.0, 0.5];
        let d = crowding_distance(Points::new(&v, 1), &[0, 1, 2, 3, 4], &[true]);
        // Ascending: 1 (0), 3 (0), 4 (0.5), 0 (1), 2 (1).
        assert_eq!(d, vec![1.0 - 0.5, f64::INFINITY, f64::INFINITY, 0.5, 1.0]);
    }

    #[test]
    fn crowding_is_never_nan() {
        let v = [f64::NAN, f64::INFINITY, 1.0, 2.0, f64::NEG_INFINITY, 3.0];
        let p = Points::new(&v, 1);
        let d = crowding_distance(p, &[0, 1, 2, 3, 4, 5], &[true]);
        assert!(d.iter().all(|x| !x.is_nan()), "{d:?}");
        // Ascending: 2 (1), 3 (2), 5 (3), 1 (inf); range inf: 3 adds 2 / inf = 0, 5 adds
        // (inf - 2) / inf = NaN, which is skipped.
        let d = crowding_distance(p, &[1, 2, 3, 5], &[true]);
        assert_eq!(d, vec![f64::INFINITY, f64::INFINITY, 0.0, 0.0]);
    }

    #[test]
    fn crowding_of_finite_values_more_than_f64_max_apart_does_not_overflow() {
        // `max - min` of objective a is 3.4e308, which overflows to infinity; the terms are
        // computed from halved values instead of all becoming 0.
        #[rustfmt::skip]
        let v = [
            1.7e308, 0.0,  // 0
            -1.7e308, 1.0, // 1
            0.0, 0.5,      // 2
            1e308, 0.2,    // 3
        ];
        let p = Points::new(&v, 2);
        let all = [true, true];
        let d = crowding_distance(p, &[0, 1, 2, 3], &all);
        // a ascending: 1, 2, 3, 0. Point 2: (1e308 + 1.7e308) / 3.4e308 = 27 / 34; point 3:
        // (1.7e308 - 0) / 3.4e308 = 0.5. b ascending: 0, 3, 2, 1. Point 3: (0.5 - 0) / 1;
        // point 2: (1 - 0.2) / 1.
        assert_eq!((d[0], d[1]), (f64::INFINITY, f64::INFINITY));
        assert!((d[2] - (27.0 / 34.0 + 0.8)).abs() < 1e-12, "{d:?}");
        assert!((d[3] - 1.0).abs() < 1e-12, "{d:?}");
        // The same in `rank_and_crowding` (one front) and in survival: the point with the
        // smaller distance is the one dropped.
        let (rank, crowd) = rank_and_crowding(p, &all);
        assert_eq!(rank, vec![0; 4]);
        assert_eq!(crowd, d);
        assert_eq!(survival(p, &all, 3), vec![0, 1, 2]);
        // Where objective a decides: b alone favours point 3 (0.95 against 0.9), a favours point
        // 2 by more.
        #[rustfmt::skip]
        let v = [
            1.7e308, 0.0,   // 0
            -1.7e308, 1.0,  // 1
            0.0, 0.95,      // 2
            1e308, 0.1,     // 3
        ];
        let p = Points::new(&v, 2);
        let d = crowding_distance(p, &[0, 1, 2, 3], &all);
        assert!((d[2] - (27.0 / 34.0 + 0.9)).abs() < 1e-12, "{d:?}");
        assert!((d[3] - 1.45).abs() < 1e-12, "{d:?}");
        assert_eq!(survival(p, &all, 3), vec![0, 1, 2]);
        // Minimised (negated) values overflow the same way.
        let neg: Vec<f64> = v.iter().map(|x| -x).collect();
        let d = crowding_distance(Points::new(&neg, 2), &[0, 1, 2, 3], &all);
        assert!((d[2] - (27.0 / 34.0 + 0.9)).abs() < 1e-12, "{d:?}");
        assert!((d[3] - 1.45).abs() < 1e-12, "{d:?}");
    }

    #[test]
    fn crowding_with_a_finite_range_is_bit_identical_to_the_plain_formula() {
        // The halved computation must not touch any front whose `max - min` is finite: every
        // distance equals, bit for bit, the plain `(next - previous) / (max - min)` sum, also for
        // values close to (but not more than `f64::MAX` apart) the f64 limits.
        // `ref_crowding` with a finite range is the plain formula (its halving factor is 1).
        let mut rng = Pcg64Mcg::seed_from_u64(11);
        for case in 0..2000 {
            let n = rng.random_range(1..60);
            let m = rng.random_range(1..5);
            // Values are within [-4, 4]: at 2.2e307 the range is at most 1.76e308, still finite.
            let scale = [1.0, 1e-300, 1e300, 2.2e307, 1e-320][case % 5];
            let values: Vec<f64> = random_values(&mut rng, n, m)
                .into_iter()
                .map(|x| x * scale)
                .collect();
            let active = random_mask(&mut rng, m);
            let p = Points::new(&values, m);
            let front: Vec<usize> = (0..rng.random_range(1..n + 1))
                .map(|_| rng.random_range(0..n))
                .collect();
            let got: Vec<u64> = crowding_distance(p, &front, &active)
                .iter()
                .map(|x| x.to_bits())
                .collect();
            let want: Vec<u64> = ref_crowding(p, &front, &active)
                .iter()
                .map(|x| x.to_bits())
                .collect();
            assert_eq!(got, want, "{values:?}");
        }
    }

    #[test]
    fn crowding_matches_reference() {
        let mut rng = Pcg64Mcg::seed_from_u64(5);
        for _ in 0..1000 {
            let n = rng.random_range(1..60);
            let m = rng.random_range(1..5);
            let mut values = random_values(&mut rng, n, m);
            if rng.random_range(0..4) == 0 {
                sprinkle_specials(&mut rng, &mut values);
            }
            let active = random_mask(&mut rng, m);
            let p = Points::new(&values, m);
            // Any subset of points in any order, repeats allowed.
            let front: Vec<usize> = (0..rng.random_range(1..n + 1))
                .map(|_| rng.random_range(0..n))
                .collect();
            let got = crowding_distance(p, &front, &active);
            let want = ref_crowding(p, &front, &active);
            assert_eq!(got.len(), want.len());
            for (g, w) in got.iter().zip(&want) {
                assert!(g == w || (g - w).abs() < 1e-12, "{got:?} {want:?}");
            }
        }
    }

    #[test]
    fn rank_and_crowding_uses_each_points_own_front() {
        let mut rng = Pcg64Mcg::seed_from_u64(6);
        for _ in 0..300 {
            let n = rng.random_range(1..150);
            let m = rng.random_range(1..5);
            let values = random_values(&mut rng, n, m);
            let active = random_mask(&mut rng, m);
            let p = Points::new(&values, m);
            let (rank, crowd) = rank_and_crowding(p, &active);
            assert_eq!(rank, ref_sort(p, &active));
            for r in 0..=rank.iter().copied().max().unwrap() {
                let front: Vec<usize> = (0..n).filter(|&i| rank[i] == r).collect();
                let want = ref_crowding(p, &front, &active);
                for (&i, w) in front.iter().zip(want) {
                    assert!(crowd[i] == w || (crowd[i] - w).abs() < 1e-12);
                }
            }
        }
    }

    // ---- Survival and tournament. ----

    #[test]
    fn survival_fills_front_by_front_and_splits_the_last_by_crowding() {
        #[rustfmt::skip]
        let v = [
            0.0, 10.0, // 0: front 0, inf
            4.0, 6.0,  // 1: front 0, 1.0
            1.0, 8.0,  // 2: front 0, 0.8
            10.0, 0.0, // 3: front 0, inf
            6.0, 3.0,  // 4: front 0, 1.2
            0.0, 0.0,  // 5: front 1
        ];
        let p = Points::new(&v, 2);
        let all = [true, true];
        assert_eq!(survival(p, &all, 6), vec![0, 3, 4, 1, 2, 5]);
        assert_eq!(survival(p, &all, 5), vec![0, 3, 4, 1, 2]);
        assert_eq!(survival(p, &all, 3), vec![0, 3, 4]);
        assert_eq!(survival(p, &all, 1), vec![0]);
        assert_eq!(survival(p, &all, 0), Vec::<usize>::new());
        assert_eq!(survival(p, &all, 100), vec![0, 3, 4, 1, 2, 5]);
    }

    #[test]
    fn survival_matches_reference() {
        let mut rng = Pcg64Mcg::seed_from_u64(7);
        for _ in 0..2000 {
            let n = rng.random_range(1..300);
            let m = rng.random_range(1..6);
            let mut values = random_values(&mut rng, n, m);
            if rng.random_range(0..8) == 0 {
                sprinkle_specials(&mut rng, &mut values);
            }
            let active = random_mask(&mut rng, m);
            let k = rng.random_range(0..n + 2);
            let p = Points::new(&values, m);
            assert_eq!(
                survival(p, &active, k),
                ref_survival(p, &active, k),
                "k {k} {active:?}"
            );
        }
    }

    #[test]
    fn nsga2_with_objective_inactive_selects_the_same_as_without_it() {
        let mut rng = Pcg64Mcg::seed_from_u64(8);
        for _ in 0..1000 {
            let n = rng.random_range(1..200);
            let m = rng.random_range(2..6);
            let values = random_values(&mut rng, n, m);
            let off = rng.random_range(0..m);
            let mut active = random_mask(&mut rng, m);
            active[off] = false;
            let removed: Vec<f64> = values
                .chunks_exact(m)
                .flat_map(|row| {
                    row.iter()
                        .enumerate()
                        .filter(|&(j, _)| j != off)
                        .map(|(_, &x)| x)
                })
                .collect();
            let mut active_removed = active.clone();
            active_removed.remove(off);
            let k = rng.random_range(0..n + 1);
            let with = survival(Points::new(&values, m), &active, k);
            let without = survival(Points::new(&removed, m - 1), &active_removed, k);
            assert_eq!(with, without);
            assert_eq!(
                rank_and_crowding(Points::new(&values, m), &active),
                rank_and_crowding(Points::new(&removed, m - 1), &active_removed)
            );
        }
    }

    #[test]
    fn selection_is_deterministic() {
        let mut rng = Pcg64Mcg::seed_from_u64(9);
        let values: Vec<f64> = (0..3 * 5000)
            .map(|_| rng.random_range(0..10) as f64)
            .collect();
        let p = Points::new(&values, 3);
        let first = survival(p, &[true; 3], 2500);
        for _ in 0..3 {
            assert_eq!(survival(p, &[true; 3], 2500), first);
        }
        let copy = values.clone();
        assert_eq!(survival(Points::new(&copy, 3), &[true; 3], 2500), first);
        assert_eq!(
            rank_and_crowding(p, &[true; 3]),
            rank_and_crowding(p, &[true; 3])
        );
    }

    #[test]
    fn crowded_compare_prefers_lower_rank_then_larger_crowding_then_lower_index() {
        let rank = [0, 1, 0, 0, 1];
        let crowd = [1.0, 5.0, 2.0, 1.0, f64::INFINITY];
        assert_eq!(crowded_compare(&rank, &crowd, 0, 1), 0);
        assert_eq!(crowded_compare(&rank, &crowd, 1, 0), 0);
        assert_eq!(crowded_compare(&rank, &crowd, 0, 2), 2);
        assert_eq!(crowded_compare(&rank, &crowd, 2, 0), 2);
        assert_eq!(crowded_compare(&rank, &crowd, 3, 0), 0);
        assert_eq!(crowded_compare(&rank, &crowd, 0, 3), 0);
        assert_eq!(crowded_compare(&rank, &crowd, 4, 1), 4);
        assert_eq!(crowded_compare(&rank, &crowd, 2, 2), 2);
    }

    /// Release timing: `cargo test --release --lib nsga2::tests::survival_timing -- --ignored
    /// --nocapture`.
    #[test]
    #[ignore]
    fn survival_timing_of_100000_random_points() {
        let mut rng = Pcg64Mcg::seed_from_u64(10);
        for m in [2, 3, 4] {
            let values: Vec<f64> = (0..m * 100_000).map(|_| rng.random::<f64>()).collect();
            let p = Points::new(&values, m);
            let active = vec![true; m];
            let mut best = f64::INFINITY;
            let mut best_sort = f64::INFINITY;
            for _ in 0..5 {
                let t = std::time::Instant::now();
                let kept = survival(p, &active, 50_000);
                best = best.min(t.elapsed().as_secs_f64());
                assert_eq!(kept.len(), 50_000);
                let t = std::time::Instant::now();
                let ranks = non_dominated_sort(p, &active);
                best_sort = best_sort.min(t.elapsed().as_secs_f64());
                std::hint::black_box(ranks);
            }
            println!(
                "m {m}: survival {:.1} ms, sort {:.1} ms",
                best * 1e3,
                best_sort * 1e3
            );
        }
        // Worst shape for the staircases: one big front of points on the plane x + y + z = 1.
        let values: Vec<f64> = (0..100_000)
            .flat_map(|_| {
                let (x, y) = (rng.random::<f64>(), rng.random::<f64>());
                let (x, y) = if x + y > 1.0 {
                    (1.0 - x, 1.0 - y)
                } else {
                    (x, y)
                };
                [x, y, 1.0 - x - y]
            })
            .collect();
        let t = std::time::Instant::now();
        let kept = survival(Points::new(&values, 3), &[true; 3], 50_000);
        println!(
            "m 3, points on a plane: survival {:.1} ms",
            t.elapsed().as_secs_f64() * 1e3
        );
        std::hint::black_box(kept);
    }
}
