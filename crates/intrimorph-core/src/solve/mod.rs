//! The crate's linear solves: one sparse Cholesky (symbolic analysis once,
//! numeric factorisation and solves per frame), a nested-dissection order for
//! it, and, on them, the prefactored Laplacian solve that places all vertices
//! from per-edge vectors.

pub(crate) mod cholesky;
pub(crate) mod dissection;
pub(crate) mod laplacian;
pub(crate) mod minimum_degree;
#[cfg(test)]
mod ordering_tests;
pub(crate) mod supernodal;
