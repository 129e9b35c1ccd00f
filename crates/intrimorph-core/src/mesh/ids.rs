//! Typed element handles. Indices are `u32` to halve the memory of the
//! connectivity arrays; a mesh with more than 2³² − 1 half-edges is refused
//! by the builder.

use std::fmt;

macro_rules! handle {
    ($(#[$doc:meta])* $name:ident, $prefix:literal) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub struct $name(pub u32);

        impl $name {
            #[inline]
            pub fn index(self) -> usize {
                self.0 as usize
            }
            #[inline]
            pub fn new(index: usize) -> Self {
                Self(index as u32)
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, concat!($prefix, "{}"), self.0)
            }
        }
    };
}

handle!(
    /// A vertex of a mesh, printed `v12`.
    VertexId,
    "v"
);
handle!(
    /// A face (polygon) of a mesh, printed `f3`.
    FaceId,
    "f"
);
handle!(
    /// A half-edge: one side of an edge, owned by one face and running
    /// counter-clockwise around it seen from outside. Printed `h7`.
    HalfedgeId,
    "h"
);
handle!(
    /// An undirected edge (a pair of twin half-edges), printed `e5`.
    EdgeId,
    "e"
);

/// Marks an index slot that has no element.
pub(crate) const INVALID: u32 = u32::MAX;
