//! The intrinsic shape parameters of the two ends of a morph and their
//! interpolation in t (thesis Eqs. 5.5, 5.6, 6.3, 6.4). This is the one
//! place where these quantities are defined for the interpolators.
//!
//! Per edge: the signed dihedral (bending) angle `l` and the length `l̃`.
//! Per face corner (indexed by the half-edge leaving the corner's vertex):
//! the interior angle `α` in (0, 2π), from which follow
//! * the outface angle (Eq. 5.1) at that corner of face b, taking the
//!   outface normal across the incoming edge to the one across the outgoing
//!   edge about `N_b`: `θ = π − α` (the reverse direction is `−θ`);
//! * the signed interior angle of Eq. 6.1: `θ̃ = −α` when c → b → a runs
//!   counter-clockwise around the face, `+α` otherwise;
//! * the turning angle of each half-edge within its face: the rotation about
//!   the face normal from the face's first half-edge to it,
//!   `φ(h_k) = Σ_{j=1..k} (π − α_j)`, which places every edge of a face in a
//!   frame carried by the face (docs/design.md §4.2, the frame form).
//!
//! For a pair all are linear in t. Dihedral angles live on a circle and are
//! interpolated along the difference wrapped into (−π, π]. Through a
//! keyframe sequence ([`MorphSequence`]) they follow C¹ splines through
//! every key ([`ScalarPath`], in `path.rs`), which the `intrinsic` plan reads
//! for pairs and sequences alike.

mod path;

pub use path::{unwrapped_angles, KeyTimes, PathPoint, ScalarPath, Scale};

use crate::geometry::angle::angle_difference;
use crate::mesh::{Connectivity, FaceId, HalfedgeId, Mesh, MeshError};
use std::f64::consts::PI;
use std::sync::Arc;

/// Two shapes on one connectivity: the one-to-one correspondence of
/// identical connectivity (vertex i of A goes to vertex i of B).
#[derive(Debug, Clone)]
pub struct MorphPair {
    pub a: Arc<Mesh>,
    pub b: Arc<Mesh>,
}

impl MorphPair {
    pub fn new(a: Arc<Mesh>, b: Arc<Mesh>) -> Result<MorphPair, MeshError> {
        let (ca, cb) = (a.connectivity(), b.connectivity());
        if !Arc::ptr_eq(ca, cb) && ca != cb {
            return Err(MeshError::ConnectivityMismatch {
                reason: describe_mismatch(ca, cb, ["A", "B"]),
            });
        }
        Ok(MorphPair { a, b })
    }

    pub fn connectivity(&self) -> &Arc<Connectivity> {
        self.a.connectivity()
    }
}

/// Poses on one connectivity at key times: a keyframe sequence (a pair is
/// the sequence of two keys at 0 and 1).
#[derive(Debug, Clone)]
pub struct MorphSequence {
    keys: Vec<Arc<Mesh>>,
    times: KeyTimes,
}

/// Why a sequence cannot be made.
#[derive(Debug, Clone)]
pub enum SequenceError {
    /// A key's connectivity differs from key 0's.
    Mesh(MeshError),
    /// The key times break [`KeyTimes::new`]'s rules.
    Times(String),
}

impl MorphSequence {
    /// `keys` at `times` (`None`: j / n); every key must share key 0's
    /// connectivity.
    pub fn new(keys: Vec<Arc<Mesh>>, times: Option<Vec<f64>>) -> Result<Self, SequenceError> {
        let times = match times {
            Some(times) => {
                if times.len() != keys.len() {
                    return Err(SequenceError::Times(format!(
                        "{} key times for {} keys: give one time per key",
                        times.len(),
                        keys.len()
                    )));
                }
                KeyTimes::new(times).map_err(SequenceError::Times)?
            }
            None if keys.len() < 2 => {
                return Err(SequenceError::Times(format!(
                    "a sequence needs at least 2 keys, got {}",
                    keys.len()
                )))
            }
            None => KeyTimes::uniform(keys.len()),
        };
        for (j, key) in keys.iter().enumerate().skip(1) {
            let (c0, cj) = (keys[0].connectivity(), key.connectivity());
            if !Arc::ptr_eq(c0, cj) && c0 != cj {
                let names = ["key 0".to_string(), format!("key {j}")];
                return Err(SequenceError::Mesh(MeshError::ConnectivityMismatch {
                    reason: describe_mismatch(c0, cj, [&names[0], &names[1]]),
                }));
            }
        }
        Ok(MorphSequence { keys, times })
    }

    /// The pair as the sequence of its two keys at 0 and 1.
    pub fn of_pair(pair: &MorphPair) -> MorphSequence {
        MorphSequence {
            keys: vec![pair.a.clone(), pair.b.clone()],
            times: KeyTimes::uniform(2),
        }
    }

    pub fn keys(&self) -> &[Arc<Mesh>] {
        &self.keys
    }

    pub fn times(&self) -> &KeyTimes {
        &self.times
    }

    pub fn connectivity(&self) -> &Arc<Connectivity> {
        self.keys[0].connectivity()
    }

    /// The same keys and times on another connectivity of the same
    /// vertices (`None` if a key is not valid on it).
    pub fn with_connectivity(&self, connectivity: &Arc<Connectivity>) -> Option<MorphSequence> {
        let keys = self
            .keys
            .iter()
            .map(|k| Mesh::with_connectivity(connectivity.clone(), k.positions().to_vec()).ok())
            .collect::<Option<Vec<_>>>()?;
        Some(MorphSequence {
            keys: keys.into_iter().map(Arc::new).collect(),
            times: self.times.clone(),
        })
    }

    /// Per key, one value of every scalar that `of` gives.
    pub fn per_key(&self, of: impl Fn(&Mesh) -> Vec<f64>) -> Vec<Vec<f64>> {
        self.keys.iter().map(|k| of(k)).collect()
    }
}

fn describe_mismatch(a: &Connectivity, b: &Connectivity, [name_a, name_b]: [&str; 2]) -> String {
    if a.vertex_count() != b.vertex_count() || a.face_count() != b.face_count() {
        return format!(
            "{name_a} has {} vertices and {} faces, {name_b} has {} vertices and {} faces",
            a.vertex_count(),
            a.face_count(),
            b.vertex_count(),
            b.face_count()
        );
    }
    for f in 0..a.face_count() {
        let face = crate::mesh::FaceId::new(f);
        if a.face_vertices(face) != b.face_vertices(face) {
            return format!(
                "face {face} is {:?} in {name_a} but {:?} in {name_b}",
                a.face_vertices(face),
                b.face_vertices(face)
            );
        }
    }
    "the faces are the same but the connectivity differs".to_string()
}

/// The intrinsic parameters of one shape.
#[derive(Debug, Clone)]
pub struct IntrinsicParameters {
    pub dihedral_angle: Vec<f64>,
    pub edge_length: Vec<f64>,
    pub interior_angle: Vec<f64>,
    pub turning_angle: Vec<f64>,
}

impl IntrinsicParameters {
    pub fn of(mesh: &Mesh) -> IntrinsicParameters {
        let c = mesh.connectivity();
        let interior = mesh.interior_angles().to_vec();
        let mut turning = vec![0.0; c.halfedge_count()];
        for f in 0..c.face_count() {
            let range = c.face_range(FaceId::new(f));
            let mut phi = 0.0;
            for h in range.start + 1..range.end {
                phi += PI - interior[h];
                turning[h] = phi;
            }
        }
        IntrinsicParameters {
            dihedral_angle: mesh.dihedral_angles().to_vec(),
            edge_length: mesh.edge_lengths().to_vec(),
            interior_angle: interior,
            turning_angle: turning,
        }
    }
}

/// The intrinsic parameters of every key of a sequence (a pair: its two
/// ends) at their times: what a plan builds its [`ScalarPath`]s from, in
/// its own order of the elements.
#[derive(Debug, Clone)]
pub struct KeyParameters {
    pub times: KeyTimes,
    pub keys: Vec<IntrinsicParameters>,
}

impl KeyParameters {
    pub fn of(sequence: &MorphSequence) -> KeyParameters {
        KeyParameters {
            times: sequence.times().clone(),
            keys: sequence
                .keys()
                .iter()
                .map(|k| IntrinsicParameters::of(k))
                .collect(),
        }
    }
}

/// The parameters of both ends, interpolated at any t (the thesis's lerp,
/// Eqs. 5.6 and 6.4, as the two-phase reference implementation reads it).
#[derive(Debug, Clone)]
pub struct PairParameters {
    pub a: IntrinsicParameters,
    pub b: IntrinsicParameters,
    /// `B − A` of each dihedral angle, wrapped into (−π, π].
    dihedral_change: Vec<f64>,
}

impl PairParameters {
    pub fn new(a: &Mesh, b: &Mesh) -> PairParameters {
        let a = IntrinsicParameters::of(a);
        let b = IntrinsicParameters::of(b);
        let dihedral_change = a
            .dihedral_angle
            .iter()
            .zip(&b.dihedral_angle)
            .map(|(&x, &y)| angle_difference(x, y))
            .collect();
        PairParameters {
            a,
            b,
            dihedral_change,
        }
    }

    /// `l(t)` of an edge (Eq. 5.6, along the shorter way round).
    #[inline]
    pub fn dihedral_angle(&self, edge: usize, t: f64) -> f64 {
        self.a.dihedral_angle[edge] + t * self.dihedral_change[edge]
    }

    /// `l̃(t)` of an edge (Eq. 6.4).
    #[inline]
    pub fn edge_length(&self, edge: usize, t: f64) -> f64 {
        lerp(self.a.edge_length[edge], self.b.edge_length[edge], t)
    }

    /// `α(t)` of a face corner.
    #[inline]
    pub fn interior_angle(&self, corner: HalfedgeId, t: f64) -> f64 {
        let h = corner.index();
        lerp(self.a.interior_angle[h], self.b.interior_angle[h], t)
    }

    /// The outface angle `θ(t) = π − α(t)` at a face corner (Eq. 5.5).
    #[inline]
    pub fn outface_angle(&self, corner: HalfedgeId, t: f64) -> f64 {
        PI - self.interior_angle(corner, t)
    }

    /// `φ(t)` of a half-edge within its face.
    #[inline]
    pub fn turning_angle(&self, h: HalfedgeId, t: f64) -> f64 {
        let h = h.index();
        lerp(self.a.turning_angle[h], self.b.turning_angle[h], t)
    }

    /// The dihedral angles' change from A to B, wrapped, per edge.
    pub fn dihedral_change(&self) -> &[f64] {
        &self.dihedral_change
    }
}

#[inline]
fn lerp(a: f64, b: f64, t: f64) -> f64 {
    crate::geometry::vector::lerp_scalar(a, b, t)
}
