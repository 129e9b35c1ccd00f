"""``morph.blend``: a morph's frames as one mesh object with animated shape keys."""

from __future__ import annotations

import os
from pathlib import Path

import numpy.typing as npt

from ..mesh import Mesh
from ..outputs import atomic_file
from .scene import FIRST_SCENE_FRAME, add_morph_object, check_frames, require_bpy, set_frame_rate


def write_blend(
    path: str | os.PathLike[str],
    mesh: Mesh,
    frames: npt.ArrayLike,
    *,
    name: str | None = None,
    frames_per_second: float = 10.0,
    up: str = "y",
) -> Path:
    """Writes the (F, V, 3) ``frames`` on ``mesh``'s polygons as a Blender file at ``path``.

    The file holds one scene (frames 1 to F, ``frames_per_second``) with one mesh object
    ``name`` (default ``mesh.name``: name it after A). Its shape keys are the frames — the
    basis is frame 0, key ``frame_kkkk`` frame k — keyed so that scene frame k + 1 shows
    frame k exactly (the depsgraph evaluated there gives ``frame_kkkk.obj``'s positions to
    float32 precision); between two scene frames the two frames blend linearly. The vertex
    positions are the frames' as given; ``up``: the axis of ``frames`` that is up, ``"y"``
    (the default, as in OBJ and glTF: the object is turned by 90° about X so that it stands
    upright in Blender) or ``"z"``. F may be any number of keys (a sequence of poses, too).

    Written atomically (a temporary name, then renamed), and without touching the current
    Blender session's own data, so it may be called inside Blender too. Returns the path.
    Needs ``bpy``: :class:`BlenderNotAvailableError` without it; :class:`ValueError` for
    frames of the wrong shape or with non-finite coordinates, an unknown ``up`` or a rate
    that is not positive.
    """
    bpy = require_bpy()
    positions = check_frames(mesh, frames)
    destination = Path(path)
    object_name = name or mesh.name
    scene = bpy.data.scenes.new(object_name)
    created = [scene]
    try:
        set_frame_rate(scene, frames_per_second)
        target = add_morph_object(
            bpy, scene.collection, object_name, mesh, positions, start_frame=FIRST_SCENE_FRAME,
            up=up,
        )  # fmt: skip
        created += [target, target.data]
        animation = target.data.shape_keys.animation_data
        if animation is not None:
            created.append(animation.action)
        scene.frame_start = FIRST_SCENE_FRAME
        scene.frame_end = FIRST_SCENE_FRAME + len(positions) - 1
        scene.frame_current = FIRST_SCENE_FRAME
        with atomic_file(destination) as temporary:
            # A partial write takes the scene and everything it uses, nothing of the session.
            bpy.data.libraries.write(str(temporary), {scene}, compress=True)
    finally:
        bpy.data.batch_remove(created)
    return destination
