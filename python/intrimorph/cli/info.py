"""``intrimorph info``: counts, face sizes, genus, volume, bounding box of one mesh."""

from __future__ import annotations

from argparse import Namespace
from typing import Any

from ..mesh import PLANARITY_TOLERANCE
from .common import load, reading_options


def add_parser(commands: Any) -> None:
    info = commands.add_parser("info", help="counts, face sizes, genus, volume, bounding box")
    info.add_argument("mesh", metavar="MESH", help="mesh file (FILE#K: pose K of a glTF)")
    reading_options(info)
    info.set_defaults(run=run)


def run(args: Namespace) -> int:
    mesh = load(args.mesh, args)
    lo, hi = mesh.bounding_box
    histogram = ", ".join(
        f"{size}-gons: {count}" if size > 4 else f"{('triangles', 'quads')[size - 3]}: {count}"
        for size, count in mesh.face_size_histogram().items()
    )
    nonplanar = mesh.nonplanar_faces()
    lines = [
        f"{args.mesh}",
        f"  vertices {mesh.vertex_count}, edges {mesh.edge_count}, faces {mesh.face_count}",
        f"  faces by size: {histogram}",
        f"  Euler characteristic {mesh.euler_characteristic}, genus {mesh.genus}",
        "  closed: yes, manifold: yes, consistently oriented: yes, connected: yes",
        f"  volume {mesh.volume:.9g}, surface area {mesh.surface_area:.9g}",
        f"  centroid {_vector(mesh.centroid)}",
        f"  bounding box {_vector(lo)} to {_vector(hi)}",
        f"  non-planar faces (> {PLANARITY_TOLERANCE:g}): {len(nonplanar)}"
        + (f", worst {mesh.face_nonplanarity.max():.3g}" if len(nonplanar) else ""),
    ]
    print("\n".join(lines))
    return 0


def _vector(v: Any) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"
