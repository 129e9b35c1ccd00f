"""Nearest points of triangle meshes: each query's nearest point of one given triangle,
or of the triangles around one given vertex (the engine's search; numpy's kept for the
automatic map's spectral dimensions, :func:`nearest_point_around_numpy`), and the nearest
of labelled rows (numpy). The automatic map (:mod:`intrimorph.functional_map`: preimages,
registration onto B) and the resampled domain (:mod:`intrimorph.domain`: the far end's
deviation, the closest points its benchmarks and tests measure) use the same search."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from . import _core

FloatArray = npt.NDArray[np.float64]
IndexArray = npt.NDArray[np.int64]


def rowwise_dot(x: FloatArray, y: FloatArray) -> FloatArray:
    products: FloatArray = np.einsum("ij,ij->i", x, y)
    return products


def nearest_in_triangles(
    points: FloatArray, triangles: IndexArray, queries: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """For each row k, the barycentric weights (3,) of the point of triangle
    ``triangles[k]`` (its corners' rows of ``points``, any dimension) nearest
    ``queries[k]``, and the squared distance: the plane's nearest point if it lies
    inside, else the nearest of the three edges' nearest points (six dot products per
    row, in the engine: row by row in numpy this search was a fifth of the map's time)."""
    weights, squared = _core.nearest_in_triangles(
        _rows(points), np.ascontiguousarray(triangles, dtype=np.int64), _rows(queries)
    )
    return weights, squared


def nearest_point_around(
    points: FloatArray, triangles: IndexArray, vertices: IndexArray, queries: FloatArray
) -> tuple[IndexArray, FloatArray]:
    """For each query k, of the triangles around vertex ``vertices[k]``, the point
    (corners (3,), barycentric weights (3,)) of the surface ``points`` (rows of
    any dimension) nearest ``queries[k]`` (the first such triangle among equals)."""
    corners, weights = _core.nearest_point_around(
        _rows(points),
        np.ascontiguousarray(triangles, dtype=np.int64),
        np.ascontiguousarray(vertices, dtype=np.int64),
        _rows(queries),
    )
    return corners, weights


def _rows(values: npt.ArrayLike) -> FloatArray:
    """Rows as the engine takes them: a (N, d) float64 array (C-contiguous ones are not
    copied)."""
    rows: FloatArray = np.asarray(values, dtype=np.float64)
    return rows


def _nearest_in_triangles_numpy(
    points: FloatArray, triangles: IndexArray, queries: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """For each row k, the barycentric weights (3,) of the point of triangle
    ``triangles[k]`` (its corners' rows of ``points``, any dimension) nearest
    ``queries[k]``, and the squared distance: the plane's nearest point if it lies
    inside, else the nearest of the three edges' nearest points. Everything follows from
    six dot products per row (|q − p₀ − u e₁ − v e₂|² is a quadratic in u, v), so the
    corners are gathered once (the explicit points and distances of every option took
    most of the preimages' 4–7 s)."""
    corner = points[triangles[:, 0]]
    first, second = points[triangles[:, 1]] - corner, points[triangles[:, 2]] - corner
    offset = queries - corner
    oo, of, os_ = (
        rowwise_dot(offset, offset),
        rowwise_dot(offset, first),
        rowwise_dot(offset, second),
    )
    ff, fs, ss = (
        rowwise_dot(first, first),
        rowwise_dot(first, second),
        rowwise_dot(second, second),
    )

    def squared(u: FloatArray, v: FloatArray) -> FloatArray:
        distance: FloatArray = (
            oo - 2 * (u * of + v * os_) + u * u * ff + 2 * u * v * fs + v * v * ss
        )
        return distance

    determinant = np.maximum(ff * ss - fs * fs, 1e-300)
    u, v = (ss * of - fs * os_) / determinant, (ff * os_ - fs * of) / determinant
    inside = (u >= 0) & (v >= 0) & (1 - u - v >= 0)
    options = [(u, v, np.where(inside, squared(u, v), np.inf))]
    zero = np.zeros_like(u)
    along_first = np.clip(of / np.maximum(ff, 1e-300), 0, 1)
    along_second = np.clip(os_ / np.maximum(ss, 1e-300), 0, 1)
    opposite = np.maximum(ss - 2 * fs + ff, 1e-300)
    along_opposite = np.clip((os_ - of - fs + ff) / opposite, 0, 1)
    for option_u, option_v in (
        (along_first, zero),
        (1 - along_opposite, along_opposite),
        (zero, along_second),
    ):
        options.append((option_u, option_v, squared(option_u, option_v)))
    best_u, best_v, best_distance = options[0]
    for option_u, option_v, distance in options[1:]:
        nearer = distance < best_distance
        best_u = np.where(nearer, option_u, best_u)
        best_v = np.where(nearer, option_v, best_v)
        best_distance = np.where(nearer, distance, best_distance)
    # Rounding may leave 1 − u − v an ulp below zero: weights are non-negative.
    weights = np.maximum(np.stack([1 - best_u - best_v, best_u, best_v], axis=1), 0.0)
    weights /= weights.sum(axis=1, keepdims=True)
    return weights, np.maximum(best_distance, 0.0)


def nearest_point_around_numpy(
    points: FloatArray, triangles: IndexArray, vertices: IndexArray, queries: FloatArray
) -> tuple[IndexArray, FloatArray]:
    """For each query k, of the triangles around vertex ``vertices[k]``, the point
    (corners (3,), barycentric weights (3,)) of the surface ``points`` (rows of
    any dimension) nearest ``queries[k]``: :func:`nearest_point_around` in numpy, for the
    automatic map's search in spectral dimensions. The engine's sums three products in
    numpy's order, so in 3-D both give the same points bit for bit; in more dimensions
    numpy's einsum sums in SIMD lanes the engine does not reproduce, and the map's points
    there must stay numpy's: the untangling of B's mapped embedding turns on their last
    bits on some pairs (docs/different-connectivity.md §2.4)."""
    # The triangles around each vertex, as compressed rows.
    order = np.argsort(triangles.ravel(), kind="stable")
    counts = np.bincount(triangles.ravel(), minlength=len(points))
    offsets = np.concatenate([[0], np.cumsum(counts)])
    per_query = counts[vertices]
    owner = np.repeat(np.arange(len(queries)), per_query)
    within = np.arange(len(owner)) - np.repeat(np.cumsum(per_query) - per_query, per_query)
    candidates = triangles[order[offsets[vertices][owner] + within] // 3]
    weights, distance = _nearest_in_triangles_numpy(points, candidates, queries[owner])
    # The nearest candidate of each query: owners are sorted, so the first of each run
    # after sorting by (owner, distance).
    ranked = np.lexsort((distance, owner))
    first = ranked[np.concatenate([[True], owner[ranked][1:] != owner[ranked][:-1]])]
    return candidates[first], weights[first]


def nearest_member(
    points: FloatArray, labels: IndexArray, groups: IndexArray, queries: FloatArray
) -> IndexArray:
    """For each query k, the index of the row of ``points`` nearest ``queries[k]`` among
    those whose label (``labels``, (V,)) is one of ``groups[k]`` ((Q, g) labels, their
    union searched); a query whose groups are all empty gets −1."""
    order = np.argsort(labels, kind="stable")
    counts = np.bincount(labels, minlength=int(groups.max()) + 1)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    flat = groups.ravel()
    per_group = counts[flat]
    owner = np.repeat(np.arange(len(flat)) // groups.shape[1], per_group)
    within = np.arange(len(owner)) - np.repeat(np.cumsum(per_group) - per_group, per_group)
    members = order[np.repeat(offsets[flat], per_group) + within]
    nearest = np.full(len(queries), -1, dtype=np.int64)
    if len(members) == 0:
        return nearest
    offset = points[members] - queries[owner]
    distance = rowwise_dot(offset, offset)
    ranked = np.lexsort((distance, owner))
    first = ranked[np.concatenate([[True], owner[ranked][1:] != owner[ranked][:-1]])]
    nearest[owner[first]] = members[first]
    return nearest


__all__ = [
    "nearest_in_triangles",
    "nearest_point_around_numpy",
    "nearest_member",
    "nearest_point_around",
    "rowwise_dot",
]
