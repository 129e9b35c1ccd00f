"""Nearest points of triangle meshes: each query's nearest point of one given triangle,
or of the triangles around one given vertex (the engine's search), and the nearest of
labelled rows (numpy). The automatic map (:mod:`intrimorph.functional_map`: preimages,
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


__all__ = ["nearest_in_triangles", "nearest_member", "nearest_point_around", "rowwise_dot"]
