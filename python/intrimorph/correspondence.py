"""General correspondences between meshes of different connectivity (thesis ch. 4.2,
docs/design.md §4.5): a super-graph M — its own closed genus-zero polygon mesh — and two maps
from M's vertices to points of A's and B's surfaces.

A point is a vertex, a point on an edge or a point inside a face:

* ``("vertex", v)``
* ``("edge", u, w, s)`` — at ``(1 − s)·x_u + s·x_w`` on the edge u–w, 0 < s < 1
* ``("face", f, [w_0, …])`` — ``Σ w_k x_k`` over face f's corners in order, weights ≥ 0
  summing to 1

The engine checks M and the four conditions of §4.2.1 for both maps (onto; every M edge
maps to an edge, into a face or to a point; every edge of A and B is covered; every M face
maps into a face with the same orientation, or to an edge or a vertex), and refuses a
broken one with a :class:`CorrespondenceError` naming the condition and the element.

The file format (JSON, ``"format": "intrimorph-correspondence"``, ``"version": 1``)::

    {
      "format": "intrimorph-correspondence", "version": 1,
      "a": {"sha256": "…", "vertices": 8, "faces": 6},
      "b": {"sha256": "…", "vertices": 5, "faces": 5},
      "super_graph": {"vertices": 8, "faces": [[0, 3, 2, 1], …]},
      "to_a": [{"vertex": 0}, {"edge": [1, 2], "s": 0.25}, {"face": 3, "weights": […]}, …],
      "to_b": [...]
    }

``sha256`` is the content hash of a mesh (its float64 positions, then its int64 face
offsets and face vertices, little-endian): a file refers to its pair by content, so it
is refused for any other pair.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import _core, strict_json
from .errors import CorrespondenceError, InvalidMeshError
from .mesh import FloatArray, Mesh
from .outputs import atomic_file

FORMAT = "intrimorph-correspondence"
VERSION = 1

#: One surface point: ("vertex", v), ("edge", u, w, s) or ("face", f, [weights]).
SurfacePoint = tuple[Any, ...]


def mesh_hash(mesh: Mesh) -> str:
    """The content hash of a mesh: sha256 of its positions (float64), face offsets and
    face vertices (int64), little-endian, as hexadecimal."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(mesh.positions, dtype="<f8").tobytes())
    digest.update(np.ascontiguousarray(mesh.face_offsets, dtype="<i8").tobytes())
    digest.update(np.ascontiguousarray(mesh.face_vertices, dtype="<i8").tobytes())
    return digest.hexdigest()


class Correspondence:
    """A validated general correspondence between ``a`` and ``b``.

    ``faces``: the super-graph's faces, lists of vertex indices counter-clockwise seen
    from outside. ``to_a``, ``to_b``: one surface point per super-graph vertex.
    """

    def __init__(
        self,
        a: Mesh,
        b: Mesh,
        faces: Sequence[Sequence[int]] | tuple[np.ndarray, np.ndarray],
        to_a: Sequence[SurfacePoint],
        to_b: Sequence[SurfacePoint],
    ) -> None:
        vertex_count = len(to_a)
        if isinstance(faces, tuple) and len(faces) == 2 and isinstance(faces[0], np.ndarray):
            offsets, corners = (np.ascontiguousarray(x, dtype=np.int64) for x in faces)
        else:
            rings = _faces(faces, vertex_count)
            offsets = np.cumsum([0, *[len(f) for f in rings]]).astype(np.int64)
            corners = np.array([v for f in rings for v in f], dtype=np.int64)
        self.a, self.b = a, b
        self.to_a = _points(to_a, "to_a", a)
        self.to_b = _points(to_b, "to_b", b)
        self._core = _core.CoreCorrespondence(
            vertex_count, offsets, corners, self.to_a, self.to_b, a._core, b._core
        )
        self._offsets, self._corners = offsets, corners

    @classmethod
    def _from_core(
        cls,
        a: Mesh,
        b: Mesh,
        core: Any,
        offsets: np.ndarray,
        corners: np.ndarray,
        to_a: list[SurfacePoint],
        to_b: list[SurfacePoint],
    ) -> Correspondence:
        """A correspondence the engine built and validated itself."""
        self = cls.__new__(cls)
        self.a, self.b = a, b
        self.to_a, self.to_b = to_a, to_b
        self._core = core
        self._offsets, self._corners = offsets, corners
        return self

    @property
    def faces(self) -> list[list[int]]:
        """The super-graph's faces, lists of vertex indices."""
        offsets, corners = self._offsets.tolist(), self._corners.tolist()
        return [corners[offsets[k] : offsets[k + 1]] for k in range(len(offsets) - 1)]

    @classmethod
    def by_collapse(cls, a: Mesh, b: Mesh, to_b: Sequence[int]) -> Correspondence:
        """The correspondence of B made from A by collapses: the super-graph is A itself
        (mapped to A by the identity) and ``to_b[v]`` is the vertex of B that vertex v of
        A collapses into (edges of A whose ends meet collapse to a vertex, faces to an edge
        or a vertex). Refused with the broken condition when B is not such a collapse."""
        if len(to_b) != a.vertex_count:
            raise CorrespondenceError(
                f"to_b has {len(to_b)} entries but A has {a.vertex_count} vertices", "map_length"
            )
        identity = [("vertex", v) for v in range(a.vertex_count)]
        faces = (a.face_offsets, a.face_vertices)
        return cls(a, b, faces, identity, [("vertex", int(w)) for w in to_b])

    def vertex_map_b(self) -> np.ndarray:
        """(M,) int64: the vertex of B each super-graph vertex goes to (a correspondence
        whose map to B has only vertex points)."""
        if any(p[0] != "vertex" for p in self.to_b):
            raise CorrespondenceError("the map to B has surface points", "not_vertex_map")
        return np.array([p[1] for p in self.to_b], dtype=np.int64)

    @property
    def vertex_count(self) -> int:
        """Number of super-graph vertices."""
        return len(self.to_a)

    def positions(self, side: str) -> FloatArray:
        """(M, 3) float64: the super-graph's vertices on A (``"a"``) or B (``"b"``) — the
        node values of M_A and M_B."""
        return self._core.positions(side)

    def one_to_one_pair(self) -> tuple[Mesh, Mesh]:
        """M_A and M_B as two meshes on the super-graph's connectivity, when nothing
        collapses: no two super-graph vertices map to one point of A or of B (a permutation
        of the vertices, or a common refinement such as :func:`intrimorph.correspond`
        builds, whose vertices are vertex, edge and face points), and both meshes are
        valid (no degenerate face). Then any method morphs them, as a one-to-one pair.
        Otherwise :class:`CorrespondenceError` (rule ``not_one_to_one``): collapses need
        the interpolation under a general correspondence (:meth:`Morph.general`)."""
        side = self.collapsed_side()
        if side is not None:
            raise CorrespondenceError(
                f"the map to {side} collapses elements (two super-graph vertices map to "
                "one point): morph under it with Morph.general",
                "not_one_to_one",
            )
        try:
            a = Mesh.from_faces(self.positions("a"), self.faces, name=self.a.name)
            b = Mesh.from_faces(self.positions("b"), self.faces, name=self.b.name)
        except InvalidMeshError as error:
            raise CorrespondenceError(
                f"M_A and M_B are not two valid meshes ({error}): morph under the "
                "correspondence with Morph.general",
                "not_one_to_one",
            ) from None
        return a, b

    def collapsed_side(self) -> str | None:
        """``"A"`` or ``"B"`` when two super-graph vertices map to one point of that mesh
        (a snapped, compact or level-of-detail correspondence), else None: the quick half
        of :meth:`one_to_one_pair`'s test, without building the meshes."""
        for side, points in (("A", self.to_a), ("B", self.to_b)):
            if len({_point_key(p) for p in points}) != len(points):
                return side
        return None

    def to_json(self) -> dict[str, Any]:
        """The file's document (see the module's description)."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "a": _describe(self.a),
            "b": _describe(self.b),
            "super_graph": {"vertices": self.vertex_count, "faces": self.faces},
            "to_a": [_point_json(p) for p in self.to_a],
            "to_b": [_point_json(p) for p in self.to_b],
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the correspondence file atomically."""
        with atomic_file(Path(path)) as temporary:
            temporary.write_text(json.dumps(self.to_json(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike[str], a: Mesh, b: Mesh) -> Correspondence:
        """Reads a correspondence file for the pair (``a``, ``b``): refused with a
        :class:`CorrespondenceError` when it is malformed, of another version, made for
        other meshes, or invalid."""
        source = Path(path)
        if source.is_dir():
            raise CorrespondenceError(
                f"{source}: is a directory, not a correspondence file", "format"
            )
        try:
            document = strict_json.parse(source.read_bytes())
        except OSError as error:
            raise CorrespondenceError(
                f"{source}: cannot read: {error.strerror}", "format"
            ) from None
        except strict_json.StrictJsonError as error:
            raise CorrespondenceError(f"{source}: cannot read: {error}", "format") from None
        try:
            return cls.from_json(document, a, b)
        except CorrespondenceError as error:
            raise CorrespondenceError(f"{source}: {error}", error.rule) from None

    @classmethod
    def from_json(cls, document: Any, a: Mesh, b: Mesh) -> Correspondence:
        """The correspondence of a parsed file's document, checked as :meth:`load` does."""
        if not isinstance(document, dict) or document.get("format") != FORMAT:
            raise CorrespondenceError(f"not an {FORMAT} file", "format")
        version = document.get("version")
        if version != VERSION or isinstance(version, bool):
            raise CorrespondenceError(
                f"version {_shown(version)} is not supported (this is version {VERSION})",
                "format",
            )
        for side, mesh in (("a", a), ("b", b)):
            described = document.get(side)
            expected = described.get("sha256") if isinstance(described, dict) else None
            if expected != mesh_hash(mesh):
                raise CorrespondenceError(
                    f"the file was made for another {side.upper()} ({mesh.name} has content "
                    f"hash {mesh_hash(mesh)[:12]}…, the file names {_shown(expected)[:14]}…)",
                    "mesh_hash",
                )
        graph = document.get("super_graph")
        if not isinstance(graph, dict):
            raise CorrespondenceError("super_graph must be an object", "format")
        maps = {}
        for key in ("to_a", "to_b"):
            points = document.get(key)
            if not isinstance(points, list):
                raise CorrespondenceError(f"{key} must be a list of surface points", "format")
            maps[key] = [_point_from_json(item, f"{key}[{k}]") for k, item in enumerate(points)]
        vertices = graph.get("vertices")
        if isinstance(vertices, bool) or vertices != len(maps["to_a"]):
            raise CorrespondenceError(
                f"super_graph.vertices is {_shown(vertices)} but to_a has {len(maps['to_a'])} "
                "points",
                "format",
            )
        if "faces" not in graph:
            raise CorrespondenceError("super_graph.faces is missing", "format")
        return cls(a, b, graph["faces"], maps["to_a"], maps["to_b"])


def under(
    correspondence: Correspondence, a: Mesh, b: Mesh
) -> tuple[Mesh, Mesh, Correspondence | None]:
    """What to morph under ``correspondence`` between ``a`` and ``b``: M_A and M_B as a
    one-to-one pair when nothing collapses (every method applies), otherwise ``a``, ``b``
    and the general correspondence (:meth:`Morph.general`)."""
    try:
        one, other = correspondence.one_to_one_pair()
    except CorrespondenceError:
        return a, b, correspondence
    return one, other, None


def _describe(mesh: Mesh) -> dict[str, Any]:
    return {"sha256": mesh_hash(mesh), "vertices": mesh.vertex_count, "faces": mesh.face_count}


def _shown(value: Any) -> str:
    """A value of a file shown in a message, shortened to keep the message one line."""
    text = repr(value)
    return text if len(text) <= 40 else text[:40] + "…"


def _is_whole(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return (
        isinstance(value, int | float | np.integer | np.floating)
        and not isinstance(value, bool)
        and bool(np.isfinite(value))
    )


def _faces(faces: Any, vertex_count: int) -> list[list[int]]:
    """The super-graph's faces as lists of vertex indices, each checked to be a whole
    number naming one of the ``vertex_count`` vertices (the engine keeps indices in 32
    bits: anything else must not reach it)."""
    if isinstance(faces, str | bytes | dict) or not isinstance(faces, Sequence | np.ndarray):
        raise CorrespondenceError(
            f"super_graph.faces must be a list of faces, not {_shown(faces)}", "super_graph"
        )
    rings = []
    for k, face in enumerate(faces):
        if isinstance(face, str | bytes | dict) or not isinstance(face, Sequence | np.ndarray):
            raise CorrespondenceError(
                f"super_graph.faces[{k}] must be a list of vertex indices, not {_shown(face)}",
                "super_graph",
            )
        for j, vertex in enumerate(face):
            if not _is_whole(vertex) or not 0 <= vertex < vertex_count:
                raise CorrespondenceError(
                    f"super_graph.faces[{k}][{j}] is {_shown(vertex)}: a super-graph vertex is "
                    f"a whole number from 0 to {vertex_count - 1}",
                    "super_graph",
                )
        rings.append([int(vertex) for vertex in face])
    return rings


def _points(points: Sequence[SurfacePoint], key: str, mesh: Mesh) -> list[SurfacePoint]:
    return [_normalised(point, f"{key}[{k}]", mesh) for k, point in enumerate(points)]


def _normalised(point: SurfacePoint, element: str, mesh: Mesh) -> SurfacePoint:
    """The point with plain ints and floats, after checking that its indices name elements
    of ``mesh`` and its numbers are finite (the engine checks the geometry: 0 < s < 1,
    weights ≥ 0 summing to 1, an edge that exists)."""

    def index(value: Any, what: str, count: int) -> int:
        if not _is_whole(value) or not 0 <= value < count:
            raise CorrespondenceError(
                f"{element}: {what} {_shown(value)} is not one of {mesh.name}'s {count} {what}s "
                f"(a whole number from 0 to {count - 1})",
                "surface_point",
            )
        return int(value)

    def number(value: Any, what: str) -> float:
        if not _is_number(value):
            raise CorrespondenceError(
                f"{element}: {what} {_shown(value)} is not a finite number", "surface_point"
            )
        return float(value)

    if not isinstance(point, Sequence) or isinstance(point, str | bytes) or not point:
        raise CorrespondenceError(
            f"{element}: unknown surface point {_shown(point)}", "surface_point"
        )
    kind, size = point[0], len(point)
    if kind == "vertex" and size == 2:
        return ("vertex", index(point[1], "vertex", mesh.vertex_count))
    if kind == "edge" and size == 4:
        u = index(point[1], "vertex", mesh.vertex_count)
        w = index(point[2], "vertex", mesh.vertex_count)
        return ("edge", u, w, number(point[3], "edge parameter s"))
    if kind == "face" and size == 3:
        face = index(point[1], "face", mesh.face_count)
        weights = point[2]
        if isinstance(weights, str | bytes | dict) or not isinstance(
            weights, Sequence | np.ndarray
        ):
            raise CorrespondenceError(
                f"{element}: the weights {_shown(weights)} are not a list of numbers",
                "surface_point",
            )
        return ("face", face, [number(weight, "weight") for weight in weights])
    raise CorrespondenceError(
        f"{element}: unknown surface point {_shown(point)}: ('vertex', v), ('edge', u, w, s) "
        "or ('face', f, [weights])",
        "surface_point",
    )


def _point_key(point: SurfacePoint) -> tuple[Any, ...]:
    """A hashable form of a surface point (an edge point from either end is one point)."""
    if point[0] == "edge":
        u, w, s = point[1], point[2], point[3]
        return ("edge", u, w, s) if u < w else ("edge", w, u, 1.0 - s)
    if point[0] == "face":
        return ("face", point[1], tuple(point[2]))
    return tuple(point)


def _point_json(point: SurfacePoint) -> dict[str, Any]:
    if point[0] == "vertex":
        return {"vertex": point[1]}
    if point[0] == "edge":
        return {"edge": [point[1], point[2]], "s": point[3]}
    return {"face": point[1], "weights": point[2]}


def _point_from_json(item: Any, element: str) -> SurfacePoint:
    """A surface point of a file, its shape checked (its values are checked against the
    mesh by :func:`_normalised`)."""
    kinds = [kind for kind in ("vertex", "edge", "face") if isinstance(item, dict) and kind in item]
    if len(kinds) != 1:
        raise CorrespondenceError(
            f"{element} is {_shown(item)}: a surface point is an object with one of 'vertex', "
            "'edge' or 'face'",
            "format",
        )
    if kinds[0] == "vertex":
        return ("vertex", item["vertex"])
    if kinds[0] == "edge":
        ends = item["edge"]
        if not isinstance(ends, list) or len(ends) != 2 or "s" not in item:
            raise CorrespondenceError(
                f"{element}: an edge point is {{'edge': [u, w], 's': s}}, not {_shown(item)}",
                "format",
            )
        return ("edge", ends[0], ends[1], item["s"])
    if not isinstance(item.get("weights"), list):
        raise CorrespondenceError(
            f"{element}: a face point is {{'face': f, 'weights': [...]}}, not {_shown(item)}",
            "format",
        )
    return ("face", item["face"], item["weights"])


__all__ = ["FORMAT", "VERSION", "Correspondence", "SurfacePoint", "mesh_hash"]


class MatchResult:
    """What :func:`match` found: ``vertex_maps`` (each (V,) int64, vertex v of A ↦ vertex
    of B), their ``works`` (least first), the number of orientation-preserving
    ``isomorphisms`` examined and of start ``candidates`` tried."""

    def __init__(
        self,
        a: Mesh,
        b: Mesh,
        vertex_maps: list[np.ndarray],
        works: list[float],
        isomorphisms: int,
        candidates: int,
    ) -> None:
        self.a, self.b = a, b
        self.vertex_maps, self.works = vertex_maps, works
        self.isomorphisms, self.candidates = isomorphisms, candidates

    @property
    def vertex_map(self) -> np.ndarray:
        """(V,) int64: the best match."""
        return self.vertex_maps[0]

    @property
    def work(self) -> float:
        return self.works[0]

    def relabelled_b(self) -> Mesh:
        """B on A's connectivity through the best match (vertex v of the result is B's
        vertex ``vertex_map[v]``): morph A into it one-to-one."""
        return self.a.with_positions(self.b.positions[self.vertex_map])

    def correspondence(self) -> Correspondence:
        """The best match as a correspondence file's content (super-graph = A)."""
        return Correspondence.by_collapse(self.a, self.b, self.vertex_map.tolist())


def match(
    a: Mesh,
    b: Mesh,
    *,
    metric: str = "egi",
    k_omega: float = 1.0,
    k_b: float = 1.0,
    k_s: float = 0.0,
    k_d: float = 1.0,
    k_p: float = 1.0,
    k: int = 1,
) -> MatchResult:
    """The exact correspondence search of thesis ch. 7: every orientation-preserving
    isomorphism between A's and B's oriented plane graphs, scored by ``metric`` —
    ``"egi"`` (Σ k_ω|Δarea| + Σ k_b|Δinterior angle| + Σ k_d|Δdihedral| + Σ k_s|Δlength|)
    or ``"edi"`` (the same with k_p|Δdistance from the centroid| per face instead of the
    areas); the ``k`` least-work matches. A mirror image is never matched. Inputs that are
    not topologically equivalent raise :class:`CorrespondenceError` (rule
    ``not_equivalent``): they need a general correspondence."""
    found, isomorphisms, candidates = _core.search(
        a._core, b._core, metric, (k_omega, k_b, k_s, k_d, k_p), k
    )
    return MatchResult(a, b, [m for m, _ in found], [w for _, w in found], isomorphisms, candidates)


__all__ += ["MatchResult", "match"]


def simplify(mesh: Mesh, *, faces: int) -> tuple[Mesh, Correspondence]:
    """A level of detail of a triangle mesh: edge collapses by the quadric error metric
    (Garland–Heckbert) down to at most ``faces`` faces, each keeping a valid closed
    genus-zero mesh (link condition, no face turned over, every vertex on ≥ 3 faces).
    Returns the simplified mesh and the collapse correspondence from ``mesh`` to it, which
    :meth:`Morph.general` morphs (a "geomorph")."""
    if faces < 4:
        raise ValueError(f"a closed mesh needs at least 4 faces, got {faces}")
    positions, triangles, vertex_map = _core.simplify(mesh._core, faces)
    simplified = Mesh.from_faces(positions, triangles, name=f"{mesh.name} ({len(triangles)} faces)")
    return simplified, Correspondence.by_collapse(mesh, simplified, vertex_map.tolist())


__all__ += ["simplify"]
