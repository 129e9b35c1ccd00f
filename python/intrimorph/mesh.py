"""The mesh model of the Python API.

A :class:`Mesh` is a validated closed, connected, consistently oriented genus-zero
polygon mesh (triangles, quads, any planar polygons) with positive volume. The
connectivity and every per-element quantity live in the native engine; this class
hands them out as read-only numpy arrays, computed once on first use.

Faces are given either as a list of index lists (``[[0, 3, 2, 1], [4, 5, 6], ...]``)
or in CSR form, ``(offsets, indices)``: face ``f`` is
``indices[offsets[f]:offsets[f + 1]]``, counter-clockwise seen from outside.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from functools import cached_property
from typing import Literal

import numpy as np
import numpy.typing as npt

from . import _core
from .errors import InvalidMeshError, NonPlanarWarning, OrientationWarning

FloatArray = npt.NDArray[np.float64]
IndexArray = npt.NDArray[np.int64]
FacesLike = Sequence[Sequence[int]] | tuple[npt.ArrayLike, npt.ArrayLike] | npt.NDArray[np.integer]

#: Default non-planarity tolerance: distance of a face's vertices from its best-fit
#: plane divided by the face's diameter.
PLANARITY_TOLERANCE: float = float(_core.DEFAULT_PLANARITY_TOLERANCE)

#: The supported numeric range: every coordinate finite with |x| ≤ COORDINATE_LIMIT, and
#: the mesh's bounding-box diagonal at least SMALLEST_EXTENT (a mesh outside it raises
#: :class:`~intrimorph.errors.CoordinateRangeError`). The algorithms form products of up
#: to the eighth power of the coordinates, which must neither overflow nor underflow.
COORDINATE_LIMIT: float = float(_core.COORDINATE_LIMIT)
SMALLEST_EXTENT: float = float(_core.SMALLEST_EXTENT)

TriangulateMode = Literal["nonplanar", "all", "none"]


def faces_to_csr(faces: FacesLike) -> tuple[IndexArray, IndexArray]:
    """Converts faces to CSR arrays ``(offsets (F+1,) int64, indices (sum of sizes,) int64)``.

    Accepts a list of index lists, an (F, k) integer array (all faces of size k), or an
    ``(offsets, indices)`` pair.
    """
    if isinstance(faces, tuple) and len(faces) == 2:
        offsets = np.ascontiguousarray(faces[0], dtype=np.int64)
        indices = np.ascontiguousarray(faces[1], dtype=np.int64)
        return offsets, indices
    if isinstance(faces, np.ndarray):
        if faces.ndim != 2:
            raise ValueError(f"a face array must have shape (F, k), got {faces.shape}")
        count, size = faces.shape
        offsets = np.arange(count + 1, dtype=np.int64) * size
        return offsets, np.ascontiguousarray(faces.reshape(-1), dtype=np.int64)
    sizes = np.fromiter((len(f) for f in faces), dtype=np.int64, count=len(faces))
    offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    indices = np.fromiter(
        (int(i) for f in faces for i in f), dtype=np.int64, count=int(offsets[-1])
    )
    return offsets, indices


def _readonly(array: npt.NDArray[np.generic]) -> npt.NDArray[np.generic]:
    array.flags.writeable = False
    return array


class Mesh:
    """A validated closed genus-zero polygon mesh.

    Build one with :meth:`Mesh.from_faces` (or :func:`intrimorph.load`). Raises a
    subclass of :class:`~intrimorph.errors.InvalidMeshError` naming the element and the
    rule when the input is not valid. A mesh whose faces are consistently oriented but
    whose volume is negative is reversed with an :class:`OrientationWarning`. Coordinates
    must lie within ±:data:`COORDINATE_LIMIT` (1e30) and the mesh must span at least
    :data:`SMALLEST_EXTENT` (1e-30); otherwise :class:`CoordinateRangeError`.
    """

    __slots__ = ("__dict__", "_core", "name")

    #: Whether a :class:`~intrimorph.Morph` of this mesh takes apart by default the
    #: in-betweens' crossings that neither end has (a resampled domain's far end: issue 22).
    takes_contacts_apart: bool = False

    def __init__(self, core: _core.CoreMesh, name: str = "mesh") -> None:
        self._core = core
        self.name = name

    @classmethod
    def from_faces(
        cls,
        positions: npt.ArrayLike,
        faces: FacesLike,
        *,
        name: str = "mesh",
    ) -> Mesh:
        """Builds and validates a mesh.

        ``positions``: (V, 3) float64 vertex coordinates. ``faces``: see the module
        docstring. ``name`` prefixes error and warning messages (a file name, say).
        """
        points = np.ascontiguousarray(positions, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise InvalidMeshError(
                f"{name}: positions must have shape (V, 3), got {points.shape}", "position_shape"
            )
        offsets, indices = faces_to_csr(faces)
        try:
            core, flipped = _core.CoreMesh.build(points, offsets, indices)
        except InvalidMeshError as error:
            raise error.with_source(name) from None
        if flipped:
            warnings.warn(
                f"{name}: the surface had negative volume (faces oriented inwards); "
                "every face was reversed",
                OrientationWarning,
                stacklevel=2,
            )
        return cls(core, name)

    def with_positions(self, positions: npt.ArrayLike, *, name: str | None = None) -> Mesh:
        """The same connectivity with new (V, 3) float64 positions.

        Only the geometric rules are checked (finite coordinates in the supported range, no
        zero-area face); the volume may have either sign (an in-between of a morph may be
        inside out).
        """
        points = np.ascontiguousarray(positions, dtype=np.float64)
        label = name or self.name
        try:
            core = self._core.with_positions(points)
        except InvalidMeshError as error:
            raise error.with_source(label) from None
        return Mesh(core, label)

    def same_connectivity(self, other: Mesh) -> bool:
        """True when ``other`` has exactly the same faces (vertex i ↔ vertex i)."""
        return bool(self._core.same_connectivity(other._core))

    # ---- counts -------------------------------------------------------------------
    @property
    def vertex_count(self) -> int:
        return int(self._core.vertex_count)

    @property
    def face_count(self) -> int:
        return int(self._core.face_count)

    @property
    def edge_count(self) -> int:
        return int(self._core.edge_count)

    @property
    def halfedge_count(self) -> int:
        """Number of face corners (each is the start of one half-edge)."""
        return int(self._core.halfedge_count)

    @property
    def euler_characteristic(self) -> int:
        """V − E + F (2 for every valid mesh)."""
        return int(self._core.euler_characteristic)

    @property
    def genus(self) -> int:
        return (2 - self.euler_characteristic) // 2

    # ---- arrays -------------------------------------------------------------------
    @cached_property
    def positions(self) -> FloatArray:
        """(V, 3) float64 vertex coordinates (read-only)."""
        return _readonly(self._core.positions())  # type: ignore[return-value]

    @cached_property
    def face_offsets(self) -> IndexArray:
        """(F + 1,) int64 CSR offsets: face f is ``face_vertices[offsets[f]:offsets[f+1]]``."""
        return _readonly(self._core.face_offsets())  # type: ignore[return-value]

    @cached_property
    def face_vertices(self) -> IndexArray:
        """(H,) int64 vertex indices of all faces, concatenated, counter-clockwise."""
        return _readonly(self._core.face_vertices())  # type: ignore[return-value]

    @cached_property
    def face_sizes(self) -> IndexArray:
        """(F,) int64 number of vertices of each face."""
        return _readonly(np.diff(self.face_offsets))  # type: ignore[return-value]

    @property
    def faces(self) -> list[list[int]]:
        """The faces as a list of vertex index lists."""
        idx = self.face_vertices.tolist()
        off = self.face_offsets.tolist()
        return [idx[off[f] : off[f + 1]] for f in range(self.face_count)]

    @cached_property
    def edges(self) -> IndexArray:
        """(E, 2) int64 vertex pairs of the edges, smaller index first."""
        return _readonly(self._core.edges())  # type: ignore[return-value]

    @cached_property
    def edge_faces(self) -> IndexArray:
        """(E, 2) int64: the two faces of each edge (the face adjacency, FAG)."""
        return _readonly(self._core.edge_faces())  # type: ignore[return-value]

    @cached_property
    def triangles(self) -> IndexArray:
        """(T, 3) int64: the faces split into triangles as :meth:`triangulated` splits them
        (a triangle mesh's own faces), without building that mesh."""
        if bool((self.face_sizes == 3).all()):
            split = self.face_vertices
        else:
            _, split, _ = self._core.triangulate(np.ones(self.face_count, dtype=bool))
        return _readonly(np.ascontiguousarray(np.asarray(split).reshape(-1, 3), dtype=np.int64))  # type: ignore[return-value]

    @cached_property
    def face_normals(self) -> FloatArray:
        """(F, 3) float64 unit outward face normals (Newell's method, polygon-safe)."""
        return _readonly(self._core.face_normals())  # type: ignore[return-value]

    @cached_property
    def face_areas(self) -> FloatArray:
        """(F,) float64 face areas."""
        return _readonly(self._core.face_areas())  # type: ignore[return-value]

    @cached_property
    def edge_lengths(self) -> FloatArray:
        """(E,) float64 edge lengths, in the order of :attr:`edges`."""
        return _readonly(self._core.edge_lengths())  # type: ignore[return-value]

    @cached_property
    def dihedral_angles(self) -> FloatArray:
        """(E,) float64 signed bending angles in radians, in (−π, π].

        Positive at a convex edge, negative at a reflex edge, 0 between coplanar faces;
        the angle between the two face normals, not the interior angle between the faces.
        """
        return _readonly(self._core.dihedral_angles())  # type: ignore[return-value]

    @cached_property
    def interior_angles(self) -> FloatArray:
        """(H,) float64 interior angle of each face corner in radians, in (0, 2π).

        Indexed like :attr:`face_vertices`: entry k is the corner at vertex
        ``face_vertices[k]`` of its face. Above π at a reflex corner.
        """
        return _readonly(self._core.interior_angles())  # type: ignore[return-value]

    @cached_property
    def outface_normals(self) -> FloatArray:
        """(H, 3) float64 outface normals: for corner k, the unit vector in the face's
        plane, perpendicular to the edge from ``face_vertices[k]`` to the next vertex,
        pointing out of the face across that edge."""
        return _readonly(self._core.outface_normals())  # type: ignore[return-value]

    @cached_property
    def face_nonplanarity(self) -> FloatArray:
        """(F,) float64: largest distance of a face's vertices from its best-fit plane
        divided by the face's diameter (0 for triangles)."""
        return _readonly(self._core.face_nonplanarities())  # type: ignore[return-value]

    # ---- scalars ------------------------------------------------------------------
    @property
    def volume(self) -> float:
        """Signed enclosed volume (positive for a valid mesh)."""
        return float(self._core.volume)

    @property
    def surface_area(self) -> float:
        return float(self._core.surface_area)

    @property
    def centroid(self) -> FloatArray:
        """(3,) float64 centre of gravity of the enclosed solid (volume centroid)."""
        return np.array(self._core.centroid, dtype=np.float64)

    @property
    def bounding_box(self) -> tuple[FloatArray, FloatArray]:
        """((3,), (3,)) float64 minimum and maximum corners."""
        return self.positions.min(axis=0), self.positions.max(axis=0)

    def nonplanar_faces(self, tolerance: float = PLANARITY_TOLERANCE) -> IndexArray:
        """(k,) int64 indices of the faces whose non-planarity exceeds ``tolerance``."""
        return np.flatnonzero(self.face_nonplanarity > tolerance).astype(np.int64)

    def warn_nonplanar(self, tolerance: float = PLANARITY_TOLERANCE) -> None:
        """Issues a :class:`NonPlanarWarning` when some faces are off their plane."""
        bad = self.nonplanar_faces(tolerance)
        if len(bad):
            worst = int(bad[np.argmax(self.face_nonplanarity[bad])])
            warnings.warn(
                f"{self.name}: {len(bad)} of {self.face_count} faces are not planar "
                f"(worst: face f{worst}, {self.face_nonplanarity[worst]:.3g} of its diameter "
                f"off its plane; tolerance {tolerance:g})",
                NonPlanarWarning,
                stacklevel=2,
            )

    def triangulated(self, split: npt.ArrayLike | None = None) -> tuple[Mesh, IndexArray]:
        """This mesh with faces split into triangles (no new vertices).

        ``split``: (F,) bool mask of the faces to split; all faces when omitted. Returns
        the new mesh and (F',) int64 ``source_face``: the original face of each new face.
        """
        mask = (
            np.ones(self.face_count, dtype=bool)
            if split is None
            else np.ascontiguousarray(split, dtype=bool)
        )
        offsets, indices, source = self._core.triangulate(mask)
        core, _ = _core.CoreMesh.build(self.positions, offsets, indices)
        return Mesh(core, self.name), source

    def self_intersections(self, touching: npt.ArrayLike | None = None) -> IndexArray:
        """(k, 2) int64 pairs of faces (smaller index first, sorted) that intersect other
        than where they meet: exact predicates; touching counts, sharing an edge or vertex
        does not. ``touching``: face indices; then only the pairs with at least one of
        them (searched around those faces only: where only they moved, the pairs among
        the others are as before); a (F,) bool mask of them is taken as its indices."""
        if touching is None:
            return self._core.self_intersections()
        chosen = np.asarray(touching)
        if chosen.dtype == np.bool_:
            chosen = np.flatnonzero(chosen)
        elif chosen.size and not np.issubdtype(chosen.dtype, np.integer):
            raise TypeError(f"touching: face indices (integers), not {chosen.dtype}")
        faces = np.ascontiguousarray(chosen, dtype=np.int64).reshape(-1)
        return self._core.self_intersections_touching(faces)

    def face_size_histogram(self) -> dict[int, int]:
        """Number of faces of each size, e.g. ``{3: 120, 4: 6}``."""
        sizes, counts = np.unique(self.face_sizes, return_counts=True)
        return {int(s): int(c) for s, c in zip(sizes, counts, strict=True)}

    def __repr__(self) -> str:
        return (
            f"Mesh({self.name!r}, vertices={self.vertex_count}, faces={self.face_count}, "
            f"edges={self.edge_count})"
        )
