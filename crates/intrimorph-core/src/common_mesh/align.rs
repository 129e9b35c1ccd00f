//! Alignment of B's spherical embedding to A's
//! (docs/different-connectivity.md §2), before their overlay.
//!
//! **Shapes.** B may be given turned: the shape rotation Q is the identity
//! or one of the four proper rotations between the two shapes' principal
//! axes, whichever brings B's vertices nearest A's (symmetric mean
//! nearest-vertex distance over up to [`SAMPLES`] vertices, sizes
//! normalised); the identity is kept unless another is clearly nearer, so
//! that shapes given in one frame stay in it.
//!
//! **Spheres.** Two candidates for the sphere rotation R: the closed form
//! from the shapes' first spherical moments C = Σ area · x sᵀ (rotating an
//! embedding by R turns C into C Rᵀ, so R is the Kabsch rotation between
//! the rows of C_B and C_A), and the Kabsch rotation taking each sampled B
//! vertex's sphere point to the sphere point of the A vertex nearest it in
//! space. The one under which B's sampled vertices land nearer, in space, to
//! the A vertex nearest them on the sphere is kept.
//!
//! **Features.** Vertex pairs (i of A, j of B) that must correspond: after
//! the rotation best fitting them, B's feature points move onto A's in
//! steps — the features along great arcs, every other point by the harmonic
//! extension of their displacements (the uniform Laplacian, factored once)
//! — each step halved until the validity predicate holds, so that the
//! warped embedding is still bijective (a composition of bijections). At the
//! end each B feature point is A's bit for bit, so the overlay merges them:
//! the common mesh has a vertex that is A's vertex at t = 0 and B's at t = 1.

use super::embedding::{orientation, validity, SphereEmbedding};
use crate::geometry::rotation::{
    add_outer, apply, best_rotation, product, rotate_by, transpose, Matrix3, IDENTITY,
};
use crate::geometry::vector::{add, cross, dot, norm, normalize, scale, sub, Vec3};
use crate::mesh::Mesh;
use crate::solve::cholesky::SparseCholesky;
use faer::sparse::{SparseColMat, Triplet};
use faer::Mat;

/// Vertices sampled for distances (evenly through the vertex list).
const SAMPLES: usize = 1500;
/// Warp steps towards the features.
const WARP_STEPS: usize = 8;

/// What the alignment found.
#[derive(Debug, Clone)]
pub struct Alignment {
    /// The rotation applied to B's sphere points.
    pub sphere_rotation: Matrix3,
    /// The rotation found between the shapes: Q x_A ≈ x_B.
    pub shape_rotation: Matrix3,
    /// Which sphere rotation won: "moments" or "nearest".
    pub chosen: &'static str,
    /// Warp steps taken (halvings included) to bring the features together.
    pub warp_steps: usize,
}

/// Why features cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    #[error("feature {index}: vertex {vertex} is not a vertex of {side} ({count} vertices)")]
    OutOfRange {
        index: usize,
        side: char,
        vertex: u32,
        count: usize,
    },
    #[error("features {first} and {second} both use vertex {vertex} of {side}")]
    Collision {
        first: usize,
        second: usize,
        side: char,
        vertex: u32,
    },
    #[error(
        "features {0}, {1} and {2}, neighbours among the features, run counter-clockwise on one mesh and clockwise on the other, as most neighbouring triples do: the picks are mirrored"
    )]
    Mirrored(usize, usize, usize),
    #[error("the embedding could not be warped onto the features without folding (do the features' paths cross?)")]
    Folded,
}

/// Evenly spaced vertex indices, at most [`SAMPLES`].
fn sample(count: usize) -> Vec<usize> {
    let step = count.div_ceil(SAMPLES).max(1);
    (0..count).step_by(step).collect()
}

/// The area centroid of a mesh's vertices and their RMS radius about it.
fn centred(mesh: &Mesh) -> Vec<Vec3> {
    let x = mesh.positions();
    let mean = scale(
        x.iter().fold([0.0; 3], |s, &p| add(s, p)),
        1.0 / x.len() as f64,
    );
    let radius = (x
        .iter()
        .map(|&p| dot(sub(p, mean), sub(p, mean)))
        .sum::<f64>()
        / x.len() as f64)
        .sqrt()
        .max(f64::MIN_POSITIVE);
    x.iter()
        .map(|&p| scale(sub(p, mean), 1.0 / radius))
        .collect()
}

fn nearest(points: &[Vec3], candidates: &[usize], p: Vec3) -> usize {
    *candidates
        .iter()
        .min_by(|&&i, &&j| {
            let (a, b) = (sub(points[i], p), sub(points[j], p));
            dot(a, a).total_cmp(&dot(b, b))
        })
        .expect("samples are not empty")
}

/// Symmetric mean nearest-sample distance between two centred point sets.
fn chamfer(a: &[Vec3], sa: &[usize], b: &[Vec3], sb: &[usize]) -> f64 {
    let one = |x: &[Vec3], sx: &[usize], y: &[Vec3], sy: &[usize]| {
        sx.iter()
            .map(|&i| norm(sub(x[i], y[nearest(y, sy, x[i])])))
            .sum::<f64>()
            / sx.len() as f64
    };
    0.5 * (one(a, sa, b, sb) + one(b, sb, a, sa))
}

/// The principal axes of centred points (columns of the rows' transpose:
/// `axes[k]` is the k-th axis), largest spread first.
fn principal_axes(x: &[Vec3]) -> [Vec3; 3] {
    let mut covariance = [[0.0; 3]; 3];
    for &p in x {
        add_outer(&mut covariance, p, p);
    }
    // Points without an SVD (non-finite) have no axes: the given frame's.
    match crate::geometry::rotation::svd_3x3(|i, j| covariance[j][i]) {
        Some((u, _, _)) => u,
        None => IDENTITY,
    }
}

/// Q with Q x_A ≈ x_B, and the centred A points turned by it.
fn shape_rotation(xa: &[Vec3], xb: &[Vec3]) -> Matrix3 {
    let (sa, sb) = (sample(xa.len()), sample(xb.len()));
    let (ea, eb) = (principal_axes(xa), principal_axes(xb));
    let mut best = (chamfer(xa, &sa, xb, &sb), IDENTITY);
    let identity_distance = best.0;
    for signs in [[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]] {
        // Axes k of A go to ±axes k of B; the third sign makes it proper.
        let mut q = [[0.0; 3]; 3];
        let third = {
            let c = cross(eb[0], eb[1]);
            let d = cross(ea[0], ea[1]);
            signs[0] * signs[1] * dot(c, eb[2]) * dot(d, ea[2])
        };
        let s = [signs[0], signs[1], third.signum()];
        for (k, &sign) in s.iter().enumerate() {
            add_outer(&mut q, scale(eb[k], sign), ea[k]);
        }
        let turned: Vec<Vec3> = xa.iter().map(|&p| apply(&q, p)).collect();
        let distance = chamfer(&turned, &sa, xb, &sb);
        if distance < best.0 {
            best = (distance, q);
        }
    }
    // Keep the given frame unless another is clearly nearer.
    if best.0 < 0.7 * identity_distance {
        best.1
    } else {
        IDENTITY
    }
}

/// Σ spherical area × x sᵀ over the embedding's triangles (x centred mesh
/// points, the Steiner vertex at its start triangle's centroid): its rows,
/// as three points for [`best_rotation`].
fn moments(x: &[Vec3], embedding: &SphereEmbedding) -> [Vec3; 3] {
    let position = embedding.placement(x);
    let mut rows = [[0.0; 3]; 3];
    for t in &embedding.triangles {
        let unit = t.map(|v| normalize(embedding.points[v as usize]));
        let area = super::embedding::spherical_area(unit[0], unit[1], unit[2]);
        let p = t.map(&position);
        let pc = [0, 1, 2].map(|i| (p[0][i] + p[1][i] + p[2][i]) / 3.0);
        let sc = normalize(add(add(unit[0], unit[1]), unit[2]));
        for i in 0..3 {
            for j in 0..3 {
                rows[i][j] += area * pc[i] * sc[j];
            }
        }
    }
    rows
}

/// How far, in space, B's sampled vertices land from the A vertex nearest
/// them on the sphere once B's sphere is turned by `r`.
fn landing_distance(
    xa: &[Vec3],
    ua: &[Vec3],
    sa: &[usize],
    xb: &[Vec3],
    ub: &[Vec3],
    sb: &[usize],
    r: &Matrix3,
) -> f64 {
    sb.iter()
        .map(|&j| {
            let s = apply(r, ub[j]);
            let i = *sa
                .iter()
                .max_by(|&&i, &&k| dot(ua[i], s).total_cmp(&dot(ua[k], s)))
                .expect("samples are not empty");
            norm(sub(xa[i], xb[j]))
        })
        .sum::<f64>()
        / sb.len() as f64
}

/// Checks the feature pairs against both meshes.
pub fn check_features(
    features: &[(u32, u32)],
    a_vertices: usize,
    b_vertices: usize,
) -> Result<(), FeatureError> {
    for (index, &(i, j)) in features.iter().enumerate() {
        for (side, vertex, count) in [('A', i, a_vertices), ('B', j, b_vertices)] {
            if vertex as usize >= count {
                return Err(FeatureError::OutOfRange {
                    index,
                    side,
                    vertex,
                    count,
                });
            }
        }
        for (other, &(k, l)) in features.iter().enumerate().take(index) {
            for (side, x, y) in [('A', i, k), ('B', j, l)] {
                if x == y {
                    return Err(FeatureError::Collision {
                        first: other,
                        second: index,
                        side,
                        vertex: x,
                    });
                }
            }
        }
    }
    Ok(())
}

/// Turns (and with features, warps) B's embedding onto A's.
pub fn align(
    a: &Mesh,
    a_embedding: &SphereEmbedding,
    b: &Mesh,
    b_embedding: &mut SphereEmbedding,
    features: &[(u32, u32)],
) -> Result<Alignment, FeatureError> {
    check_features(features, a.vertex_count(), b.vertex_count())?;
    let xa = centred(a);
    let xb_given = centred(b);
    let q = shape_rotation(&xa, &xb_given);
    // B's points in A's frame.
    let qt = transpose(&q);
    let xb: Vec<Vec3> = xb_given.iter().map(|&p| apply(&qt, p)).collect();
    let ua: Vec<Vec3> = a_embedding.points.iter().map(|&p| normalize(p)).collect();
    let ub: Vec<Vec3> = b_embedding.points.iter().map(|&p| normalize(p)).collect();
    let (sa, sb) = (sample(a.vertex_count()), sample(b.vertex_count()));
    let (mut r, mut chosen) = if features.len() >= 2 {
        let p: Vec<Vec3> = features.iter().map(|&(_, j)| ub[j as usize]).collect();
        let t: Vec<Vec3> = features.iter().map(|&(i, _)| ua[i as usize]).collect();
        (best_rotation(&p, &t), "features")
    } else {
        let (ma, mb) = (moments(&xa, a_embedding), moments(&xb, b_embedding));
        let by_moments = best_rotation(&mb, &ma);
        let pairs: Vec<(Vec3, Vec3)> = sb
            .iter()
            .map(|&j| (ub[j], ua[nearest(&xa, &sa, xb[j])]))
            .collect();
        let (p, t): (Vec<Vec3>, Vec<Vec3>) = pairs.into_iter().unzip();
        let by_nearest = best_rotation(&p, &t);
        let distance = |r: &Matrix3| landing_distance(&xa, &ua, &sa, &xb, &ub, &sb, r);
        if distance(&by_nearest) < distance(&by_moments) {
            (by_nearest, "nearest")
        } else {
            (by_moments, "moments")
        }
    };
    if features.len() == 1 {
        // The least rotation taking the one feature onto its target, after r.
        let (i, j) = features[0];
        let from = apply(&r, ub[j as usize]);
        let to = ua[i as usize];
        let axis = cross(from, to);
        let (sin, cos) = (norm(axis), dot(from, to));
        if sin > 1e-15 {
            let k = scale(axis, 1.0 / sin);
            let turn = [0, 1, 2].map(|c| {
                let e = [0, 1, 2].map(|x| if x == c { 1.0 } else { 0.0 });
                rotate_by(k, cos, sin, e)
            });
            r = product(&turn, &r);
        }
        chosen = "feature";
    }
    for p in &mut b_embedding.points {
        *p = apply(&r, normalize(*p));
    }
    let mut warp_steps = 0;
    if !features.is_empty() {
        check_mirrored(features, &ua, &b_embedding.points)?;
        // Three features: the Möbius map taking them onto A's exactly, where it
        // keeps every triangle positive (it keeps circles, not great arcs),
        // else the warp. More: the warp, and where it folds, the Möbius map
        // of the most open triple first, then the warp.
        let triple = (features.len() >= 3).then(|| most_open_triple(features, &ua));
        let mobius = |points: &[Vec3]| {
            triple
                .as_ref()
                .map(|t| mobius_onto(points, t, &ua))
                .filter(|moved| validity(moved, &b_embedding.triangles).is_bijective())
        };
        if features.len() == 3 {
            if let Some(points) = mobius(&b_embedding.points) {
                b_embedding.points = points;
                for &(i, j) in features {
                    b_embedding.points[j as usize] = a_embedding.points[i as usize];
                }
                if !validity(&b_embedding.points, &b_embedding.triangles).is_bijective() {
                    return Err(FeatureError::Folded);
                }
                chosen = "features (Möbius)";
            } else {
                warp_steps = warp(b_embedding, features, &ua, &a_embedding.points)?;
            }
        } else {
            let mut plain = b_embedding.clone();
            match warp(&mut plain, features, &ua, &a_embedding.points) {
                Ok(steps) => {
                    *b_embedding = plain;
                    warp_steps = steps;
                }
                Err(error) => {
                    let points = mobius(&b_embedding.points).ok_or(error)?;
                    b_embedding.points = points;
                    warp_steps = warp(b_embedding, features, &ua, &a_embedding.points)?;
                    chosen = "features (Möbius, then warp)";
                }
            }
        }
    }
    Ok(Alignment {
        sphere_rotation: r,
        shape_rotation: q,
        chosen,
        warp_steps,
    })
}

/// Mirrored picks. Three points of a sphere carry no orientation that an
/// orientation-preserving map must keep — a Möbius map takes any three onto
/// any three — so the old test over all triples refused true features
/// whose triples span large triangles (their sign is arbitrary between two
/// embeddings) and could not refuse three mirrored ones for a reason. What
/// such a map keeps, up to its distortion at the features' spacing, is the
/// turning of *neighbouring* features: the faces of their convex hull on
/// A's sphere (their spherical Delaunay triangulation), each oriented
/// outwards. The picks are mirrored when most of those faces, weighted by
/// how open they are on A, turn the other way at B's points `ub`. With
/// fewer than four features there is no such face: nothing is refused.
pub(crate) fn check_mirrored(
    features: &[(u32, u32)],
    ua: &[Vec3],
    ub: &[Vec3],
) -> Result<(), FeatureError> {
    let k = features.len();
    if k < 4 {
        return Ok(());
    }
    let on_a: Vec<Vec3> = features
        .iter()
        .map(|f| normalize(ua[f.0 as usize]))
        .collect();
    let on_b: Vec<Vec3> = features
        .iter()
        .map(|f| normalize(ub[f.1 as usize]))
        .collect();
    let (mut agree, mut disagree) = (0.0, 0.0);
    let mut worst = (0.0, (0, 1, 2));
    for x in 0..k {
        for y in x + 1..k {
            for z in y + 1..k {
                let normal = cross(sub(on_a[y], on_a[x]), sub(on_a[z], on_a[x]));
                let (mut above, mut below) = (false, false);
                for (w, &p) in on_a.iter().enumerate() {
                    if w != x && w != y && w != z {
                        let side = dot(normal, sub(p, on_a[x]));
                        above |= side > 0.0;
                        below |= side < 0.0;
                    }
                }
                if above && below {
                    continue;
                }
                // A hull face, turned so that the other features lie behind it.
                let face = if above { (x, z, y) } else { (x, y, z) };
                let turn = |u: &[Vec3]| orientation(u[face.0], u[face.1], u[face.2]);
                let (d, e) = (turn(&on_a), turn(&on_b));
                if d * e > 0.0 {
                    agree += d.abs();
                } else {
                    disagree += d.abs();
                    if d.abs() > worst.0 {
                        worst = (d.abs(), (x, y, z));
                    }
                }
            }
        }
    }
    if disagree > agree {
        let (_, (x, y, z)) = worst;
        return Err(FeatureError::Mirrored(x, y, z));
    }
    Ok(())
}

/// Moves B's feature points onto A's (`ua[i]`) in steps, every other point
/// by the harmonic extension of the features' displacements, each step
/// halved until the embedding is still bijective, and finally puts them on
/// `a_points` bit for bit. Returns the steps taken.
pub(crate) fn warp(
    embedding: &mut SphereEmbedding,
    features: &[(u32, u32)],
    ua: &[Vec3],
    a_points: &[Vec3],
) -> Result<usize, FeatureError> {
    let n = embedding.points.len();
    let mut fixed = vec![usize::MAX; n];
    for (k, &(_, j)) in features.iter().enumerate() {
        fixed[j as usize] = k;
    }
    let mut row = vec![usize::MAX; n];
    let mut unknowns = 0;
    for v in 0..n {
        if fixed[v] == usize::MAX {
            row[v] = unknowns;
            unknowns += 1;
        }
    }
    // The uniform Laplacian over the free vertices, and each free vertex's
    // fixed neighbours (their displacement goes to the right-hand side).
    let mut edges: Vec<(usize, usize)> = embedding
        .triangles
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .map(|(a, b)| (a.min(b) as usize, a.max(b) as usize))
        .collect();
    edges.sort_unstable();
    edges.dedup();
    let mut triplets = Vec::new();
    let mut pinned: Vec<(usize, usize)> = Vec::new(); // (row, feature)
    for &(u, v) in &edges {
        for (i, j) in [(u, v), (v, u)] {
            if row[i] == usize::MAX {
                continue;
            }
            triplets.push(Triplet::new(row[i], row[i], 1.0));
            if row[j] == usize::MAX {
                pinned.push((row[i], fixed[j]));
            } else if row[j] < row[i] {
                triplets.push(Triplet::new(row[i], row[j], -1.0));
            }
        }
    }
    let system = if unknowns > 0 {
        let matrix =
            SparseColMat::<usize, f64>::try_new_from_triplets(unknowns, unknowns, &triplets)
                .map_err(|_| FeatureError::Folded)?;
        let cholesky = SparseCholesky::ordered(matrix.symbolic());
        Some((matrix, cholesky))
    } else {
        None
    };
    let factor = system
        .as_ref()
        .map(|(matrix, cholesky)| cholesky.factor(matrix.as_ref()).ok_or(FeatureError::Folded))
        .transpose()?;
    let targets: Vec<Vec3> = features.iter().map(|&(i, _)| ua[i as usize]).collect();
    let mut steps = 0;
    let mut done = 0.0f64;
    let mut fraction = 1.0 / WARP_STEPS as f64;
    while done < 1.0 {
        let step = fraction.min(1.0 - done);
        // Where the features go in this step: along their great arcs, the
        // share `step / (1 − done)` of what is left.
        let share = step / (1.0 - done);
        let moves: Vec<Vec3> = features
            .iter()
            .zip(&targets)
            .map(|(&(_, j), &target)| {
                let here = normalize(embedding.points[j as usize]);
                sub(slerp(here, target, share), here)
            })
            .collect();
        let mut rhs = Mat::<f64>::zeros(unknowns, 3);
        for &(r, k) in &pinned {
            for c in 0..3 {
                rhs[(r, c)] += moves[k][c];
            }
        }
        let solution = factor.as_ref().map(|f| f.solve(&rhs));
        let trial: Vec<Vec3> = (0..n)
            .map(|v| {
                let p = normalize(embedding.points[v]);
                if fixed[v] != usize::MAX {
                    let k = fixed[v];
                    if share >= 1.0 {
                        targets[k]
                    } else {
                        normalize(add(p, moves[k]))
                    }
                } else {
                    let s = solution.as_ref().expect("free vertices have a solve");
                    let d = [s[(row[v], 0)], s[(row[v], 1)], s[(row[v], 2)]];
                    normalize(add(p, d))
                }
            })
            .collect();
        steps += 1;
        if validity(&trial, &embedding.triangles).is_bijective() {
            embedding.points = trial;
            done += step;
            if share >= 1.0 {
                done = 1.0;
            }
        } else {
            fraction *= 0.5;
            if fraction < 1e-4 {
                return Err(FeatureError::Folded);
            }
        }
        if steps > 400 {
            return Err(FeatureError::Folded);
        }
    }
    // Bit for bit onto A's points as stored, so that the overlay, which
    // normalises both sides alike, sees one point.
    for &(i, j) in features {
        embedding.points[j as usize] = a_points[i as usize];
    }
    if !validity(&embedding.points, &embedding.triangles).is_bijective() {
        return Err(FeatureError::Folded);
    }
    Ok(steps)
}

/// The three features spanning the largest triangle on A's sphere.
fn most_open_triple(features: &[(u32, u32)], ua: &[Vec3]) -> Vec<(u32, u32)> {
    let k = features.len();
    let mut best = (f64::NEG_INFINITY, [0, 1, 2]);
    for x in 0..k {
        for y in x + 1..k {
            for z in y + 1..k {
                let d = orientation(
                    ua[features[x].0 as usize],
                    ua[features[y].0 as usize],
                    ua[features[z].0 as usize],
                )
                .abs();
                if d > best.0 {
                    best = (d, [x, y, z]);
                }
            }
        }
    }
    best.1.iter().map(|&i| features[i]).collect()
}

/// A complex number as (re, im).
type Complex = (f64, f64);

fn c_mul(a: Complex, b: Complex) -> Complex {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}

fn c_div(a: Complex, b: Complex) -> Complex {
    let d = b.0 * b.0 + b.1 * b.1;
    ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
}

fn c_sub(a: Complex, b: Complex) -> Complex {
    (a.0 - b.0, a.1 - b.1)
}

/// The Möbius map of the plane taking z₁, z₂, z₃ to 0, 1, ∞, as the
/// coefficients (a, b, c, d) of (a z + b) / (c z + d).
fn to_standard(z: [Complex; 3]) -> [Complex; 4] {
    let k = c_sub(z[1], z[2]);
    let l = c_sub(z[1], z[0]);
    // (z − z₁)(z₂ − z₃) / ((z − z₃)(z₂ − z₁))
    [
        k,
        c_mul((-z[0].0, -z[0].1), k),
        l,
        c_mul((-z[2].0, -z[2].1), l),
    ]
}

/// The unit points `points` moved by the Möbius map of the sphere taking B's
/// feature points (`features[k].1`) onto A's (`ua[features[k].0]`): the
/// stereographic projection (from a pole none of them is at), the map of
/// the plane through the cross-ratio, and back.
fn mobius_onto(points: &[Vec3], features: &[(u32, u32)], ua: &[Vec3]) -> Vec<Vec3> {
    // Project from the pole farthest from every feature point.
    let features_points: Vec<Vec3> = features
        .iter()
        .flat_map(|&(i, j)| [ua[i as usize], normalize(points[j as usize])])
        .collect();
    let pole = [
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
    ]
    .into_iter()
    .max_by(|p, q| {
        let nearest = |x: &Vec3| {
            features_points
                .iter()
                .map(|f| dot(*f, *x))
                .fold(-1.0, f64::max)
        };
        nearest(q).total_cmp(&nearest(p))
    })
    .expect("six poles");
    // A frame with the pole as its third axis.
    let helper = if pole[0].abs() < 0.5 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let e1 = normalize(cross(helper, pole));
    let e2 = cross(pole, e1);
    let project = |p: Vec3| -> Complex {
        let p = normalize(p);
        let h = 1.0 - dot(p, pole);
        (dot(p, e1) / h, dot(p, e2) / h)
    };
    let lift = |w: Complex| -> Vec3 {
        let r2 = w.0 * w.0 + w.1 * w.1;
        let s = 1.0 / (1.0 + r2);
        add(
            add(scale(e1, 2.0 * w.0 * s), scale(e2, 2.0 * w.1 * s)),
            scale(pole, (r2 - 1.0) * s),
        )
    };
    let from = [0, 1, 2].map(|k| project(points[features[k].1 as usize]));
    let to = [0, 1, 2].map(|k| project(ua[features[k].0 as usize]));
    // T_to⁻¹ ∘ T_from as one matrix: [[s, −q], [−r, p]] · [[a, b], [c, d]], so
    // that no feature passes through ∞.
    let [a, b, c, d] = to_standard(from);
    let [p, q, r, s] = to_standard(to);
    let add_c = |x: Complex, y: Complex| (x.0 + y.0, x.1 + y.1);
    let m = [
        c_sub(c_mul(s, a), c_mul(q, c)),
        c_sub(c_mul(s, b), c_mul(q, d)),
        c_sub(c_mul(p, c), c_mul(r, a)),
        c_sub(c_mul(p, d), c_mul(r, b)),
    ];
    points
        .iter()
        .map(|&x| {
            let z = project(x);
            let denominator = add_c(c_mul(m[2], z), m[3]);
            if denominator.0 == 0.0 && denominator.1 == 0.0 {
                return pole;
            }
            lift(c_div(add_c(c_mul(m[0], z), m[1]), denominator))
        })
        .collect()
}

fn slerp(a: Vec3, b: Vec3, t: f64) -> Vec3 {
    let angle = dot(a, b).clamp(-1.0, 1.0).acos();
    if angle < 1e-12 {
        return b;
    }
    let s = angle.sin();
    normalize(add(
        scale(a, ((1.0 - t) * angle).sin() / s),
        scale(b, (t * angle).sin() / s),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(p: Vec3) -> Vec3 {
        normalize(p)
    }

    #[test]
    fn the_mobius_map_takes_three_points_onto_three_and_keeps_orientation() {
        let from = [
            unit([1.0, 0.2, 0.1]),
            unit([-0.3, 1.0, 0.4]),
            unit([0.1, -0.5, 1.0]),
        ];
        let to = [
            unit([0.2, 1.0, -0.3]),
            unit([-0.7, 0.3, 0.9]),
            unit([1.0, -0.1, 0.6]),
        ];
        // Same turning on both sides, as a map that is not mirrored needs.
        assert_eq!(
            orientation(from[0], from[1], from[2]) > 0.0,
            orientation(to[0], to[1], to[2]) > 0.0
        );
        // Small triangles around other points: a Möbius map (unlike its mirror)
        // keeps their orientation.
        let mut points: Vec<Vec3> = from.to_vec();
        for centre in [[0.3, 0.3, 0.3], [-1.0, -0.2, -0.1], [0.0, 0.1, -1.0]] {
            let c = unit(centre);
            let (e1, e2) = (
                unit(cross(c, [0.0, 0.0, 1.0])),
                unit(cross(c, unit(cross(c, [0.0, 0.0, 1.0])))),
            );
            for k in 0..3 {
                let angle = k as f64 * 2.0 * std::f64::consts::PI / 3.0;
                points.push(unit(add(
                    c,
                    scale(add(scale(e1, angle.cos()), scale(e2, angle.sin())), 1e-3),
                )));
            }
        }
        let features: Vec<(u32, u32)> = (0..3).map(|k| (k as u32, k as u32)).collect();
        let moved = mobius_onto(&points, &features, &to);
        for k in 0..3 {
            assert!(norm(sub(moved[k], to[k])) < 1e-12, "{k}: {:?}", moved[k]);
        }
        for p in &moved {
            assert!((norm(*p) - 1.0).abs() < 1e-12);
        }
        for t in 0..3 {
            let i = 3 + 3 * t;
            let before = orientation(points[i], points[i + 1], points[i + 2]);
            let after = orientation(moved[i], moved[i + 1], moved[i + 2]);
            assert!(before * after > 0.0, "triangle {t} turned over");
        }
        // The identity when the points are already there.
        let same = mobius_onto(&points, &features, &from);
        for (p, q) in same.iter().zip(&points) {
            assert!(norm(sub(*p, *q)) < 1e-12);
        }
    }
}
