//! Angles on the circle: their difference and their interpolation.

use std::f64::consts::{PI, TAU};

/// The difference `b − a` of two angles, wrapped into (−π, π].
#[inline]
pub fn angle_difference(a: f64, b: f64) -> f64 {
    let d = (b - a).rem_euclid(TAU);
    if d > PI {
        d - TAU
    } else {
        d
    }
}

/// Angle interpolation along the shorter way round the circle.
#[inline]
pub fn lerp_angle(a: f64, b: f64, t: f64) -> f64 {
    a + t * angle_difference(a, b)
}
