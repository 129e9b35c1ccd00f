"""The public entry points: a file's format chosen by its suffix, read, validated and
written."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import MeshFormatError
from ..mesh import FloatArray, IndexArray, Mesh
from ..outputs import atomic_file
from .gltf import read_gltf
from .obj import read_obj, write_obj
from .off import read_off, write_off
from .ply import read_ply, write_ply
from .shared import RawMesh
from .stl import read_stl
from .welding import build, validated, weld_map

READ_FORMATS = (".obj", ".off", ".ply", ".stl", ".gltf", ".glb")
WRITE_FORMATS = (".obj", ".off", ".ply")


def load(path: str | os.PathLike[str], *, weld: bool = False, weld_tolerance: float = 0.0) -> Mesh:
    """Reads and validates a mesh file.

    ``weld``: merge vertices at identical positions (within ``weld_tolerance``, an
    absolute distance: coordinates are compared on a grid of that spacing). For a glTF
    file with morph targets this returns the base shape; see :func:`load_poses`.
    """
    path = Path(path)
    positions, offsets, indices = read_raw(path)
    return validated(path, positions, offsets, indices, weld, weld_tolerance)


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
    check_file(path)
    poses, offsets, indices = read_gltf(path)
    keep: npt.NDArray[np.int64] | None = None
    if weld:
        # Weld by the base shape; every pose moves the welded corners together only if
        # the targets agree, which is checked.
        keep, inverse = weld_map(poses[0], weld_tolerance)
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
            base = build(path, points, offsets, indices, welded=weld, label=label)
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
    check_file(path)
    suffix = path.suffix.lower()
    if suffix == ".off":
        return read_off(path)
    if suffix == ".ply":
        return read_ply(path)
    if suffix in (".gltf", ".glb"):
        poses, offsets, indices = read_gltf(path)
        return poses[0], offsets, indices
    if suffix == ".stl":
        positions, offsets, indices = read_stl(path)
        keep, inverse = weld_map(positions, 0.0)
        return positions[keep], offsets, inverse[indices]
    return read_obj(path)


def check_file(path: Path) -> None:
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
    check_write_format(path)
    with atomic_file(path) as temporary:
        write_staged(temporary, positions, offsets, indices, path.suffix)


def check_write_format(path: Path) -> None:
    """Refuses a suffix intrimorph does not write (before anything is computed or written)."""
    if path.suffix.lower() not in WRITE_FORMATS:
        raise MeshFormatError(
            f"{path}: cannot write '{path.suffix.lower()}': intrimorph writes "
            f"{', '.join(WRITE_FORMATS)}"
        )


def write_staged(
    path: Path, positions: FloatArray, offsets: IndexArray, indices: IndexArray, suffix: str
) -> None:
    """Writes CSR faces to ``path`` in the format of ``suffix``, in place: only for a path
    inside a folder being staged (:func:`~intrimorph.outputs.atomic_directory`), which is
    renamed into place whole. A staging folder per file would list the growing folder for
    every file written: 4 000 frames took 25 s."""
    suffix = suffix.lower()
    if suffix == ".off":
        write_off(path, positions, offsets, indices)
    elif suffix == ".ply":
        write_ply(path, positions, offsets, indices)
    else:
        write_obj(path, positions, offsets, indices)
