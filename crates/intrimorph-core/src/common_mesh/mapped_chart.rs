//! The plane charts in which the untangling ([`super`]) places a region by
//! Tutte's method: the gnomonic chart for a region well inside one
//! hemisphere, and beyond one the stereographic chart from a point of the
//! region's complement (docs/different-connectivity.md §2.4).

use super::{Adjacency, CHART_COSINE};
use crate::geometry::vector::{add, cross, dot, normalize, scale, Vec3};

/// How far a region's chart may reach.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Reach {
    /// The gnomonic chart only: the region's boundary well inside one
    /// hemisphere, every triangle positive in the chart positive on the
    /// sphere.
    Hemisphere,
    /// Where the gnomonic chart cannot hold the region, the stereographic
    /// chart from a point of its complement: the whole sphere but that point
    /// in one plane, conformal, but its straight lines are not great arcs, so
    /// a triangle positive in the chart is positive on the sphere only when
    /// it is small against the chart's change of scale (the validity
    /// predicate judges every placement).
    Sphere,
}

/// A chart of the sphere onto a plane, oriented as the sphere is seen from
/// outside at the chart's centre.
pub(super) struct Chart {
    centre: Vec3,
    e1: Vec3,
    e2: Vec3,
    stereographic: bool,
}

impl Chart {
    /// The gnomonic chart (central projection onto the tangent plane) at the
    /// mean of some unit directions: great arcs map to straight lines, so a
    /// triangle positive in the chart is positive on the sphere. None when
    /// one of them lies outside the cap that [`CHART_COSINE`] bounds (not
    /// well inside one hemisphere).
    pub(super) fn gnomonic(mut directions: impl Iterator<Item = Vec3> + Clone) -> Option<Chart> {
        let centre = normalize(directions.clone().fold([0.0; 3], add));
        if directions.any(|d| dot(d, centre) < CHART_COSINE) {
            return None;
        }
        Some(Chart::at_centre(centre, false))
    }

    /// The stereographic chart from the unit point `pole` (projected to
    /// infinity), centred at its antipode.
    pub(super) fn stereographic(pole: Vec3) -> Chart {
        Chart::at_centre(scale(pole, -1.0), true)
    }

    /// The chart for a region (the `free` vertices' component) that must
    /// hold its `boundary` vertices' points: the gnomonic one at their mean,
    /// or with [`Reach::Sphere`] the stereographic one from
    /// [`complement_pole`] where the gnomonic one cannot hold them, and also
    /// where its centre lies on the complement's side (a region larger than a
    /// hemisphere with a compact boundary: the gnomonic chart at the
    /// boundary's mean is centred on the region's complement, and Tutte's
    /// method would fold the whole region; on a UV sphere's mirrored cap of
    /// 100° radius, 525 of 738 vertices).
    pub(super) fn for_region(
        boundary: &[u32],
        points: &[Vec3],
        adjacency: &Adjacency,
        free: &[bool],
        reach: Reach,
    ) -> Option<Chart> {
        let gnomonic = Chart::gnomonic(boundary.iter().map(|&v| normalize(points[v as usize])));
        if reach == Reach::Hemisphere {
            return gnomonic;
        }
        let Some(pole) = complement_pole(points, adjacency, free, boundary) else {
            return gnomonic;
        };
        match gnomonic {
            Some(chart) if dot(pole, chart.centre) <= 0.0 => Some(chart),
            _ => Some(Chart::stereographic(pole)),
        }
    }

    fn at_centre(centre: Vec3, stereographic: bool) -> Chart {
        let helper = if centre[0].abs() < 0.6 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let e1 = normalize(cross(helper, centre));
        Chart {
            centre,
            e1,
            e2: cross(centre, e1),
            stereographic,
        }
    }

    /// Where the chart projects the point `p` (any positive length).
    pub(super) fn at(&self, p: Vec3) -> [f64; 2] {
        let (p, height) = if self.stereographic {
            let p = normalize(p);
            (p, 1.0 + dot(p, self.centre))
        } else {
            (p, dot(p, self.centre))
        };
        [dot(p, self.e1) / height, dot(p, self.e2) / height]
    }

    /// The unit point that the chart projects to `x`.
    pub(super) fn point(&self, x: [f64; 2]) -> Vec3 {
        if self.stereographic {
            let squared = x[0] * x[0] + x[1] * x[1];
            return normalize(add(
                scale(self.centre, 1.0 - squared),
                add(scale(self.e1, 2.0 * x[0]), scale(self.e2, 2.0 * x[1])),
            ));
        }
        normalize(add(
            self.centre,
            add(scale(self.e1, x[0]), scale(self.e2, x[1])),
        ))
    }
}

/// How far from the pole of a stereographic chart every point it projects
/// stays, as 1 − cosine (about 8°): at the pole the projection divides by
/// zero, and a point lifted back from NaN would be the origin.
const POLE_CLEARANCE: f64 = 1e-2;

/// The unit point of the fixed vertex deepest inside the complement of a
/// region (the `free` vertices) that `boundary` (fixed vertices next to it)
/// bounds: the last one a breadth-first search over the fixed vertices from
/// `boundary` reaches (the smallest of the last layer). Searched from the
/// region's outer boundary, it lies in the outer complement, not in a hole,
/// and the stereographic chart from its point sends that boundary round the
/// region the right way. Mapped points may lie anywhere, so a vertex whose
/// point is within [`POLE_CLEARANCE`] of a boundary point is passed over for
/// the next-deepest. None when the search reaches no other fixed vertex or
/// none clear of the boundary.
pub(super) fn complement_pole(
    points: &[Vec3],
    adjacency: &Adjacency,
    free: &[bool],
    boundary: &[u32],
) -> Option<Vec3> {
    let mut reached = vec![false; points.len()];
    for &v in boundary {
        reached[v as usize] = true;
    }
    let mut layers: Vec<Vec<u32>> = Vec::new();
    let mut layer: Vec<u32> = boundary.to_vec();
    loop {
        let mut next = Vec::new();
        for &v in &layer {
            for &u in adjacency.neighbours_of(v as usize) {
                if !free[u as usize] && !reached[u as usize] {
                    reached[u as usize] = true;
                    next.push(u);
                }
            }
        }
        if next.is_empty() {
            break;
        }
        layers.push(next.clone());
        layer = next;
    }
    let directions: Vec<Vec3> = boundary
        .iter()
        .map(|&v| normalize(points[v as usize]))
        .collect();
    layers.into_iter().rev().find_map(|mut layer| {
        layer.sort_unstable();
        layer.into_iter().find_map(|v| {
            let pole = normalize(points[v as usize]);
            directions
                .iter()
                .all(|&d| 1.0 - dot(d, pole) >= POLE_CLEARANCE)
                .then_some(pole)
        })
    })
}
