//! Lane arithmetic for the team stages: one lane per team slot ([`TeamF32`]), or per slot of a block
//! of teams ([`WideF32`]). Every operation is the
//! scalar IEEE operation applied lane by lane (plain loops over four values, which the compiler
//! turns into vector instructions), so a lane function gives exactly the bits of its scalar
//! counterpart when it performs the same operations in the same order. The tests hold each lane
//! function to its scalar one.

// Index loops over lanes are the form the compiler vectorises.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, Div, Mul, Neg, Sub};

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// Four `f32`, one per team slot. On x86-64 an SSE register; elsewhere an array.
#[derive(Clone, Copy, Debug)]
pub struct TeamF32(
    #[cfg(target_arch = "x86_64")] __m128,
    #[cfg(not(target_arch = "x86_64"))] [f32; 4],
);

/// A per-lane condition, as all-ones or all-zeros words (the form vector compares produce).
#[derive(Clone, Copy, Debug)]
pub struct TeamMask(
    #[cfg(target_arch = "x86_64")] __m128,
    #[cfg(not(target_arch = "x86_64"))] [u32; 4],
);

// SAFETY (for every `unsafe` block in the x86-64 half of this module): the intrinsics used are
// SSE and SSE2 instructions, part of the x86-64 baseline that every x86-64 processor executes
// (this code is compiled for x86-64 only), and none of them touches memory. `[f32; 4]`,
// `[u32; 4]` and `__m128` have the same size (16 bytes) and every bit pattern is a valid value
// of each, so transmuting between them is sound.
#[cfg(target_arch = "x86_64")]
mod imp {
    use super::*;

    macro_rules! binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for TeamF32 {
                type Output = TeamF32;
                #[inline(always)]
                fn $f(self, o: TeamF32) -> TeamF32 {
                    TeamF32(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    binop!(Add, add, _mm_add_ps);
    binop!(Sub, sub, _mm_sub_ps);
    binop!(Mul, mul, _mm_mul_ps);
    binop!(Div, div, _mm_div_ps);

    impl Neg for TeamF32 {
        type Output = TeamF32;
        #[inline(always)]
        fn neg(self) -> TeamF32 {
            TeamF32(unsafe { _mm_xor_ps(self.0, _mm_set1_ps(-0.0)) })
        }
    }

    macro_rules! compare {
        ($name:ident, $intr:ident) => {
            /// The IEEE comparison (false where either side is NaN), lane by lane.
            #[inline(always)]
            pub fn $name(self, o: TeamF32) -> TeamMask {
                TeamMask(unsafe { $intr(self.0, o.0) })
            }
        };
    }

    impl TeamF32 {
        #[inline(always)]
        pub fn new(a: [f32; 4]) -> TeamF32 {
            TeamF32(unsafe { std::mem::transmute::<[f32; 4], __m128>(a) })
        }
        #[inline(always)]
        pub fn splat(x: f32) -> TeamF32 {
            TeamF32(unsafe { _mm_set1_ps(x) })
        }
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            unsafe { std::mem::transmute::<__m128, [f32; 4]>(self.0) }
        }
        #[inline(always)]
        pub fn abs(self) -> TeamF32 {
            TeamF32(unsafe { _mm_andnot_ps(_mm_set1_ps(-0.0), self.0) })
        }
        compare!(lt, _mm_cmplt_ps);
        compare!(le, _mm_cmple_ps);
        compare!(gt, _mm_cmpgt_ps);
        compare!(ge, _mm_cmpge_ps);
        compare!(eq, _mm_cmpeq_ps);
        #[inline(always)]
        pub fn is_nan(self) -> TeamMask {
            TeamMask(unsafe { _mm_cmpunord_ps(self.0, self.0) })
        }
    }

    impl TeamMask {
        /// Lane by lane: `a` where the condition holds, else `b`.
        #[inline(always)]
        pub fn select(self, a: TeamF32, b: TeamF32) -> TeamF32 {
            TeamF32(unsafe { _mm_or_ps(_mm_and_ps(self.0, a.0), _mm_andnot_ps(self.0, b.0)) })
        }
        #[inline(always)]
        pub fn and(self, o: TeamMask) -> TeamMask {
            TeamMask(unsafe { _mm_and_ps(self.0, o.0) })
        }
        #[inline(always)]
        pub fn or(self, o: TeamMask) -> TeamMask {
            TeamMask(unsafe { _mm_or_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn bits(self) -> i32 {
            unsafe { _mm_movemask_ps(self.0) }
        }
        #[inline(always)]
        pub fn all(self) -> bool {
            self.bits() == 0b1111
        }
        #[inline(always)]
        pub fn any(self) -> bool {
            self.bits() != 0
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod imp {
    use super::*;

    macro_rules! binop {
        ($tr:ident, $f:ident, $op:tt) => {
            impl $tr for TeamF32 {
                type Output = TeamF32;
                #[inline(always)]
                fn $f(self, o: TeamF32) -> TeamF32 {
                    TeamF32(std::array::from_fn(|l| self.0[l] $op o.0[l]))
                }
            }
        };
    }
    binop!(Add, add, +);
    binop!(Sub, sub, -);
    binop!(Mul, mul, *);
    binop!(Div, div, /);

    impl Neg for TeamF32 {
        type Output = TeamF32;
        #[inline(always)]
        fn neg(self) -> TeamF32 {
            TeamF32(self.0.map(|x| -x))
        }
    }

    macro_rules! compare {
        ($name:ident, $op:tt) => {
            /// The IEEE comparison (false where either side is NaN), lane by lane.
            #[inline(always)]
            pub fn $name(self, o: TeamF32) -> TeamMask {
                TeamMask(std::array::from_fn(|l| if self.0[l] $op o.0[l] { u32::MAX } else { 0 }))
            }
        };
    }

    impl TeamF32 {
        #[inline(always)]
        pub fn new(a: [f32; 4]) -> TeamF32 {
            TeamF32(a)
        }
        #[inline(always)]
        pub fn splat(x: f32) -> TeamF32 {
            TeamF32([x; 4])
        }
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            self.0
        }
        #[inline(always)]
        pub fn abs(self) -> TeamF32 {
            TeamF32(self.0.map(f32::abs))
        }
        compare!(lt, <);
        compare!(le, <=);
        compare!(gt, >);
        compare!(ge, >=);
        compare!(eq, ==);
        #[inline(always)]
        pub fn is_nan(self) -> TeamMask {
            TeamMask(self.0.map(|x| if x.is_nan() { u32::MAX } else { 0 }))
        }
    }

    impl TeamMask {
        /// Lane by lane: `a` where the condition holds, else `b`.
        #[inline(always)]
        pub fn select(self, a: TeamF32, b: TeamF32) -> TeamF32 {
            TeamF32(std::array::from_fn(|l| {
                f32::from_bits((self.0[l] & a.0[l].to_bits()) | (!self.0[l] & b.0[l].to_bits()))
            }))
        }
        #[inline(always)]
        pub fn and(self, o: TeamMask) -> TeamMask {
            TeamMask(std::array::from_fn(|l| self.0[l] & o.0[l]))
        }
        #[inline(always)]
        pub fn or(self, o: TeamMask) -> TeamMask {
            TeamMask(std::array::from_fn(|l| self.0[l] | o.0[l]))
        }
        #[inline(always)]
        pub fn all(self) -> bool {
            self.0.iter().all(|&m| m != 0)
        }
        #[inline(always)]
        pub fn any(self) -> bool {
            self.0.iter().any(|&m| m != 0)
        }
    }
}

impl TeamF32 {
    /// Lane `l`.
    #[inline(always)]
    pub fn lane(self, l: usize) -> f32 {
        self.to_array()[l]
    }
}

/// What the lane functions below need of a lane type: the IEEE operations lane by lane. Two
/// types have it: [`TeamF32`] (one team, an SSE register on x86-64) and [`WideF32`] (any number of lanes,
/// plain arrays the compiler vectorises, for blocks of teams).
pub trait Lanes:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    type Mask: Mask<Lanes = Self>;
    fn splat(x: f32) -> Self;
    fn abs(self) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn le(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn eq(self, o: Self) -> Self::Mask;
    fn is_nan(self) -> Self::Mask;
    /// `f` applied to every lane (the scalar fallback).
    fn map(self, f: impl Fn(f32) -> f32) -> Self;
    /// `self * a + b` rounded once, lane by lane.
    fn mul_add(self, a: Self, b: Self) -> Self;
}

/// A per-lane condition of a [`Lanes`] type.
pub trait Mask: Copy {
    type Lanes;
    /// Lane by lane: `a` where the condition holds, else `b`.
    fn select(self, a: Self::Lanes, b: Self::Lanes) -> Self::Lanes;
    fn and(self, o: Self) -> Self;
    fn or(self, o: Self) -> Self;
    fn all(self) -> bool;
    fn any(self) -> bool;
}

/// The trait's comparisons on [`TeamF32`] are its own (inherent) ones.
macro_rules! forward_compares {
    ($($name:ident),*) => {
        $(
            #[inline(always)]
            fn $name(self, o: TeamF32) -> TeamMask {
                TeamF32::$name(self, o)
            }
        )*
    };
}

impl Lanes for TeamF32 {
    type Mask = TeamMask;
    #[inline(always)]
    fn splat(x: f32) -> TeamF32 {
        TeamF32::splat(x)
    }
    #[inline(always)]
    fn abs(self) -> TeamF32 {
        TeamF32::abs(self)
    }
    forward_compares!(lt, le, gt, ge, eq);
    #[inline(always)]
    fn is_nan(self) -> TeamMask {
        TeamF32::is_nan(self)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f32) -> f32) -> TeamF32 {
        TeamF32::new(self.to_array().map(f))
    }
    #[inline(always)]
    fn mul_add(self, a: TeamF32, b: TeamF32) -> TeamF32 {
        let (x, a, b) = (self.to_array(), a.to_array(), b.to_array());
        TeamF32::new([
            x[0].mul_add(a[0], b[0]),
            x[1].mul_add(a[1], b[1]),
            x[2].mul_add(a[2], b[2]),
            x[3].mul_add(a[3], b[3]),
        ])
    }
}

impl Mask for TeamMask {
    type Lanes = TeamF32;
    #[inline(always)]
    fn select(self, a: TeamF32, b: TeamF32) -> TeamF32 {
        TeamMask::select(self, a, b)
    }
    #[inline(always)]
    fn and(self, o: TeamMask) -> TeamMask {
        TeamMask::and(self, o)
    }
    #[inline(always)]
    fn or(self, o: TeamMask) -> TeamMask {
        TeamMask::or(self, o)
    }
    #[inline(always)]
    fn all(self) -> bool {
        TeamMask::all(self)
    }
    #[inline(always)]
    fn any(self) -> bool {
        TeamMask::any(self)
    }
}

/// `W` lanes of `f32` as a plain array: every operation is a loop the compiler turns into
/// vector instructions of whatever width the enclosing function is compiled for
/// ([`crate::fast::wide`]).
#[derive(Clone, Copy, Debug)]
pub struct WideF32<const W: usize>(pub [f32; W]);

/// A per-lane condition of [`WideF32`], as all-ones or all-zeros words (the form vector compares
/// produce, so conditions stay in vector registers).
#[derive(Clone, Copy, Debug)]
pub struct WideMask<const W: usize>(pub [u32; W]);

macro_rules! wide_binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const W: usize> $tr for WideF32<W> {
            type Output = WideF32<W>;
            #[inline(always)]
            fn $f(self, o: WideF32<W>) -> WideF32<W> {
                let mut r = self.0;
                for l in 0..W {
                    r[l] = self.0[l] $op o.0[l];
                }
                WideF32(r)
            }
        }
    };
}
wide_binop!(Add, add, +);
wide_binop!(Sub, sub, -);
wide_binop!(Mul, mul, *);
wide_binop!(Div, div, /);

impl<const W: usize> Neg for WideF32<W> {
    type Output = WideF32<W>;
    #[inline(always)]
    fn neg(self) -> WideF32<W> {
        self.map(|x| -x)
    }
}

macro_rules! wide_compare {
    ($name:ident, $op:tt) => {
        /// The IEEE comparison (false where either side is NaN), lane by lane.
        #[inline(always)]
        fn $name(self, o: WideF32<W>) -> WideMask<W> {
            let mut r = [0; W];
            for l in 0..W {
                r[l] = if self.0[l] $op o.0[l] { u32::MAX } else { 0 };
            }
            WideMask(r)
        }
    };
}

impl<const W: usize> Lanes for WideF32<W> {
    type Mask = WideMask<W>;
    #[inline(always)]
    fn splat(x: f32) -> WideF32<W> {
        WideF32([x; W])
    }
    #[inline(always)]
    fn abs(self) -> WideF32<W> {
        self.map(f32::abs)
    }
    wide_compare!(lt, <);
    wide_compare!(le, <=);
    wide_compare!(gt, >);
    wide_compare!(ge, >=);
    wide_compare!(eq, ==);
    #[inline(always)]
    fn is_nan(self) -> WideMask<W> {
        self.ne_self()
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f32) -> f32) -> WideF32<W> {
        let mut r = self.0;
        for v in &mut r {
            *v = f(*v);
        }
        WideF32(r)
    }
    #[inline(always)]
    fn mul_add(self, a: WideF32<W>, b: WideF32<W>) -> WideF32<W> {
        let mut r = self.0;
        for l in 0..W {
            r[l] = self.0[l].mul_add(a.0[l], b.0[l]);
        }
        WideF32(r)
    }
}

impl<const W: usize> WideF32<W> {
    #[inline(always)]
    #[allow(clippy::eq_op)] // x != x is the NaN test
    fn ne_self(self) -> WideMask<W> {
        let mut r = [0; W];
        for l in 0..W {
            r[l] = if self.0[l] != self.0[l] { u32::MAX } else { 0 };
        }
        WideMask(r)
    }
}

impl<const W: usize> Mask for WideMask<W> {
    type Lanes = WideF32<W>;
    #[inline(always)]
    fn select(self, a: WideF32<W>, b: WideF32<W>) -> WideF32<W> {
        let mut r = b.0;
        for l in 0..W {
            let m = self.0[l];
            r[l] = f32::from_bits((m & a.0[l].to_bits()) | (!m & b.0[l].to_bits()));
        }
        WideF32(r)
    }
    #[inline(always)]
    fn and(self, o: WideMask<W>) -> WideMask<W> {
        let mut r = self.0;
        for l in 0..W {
            r[l] = self.0[l] & o.0[l];
        }
        WideMask(r)
    }
    #[inline(always)]
    fn or(self, o: WideMask<W>) -> WideMask<W> {
        let mut r = self.0;
        for l in 0..W {
            r[l] = self.0[l] | o.0[l];
        }
        WideMask(r)
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0.iter().fold(u32::MAX, |a, &b| a & b) != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().fold(0, |a, &b| a | b) != 0
    }
}

impl<const W: usize> WideMask<W> {
    /// No lane.
    #[inline(always)]
    pub fn none() -> WideMask<W> {
        WideMask([0; W])
    }
    /// 1.0 where the condition holds, else 0.0 (a sensor flag).
    #[inline(always)]
    pub fn flag(self) -> [f32; W] {
        self.select(WideF32([1.0; W]), WideF32([0.0; W])).0
    }
}

/// [`crate::base::math::atan2`] lane by lane: the same operations, every lane computing both sides
/// of each choice and selecting after.
#[inline(always)]
pub fn atan2<L: Lanes>(y: L, x: L) -> L {
    atan2_both(y, x).0
}

/// [`atan2`] of `(y, x)`, and of the opposite differences: where `y = fl(b - a)` and
/// `x = fl(d - c)`, the second is `atan2(fl(a - b), fl(c - d))` (the angle of the way back),
/// from the same division and polynomial. Why it is the same bits: rounding to nearest is
/// symmetric, so the opposite difference is `-y` (or `+0` where `y` is `+0`); [`atan2`] reads
/// its arguments only as `|y|`, `|x|` and the tests `y < 0`, `x < 0`; and `-y < 0` is `y > 0`,
/// with `+0` and NaN neither. (The one difference: where both points' coordinates are NaN the
/// two differences may carry different NaN payloads; the angles are NaN either way.) Tested
/// against two [`atan2`]s of the two differences.
#[inline(always)]
pub fn atan2_both<L: Lanes>(y: L, x: L) -> (L, L) {
    use std::f32::consts::{FRAC_PI_2, PI};
    let zero = L::splat(0.0);
    let ax = x.abs();
    let ay = y.abs();
    let origin = ax.eq(zero).and(ay.eq(zero));
    let swap = ay.gt(ax);
    let z = swap.select(ax, ay) / swap.select(ay, ax);
    let z2 = z * z;
    let c = L::splat;
    // Horner's rule with one rounding a step, as the scalar `atan2` does.
    let mut p = c(crate::base::math::ATAN_POLY[0]);
    for &k in &crate::base::math::ATAN_POLY[1..] {
        p = z2.mul_add(p, c(k));
    }
    let mut a = z * p;
    a = swap.select(c(FRAC_PI_2) - a, a);
    let there = x.lt(zero).select(c(PI) - a, a);
    let there = y.lt(zero).select(-there, there);
    let back = x.gt(zero).select(c(PI) - a, a);
    let back = y.gt(zero).select(-back, back);
    (origin.select(zero, there), origin.select(zero, back))
}

/// [`crate::base::geometry::wrap`] lane by lane. Angles already in (-pi, pi] come back unchanged
/// (checked for all lanes at once). Otherwise, for angles within 8 turns, the scalar function's
/// two loops (subtract a turn while above pi, then add one while at or below -pi) run as one
/// masked step each, which covers every difference of two wrapped angles: if every lane then
/// lies in (-pi, pi] (or is NaN), each scalar loop would have stopped after the same step, so
/// the lanes hold its bits. If any lane would need more, or is beyond 8 turns (where the scalar
/// function takes a remainder first), or is infinite, each lane is wrapped by the scalar
/// function. (One step each, not two, since the sensors wrap about ten vectors a lane;
/// docs/performance.md, "Sense blocks".)
#[inline(always)]
pub fn wrap<L: Lanes>(a: L) -> L {
    use std::f32::consts::{PI, TAU};
    let (pi, neg_pi, tau) = (L::splat(PI), L::splat(-PI), L::splat(TAU));
    if neg_pi.lt(a).and(a.le(pi)).all() {
        return a;
    }
    if !a.abs().gt(L::splat(8.0 * TAU)).any() {
        let x = a.gt(pi).select(a - tau, a);
        let x = x.le(neg_pi).select(x + tau, x);
        if neg_pi.lt(x).and(x.le(pi)).or(x.is_nan()).all() {
            return x;
        }
    }
    a.map(crate::base::geometry::wrap)
}

/// [`crate::base::geometry::bearing`] of the point `(qx, qy)` from agents at `(x, y)`.
#[inline(always)]
pub fn bearing<L: Lanes>(x: L, y: L, heading: L, qx: L, qy: L) -> L {
    wrap(atan2(qy - y, qx - x) - heading)
}

/// [`bearing`] of `(qx, qy)` from agents at `(x, y)` facing `heading`, and of `(x, y)` from
/// agents at `(qx, qy)` facing `q_heading`: one [`atan2_both`] for the two.
#[inline(always)]
pub fn bearings_between<L: Lanes>(x: L, y: L, heading: L, qx: L, qy: L, q_heading: L) -> (L, L) {
    let (there, back) = atan2_both(qy - y, qx - x);
    (wrap(there - heading), wrap(back - q_heading))
}

/// [`crate::base::geometry::dist2`] from agents at `(x, y)` to `(qx, qy)`.
#[inline(always)]
pub fn dist2<L: Lanes>(x: L, y: L, qx: L, qy: L) -> L {
    let dx = qx - x;
    let dy = qy - y;
    dx.mul_add(dx, dy * dy)
}

/// `f32::min` lane by lane (NaN ignored, as `f32::min` does).
#[inline(always)]
pub fn min<L: Lanes>(a: L, b: L) -> L {
    let m = a.lt(b).select(a, b);
    let m = a.is_nan().select(b, m);
    b.is_nan().select(a, m)
}

/// `f32::max` lane by lane (NaN ignored, as `f32::max` does).
#[inline(always)]
pub fn max<L: Lanes>(a: L, b: L) -> L {
    let m = a.gt(b).select(a, b);
    let m = a.is_nan().select(b, m);
    b.is_nan().select(a, m)
}

/// `f32::clamp` lane by lane (NaN stays NaN).
#[inline(always)]
pub fn clamp<L: Lanes>(x: L, lo: f32, hi: f32) -> L {
    let (lo, hi) = (L::splat(lo), L::splat(hi));
    x.lt(lo).select(lo, x.gt(hi).select(hi, x))
}

/// A point per lane.
#[derive(Clone, Copy, Debug)]
pub struct Point<L> {
    pub x: L,
    pub y: L,
}

impl<L: Lanes> Point<L> {
    #[inline(always)]
    pub fn splat(p: glam::Vec2) -> Point<L> {
        Point {
            x: L::splat(p.x),
            y: L::splat(p.y),
        }
    }
    #[inline(always)]
    fn sub(self, o: Point<L>) -> Point<L> {
        Point {
            x: self.x - o.x,
            y: self.y - o.y,
        }
    }
}

#[inline(always)]
fn cross<L: Lanes>(a: Point<L>, b: Point<L>) -> L {
    a.x.mul_add(b.y, -(a.y * b.x))
}

/// [`crate::base::geometry::segment_meets_disc`] lane by lane.
#[inline(always)]
pub fn segment_meets_disc<L: Lanes>(a: Point<L>, b: Point<L>, c: Point<L>, r: f32) -> L::Mask {
    let ab = b.sub(a);
    let ac = c.sub(a);
    let len2 = ab.x.mul_add(ab.x, ab.y * ab.y);
    let zero = L::splat(0.0);
    let t = len2.gt(zero).select(
        clamp(ac.x.mul_add(ab.x, ac.y * ab.y) / len2, 0.0, 1.0),
        zero,
    );
    let closest = Point {
        x: ab.x.mul_add(t, a.x),
        y: ab.y.mul_add(t, a.y),
    };
    dist2(closest.x, closest.y, c.x, c.y).le(L::splat(r * r))
}

#[inline(always)]
fn on_segment<L: Lanes>(p: Point<L>, q: Point<L>, x: Point<L>) -> L::Mask {
    x.x.ge(min(p.x, q.x))
        .and(x.x.le(max(p.x, q.x)))
        .and(x.y.ge(min(p.y, q.y)))
        .and(x.y.le(max(p.y, q.y)))
}

/// Whether `a` and `b` lie strictly on opposite sides of `z`.
#[inline(always)]
fn opposite<L: Lanes>(a: L, b: L, z: L) -> L::Mask {
    a.gt(z).and(b.lt(z)).or(a.lt(z).and(b.gt(z)))
}

/// [`crate::base::geometry::segments_meet`] lane by lane.
#[inline(always)]
pub fn segments_meet<L: Lanes>(p1: Point<L>, p2: Point<L>, q1: Point<L>, q2: Point<L>) -> L::Mask {
    let d1 = cross(q2.sub(q1), p1.sub(q1));
    let d2 = cross(q2.sub(q1), p2.sub(q1));
    let d3 = cross(p2.sub(p1), q1.sub(p1));
    let d4 = cross(p2.sub(p1), q2.sub(p1));
    let z = L::splat(0.0);
    let proper = opposite(d1, d2, z).and(opposite(d3, d4, z));
    // Touching needs some cross product to be exactly zero; with none in any lane (the usual
    // case), the touch tests are false in every lane and are skipped.
    if !d1.eq(z).or(d2.eq(z)).or(d3.eq(z)).or(d4.eq(z)).any() {
        return proper;
    }
    let touch = d1
        .eq(z)
        .and(on_segment(q1, q2, p1))
        .or(d2.eq(z).and(on_segment(q1, q2, p2)))
        .or(d3.eq(z).and(on_segment(p1, p2, q1)))
        .or(d4.eq(z).and(on_segment(p1, p2, q2)));
    proper.or(touch)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::geometry;
    use glam::Vec2;
    use rand::{Rng, SeedableRng};

    fn specials() -> Vec<f32> {
        vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e-30,
            -1e-30,
            1e30,
            -1e30,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            std::f32::consts::PI,
            -std::f32::consts::PI,
        ]
    }

    fn same(a: f32, b: f32) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn lane_segment_tests_give_the_scalar_answers_when_touching_or_not() {
        // On a small grid of whole numbers, so collinear and touching segments (a cross product
        // of exactly zero) are common, mixed in a block with lanes that only cross or miss;
        // sometimes far apart, or with special values.
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(21);
        let sp = specials();
        let (mut touching, mut met) = (0, 0);
        for i in 0..100_000 {
            let kind = i % 4;
            let coord = |rng: &mut rand_pcg::Pcg64Mcg| -> WideF32<16> {
                WideF32(std::array::from_fn(|_| match kind {
                    0 => rng.random_range(-3..=3) as f32,
                    1 => rng.random_range(-50.0..50.0),
                    2 if rng.random_bool(0.5) => rng.random_range(-2..=2) as f32,
                    2 => rng.random_range(-2.0..2.0),
                    _ if rng.random_bool(0.1) => sp[rng.random_range(0..sp.len())],
                    _ => rng.random_range(-3..=3) as f32,
                }))
            };
            let point = |rng: &mut rand_pcg::Pcg64Mcg| Point {
                x: coord(rng),
                y: coord(rng),
            };
            let (p1, p2, q1, q2) = (
                point(&mut rng),
                point(&mut rng),
                point(&mut rng),
                point(&mut rng),
            );
            let r = [0.5f32, 1.0, 2.0][i % 3];
            let meet = segments_meet(p1, p2, q1, q2).0;
            let disc = segment_meets_disc(p1, p2, q1, r).0;
            for l in 0..16 {
                let v = |p: &Point<WideF32<16>>| Vec2::new(p.x.0[l], p.y.0[l]);
                let (a, b, c, d) = (v(&p1), v(&p2), v(&q1), v(&q2));
                let want = geometry::segments_meet(a, b, c, d);
                assert_eq!(meet[l] != 0, want, "segments {a} {b} {c} {d}");
                let cross = |u: Vec2, w: Vec2| u.x * w.y - u.y * w.x;
                if want && cross(d - c, a - c) == 0.0 {
                    touching += 1;
                }
                met += want as u32;
                let want = geometry::segment_meets_disc(a, b, c, r);
                assert_eq!(disc[l] != 0, want, "segment {a} {b}, disc {c} {r}");
            }
        }
        assert!(
            touching > 1_000 && met > 100_000,
            "{touching} touching of {met}"
        );
    }

    #[test]
    fn lane_wrap_of_angle_differences_gives_the_scalar_bits() {
        // Differences of two wrapped angles (the sensors' case), near the boundaries too.
        use std::f32::consts::{PI, TAU};
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(8);
        let edges = [
            PI,
            -PI,
            PI + 1e-6,
            -PI - 1e-6,
            3.0 * PI,
            -3.0 * PI,
            TAU,
            -TAU,
            0.0,
        ];
        for i in 0..400_000 {
            let v = TeamF32::new(std::array::from_fn(|l| {
                if (i + l) % 11 == 0 {
                    edges[rng.random_range(0..edges.len())]
                } else {
                    rng.random_range(-PI..PI) - rng.random_range(-PI..PI)
                }
            }));
            let w = wrap(v).to_array();
            for (l, x) in v.to_array().into_iter().enumerate() {
                assert!(same(w[l], geometry::wrap(x)), "wrap({x})");
            }
        }
    }

    #[test]
    fn atan2_both_gives_the_bits_of_two_atan2s_of_the_opposite_differences() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(9);
        let sp = specials();
        for i in 0..200_000 {
            // Coordinates often equal (a zero difference), special, or small whole numbers.
            let mut pick = |i: usize| -> f32 {
                match (i + rng.random_range(0..8)) % 8 {
                    0 => sp[rng.random_range(0..sp.len())],
                    1 | 2 => rng.random_range(-3..4) as f32,
                    _ => rng.random_range(-300.0..300.0),
                }
            };
            let (a, b, c, d): ([f32; 4], [f32; 4], [f32; 4], [f32; 4]) = (
                std::array::from_fn(|_| pick(i)),
                std::array::from_fn(|_| pick(i)),
                std::array::from_fn(|_| pick(i)),
                std::array::from_fn(|_| pick(i)),
            );
            let (y, x) = (
                TeamF32::new(b) - TeamF32::new(a),
                TeamF32::new(d) - TeamF32::new(c),
            );
            let (there, back) = atan2_both(y, x);
            let (there, back) = (there.to_array(), back.to_array());
            // Headings, special ones too.
            let (h, qh) = (TeamF32::splat(pick(i)), TeamF32::splat(pick(i)));
            let (to_q, from_q) = bearings_between(
                TeamF32::new(c),
                TeamF32::new(a),
                h,
                TeamF32::new(d),
                TeamF32::new(b),
                qh,
            );
            let (to_q, from_q) = (to_q.to_array(), from_q.to_array());
            for l in 0..4 {
                let there_scalar = crate::base::math::atan2(b[l] - a[l], d[l] - c[l]);
                let back_scalar = crate::base::math::atan2(a[l] - b[l], c[l] - d[l]);
                assert!(
                    same(there[l], there_scalar),
                    "atan2 there, lane {l}: {a:?} {b:?} {c:?} {d:?}"
                );
                assert!(
                    same(back[l], back_scalar),
                    "atan2 back, lane {l}: {a:?} {b:?} {c:?} {d:?}"
                );
                let (p, q) = (Vec2::new(c[l], a[l]), Vec2::new(d[l], b[l]));
                assert!(
                    same(to_q[l], geometry::bearing(p, h.lane(0), q)),
                    "bearing there"
                );
                assert!(
                    same(from_q[l], geometry::bearing(q, qh.lane(0), p)),
                    "bearing back"
                );
            }
        }
    }

    #[test]
    fn lane_atan2_wrap_and_bearing_give_the_scalar_bits() {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
        let sp = specials();
        for i in 0..200_000 {
            let pick = |rng: &mut rand_pcg::Pcg64Mcg, i: usize| -> f32 {
                if i.is_multiple_of(7) {
                    sp[rng.random_range(0..sp.len())]
                } else if i.is_multiple_of(3) {
                    rng.random_range(-20.0..20.0)
                } else {
                    rng.random_range(-1000.0..1000.0)
                }
            };
            let y = TeamF32::new(std::array::from_fn(|_| pick(&mut rng, i)));
            let x = TeamF32::new(std::array::from_fn(|_| pick(&mut rng, i)));
            let a = atan2(y, x);
            let w = wrap(y);
            let h = TeamF32::new(std::array::from_fn(|_| rng.random_range(-4.0..4.0)));
            let b = bearing(
                x,
                y,
                h,
                TeamF32::splat(y.lane(0)),
                TeamF32::splat(x.lane(1)),
            );
            let (a, w, b, x, y, h) = (
                a.to_array(),
                w.to_array(),
                b.to_array(),
                x.to_array(),
                y.to_array(),
                h.to_array(),
            );
            for l in 0..4 {
                assert!(
                    same(a[l], crate::base::math::atan2(y[l], x[l])),
                    "atan2({}, {})",
                    y[l],
                    x[l]
                );
                assert!(same(w[l], geometry::wrap(y[l])), "wrap({})", y[l]);
                let sb = geometry::bearing(Vec2::new(x[l], y[l]), h[l], Vec2::new(y[0], x[1]));
                assert!(same(b[l], sb), "bearing lane {l}");
            }
        }
    }
}
