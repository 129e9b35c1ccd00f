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

    /// The chart for a region whose boundary points are `directions`: the
    /// gnomonic one, or with [`Reach::Sphere`] where that cannot hold them
    /// the stereographic one from [`complement_pole`].
    pub(super) fn for_region(
        directions: impl Iterator<Item = Vec3> + Clone,
        reach: Reach,
        points: &[Vec3],
        adjacency: &Adjacency,
        free: &[bool],
        component: &[u32],
    ) -> Option<Chart> {
        Chart::gnomonic(directions).or_else(|| match reach {
            Reach::Hemisphere => None,
            Reach::Sphere => complement_pole(points, adjacency, free, component)
                .map(|pole| Chart::stereographic(normalize(points[pole as usize]))),
        })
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
        if self.stereographic {
            let p = normalize(p);
            let height = 1.0 + dot(p, self.centre);
            return [dot(p, self.e1) / height, dot(p, self.e2) / height];
        }
        let height = dot(p, self.centre);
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

/// The fixed vertex deepest inside the complement of the region `component`
/// (free vertices): the last one a breadth-first search over the fixed
/// vertices from the region's boundary reaches (the smallest of the last
/// layer). A hole of the region is small beside its outer complement, so the
/// vertex lies there, and the stereographic chart from its point sends the
/// region's outer boundary round the region the right way. None when every
/// fixed vertex touches the region.
pub(super) fn complement_pole(
    points: &[Vec3],
    adjacency: &Adjacency,
    free: &[bool],
    component: &[u32],
) -> Option<u32> {
    let mut reached = vec![false; points.len()];
    let mut layer: Vec<u32> = Vec::new();
    for &v in component {
        for &u in adjacency.neighbours_of(v as usize) {
            if !free[u as usize] && !reached[u as usize] {
                reached[u as usize] = true;
                layer.push(u);
            }
        }
    }
    let mut depth = 0;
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
        layer = next;
        depth += 1;
    }
    if depth == 0 {
        return None;
    }
    layer.into_iter().min()
}
