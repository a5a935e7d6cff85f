//! Plane geometry of the Battle domain: angle wrapping, bearings, and ray tests.

use glam::Vec2;
use std::f32::consts::{PI, TAU};

/// Maps an angle into (-pi, pi]. Angles already in range come back unchanged; others move by
/// whole turns (exact remainder first for very large angles). Non-finite angles give NaN.
#[inline]
pub fn wrap(a: f32) -> f32 {
    if a > -PI && a <= PI {
        return a;
    }
    let mut x = if a.abs() > 8.0 * TAU { a % TAU } else { a };
    while x > PI {
        x -= TAU;
    }
    while x <= -PI {
        x += TAU;
    }
    x
}

/// `(cos a, sin a)` of a fixed angle, for rotating directions without another sin/cos.
#[inline]
pub fn rotation(a: f32) -> Vec2 {
    unit(a)
}

/// The end of a ray of length `len` from `pos`, for an agent facing `facing` (a unit vector)
/// and a ray turned from it by the rotation `r` (from [`rotation`]): `facing` turned by `r`,
/// scaled and added, with the sums of products fused (`mul_add`, as the sense blocks compute
/// it).
#[inline]
pub fn ray_end(pos: Vec2, facing: Vec2, r: Vec2, len: f32) -> Vec2 {
    let x = facing.x.mul_add(r.x, -(facing.y * r.y));
    let y = facing.y.mul_add(r.x, facing.x * r.y);
    Vec2::new(x.mul_add(len, pos.x), y.mul_add(len, pos.y))
}

/// Direction of travel for a heading.
#[inline]
pub fn unit(heading: f32) -> Vec2 {
    let (s, c) = crate::base::math::sin_cos(heading);
    Vec2::new(c, s)
}

/// Angle of the vector `d` (atan2 of its components, by the engine's fast [`crate::base::math::atan2`]).
#[inline]
pub fn angle_of(d: Vec2) -> f32 {
    crate::base::math::atan2(d.y, d.x)
}

/// `bearing(A, q)`: where point `q` lies as seen by an agent at `pos` facing `heading`.
#[inline]
pub fn bearing(pos: Vec2, heading: f32, q: Vec2) -> f32 {
    wrap(angle_of(q - pos) - heading)
}

/// Squared distance; comparisons of "nearest" use it to avoid a square root.
#[inline]
pub fn dist2(a: Vec2, b: Vec2) -> f32 {
    let d = b - a;
    d.x.mul_add(d.x, d.y * d.y)
}

/// Whether the segment from `a` to `b` meets the closed disc of radius `r` at `c`.
#[inline]
pub fn segment_meets_disc(a: Vec2, b: Vec2, c: Vec2, r: f32) -> bool {
    let ab = b - a;
    let ac = c - a;
    let len2 = ab.x.mul_add(ab.x, ab.y * ab.y);
    let t = if len2 > 0.0 {
        (ac.x.mul_add(ab.x, ac.y * ab.y) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let closest = Vec2::new(ab.x.mul_add(t, a.x), ab.y.mul_add(t, a.y));
    dist2(closest, c) <= r * r
}

#[inline]
fn cross(a: Vec2, b: Vec2) -> f32 {
    a.x.mul_add(b.y, -(a.y * b.x))
}

#[inline]
fn on_segment(p: Vec2, q: Vec2, x: Vec2) -> bool {
    x.x >= p.x.min(q.x) && x.x <= p.x.max(q.x) && x.y >= p.y.min(q.y) && x.y <= p.y.max(q.y)
}

/// Whether the closed segments `p1-p2` and `q1-q2` meet (touching counts).
#[inline]
pub fn segments_meet(p1: Vec2, p2: Vec2, q1: Vec2, q2: Vec2) -> bool {
    let d1 = cross(q2 - q1, p1 - q1);
    let d2 = cross(q2 - q1, p2 - q1);
    let d3 = cross(p2 - p1, q1 - p1);
    let d4 = cross(p2 - p1, q2 - p1);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(q1, q2, p1))
        || (d2 == 0.0 && on_segment(q1, q2, p2))
        || (d3 == 0.0 && on_segment(p1, p2, q1))
        || (d4 == 0.0 && on_segment(p1, p2, q2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_maps_into_half_open_interval() {
        assert_eq!(wrap(PI), PI);
        assert_eq!(wrap(-PI), PI);
        assert!((wrap(3.0 * PI) - PI).abs() < 1e-5);
        assert!((wrap(0.5) - 0.5).abs() < 1e-7);
        assert!((wrap(-0.5) + 0.5).abs() < 1e-7);
        assert!((wrap(TAU + 0.25) - 0.25).abs() < 1e-5);
        for i in -2000..2000 {
            let w = wrap(i as f32 * 0.01);
            assert!(w > -PI && w <= PI, "{w}");
        }
        assert_eq!(wrap(-1e-9), -1e-9);
        assert!(wrap(f32::INFINITY).is_nan());
        let w = wrap(1e7);
        assert!(w > -PI && w <= PI);
        assert!((unit(w) - unit(1e7f32 % TAU)).length() < 1e-5);
    }

    #[test]
    fn bearing_is_relative_to_heading() {
        let b = bearing(Vec2::ZERO, 0.0, Vec2::new(0.0, 5.0));
        assert!((b - PI / 2.0).abs() < 1e-6);
        let b = bearing(Vec2::ZERO, PI / 2.0, Vec2::new(0.0, 5.0));
        assert!(b.abs() < 1e-6);
        let b = bearing(Vec2::new(1.0, 1.0), 0.0, Vec2::new(0.0, 1.0));
        assert!((b - PI).abs() < 1e-6);
    }

    #[test]
    fn segment_disc_and_segment_segment() {
        let a = Vec2::ZERO;
        let b = Vec2::new(40.0, 0.0);
        assert!(segment_meets_disc(a, b, Vec2::new(45.0, 0.0), 10.0));
        assert!(!segment_meets_disc(a, b, Vec2::new(51.0, 0.0), 10.0));
        assert!(segment_meets_disc(a, b, Vec2::new(20.0, 10.0), 10.0));
        assert!(!segment_meets_disc(a, b, Vec2::new(20.0, 10.5), 10.0));
        assert!(segments_meet(
            a,
            b,
            Vec2::new(20.0, -5.0),
            Vec2::new(20.0, 5.0)
        ));
        assert!(!segments_meet(
            a,
            b,
            Vec2::new(41.0, -5.0),
            Vec2::new(41.0, 5.0)
        ));
        assert!(segments_meet(
            a,
            b,
            Vec2::new(40.0, 0.0),
            Vec2::new(41.0, 5.0)
        ));
        assert!(segments_meet(
            a,
            b,
            Vec2::new(10.0, 0.0),
            Vec2::new(50.0, 0.0)
        ));
        assert!(!segments_meet(
            a,
            b,
            Vec2::new(10.0, 1.0),
            Vec2::new(50.0, 1.0)
        ));
    }
}
