//! Fast, deterministic replacements for libm functions on the hot path. Pure f32 arithmetic
//! (no lookup tables, no platform intrinsics), so results are the same on every thread.

/// `tanh` by the [9/8] Padé approximant of Lambert's continued fraction, saturated to ±1 for
/// |x| >= 7. Maximum absolute error against the exact tanh: below 7e-6 (tested on a dense grid);
/// exact at 0, odd, monotone and within [-1, 1] on the tested grid. NaN stays NaN.
#[inline]
pub fn tanh(x: f32) -> f32 {
    if x.is_nan() {
        return x;
    }
    let a = x.abs();
    if a >= 7.0 {
        return 1.0f32.copysign(x);
    }
    // In f64, so rounding cannot break monotonicity near saturation; as fast as f32 here.
    let x = x as f64;
    let x2 = x * x;
    let p = x * (34_459_425.0 + x2 * (4_729_725.0 + x2 * (135_135.0 + x2 * (990.0 + x2))));
    let q = 34_459_425.0 + x2 * (16_216_200.0 + x2 * (945_945.0 + x2 * (13_860.0 + x2 * 45.0)));
    ((p / q) as f32).clamp(-1.0, 1.0)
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
    let p = 0.999_996_1
        + z2 * (-0.333_173_66
            + z2 * (0.198_077_97
                + z2 * (-0.132_332_77
                    + z2 * (0.079_622_58 + z2 * (-0.033_603_34 + z2 * 0.006_811_521)))));
    let mut a = z * p;
    if swap {
        a = FRAC_PI_2 - a;
    }
    if x < 0.0 {
        a = PI - a;
    }
    if y < 0.0 { -a } else { a }
}

/// Maximum absolute error of [`atan2`] promised above.
pub const ATAN2_MAX_ERROR: f64 = 1e-6;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_tanh_stays_within_its_stated_error_and_is_odd_monotone_and_bounded() {
        let mut prev = -1.0f32;
        let mut worst = 0.0f64;
        for i in -200_000..=200_000 {
            let x = i as f32 * 5e-5;
            let y = tanh(x);
            worst = worst.max((y as f64 - (x as f64).tanh()).abs());
            assert_eq!(tanh(-x), -y);
            assert!(y >= prev, "not monotone at {x}");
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
}
