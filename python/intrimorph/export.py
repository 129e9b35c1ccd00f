"""Writing a morph's outputs: per-frame OBJ files, one animated GLB, metrics.json.

Outputs go to a temporary folder next to the destination and are moved into place only
when everything is written, so a failed run leaves nothing partial behind.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .io import atomic_path, give_default_mode, write_raw
from .mesh import Mesh
from .morph import Morph

Progress = Callable[[str, int, int], None]


@contextmanager
def atomic_directory(path: Path) -> Iterator[Path]:
    """Yields an empty temporary folder; on success it replaces ``path`` (an existing
    folder there is removed only after the new one is complete), on failure it is
    deleted and ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}-", dir=path.parent))
    give_default_mode(staging)
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if path.exists():
        retired = Path(tempfile.mkdtemp(prefix=f".{path.name}-old-", dir=path.parent))
        os.replace(path, retired / "previous")
        os.replace(staging, path)
        shutil.rmtree(retired, ignore_errors=True)
    else:
        os.replace(staging, path)


def write_frames(
    directory: Path,
    mesh: Mesh,
    frames: npt.NDArray[np.float64],
    *,
    progress: Progress | None = None,
    suffix: str = ".obj",
) -> list[Path]:
    """Writes ``frame_0000.obj`` … one file per (V, 3) frame of ``frames`` (N, V, 3),
    with ``mesh``'s faces and coordinates at round-trip precision."""
    paths = []
    for k, positions in enumerate(frames):
        path = directory / f"frame_{k:04d}{suffix}"
        write_raw(path, positions, mesh.face_offsets, mesh.face_vertices)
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
    with atomic_path(path) as temporary:
        temporary.write_text(json.dumps(jsonable(document), indent=2, allow_nan=False) + "\n")


def jsonable(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN): a metric
    that is undefined at a frame, e.g. of a face collapsed there."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_glb(
    path: Path,
    mesh: Mesh,
    frames: npt.NDArray[np.float64],
    *,
    frames_per_second: float = 10.0,
    name: str = "morph",
) -> None:
    """Writes a glTF 2.0 binary that plays the morph in any viewer.

    The base mesh is frame 0; every frame k is a morph target (its displacement from
    frame 0), and one animation steps the weights through the frames (weight 1 on target
    k from time k / fps on). Polygons are split into triangles, as glTF requires.
    """
    import pygltflib
    from pygltflib import (
        GLTF2,
        Accessor,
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
    )

    triangles = mesh.triangulated()[0] if (mesh.face_sizes > 3).any() else mesh
    indices = triangles.face_vertices.astype(np.uint32)
    base = np.asarray(frames[0], dtype=np.float32)
    count = len(frames)
    targets = [np.asarray(frame, dtype=np.float32) - base for frame in frames]
    times = (np.arange(count, dtype=np.float32) / np.float32(frames_per_second)).astype(np.float32)
    weights = np.eye(count, dtype=np.float32)

    blob = bytearray()
    views: list[BufferView] = []
    accessors: list[Accessor] = []

    def add(
        array: npt.NDArray[Any], kind: str, component: int, target: int | None, bounds: bool = False
    ) -> int:
        while len(blob) % 4:
            blob.append(0)
        data = np.ascontiguousarray(array).tobytes()
        views.append(
            BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data), target=target)
        )
        blob.extend(data)
        accessor = Accessor(
            bufferView=len(views) - 1,
            componentType=component,
            count=len(array),
            type=kind,
        )
        if bounds:
            flat = np.asarray(array).reshape(len(array), -1)
            accessor.min = flat.min(axis=0).astype(float).tolist()
            accessor.max = flat.max(axis=0).astype(float).tolist()
        accessors.append(accessor)
        return len(accessors) - 1

    index_accessor = add(
        indices,
        pygltflib.SCALAR,
        pygltflib.UNSIGNED_INT,
        pygltflib.ELEMENT_ARRAY_BUFFER,
        bounds=True,
    )
    position_accessor = add(
        base, pygltflib.VEC3, pygltflib.FLOAT, pygltflib.ARRAY_BUFFER, bounds=True
    )
    target_accessors = [
        add(delta, pygltflib.VEC3, pygltflib.FLOAT, pygltflib.ARRAY_BUFFER, bounds=True)
        for delta in targets
    ]
    time_accessor = add(times, pygltflib.SCALAR, pygltflib.FLOAT, None, bounds=True)
    weight_accessor = add(weights.reshape(-1), pygltflib.SCALAR, pygltflib.FLOAT, None)

    primitive = Primitive(
        attributes=Attributes(POSITION=position_accessor),
        indices=index_accessor,
        mode=pygltflib.TRIANGLES,
        targets=[{"POSITION": a} for a in target_accessors],
    )
    gltf = GLTF2(
        asset=Asset(generator="intrimorph", version="2.0"),
        scene=0,
        scenes=[Scene(nodes=[0])],
        nodes=[Node(mesh=0, name=name)],
        meshes=[
            pygltflib.Mesh(
                name=name,
                primitives=[primitive],
                weights=weights[0].astype(float).tolist(),
                extras={"targetNames": [f"frame_{k:04d}" for k in range(count)]},
            )
        ],
        accessors=accessors,
        bufferViews=views,
        buffers=[Buffer(byteLength=len(blob))],
        animations=[
            Animation(
                name=f"{name} ({count} frames)",
                samplers=[
                    AnimationSampler(
                        input=time_accessor,
                        output=weight_accessor,
                        interpolation=pygltflib.ANIM_STEP,
                    )
                ],
                channels=[
                    AnimationChannel(
                        sampler=0, target=AnimationChannelTarget(node=0, path="weights")
                    )
                ],
            )
        ],
    )
    gltf.set_binary_blob(bytes(blob))
    with atomic_path(path) as temporary:
        gltf.save_binary(str(temporary))


def _warn_unconverged(method: str, measured: list[dict[str, Any]]) -> None:
    """Says which frames an iterative fit left short of its tolerance (never silently)."""
    short = [m for m in measured if m.get("area_converged") is False]
    if short:
        from .errors import ConvergenceWarning

        worst = max(short, key=lambda m: m["area_residual_max"])
        warnings.warn(
            f"{method}: the area fit did not converge at {len(short)} of {len(measured)} "
            f"frames (worst at t={worst['t']:.3g}: relative area residual "
            f"{worst['area_residual_max']:.2e}); those frames are the closest polyhedra found",
            ConvergenceWarning,
            stacklevel=3,
        )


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
) -> dict[str, Any]:
    """Writes a morph's outputs into ``directory``, atomically.

    ``frame_0000.obj`` … ``frame_{N-1}.obj`` at t = k / (N − 1), ``morph.glb`` (one morph
    target per frame and an animation stepping through them), ``metrics.json``, with
    ``strip`` a ``strip.png`` of six in-betweens (``up``: the axis drawn upwards), and
    with ``html`` the viewer page ``morph.html``. ``times``: the frames' t values instead
    of ``frames`` evenly spaced ones. Returns the metrics document.
    """
    from .morph import frame_times

    at = frame_times(frames) if times is None else np.asarray(times, dtype=np.float64)
    frames = len(at)
    positions = morph_plan.frames(at, progress=progress)
    # The plane-based methods' defects are part of what they produce (thesis Fig. 5.7).
    plane_based = morph_plan.method in ("fag-edi", "fag-egi")
    measured = morph_plan.metrics(at, positions, closure=plane_based)
    _warn_unconverged(morph_plan.method, measured)
    document: dict[str, Any] = {
        "method": morph_plan.method,
        "n_frames": frames,
        "frames": measured,
    }
    if extra_metrics:
        document.update(extra_metrics)
    with atomic_directory(Path(directory)) as staging:
        write_frames(staging, morph_plan.a, positions, progress=progress)
        write_glb(
            staging / "morph.glb",
            morph_plan.a,
            positions,
            frames_per_second=frames_per_second,
            name=morph_plan.method,
        )
        if progress:
            progress("glb", 1, 1)
        write_metrics(
            staging / "metrics.json",
            morph_plan.method,
            measured,
            {k: v for k, v in document.items() if k not in ("method", "n_frames", "frames")},
        )
        if strip:
            from .render import render_strip

            strip_times = frame_times(6)
            render_strip(
                staging / "strip.png",
                morph_plan.a,
                morph_plan.frames(strip_times),
                strip_times.tolist(),
                title=title,
                up=up,
            )
            if progress:
                progress("strip", 1, 1)
        if html:
            from .viewer import write_viewer

            write_viewer(
                staging / "morph.html", [morph_plan], frames, title=title or morph_plan.method,
                up=up, frames_per_second=frames_per_second, positions=[positions],
                times=at.tolist(),
            )  # fmt: skip
    return document
