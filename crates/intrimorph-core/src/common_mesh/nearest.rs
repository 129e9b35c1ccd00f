//! Nearest points of triangle meshes whose vertices are rows of any
//! dimension (3-D positions, or positions with normals and spectral
//! coordinates): each query's nearest point of one given triangle, or of the
//! triangles around one given vertex. The automatic map (preimages, the
//! registration onto B, the simplified copies) and the resampled domain (the
//! far end's deviations and its relaxation) all search this way; done row by
//! row in numpy it was a fifth of the map's time and half the domain's.

/// Rows of one dimension, stored one after another.
#[derive(Debug, Clone, Copy)]
pub struct Rows<'a> {
    pub values: &'a [f64],
    pub dimension: usize,
}

impl<'a> Rows<'a> {
    pub fn len(&self) -> usize {
        self.values.len().checked_div(self.dimension).unwrap_or(0)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn row(&self, k: usize) -> &'a [f64] {
        &self.values[k * self.dimension..(k + 1) * self.dimension]
    }
}

/// A query's nearest point of one triangle: barycentric weights over its
/// corners and the squared distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    pub weights: [f64; 3],
    pub squared: f64,
}

/// The point of triangle `corners` (rows of `points`) nearest `query`: the
/// plane's nearest point if it lies inside, else the nearest of the three
/// edges' nearest points. Everything follows from six dot products
/// (|q − p₀ − u e₁ − v e₂|² is a quadratic in u, v).
pub fn nearest_in_triangle(points: Rows<'_>, corners: [usize; 3], query: &[f64]) -> Nearest {
    let (p0, p1, p2) = (
        points.row(corners[0]),
        points.row(corners[1]),
        points.row(corners[2]),
    );
    let dimension = points.dimension;
    let first: Vec<f64> = (0..dimension).map(|k| p1[k] - p0[k]).collect();
    let second: Vec<f64> = (0..dimension).map(|k| p2[k] - p0[k]).collect();
    let offset: Vec<f64> = (0..dimension).map(|k| query[k] - p0[k]).collect();
    let (oo, of, os) = (
        dot(&offset, &offset),
        dot(&offset, &first),
        dot(&offset, &second),
    );
    let (ff, fs, ss) = (
        dot(&first, &first),
        dot(&first, &second),
        dot(&second, &second),
    );
    let squared =
        |u: f64, v: f64| oo - 2.0 * (u * of + v * os) + u * u * ff + 2.0 * u * v * fs + v * v * ss;
    let determinant = (ff * ss - fs * fs).max(1e-300);
    let (u, v) = (
        (ss * of - fs * os) / determinant,
        (ff * os - fs * of) / determinant,
    );
    let inside = u >= 0.0 && v >= 0.0 && 1.0 - u - v >= 0.0;
    let mut best = (u, v, if inside { squared(u, v) } else { f64::INFINITY });
    let along_first = (of / ff.max(1e-300)).clamp(0.0, 1.0);
    let along_second = (os / ss.max(1e-300)).clamp(0.0, 1.0);
    let opposite = (ss - 2.0 * fs + ff).max(1e-300);
    let along_opposite = ((os - of - fs + ff) / opposite).clamp(0.0, 1.0);
    for (option_u, option_v) in [
        (along_first, 0.0),
        (1.0 - along_opposite, along_opposite),
        (0.0, along_second),
    ] {
        let distance = squared(option_u, option_v);
        if distance < best.2 {
            best = (option_u, option_v, distance);
        }
    }
    // Rounding may leave 1 − u − v an ulp below zero: weights are non-negative.
    let mut weights = [1.0 - best.0 - best.1, best.0, best.1].map(|w: f64| w.max(0.0));
    let sum = weights[0] + weights[1] + weights[2];
    weights.iter_mut().for_each(|w| *w /= sum);
    Nearest {
        weights,
        squared: best.2.max(0.0),
    }
}

/// The dot product, three products summed as (x₀y₀ + x₂y₂) + x₁y₁: the order
/// of numpy's `einsum` on x86-64 (two SIMD lanes, then their sum), so that
/// the automatic map's points are those of its numpy search bit for bit
/// (the untangling of B's mapped embedding turns on their last bits on some
/// pairs: docs/different-connectivity.md §2.4).
fn dot(x: &[f64], y: &[f64]) -> f64 {
    if let ([x0, x1, x2], [y0, y1, y2]) = (x, y) {
        return (x0 * y0 + x2 * y2) + x1 * y1;
    }
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

/// Each vertex's triangles (indices into `triangles`), as compressed rows:
/// (offsets (V + 1), triangles in increasing order).
pub fn triangles_around(triangles: &[[u32; 3]], vertex_count: usize) -> (Vec<usize>, Vec<u32>) {
    let mut offsets = vec![0usize; vertex_count + 1];
    for t in triangles {
        for &v in t {
            offsets[v as usize + 1] += 1;
        }
    }
    for v in 0..vertex_count {
        offsets[v + 1] += offsets[v];
    }
    let mut next = offsets.clone();
    let mut around = vec![0u32; offsets[vertex_count]];
    for (t, corners) in triangles.iter().enumerate() {
        for &v in corners {
            around[next[v as usize]] = t as u32;
            next[v as usize] += 1;
        }
    }
    (offsets, around)
}

/// For each query k, of the triangles around vertex `vertices[k]`, the
/// triangle whose point is nearest `queries` row k (the first of equals) and
/// that point's weights over its corners; a vertex with no triangle gives
/// its own corners with weight 1 on the first. Indices must be in range.
pub fn nearest_point_around(
    points: Rows<'_>,
    triangles: &[[u32; 3]],
    vertices: &[u32],
    queries: Rows<'_>,
) -> Vec<([u32; 3], [f64; 3])> {
    let (offsets, around) = triangles_around(triangles, points.len());
    vertices
        .iter()
        .enumerate()
        .map(|(k, &v)| {
            let query = queries.row(k);
            let mut best: Option<([u32; 3], Nearest)> = None;
            for &t in &around[offsets[v as usize]..offsets[v as usize + 1]] {
                let corners = triangles[t as usize];
                let found = nearest_in_triangle(points, corners.map(|c| c as usize), query);
                if best.is_none_or(|(_, b)| found.squared < b.squared) {
                    best = Some((corners, found));
                }
            }
            match best {
                Some((corners, found)) => (corners, found.weights),
                None => ([v; 3], [1.0, 0.0, 0.0]),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SQUARE: [f64; 12] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0];

    fn rows(values: &[f64]) -> Rows<'_> {
        Rows {
            values,
            dimension: 3,
        }
    }

    #[test]
    fn inside_point_is_the_projection_and_outside_the_nearest_edge_point() {
        let inside = nearest_in_triangle(rows(&SQUARE), [0, 1, 2], &[0.75, 0.25, 2.0]);
        assert!((inside.squared - 4.0).abs() < 1e-12);
        let expected = [0.25, 0.5, 0.25];
        for (weight, expected) in inside.weights.iter().zip(expected) {
            assert!((weight - expected).abs() < 1e-12);
        }
        // Beyond the corner (1, 0): that corner, at distance √2.
        let outside = nearest_in_triangle(rows(&SQUARE), [0, 1, 2], &[2.0, -1.0, 0.0]);
        assert!((outside.squared - 2.0).abs() < 1e-12);
        assert!((outside.weights[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn around_a_vertex_the_nearest_of_its_triangles_is_chosen() {
        let triangles = [[0, 1, 2], [0, 2, 3]];
        // Nearer the second triangle (x < y): found from either shared corner.
        let found = nearest_point_around(
            rows(&SQUARE),
            &triangles,
            &[0, 2, 1],
            rows(&[0.2, 0.7, 0.5, 0.2, 0.7, 0.5, 0.2, 0.7, 0.5]),
        );
        assert_eq!(found[0].0, [0, 2, 3]);
        assert_eq!(found[1].0, [0, 2, 3]);
        // Vertex 1 has only the first triangle: its nearest point is on the diagonal.
        assert_eq!(found[2].0, [0, 1, 2]);
        let weights = found[2].1;
        let expected = [0.55, 0.0, 0.45];
        for k in 0..3 {
            assert!((weights[k] - expected[k]).abs() < 1e-12);
        }
    }
}
