//! The few 3-vector operations the engine needs, on plain `[f64; 3]` so
//! that position buffers are contiguous `f64` triples shared with numpy.

pub type Vec3 = [f64; 3];

#[inline]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
pub fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline]
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}
/// `a / |a|`, or the zero vector for a zero input (callers reject
/// degenerate elements before they get here).
#[inline]
pub fn normalize(a: Vec3) -> Vec3 {
    let n = norm(a);
    if n > 0.0 {
        scale(a, 1.0 / n)
    } else {
        [0.0; 3]
    }
}
/// `a / |a|` with one square root and no division on the path (the
/// propagating interpolators are bound by this latency); zero stays zero.
#[inline]
pub fn normalize_fast(a: Vec3) -> Vec3 {
    let squared = dot(a, a);
    if squared > 0.0 {
        scale(a, squared.sqrt().recip())
    } else {
        [0.0; 3]
    }
}

/// `(1 − t) a + t b`, exact at both ends.
#[inline]
pub fn lerp(a: Vec3, b: Vec3, t: f64) -> Vec3 {
    [
        lerp_scalar(a[0], b[0], t),
        lerp_scalar(a[1], b[1], t),
        lerp_scalar(a[2], b[2], t),
    ]
}
/// `(1 − t) a + t b`, exact where it matters: t = 0 gives `a` and t = 1 gives
/// `b` bit for bit (the endpoints of every morph are the inputs), and `a == b`
/// gives `a` for every t (identity preserving without rounding).
#[inline]
pub fn lerp_scalar(a: f64, b: f64, t: f64) -> f64 {
    let d = b - a;
    if t < 0.5 {
        a + t * d
    } else {
        b - (1.0 - t) * d
    }
}
