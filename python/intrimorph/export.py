"""Writing a morph's outputs: per-frame OBJ files, one animated GLB, metrics.json, and
the strip, viewer page and video, all from one evaluation (:class:`ComputedMorph`).

Outputs go to a staging folder next to the destination and are moved into place only
when everything is written, under the rules of :mod:`intrimorph.outputs`: a failed run
leaves nothing partial behind, and nothing the user had is replaced.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .computed import ComputedMorph, Progress, check_frame_rate, compute_morph, jsonable
from .io import check_write_format, write_staged
from .mesh import Mesh
from .morph import Morph
from .outputs import atomic_directory, atomic_file


def write_frames(
    directory: Path,
    mesh: Mesh,
    frames: npt.NDArray[np.float64],
    *,
    progress: Progress | None = None,
    suffix: str = ".obj",
) -> list[Path]:
    """Writes ``frame_0000.obj`` … one file per (V, 3) frame of ``frames`` (N, V, 3),
    with ``mesh``'s faces and coordinates at round-trip precision, into ``directory``: a
    folder being staged by :func:`~intrimorph.outputs.atomic_directory` (the files are
    written in place; the folder becomes the output whole)."""
    paths = []
    for k, positions in enumerate(frames):
        path = directory / f"frame_{k:04d}{suffix}"
        if k == 0:
            check_write_format(path)
        write_staged(path, positions, mesh.face_offsets, mesh.face_vertices, suffix)
        paths.append(path)
        if progress:
            progress("frames", k + 1, len(frames))
    return paths


def write_metrics(
    path: Path, method: str, frames: Sequence[dict[str, Any]], extra: dict[str, Any] | None = None
) -> None:
    """Writes ``{"method", "n_frames", "frames": [...]}`` (plus ``extra`` keys)."""
    document: dict[str, Any] = {"method": method, "n_frames": len(frames), "frames": list(frames)}
    if extra:
        document.update(extra)
    with atomic_file(path) as temporary:
        temporary.write_text(json.dumps(jsonable(document), indent=2, allow_nan=False) + "\n")


#: Frames per glTF mesh of the GLB animation. A morph of more frames is split into
#: meshes of this many morph targets, one node each, shown in turn: the weights of a
#: mesh are (its keyframes × its targets) values in every reader, so one mesh for all
#: frames would be frames² of them (37 GiB at 100 000 frames).
FRAMES_PER_MESH = 256


def glb_bytes(vertex_count: int, triangle_count: int, frames: int) -> int:
    """About how many bytes :func:`write_glb` writes (positions, targets, indices,
    animation)."""
    return 12 * vertex_count * (frames + 1) + 12 * triangle_count + 16 * frames + 4096


def write_glb(
    path: str | os.PathLike[str],
    mesh: Mesh,
    frames: npt.NDArray[np.float64],
    *,
    frames_per_second: float = 10.0,
    name: str = "morph",
) -> None:
    """Writes a glTF 2.0 binary that plays the morph in any viewer (three.js, Blender).

    The base shape is frame 0; every frame k is a morph target (its displacement from
    frame 0), and one animation steps the weights through the frames (weight 1 on target
    k from time k / fps on; the weights are a sparse accessor, one non-zero per
    keyframe). Up to :data:`FRAMES_PER_MESH` frames this is one mesh on one node; a
    longer morph has one mesh and node per run of that many frames, each shown (scale 1,
    else 0) while its frames play, so that memory and size grow linearly with the
    frames. Polygons are split into triangles, as glTF requires.
    """
    import pygltflib
    from pygltflib import (
        GLTF2,
        Accessor,
        AccessorSparseIndices,
        AccessorSparseValues,
        Animation,
        AnimationChannel,
        AnimationChannelTarget,
        AnimationSampler,
        Asset,
        Attributes,
        Buffer,
        BufferView,
        Node,
        Primitive,
        Scene,
        Sparse,
    )

    check_frame_rate(frames_per_second)
    triangles = mesh.triangulated()[0] if (mesh.face_sizes > 3).any() else mesh
    count = len(frames)
    base = np.asarray(frames[0], dtype=np.float32)
    seconds = np.arange(count, dtype=np.float32) / np.float32(frames_per_second)

    blob = bytearray()
    views: list[BufferView] = []
    accessors: list[Accessor] = []

    def view(array: npt.NDArray[Any], target: int | None = None) -> int:
        while len(blob) % 4:
            blob.append(0)
        data = np.ascontiguousarray(array).tobytes()
        views.append(
            BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data), target=target)
        )
        blob.extend(data)
        return len(views) - 1

    def add(
        array: npt.NDArray[Any], kind: str, component: int, target: int | None, bounds: bool = False
    ) -> int:
        accessor = Accessor(
            bufferView=view(array, target), componentType=component, count=len(array), type=kind
        )
        if bounds:
            flat = np.asarray(array).reshape(len(array), -1)
            accessor.min = flat.min(axis=0).astype(float).tolist()
            accessor.max = flat.max(axis=0).astype(float).tolist()
        accessors.append(accessor)
        return len(accessors) - 1

    def step_weights(targets: int) -> int:
        """Keyframe k of ``targets`` has weight 1 on target k: only the ones are stored."""
        diagonal = np.arange(targets, dtype=np.uint32) * np.uint32(targets + 1)
        accessors.append(
            Accessor(
                byteOffset=None,  # no buffer view: every value not listed is 0
                componentType=pygltflib.FLOAT,
                count=targets * targets,
                type=pygltflib.SCALAR,
                sparse=Sparse(
                    count=targets,
                    indices=AccessorSparseIndices(
                        bufferView=view(diagonal), componentType=pygltflib.UNSIGNED_INT
                    ),
                    values=AccessorSparseValues(
                        bufferView=view(np.ones(targets, dtype=np.float32))
                    ),
                ),
            )
        )
        return len(accessors) - 1

    index_accessor = add(
        triangles.face_vertices.astype(np.uint32),
        pygltflib.SCALAR,
        pygltflib.UNSIGNED_INT,
        pygltflib.ELEMENT_ARRAY_BUFFER,
        bounds=True,
    )
    position_accessor = add(
        base, pygltflib.VEC3, pygltflib.FLOAT, pygltflib.ARRAY_BUFFER, bounds=True
    )
    starts = list(range(0, count, FRAMES_PER_MESH))
    meshes, nodes, samplers, channels = [], [], [], []
    for part, start in enumerate(starts):
        stop = min(start + FRAMES_PER_MESH, count)
        targets = [
            add(
                np.asarray(frames[k], dtype=np.float32) - base,
                pygltflib.VEC3,
                pygltflib.FLOAT,
                pygltflib.ARRAY_BUFFER,
                bounds=True,
            )  # fmt: skip
            for k in range(start, stop)
        ]
        label = name if len(starts) == 1 else f"{name} frames {start}-{stop - 1}"
        meshes.append(
            pygltflib.Mesh(
                name=label,
                primitives=[
                    Primitive(
                        attributes=Attributes(POSITION=position_accessor),
                        indices=index_accessor,
                        mode=pygltflib.TRIANGLES,
                        targets=[{"POSITION": a} for a in targets],
                    )
                ],
                weights=[1.0 if k == 0 else 0.0 for k in range(start, stop)],
                extras={"targetNames": [f"frame_{k:04d}" for k in range(start, stop)]},
            )
        )
        shown = part == 0
        nodes.append(Node(mesh=part, name=label, scale=None if shown else [0.0, 0.0, 0.0]))
        times = add(seconds[start:stop], pygltflib.SCALAR, pygltflib.FLOAT, None, bounds=True)
        samplers.append(
            AnimationSampler(
                input=times, output=step_weights(stop - start), interpolation=pygltflib.ANIM_STEP
            )
        )
        channels.append(
            AnimationChannel(
                sampler=len(samplers) - 1, target=AnimationChannelTarget(node=part, path="weights")
            )
        )
        if len(starts) > 1:
            # Visible from its first frame until the next part's first frame.
            switches = [0.0] + [s / frames_per_second for s in (start, stop) if 0 < s < count]
            scales = [float(shown)] + [float(s == start) for s in (start, stop) if 0 < s < count]
            samplers.append(
                AnimationSampler(
                    input=add(
                        np.asarray(switches, dtype=np.float32),
                        pygltflib.SCALAR,
                        pygltflib.FLOAT,
                        None,
                        bounds=True,
                    ),
                    output=add(
                        np.repeat(np.asarray(scales, dtype=np.float32), 3).reshape(-1, 3),
                        pygltflib.VEC3,
                        pygltflib.FLOAT,
                        None,
                    ),
                    interpolation=pygltflib.ANIM_STEP,
                )  # fmt: skip
            )
            channels.append(
                AnimationChannel(
                    sampler=len(samplers) - 1,
                    target=AnimationChannelTarget(node=part, path="scale"),
                )
            )
    gltf = GLTF2(
        asset=Asset(generator="intrimorph", version="2.0"),
        scene=0,
        scenes=[Scene(nodes=list(range(len(nodes))))],
        nodes=nodes,
        meshes=meshes,
        accessors=accessors,
        bufferViews=views,
        buffers=[Buffer(byteLength=len(blob))],
        animations=[
            Animation(name=f"{name} ({count} frames)", samplers=samplers, channels=channels)
        ],
    )
    gltf.set_binary_blob(bytes(blob))
    with atomic_file(path) as temporary:
        gltf.save_binary(str(temporary))


def obj_frame_bytes(mesh: Mesh) -> int:
    """About the size of one OBJ frame of ``mesh`` (coordinates at round-trip precision)."""
    digits = len(str(max(mesh.vertex_count, 1))) + 1
    return 78 * mesh.vertex_count + digits * len(mesh.face_vertices) + 3 * mesh.face_count


def morph_output_bytes(mesh: Mesh, frames: int, *, html: bool = False, methods: int = 1) -> int:
    """About how many bytes :func:`write_morph` writes for ``frames`` frames of ``mesh``
    (plus the viewer's ``methods`` panes with ``html``)."""
    triangles = len(mesh.face_vertices) - 2 * mesh.face_count
    size = frames * obj_frame_bytes(mesh) + glb_bytes(mesh.vertex_count, triangles, frames)
    if html:
        size += viewer_bytes(mesh.vertex_count, triangles, frames, methods)
    return size + 200 * frames + 1_000_000


def viewer_bytes(vertex_count: int, triangle_count: int, frames: int, methods: int) -> int:
    """About the size of a viewer page: uint16 positions and uint32 triangles, base64."""
    return (6 * vertex_count * frames * methods + 12 * triangle_count) * 4 // 3 + 3_000_000


def write_morph(
    morph_plan: Morph,
    directory: str | os.PathLike[str],
    frames: int = 11,
    *,
    strip: bool = False,
    title: str | None = None,
    frames_per_second: float = 10.0,
    progress: Progress | None = None,
    extra_metrics: dict[str, Any] | None = None,
    up: str = "y",
    html: bool = False,
    times: Sequence[float] | None = None,
    video: str | os.PathLike[str] | None = None,
    video_size: tuple[int, int] = (640, 480),
    overwrite: bool = False,
    inputs: Sequence[str | os.PathLike[str]] = (),
    computed: ComputedMorph | None = None,
    blend_name: str | None = None,
) -> dict[str, Any]:
    """Writes a morph's outputs into ``directory``, atomically (the rules of
    :mod:`intrimorph.outputs`: an existing folder intrimorph did not write is replaced
    only with ``overwrite``; nothing is written over ``inputs``).

    ``frame_0000.obj`` … ``frame_{N-1}.obj`` at t = k / (N − 1), ``morph.glb`` (one morph
    target per frame and an animation stepping through them), ``metrics.json``, with
    ``strip`` a ``strip.png`` of six in-betweens (``up``: the axis drawn upwards), with
    ``html`` the viewer page ``morph.html``, and with ``video`` an MP4 or GIF of it at
    that path (``video_size`` pixels), with ``blend_name`` a Blender file ``morph.blend``
    holding one object of that name whose animated shape keys are the frames (it needs
    ``bpy``: :func:`intrimorph.blender.write_blend`). ``times``: the frames' t values instead of
    ``frames`` evenly spaced ones; ``computed``: the morph already evaluated and
    measured (:func:`compute_morph`). Every output is made from one evaluation. Refused
    before any work: outputs that would not fit in the free disk space, an impossible
    video. Returns the metrics document.
    """
    from .morph import frame_times
    from .outputs import check_free_space, check_output_folder, input_paths

    check_frame_rate(frames_per_second)
    if blend_name is not None:
        from .blender import require_bpy

        require_bpy()
    sources = input_paths(inputs)
    check_output_folder(directory, sources, overwrite=overwrite)
    if video is not None:
        from .viewer import check_video

        check_video(video, sources)
    if computed is None:
        at = frame_times(frames) if times is None else np.asarray(times, dtype=np.float64)
        check_free_space(
            directory,
            morph_output_bytes(morph_plan.a, len(at), html=html),
            f"--frames {len(at)}" if times is None else f"{len(at)} frames",
        )
        computed = compute_morph(morph_plan, at, self_intersections=html, progress=progress)
    document: dict[str, Any] = {
        "method": computed.method,
        "n_frames": len(computed.times),
        # How the plan sampled the frames (None: every frame reconstructed).
        "sampling": getattr(computed.morph, "sampling", None),
        "frames": computed.metrics,
    }
    if extra_metrics:
        document.update(extra_metrics)
    with atomic_directory(
        directory, command="morph", overwrite=overwrite, inputs=sources
    ) as staging:
        write_frames(staging, computed.morph.a, computed.positions, progress=progress)
        write_glb(
            staging / "morph.glb",
            computed.morph.a,
            computed.positions,
            frames_per_second=frames_per_second,
            name=computed.method,
        )
        if progress:
            progress("glb", 1, 1)
        if blend_name is not None:
            from .blender import write_blend

            write_blend(
                staging / "morph.blend", computed.morph.a, computed.positions,
                name=blend_name, frames_per_second=frames_per_second, up=up,
            )  # fmt: skip
            if progress:
                progress("blend", 1, 1)
        write_metrics(
            staging / "metrics.json",
            computed.method,
            computed.metrics,
            {k: v for k, v in document.items() if k not in ("method", "n_frames", "frames")},
        )
        if strip:
            from .render import render_strip

            shown = computed.nearest_frames(6)
            render_strip(
                staging / "strip.png",
                computed.morph.a,
                computed.positions[shown],
                computed.times[shown].tolist(),
                title=title,
                up=up,
            )
            if progress:
                progress("strip", 1, 1)
        if html or video is not None:
            from .viewer import write_video, write_viewer

            page_title = title or computed.method
            if html:
                write_viewer(
                    staging / "morph.html", [computed.morph], title=page_title, up=up,
                    frames_per_second=frames_per_second, computed=[computed],
                )  # fmt: skip
            if video is not None:
                write_video(
                    _inside(video, directory, staging), [computed.morph], title=page_title,
                    up=up, size=video_size, frames_per_second=frames_per_second,
                    computed=[computed], progress=progress, inputs=sources,
                )  # fmt: skip
    return document


def _inside(path: str | os.PathLike[str], directory: str | os.PathLike[str], staging: Path) -> Path:
    """``path``, or where it goes in ``staging`` when it lies inside ``directory`` (which
    ``staging`` replaces)."""
    target, folder = Path(path).resolve(), Path(directory).resolve()
    return staging / target.relative_to(folder) if target.is_relative_to(folder) else target
