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

One module per format (``obj``, ``ply``, ``stl``, ``off``, ``gltf``), what they share
(``shared``), welding (``welding``) and the entry points that choose by suffix (``files``).
"""

from .files import (
    READ_FORMATS,
    WRITE_FORMATS,
    check_write_format,
    load,
    load_poses,
    load_spec,
    read_raw,
    save,
    write_raw,
    write_staged,
)
from .gltf import gltf_resource
from .shared import RawMesh
from .welding import weld_option_named

__all__ = [
    "READ_FORMATS",
    "WRITE_FORMATS",
    "RawMesh",
    "check_write_format",
    "gltf_resource",
    "load",
    "load_poses",
    "load_spec",
    "read_raw",
    "save",
    "weld_option_named",
    "write_raw",
    "write_staged",
]
