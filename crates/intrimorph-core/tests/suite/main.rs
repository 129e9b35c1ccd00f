//! The core crate's integration tests, in one binary: each file of `tests/` would be a
//! binary of its own, compiled and linked (with the release profile's LTO) apart — most of
//! the test build's time on a fresh clone. One module per subject.

mod common;
mod correspondence;
mod embedding;
mod geometry;
mod intersections;
mod metrics;
mod module_cycles;
mod numeric_robustness;
mod overlay;
mod plan_properties;
mod sampled;
mod search;
mod sequence;
mod sign_conventions;
mod simplify;
mod snap;
mod validation;
