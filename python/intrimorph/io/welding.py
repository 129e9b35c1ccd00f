"""Validation around reading: welding coincident vertices and building the validated
mesh, with the errors a weld can cause explained."""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import InvalidMeshError, NonManifoldVertexError
from ..mesh import FloatArray, IndexArray, Mesh


def validated(
    path: Path,
    positions: FloatArray,
    offsets: IndexArray,
    indices: IndexArray,
    weld: bool,
    weld_tolerance: float,
) -> Mesh:
    if weld:
        keep, inverse = weld_map(positions, weld_tolerance)
        positions, indices = positions[keep], inverse[indices]
    return build(path, positions, offsets, indices, welded=weld, label=str(path))


def build(
    path: Path,
    positions: FloatArray,
    offsets: IndexArray,
    indices: IndexArray,
    *,
    welded: bool,
    label: str,
) -> Mesh:
    try:
        with warnings.catch_warnings(), weld_option_named("weld=True"):
            warnings.simplefilter("always")
            return Mesh.from_faces(positions, (offsets, indices), name=label)
    except NonManifoldVertexError as error:
        if welded:
            raise NonManifoldVertexError(
                f"{error}; welding merged coincident vertices that belong to separate "
                "parts of the surface",
                error.rule,
            ) from None
        raise
    except InvalidMeshError as error:
        if welded and error.rule in ("repeated_vertex_in_face", "degenerate_face"):
            raise type(error)(
                f"{error}; welding merged vertices of this face (lower the weld tolerance)",
                error.rule,
            ) from None
        raise


#: The hint to weld at the end of the engine's message for an open surface whose vertices
#: share positions (as in a file split at seams), naming the option in parentheses.
_WELD_HINT = re.compile(r"(weld coincident vertices) \([^()]*\)$")


@contextmanager
def weld_option_named(option: str) -> Iterator[None]:
    """Within it, the hint to weld of an invalid mesh's error names ``option``, the way
    the caller asks for welding: ``weld=True`` in Python, ``--weld`` on the command line
    (the engine's own words), ``"weld": true`` in a batch manifest."""
    try:
        yield
    except InvalidMeshError as error:
        message, found = _WELD_HINT.subn(rf"\1 ({option})", str(error))
        if not found:
            raise
        raise type(error)(message, error.rule) from None


def weld_map(
    positions: FloatArray, tolerance: float
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Indices of the kept vertices (first of each group) and, for every input vertex,
    its new index. Exact comparison for tolerance 0, else on a grid of that spacing."""
    keys = positions if tolerance <= 0 else np.round(positions / tolerance)
    keys = keys + 0.0  # −0.0 and 0.0 weld together
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    # Keep the input order of the first occurrences, so welding a mesh that needs
    # none changes nothing.
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return first[order].astype(np.int64), rank[inverse.reshape(-1)].astype(np.int64)
