"""The default common domain of two meshes of different connectivity: the denser input's
own connectivity, resampled onto the other surface through the exact overlay
(docs/different-connectivity.md §4.3).

The exact overlay M (:func:`~intrimorph.spherical.correspond`) has about nine times the
inputs' vertices and is full of slivers, on which the intrinsic methods collapse. Its
correspondence is kept, but what gets morphed is one input's connectivity: A's (frames keep
A's connectivity, frame 0 is A bit for bit), or B's when B has clearly more vertices
(:data:`DENSER_BY`; then the last frame is B bit for bit). Each domain vertex is an M
vertex, so its point on the other surface (the *far end*) is already in the overlay. Then
the far mesh's vertices — its corners and feature points — are met exactly where the
resolution allows: each far vertex moves the domain vertex nearest its mapped point (the
largest barycentric weight of the domain face it lies in; each domain vertex at most once)
onto itself, unless that turns an image triangle over. The far end then lies within a
stated distance of the far surface: the report's ``deviation_mean`` / ``deviation_max``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .correspondence import Correspondence, SurfacePoint
from .errors import CorrespondenceError, IntrimorphWarning, InvalidMeshError
from .mesh import Mesh

#: The domains of meshes of different connectivity: the denser input resampled onto the
#: other (the default), or the exact overlay M itself (exact ends, slivers, nine times the size).
RESAMPLED = "resampled"
OVERLAY = "overlay"
DOMAINS = (RESAMPLED, OVERLAY)

#: B's connectivity is the domain when B has more than this many times A's vertices;
#: otherwise A's (frames keep A's connectivity, like shape keys on A).
DENSER_BY = 1.5

#: The far end's largest deviation (over the far mesh's bounding-box diagonal) above which
#: a warning points to the exact overlay.
DEVIATION_WARNING = 0.01

FloatArray = npt.NDArray[np.float64]
IndexArray = npt.NDArray[np.int64]


def domain_for(domain: str | None, snap: float | None) -> str:
    """The domain asked for, checked: None is the resampled domain, or the overlay when
    snapping (snap and compact act on the overlay, so they imply it); the resampled domain
    with snapping is refused (:class:`ValueError`)."""
    if domain is None:
        return RESAMPLED if snap is None else OVERLAY
    if domain not in DOMAINS:
        raise ValueError(f"domain must be one of {', '.join(DOMAINS)}, got {domain!r}")
    if domain == RESAMPLED and snap is not None:
        raise ValueError(
            "snap and compact act on the exact overlay: give domain='overlay' with them "
            "(the resampled domain is not snapped)"
        )
    return domain


@dataclass(frozen=True)
class ResampledDomain:
    """One input's connectivity on both surfaces: ``at_a`` (on A) and ``at_b`` (on B), a
    one-to-one pair every method morphs. ``side`` is ``"a"`` or ``"b"``, whose
    connectivity it is (that end is the input bit for bit). ``report``: ``domain_side``,
    ``domain_vertices``, ``domain_faces``, ``corners_met`` (far vertices met exactly:
    moved corners and merged ones such as features), ``corners_missed`` (far vertices whose
    nearest domain vertex was taken by a nearer one or would turn a triangle over),
    ``deviation_mean`` / ``deviation_max`` (far vertices' distances to the resampled far
    surface over the far mesh's diagonal, an upper bound: the distance to the triangles
    around the domain vertex nearest each), ``turned_triangles`` (far-end triangles facing
    against their near-end normal), ``domain_seconds``."""

    at_a: Mesh
    at_b: Mesh
    side: str
    report: dict[str, Any]

    def pair(self) -> tuple[Mesh, Mesh]:
        return self.at_a, self.at_b


def resample(a: Mesh, b: Mesh, correspondence: Correspondence) -> ResampledDomain:
    """The resampled domain of ``a`` and ``b`` from their exact overlay ``correspondence``
    (see the module's description); a warning (:class:`IntrimorphWarning`) when the far end
    deviates from the far surface by more than :data:`DEVIATION_WARNING` of its diagonal."""
    start = time.perf_counter()
    side = "b" if b.vertex_count > DENSER_BY * a.vertex_count else "a"
    near, far = (a, b) if side == "a" else (b, a)
    near_points = correspondence.to_a if side == "a" else correspondence.to_b
    far_points = correspondence.to_b if side == "a" else correspondence.to_a
    rows = _vertex_rows(near_points, near.vertex_count, near.name)
    far_rows = _vertex_rows(far_points, far.vertex_count, far.name)
    far_key = "b" if side == "a" else "a"
    far_end = np.array(correspondence.positions(far_key)[rows], dtype=np.float64)
    triangles = near.triangulated()[0].face_vertices.reshape(-1, 3)
    chosen, claimed = _nearest_corners(near, [near_points[k] for k in far_rows])
    met = _move_corners(far_end, far.positions, triangles, chosen, claimed)
    deviation = _deviations(far_end, triangles, far.positions, chosen)
    lower, upper = far.bounding_box
    diagonal = float(np.linalg.norm(upper - lower))
    try:
        moved = near.with_positions(far_end, name=far.name)
    except InvalidMeshError as error:
        raise CorrespondenceError(
            f"the resampled domain is not a valid mesh on {far.name} ({error}): morph on the "
            "exact overlay (--domain overlay)",
            "domain",
        ) from None
    at_a, at_b = (a, moved) if side == "a" else (moved, b)
    near_normals = _normals(near.positions, triangles)
    far_normals = _normals(far_end, triangles)
    report: dict[str, Any] = {
        "domain": RESAMPLED,
        "domain_side": side,
        "domain_vertices": near.vertex_count,
        "domain_faces": near.face_count,
        "corners_met": int(met.sum()),
        "corners_missed": int(far.vertex_count - met.sum()),
        "deviation_mean": float(deviation.mean() / diagonal),
        "deviation_max": float(deviation.max() / diagonal),
        "turned_triangles": int(np.count_nonzero(_dot(near_normals, far_normals) <= 0)),
        "domain_seconds": time.perf_counter() - start,
    }
    if report["deviation_max"] > DEVIATION_WARNING:
        warnings.warn(
            f"the resampled domain ({near.name}'s {near.vertex_count} vertices) lies within "
            f"{report['deviation_max']:.2%} of the diagonal of {far.name} (mean "
            f"{report['deviation_mean']:.2%}): {far.name}'s finer detail is smoothed at its "
            "end; --domain overlay morphs on the exact overlay (exact ends, more vertices)",
            IntrimorphWarning,
            stacklevel=2,
        )
    return ResampledDomain(at_a, at_b, side, report)


def _vertex_rows(points: list[SurfacePoint], count: int, name: str) -> IndexArray:
    """(count,) int64: the M vertex that is each vertex of the mesh (its vertex point)."""
    rows = np.full(count, -1, dtype=np.int64)
    for k, point in enumerate(points):
        if point[0] == "vertex":
            rows[point[1]] = k
    if (rows < 0).any():
        missing = int(np.flatnonzero(rows < 0)[0])
        raise CorrespondenceError(
            f"{name}'s vertex v{missing} is no vertex of the common mesh", "domain"
        )
    return rows


def _nearest_corners(near: Mesh, points: list[SurfacePoint]) -> tuple[IndexArray, IndexArray]:
    """For each far vertex (its point on the near mesh), the near vertex of largest
    barycentric weight (``chosen``), and which far vertices claim it (``claimed``, a mask
    over far vertices): the one of largest weight per near vertex, merged points first."""
    offsets, corners = near.face_offsets, near.face_vertices
    chosen = np.empty(len(points), dtype=np.int64)
    weight = np.empty(len(points), dtype=np.float64)
    for k, point in enumerate(points):
        if point[0] == "vertex":
            chosen[k], weight[k] = point[1], 2.0  # merged: above every barycentric weight
        elif point[0] == "edge":
            s = point[3]
            chosen[k], weight[k] = (point[1], 1.0 - s) if s <= 0.5 else (point[2], s)
        else:
            weights = point[2]
            best = int(np.argmax(weights))
            chosen[k] = corners[offsets[point[1]] + best]
            weight[k] = weights[best]
    order = np.lexsort((-weight, chosen))
    first = np.ones(len(order), dtype=bool)
    first[1:] = chosen[order][1:] != chosen[order][:-1]
    claimed = np.zeros(len(points), dtype=bool)
    claimed[order[first]] = True
    return chosen, claimed


def _normals(positions: FloatArray, triangles: IndexArray) -> FloatArray:
    """(T, 3): each triangle's cross product (not normalised; its sign is what counts)."""
    p = positions[triangles]
    normals: FloatArray = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return normals


def _dot(x: FloatArray, y: FloatArray) -> FloatArray:
    dots: FloatArray = np.einsum("ij,ij->i", x, y)
    return dots


def _move_corners(
    far_end: FloatArray,
    far_positions: FloatArray,
    triangles: IndexArray,
    chosen: IndexArray,
    claimed: IndexArray,
) -> npt.NDArray[np.bool_]:
    """Moves each claimed near vertex's far end onto its far vertex (in place), then takes
    back the moves of every triangle the moves turned over (its normal against the one
    before), until none is; returns the mask of far vertices met exactly."""
    before = _normals(far_end, triangles)
    original = far_end.copy()
    claimants = np.flatnonzero(claimed)
    vertices = chosen[claimants]
    far_end[vertices] = far_positions[claimants]
    moved = np.zeros(len(far_end), dtype=bool)
    moved[vertices] = True
    while True:
        turned = _dot(_normals(far_end, triangles), before) <= 0
        if not turned.any():
            break
        back = np.unique(triangles[turned])
        back = back[moved[back]]
        # A triangle turned over with none of its vertices moved cannot be made right here
        # (it was turned before); it is reported, not resolved.
        if len(back) == 0:
            break
        far_end[back] = original[back]
        moved[back] = False
    met = np.zeros(len(chosen), dtype=bool)
    met[claimants] = moved[vertices] | np.all(original[vertices] == far_positions[claimants], 1)
    return met


def point_triangle_distances(
    points: FloatArray, first: FloatArray, second: FloatArray, third: FloatArray
) -> FloatArray:
    """(N,) float64: each point's distance to its triangle (rows of ``first``, ``second``,
    ``third``): to the plane where the projection falls inside, else to the nearest side."""
    normal = np.cross(second - first, third - first)
    length = np.linalg.norm(normal, axis=1)
    inside = np.ones(len(points), dtype=bool)
    for u, v in ((first, second), (second, third), (third, first)):
        inside &= _dot(np.cross(v - u, points - u), normal) >= 0
    plane = np.abs(_dot(points - first, normal)) / np.where(length > 0, length, 1.0)
    sides = np.minimum(
        np.minimum(_segment_distances(points, first, second),
                   _segment_distances(points, second, third)),
        _segment_distances(points, third, first),
    )  # fmt: skip
    distances: FloatArray = np.where(inside & (length > 0), plane, sides)
    return distances


def _segment_distances(points: FloatArray, u: FloatArray, v: FloatArray) -> FloatArray:
    direction = v - u
    squared = _dot(direction, direction)
    along = np.clip(_dot(points - u, direction) / np.where(squared > 0, squared, 1.0), 0.0, 1.0)
    distances: FloatArray = np.linalg.norm(points - (u + along[:, None] * direction), axis=1)
    return distances


def _deviations(
    far_end: FloatArray, triangles: IndexArray, far_positions: FloatArray, chosen: IndexArray
) -> FloatArray:
    """(V_far,): each far vertex's distance to the far-end triangles around the near
    vertex nearest its mapped point (part of the resampled surface: an upper bound of its
    distance to all of it)."""
    corner_of = triangles.reshape(-1)
    by_vertex = np.argsort(corner_of, kind="stable")
    starts = np.searchsorted(corner_of[by_vertex], np.arange(len(far_end) + 1))
    counts = starts[chosen + 1] - starts[chosen]
    owner = np.repeat(np.arange(len(chosen)), counts)
    steps = np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts)
    ring = by_vertex[starts[chosen][owner] + steps] // 3
    corners = far_end[triangles[ring]]
    distances = point_triangle_distances(
        far_positions[owner], corners[:, 0], corners[:, 1], corners[:, 2]
    )
    nearest = np.full(len(chosen), np.inf)
    np.minimum.at(nearest, owner, distances)
    return nearest


__all__ = [
    "DENSER_BY",
    "DEVIATION_WARNING",
    "DOMAINS",
    "OVERLAY",
    "RESAMPLED",
    "ResampledDomain",
    "domain_for",
    "point_triangle_distances",
    "resample",
]
