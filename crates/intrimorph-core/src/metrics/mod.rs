//! Measures of an in-between M(t) against the interpolated intrinsic
//! parameters of the ends (DESIGN.md §5): how far its edge lengths and
//! bending angles are from the lerp of A's and B's, its volume against the
//! lerp of the end volumes, its area and its faces' planarity.

use crate::geometry::{self, vector::Vec3};
use crate::interpolate::MorphPair;
use crate::mesh::Connectivity;
use rayon::prelude::*;
use std::f64::consts::{PI, TAU};
use std::sync::Arc;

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

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMetrics {
    pub t: f64,
    pub volume: f64,
    /// `(1 − t) vol(A) + t vol(B)`.
    pub volume_lerp: f64,
    pub area: f64,
    /// Mean over edges of |len(t) − lerp(len)| / lerp(len).
    pub mean_edge_error: f64,
    /// Mean over edges of |bend(t) − lerp(bend)|, radians.
    pub mean_dihedral_error: f64,
    /// Largest face non-planarity (distance from the best-fit plane over
    /// the face diameter).
    pub max_face_nonplanarity: f64,
}

/// The t-independent references of a pair, computed once.
pub struct MetricsPlan {
    connectivity: Arc<Connectivity>,
    volume_a: f64,
    volume_b: f64,
    lengths_a: Vec<f64>,
    lengths_b: Vec<f64>,
    dihedrals_a: Vec<f64>,
    dihedrals_b: Vec<f64>,
}

impl MetricsPlan {
    pub fn new(pair: &MorphPair) -> MetricsPlan {
        MetricsPlan {
            connectivity: pair.connectivity().clone(),
            volume_a: pair.a.volume(),
            volume_b: pair.b.volume(),
            lengths_a: pair.a.edge_lengths().to_vec(),
            lengths_b: pair.b.edge_lengths().to_vec(),
            dihedrals_a: pair.a.dihedral_angles().to_vec(),
            dihedrals_b: pair.b.dihedral_angles().to_vec(),
        }
    }

    /// Measures one in-between at time `t`.
    pub fn measure(&self, t: f64, positions: &[Vec3]) -> FrameMetrics {
        let c = &*self.connectivity;
        let (volume, _) = geometry::volume_and_centroid(c, positions);
        let mut normals = vec![[0.0; 3]; c.face_count()];
        geometry::face_normals(c, positions, &mut normals);
        let mut lengths = vec![0.0; c.edge_count()];
        geometry::edge_lengths(c, positions, &mut lengths);
        let mut dihedrals = vec![0.0; c.edge_count()];
        geometry::dihedral_angles(c, positions, &normals, &mut dihedrals);
        let edges = c.edge_count() as f64;
        let mean_edge_error = lengths
            .iter()
            .zip(self.lengths_a.iter().zip(&self.lengths_b))
            .map(|(&l, (&a, &b))| {
                let expected = geometry::vector::lerp_scalar(a, b, t);
                (l - expected).abs() / expected
            })
            .sum::<f64>()
            / edges;
        let mean_dihedral_error = dihedrals
            .iter()
            .zip(self.dihedrals_a.iter().zip(&self.dihedrals_b))
            .map(|(&l, (&a, &b))| angle_difference(lerp_angle(a, b, t), l).abs())
            .sum::<f64>()
            / edges;
        let mut max_face_nonplanarity: f64 = 0.0;
        for f in 0..c.face_count() {
            max_face_nonplanarity = max_face_nonplanarity.max(geometry::face_nonplanarity(
                c,
                positions,
                crate::mesh::FaceId::new(f),
            ));
        }
        FrameMetrics {
            t,
            volume,
            volume_lerp: geometry::vector::lerp_scalar(self.volume_a, self.volume_b, t),
            area: geometry::surface_area(c, positions),
            mean_edge_error,
            mean_dihedral_error,
            max_face_nonplanarity,
        }
    }

    /// Measures consecutive frames (`ts.len() × V` positions) in parallel.
    pub fn measure_frames(&self, ts: &[f64], frames: &[Vec3]) -> Vec<FrameMetrics> {
        let v = self.connectivity.vertex_count();
        frames
            .par_chunks(v)
            .zip(ts.par_iter())
            .map(|(frame, &t)| self.measure(t, frame))
            .collect()
    }
}
