//! The mesh model: immutable shared connectivity plus one set of positions,
//! with per-element quantities computed once, on first use.

pub(crate) mod connectivity;
mod error;
pub(crate) mod ids;
mod triangulate;

pub use connectivity::Connectivity;
pub use error::{Hint, MeshError, More};
pub use ids::{EdgeId, FaceId, HalfedgeId, VertexId};
pub use triangulate::{ring_triangles, triangulate_faces, Triangulation};

use crate::geometry::{self, vector::Vec3};
use std::sync::{Arc, OnceLock};

/// A face is degenerate when its area is below this fraction of its
/// diameter squared (a triangle whose height is 2e-12 of its base).
pub const DEGENERATE_RELATIVE_AREA: f64 = 1e-12;

/// Default tolerance of face non-planarity (distance from the best-fit
/// plane over the face diameter) above which a face counts as non-planar.
/// Coordinates printed with six decimals put planar faces of size 0.01 at
/// about 5e-5, so the default sits above that.
pub const DEFAULT_PLANARITY_TOLERANCE: f64 = 1e-4;

/// The largest coordinate magnitude a mesh may have. The algorithms form
/// products of up to the eighth power of the coordinates (a volume is cubic,
/// the squared norm of an area vector quartic, a Gauss–Newton normal matrix
/// of areas squares that again), summed over up to ~1e9 elements: with
/// |x| ≤ 1e30 the largest stays below 1e250, far from the 1.8e308 where
/// `f64` overflows.
pub const COORDINATE_LIMIT: f64 = 1e30;

/// The smallest bounding-box diagonal a mesh may have: the same products
/// must not underflow (below 2.2e-308 they lose precision, then vanish), and
/// 1e-30 to the eighth power is 1e-240.
pub const SMALLEST_EXTENT: f64 = 1e-30;

/// What building a mesh changed or noticed without rejecting it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BuildReport {
    /// The input had negative volume and every face was reversed.
    pub flipped: bool,
}

/// A validated closed, connected, consistently oriented genus-zero polygon
/// mesh with positive volume.
#[derive(Debug)]
pub struct Mesh {
    connectivity: Arc<Connectivity>,
    positions: Vec<Vec3>,
    face_normals: OnceLock<Vec<Vec3>>,
    face_areas: OnceLock<Vec<f64>>,
    edge_lengths: OnceLock<Vec<f64>>,
    dihedral_angles: OnceLock<Vec<f64>>,
    interior_angles: OnceLock<Vec<f64>>,
    outface_normals: OnceLock<Vec<Vec3>>,
    face_nonplanarities: OnceLock<Vec<f64>>,
    volume_and_centroid: OnceLock<(f64, Vec3)>,
}

impl Clone for Mesh {
    fn clone(&self) -> Self {
        Mesh::unchecked(self.connectivity.clone(), self.positions.clone())
    }
}

impl Mesh {
    /// Builds and validates a mesh from positions and CSR faces. A mesh
    /// whose faces are consistently oriented but whose volume is negative is
    /// reversed (reported in the [`BuildReport`]), not rejected.
    pub fn from_csr(
        positions: Vec<Vec3>,
        face_offsets: &[i64],
        face_vertices: &[i64],
    ) -> Result<(Mesh, BuildReport), MeshError> {
        check_range(&positions)?;
        let connectivity = Connectivity::from_csr(positions.len(), face_offsets, face_vertices)
            .map_err(|e| match e {
                MeshError::OpenBoundary {
                    a,
                    b,
                    face,
                    more,
                    hint: _,
                } => MeshError::OpenBoundary {
                    a,
                    b,
                    face,
                    more,
                    hint: Hint(seam_hint(&positions)),
                },
                other => other,
            })?;
        let mesh = Mesh::with_connectivity(Arc::new(connectivity), positions)?;
        if mesh.volume() < 0.0 {
            let reversed = Arc::new(mesh.connectivity.reversed());
            let flipped = Mesh::unchecked(reversed, mesh.positions);
            return Ok((flipped, BuildReport { flipped: true }));
        }
        Ok((mesh, BuildReport::default()))
    }

    /// A new shape on existing (already validated) connectivity: checks the
    /// geometric rules only (finite coordinates, no zero-area face). The
    /// volume may be of either sign: in-betweens are shapes too.
    pub fn with_connectivity(
        connectivity: Arc<Connectivity>,
        positions: Vec<Vec3>,
    ) -> Result<Mesh, MeshError> {
        if positions.len() != connectivity.vertex_count() {
            return Err(MeshError::ConnectivityMismatch {
                reason: format!(
                    "{} positions for {} vertices",
                    positions.len(),
                    connectivity.vertex_count()
                ),
            });
        }
        check_range(&positions)?;
        let mesh = Mesh::unchecked(connectivity, positions);
        mesh.check_faces_not_degenerate()?;
        Ok(mesh)
    }

    /// A super-graph's node values (M_A or M_B of a general correspondence):
    /// faces may be collapsed, so their normals, the dihedral angles at them
    /// and the interior angles are given, approximated from the other side
    /// (thesis §6.5.2); everything else is measured as usual.
    pub(crate) fn collapsed(
        connectivity: Arc<Connectivity>,
        positions: Vec<Vec3>,
        face_normals: Vec<Vec3>,
        dihedral_angles: Vec<f64>,
        interior_angles: Vec<f64>,
    ) -> Mesh {
        let mesh = Mesh::unchecked(connectivity, positions);
        let _ = mesh.face_normals.set(face_normals);
        let _ = mesh.dihedral_angles.set(dihedral_angles);
        let _ = mesh.interior_angles.set(interior_angles);
        mesh
    }

    fn unchecked(connectivity: Arc<Connectivity>, positions: Vec<Vec3>) -> Mesh {
        Mesh {
            connectivity,
            positions,
            face_normals: OnceLock::new(),
            face_areas: OnceLock::new(),
            edge_lengths: OnceLock::new(),
            dihedral_angles: OnceLock::new(),
            interior_angles: OnceLock::new(),
            outface_normals: OnceLock::new(),
            face_nonplanarities: OnceLock::new(),
            volume_and_centroid: OnceLock::new(),
        }
    }

    fn check_faces_not_degenerate(&self) -> Result<(), MeshError> {
        let mut first = None;
        let mut count = 0usize;
        let areas = self.face_areas();
        for (f, &area) in areas.iter().enumerate() {
            let face = FaceId::new(f);
            let diameter = geometry::face_diameter(&self.connectivity, &self.positions, face);
            let relative = if diameter > 0.0 {
                area / (diameter * diameter)
            } else {
                0.0
            };
            if relative < DEGENERATE_RELATIVE_AREA {
                count += 1;
                first.get_or_insert((face, relative));
            }
        }
        match first {
            Some((face, relative_area)) => Err(MeshError::DegenerateFace {
                face,
                relative_area,
                more: More(count - 1),
            }),
            None => Ok(()),
        }
    }

    pub fn connectivity(&self) -> &Arc<Connectivity> {
        &self.connectivity
    }
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }
    pub fn into_positions(self) -> Vec<Vec3> {
        self.positions
    }
    pub fn vertex_count(&self) -> usize {
        self.connectivity.vertex_count()
    }
    pub fn face_count(&self) -> usize {
        self.connectivity.face_count()
    }
    pub fn edge_count(&self) -> usize {
        self.connectivity.edge_count()
    }

    /// Unit outward normal per face, (F,).
    pub fn face_normals(&self) -> &[Vec3] {
        self.face_normals.get_or_init(|| {
            let mut out = vec![[0.0; 3]; self.face_count()];
            geometry::face_normals(&self.connectivity, &self.positions, &mut out);
            out
        })
    }
    /// Area per face, (F,).
    pub fn face_areas(&self) -> &[f64] {
        self.face_areas.get_or_init(|| {
            let mut out = vec![0.0; self.face_count()];
            geometry::face_areas(&self.connectivity, &self.positions, &mut out);
            out
        })
    }
    /// Length per edge, (E,).
    pub fn edge_lengths(&self) -> &[f64] {
        self.edge_lengths.get_or_init(|| {
            let mut out = vec![0.0; self.edge_count()];
            geometry::edge_lengths(&self.connectivity, &self.positions, &mut out);
            out
        })
    }
    /// Signed dihedral (bending) angle per edge in radians, (E,).
    pub fn dihedral_angles(&self) -> &[f64] {
        self.dihedral_angles.get_or_init(|| {
            let mut out = vec![0.0; self.edge_count()];
            geometry::dihedral_angles(
                &self.connectivity,
                &self.positions,
                self.face_normals(),
                &mut out,
            );
            out
        })
    }
    /// Interior angle per face corner (indexed by half-edge) in radians, (H,).
    pub fn interior_angles(&self) -> &[f64] {
        self.interior_angles.get_or_init(|| {
            let mut out = vec![0.0; self.connectivity.halfedge_count()];
            geometry::interior_angles(
                &self.connectivity,
                &self.positions,
                self.face_normals(),
                &mut out,
            );
            out
        })
    }
    /// Outface normal per half-edge, (H,).
    pub fn outface_normals(&self) -> &[Vec3] {
        self.outface_normals.get_or_init(|| {
            let mut out = vec![[0.0; 3]; self.connectivity.halfedge_count()];
            geometry::outface_normals(
                &self.connectivity,
                &self.positions,
                self.face_normals(),
                &mut out,
            );
            out
        })
    }
    /// Non-planarity per face, (F,).
    pub fn face_nonplanarities(&self) -> &[f64] {
        self.face_nonplanarities.get_or_init(|| {
            let mut out = vec![0.0; self.face_count()];
            geometry::face_nonplanarities(&self.connectivity, &self.positions, &mut out);
            out
        })
    }
    pub fn volume(&self) -> f64 {
        self.volume_centroid().0
    }
    pub fn centroid(&self) -> Vec3 {
        self.volume_centroid().1
    }
    fn volume_centroid(&self) -> (f64, Vec3) {
        *self
            .volume_and_centroid
            .get_or_init(|| geometry::volume_and_centroid(&self.connectivity, &self.positions))
    }
    pub fn surface_area(&self) -> f64 {
        self.face_areas().iter().sum()
    }
    /// Faces whose non-planarity exceeds `tolerance`.
    pub fn nonplanar_faces(&self, tolerance: f64) -> Vec<FaceId> {
        self.face_nonplanarities()
            .iter()
            .enumerate()
            .filter(|(_, &x)| x > tolerance)
            .map(|(f, _)| FaceId::new(f))
            .collect()
    }
}

fn check_finite(positions: &[Vec3]) -> Result<(), MeshError> {
    for (v, p) in positions.iter().enumerate() {
        if let Some(&value) = p.iter().find(|x| !x.is_finite()) {
            return Err(MeshError::NonFiniteCoordinate {
                vertex: VertexId::new(v),
                value,
            });
        }
    }
    Ok(())
}

/// Finite coordinates within [`COORDINATE_LIMIT`], spanning at least
/// [`SMALLEST_EXTENT`] (the supported numeric range).
fn check_range(positions: &[Vec3]) -> Result<(), MeshError> {
    check_finite(positions)?;
    for (v, p) in positions.iter().enumerate() {
        if let Some(&value) = p.iter().find(|x| x.abs() > COORDINATE_LIMIT) {
            return Err(MeshError::CoordinateOutOfRange {
                vertex: VertexId::new(v),
                value,
                limit: COORDINATE_LIMIT,
            });
        }
    }
    if positions.is_empty() {
        return Ok(());
    }
    let (low, high) = geometry::bounding_box(positions);
    let extent = geometry::vector::norm(geometry::vector::sub(high, low));
    // A mesh of no extent at all is refused as degenerate, face by face.
    if extent > 0.0 && extent < SMALLEST_EXTENT {
        return Err(MeshError::ExtentTooSmall {
            extent,
            limit: SMALLEST_EXTENT,
        });
    }
    Ok(())
}

/// When an open surface has vertices at identical positions, it was most
/// likely split at texture or normal seams: say how to weld it.
fn seam_hint(positions: &[Vec3]) -> Option<String> {
    let mut keys: Vec<[u64; 3]> = positions
        .iter()
        .map(|p| p.map(|x| (x + 0.0).to_bits()))
        .collect();
    keys.sort_unstable();
    let coincident = keys.windows(2).filter(|w| w[0] == w[1]).count();
    (coincident > 0).then(|| {
        format!(
            "{coincident} vertices share their position with another vertex, as in a file split at seams: weld coincident vertices (--weld)"
        )
    })
}
