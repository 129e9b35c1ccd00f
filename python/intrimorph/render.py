"""Preview strips like the thesis's figures: in-betweens side by side, one camera.

Rendered headless with matplotlib's Agg backend (flat shading, painter's algorithm), so
nothing beyond the package's own dependencies is needed.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from .mesh import Mesh
from .outputs import atomic_file

_LIGHT = np.array([0.4, -0.6, 0.7]) / np.linalg.norm([0.4, -0.6, 0.7])


def render_strip(
    path: str | os.PathLike[str],
    mesh: Mesh,
    frames: npt.NDArray[np.float64],
    times: Sequence[float],
    *,
    rows: Sequence[str] | None = None,
    title: str | None = None,
    panel_size: float = 2.2,
    elevation: float = 20.0,
    azimuth: float = -60.0,
    up: str = "z",
) -> None:
    """Writes a PNG with one panel per frame.

    ``frames``: (N, V, 3) positions on ``mesh``'s connectivity, or (R, N, V, 3) for R rows
    (one per method, labelled by ``rows``). All panels share one camera and one scale.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    grid = np.asarray(frames, dtype=np.float64)
    if grid.ndim == 3:
        grid = grid[None]
    if up == "y":  # a proper rotation taking +y to +z, so that faces keep their orientation
        grid = grid[..., [0, 2, 1]] * [1.0, -1.0, 1.0]
    elif up != "z":
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    row_count, column_count = grid.shape[:2]
    lo = grid.reshape(-1, 3).min(axis=0)
    hi = grid.reshape(-1, 3).max(axis=0)
    centre, radius = (lo + hi) / 2, float((hi - lo).max()) / 2 or 1.0
    offsets = mesh.face_offsets
    ring = mesh.face_vertices
    faces = [ring[offsets[f] : offsets[f + 1]] for f in range(mesh.face_count)]

    # Bands in inches above the panels, so that the title never meets the t labels
    # (two lines in a strip with row names), whatever the number of rows.
    title_band = 0.45 if title else 0.0
    label_band = 0.55 if rows is not None else 0.35
    row_gap = label_band if row_count > 1 else 0.0
    height = panel_size * row_count + title_band + label_band + row_gap * (row_count - 1)
    figure = plt.figure(figsize=(panel_size * column_count, height), dpi=100)
    for r in range(row_count):
        for c in range(column_count):
            axes = figure.add_subplot(
                row_count, column_count, r * column_count + c + 1, projection="3d"
            )
            positions = grid[r, c]
            polygons = [positions[f] for f in faces]
            normals = _normals(positions, faces)
            shade = 0.25 + 0.75 * np.clip(normals @ _LIGHT, 0.0, 1.0)
            colours = np.c_[
                0.35 + 0.5 * shade, 0.45 + 0.45 * shade, 0.85 * shade + 0.1, np.ones(len(faces))
            ]
            collection = Poly3DCollection(
                polygons,
                facecolors=np.clip(colours, 0, 1),
                edgecolors=(0, 0, 0, 0.25),
                linewidths=0.2 if len(faces) < 3000 else 0.0,
            )
            axes.add_collection3d(collection)
            for set_limits, k in ((axes.set_xlim, 0), (axes.set_ylim, 1), (axes.set_zlim, 2)):
                set_limits(centre[k] - radius, centre[k] + radius)
            axes.set_box_aspect((1, 1, 1))
            axes.view_init(elev=elevation, azim=azimuth)
            axes.set_axis_off()
            label = f"t = {times[c]:.2f}"
            if rows is not None and c == 0:
                label = f"{rows[r]}\n{label}"
            axes.set_title(label, fontsize=9)
    if title:
        figure.suptitle(title, fontsize=11, y=1 - 0.12 / height, va="top")
    figure.subplots_adjust(
        left=0,
        right=1,
        bottom=0,
        top=1 - (title_band + label_band) / height,
        wspace=0,
        hspace=row_gap / panel_size,
    )
    with atomic_file(path) as temporary:
        figure.savefig(temporary, format="png")
    plt.close(figure)


def _normals(
    positions: npt.NDArray[np.float64], faces: Sequence[npt.NDArray[np.int64]]
) -> npt.NDArray[np.float64]:
    """Each face's unit normal (the sum of its fan's cross products; 0 where that is 0).
    Faces of one size are done together: one panel of a strip is thousands of faces."""
    out = np.zeros((len(faces), 3))
    sizes = np.fromiter((len(face) for face in faces), dtype=np.int64, count=len(faces))
    for size in np.unique(sizes):
        which = np.flatnonzero(sizes == size)
        p = positions[np.stack([faces[k] for k in which.tolist()])]
        n = np.cross(p[:, 1:-1] - p[:, :1], p[:, 2:] - p[:, :1]).sum(axis=1)
        # What np.linalg.norm gives one vector (its dot product with itself), bit for bit.
        length = np.sqrt((n[:, None, :] @ n[:, :, None])[:, 0, 0])
        out[which] = n / np.where(length > 0, length, 1.0)[:, None]
    return out
