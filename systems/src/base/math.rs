//! Fast, deterministic replacements for libm functions on the hot path, and a seed mixer. Pure
//! IEEE arithmetic in f32 (`tanh`, `atan2`, `sin_cos`) or f64 (`exp`), with no lookup tables,
//! so results are the same on every thread and every platform. The lane versions do the same
//! operations, so they give the same bits.
//!
//! The f32 polynomials' Horner steps are fused multiply-adds (`mul_add`: the product and the
//! sum rounded once), as are the network's weighted sums and a few sums of products in the
//! geometry. A fused multiply-add is exactly defined by IEEE 754, so it gives the
//! same bits everywhere: the vector kernels run it as the processor's FMA instruction (their
//! AVX2 and AVX-512 paths require FMA, `fast::wide`); code compiled without FMA calls the C
//! library's correctly rounded `fmaf`, which is slower but gives the same bits. On the AVX2
//! path it makes a step faster: fewer instructions, one rounding instead of two
//! (docs/performance.md, "Fused multiply-adds").

/// `tanh` by the [9/8] Padé approximant of Lambert's continued fraction, saturated to ±1 for
/// |x| >= 7. Maximum absolute error against the exact tanh: below 7e-6 (tested on a dense grid);
/// exact at 0, odd, monotone and within [-1, 1] on the tested grid. NaN stays NaN.
#[inline]
pub fn tanh(x: f32) -> f32 {
    if x.is_nan() {
        return x;
    }
    if x.abs() >= 7.0 {
        return 1.0f32.copysign(x);
    }
    tanh_pade(x)
}

/// The Padé approximant itself, in f32 with its coefficients divided by the constant term (so
/// every product stays small). Odd by construction: `-x` gives exactly `-tanh_pade(x)`.
/// [`tanh`] and [`tanh_lanes`] both call it, so they agree bit for bit. Horner's rule in
/// `mul_add` steps.
#[inline(always)]
pub(crate) fn tanh_pade(x: f32) -> f32 {
    let [p1, p2, p3, p4] = TANH_P;
    let [q1, q2, q3, q4] = TANH_Q;
    let x2 = x * x;
    // (Written out, not a closure: one left out of line loses a kernel's vector features.)
    let p = x2.mul_add(p4, p3);
    let p = x2.mul_add(p, p2);
    let p = x2.mul_add(p, p1);
    let p = x * x2.mul_add(p, 1.0);
    let q = x2.mul_add(q4, q3);
    let q = x2.mul_add(q, q2);
    let q = x2.mul_add(q, q1);
    let q = x2.mul_add(q, 1.0);
    (p / q).clamp(-1.0, 1.0)
}

const TANH_D: f64 = 34_459_425.0;
const TANH_P: [f32; 4] = [
    (4_729_725.0 / TANH_D) as f32,
    (135_135.0 / TANH_D) as f32,
    (990.0 / TANH_D) as f32,
    (1.0 / TANH_D) as f32,
];
const TANH_Q: [f32; 4] = [
    (16_216_200.0 / TANH_D) as f32,
    (945_945.0 / TANH_D) as f32,
    (13_860.0 / TANH_D) as f32,
    (45.0 / TANH_D) as f32,
];

/// [`tanh`] of four values at once, bit for bit the same as four calls (tested): four calls.
/// The approximant's steps are `mul_add`s, which SSE2 lacks, and the vector kernels of
/// `fast::wide` do the many-lane work.
#[inline]
pub fn tanh_lanes(x: [f32; 4]) -> [f32; 4] {
    [tanh(x[0]), tanh(x[1]), tanh(x[2]), tanh(x[3])]
}

/// Maximum absolute error of [`tanh`] promised above.
pub const TANH_MAX_ERROR: f64 = 7e-6;

/// `atan2(y, x)` in [-pi, pi] by octant reduction and a degree-13 odd polynomial for atan on
/// [0, 1] (coefficients fitted for this engine, near-minimax). Maximum absolute error: below
/// 1e-6 rad (tested). `atan2(0, 0)` is 0; `-0.0` counts as positive; NaN stays NaN.
#[inline]
pub fn atan2(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    let ax = x.abs();
    let ay = y.abs();
    if ax == 0.0 && ay == 0.0 {
        return 0.0;
    }
    let swap = ay > ax;
    let z = if swap { ax / ay } else { ay / ax };
    let z2 = z * z;
    let mut p = ATAN_POLY[0];
    for &k in &ATAN_POLY[1..] {
        p = z2.mul_add(p, k);
    }
    let mut a = z * p;
    if swap {
        a = FRAC_PI_2 - a;
    }
    if x < 0.0 {
        a = PI - a;
    }
    if y < 0.0 { -a } else { a }
}

/// The coefficients of [`atan2`]'s polynomial `p(z^2)` (`atan z = z p(z^2)`), highest power
/// first, for Horner's rule with one rounding a step (`mul_add`).
pub(crate) const ATAN_POLY: [f32; 7] = [
    0.006_811_521,
    -0.033_603_34,
    0.079_622_58,
    -0.132_332_77,
    0.198_077_97,
    -0.333_173_66,
    0.999_996_1,
];

/// Maximum absolute error of [`atan2`] promised above.
pub const ATAN2_MAX_ERROR: f64 = 1e-6;

/// `exp(x)` in f64 by Cody-Waite reduction `x = k ln 2 + r`, `|r| <= ln 2 / 2`, a degree-13
/// Taylor polynomial for `exp(r)` and an exact scaling by `2^k`. Pure arithmetic, so the same
/// on every platform (probabilistic arbitration draws with it). Maximum relative error: below
/// 1e-14 (tested). Below -745 it is 0, above 709.78 infinity; NaN stays NaN.
#[inline]
pub fn exp(x: f64) -> f64 {
    if x.is_nan() {
        return x;
    }
    if x > 709.78 {
        return f64::INFINITY;
    }
    if x < -745.0 {
        return 0.0;
    }
    // ln 2 split so that `k * LN2_HI` is exact for every k in range (fdlibm's constants).
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    let k = (x * std::f64::consts::LOG2_E).round();
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let mut p = 1.0 / 6_227_020_800.0;
    for d in [
        479_001_600.0,
        39_916_800.0,
        3_628_800.0,
        362_880.0,
        40_320.0,
        5_040.0,
        720.0,
        120.0,
        24.0,
        6.0,
        2.0,
        1.0,
        1.0,
    ] {
        p = p * r + 1.0 / d;
    }
    // 2^k as one or two exact powers of two (two when 2^k alone would be subnormal).
    let k = k as i64;
    let pow2 = |e: i64| f64::from_bits(((e + 1023) as u64) << 52);
    if k < -1022 {
        p * pow2(k + 600) * pow2(-600)
    } else if k > 1023 {
        p * pow2(k - 600) * pow2(600)
    } else {
        p * pow2(k)
    }
}

/// `(sin x, cos x)` in f32. For `|x| <= 256` (headings, which are wrapped to (-pi, pi], and
/// the bat's direction) in f32: Cody-Waite reduction by pi/2 in three parts, Cephes' minimax
/// polynomials of degree 7 (sin) and 8 (cos) on [-pi/4, pi/4] (reduction and Horner steps as
/// `mul_add`s), and the quadrant's swap and signs. Beyond, up to `|x| = 1e5`, the same in f64 with Taylor
/// polynomials to degree 11 and 10, rounded once; beyond that the f64 library functions. Pure
/// arithmetic, so the same bits on every platform (libm's `sinf`/`cosf` differ between
/// libraries and between a library's FMA and SSE2 builds); [`sin_cos_lanes`] gives the same
/// bits lane by lane. Maximum absolute error against the exact values: [`SIN_COS_MAX_ERROR`]
/// (tested; the worst seen is 9.3e-8, under one f32 ulp of 1). The f64 path (error 3e-8) takes
/// only `|x| > 256`; the f32 path is faster in lanes and so makes a step faster
/// (docs/performance.md, "Sine, cosine and `atan2`"). NaN and infinities give NaN.
#[inline]
pub fn sin_cos(x: f32) -> (f32, f32) {
    if x.abs() <= SIN_COS_NEAR_MAX {
        return sin_cos_near(x);
    }
    if x.abs() > SIN_COS_REDUCED_MAX {
        let (s, c) = (x as f64).sin_cos();
        return (s as f32, c as f32);
    }
    sin_cos_reduced(x)
}

/// Largest `|x|` that [`sin_cos`] reduces itself.
const SIN_COS_REDUCED_MAX: f32 = 1e5;

/// Maximum absolute error of [`sin_cos`] promised above.
pub const SIN_COS_MAX_ERROR: f64 = 1.2e-7;

/// The f64 polynomial path of [`sin_cos`], for `256 < |x| <= 1e5`, with no branch.
#[inline(always)]
fn sin_cos_reduced(x: f32) -> (f32, f32) {
    // Adding 1.5 * 2^52 rounds to an integer k (to nearest, ties to even) and leaves k's low
    // bits, two's complement, at the bottom of the mantissa.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    // pi/2 as a 33-bit head (k * head is exact for |k| < 2^20) and a tail (fdlibm's pio2_1,
    // pio2_1t).
    const PIO2_HI: f64 = 1.570_796_326_734_125_6;
    const PIO2_LO: f64 = 6.077_100_506_506_192e-11;
    let xd = x as f64;
    let t = xd * std::f64::consts::FRAC_2_PI + ROUND;
    let q = t.to_bits();
    let k = t - ROUND;
    let r = (xd - k * PIO2_HI) - k * PIO2_LO;
    let r2 = r * r;
    let sin = r + r
        * r2
        * (-1.0 / 6.0
            + r2 * (1.0 / 120.0
                + r2 * (-1.0 / 5_040.0 + r2 * (1.0 / 362_880.0 + r2 * (-1.0 / 39_916_800.0)))));
    let cos = 1.0
        + r2 * (-0.5
            + r2 * (1.0 / 24.0
                + r2 * (-1.0 / 720.0 + r2 * (1.0 / 40_320.0 + r2 * (-1.0 / 3_628_800.0)))));
    // Quadrant k mod 4: (sin, cos), (cos, -sin), (-sin, -cos), (-cos, sin).
    let odd = q & 1 != 0;
    let (s, c) = if odd { (cos, sin) } else { (sin, cos) };
    let s = if q & 2 != 0 { -s } else { s };
    let c = if q.wrapping_add(1) & 2 != 0 { -c } else { c };
    (s as f32, c as f32)
}

/// Largest `|x|` that [`sin_cos`] computes in f32 ([`sin_cos_near`]).
const SIN_COS_NEAR_MAX: f32 = 256.0;

/// The f32 path of [`sin_cos`], for `|x| <= 256`, with no branch.
#[inline(always)]
fn sin_cos_near(x: f32) -> (f32, f32) {
    // Adding 1.5 * 2^23 rounds to an integer k and leaves k's low bits at the bottom.
    const ROUND: f32 = 12_582_912.0;
    // pi/2 in three parts; k times each of the first two is exact for |k| < 2^12.
    const PIO2_1: f32 = 1.570_312_5;
    const PIO2_2: f32 = 0.000_483_870_5;
    const PIO2_3: f32 = -4.371_139e-8;
    let t = x * std::f32::consts::FRAC_2_PI + ROUND;
    let q = t.to_bits();
    let k = t - ROUND;
    let r = (-k).mul_add(PIO2_1, x);
    let r = (-k).mul_add(PIO2_2, r);
    let r = (-k).mul_add(PIO2_3, r);
    let r2 = r * r;
    let s = r2.mul_add(-0.000_195_152_96, 0.008_332_161);
    let s = r2.mul_add(s, -0.166_666_55);
    let sin = (r * r2).mul_add(s, r);
    let c = r2.mul_add(2.443_315_7e-5, -0.001_388_731_6);
    let c = r2.mul_add(c, 0.041_666_646);
    let cos = (r2 * r2).mul_add(c, (-0.5f32).mul_add(r2, 1.0));
    let odd = q & 1 != 0;
    let (s, c) = if odd { (cos, sin) } else { (sin, cos) };
    let s = if q & 2 != 0 { -s } else { s };
    let c = if q.wrapping_add(1) & 2 != 0 { -c } else { c };
    (s, c)
}

/// [`sin_cos`] of every lane, bit for bit (tested): the same operations, written so the loop
/// vectorises; a block with a lane beyond the reduced range takes [`sin_cos`] lane by lane.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // index loops are the form the compiler vectorises
pub fn sin_cos_lanes<const W: usize>(x: [f32; W]) -> ([f32; W], [f32; W]) {
    let (mut s, mut c) = ([0.0f32; W], [0.0f32; W]);
    let mut far = false;
    for l in 0..W {
        (s[l], c[l]) = sin_cos_near(x[l]);
        far |= x[l].abs() > SIN_COS_NEAR_MAX;
    }
    if far {
        for l in 0..W {
            (s[l], c[l]) = sin_cos(x[l]);
        }
    }
    (s, c)
}

/// SplitMix64's finaliser: a good 64-bit mix, for deriving seeds.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Maximum relative error of [`exp`] promised above.
pub const EXP_MAX_RELATIVE_ERROR: f64 = 1e-14;

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn fast_exp_stays_within_its_stated_relative_error() {
        let mut worst = 0.0f64;
        for i in -700_000..=700_000 {
            let x = i as f64 * 1e-3;
            let e = x.exp();
            worst = worst.max(((exp(x) - e) / e).abs());
        }
        assert!(worst < EXP_MAX_RELATIVE_ERROR, "worst {worst}");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-800.0), 0.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(800.0), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
        // Deep in the subnormal range the scaling still works.
        let x = -740.0f64;
        assert!(((exp(x) - x.exp()) / x.exp()).abs() < 1e-6);
        // And near the top of the range, where 2^k alone would overflow.
        let x = 709.7f64;
        assert!(((exp(x) - x.exp()) / x.exp()).abs() < EXP_MAX_RELATIVE_ERROR);
    }

    #[test]
    fn tanh_lanes_gives_the_same_bits_as_tanh_in_every_lane() {
        let mut xs: Vec<f32> = (-200_000..=200_000).map(|i| i as f32 * 5e-5).collect();
        xs.extend(tanh_specials());
        for chunk in xs.chunks(4) {
            let mut x = [0.25f32; 4];
            x[..chunk.len()].copy_from_slice(chunk);
            let lanes = tanh_lanes(x);
            for l in 0..4 {
                assert_eq!(
                    lanes[l].to_bits(),
                    tanh(x[l]).to_bits(),
                    "tanh({}) differs in lane {l}",
                    x[l]
                );
            }
        }
    }

    #[test]
    fn fast_tanh_stays_within_its_stated_error_and_is_odd_monotone_and_bounded() {
        let mut prev = -1.0f32;
        let mut worst = 0.0f64;
        let mut drop_max = 0.0f32;
        for i in -200_000..=200_000 {
            let x = i as f32 * 5e-5;
            let y = tanh(x);
            worst = worst.max((y as f64 - (x as f64).tanh()).abs());
            assert_eq!(tanh(-x), -y);
            // f32 rounding near saturation can step back by up to 4 units in the last place.
            assert!(
                y >= prev - 4.0 * f32::EPSILON,
                "not monotone at {x}: {y} after {prev}"
            );
            drop_max = drop_max.max(prev - y);
            assert!((-1.0..=1.0).contains(&y));
            prev = y;
        }
        for x in [7.0f32, 8.0, 50.0, 1e30, f32::INFINITY] {
            assert_eq!(tanh(x), 1.0);
            assert_eq!(tanh(-x), -1.0);
        }
        assert_eq!(tanh(0.0), 0.0);
        assert!(tanh(f32::NAN).is_nan());
        assert!(worst < TANH_MAX_ERROR, "worst {worst}");
        eprintln!("tanh: worst error {worst:e}, largest step back {drop_max:e}");
    }

    #[test]
    fn fast_atan2_stays_within_its_stated_error_in_every_octant() {
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let t = i as f64 / 200_000.0 * std::f64::consts::TAU;
            for r in [1e-3f64, 1.0, 37.0, 5e4] {
                let (y, x) = ((t.sin() * r) as f32, (t.cos() * r) as f32);
                let exact = (y as f64).atan2(x as f64);
                let mut d = (atan2(y, x) as f64 - exact).abs();
                // pi and -pi are the same direction.
                d = d.min((d - std::f64::consts::TAU).abs());
                worst = worst.max(d);
            }
        }
        assert!(worst < ATAN2_MAX_ERROR, "worst {worst}");
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert_eq!(atan2(0.0, 1.0), 0.0);
        assert!((atan2(1.0, 0.0) - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert!((atan2(0.0, -1.0) - std::f32::consts::PI).abs() < 1e-6);
        assert!(atan2(f32::NAN, 1.0).is_nan());
    }

    #[test]
    fn sin_cos_stays_within_its_stated_error() {
        let mut worst = 0.0f64;
        let mut check = |x: f32| {
            let (s, c) = sin_cos(x);
            let (es, ec) = (x as f64).sin_cos();
            worst = worst.max((s as f64 - es).abs()).max((c as f64 - ec).abs());
        };
        for i in -2_000_000..=2_000_000 {
            check(i as f32 * (4.0 * std::f32::consts::PI / 2_000_000.0));
        }
        // The whole f32 path, and its edge at 256 (both sides).
        for i in -2_000_000..=2_000_000 {
            check(i as f32 * (SIN_COS_NEAR_MAX / 2_000_000.0));
        }
        for k in -1000..=1000 {
            check(SIN_COS_NEAR_MAX + k as f32 * 1e-4);
            check(-SIN_COS_NEAR_MAX + k as f32 * 1e-4);
        }
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
        for _ in 0..1_000_000 {
            check(rng.random_range(-1e5f32..1e5));
        }
        for x in [
            0.0,
            -0.0,
            1e-30,
            std::f32::consts::FRAC_PI_4,
            1e5,
            -1e5,
            3e5,
            1e20,
        ] {
            check(x);
        }
        assert!(worst < SIN_COS_MAX_ERROR, "worst {worst:e}");
        eprintln!("sin_cos: worst error {worst:e}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        let (s, c) = sin_cos(f32::NAN);
        assert!(s.is_nan() && c.is_nan());
        let (s, c) = sin_cos(f32::INFINITY);
        assert!(s.is_nan() && c.is_nan());
    }

    /// Arguments where `tanh` changes regime or rounds at an edge: signed zeros, the saturation
    /// threshold and its neighbours, the extremes, infinities, NaN, tiny values.
    pub(crate) fn tanh_specials() -> Vec<f32> {
        vec![
            0.0,
            -0.0,
            7.0,
            -7.0,
            6.999_999,
            -6.999_999,
            7.000_001,
            0.5,
            -0.5,
            1e30,
            -1e30,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
            f32::MIN_POSITIVE,
            1e-30,
            1e-40,
        ]
    }

    /// The same bits, or both NaN (Rust leaves a NaN's sign and payload open).
    pub(crate) fn same_bits(a: f32, b: f32) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn sin_cos_lanes_gives_the_bits_of_sin_cos_in_every_lane() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(6);
        for case in 0..50_000 {
            let x: [f32; 16] = std::array::from_fn(|_| match case % 5 {
                0 => rng.random_range(-4.0..4.0),
                1 => rng.random_range(-1e5..1e5),
                2 => rng.random_range(-1e7..1e7),
                3 => [f32::NAN, f32::INFINITY, -0.0, 1e5][rng.random_range(0..4)],
                _ => rng.random_range(-7.0..7.0),
            });
            let (s, c) = sin_cos_lanes(x);
            for l in 0..16 {
                let (ws, wc) = sin_cos(x[l]);
                assert!(same_bits(s[l], ws), "sin {}", x[l]);
                assert!(same_bits(c[l], wc), "cos {}", x[l]);
            }
        }
    }
}
