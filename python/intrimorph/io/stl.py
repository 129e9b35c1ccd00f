"""STL (ASCII or binary) through trimesh."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import MeshFormatError
from .shared import RawMesh, reason_of


def read_stl(path: Path) -> RawMesh:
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
        raise MeshFormatError(f"{path}: cannot read the STL file: {reason_of(error)}") from None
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
