"""What the ``.blend`` writer and the add-on share: importing ``bpy``, building a mesh object
whose animated shape keys play a morph's frames, and reading Blender objects as meshes.

Only functions here touch ``bpy``, and only when called: the package imports without it.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import BlenderNotAvailableError, BlenderObjectError
from ..mesh import FloatArray, Mesh

#: Scene frame that shows a morph's first frame: Blender's timeline starts at 1.
FIRST_SCENE_FRAME = 1

#: The shape key holding frame 0 (Blender's name for a mesh's reference key).
BASIS_KEY = "Basis"


def require_bpy() -> ModuleType:
    """The ``bpy`` module, or :class:`BlenderNotAvailableError` saying how to get it."""
    try:
        import bpy  # type: ignore[import-not-found]
    except ImportError as error:
        raise BlenderNotAvailableError(
            f"writing .blend files needs Blender's Python module bpy ({error}): install it "
            "with pip install 'intrimorph[blender]' (Python 3.11 only), or run inside Blender"
        ) from None
    module: ModuleType = bpy
    return module


def key_name(frame: int) -> str:
    """The shape key of a morph's frame (frame 0 is the basis): named like its OBJ file."""
    return BASIS_KEY if frame == 0 else f"frame_{frame:04d}"


def check_frames(mesh: Mesh, frames: npt.ArrayLike) -> npt.NDArray[np.float32]:
    """``frames`` as (F, V, 3) float32 for ``mesh``'s V vertices, F ≥ 1, all finite."""
    array = np.asarray(frames, dtype=np.float64)
    if array.ndim != 3 or array.shape[1:] != (mesh.vertex_count, 3) or len(array) == 0:
        raise ValueError(
            f"frames must have shape (F, {mesh.vertex_count}, 3) for {mesh.name}'s "
            f"{mesh.vertex_count} vertices, got {array.shape}"
        )
    if not np.isfinite(array).all():
        frame = int(np.argwhere(~np.isfinite(array))[0][0])
        raise ValueError(f"frame {frame} has a non-finite coordinate")
    return array.astype(np.float32)


def new_mesh_data(bpy: ModuleType, name: str, mesh: Mesh, positions: FloatArray) -> Any:
    """A Blender mesh datablock with ``mesh``'s polygons (n-gons kept) at ``positions``."""
    data = bpy.data.meshes.new(name)
    data.vertices.add(mesh.vertex_count)
    data.vertices.foreach_set("co", np.ascontiguousarray(positions, dtype=np.float32).ravel())
    corners = mesh.face_vertices
    data.loops.add(len(corners))
    data.loops.foreach_set("vertex_index", corners.astype(np.int32))
    data.polygons.add(mesh.face_count)
    data.polygons.foreach_set("loop_start", mesh.face_offsets[:-1].astype(np.int32))
    data.update(calc_edges=True)
    return data


def add_morph_object(
    bpy: ModuleType,
    collection: Any,
    name: str,
    mesh: Mesh,
    frames: npt.NDArray[np.float32],
    *,
    start_frame: int = FIRST_SCENE_FRAME,
    up: str = "z",
) -> Any:
    """Links to ``collection`` a new mesh object ``name`` with ``mesh``'s polygons whose
    shape keys are the (F, V, 3) ``frames``: the basis is frame 0, key ``frame_kkkk`` frame
    k, and scene frame ``start_frame + k`` shows frame k exactly (key k at 1, every other
    key at 0). Each key's value is linear between its neighbours' frames, so a subframe
    (motion blur, retiming) blends the two nearest frames; before the start the basis
    shows, after the end the last frame. ``up``: the mesh's up axis, ``"z"`` (Blender's)
    or ``"y"`` (OBJ's; the object is turned by 90° about X, its vertices unchanged).
    Returns the object."""
    if up not in ("y", "z"):
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    data = new_mesh_data(bpy, name, mesh, frames[0])
    target = bpy.data.objects.new(name, data)
    if up == "y":
        target.rotation_euler = (math.pi / 2, 0.0, 0.0)
    collection.objects.link(target)
    target.shape_key_add(name=BASIS_KEY, from_mix=False)
    if len(frames) == 1:
        return target
    for frame in range(1, len(frames)):
        block = target.shape_key_add(name=key_name(frame), from_mix=False)
        block.data.foreach_set("co", frames[frame].ravel())
    keys = data.shape_keys
    keys.animation_data_create()
    action = bpy.data.actions.new(f"{name} morph")
    keys.animation_data.action = action
    last = len(frames) - 1
    for frame in range(1, len(frames)):
        curve = action.fcurve_ensure_for_datablock(keys, f'key_blocks["{key_name(frame)}"].value')
        shown = start_frame + frame
        points = [(shown - 1, 0.0), (shown, 1.0)]
        if frame < last:
            points.append((shown + 1, 0.0))
        curve.keyframe_points.add(len(points))
        for point, (at, value) in zip(curve.keyframe_points, points, strict=True):
            point.co = (at, value)
            point.interpolation = "LINEAR"
        curve.update()
    return target


def set_frame_rate(scene: Any, frames_per_second: float) -> None:
    """Sets the scene's rate to ``frames_per_second`` (Blender keeps an integer rate and a
    divisor: 29.97 is 30 / 1.001)."""
    if not (math.isfinite(frames_per_second) and frames_per_second > 0):
        raise ValueError(f"frames_per_second must be positive, got {frames_per_second}")
    rate = max(1, round(frames_per_second))
    scene.render.fps = rate
    scene.render.fps_base = rate / frames_per_second


def world_positions(local: npt.NDArray[np.float32], matrix_world: Any) -> FloatArray:
    """(V, 3) float64: object-space ``local`` positions under the 4 × 4 ``matrix_world``."""
    matrix = np.array(matrix_world, dtype=np.float64)
    points = np.asarray(local, dtype=np.float64).reshape(-1, 3)
    result: FloatArray = points @ matrix[:3, :3].T + matrix[:3, 3]
    return result


def polygons_of(data: Any) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """A Blender mesh's polygons as (offsets, corner vertices), the CSR the facade takes."""
    count = len(data.polygons)
    starts = np.empty(count, dtype=np.int32)
    data.polygons.foreach_get("loop_start", starts)
    sizes = np.empty(count, dtype=np.int32)
    data.polygons.foreach_get("loop_total", sizes)
    corners = np.empty(len(data.loops), dtype=np.int32)
    data.loops.foreach_get("vertex_index", corners)
    offsets = np.zeros(count + 1, dtype=np.int64)
    np.cumsum(sizes, out=offsets[1:])
    # Loops are normally stored face after face, but the format does not promise it.
    order = np.repeat(starts - offsets[:-1], sizes) + np.arange(offsets[-1])
    return offsets, corners[order].astype(np.int64)


def local_positions(data: Any) -> npt.NDArray[np.float32]:
    """(V, 3) float32 vertex positions of a Blender mesh, in object space."""
    points = np.empty(len(data.vertices) * 3, dtype=np.float32)
    data.vertices.foreach_get("co", points)
    return points.reshape(-1, 3)


def evaluated_mesh(target: Any, depsgraph: Any) -> Mesh:
    """A Blender object as it shows (modifiers and shape keys evaluated) in world space,
    validated: :class:`InvalidMeshError` naming the object when it is not a closed
    genus-zero mesh."""
    if target.type != "MESH":
        raise BlenderObjectError(f"{target.name}: is a {target.type.lower()}, not a mesh")
    evaluated = target.evaluated_get(depsgraph)
    data = evaluated.to_mesh()
    try:
        positions = world_positions(local_positions(data), evaluated.matrix_world)
        faces = polygons_of(data)
    finally:
        evaluated.to_mesh_clear()
    return Mesh.from_faces(positions, faces, name=target.name)


def shape_key_meshes(target: Any, key: str) -> tuple[Mesh, Mesh]:
    """A mesh object's reference shape key (Basis) and its shape key ``key``, in world
    space, on the object's own polygons (modifiers do not apply to single keys)."""
    keys = target.data.shape_keys if target.type == "MESH" else None
    if keys is None or key not in keys.key_blocks:
        known = ", ".join(block.name for block in keys.key_blocks) if keys else "none"
        raise BlenderObjectError(
            f"{target.name}: has no shape key {key!r} (its shape keys: {known})"
        )
    return _block_mesh(target, keys.reference_key), _block_mesh(target, keys.key_blocks[key])


def shape_key_sequence(target: Any) -> list[Mesh]:
    """A mesh object's reference shape key (Basis) and then every other shape key in the
    object's order, in world space: the keys of a keyframe sequence."""
    keys = target.data.shape_keys if target.type == "MESH" else None
    blocks = [] if keys is None else [b for b in keys.key_blocks if b != keys.reference_key]
    if keys is None or not blocks:
        raise BlenderObjectError(
            f"{target.name}: a morph through its shape keys needs a Basis and at least one "
            "other shape key"
        )
    return [_block_mesh(target, keys.reference_key)] + [_block_mesh(target, b) for b in blocks]


def _block_mesh(target: Any, block: Any) -> Mesh:
    """One shape key of a mesh object as a mesh in world space, on the object's polygons."""
    points = np.empty(len(target.data.vertices) * 3, dtype=np.float32)
    block.data.foreach_get("co", points)
    positions = world_positions(points, target.matrix_world)
    return Mesh.from_faces(
        positions, polygons_of(target.data), name=f"{target.name} ({block.name})"
    )
