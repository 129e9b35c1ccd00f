//! intrimorph-core: morphing closed genus-zero polyhedral meshes by
//! interpolating intrinsic shape parameters (after "Metamorphosis of
//! polyhedral models"). Pure Rust: no Python types; the PyO3 binding crate
//! wraps it.
//!
//! The layout follows the pipeline: `mesh` and `geometry` underneath;
//! `parameters` (the intrinsic parameters of a pair) and `interpolate` (the
//! plans) for two meshes of one connectivity, with `metrics` measuring the
//! in-betweens; `correspondence` (general correspondences, the exact search
//! of one-to-one ones, simplification) and `common_mesh` (embedding,
//! alignment, overlay and snapping) for meshes of different connectivity.

pub mod common_mesh;
pub mod correspondence;
pub mod geometry;
pub mod interpolate;
pub mod mesh;
pub mod metrics;
pub mod parameters;
mod solve;
#[cfg(test)]
mod test_meshes;

pub use geometry::vector::Vec3;
pub use interpolate::{evaluate_frames, plan, Interpolator, Method};
pub use mesh::{BuildReport, Connectivity, EdgeId, FaceId, HalfedgeId, Mesh, MeshError, VertexId};
pub use parameters::MorphPair;
