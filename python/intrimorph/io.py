"""Reading and writing mesh files.

Formats are read through maintained libraries where one covers them: OBJ, PLY
(ASCII and binary) and STL through meshio, glTF/GLB through pygltflib. meshio's
OFF reader takes triangles only and no comments, and no maintained reader keeps
OFF polygons, so OFF (a plain token stream) is read and written here.

Every failure raises :class:`~intrimorph.errors.MeshFormatError` (the file cannot be
read) or a subclass of :class:`~intrimorph.errors.InvalidMeshError` (it reads, but is
not a valid closed genus-zero mesh), with the file name in the message.

Welding (merging vertices at the same position) is explicit: ``weld=True``. Files
split at seams (per-vertex UVs or normals, as glTF requires) need it; the error for
such an open file says so. STL stores no connectivity at all (every triangle has
its own three corners), so STL corners at identical coordinates are always joined:
that is the format's definition of an edge, not a heuristic.
"""

from __future__ import annotations

import base64
import functools
import io
import os
import tempfile
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

import numpy as np
import numpy.typing as npt

from .errors import InvalidMeshError, MeshFormatError, NonManifoldVertexError
from .mesh import FloatArray, IndexArray, Mesh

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
    if not pose.isdigit():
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
    suffix = path.suffix.lower()
    if suffix not in READ_FORMATS:
        raise MeshFormatError(
            f"{path}: unknown file type '{suffix}': intrimorph reads {', '.join(READ_FORMATS)}"
        )
    if not path.is_file():
        raise MeshFormatError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise MeshFormatError(f"{path}: the file is empty")
    if suffix == ".off":
        return _read_off(path)
    if suffix in (".gltf", ".glb"):
        poses, offsets, indices = _read_gltf(path)
        return poses[0], offsets, indices
    positions, offsets, indices = _read_meshio(path)
    if suffix == ".stl":
        keep, inverse = _weld_map(positions, 0.0)
        positions, indices = positions[keep], inverse[indices]
    return positions, offsets, indices


def write_raw(path: Path, positions: FloatArray, offsets: IndexArray, indices: IndexArray) -> None:
    """Writes CSR faces in the format of ``path``'s suffix, atomically."""
    suffix = path.suffix.lower()
    if suffix not in WRITE_FORMATS:
        raise MeshFormatError(
            f"{path}: cannot write '{suffix}': intrimorph writes {', '.join(WRITE_FORMATS)}"
        )
    with atomic_path(path) as temporary:
        if suffix == ".off":
            _write_off(temporary, positions, offsets, indices)
        else:
            _write_meshio(temporary, suffix, positions, offsets, indices)


def give_default_mode(path: Path) -> None:
    """mkstemp and mkdtemp make private files (0600) and folders (0700); an output gets
    the mode any new file or folder would (the umask's)."""
    os.chmod(path, (0o777 if path.is_dir() else 0o666) & ~_umask())


@functools.cache
def _umask() -> int:
    # Reading the umask means setting it: done once, not around every output.
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yields a temporary path next to ``path``; renames it to ``path`` on success and
    removes it on failure, so that no partial file is ever left under ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=path.suffix, dir=path.parent)
    os.close(handle)
    temporary = Path(name)
    give_default_mode(temporary)
    try:
        yield temporary
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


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


# ---- meshio (OBJ, PLY, STL) ------------------------------------------------------------


def _read_meshio(path: Path) -> RawMesh:
    import meshio

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if path.suffix.lower() == ".obj":
                mesh = meshio.read(_obj_geometry(path), file_format="obj")
            else:
                mesh = meshio.read(path)
    except Exception as error:  # meshio raises many kinds; all mean "cannot read"
        reason = str(error).strip() or type(error).__name__
        raise MeshFormatError(f"{path}: cannot read the file: {reason}") from None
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


def _obj_geometry(path: Path) -> io.StringIO:
    """The OBJ text without texture coordinates, normals and parameter-space vertices.

    meshio attaches ``vt``/``vn`` to vertices and refuses files where their counts differ
    (as in most textured meshes, e.g. Keenan Crane's spot). Intrimorph morphs shape only,
    so those lines are dropped; face entries ``v/vt/vn`` keep their vertex index.
    """
    kept = []
    with path.open(encoding="utf-8", errors="replace") as handle:
        for line in handle:
            if not line.startswith(("vt", "vn", "vp")):
                kept.append(line)
    return io.StringIO("".join(kept))


def _write_meshio(
    path: Path, suffix: str, positions: FloatArray, offsets: IndexArray, indices: IndexArray
) -> None:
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
        if suffix == ".ply":
            meshio.write(path, mesh, file_format="ply", binary=True)
        else:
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


# ---- OFF ---------------------------------------------------------------------------------


def _read_off(path: Path) -> RawMesh:
    """OFF as found in public collections: with or without the ``OFF`` keyword (also
    ``COFF``/``NOFF``/``CNOFF``, whose extra vertex columns are ignored), ``#`` comments,
    colours after face indices, and trailing sections after the faces."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as error:
        raise MeshFormatError(f"{path}: cannot read the file: {error.strerror}") from None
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
            raise MeshFormatError(f"{path}: unsupported OFF variant '{first[0]}'")
        if rest:
            lines.insert(0, " ".join(rest))
    if not lines:
        raise MeshFormatError(f"{path}: the OFF header has no counts")
    try:
        counts = [int(x) for x in lines[0].split()[:3]]
        vertex_count, face_count = counts[0], counts[1]
    except (ValueError, IndexError):
        raise MeshFormatError(
            f"{path}: expected 'vertex_count face_count edge_count', found '{lines[0]}'"
        ) from None
    if vertex_count < 0 or face_count < 0:
        raise MeshFormatError(f"{path}: negative counts in '{lines[0]}'")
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
        raise MeshFormatError(f"{path}: a vertex line is not numeric: {error}") from None
    offsets = np.zeros(face_count + 1, dtype=np.int64)
    faces: list[int] = []
    for f, line in enumerate(body[vertex_count : vertex_count + face_count]):
        tokens = line.split()
        try:
            size = int(tokens[0])
            ring = [int(x) for x in tokens[1 : 1 + size]]
        except ValueError:
            raise MeshFormatError(f"{path}: face {f} is not a list of integers: '{line}'") from None
        if len(ring) != size:
            raise MeshFormatError(
                f"{path}: face {f} announces {size} vertices but lists {len(ring)}"
            )
        faces.extend(ring)
        offsets[f + 1] = len(faces)
    return positions.reshape(-1, 3), offsets, np.array(faces, dtype=np.int64)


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
_TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def _read_gltf(path: Path) -> tuple[list[FloatArray], IndexArray, IndexArray]:
    """All triangle primitives of the default scene, in world coordinates, as one
    mesh; poses = base shape, then base + each morph target."""
    import pygltflib

    try:
        gltf = pygltflib.GLTF2().load(str(path))
    except Exception as error:
        reason = str(error).strip() or type(error).__name__
        raise MeshFormatError(f"{path}: cannot read the glTF file: {reason}") from None
    if gltf is None:
        raise MeshFormatError(f"{path}: cannot read the glTF file")
    buffers = [_gltf_buffer(gltf, path, i) for i in range(len(gltf.buffers))]

    def accessor(index: int) -> npt.NDArray[np.float64]:
        acc = gltf.accessors[index]
        if acc.sparse is not None:
            raise MeshFormatError(f"{path}: accessor {index} is sparse, which is not supported")
        if acc.bufferView is None:
            return np.zeros((acc.count, _TYPE_SIZES[acc.type]))
        view = gltf.bufferViews[acc.bufferView]
        dtype = np.dtype(_COMPONENT_TYPES[acc.componentType]).newbyteorder("<")
        width = _TYPE_SIZES[acc.type]
        stride = view.byteStride or dtype.itemsize * width
        start = (view.byteOffset or 0) + (acc.byteOffset or 0)
        data = buffers[view.buffer]
        needed = start + stride * (acc.count - 1) + dtype.itemsize * width if acc.count else start
        if needed > len(data):
            raise MeshFormatError(
                f"{path}: accessor {index} reaches past the end of buffer {view.buffer} "
                "(truncated file)"
            )
        raw = np.ndarray(
            (acc.count, width),
            dtype=dtype,
            buffer=data,
            offset=start,
            strides=(stride, dtype.itemsize),
        )
        values: npt.NDArray[np.float64] = raw.astype(np.float64)
        return values

    scene_index = gltf.scene if gltf.scene is not None else 0
    if not gltf.scenes:
        roots = list(range(len(gltf.nodes)))
    else:
        roots = list(gltf.scenes[scene_index].nodes or [])
    pieces: list[tuple[list[FloatArray], IndexArray]] = []
    vertex_base = 0
    target_count = 0

    def visit(node_index: int, parent: npt.NDArray[np.float64]) -> None:
        nonlocal vertex_base, target_count
        node = gltf.nodes[node_index]
        world = parent @ _node_matrix(node)
        if node.mesh is not None:
            for primitive in gltf.meshes[node.mesh].primitives:
                if primitive.mode not in (None, 4):
                    continue  # points, lines and strips are not surfaces we read
                base = accessor(primitive.attributes.POSITION)
                count = len(base)
                if primitive.indices is not None:
                    tri = accessor(primitive.indices).astype(np.int64).reshape(-1)
                else:
                    tri = np.arange(count, dtype=np.int64)
                if len(tri) % 3:
                    raise MeshFormatError(f"{path}: a triangle index list is not a multiple of 3")
                shapes = [base]
                for target in primitive.targets or []:
                    delta = target.get("POSITION") if isinstance(target, dict) else None
                    shapes.append(base + accessor(delta) if delta is not None else base.copy())
                target_count = max(target_count, len(shapes) - 1)
                homogeneous = [np.c_[s, np.ones(count)] @ world.T for s in shapes]
                pieces.append(([h[:, :3] for h in homogeneous], tri + vertex_base))
                vertex_base += count
        for child in node.children or []:
            visit(child, world)

    for root in roots:
        visit(root, np.eye(4))
    if not pieces:
        raise MeshFormatError(f"{path}: the glTF scene has no triangle meshes")
    poses = []
    for k in range(target_count + 1):
        # A primitive without morph targets keeps its base shape in every pose.
        pose = [shapes[k] if k < len(shapes) else shapes[0] for shapes, _ in pieces]
        poses.append(np.ascontiguousarray(np.concatenate(pose)))
    indices = np.concatenate([tri for _, tri in pieces])
    offsets = np.arange(len(indices) // 3 + 1, dtype=np.int64) * 3
    return poses, offsets, indices


def _gltf_buffer(gltf: object, path: Path, index: int) -> bytes:
    buffer = gltf.buffers[index]  # type: ignore[attr-defined]
    uri = buffer.uri
    if uri is None:
        blob = gltf.binary_blob()  # type: ignore[attr-defined]
        if blob is None:
            raise MeshFormatError(f"{path}: buffer {index} has no data")
        return bytes(blob)
    if uri.startswith("data:"):
        try:
            return base64.b64decode(uri.split(",", 1)[1])
        except (ValueError, IndexError):
            raise MeshFormatError(f"{path}: buffer {index} has a malformed data URI") from None
    file = path.parent / str(uri)
    if not file.is_file():
        raise MeshFormatError(f"{path}: buffer {index} refers to missing file '{uri}'")
    return file.read_bytes()


def _node_matrix(node: object) -> npt.NDArray[np.float64]:
    matrix = getattr(node, "matrix", None)
    if matrix:
        given: npt.NDArray[np.float64] = np.array(matrix, dtype=np.float64).reshape(4, 4).T
        return given  # glTF matrices are column-major
    t = np.array(getattr(node, "translation", None) or [0.0, 0.0, 0.0])
    x, y, z, w = getattr(node, "rotation", None) or [0.0, 0.0, 0.0, 1.0]
    s = np.array(getattr(node, "scale", None) or [1.0, 1.0, 1.0])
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
