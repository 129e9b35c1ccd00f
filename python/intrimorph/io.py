"""Reading and writing mesh files.

Formats are read through maintained libraries where one covers them: OBJ through
meshio (relative indices resolved first), PLY (ASCII and binary, read and written)
through plyfile, STL through trimesh, glTF/GLB through pygltflib. meshio's OFF reader
takes triangles only and no comments, and no maintained reader keeps OFF polygons, so
OFF (a plain token stream) is read and written here.

Hostile input is normal input: every failure raises
:class:`~intrimorph.errors.MeshFormatError` (the file cannot be read) or a subclass of
:class:`~intrimorph.errors.InvalidMeshError` (it reads, but is not a valid closed
genus-zero mesh), one line naming the file, the element (a line, ``face 3``,
``accessors[7]``) and the rule. Nothing is read but the named file and, for glTF, the
buffers beside it (:func:`gltf_resource`).

Welding (merging vertices at the same position) is explicit: ``weld=True``. Files
split at seams (per-vertex UVs or normals, as glTF requires) need it; the error for
such an open file says so. STL stores no connectivity at all (every triangle has
its own three corners), so STL corners at identical coordinates are always joined:
that is the format's definition of an edge, not a heuristic.
"""

from __future__ import annotations

import base64
import binascii
import io
import os
import stat
import warnings
from pathlib import Path, PurePosixPath
from typing import Any, TextIO

import numpy as np
import numpy.typing as npt

from .errors import InvalidMeshError, MeshFormatError, NonManifoldVertexError
from .mesh import FloatArray, IndexArray, Mesh
from .outputs import atomic_file

READ_FORMATS = (".obj", ".off", ".ply", ".stl", ".gltf", ".glb")
WRITE_FORMATS = (".obj", ".off", ".ply")

RawMesh = tuple[FloatArray, IndexArray, IndexArray]


# ---- public API ---------------------------------------------------------------------


def load(path: str | os.PathLike[str], *, weld: bool = False, weld_tolerance: float = 0.0) -> Mesh:
    """Reads and validates a mesh file.

    ``weld``: merge vertices at identical positions (within ``weld_tolerance``, an
    absolute distance: coordinates are compared on a grid of that spacing). For a glTF
    file with morph targets this returns the base shape; see :func:`load_poses`.
    """
    path = Path(path)
    positions, offsets, indices = read_raw(path)
    return _validated(path, positions, offsets, indices, weld, weld_tolerance)


def load_spec(spec: str, *, weld: bool = False, weld_tolerance: float = 0.0) -> Mesh:
    """A mesh named as on the command line: ``FILE``, or ``FILE#K`` for pose K of a file
    with several poses (:func:`load_poses`)."""
    path, _, pose = spec.rpartition("#") if "#" in spec else (spec, "", "")
    if not pose:
        return load(spec, weld=weld, weld_tolerance=weld_tolerance)
    if not (pose.isascii() and pose.isdigit()):
        raise MeshFormatError(f"{spec}: the pose after '#' must be a number")
    poses = load_poses(path, weld=weld, weld_tolerance=weld_tolerance)
    if int(pose) >= len(poses):
        raise MeshFormatError(f"{spec}: the file has {len(poses)} poses (0 to {len(poses) - 1})")
    return poses[int(pose)]


def load_poses(
    path: str | os.PathLike[str], *, weld: bool = False, weld_tolerance: float = 0.0
) -> list[Mesh]:
    """Reads every pose of a file that holds several shapes on one connectivity.

    A glTF/GLB file with morph targets gives its base shape followed by the base plus
    each morph target at full weight; any other file gives one pose. All poses share
    the connectivity (vertex i of one is vertex i of every other).
    """
    path = Path(path)
    if path.suffix.lower() not in (".gltf", ".glb"):
        return [load(path, weld=weld, weld_tolerance=weld_tolerance)]
    _check_file(path)
    poses, offsets, indices = _read_gltf(path)
    keep: npt.NDArray[np.int64] | None = None
    if weld:
        # Weld by the base shape; every pose moves the welded corners together only if
        # the targets agree, which is checked.
        keep, inverse = _weld_map(poses[0], weld_tolerance)
        for k, pose in enumerate(poses[1:], start=1):
            if not np.allclose(pose, pose[keep][inverse], rtol=0, atol=max(weld_tolerance, 0)):
                raise MeshFormatError(
                    f"{path}: morph target {k} moves vertices that share a position in the "
                    "base shape apart, so the poses cannot be welded"
                )
        indices = inverse[indices]
    meshes = []
    base: Mesh | None = None
    for k, pose in enumerate(poses):
        points = pose if keep is None else pose[keep]
        label = f"{path}" if k == 0 else f"{path} (morph target {k})"
        if base is None:
            base = _build(path, points, offsets, indices, welded=weld, label=label)
            meshes.append(base)
        else:
            meshes.append(base.with_positions(points, name=label))
    return meshes


def save(mesh: Mesh, path: str | os.PathLike[str]) -> None:
    """Writes a mesh as OBJ, OFF or PLY (binary), polygons kept, coordinates at
    round-trip precision. The file appears complete or not at all."""
    path = Path(path)
    write_raw(path, mesh.positions, mesh.face_offsets, mesh.face_vertices)


def read_raw(path: Path) -> RawMesh:
    """Reads positions (V, 3) float64 and CSR faces without validating them."""
    _check_file(path)
    suffix = path.suffix.lower()
    if suffix == ".off":
        return _read_off(path)
    if suffix == ".ply":
        return _read_ply(path)
    if suffix in (".gltf", ".glb"):
        poses, offsets, indices = _read_gltf(path)
        return poses[0], offsets, indices
    if suffix == ".stl":
        positions, offsets, indices = _read_stl(path)
        keep, inverse = _weld_map(positions, 0.0)
        return positions[keep], offsets, inverse[indices]
    return _read_meshio(path)


def _check_file(path: Path) -> None:
    """Refuses what is not a non-empty regular file of a format read here, before any
    library opens it (a folder, a device or a pipe would fail late, or wait forever)."""
    try:
        status = path.stat()
    except FileNotFoundError:
        raise MeshFormatError(f"{path}: no such file") from None
    except OSError as error:
        raise MeshFormatError(f"{path}: cannot read the file: {error.strerror}") from None
    if stat.S_ISDIR(status.st_mode):
        raise MeshFormatError(f"{path}: is a directory, not a mesh file")
    suffix = path.suffix.lower()
    if suffix not in READ_FORMATS:
        raise MeshFormatError(
            f"{path}: unknown file type '{suffix}': intrimorph reads {', '.join(READ_FORMATS)}"
        )
    if not stat.S_ISREG(status.st_mode):
        raise MeshFormatError(f"{path}: not a regular file")
    if status.st_size == 0:
        raise MeshFormatError(f"{path}: the file is empty")


def write_raw(path: Path, positions: FloatArray, offsets: IndexArray, indices: IndexArray) -> None:
    """Writes CSR faces in the format of ``path``'s suffix, atomically."""
    suffix = path.suffix.lower()
    if suffix not in WRITE_FORMATS:
        raise MeshFormatError(
            f"{path}: cannot write '{suffix}': intrimorph writes {', '.join(WRITE_FORMATS)}"
        )
    with atomic_file(path) as temporary:
        if suffix == ".off":
            _write_off(temporary, positions, offsets, indices)
        elif suffix == ".ply":
            _write_ply(temporary, positions, offsets, indices)
        else:
            _write_obj(temporary, positions, offsets, indices)


# ---- validation around reading -------------------------------------------------------


def _validated(
    path: Path,
    positions: FloatArray,
    offsets: IndexArray,
    indices: IndexArray,
    weld: bool,
    weld_tolerance: float,
) -> Mesh:
    if weld:
        keep, inverse = _weld_map(positions, weld_tolerance)
        positions, indices = positions[keep], inverse[indices]
    return _build(path, positions, offsets, indices, welded=weld, label=str(path))


def _build(
    path: Path,
    positions: FloatArray,
    offsets: IndexArray,
    indices: IndexArray,
    *,
    welded: bool,
    label: str,
) -> Mesh:
    try:
        with warnings.catch_warnings():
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


def _weld_map(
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


# ---- meshio (OBJ) ---------------------------------------------------------------------


def _read_meshio(path: Path) -> RawMesh:
    import meshio

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = meshio.read(_obj_geometry(path), file_format="obj")
    except MeshFormatError:
        raise
    except Exception as error:  # meshio raises many kinds; all mean "cannot read"
        raise MeshFormatError(f"{path}: cannot read the file: {_reason(error)}") from None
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


def _reason(error: BaseException) -> str:
    """An exception's message on one line, for a library's error that is not ours."""
    reason = " ".join(str(error).split()) or type(error).__name__
    return reason if len(reason) <= 200 else reason[:200] + "…"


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
    for number, line in enumerate(_read_text(path).splitlines(), start=1):
        tokens = line.split()
        if not tokens or tokens[0] in ("vt", "vn", "vp"):
            continue
        if tokens[0] == "v":
            if len(tokens) < 4:
                raise MeshFormatError(
                    f"{path}:{number}: a vertex needs x, y and z: {_quoted(line)}"
                )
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
            f"{path}:{number}: face index {_quoted(str(index))} is past the last vertex "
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
            f"{path}:{number}: face entry {_quoted(token)} does not start with a whole number"
        ) from None
    if index == 0:
        raise MeshFormatError(
            f"{path}:{number}: face index 0: OBJ indices count from 1 (or back from -1)"
        )
    if index < 0:
        index += vertex_count + 1
        if index < 1:
            raise MeshFormatError(
                f"{path}:{number}: face index {_quoted(text)} reaches before the first vertex "
                f"(only {vertex_count} vertices precede this line)"
            )
    return index


def _read_text(path: Path) -> str:
    try:
        return path.read_bytes().decode("utf-8", errors="replace")
    except OSError as error:
        raise MeshFormatError(f"{path}: cannot read the file: {error.strerror}") from None


def _write_obj(path: Path, positions: FloatArray, offsets: IndexArray, indices: IndexArray) -> None:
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


# ---- STL ---------------------------------------------------------------------------------


def _read_stl(path: Path) -> RawMesh:
    """ASCII or binary STL through trimesh's reader (meshio's refused the ASCII files
    trimesh writes, 'solid' with an empty name): three corners per triangle, unjoined."""
    from trimesh.exchange.stl import load_stl

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with path.open("rb") as stream:
                loaded = load_stl(stream)
    except OSError as error:
        raise MeshFormatError(f"{path}: cannot read the file: {error.strerror}") from None
    except Exception as error:  # trimesh's number parsing raises several kinds
        raise MeshFormatError(f"{path}: cannot read the STL file: {_reason(error)}") from None
    if "vertices" not in loaded or "faces" not in loaded:
        raise MeshFormatError(
            f"{path}: cannot read the STL file: neither ASCII STL nor binary STL of the "
            "length its triangle count announces"
        )
    positions = np.ascontiguousarray(loaded["vertices"], dtype=np.float64).reshape(-1, 3)
    triangles = np.asarray(loaded["faces"], dtype=np.int64).reshape(-1)
    if len(triangles) == 0:
        raise MeshFormatError(f"{path}: the file has no faces")
    offsets = np.arange(len(triangles) // 3 + 1, dtype=np.int64) * 3
    return positions, offsets, triangles


# ---- PLY ---------------------------------------------------------------------------------

#: The names of a face's vertex list in PLY files in the wild.
_PLY_FACE_LISTS = ("vertex_indices", "vertex_index")


def _read_ply(path: Path) -> RawMesh:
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
        raise MeshFormatError(f"{path}: cannot read the PLY file: {_reason(error)}") from None
    except Exception as error:  # plyfile's header and number parsing raise several kinds
        raise MeshFormatError(f"{path}: cannot read the PLY file: {_reason(error)}") from None


def _write_ply(path: Path, positions: FloatArray, offsets: IndexArray, indices: IndexArray) -> None:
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


# ---- OFF ---------------------------------------------------------------------------------


def _read_off(path: Path) -> RawMesh:
    """OFF as found in public collections: with or without the ``OFF`` keyword (also
    ``COFF``/``NOFF``/``CNOFF``, whose extra vertex columns are ignored), ``#`` comments,
    colours after face indices, and trailing sections after the faces."""
    text = _read_text(path)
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
            raise MeshFormatError(f"{path}: unsupported OFF variant {_quoted(first[0])}")
        if rest:
            lines.insert(0, " ".join(rest))
    if not lines:
        raise MeshFormatError(f"{path}: the OFF header has no counts")
    try:
        counts = [int(x) for x in lines[0].split()[:3]]
        vertex_count, face_count = counts[0], counts[1]
    except (ValueError, IndexError):
        raise MeshFormatError(
            f"{path}: expected 'vertex_count face_count edge_count', found {_quoted(lines[0])}"
        ) from None
    if vertex_count < 0 or face_count < 0:
        raise MeshFormatError(f"{path}: negative counts in {_quoted(lines[0])}")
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
        raise MeshFormatError(f"{path}: a vertex line is not numeric: {_reason(error)}") from None
    offsets = np.zeros(face_count + 1, dtype=np.int64)
    faces: list[int] = []
    for f, line in enumerate(body[vertex_count : vertex_count + face_count]):
        tokens = line.split()
        try:
            size = int(tokens[0])
            ring = [int(x) for x in tokens[1 : 1 + max(size, 0)]]
        except ValueError:
            raise MeshFormatError(
                f"{path}: face {f} is not a list of integers: {_quoted(line)}"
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
                f"{path}: face {f} lists vertex {_quoted(str(wrong))}, but the vertices are "
                f"numbered 0 to {vertex_count - 1}"
            )
        faces.extend(ring)
        offsets[f + 1] = len(faces)
    return positions.reshape(-1, 3), offsets, np.array(faces, dtype=np.int64)


def _quoted(text: str) -> str:
    """A piece of a file quoted in a message, shortened: a message stays one short line."""
    return repr(text if len(text) <= 60 else text[:60] + "…")


def _shown(value: Any) -> str:
    """A value of a parsed file shown in a message, shortened likewise."""
    text = repr(value)
    return text if len(text) <= 60 else text[:60] + "…"


def _write_off(path: Path, positions: FloatArray, offsets: IndexArray, indices: IndexArray) -> None:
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


# ---- glTF ----------------------------------------------------------------------------------

_COMPONENT_TYPES = {
    5120: np.int8,
    5121: np.uint8,
    5122: np.int16,
    5123: np.uint16,
    5125: np.uint32,
    5126: np.float32,
}
_INDEX_COMPONENT_TYPES = (5121, 5123, 5125)
_TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_TRIANGLES = 4
_PRIMITIVE_MODES = range(7)  # points, lines, line loop, line strip, triangles, strip, fan


def gltf_resource(gltf: Path, uri: str, element: str) -> Path:
    """The file a glTF ``uri`` (of a buffer or an image; not a ``data:`` URI) names,
    beside the glTF file: refused with a :class:`MeshFormatError` naming ``element`` and
    the uri when it is a URL or an absolute path, contains ``..``, or resolves (through
    symbolic links) outside the glTF file's folder — a file may only bring along what
    lies next to it."""
    from urllib.parse import unquote, urlsplit

    refusal = f"{gltf}: {element}.uri {_quoted(uri)}"
    if urlsplit(uri).scheme:
        raise MeshFormatError(
            f"{refusal} is a URL or a drive path: intrimorph reads only files beside the glTF file"
        )
    name = unquote(uri).replace("\\", "/")
    relative = PurePosixPath(name)
    if not name or "\0" in name or relative.is_absolute():
        raise MeshFormatError(
            f"{refusal} is not a relative file name: intrimorph reads only files beside the "
            "glTF file"
        )
    if ".." in relative.parts:
        raise MeshFormatError(f"{refusal} contains '..': it may not leave the glTF file's folder")
    folder = gltf.parent
    file = folder.joinpath(*relative.parts)
    try:
        inside = file.resolve().is_relative_to(folder.resolve())
    except (OSError, RuntimeError):  # a loop of symbolic links
        inside = False
    if not inside:
        raise MeshFormatError(f"{refusal} resolves outside the glTF file's folder")
    return file


def _data_uri(gltf: Path, uri: str, element: str) -> bytes:
    """The bytes of a ``data:`` URI, decoded strictly: base64 with no stray character, or
    percent-encoding."""
    from urllib.parse import unquote_to_bytes

    header, comma, payload = uri.partition(",")
    if not comma:
        raise MeshFormatError(f"{gltf}: {element}.uri is a data URI without ','")
    if header.endswith(";base64"):
        try:
            return base64.b64decode(payload, validate=True)
        except binascii.Error as error:
            raise MeshFormatError(
                f"{gltf}: {element}.uri is a data URI whose base64 is malformed ({error})"
            ) from None
    return unquote_to_bytes(payload)


class _GltfDocument:
    """A parsed glTF file with every index, count, offset and size checked as it is
    used: a malformed file gives a MeshFormatError naming the element (``accessors[7]``)."""

    def __init__(self, gltf: Any, path: Path) -> None:
        self.gltf, self.path = gltf, path
        self.buffers: dict[int, bytes] = {}

    def fail(self, message: str) -> MeshFormatError:
        return MeshFormatError(f"{self.path}: {message}")

    def array(self, name: str) -> list[Any]:
        value = getattr(self.gltf, name, None)
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(f"'{name}' is not a list")
        return value

    def whole(self, value: Any, element: str) -> int:
        """A count, offset or length: a whole number ≥ 0."""
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise self.fail(f"{element} is {_shown(value)}, not a whole number ≥ 0")
        return value

    def item(self, name: str, index: Any, element: str) -> tuple[int, Any]:
        """The entry ``name[index]`` that ``element`` refers to."""
        items = self.array(name)
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(items):
            raise self.fail(
                f"{element} refers to {name}[{_shown(index)}], but the file has {len(items)} {name}"
            )
        return index, items[index]

    def buffer(self, index: int) -> bytes:
        if index not in self.buffers:
            self.buffers[index] = self._buffer_bytes(index)
        return self.buffers[index]

    def _buffer_bytes(self, index: int) -> bytes:
        element = f"buffers[{index}]"
        buffer = self.array("buffers")[index]
        uri = getattr(buffer, "uri", None)
        if uri is None:
            blob = self.gltf.binary_blob()
            if index != 0 or blob is None:
                raise self.fail(f"{element} has no uri and the file no binary chunk")
            data = bytes(blob)
        elif not isinstance(uri, str):
            raise self.fail(f"{element}.uri is not a string")
        elif uri.startswith("data:"):
            data = _data_uri(self.path, uri, element)
        else:
            file = gltf_resource(self.path, uri, element)
            try:
                if not file.is_file():
                    raise self.fail(f"{element} refers to missing file {_quoted(uri)}")
                data = file.read_bytes()
            except OSError as error:
                raise self.fail(
                    f"{element}: cannot read {_quoted(uri)}: {error.strerror}"
                ) from None
        length = getattr(buffer, "byteLength", None)
        if length is None:
            return data
        length = self.whole(length, f"{element}.byteLength")
        if len(data) < length:
            raise self.fail(
                f"{element} holds {len(data)} bytes but its byteLength is {length} (truncated?)"
            )
        return data[:length]

    def accessor(
        self, index: Any, element: str, *, kind: str | None = None, count: int | None = None
    ) -> npt.NDArray[np.float64]:
        """The values of the accessor ``element`` refers to, (count, width) float64; of
        type ``kind`` and ``count`` elements when given."""
        index, accessor = self.item("accessors", index, element)
        where = f"accessors[{index}]"
        if getattr(accessor, "sparse", None) is not None:
            raise self.fail(f"{where} is sparse, which is not supported")
        component = getattr(accessor, "componentType", None)
        if isinstance(component, bool) or component not in _COMPONENT_TYPES:
            raise self.fail(
                f"{where}.componentType {_shown(component)} is not one of "
                f"{', '.join(map(str, _COMPONENT_TYPES))}"
            )
        shape = getattr(accessor, "type", None)
        if not isinstance(shape, str) or shape not in _TYPE_SIZES:
            raise self.fail(f"{where}.type {_shown(shape)} is not one of {', '.join(_TYPE_SIZES)}")
        if kind is not None and shape != kind:
            raise self.fail(f"{where} is {shape}, but {element} must be {kind}")
        length = self.whole(getattr(accessor, "count", None), f"{where}.count")
        if count is not None and length != count:
            raise self.fail(f"{where} has {length} elements, but {element} needs {count}")
        width = _TYPE_SIZES[shape]
        view_index = getattr(accessor, "bufferView", None)
        if view_index is None:
            if count is None:
                raise self.fail(f"{where} has no bufferView (no data)")
            return np.zeros((length, width))  # all zeros, as glTF defines it
        view_index, view = self.item("bufferViews", view_index, f"{where}.bufferView")
        view_where = f"bufferViews[{view_index}]"
        buffer_index, _ = self.item(
            "buffers", getattr(view, "buffer", None), f"{view_where}.buffer"
        )
        data = self.buffer(buffer_index)
        view_offset = self.whole(getattr(view, "byteOffset", None) or 0, f"{view_where}.byteOffset")
        view_length = self.whole(getattr(view, "byteLength", None), f"{view_where}.byteLength")
        if view_offset + view_length > len(data):
            raise self.fail(
                f"{view_where} (bytes {view_offset} to {view_offset + view_length}) reaches past "
                f"the end of buffers[{buffer_index}] ({len(data)} bytes)"
            )
        dtype = np.dtype(_COMPONENT_TYPES[component]).newbyteorder("<")
        size = dtype.itemsize * width
        stride = getattr(view, "byteStride", None)
        stride = size if stride is None else self.whole(stride, f"{view_where}.byteStride")
        if stride < size:
            raise self.fail(
                f"{view_where}.byteStride {stride} is smaller than an element of {where} "
                f"({size} bytes)"
            )
        offset = self.whole(getattr(accessor, "byteOffset", None) or 0, f"{where}.byteOffset")
        end = offset + stride * (length - 1) + size if length else offset
        if end > view_length:
            raise self.fail(
                f"{where} ({length} × {shape} from byte {offset}) reaches past the end of "
                f"{view_where} ({view_length} bytes; truncated file?)"
            )
        raw = np.ndarray(
            (length, width),
            dtype=dtype,
            buffer=data,
            offset=view_offset + offset,
            strides=(stride, dtype.itemsize),
        )
        values: npt.NDArray[np.float64] = raw.astype(np.float64)
        return values

    def triangles(self, primitive: Any, element: str, vertex_count: int) -> IndexArray:
        indices = getattr(primitive, "indices", None)
        if indices is None:
            triangles = np.arange(vertex_count, dtype=np.int64)
        else:
            _, accessor = self.item("accessors", indices, f"{element}.indices")
            component = getattr(accessor, "componentType", None)
            if component not in _INDEX_COMPONENT_TYPES or isinstance(component, bool):
                raise self.fail(
                    f"accessors[{indices}] ({element}.indices) must hold unsigned integers "
                    f"(componentType {', '.join(map(str, _INDEX_COMPONENT_TYPES))})"
                )
            values = self.accessor(indices, f"{element}.indices", kind="SCALAR")
            triangles = values.astype(np.int64).reshape(-1)
            if len(triangles) and int(triangles.max()) >= vertex_count:
                raise self.fail(
                    f"accessors[{indices}] ({element}.indices) holds vertex "
                    f"{int(triangles.max())}, but the primitive has {vertex_count} vertices"
                )
        if len(triangles) % 3:
            raise self.fail(f"{element}: the triangle index list is not a multiple of 3")
        return triangles

    def matrix(self, node: Any, element: str) -> npt.NDArray[np.float64]:
        """The node's local transform: its matrix (16 numbers, column-major) or its
        translation (3), rotation (a quaternion, 4) and scale (3)."""
        given = getattr(node, "matrix", None)
        if given is not None:
            matrix: npt.NDArray[np.float64] = self.numbers(given, 16, f"{element}.matrix")
            transposed: npt.NDArray[np.float64] = matrix.reshape(4, 4).T  # column-major
            return transposed
        t = self.numbers(
            getattr(node, "translation", None) or [0.0, 0.0, 0.0], 3, f"{element}.translation"
        )
        x, y, z, w = self.numbers(
            getattr(node, "rotation", None) or [0.0, 0.0, 0.0, 1.0], 4, f"{element}.rotation"
        )
        s = self.numbers(getattr(node, "scale", None) or [1.0, 1.0, 1.0], 3, f"{element}.scale")
        rotation = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        m = np.eye(4)
        m[:3, :3] = rotation * s
        m[:3, 3] = t
        return m

    def numbers(self, value: Any, count: int, element: str) -> npt.NDArray[np.float64]:
        if (
            not isinstance(value, list)
            or len(value) != count
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        ):
            raise self.fail(f"{element} must be a list of {count} numbers")
        numbers = np.array(value, dtype=np.float64)
        if not np.isfinite(numbers).all():
            raise self.fail(f"{element} holds a number that is not finite")
        return numbers

    def roots(self) -> list[tuple[int, str]]:
        """The root nodes of the default scene, each with the element naming it."""
        nodes = self.array("nodes")
        if not self.array("scenes"):
            # No scene: every node that is no other node's child is a root.
            children = {
                child
                for node in nodes
                for child in (getattr(node, "children", None) or [])
                if isinstance(child, int)
            }
            return [(k, f"nodes[{k}]") for k in range(len(nodes)) if k not in children]
        scene = getattr(self.gltf, "scene", None)
        scene_index, chosen = self.item("scenes", 0 if scene is None else scene, "scene")
        listed = getattr(chosen, "nodes", None) or []
        if not isinstance(listed, list):
            raise self.fail(f"scenes[{scene_index}].nodes is not a list")
        element = f"scenes[{scene_index}].nodes"
        return [(self.item("nodes", n, element)[0], element) for n in listed]


def _read_gltf(path: Path) -> tuple[list[FloatArray], IndexArray, IndexArray]:
    """All triangle primitives of the default scene, in world coordinates, as one
    mesh; poses = base shape, then base + each morph target."""
    import pygltflib

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gltf = pygltflib.GLTF2().load(str(path))
    except OSError as error:
        raise MeshFormatError(f"{path}: cannot read the file: {error.strerror}") from None
    except Exception as error:  # pygltflib and its JSON decoding raise many kinds
        raise MeshFormatError(f"{path}: cannot read the glTF file: {_reason(error)}") from None
    if gltf is None:
        raise MeshFormatError(f"{path}: cannot read the glTF file (no JSON chunk)")
    document = _GltfDocument(gltf, path)
    for index, image in enumerate(document.array("images")):
        uri = getattr(image, "uri", None)
        if isinstance(uri, str) and not uri.startswith("data:"):
            gltf_resource(path, uri, f"images[{index}]")
    pieces: list[tuple[list[FloatArray], IndexArray]] = []
    vertex_base = 0
    target_count = 0
    # Depth first, children in order, without recursion (a chain of thousands of nodes
    # is valid glTF); glTF nodes form trees, so a node met twice is a cycle or a second
    # parent, refused (it would also repeat its meshes).
    stack = [(index, element, np.eye(4)) for index, element in reversed(document.roots())]
    visited: set[int] = set()
    while stack:
        node_index, reached_from, parent = stack.pop()
        where = f"nodes[{node_index}]"
        if node_index in visited:
            raise document.fail(
                f"{where} (from {reached_from}) is reached twice: the nodes form a cycle or a "
                "node has two parents, but glTF nodes must form trees"
            )
        visited.add(node_index)
        node = document.array("nodes")[node_index]
        world = parent @ document.matrix(node, where)
        mesh_index = getattr(node, "mesh", None)
        if mesh_index is not None:
            mesh_index, mesh = document.item("meshes", mesh_index, f"{where}.mesh")
            primitives = getattr(mesh, "primitives", None) or []
            if not isinstance(primitives, list):
                raise document.fail(f"meshes[{mesh_index}].primitives is not a list")
            for p, primitive in enumerate(primitives):
                element = f"meshes[{mesh_index}].primitives[{p}]"
                mode = getattr(primitive, "mode", None)
                if mode is not None and (isinstance(mode, bool) or mode not in _PRIMITIVE_MODES):
                    raise document.fail(f"{element}.mode {_shown(mode)} is not 0 to 6")
                if mode not in (None, _TRIANGLES):
                    continue  # points, lines and strips are not surfaces we read
                attributes = getattr(primitive, "attributes", None)
                position = getattr(attributes, "POSITION", None)
                if position is None:
                    raise document.fail(f"{element} has no POSITION attribute")
                base = document.accessor(position, f"{element}.attributes.POSITION", kind="VEC3")
                count = len(base)
                triangles = document.triangles(primitive, element, count)
                shapes = [base]
                targets = getattr(primitive, "targets", None) or []
                if not isinstance(targets, list):
                    raise document.fail(f"{element}.targets is not a list")
                for k, target in enumerate(targets):
                    delta = (
                        target.get("POSITION")
                        if isinstance(target, dict)
                        else getattr(target, "POSITION", None)
                    )
                    if delta is None:
                        shapes.append(base.copy())
                        continue
                    shapes.append(
                        base
                        + document.accessor(
                            delta, f"{element}.targets[{k}].POSITION", kind="VEC3", count=count
                        )
                    )
                target_count = max(target_count, len(shapes) - 1)
                homogeneous = [np.c_[s, np.ones(count)] @ world.T for s in shapes]
                pieces.append(([h[:, :3] for h in homogeneous], triangles + vertex_base))
                vertex_base += count
        children = getattr(node, "children", None) or []
        if not isinstance(children, list):
            raise document.fail(f"{where}.children is not a list")
        element = f"{where}.children"
        for child in reversed(children):
            stack.append((document.item("nodes", child, element)[0], element, world))
    if not pieces:
        raise MeshFormatError(f"{path}: the glTF scene has no triangle meshes")
    poses = []
    for k in range(target_count + 1):
        # A primitive without morph targets keeps its base shape in every pose.
        pose = [shapes[k] if k < len(shapes) else shapes[0] for shapes, _ in pieces]
        poses.append(np.ascontiguousarray(np.concatenate(pose)))
    indices = np.concatenate([triangles for _, triangles in pieces])
    offsets = np.arange(len(indices) // 3 + 1, dtype=np.int64) * 3
    return poses, offsets, indices
