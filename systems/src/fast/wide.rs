//! Many lanes at a time, on the widest vectors this processor has.
//!
//! The kernels here are plain loops over `[f32; W]` (16 or 64 lanes), written so the compiler turns each loop
//! into vector instructions. Each is compiled three times: for AVX-512 with FMA (one 16-lane
//! vector), for AVX2 with FMA (two 8-lane vectors) and for the x86-64 baseline, SSE2 (four
//! 4-lane vectors; off x86-64, whatever the target has). [`path`] picks the widest the
//! processor runs, once, at run time.
//!
//! Every path gives the same bits: each lane does the scalar operations in the scalar order, and
//! IEEE addition, multiplication, division, comparison and fused multiply-add round the same on
//! every path (Rust never fuses a multiplication and an addition unless asked: the code asks
//! with `mul_add`, which the FMA paths run as one instruction and the baseline as a call to the
//! C library's `fmaf`, slower but with the same bits). The tests hold every path the processor
//! has to the scalar functions.

// Index loops over lanes are the form the compiler vectorises.
#![allow(clippy::needless_range_loop)]

use crate::rules::network::NetCode;

/// Lanes of the narrow kernel: four teams of four monsters.
pub const NARROW: usize = 16;
/// Lanes of the wide kernel: sixteen teams. Each node's sum and `tanh` are a chain of dependent
/// operations; sixteen lanes are one AVX-512 vector, so only with several vectors per chain
/// does the processor have independent work to overlap with the chain's latency.
pub const WIDE: usize = 64;

/// A kernel's compilation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Path {
    /// The target's baseline (SSE2 on x86-64).
    Baseline,
    /// AVX2 and FMA (x86-64 processors since 2013).
    Avx2,
    /// AVX-512 F (x86-64 server processors since 2017).
    Avx512,
}

impl Path {
    /// Every path, narrowest first.
    pub const ALL: [Path; 3] = [Path::Baseline, Path::Avx2, Path::Avx512];

    /// The path's name: `baseline`, `avx2` or `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Path::Baseline => "baseline",
            Path::Avx2 => "avx2",
            Path::Avx512 => "avx512",
        }
    }

    /// The path named `name` ([`Path::name`]), if this processor runs it; otherwise an error
    /// that says what is allowed.
    pub fn parse(name: &str) -> Result<Path, String> {
        let names: Vec<&str> = available_paths().iter().map(|p| p.name()).collect();
        match Path::ALL.into_iter().find(|p| p.name() == name) {
            Some(p) if runs(p) => Ok(p),
            Some(_) => Err(format!(
                "this processor does not run the {name} path; it runs: {}",
                names.join(", ")
            )),
            None => Err(format!(
                "unknown vector path {name:?}; allowed: baseline, avx2, avx512 (this processor runs: {})",
                names.join(", ")
            )),
        }
    }
}

/// Whether this processor runs `path`: every feature its functions are compiled with, which
/// for AVX2 is also FMA (enabled with it for the kernels' `mul_add`s), AVX and
/// SSE3 to SSE4.2, and for AVX-512 F also AVX2, FMA and F16C (the features rustc enables with
/// it). Detected once (`is_x86_feature_detected!`, which also checks that the operating system
/// saves the vector registers).
pub fn runs(path: Path) -> bool {
    static RUNS: std::sync::OnceLock<(bool, bool)> = std::sync::OnceLock::new();
    let (avx2, avx512) = *RUNS.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            let avx2 = has!("avx2")
                && has!("fma")
                && has!("avx")
                && has!("sse4.2")
                && has!("sse4.1")
                && has!("ssse3")
                && has!("sse3");
            let avx512 = avx2 && has!("avx512f") && has!("fma") && has!("f16c");
            (avx2, avx512)
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            (false, false)
        }
    });
    match path {
        Path::Baseline => true,
        Path::Avx2 => avx2,
        Path::Avx512 => avx512,
    }
}

/// The widest path this processor runs.
pub fn path() -> Path {
    *available_paths().last().unwrap_or(&Path::Baseline)
}

/// The paths this processor runs, narrowest first (for tests and benches).
pub fn available_paths() -> &'static [Path] {
    static PATHS: std::sync::OnceLock<Vec<Path>> = std::sync::OnceLock::new();
    PATHS.get_or_init(|| {
        [Path::Baseline, Path::Avx2, Path::Avx512]
            .into_iter()
            .filter(|&p| runs(p))
            .collect()
    })
}

/// The vector path the world's kernels run on ([`Path`]): the widest this processor has
/// unless the batch asks for another (`Batch::on_path`). Every path gives the same bits
/// (tested on whole batches), so this is only a matter of speed.
#[derive(bevy_ecs::prelude::Resource, Clone, Copy, Debug, PartialEq, Eq)]
pub struct Vectors(pub Path);

/// Defines `fn name(path: Path, args...) -> ret` that runs `body` compiled for `path`: the body
/// is compiled three times, as a function with AVX-512 F and FMA enabled, one with AVX2 and FMA
/// enabled, and the plain one, and the call takes the one `path` names if [`runs`] says the
/// processor has it, else the plain one. The body should be loops over lanes that the compiler vectorises
/// (inlined code only: a function it calls that is not inlined is compiled for the baseline).
macro_rules! multiversion {
    (
        $(#[$doc:meta])*
        $vis:vis fn $name:ident $(<const $g:ident: usize>)? ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$doc])*
        #[inline]
        $vis fn $name $(<const $g: usize>)? (path: $crate::fast::wide::Path, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,fma")]
                fn avx512 $(<const $g: usize>)? ($($arg: $ty),*) $(-> $ret)? $body
                #[target_feature(enable = "avx2,fma")]
                fn avx2 $(<const $g: usize>)? ($($arg: $ty),*) $(-> $ret)? $body
                if path == $crate::fast::wide::Path::Avx512 && $crate::fast::wide::runs(path) {
                    // SAFETY: `avx512` is safe code compiled with AVX-512 F and FMA (and the
                    // features rustc enables with them) on; calling it is sound exactly when the
                    // processor executes those instructions, which `runs` checked just above.
                    return unsafe { avx512 $(::<$g>)? ($($arg),*) };
                }
                if path == $crate::fast::wide::Path::Avx2 && $crate::fast::wide::runs(path) {
                    // SAFETY: as above, for AVX2, FMA and the features AVX2 implies.
                    return unsafe { avx2 $(::<$g>)? ($($arg),*) };
                }
            }
            let _ = path;
            $body
        }
    };
}
pub(crate) use multiversion;

/// [`crate::base::math::tanh`] of every lane: the Padé approximant of every lane's argument, then
/// the saturated and NaN lanes selected, with no branch, so the loop vectorises. The lanes that
/// keep the approximant (`|x| < 7`) do exactly the scalar operations, so they get its bits
/// (tested); the others may compute infinities or NaN there, which are never selected.
#[inline(always)]
pub fn tanh<const W: usize>(x: [f32; W]) -> [f32; W] {
    let mut out = [0.0f32; W];
    for l in 0..W {
        let v = x[l];
        // The approximant of the argument itself: lanes at or beyond 7, and NaN, select
        // another value below, so what it gives there (infinities, NaN) is never used.
        let r = crate::base::math::tanh_pade(v);
        let bits = v.to_bits();
        let a = f32::from_bits(bits & 0x7fff_ffff);
        if W.is_multiple_of(NARROW) {
            let saturated = 1.0f32.copysign(v);
            out[l] = if v.is_nan() {
                v
            } else if a >= 7.0 {
                saturated
            } else {
                r
            };
        } else {
            // The same selection with masks: written with branches, the compiler leaves this
            // loop scalar at 8 lanes (and the last 8 lanes of 24); at multiples of 16 lanes the
            // branches are faster than the masks (docs/performance.md, "`tanh`").
            let saturated = 1.0f32.to_bits() | (bits & 0x8000_0000);
            let keep = 0u32.wrapping_sub(u32::from(a < 7.0));
            let nan = 0u32.wrapping_sub(u32::from(v.is_nan()));
            let t = (r.to_bits() & keep) | (saturated & !keep);
            out[l] = f32::from_bits((bits & nan) | (t & !nan));
        }
    }
    out
}

/// [`NetCode::activate`] for `W` agents that share `net`, their node values interleaved in
/// `values[node][lane]` (the inputs already in place): every other node in order computes
/// `tanh(sum of weight * source value)`, the products summed in description order in each lane.
#[inline(always)]
fn activate_kernel<const W: usize>(net: NetCode<'_>, values: &mut [[f32; W]]) {
    let (n_inputs, n_nodes, starts, links) = net.layout();
    let values = &mut values[..n_nodes];
    if W == 2 * NARROW {
        return activate_halves::<W, NARROW, NARROW>(n_inputs, starts, links, values);
    }
    if W == 24 {
        return activate_halves::<W, NARROW, 8>(n_inputs, starts, links, values);
    }
    for (j, range) in starts.windows(2).enumerate() {
        let mut sum = [0.0f32; W];
        for pair in links[2 * range[0] as usize..2 * range[1] as usize].chunks_exact(2) {
            let w = f32::from_bits(pair[1]);
            let v = &values[pair[0] as usize];
            for l in 0..W {
                sum[l] = w.mul_add(v[l], sum[l]);
            }
        }
        values[n_inputs + j] = tanh(sum);
    }
}

/// `activate_kernel` for rows of `W = A + B` lanes worked as a part of `A` lanes and one of `B`
/// (32 as 16 + 16, 24 as 16 + 8): the same operations in each lane (so the same bits), written
/// so that the compiler keeps each part in whole vectors: it splits the plain loop over 32
/// lanes into vectors of 8, 4 and 2 lanes and spills them, and the plain loop over 24 lanes is
/// slower than this way with `tanh`'s masks. Worked in chunks of 16 lanes, the other widths
/// are no faster in the whole bench (docs/performance.md, "Rows of 8 to 64 lanes", "`tanh`"
/// and "Tried and not kept").
#[inline(always)]
fn activate_halves<const W: usize, const A: usize, const B: usize>(
    n_inputs: usize,
    starts: &[u32],
    links: &[u32],
    values: &mut [[f32; W]],
) {
    assert!(A + B == W, "the two parts make the row");
    for (j, range) in starts.windows(2).enumerate() {
        let mut lo = [0.0f32; A];
        let mut hi = [0.0f32; B];
        for pair in links[2 * range[0] as usize..2 * range[1] as usize].chunks_exact(2) {
            let w = f32::from_bits(pair[1]);
            let v = &values[pair[0] as usize];
            for l in 0..A {
                lo[l] = w.mul_add(v[l], lo[l]);
            }
            for l in 0..B {
                hi[l] = w.mul_add(v[A + l], hi[l]);
            }
        }
        let (lo, hi) = (tanh(lo), tanh(hi));
        let out = &mut values[n_inputs + j];
        out[..A].copy_from_slice(&lo);
        out[A..].copy_from_slice(&hi);
    }
}

/// `activate_kernel` with the inputs in rows of their own, 64 lanes wide whatever `W` (the
/// think stage's shared input rows, [`crate::rules::network::GroupInputs`]; lanes `0..W` are the
/// group's), and the other nodes in `nodes` (node `n_inputs + k` in `nodes[k]`): a link from
/// node `s` reads `inputs[s]` below `n_inputs`, else `nodes[s - n_inputs]`. The same operations
/// in the same order, so the same bits as `activate_kernel` with every row in one array.
#[inline(always)]
fn split_kernel<const W: usize>(net: NetCode<'_>, inputs: &[[f32; WIDE]], nodes: &mut [[f32; W]]) {
    let (n_inputs, _, starts, links) = net.layout();
    let inputs = &inputs[..n_inputs];
    if W == 2 * NARROW {
        return split_parts::<W, NARROW, NARROW, 0>(n_inputs, starts, links, inputs, nodes);
    }
    if W == 24 {
        return split_parts::<W, NARROW, 8, 0>(n_inputs, starts, links, inputs, nodes);
    }
    if W == 40 {
        return split_parts::<W, NARROW, NARROW, 8>(n_inputs, starts, links, inputs, nodes);
    }
    for (j, range) in starts.windows(2).enumerate() {
        let mut sum = [0.0f32; W];
        for pair in links[2 * range[0] as usize..2 * range[1] as usize].chunks_exact(2) {
            let w = f32::from_bits(pair[1]);
            let v = source::<W>(inputs, nodes, pair[0] as usize);
            for l in 0..W {
                sum[l] = w.mul_add(v[l], sum[l]);
            }
        }
        nodes[j] = tanh(sum);
    }
}

/// The `W` lanes of node `s` for `split_kernel`: an input's from `inputs`, another node's
/// from `nodes`.
#[inline(always)]
fn source<'a, const W: usize>(
    inputs: &'a [[f32; WIDE]],
    nodes: &'a [[f32; W]],
    s: usize,
) -> &'a [f32; W] {
    if s < inputs.len() {
        inputs[s].first_chunk::<W>().expect("at most 64 lanes")
    } else {
        &nodes[s - inputs.len()]
    }
}

/// `split_kernel` in parts of `A`, `B` and `C` lanes (32 as 16 + 16 + 0, 24 as 16 + 8 + 0, 40
/// as 16 + 16 + 8), as `activate_halves` works rows in two: the same bits, each part in whole
/// vectors (an empty part costs nothing).
#[inline(always)]
fn split_parts<const W: usize, const A: usize, const B: usize, const C: usize>(
    n_inputs: usize,
    starts: &[u32],
    links: &[u32],
    inputs: &[[f32; WIDE]],
    nodes: &mut [[f32; W]],
) {
    assert!(A + B + C == W, "the parts make the row");
    debug_assert_eq!(inputs.len(), n_inputs);
    for (j, range) in starts.windows(2).enumerate() {
        let mut a = [0.0f32; A];
        let mut b = [0.0f32; B];
        let mut c = [0.0f32; C];
        for pair in links[2 * range[0] as usize..2 * range[1] as usize].chunks_exact(2) {
            let w = f32::from_bits(pair[1]);
            let v = source::<W>(inputs, nodes, pair[0] as usize);
            for l in 0..A {
                a[l] = w.mul_add(v[l], a[l]);
            }
            for l in 0..B {
                b[l] = w.mul_add(v[A + l], b[l]);
            }
            for l in 0..C {
                c[l] = w.mul_add(v[A + B + l], c[l]);
            }
        }
        let (a, b, c) = (tanh(a), tanh(b), tanh(c));
        let out = &mut nodes[j];
        out[..A].copy_from_slice(&a);
        out[A..A + B].copy_from_slice(&b);
        out[A + B..].copy_from_slice(&c);
    }
}

multiversion! {
    /// [`activate_on`] with the inputs in rows of their own, 64 lanes wide (the group's in
    /// lanes `0..W`), and the other nodes' values in `nodes` (node `n_inputs + k` in
    /// `nodes[k]`; see `split_kernel`). Each lane gets the bits [`activate_on`] gives it
    /// (tested).
    pub fn activate_split_on<const W: usize>(
        net: NetCode<'_>,
        inputs: &[[f32; WIDE]],
        nodes: &mut [[f32; W]],
    ) {
        split_kernel(net, inputs, nodes)
    }
}

multiversion! {
    /// One activation of `net` for `W` lanes (see `activate_kernel`), on `path`. A path this
    /// processor lacks falls back to the baseline.
    pub fn activate_on<const W: usize>(net: NetCode<'_>, values: &mut [[f32; W]]) {
        activate_kernel(net, values)
    }
}

multiversion! {
    /// [`NetCode::activate`] of one agent on `path`: the think stage's activation of teams of
    /// mixed networks, slot by slot, compiled with the path's features, so that its
    /// `mul_add`s are FMA instructions rather than calls to the C library's `fmaf` (the same
    /// bits either way). The think stage calls it, and the per-team sensor blocks their
    /// kernels, on the widest path ([`path`]) whatever path a batch's kernels were asked to run
    /// on; only their speed depends on it.
    pub fn activate_one_on(net: NetCode<'_>, state: &mut [f32], inputs: &[f32]) {
        net.activate_inline(state, inputs)
    }
}

multiversion! {
    /// [`NetCode::activate_lanes`] of one team on `path`, for the same reason as
    /// [`activate_one_on`].
    pub fn activate_team_on(
        net: NetCode<'_>,
        state: &mut [[f32; crate::rules::network::LANES]],
        inputs: &[[f32; crate::rules::network::LANES]],
    ) {
        net.activate_lanes_inline(state, inputs)
    }
}

multiversion! {
    /// [`crate::base::math::sin_cos`] of sixteen values on `path` (a path this processor lacks falls
    /// back to the baseline): the same bits on every path (tested).
    pub fn sin_cos_on(x: [f32; NARROW]) -> ([f32; NARROW], [f32; NARROW]) {
        crate::base::math::sin_cos_lanes(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn wide_tanh_gives_the_bits_of_tanh_in_every_lane_on_every_path() {
        // Both selections: with branches (multiples of 16 lanes) and with masks (the others).
        check_tanh::<NARROW>(3);
        check_tanh::<8>(4);
        check_tanh::<24>(5);
    }

    fn check_tanh<const W: usize>(seed: u64) {
        multiversion! {
            fn tanh_on<const W: usize>(x: [f32; W]) -> [f32; W] {
                tanh(x)
            }
        }
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let mut batches: Vec<[f32; W]> = crate::base::math::tests::tanh_specials()
            .chunks(W)
            .map(|c| std::array::from_fn(|l| c.get(l).copied().unwrap_or(0.25)))
            .collect();
        for _ in 0..25_000 {
            batches.push(std::array::from_fn(|_| {
                let s = [0.1f32, 2.0, 10.0][rng.random_range(0..3)];
                rng.random_range(-s..s)
            }));
        }
        for x in batches {
            let want = x.map(crate::base::math::tanh).map(f32::to_bits);
            assert_eq!(tanh(x).map(f32::to_bits), want, "baseline, {x:?}");
            for &p in available_paths() {
                assert_eq!(tanh_on(p, x).map(f32::to_bits), want, "{p:?}, {x:?}");
            }
        }
    }

    #[test]
    fn wide_activation_gives_the_bits_of_one_agent_activations_on_every_path() {
        check_activation::<8>(16);
        check_activation::<NARROW>(11);
        check_activation::<24>(14);
        check_activation::<40>(17);
        check_activation::<{ 2 * NARROW }>(15);
        check_activation::<{ 3 * NARROW }>(13);
        check_activation::<WIDE>(12);
    }

    fn check_activation<const WIDE: usize>(seed: u64) {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let mut paths_seen = Vec::new();
        for case in 0..120 {
            let desc = crate::random_network(
                &mut rng,
                crate::base::N_INPUTS,
                1 + case % 12,
                20 + case % 90,
                case % 15,
            );
            let net = desc
                .compile(crate::base::N_INPUTS)
                .expect("a valid random network");
            let code = NetCode(net.code_words());
            let n_nodes = net.n_nodes();
            // Sixteen agents with their own inputs and recurrent state, stepped three times.
            let mut one: Vec<Vec<f32>> = (0..WIDE)
                .map(|_| (0..n_nodes).map(|_| rng.random_range(-1.0..1.0)).collect())
                .collect();
            for &p in available_paths() {
                paths_seen.push(p);
                let mut wide: Vec<[f32; WIDE]> = (0..n_nodes)
                    .map(|i| std::array::from_fn(|l| one[l][i]))
                    .collect();
                let mut reference = one.clone();
                // The same lanes activated from shared input rows of 64 lanes (the lanes
                // past the group's NaN), the other nodes in rows of their own.
                let mut nodes: Vec<[f32; WIDE]> = wide[crate::base::N_INPUTS..].to_vec();
                let mut shared = vec![[f32::NAN; super::WIDE]; crate::base::N_INPUTS];
                for _ in 0..3 {
                    let inputs: Vec<[f32; WIDE]> = (0..crate::base::N_INPUTS)
                        .map(|_| std::array::from_fn(|_| rng.random_range(-2.0..2.0)))
                        .collect();
                    wide[..crate::base::N_INPUTS].copy_from_slice(&inputs);
                    activate_on(p, code, &mut wide);
                    for (row, x) in shared.iter_mut().zip(&inputs) {
                        row[..WIDE].copy_from_slice(x);
                    }
                    activate_split_on(p, code, &shared, &mut nodes);
                    for (k, row) in nodes.iter().enumerate() {
                        let want = wide[crate::base::N_INPUTS + k].map(f32::to_bits);
                        assert_eq!(row.map(f32::to_bits), want, "{p:?} split, node {k}");
                    }
                    for (l, state) in reference.iter_mut().enumerate() {
                        let x: Vec<f32> = inputs.iter().map(|v| v[l]).collect();
                        code.activate(state, &x);
                    }
                    for (l, state) in reference.iter().enumerate() {
                        for (i, v) in state.iter().enumerate() {
                            assert_eq!(
                                wide[i][l].to_bits(),
                                v.to_bits(),
                                "{p:?} node {i} lane {l}"
                            );
                        }
                    }
                }
                one = reference;
            }
        }
        assert!(paths_seen.contains(&path()));
    }

    #[test]
    fn wide_sin_cos_gives_the_bits_of_sin_cos_on_every_path() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(8);
        for case in 0..20_000 {
            let x: [f32; NARROW] = std::array::from_fn(|_| match case % 4 {
                0 => rng.random_range(-7.0..7.0),
                1 => rng.random_range(-1e5..1e5),
                2 => rng.random_range(-1e7..1e7),
                _ => [f32::NAN, f32::INFINITY, -0.0, 1e5][rng.random_range(0..4)],
            });
            for &p in available_paths() {
                let (s, c) = sin_cos_on(p, x);
                for l in 0..NARROW {
                    let (ws, wc) = crate::base::math::sin_cos(x[l]);
                    let same = crate::base::math::tests::same_bits;
                    assert!(same(s[l], ws), "{p:?} sin {}", x[l]);
                    assert!(same(c[l], wc), "{p:?} cos {}", x[l]);
                }
            }
        }
    }
}
