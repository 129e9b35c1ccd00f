//! The crate's linear solves: one sparse Cholesky (symbolic analysis once,
//! numeric factorisation and solves per frame) and, on it, the prefactored
//! Laplacian solve that places all vertices from per-edge vectors.

pub(crate) mod cholesky;
pub(crate) mod laplacian;
