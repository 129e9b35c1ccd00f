"""OFF, read and written here: meshio's reader takes triangles only and no comments, and no
maintained reader keeps OFF polygons."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MeshFormatError
from ..mesh import FloatArray, IndexArray
from .shared import RawMesh, quoted, read_text, reason_of


def read_off(path: Path) -> RawMesh:
    """OFF as found in public collections: with or without the ``OFF`` keyword (also
    ``COFF``/``NOFF``/``CNOFF``, whose extra vertex columns are ignored), ``#`` comments,
    colours after face indices, and trailing sections after the faces."""
    text = read_text(path)
    lines = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if line:
            lines.append(line)
    if not lines:
        raise MeshFormatError(f"{path}: the file holds no data")
    first = lines[0].split()
    if first[0].upper().endswith("OFF"):
        keyword = first[0].upper()
        rest = first[1:]
        lines = lines[1:]
        if keyword.startswith(("4", "N")) and keyword not in ("NOFF",):
            # 4OFF (4-D) and nOFF (n-D) are not surfaces in 3-D.
            raise MeshFormatError(f"{path}: unsupported OFF variant {quoted(first[0])}")
        if rest:
            lines.insert(0, " ".join(rest))
    if not lines:
        raise MeshFormatError(f"{path}: the OFF header has no counts")
    try:
        counts = [int(x) for x in lines[0].split()[:3]]
        vertex_count, face_count = counts[0], counts[1]
    except (ValueError, IndexError):
        raise MeshFormatError(
            f"{path}: expected 'vertex_count face_count edge_count', found {quoted(lines[0])}"
        ) from None
    if vertex_count < 0 or face_count < 0:
        raise MeshFormatError(f"{path}: negative counts in {quoted(lines[0])}")
    body = lines[1:]
    if len(body) < vertex_count + face_count:
        raise MeshFormatError(
            f"{path}: the file is truncated: the header announces {vertex_count} vertices and "
            f"{face_count} faces, but only {len(body)} data lines follow"
        )
    rows = [line.split() for line in body[:vertex_count]]
    short = next((i for i, row in enumerate(rows) if len(row) < 3), None)
    if short is not None:
        raise MeshFormatError(f"{path}: vertex {short} has fewer than 3 coordinates")
    try:
        positions = np.array([[float(x) for x in row[:3]] for row in rows], dtype=np.float64)
    except ValueError as error:
        raise MeshFormatError(f"{path}: a vertex line is not numeric: {reason_of(error)}") from None
    offsets = np.zeros(face_count + 1, dtype=np.int64)
    faces: list[int] = []
    for f, line in enumerate(body[vertex_count : vertex_count + face_count]):
        tokens = line.split()
        try:
            size = int(tokens[0])
            ring = [int(x) for x in tokens[1 : 1 + max(size, 0)]]
        except ValueError:
            raise MeshFormatError(
                f"{path}: face {f} is not a list of integers: {quoted(line)}"
            ) from None
        if size < 3:
            raise MeshFormatError(
                f"{path}: face {f} announces {size} vertices; a face has 3 or more"
            )
        if len(ring) != size:
            raise MeshFormatError(
                f"{path}: face {f} announces {size} vertices but lists {len(ring)}"
            )
        wrong = next((i for i in ring if not 0 <= i < vertex_count), None)
        if wrong is not None:
            raise MeshFormatError(
                f"{path}: face {f} lists vertex {quoted(str(wrong))}, but the vertices are "
                f"numbered 0 to {vertex_count - 1}"
            )
        faces.extend(ring)
        offsets[f + 1] = len(faces)
    return positions.reshape(-1, 3), offsets, np.array(faces, dtype=np.int64)


def write_off(path: Path, positions: FloatArray, offsets: IndexArray, indices: IndexArray) -> None:
    sizes = np.diff(offsets)
    edge_count = int(sizes.sum()) // 2
    with path.open("w", encoding="utf-8") as out:
        out.write(f"OFF\n{len(positions)} {len(sizes)} {edge_count}\n")
        for p in positions.tolist():
            out.write(f"{p[0]!r} {p[1]!r} {p[2]!r}\n")
        ring = indices.tolist()
        bounds = offsets.tolist()
        for f in range(len(sizes)):
            face = ring[bounds[f] : bounds[f + 1]]
            out.write(f"{len(face)} {' '.join(map(str, face))}\n")
