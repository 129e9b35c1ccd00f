"""The default common domain of two meshes of different connectivity: the denser input's
own connectivity, resampled onto the other surface through the exact overlay
(docs/different-connectivity.md §4.3).

The exact overlay M (:func:`~intrimorph.spherical.correspond`) has about nine times the
inputs' vertices and is full of slivers, on which the intrinsic methods collapse. Its
correspondence is kept, but what gets morphed is one input's connectivity: A's (frames keep
A's connectivity, frame 0 is A bit for bit), or B's when B has clearly more vertices
(:data:`DENSER_BY`; then the last frame is B bit for bit). Each domain vertex is an M
vertex, so its point on the other surface (the *far end*) is already in the overlay. Then
the far mesh's vertices that lie off the resampled surface (its corners and creases,
:data:`CORNER_DEVIATION`) are met exactly where the resolution allows: each moves the domain
vertex nearest its mapped point (the largest barycentric weight of the domain face it lies
in; each domain vertex at most once) onto itself, unless that turns an image triangle over
(then, or when a nearer far vertex has it, the next nearest corner of that face, in rounds).
Features are merged in the overlay, so they are met as they are. Where the far end then
crosses itself (its chords between mapped points cut through thin parts, or fold where the
map is distorted), it is first filled with the near end's shape laid onto the far surface
(:func:`_fill_crossings`: where the map turns and squeezes a hand's images, sliding cannot
undo the fold), then its vertices there slide along the far surface
(:func:`_relax_crossings`; the near end is untouched, so frame 0 stays A bit for bit). The
far end then lies within a stated distance of the far surface: the report's
``deviation_mean`` / ``deviation_max``.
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
from .nearest import nearest_in_triangles, nearest_point_around, rowwise_dot

#: The domains of meshes of different connectivity: the denser input resampled onto the
#: other (the default), or the exact overlay M itself (exact ends, slivers, nine times the size).
RESAMPLED = "resampled"
OVERLAY = "overlay"
DOMAINS = (RESAMPLED, OVERLAY)

#: B's connectivity is the domain when B has more than this many times A's vertices;
#: otherwise A's (frames keep A's connectivity, like shape keys on A).
DENSER_BY = 1.5

#: The far mesh's mean deviation from the domain's far end (over its bounding-box
#: diagonal) above which a warning says that its detail is smoothed there. The mean, not
#: the largest: a few vertices at a crease lie 1–2 % off where the far surface is followed
#: closely everywhere else (the truth cases: 0.05 % mean, 1.2 and 1.8 % max), and the
#: overlay, which meets them, morphs far worse on such pairs (cheburashka's truth case at
#: t = 0.5: 4.9 % mean of the diagonal from the one-to-one in-between, against 0.57 %).
DEVIATION_WARNING = 0.005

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
    moved corners still met after the fill, and merged ones such as features),
    ``corners_missed`` (the others: near the resampled surface already, or whose corners
    were taken, would turn a triangle over or were filled over),
    ``deviation_mean`` / ``deviation_max`` (far vertices' distances to the resampled far
    surface over the far mesh's diagonal, an upper bound: the distance to the triangles
    around the domain vertex nearest each), ``turned_triangles`` (far-end triangles facing
    against their near-end normal), ``far_crossings_overlay`` and ``far_crossings`` (the
    far end's self-intersecting triangle pairs with the overlay's points and after the
    fill and relaxation; −1 for a far end that is no valid mesh), ``domain_seconds``."""

    at_a: Mesh
    at_b: Mesh
    side: str
    report: dict[str, Any]

    def pair(self) -> tuple[Mesh, Mesh]:
        return self.at_a, self.at_b


def resample(a: Mesh, b: Mesh, correspondence: Correspondence) -> ResampledDomain:
    """The resampled domain of ``a`` and ``b`` from their exact overlay ``correspondence``
    (see the module's description); a warning (:class:`IntrimorphWarning`) when the far
    mesh deviates from the far end by more than :data:`DEVIATION_WARNING` of its diagonal
    on average."""
    start = time.perf_counter()
    side = "b" if b.vertex_count > DENSER_BY * a.vertex_count else "a"
    near, far = (a, b) if side == "a" else (b, a)
    near_points = correspondence.to_a if side == "a" else correspondence.to_b
    far_points = correspondence.to_b if side == "a" else correspondence.to_a
    rows = _vertex_rows(near_points, near.vertex_count, near.name)
    far_rows = _vertex_rows(far_points, far.vertex_count, far.name)
    far_key = "b" if side == "a" else "a"
    far_end = np.array(correspondence.positions(far_key)[rows], dtype=np.float64)
    split = near.triangulated()[0]
    triangles = split.face_vertices.reshape(-1, 3)
    candidates, weights = _corner_candidates(near, [near_points[k] for k in far_rows])
    lower, upper = far.bounding_box
    diagonal = float(np.linalg.norm(upper - lower))
    # Only far vertices off the resampled surface are worth a corner: moving a domain vertex
    # onto a far vertex that already lies on it distorts the domain's triangles for nothing.
    off = (
        _deviations(far_end, triangles, far.positions, candidates[:, 0])
        > CORNER_DEVIATION * diagonal
    )
    merged_far = _merged(weights)
    holders = _move_corners(far_end, far.positions, triangles, candidates, weights, off, merged_far)
    pinned = np.zeros(len(far_end), dtype=bool)
    pinned[holders[holders >= 0]] = True
    anchors = _corner_candidates(far, [far_points[k] for k in rows])[0][:, 0]
    # Merged points (features) stay; moved corners may be filled over where the far end
    # folds (held, they kept the fold: 2209 crossing pairs left on the SMPL woman → a
    # remeshed man against 580).
    merged = np.zeros(len(far_end), dtype=bool)
    merged[candidates[merged_far, 0]] = True
    cornered = far_end.copy()
    try:
        crossing_before, filled, pairs = _fill_crossings(
            split.with_positions(far_end), far, triangles, far_end, near.positions, anchors, merged
        )
        pinned &= np.all(far_end == cornered, axis=1)
        crossing_after = _relax_crossings(
            split.with_positions(far_end), far, triangles, far_end, anchors, pinned, pairs
        )[1]
    except InvalidMeshError:
        # Not a valid mesh: refused below, with the reason.
        crossing_before = crossing_after = -1
        filled = False
    deviation = _deviations(far_end, triangles, far.positions, candidates[:, 0])
    if crossing_after < crossing_before or filled:
        # Relaxed vertices slid away from the cells they were found by: the triangles
        # around the far end's vertices nearest each far vertex are nearer.
        deviation = np.minimum(deviation, _nearest_deviations(far_end, triangles, far.positions))
    # Far vertices met exactly still: their holding domain vertex is on them (the fill may
    # have moved corners off them).
    still_met = holders >= 0
    still_met[still_met] = np.all(far_end[holders[still_met]] == far.positions[still_met], axis=1)
    try:
        moved = near.with_positions(far_end, name=far.name)
    except InvalidMeshError as error:
        raise CorrespondenceError(
            f"the resampled domain is not a valid mesh on {far.name} ({error})",
            "domain",
        ) from None
    # A morph of the domain takes apart the crossings that neither end has (the contact
    # step of docs/different-connectivity.md §7), a one-to-one morph by default does not.
    moved.takes_contacts_apart = True
    at_a, at_b = (a, moved) if side == "a" else (moved, b)
    near_normals = _normals(near.positions, triangles)
    far_normals = _normals(far_end, triangles)
    report: dict[str, Any] = {
        "domain": RESAMPLED,
        "domain_side": side,
        "domain_vertices": near.vertex_count,
        "domain_faces": near.face_count,
        "corners_met": int(still_met.sum()),
        "corners_missed": int(far.vertex_count - still_met.sum()),
        "deviation_mean": float(deviation.mean() / diagonal),
        "deviation_max": float(deviation.max() / diagonal),
        "turned_triangles": int(np.count_nonzero(rowwise_dot(near_normals, far_normals) <= 0)),
        "far_crossings_overlay": crossing_before,
        "far_crossings": crossing_after,
        "domain_seconds": time.perf_counter() - start,
    }
    if report["deviation_mean"] > DEVIATION_WARNING:
        warnings.warn(
            f"{far.name}'s vertices lie {report['deviation_mean']:.2%} of its diagonal on "
            f"average (at most {report['deviation_max']:.2%}) off the morph's end on it, "
            f"which has {near.name}'s {near.vertex_count} vertices: {far.name}'s finer detail "
            "is smoothed there; the exact overlay (--domain overlay, domain='overlay') keeps "
            "it, with many more vertices and in-betweens usually farther from the shapes",
            IntrimorphWarning,
            stacklevel=2,
        )
    return ResampledDomain(at_a, at_b, side, report)


def _vertex_rows(points: list[SurfacePoint], count: int, name: str) -> IndexArray:
    """(count,) int64: the M vertex that is each vertex of the mesh (its vertex point)."""
    rows = np.full(count, -1, dtype=np.int64)
    found = [(point[1], k) for k, point in enumerate(points) if point[0] == "vertex"]
    if found:
        vertices, found_rows = zip(*found, strict=True)
        rows[list(vertices)] = found_rows
    if (rows < 0).any():
        missing = int(np.flatnonzero(rows < 0)[0])
        raise CorrespondenceError(
            f"{name}'s vertex v{missing} is no vertex of the common mesh", "domain"
        )
    return rows


#: How many corners of the domain face a far vertex lies in it may move, nearest first.
CORNER_CHOICES = 3

#: A far vertex is met by a corner only when it lies farther than this (over the far
#: mesh's diagonal) from the resampled surface: corners, creases, a coarse far mesh.
#: Meeting every far vertex snapped smooth, evenly sampled surfaces into uneven triangles
#: (spot onto a remeshed spot through the automatic map: `intrinsic`'s volume 1.0125, its
#: band's edge; 1.003 with 0.2 %). Measured on the truth cases and that pair for 0, 0.1, 0.2,
#: 0.3 and 0.5 %: only 0.2 % kept all three within issue 22's targets
#: (docs/different-connectivity.md §4.3).
CORNER_DEVIATION = 0.002


def _corner_candidates(near: Mesh, points: list[SurfacePoint]) -> tuple[IndexArray, FloatArray]:
    """For each far vertex (its point on the near mesh), the near vertices of the cell it
    lies in by decreasing barycentric weight (at most :data:`CORNER_CHOICES`, −1 past the
    cell's corners; equal weights the larger vertex first) and their weights; a merged
    point (a vertex point, such as a feature) has its vertex alone, above every weight."""
    offsets, corners = near.face_offsets, near.face_vertices
    candidates = np.full((len(points), CORNER_CHOICES), -1, dtype=np.int64)
    weights = np.full((len(points), CORNER_CHOICES), -np.inf)
    kinds = [point[0] for point in points]
    merged = [k for k, kind in enumerate(kinds) if kind == "vertex"]
    candidates[merged, 0] = [points[k][1] for k in merged]
    weights[merged, 0] = 2.0
    # Every cell's corners and weights as one flat list, each entry with its point.
    edges = [k for k, kind in enumerate(kinds) if kind == "edge"]
    faces = [k for k, kind in enumerate(kinds) if kind not in ("vertex", "edge")]
    along = np.array([points[k][3] for k in edges], dtype=np.float64)
    edge_ends = np.array([points[k][1:3] for k in edges], dtype=np.int64).reshape(-1, 2)
    face_index = np.array([points[k][1] for k in faces], dtype=np.int64)
    sizes = offsets[face_index + 1] - offsets[face_index]
    starts = np.repeat(offsets[face_index] - np.cumsum(sizes) + sizes, sizes)
    owner = np.concatenate(
        [np.repeat(np.array(edges, dtype=np.int64), 2), np.repeat(np.array(faces), sizes)]
    ).astype(np.int64)
    vertex = np.concatenate([edge_ends.ravel(), corners[starts + np.arange(int(sizes.sum()))]])
    weight = np.concatenate(
        [
            np.stack([1.0 - along, along], axis=1).ravel(),
            np.fromiter(
                (w for k in faces for w in points[k][2]), dtype=np.float64, count=int(sizes.sum())
            ),
        ]
    )
    order = np.lexsort((-vertex, -weight, owner))
    owner, vertex, weight = owner[order], vertex[order], weight[order]
    first = np.searchsorted(owner, owner)
    rank = np.arange(len(owner)) - first
    chosen = rank < CORNER_CHOICES
    candidates[owner[chosen], rank[chosen]] = vertex[chosen]
    weights[owner[chosen], rank[chosen]] = weight[chosen]
    return candidates, weights


def _merged(weights: FloatArray) -> npt.NDArray[np.bool_]:
    """The far vertices merged in the overlay (features): their point is a vertex point,
    ranked above every barycentric weight by :func:`_corner_candidates`."""
    merged: npt.NDArray[np.bool_] = weights[:, 0] > 1.0
    return merged


def _normals(positions: FloatArray, triangles: IndexArray) -> FloatArray:
    """(T, 3): each triangle's cross product (not normalised; its sign is what counts)."""
    p = positions[triangles]
    normals: FloatArray = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return normals


def _move_corners(
    far_end: FloatArray,
    far_positions: FloatArray,
    triangles: IndexArray,
    candidates: IndexArray,
    weights: FloatArray,
    wanted: npt.NDArray[np.bool_],
    merged: npt.NDArray[np.bool_],
) -> IndexArray:
    """Moves near vertices' far ends onto far vertices (in place), in rounds: in round r
    every ``wanted`` far vertex not yet met claims its r-th nearest corner if no other has
    it, the claimant of largest weight winning; the round's moves of every triangle they turn over
    (its normal against the overlay's) are taken back until none is. ``merged``: the far
    vertices merged in the overlay (:func:`_merged`), met already by their vertex. Returns
    each far vertex's domain vertex that meets it exactly (moved onto it, or merged), −1
    for those not met."""
    before = _normals(far_end, triangles)
    original = far_end.copy()
    taken = np.zeros(len(far_end), dtype=bool)
    holders = np.full(len(far_positions), -1, dtype=np.int64)
    holders[merged] = candidates[merged, 0]
    # Merged points (features) are met already; they keep their domain vertex.
    met = merged.copy()
    taken[candidates[met, 0]] = True
    for rank in range(candidates.shape[1]):
        vertices = candidates[:, rank]
        open_ = wanted & ~met & (vertices >= 0)
        open_[open_] &= ~taken[vertices[open_]]
        claimants = np.flatnonzero(open_)
        order = np.lexsort((-weights[claimants, rank], vertices[claimants]))
        claimants = claimants[order]
        first = np.ones(len(claimants), dtype=bool)
        first[1:] = vertices[claimants][1:] != vertices[claimants][:-1]
        claimants = claimants[first]
        moving = np.zeros(len(far_end), dtype=bool)
        moving[vertices[claimants]] = True
        far_end[vertices[claimants]] = far_positions[claimants]
        # Only triangles with a moved vertex can turn in this round.
        around = np.flatnonzero(moving[triangles].any(axis=1))
        while True:
            turned = _turned(far_end, triangles[around], before[around])
            back = np.unique(triangles[around[turned]])
            back = back[moving[back]]
            # A triangle turned with none of this round's vertices was turned before
            # (by the overlay's chords): reported, not resolved here.
            if len(back) == 0:
                break
            far_end[back] = original[back]
            moving[back] = False
        kept = claimants[moving[vertices[claimants]]]
        taken[vertices[kept]] = True
        met[kept] = True
        holders[kept] = vertices[kept]
    return holders


#: Relaxation of the far end where its triangles cross each other: rounds of moving each
#: vertex there towards its neighbours' mean and back onto the far surface (among the far
#: triangles around its nearest far vertex, so it slides along the surface instead of
#: jumping onto a neighbouring finger), and the rings around the crossing triangles moved.
RELAX_ITERATIONS = 10
RELAX_RINGS = 2
#: Passes: relax, count the crossings again, relax around those left.
RELAX_PASSES = 2


def _relax_crossings(
    far_mesh: Mesh,
    far: Mesh,
    triangles: IndexArray,
    far_end: FloatArray,
    anchors: IndexArray,
    pinned: npt.NDArray[np.bool_],
    pairs: IndexArray | None = None,
) -> tuple[int, int]:
    """Slides the far end's vertices (in place) along the far surface where its triangles
    cross each other (self-intersecting pairs; the chords between mapped points cut
    through thin parts), keeping ``pinned`` vertices (far vertices met exactly) fixed.
    ``anchors``: each domain vertex's nearest far vertex (updated as they slide). Each
    connected part of the moved region that crosses no less than before is taken back, and
    so is a pass that adds crossings. ``pairs``: the far end's crossing triangle pairs when
    known. Returns the crossing triangle pairs before and after."""
    far_triangles = far.triangles
    count = len(far_end)
    # The domain's vertex adjacency, as sparse rows (uniform weights).
    neighbours, owner = _adjacency(triangles, count)
    degree = np.bincount(owner, minlength=count)
    if pairs is None:
        pairs = far_mesh.self_intersections()
    before = len(pairs)
    crossings = before
    for _ in range(RELAX_PASSES):
        if crossings == 0:
            break
        region = _crossing_region(pairs, triangles, count, RELAX_RINGS, neighbours, owner)
        moving = np.flatnonzero(region & ~pinned)
        touching = np.flatnonzero(region[triangles].any(axis=1))
        around = triangles[touching]
        saved, saved_anchors = far_end.copy(), anchors.copy()
        # The moving vertices' rows of the adjacency (their neighbours summed in its
        # order).
        rows = np.isin(owner, moving)
        row_owner, row_neighbours = owner[rows], neighbours[rows]
        for _ in range(RELAX_ITERATIONS):
            sums = np.stack(
                [np.bincount(row_owner, far_end[row_neighbours, axis], count) for axis in range(3)],
                axis=1,
            )
            targets = sums[moving] / degree[moving, None]
            # Only the far triangles around the anchors are searched: passed alone (in
            # their order), they are found as fast as their few vertices need.
            anchored = np.zeros(len(far.positions), dtype=bool)
            anchored[anchors[moving]] = True
            corners, weights = nearest_point_around(
                far.positions,
                far_triangles[anchored[far_triangles].any(axis=1)],
                anchors[moving],
                targets,
            )
            previous = far_end[moving]
            far_end[moving] = np.einsum("vk,vkd->vd", weights, far.positions[corners])
            anchors[moving] = corners[np.arange(len(moving)), np.argmax(weights, axis=1)]
            # A move that leaves a triangle too flat to orient is taken back (the far end
            # must stay a valid mesh).
            back = np.isin(moving, around[_flat(far_end, around)])
            far_end[moving[back]] = previous[back]
        try:
            relaxed = _crossings_after_move(far_mesh.with_positions(far_end), pairs, touching)
        except InvalidMeshError:
            far_end[:], anchors[:] = saved, saved_anchors
            break
        parts = _parts(region, neighbours, owner)
        undone = _undo_worse_parts(
            parts, triangles, pairs, relaxed, far_end, anchors, saved, saved_anchors
        )
        if len(undone) == int(region.sum()):
            break
        if len(undone) > 0:
            pairs = _crossings_after_move(far_mesh.with_positions(far_end), pairs, touching)
        else:
            pairs = relaxed
        if len(pairs) >= crossings:
            far_end[:], anchors[:] = saved, saved_anchors
            break
        crossings = len(pairs)
    return before, crossings


#: The fill of the far end where it folds or crosses itself (issue 22: the SMPL woman onto
#: a remeshed man, whose map squeezes and turns the hands' images: 3195 crossing pairs,
#: nearly all between triangles sharing a vertex, which sliding along the surface cannot
#: undo). Pass k fills the crossing and turned triangles grown by FILL_RINGS · 2^k rings,
#: so that a region whose boundary still lay on the folded map is taken up again with its
#: boundary farther out (measured there, FILL_PASSES = 5 passes from FILL_RINGS = 1, 2, 3,
#: 4, that is rings 1–16, 2–32, 3–48, 4–64: 136, 167, 298, 376 pairs left; a fixed 8 rings,
#: 550).
FILL_RINGS = 1
FILL_PASSES = 5
FILL_GROWTH = 2
#: A pass kept that takes away less than this share of the far end's crossing pairs ends
#: the fill; the larger regions after it took away nothing on the pairs measured (a pass
#: not kept is taken up again with the doubled rings: a region whose boundary still lay
#: on the fold may mend from farther out). Passes' shares there: the SMPL woman → a
#: remeshed man 37, 84, 26, 18 %; the SMPL man → the remeshed woman 54, 35, 16, 10 %, so
#: their five passes all run; the cheburashka truth case 9.6, 0.7 %, the hidden poses 04
#: and 08 27, 1.7 % and 6.8, 0 %, the 10 k pose pair of bench_common.py 0.7 %, and no
#: pass after those kept anything: the same far ends, without their last passes (0.36 s
#: of the 10 k pair's 0.63 s fill).
FILL_LEAST_GAIN = 0.05


def _fill_crossings(
    far_mesh: Mesh,
    far: Mesh,
    triangles: IndexArray,
    far_end: FloatArray,
    near_positions: FloatArray,
    anchors: IndexArray,
    pinned: npt.NDArray[np.bool_],
) -> tuple[int, bool, IndexArray]:
    """Where the far end crosses itself, replaces it (in place) around the crossing
    triangles and those turned against their near-end normal (:data:`FILL_RINGS`) by the
    near end carried by the harmonic fill of the far end's displacement (far − near,
    uniform weights) from the region's boundary, projected onto the nearest point of the
    far surface: the near end's own shape, which does not fold, laid onto the far surface
    instead of the map's folded points. ``pinned`` vertices (merged points) are part of the
    boundary; a connected part of the region without a boundary (a whole closed component:
    nothing to fill it from) is left as it is. Each connected part of the filled region is
    kept only if it crosses less than before, and the pass only if the far end as a whole
    then crosses less; a pass not kept is taken up again with the doubled rings, a kept one
    that takes away less than :data:`FILL_LEAST_GAIN` of the crossings ends the fill.
    ``anchors`` (each vertex's nearest far vertex) follow. A far end that does not cross
    itself is untouched. Returns the number of crossing triangle pairs before, whether any
    pass was kept, and the pairs after."""
    # Imported here: scipy is needed only where the far end crosses itself.
    from scipy.sparse import csr_matrix, diags
    from scipy.sparse.linalg import splu
    from scipy.spatial import cKDTree

    count = len(far_end)
    neighbours, owner = _adjacency(triangles, count)
    pairs = far_mesh.self_intersections()
    before = len(pairs)
    kept = False
    if before == 0:
        return before, kept, pairs
    adjacency = csr_matrix((np.ones(len(owner)), (owner, neighbours)), shape=(count, count))
    adjacency = ((adjacency + adjacency.T) > 0).astype(np.float64)
    laplacian = (diags(np.asarray(adjacency.sum(axis=1)).ravel()) - adjacency).tocsr()
    near_normals = _normals(near_positions, triangles)
    # Built once: every pass searches the same far surface.
    vertex_tree = cKDTree(far.positions)
    centroid_tree = _centroid_tree(far)
    turned = rowwise_dot(_normals(far_end, triangles), near_normals) <= 0
    grown_before: npt.NDArray[np.bool_] | None = None
    for fill_pass in range(FILL_PASSES):
        if len(pairs) == 0:
            break
        rings = FILL_RINGS * (FILL_GROWTH**fill_pass)
        grown = _crossing_region(pairs, triangles, count, rings, neighbours, owner, turned)
        # Unchanged since a pass that kept nothing, the region has stopped growing (it
        # covers its components): every pass left would be that pass again.
        if grown_before is not None and np.array_equal(grown, grown_before):
            break
        grown_before = grown
        region = grown & ~pinned
        parts = _bounded_parts(region, neighbours, owner)
        region = parts >= 0
        inside, outside = np.flatnonzero(region), np.flatnonzero(~region)
        if len(inside) == 0:
            break
        displacement = far_end - near_positions
        interior = laplacian[inside][:, inside].tocsc()
        try:
            filled = splu(interior).solve(-(laplacian[inside][:, outside] @ displacement[outside]))
        except RuntimeError:
            # A bounded part's system is regular; one still singular to the factorisation
            # (a degenerate domain) is left as it is, this pass skipped.
            continue
        carried = near_positions[inside] + filled
        saved, saved_anchors = far_end.copy(), anchors.copy()
        far_end[inside] = closest_points(carried, far, centroids=centroid_tree)
        # A vertex whose projection leaves a triangle too flat to orient keeps its carried
        # point (a far end still not a valid mesh takes the pass back below). Only the
        # triangles touching the region moved.
        touching = np.flatnonzero(region[triangles].any(axis=1))
        flat = np.unique(triangles[touching[_flat(far_end, triangles[touching])]])
        flat = flat[region[flat]]
        far_end[flat] = carried[np.searchsorted(inside, flat)]
        anchors[inside] = vertex_tree.query(far_end[inside])[1]
        try:
            replaced = _crossings_after_move(far_mesh.with_positions(far_end), pairs, touching)
        except InvalidMeshError:
            far_end[:], anchors[:] = saved, saved_anchors
            continue
        undone = _undo_worse_parts(
            parts, triangles, pairs, replaced, far_end, anchors, saved, saved_anchors
        )
        after = replaced
        if 0 < len(undone) < len(inside):
            after = _crossings_after_move(far_mesh.with_positions(far_end), pairs, touching)
        # The parts kept may still cross each other or what was undone: the pass stays only
        # if the far end as a whole crosses less than before it. (Asking also for no more
        # turned triangles left more crossings on the SMPL woman → a remeshed man with rings
        # from 3 and 4: 331 and 395 pairs against 298 and 376; from 1 and 2 the same.)
        if len(undone) == len(inside) or len(after) >= len(pairs):
            far_end[:], anchors[:] = saved, saved_anchors
            continue
        kept = True
        grown_before = None
        gained = len(pairs) - len(after)
        pairs = after
        if gained < FILL_LEAST_GAIN * (len(pairs) + gained):
            break
        turned[touching] = (
            rowwise_dot(_normals(far_end, triangles[touching]), near_normals[touching]) <= 0
        )
    return before, kept, pairs


def _crossings_after_move(moved: Mesh, pairs: IndexArray, touching: IndexArray) -> IndexArray:
    """The crossing triangle pairs of the far end ``moved`` (sorted, as the whole count
    gives them) where only the triangles ``touching`` (indices) moved since it had
    ``pairs``: those of ``pairs`` between the other triangles, which did not move, and the
    engine's pairs touching the moved ones (searched around them only)."""
    changed = np.zeros(moved.face_count, dtype=bool)
    changed[touching] = True
    found = moved.self_intersections(touching=touching)
    merged = np.concatenate([pairs[~changed[pairs].any(axis=1)], found])
    result: IndexArray = merged[np.lexsort((merged[:, 1], merged[:, 0]))]
    return result


def _crossing_region(
    pairs: IndexArray,
    triangles: IndexArray,
    count: int,
    rings: int,
    neighbours: IndexArray,
    owner: IndexArray,
    turned: npt.NDArray[np.bool_] | None = None,
) -> npt.NDArray[np.bool_]:
    """(V,): the domain vertices of the crossing triangle ``pairs`` (and of the ``turned``
    triangles), grown by ``rings`` rings of neighbours."""
    region = np.zeros(count, dtype=bool)
    region[triangles[np.unique(pairs.ravel())].ravel()] = True
    if turned is not None:
        region[triangles[turned].ravel()] = True
    for _ in range(rings):
        region[neighbours[region[owner]]] = True
    return region


def _bounded_parts(
    region: npt.NDArray[np.bool_], neighbours: IndexArray, owner: IndexArray
) -> IndexArray:
    """:func:`_parts` of ``region`` without the parts that have no neighbour outside the
    region (nothing to fill them from: their system would be singular), −1 there too."""
    parts = _parts(region, neighbours, owner)
    bounded = np.zeros(len(region) + 1, dtype=bool)
    leaving = region[owner] & ~region[neighbours]
    bounded[parts[owner[leaving]] + 1] = True
    bounded[0] = True
    result: IndexArray = np.where(bounded[parts + 1], parts, -1)
    return result


def _undo_worse_parts(
    parts: IndexArray,
    triangles: IndexArray,
    pairs_before: IndexArray,
    pairs_after: IndexArray,
    far_end: FloatArray,
    anchors: IndexArray,
    saved: FloatArray,
    saved_anchors: IndexArray,
) -> IndexArray:
    """Takes back (in place, from ``saved``) each connected part of the moved region
    (``parts``, −1 outside it) whose triangles are in no fewer crossing pairs than before
    (a finger mended is not undone by another made worse). Returns the vertices taken back."""
    count = len(parts)
    face_part = parts[triangles].max(axis=1)
    worse = np.bincount(face_part[pairs_after].ravel() + 1, minlength=count + 1) >= np.bincount(
        face_part[pairs_before].ravel() + 1, minlength=count + 1
    )
    undone: IndexArray = np.flatnonzero(worse[parts + 1] & (parts >= 0))
    far_end[undone], anchors[undone] = saved[undone], saved_anchors[undone]
    return undone


def _adjacency(triangles: IndexArray, count: int) -> tuple[IndexArray, IndexArray]:
    """The domain's vertex adjacency as rows: each directed edge's ``neighbours`` end,
    grouped by its ``owner`` end (ascending)."""
    ends = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    order = np.argsort(ends[:, 0], kind="stable")
    neighbours: IndexArray = ends[order, 1]
    owner: IndexArray = ends[order, 0]
    return neighbours, owner


def _parts(region: npt.NDArray[np.bool_], neighbours: IndexArray, owner: IndexArray) -> IndexArray:
    """(V,): the connected part of ``region`` (through the domain's edges) each vertex
    belongs to, −1 outside it."""
    # Imported here: scipy is needed only where the far end crosses itself.
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    inside = region[owner] & region[neighbours]
    graph = csr_matrix(
        (np.ones(int(inside.sum())), (owner[inside], neighbours[inside])),
        shape=(len(region), len(region)),
    )
    _, labels = connected_components(graph, directed=False)
    parts: IndexArray = np.where(region, labels, -1).astype(np.int64)
    return parts


#: A triangle whose area over its longest edge squared is below this counts as turned
#: over (a thousand times the mesh's own degeneracy rule, 1e-12: the far end must stay a
#: valid mesh).
FLAT = 1e-9


def _turned(
    positions: FloatArray, triangles: IndexArray, before: FloatArray
) -> npt.NDArray[np.bool_]:
    """Triangles facing against their normal ``before``, or too flat to face anywhere."""
    normals = _normals(positions, triangles)
    turned: npt.NDArray[np.bool_] = (rowwise_dot(normals, before) <= 0) | _flat(
        positions, triangles
    )
    return turned


def _flat(positions: FloatArray, triangles: IndexArray) -> npt.NDArray[np.bool_]:
    """Triangles whose area over their longest edge squared is at most :data:`FLAT`."""
    normals = _normals(positions, triangles)
    corners = positions[triangles]
    longest = np.max(np.sum((corners - np.roll(corners, 1, axis=1)) ** 2, axis=2), axis=1)
    flat: npt.NDArray[np.bool_] = 0.5 * np.linalg.norm(normals, axis=1) <= FLAT * longest
    return flat


def closest_points(
    points: FloatArray, surface: Mesh, candidates: int = 24, centroids: Any = None
) -> FloatArray:
    """(N, 3) float64: each point's nearest point of ``surface``, among the ``candidates``
    triangles whose centroids are nearest (exact where the nearest point's triangle is among
    them: on well-shaped meshes, for points near the surface). The far end's fill lays its
    points onto the far surface with it; benchmarks and tests measure distances with it.
    ``centroids``: :func:`_centroid_tree` of ``surface`` when already built."""
    triangles = surface.triangles
    corners = surface.positions[triangles]
    count = min(candidates, len(triangles))
    if centroids is None:
        centroids = _centroid_tree(surface)
    _, nearest = centroids.query(points, k=count)
    nearest = np.asarray(nearest).reshape(len(points), count)
    flat = nearest.reshape(-1)
    weights, squared = nearest_in_triangles(
        surface.positions, triangles[flat], np.repeat(points, count, axis=0)
    )
    found = np.einsum("nk,nkd->nd", weights, corners[flat]).reshape(len(points), count, 3)
    nearest_candidate = np.argmin(squared.reshape(len(points), count), axis=1)
    best: FloatArray = found[np.arange(len(points)), nearest_candidate]
    return best


def _centroid_tree(surface: Mesh) -> Any:
    """A KD-tree (scipy's cKDTree) of ``surface``'s triangle centroids."""
    # Imported here: scipy is needed only for this search.
    from scipy.spatial import cKDTree

    return cKDTree(surface.positions[surface.triangles].mean(axis=1))


def _deviations(
    far_end: FloatArray, triangles: IndexArray, far_positions: FloatArray, chosen: IndexArray
) -> FloatArray:
    """(V_far,): each far vertex's distance to the far-end triangles around the near
    vertex nearest its mapped point (part of the resampled surface: an upper bound of its
    distance to all of it)."""
    corners, weights = nearest_point_around(far_end, triangles, chosen, far_positions)
    nearest = np.einsum("vk,vkd->vd", weights, far_end[corners])
    distances: FloatArray = np.linalg.norm(far_positions - nearest, axis=1)
    return distances


#: How many of the far end's vertices nearest a far vertex bound its deviation.
NEAREST_VERTICES = 4


def _nearest_deviations(
    far_end: FloatArray, triangles: IndexArray, far_positions: FloatArray
) -> FloatArray:
    """(V_far,): each far vertex's distance to the far-end triangles around the
    :data:`NEAREST_VERTICES` far-end vertices nearest it (an upper bound as well)."""
    # Imported here: scipy is needed only where the far end was relaxed.
    from scipy.spatial import cKDTree

    _, nearest = cKDTree(far_end).query(far_positions, k=NEAREST_VERTICES)
    nearest = np.asarray(nearest).reshape(len(far_positions), -1)
    # One search for all the columns (each query's result is its own).
    distances = _deviations(
        far_end, triangles, np.tile(far_positions, (nearest.shape[1], 1)), nearest.T.ravel()
    )
    smallest: FloatArray = distances.reshape(nearest.shape[1], -1).min(axis=0)
    return smallest


__all__ = [
    "DENSER_BY",
    "DEVIATION_WARNING",
    "DOMAINS",
    "OVERLAY",
    "RESAMPLED",
    "ResampledDomain",
    "domain_for",
    "closest_points",
    "resample",
]
