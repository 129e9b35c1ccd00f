//! intrimorph-core: morphing closed genus-zero polyhedral meshes by
//! interpolating intrinsic shape parameters (after "Metamorphosis of
//! polyhedral models"). Pure Rust: no Python types; the PyO3 binding crate
//! wraps it.

pub mod align;
pub mod coarse_to_fine;
pub mod common;
pub mod correspondence;
pub mod embedding;
pub mod geometry;
pub mod interpolate;
pub mod intrinsic;
pub mod mesh;
pub mod metrics;
pub mod overlay;
pub mod search;
pub mod simplify;
pub mod snap;

pub use geometry::vector::Vec3;
pub use interpolate::{evaluate_frames, plan, Interpolator, Method, MorphPair};
pub use mesh::{BuildReport, Connectivity, EdgeId, FaceId, HalfedgeId, Mesh, MeshError, VertexId};
