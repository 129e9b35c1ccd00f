//! Why a mesh is not a valid closed genus-zero polyhedron (thesis Def. 2.1
//! plus what the algorithms assume, docs/design.md §3.4). Every variant names the
//! element that breaks the rule, so a user can find it in their file.

use super::ids::{FaceId, VertexId};
use thiserror::Error;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum MeshError {
    #[error("the mesh is empty: it has {vertices} vertices and {faces} faces")]
    Empty { vertices: usize, faces: usize },

    #[error("positions must have shape (n, 3): got a flat array of {len} values")]
    PositionShape { len: usize },

    #[error("face offsets are malformed: {reason}")]
    FaceOffsets { reason: String },

    #[error("the mesh is too large: {halfedges} face corners exceed the 2^32 - 1 limit")]
    TooLarge { halfedges: usize },

    #[error("vertex {vertex} has a non-finite coordinate ({value}): coordinates must be finite")]
    NonFiniteCoordinate { vertex: VertexId, value: f64 },

    #[error("vertex {vertex} has coordinate {value:e}: outside the supported range |x| \u{2264} {limit:e} (the algorithms form products of up to the eighth power of the coordinates, which must stay finite)")]
    CoordinateOutOfRange {
        vertex: VertexId,
        value: f64,
        limit: f64,
    },

    #[error("the mesh spans only {extent:.3e} (its bounding-box diagonal): below the supported smallest size {limit:e} (products of its coordinates would underflow to zero); scale it up")]
    ExtentTooSmall { extent: f64, limit: f64 },

    #[error(
        "face {face} refers to vertex index {index}, but there are only {vertex_count} vertices"
    )]
    FaceIndexOutOfRange {
        face: FaceId,
        index: i64,
        vertex_count: usize,
    },

    #[error("face {face} has {count} vertices: a face needs at least 3")]
    FaceTooFewVertices { face: FaceId, count: usize },

    #[error("face {face} visits vertex {vertex} twice: a face must not repeat a vertex")]
    RepeatedVertexInFace { face: FaceId, vertex: VertexId },

    #[error("edge {a}\u{2013}{b} has {faces} faces: not a manifold{more}")]
    NonManifoldEdge {
        a: VertexId,
        b: VertexId,
        faces: usize,
        more: More,
    },

    #[error("edge {a}\u{2013}{b} is traversed in the same direction by faces {face_1} and {face_2}: the faces are not consistently oriented{more}")]
    InconsistentOrientation {
        a: VertexId,
        b: VertexId,
        face_1: FaceId,
        face_2: FaceId,
        more: More,
    },

    #[error("edge {a}\u{2013}{b} has only one face (face {face}): the surface is open, not closed{more}{hint}")]
    OpenBoundary {
        a: VertexId,
        b: VertexId,
        face: FaceId,
        more: More,
        hint: Hint,
    },

    #[error("vertex {vertex} is on no face{more}")]
    UnreferencedVertex { vertex: VertexId, more: More },

    #[error("vertex {vertex} is pinched: its faces form {fans} separate fans, not one (a non-manifold vertex){more}{hint}")]
    NonManifoldVertex {
        vertex: VertexId,
        fans: usize,
        more: More,
        hint: Hint,
    },

    #[error("vertex {vertex} is on {faces} faces: every vertex needs at least 3{more}")]
    VertexTooFewFaces {
        vertex: VertexId,
        faces: usize,
        more: More,
    },

    #[error("the surface has {components} separate components (face {face} is not connected to face f0): a mesh must be one connected piece")]
    Disconnected { components: usize, face: FaceId },

    #[error("the surface has genus {genus} (V - E + F = {euler}): only genus-zero (sphere-like) meshes can be morphed")]
    WrongGenus { genus: i64, euler: i64 },

    #[error("face {face} has zero area (relative area {relative_area:.3e}): faces must not be degenerate{more}")]
    DegenerateFace {
        face: FaceId,
        relative_area: f64,
        more: More,
    },

    #[error("the meshes do not share connectivity: {reason}")]
    ConnectivityMismatch { reason: String },

    #[error("{method} does not apply: {reason}")]
    MethodNotApplicable {
        method: &'static str,
        reason: String,
    },
}

impl MeshError {
    /// A stable machine-readable name of the rule that is broken; the Python
    /// layer maps it to an exception class.
    pub fn rule(&self) -> &'static str {
        match self {
            MeshError::Empty { .. } => "empty",
            MeshError::PositionShape { .. } => "position_shape",
            MeshError::FaceOffsets { .. } => "face_offsets",
            MeshError::TooLarge { .. } => "too_large",
            MeshError::NonFiniteCoordinate { .. } => "non_finite_coordinate",
            MeshError::CoordinateOutOfRange { .. } | MeshError::ExtentTooSmall { .. } => {
                "coordinate_range"
            }
            MeshError::FaceIndexOutOfRange { .. } => "face_index_out_of_range",
            MeshError::FaceTooFewVertices { .. } => "face_too_few_vertices",
            MeshError::RepeatedVertexInFace { .. } => "repeated_vertex_in_face",
            MeshError::NonManifoldEdge { .. } => "non_manifold_edge",
            MeshError::InconsistentOrientation { .. } => "inconsistent_orientation",
            MeshError::OpenBoundary { .. } => "open_boundary",
            MeshError::UnreferencedVertex { .. } => "unreferenced_vertex",
            MeshError::NonManifoldVertex { .. } => "non_manifold_vertex",
            MeshError::VertexTooFewFaces { .. } => "vertex_too_few_faces",
            MeshError::Disconnected { .. } => "disconnected",
            MeshError::WrongGenus { .. } => "wrong_genus",
            MeshError::DegenerateFace { .. } => "degenerate_face",
            MeshError::ConnectivityMismatch { .. } => "connectivity_mismatch",
            MeshError::MethodNotApplicable { .. } => "method_not_applicable",
        }
    }
}

/// "and N more like it", printed after the first offending element.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct More(pub usize);

impl std::fmt::Display for More {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            0 => Ok(()),
            1 => write!(f, " (and 1 more like it)"),
            n => write!(f, " (and {n} more like it)"),
        }
    }
}

/// An optional hint appended to a message, e.g. to suggest welding.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Hint(pub Option<String>);

impl std::fmt::Display for Hint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0 {
            None => Ok(()),
            Some(h) => write!(f, "; {h}"),
        }
    }
}
