"""PLY (ASCII and binary) read and written through plyfile."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import MeshFormatError
from ..mesh import FloatArray, IndexArray
from .shared import RawMesh, reason_of

#: The names of a face's vertex list in PLY files in the wild.
_PLY_FACE_LISTS = ("vertex_indices", "vertex_index")


def read_ply(path: Path) -> RawMesh:
    """PLY through plyfile: ASCII and binary of either byte order, any list and index
    types, extra elements and properties (ignored), comments.

    plyfile reads a binary element whose lists all have one known length by mapping the
    file (fast); triangles and then quads are tried that way, other files row by row.
    """
    data = None
    for corners in (3, 4, None):
        known: dict[str, dict[str, int]] = (
            {} if corners is None else {"face": dict.fromkeys(_PLY_FACE_LISTS, corners)}
        )
        try:
            data = _ply_data(path, known)
            break
        except _PlyListLength:
            continue
    assert data is not None  # the last attempt knows no lengths, so it never retries
    elements = {element.name: element for element in data.elements}
    vertex = elements.get("vertex")
    if vertex is None:
        raise MeshFormatError(f"{path}: the PLY file has no 'vertex' element")
    names = vertex.data.dtype.names or ()
    missing = [axis for axis in "xyz" if axis not in names]
    if missing:
        raise MeshFormatError(f"{path}: the PLY vertex element has no property {missing[0]!r}")
    if any(vertex.data.dtype[axis].kind not in "iuf" for axis in "xyz"):
        raise MeshFormatError(f"{path}: the PLY vertex coordinates are not numbers")
    positions = np.column_stack([vertex.data[axis] for axis in "xyz"]).astype(np.float64)
    if len(positions) == 0:
        raise MeshFormatError(f"{path}: the file has no vertices")
    face = elements.get("face")
    if face is None:
        raise MeshFormatError(f"{path}: the PLY file has no 'face' element")
    field = next((name for name in _PLY_FACE_LISTS if name in (face.data.dtype.names or ())), None)
    if field is None:
        raise MeshFormatError(
            f"{path}: the PLY face element has no list property {' or '.join(_PLY_FACE_LISTS)!r}"
        )
    rows = face.data[field]
    if rows.dtype == object:
        kinds = {np.asarray(row).dtype.kind for row in rows}
        sizes = np.fromiter((len(row) for row in rows), dtype=np.int64, count=len(rows))
        indices = (
            np.concatenate([np.asarray(row, dtype=np.int64) for row in rows])
            if len(rows)
            else np.zeros(0, dtype=np.int64)
        )
    else:
        kinds = {rows.dtype.kind}
        sizes = np.full(len(rows), rows.shape[1] if rows.ndim == 2 else 0, dtype=np.int64)
        indices = rows.reshape(-1).astype(np.int64)
    if not kinds <= {"i", "u"}:
        raise MeshFormatError(f"{path}: the PLY face property {field!r} does not hold integers")
    if len(sizes) == 0:
        raise MeshFormatError(f"{path}: the file has no faces")
    offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    return positions, offsets, indices


class _PlyListLength(Exception):
    """A mapped read with the faces' length guessed failed (not all faces have it)."""


def _ply_data(path: Path, known: dict[str, dict[str, int]]) -> Any:
    import plyfile  # type: ignore[import-untyped]

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with path.open("rb") as stream:
                data = plyfile.PlyData.read(stream, known_list_len=known)
                # The mapped arrays are copied before the file closes.
                for element in data.elements:
                    element.data = np.array(element.data)
                return data
    except OSError as error:
        raise MeshFormatError(f"{path}: cannot read the file: {error.strerror}") from None
    except plyfile.PlyElementParseError as error:
        if known:
            # A mapped read of the wrong length fails on the lengths or, when the faces are
            # shorter, on the file's size: either way the next attempt decides.
            raise _PlyListLength from None
        raise MeshFormatError(f"{path}: cannot read the PLY file: {reason_of(error)}") from None
    except Exception as error:  # plyfile's header and number parsing raise several kinds
        raise MeshFormatError(f"{path}: cannot read the PLY file: {reason_of(error)}") from None


def write_ply(path: Path, positions: FloatArray, offsets: IndexArray, indices: IndexArray) -> None:
    """Binary little-endian PLY through plyfile: doubles, and faces as the common
    ``property list uchar int vertex_indices`` (a longer count type only for faces of
    more than 255 corners)."""
    import plyfile

    vertices = np.empty(len(positions), dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8")])
    for axis, column in zip("xyz", np.asarray(positions, dtype=np.float64).T, strict=True):
        vertices[axis] = column
    sizes = np.diff(offsets)
    faces = np.empty(len(sizes), dtype=[("vertex_indices", object)])
    # fromiter keeps one array per face even when all faces have one size (an assignment
    # would broadcast them into a 2-D block).
    rings = np.split(indices.astype(np.int32), offsets[1:-1]) if len(sizes) else []
    faces["vertex_indices"] = np.fromiter(rings, dtype=object, count=len(sizes))
    count_type = "u1" if len(sizes) == 0 or sizes.max() <= 255 else "u4"
    document = plyfile.PlyData(
        [
            plyfile.PlyElement.describe(vertices, "vertex"),
            plyfile.PlyElement.describe(
                faces,
                "face",
                len_types={"vertex_indices": count_type},
                val_types={"vertex_indices": "i4"},
            ),
        ],
        byte_order="<",
    )
    with path.open("wb") as stream:
        document.write(stream)
