//! Measures of an in-between M(t) against the interpolated intrinsic
//! parameters of the ends (docs/design.md §5): how far its edge lengths and
//! bending angles are from the lerp of A's and B's, its volume against the
//! lerp of the end volumes, its area and its faces' planarity.

pub mod intersections;

use crate::geometry::angle::{angle_difference, lerp_angle};
use crate::geometry::{self, vector::Vec3};
use crate::mesh::Connectivity;
use crate::parameters::MorphPair;
use rayon::prelude::*;
use std::sync::Arc;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMetrics {
    pub t: f64,
    pub volume: f64,
    /// `(1 − t) vol(A) + t vol(B)`.
    pub volume_lerp: f64,
    pub area: f64,
    /// Over edges, |len(t) − lerp(len)| / lerp(len): mean and largest.
    pub mean_edge_error: f64,
    pub max_edge_error: f64,
    /// Over edges, |bend(t) − lerp(bend)| in radians: mean and largest.
    pub mean_dihedral_error: f64,
    pub max_dihedral_error: f64,
    /// Over face corners, |α(t) − lerp(α)| in radians: mean and largest.
    pub mean_interior_angle_error: f64,
    pub max_interior_angle_error: f64,
    /// Largest face non-planarity (distance from the best-fit plane over
    /// the face diameter).
    pub max_face_nonplanarity: f64,
    /// Pairs of faces that intersect other than where they meet, when asked.
    pub self_intersections: Option<usize>,
}

impl FrameMetrics {
    /// `volume / volume_lerp`.
    pub fn volume_ratio(&self) -> f64 {
        self.volume / self.volume_lerp
    }
}

/// The keys of a frame's metrics (metrics.json, the binding's dicts), each
/// spelled here only.
pub mod keys {
    pub const T: &str = "t";
    pub const VOLUME_RATIO: &str = "volume_ratio";
    pub const VOLUME: &str = "volume";
    pub const AREA: &str = "area";
    pub const MEAN_EDGE_ERROR: &str = "mean_edge_error";
    pub const MAX_EDGE_ERROR: &str = "max_edge_error";
    pub const MEAN_DIHEDRAL_ERROR: &str = "mean_dihedral_error";
    pub const MAX_DIHEDRAL_ERROR: &str = "max_dihedral_error";
    pub const MEAN_INTERIOR_ANGLE_ERROR: &str = "mean_interior_angle_error";
    pub const MAX_INTERIOR_ANGLE_ERROR: &str = "max_interior_angle_error";
    pub const MAX_FACE_NONPLANARITY: &str = "max_face_nonplanarity";
    pub const SELF_INTERSECTIONS: &str = "self_intersections";
    pub const CLOSURE_NORMAL_MEAN: &str = "closure_normal_mean";
    pub const CLOSURE_NORMAL_MAX: &str = "closure_normal_max";
    pub const CLOSURE_VERTEX_MEAN: &str = "closure_vertex_mean";
    pub const CLOSURE_VERTEX_MAX: &str = "closure_vertex_max";
    pub const VERTEX_DEFECT_MEAN: &str = "vertex_defect_mean";
    pub const VERTEX_DEFECT_MAX: &str = "vertex_defect_max";
    pub const AREA_RESIDUAL_MEAN: &str = "area_residual_mean";
    pub const AREA_RESIDUAL_MAX: &str = "area_residual_max";
    pub const AREA_CLOSURE_CHANGE: &str = "area_closure_change";
    pub const VOLUME_LERP: &str = "volume_lerp";
    pub const AREA_CONVERGED: &str = "area_converged";
}

/// What a metric is to the writers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MetricRole {
    /// The frame's time.
    Time,
    /// A measure of the in-between that a comparison ranks and plots.
    Compared,
    /// A reference the measures are taken against.
    Reference,
    /// A yes/no (or undefined) state of the frame.
    Flag,
}

/// Which of a metric's values over the frames is the worst.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Worst {
    /// None: larger is not worse (a volume, an area).
    Unranked,
    Largest,
    /// The one furthest from 1 (a ratio).
    FurthestFromOne,
}

/// One metric key with what it means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MetricKey {
    pub key: &'static str,
    pub description: &'static str,
    /// "1" for a pure number; "face diameter", "edge length": what it is
    /// measured in.
    pub unit: &'static str,
    pub role: MetricRole,
    pub worst: Worst,
}

/// Every key a frame's metrics can have, in the order a report lists them.
pub const METRIC_KEYS: &[MetricKey] = &[
    MetricKey {
        key: keys::T,
        description: "time of the in-between, 0 at A and 1 at B",
        unit: "1",
        role: MetricRole::Time,
        worst: Worst::Unranked,
    },
    MetricKey {
        key: keys::VOLUME_RATIO,
        description: "volume / lerp of the end volumes",
        unit: "1",
        role: MetricRole::Compared,
        worst: Worst::FurthestFromOne,
    },
    MetricKey {
        key: keys::VOLUME,
        description: "signed volume",
        unit: "length³",
        role: MetricRole::Compared,
        worst: Worst::Unranked,
    },
    MetricKey {
        key: keys::AREA,
        description: "surface area",
        unit: "length²",
        role: MetricRole::Compared,
        worst: Worst::Unranked,
    },
    MetricKey {
        key: keys::MEAN_EDGE_ERROR,
        description: "mean relative edge-length error",
        unit: "1",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::MAX_EDGE_ERROR,
        description: "largest relative edge-length error",
        unit: "1",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::MEAN_DIHEDRAL_ERROR,
        description: "mean dihedral error (rad)",
        unit: "rad",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::MAX_DIHEDRAL_ERROR,
        description: "largest dihedral error (rad)",
        unit: "rad",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::MEAN_INTERIOR_ANGLE_ERROR,
        description: "mean interior-angle error (rad)",
        unit: "rad",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::MAX_INTERIOR_ANGLE_ERROR,
        description: "largest interior-angle error (rad)",
        unit: "rad",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::MAX_FACE_NONPLANARITY,
        description: "largest face non-planarity",
        unit: "face diameter",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::SELF_INTERSECTIONS,
        description: "self-intersecting face pairs",
        unit: "count",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::CLOSURE_NORMAL_MEAN,
        description: "mean closure error of normals (rad)",
        unit: "rad",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::CLOSURE_NORMAL_MAX,
        description: "largest closure error of normals (rad)",
        unit: "rad",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::CLOSURE_VERTEX_MEAN,
        description: "mean closure error of vertices (/ edge)",
        unit: "edge length",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::CLOSURE_VERTEX_MAX,
        description: "largest closure error of vertices (/ edge)",
        unit: "edge length",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::VERTEX_DEFECT_MEAN,
        description: "mean vertex defect: distance from its planes (/ edge)",
        unit: "edge length",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::VERTEX_DEFECT_MAX,
        description: "largest vertex defect (/ edge)",
        unit: "edge length",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::AREA_RESIDUAL_MEAN,
        description: "mean relative face-area residual (fag-egi)",
        unit: "1",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::AREA_RESIDUAL_MAX,
        description: "largest relative face-area residual (fag-egi)",
        unit: "1",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::AREA_CLOSURE_CHANGE,
        description: "largest relative change closing the lerped areas",
        unit: "1",
        role: MetricRole::Compared,
        worst: Worst::Largest,
    },
    MetricKey {
        key: keys::VOLUME_LERP,
        description: "lerp of the end volumes",
        unit: "length³",
        role: MetricRole::Reference,
        worst: Worst::Unranked,
    },
    MetricKey {
        key: keys::AREA_CONVERGED,
        description: "whether the area fit reached its tolerance (fag-egi)",
        unit: "flag",
        role: MetricRole::Flag,
        worst: Worst::Unranked,
    },
];

/// What to measure beyond the O(E) quantities.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MeasureOptions {
    /// Count self-intersecting face pairs (O(F log F)).
    pub self_intersections: bool,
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
    interior_a: Vec<f64>,
    interior_b: Vec<f64>,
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
            interior_a: pair.a.interior_angles().to_vec(),
            interior_b: pair.b.interior_angles().to_vec(),
        }
    }

    /// Measures one in-between at time `t`.
    pub fn measure(&self, t: f64, positions: &[Vec3], options: MeasureOptions) -> FrameMetrics {
        let c = &*self.connectivity;
        let lerp = geometry::vector::lerp_scalar;
        let (volume, _) = geometry::volume_and_centroid(c, positions);
        let mut normals = vec![[0.0; 3]; c.face_count()];
        geometry::face_normals(c, positions, &mut normals);
        let mut values = vec![0.0; c.edge_count()];
        geometry::edge_lengths(c, positions, &mut values);
        let (mean_edge_error, max_edge_error) = mean_and_max(
            values
                .iter()
                .zip(self.lengths_a.iter().zip(&self.lengths_b))
                .filter_map(|(&l, (&a, &b))| {
                    // An edge collapsed at this end has no relative error.
                    let expected = lerp(a, b, t);
                    (expected > 0.0).then(|| (l - expected).abs() / expected)
                }),
        );
        geometry::dihedral_angles(c, positions, &normals, &mut values);
        let (mean_dihedral_error, max_dihedral_error) = mean_and_max(
            values
                .iter()
                .zip(self.dihedrals_a.iter().zip(&self.dihedrals_b))
                .map(|(&l, (&a, &b))| angle_difference(lerp_angle(a, b, t), l).abs()),
        );
        let mut corners = vec![0.0; c.halfedge_count()];
        geometry::interior_angles(c, positions, &normals, &mut corners);
        let (mean_interior_angle_error, max_interior_angle_error) = mean_and_max(
            corners
                .iter()
                .zip(self.interior_a.iter().zip(&self.interior_b))
                .map(|(&x, (&a, &b))| (x - lerp(a, b, t)).abs()),
        );
        let max_face_nonplanarity = (0..c.face_count())
            .map(|f| geometry::face_nonplanarity(c, positions, crate::mesh::FaceId::new(f)))
            .fold(0.0, f64::max);
        FrameMetrics {
            t,
            volume,
            volume_lerp: lerp(self.volume_a, self.volume_b, t),
            area: geometry::surface_area(c, positions),
            mean_edge_error,
            max_edge_error,
            mean_dihedral_error,
            max_dihedral_error,
            mean_interior_angle_error,
            max_interior_angle_error,
            max_face_nonplanarity,
            self_intersections: options
                .self_intersections
                .then(|| intersections::self_intersecting_face_pairs(c, positions)),
        }
    }

    /// Measures consecutive frames (`ts.len() × V` positions) in parallel.
    pub fn measure_frames(
        &self,
        ts: &[f64],
        frames: &[Vec3],
        options: MeasureOptions,
    ) -> Vec<FrameMetrics> {
        let v = self.connectivity.vertex_count();
        frames
            .par_chunks(v)
            .zip(ts.par_iter())
            .map(|(frame, &t)| self.measure(t, frame, options))
            .collect()
    }
}

fn mean_and_max(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0usize);
    for x in values {
        sum += x;
        max = max.max(x);
        n += 1;
    }
    (if n > 0 { sum / n as f64 } else { 0.0 }, max)
}

#[cfg(test)]
mod key_table {
    use super::*;

    #[test]
    fn keys_are_unique_and_the_time_comes_first() {
        let mut seen = std::collections::HashSet::new();
        assert!(METRIC_KEYS.iter().all(|entry| seen.insert(entry.key)));
        assert_eq!(METRIC_KEYS[0].key, keys::T);
        assert_eq!(METRIC_KEYS[0].role, MetricRole::Time);
        assert_eq!(
            METRIC_KEYS
                .iter()
                .filter(|entry| entry.role == MetricRole::Time)
                .count(),
            1
        );
    }
}
