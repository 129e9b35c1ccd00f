"""OBJ through meshio, after relative indices are resolved and texture lines dropped."""

from __future__ import annotations

import io
import warnings
from pathlib import Path
from typing import TextIO

import numpy as np

from ..errors import MeshFormatError
from ..mesh import FloatArray, IndexArray
from .shared import RawMesh, quoted, read_text, reason_of


def read_obj(path: Path) -> RawMesh:
    import meshio

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = meshio.read(_obj_geometry(path), file_format="obj")
    except MeshFormatError:
        raise
    except Exception as error:  # meshio raises many kinds; all mean "cannot read"
        bad = _first_bad_coordinate(path)
        if bad is not None:
            number, token = bad
            raise MeshFormatError(
                f"{path}:{number}: vertex coordinate {quoted(token)} is not a number"
            ) from None
        raise MeshFormatError(f"{path}: cannot read the file: {reason_of(error)}") from None
    positions = np.ascontiguousarray(mesh.points, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[0] == 0:
        raise MeshFormatError(f"{path}: the file has no vertices")
    if positions.shape[1] == 2:
        raise MeshFormatError(f"{path}: the file has 2-D vertices; a mesh needs x, y and z")
    positions = positions[:, :3]
    blocks = []
    for block in mesh.cells:
        if block.type in ("triangle", "quad", "polygon") or block.type.startswith("polygon"):
            blocks.append(np.asarray(block.data, dtype=np.int64))
    if not blocks:
        kinds = ", ".join(sorted({b.type for b in mesh.cells})) or "none"
        raise MeshFormatError(f"{path}: the file has no faces (cells found: {kinds})")
    sizes = np.concatenate([np.full(len(b), b.shape[1], dtype=np.int64) for b in blocks])
    offsets = np.zeros(len(sizes) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    indices = np.concatenate([b.reshape(-1) for b in blocks])
    return positions, offsets, indices


def _first_bad_coordinate(path: Path) -> tuple[int, str] | None:
    """The line number and token of the first vertex coordinate that is no number: looked
    for only once meshio has refused the file (which names no line), so that reading a
    good file pays nothing for it."""
    for number, line in enumerate(read_text(path).splitlines(), start=1):
        tokens = line.split()
        if tokens[:1] != ["v"]:
            continue
        for token in tokens[1:4]:
            try:
                float(token)
            except ValueError:
                return number, token
    return None


def _obj_geometry(path: Path) -> io.StringIO:
    """The OBJ text meshio can read: vertices and faces with absolute indices.

    meshio attaches ``vt``/``vn`` to vertices and refuses files where their counts differ
    (as in most textured meshes, e.g. Keenan Crane's spot). Intrimorph morphs shape only,
    so those lines are dropped, and a vertex keeps x, y and z (not w or colours, whose
    presence varies between lines). meshio also takes every face index as counted from
    the first vertex, while OBJ lets a negative index count back from the last vertex so
    far (``f -3 -2 -1``): those are made absolute here, and every index is checked, so
    that a bad one is named by its line.
    """
    kept = []
    vertex_count = 0
    past_end: tuple[int, int] | None = None  # (line, index) of the largest forward index
    for number, line in enumerate(read_text(path).splitlines(), start=1):
        tokens = line.split()
        if not tokens or tokens[0] in ("vt", "vn", "vp"):
            continue
        if tokens[0] == "v":
            if len(tokens) < 4:
                raise MeshFormatError(f"{path}:{number}: a vertex needs x, y and z: {quoted(line)}")
            vertex_count += 1
            kept.append(" ".join(tokens[:4]))
        elif tokens[0] == "f":
            ring = []
            for token in tokens[1:]:
                index = _obj_index(path, number, token, vertex_count)
                if past_end is None or index > past_end[1]:
                    past_end = (number, index)
                ring.append(str(index))
            kept.append("f " + " ".join(ring))
        else:
            kept.append(line)
    if past_end is not None and past_end[1] > vertex_count:
        number, index = past_end
        raise MeshFormatError(
            f"{path}:{number}: face index {quoted(str(index))} is past the last vertex "
            f"(the file has {vertex_count} vertices)"
        )
    return io.StringIO("\n".join(kept) + "\n")


def _obj_index(path: Path, number: int, token: str, vertex_count: int) -> int:
    """A face entry ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn`` as an index counted from 1."""
    text = token.split("/", 1)[0]
    try:
        index = int(text)
    except ValueError:
        raise MeshFormatError(
            f"{path}:{number}: face entry {quoted(token)} does not start with a whole number"
        ) from None
    if index == 0:
        raise MeshFormatError(
            f"{path}:{number}: face index 0: OBJ indices count from 1 (or back from -1)"
        )
    if index < 0:
        index += vertex_count + 1
        if index < 1:
            raise MeshFormatError(
                f"{path}:{number}: face index {quoted(text)} reaches before the first vertex "
                f"(only {vertex_count} vertices precede this line)"
            )
    return index


def write_obj(path: Path, positions: FloatArray, offsets: IndexArray, indices: IndexArray) -> None:
    import meshio

    sizes = np.diff(offsets)
    cells = []
    start = 0
    # meshio keeps blocks of equal-sized faces; consecutive runs keep the face order.
    boundaries = np.flatnonzero(np.diff(sizes)) + 1
    for end in [*boundaries.tolist(), len(sizes)]:
        size = int(sizes[start])
        data = indices[offsets[start] : offsets[end]].reshape(-1, size).astype(np.int32)
        kind = {3: "triangle", 4: "quad"}.get(size, "polygon")
        cells.append((kind, data))
        start = end
    mesh = meshio.Mesh(np.asarray(positions, dtype=np.float64), cells)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with path.open("w") as handle:
            meshio.obj.write(_Untimed(handle), mesh)


class _Untimed:
    """A text file for meshio's OBJ writer that drops the time of writing from the header
    it writes first: the same mesh then gives the same bytes (reproducible outputs,
    resumable batches)."""

    def __init__(self, handle: TextIO) -> None:
        self.handle = handle
        self.first = True

    def write(self, text: str) -> int:
        if self.first:
            self.first = False
            if text.startswith("# Created by meshio") and ", " in text:
                text = text.rsplit(", ", 1)[0] + "\n"
        return self.handle.write(text)
