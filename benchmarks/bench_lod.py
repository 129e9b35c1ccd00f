"""Benchmark of levels of detail: quadric-error simplification of Loop-subdivided spot
(5.9 k to 375 k faces) to 1 % of its faces and to 1 k faces, and the validation of the
resulting collapse correspondence (the four conditions of thesis 4.2.1) per 100 k
super-graph edges. One engine thread, medians of 3. Then the quality of the morphs from
spot and the cheburashka rest pose to their 10 % and 1 % levels of detail, per method:
volume ratio against the lerp of the ends' volumes, mean relative edge error, mean
dihedral error and self-intersections at t = 0.25, 0.5, 0.75, and whether any value
is NaN.

Usage: python benchmarks/bench_lod.py [--max-faces N] [--json PATH]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Any

from common import DATA, json_option, write_results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-faces", type=int, default=400_000)
    json_option(parser, "lod")
    args = parser.parse_args()
    os.environ["RAYON_NUM_THREADS"] = "1"
    import numpy as np
    import trimesh

    import intrimorph as im

    spot = im.load(DATA / "spot" / "spot_triangulated.obj")
    vertices, faces = np.asarray(spot.positions), spot.face_vertices.reshape(-1, 3)
    rows = []
    print(
        f"{'faces':>8} {'target':>7} {'result':>7} {'simplify s':>10} {'validate s/100k edges':>22}"
    )
    while len(faces) <= args.max_faces:
        mesh = im.Mesh.from_faces(vertices, faces)
        for target in (1000, max(4, len(faces) // 100)):
            if target >= len(faces):
                continue
            times, checks = [], []
            for _ in range(3):
                start = time.perf_counter()
                positions, triangles, vertex_map = im._core.simplify(mesh._core, target)
                times.append(time.perf_counter() - start)
            simplified = im.Mesh.from_faces(positions, triangles)
            for _ in range(3):
                start = time.perf_counter()
                im.Correspondence.by_collapse(mesh, simplified, vertex_map.tolist())
                checks.append(time.perf_counter() - start)
            edges = mesh.vertex_count + mesh.face_count - 2
            row = {
                "faces": len(faces),
                "target": target,
                "result_faces": simplified.face_count,
                "simplify_s": statistics.median(times),
                "validate_s_per_100k_edges": statistics.median(checks) * 1e5 / edges,
            }
            rows.append(row)
            print(
                f"{row['faces']:>8} {target:>7} {row['result_faces']:>7} "
                f"{row['simplify_s']:>10.3f} {row['validate_s_per_100k_edges']:>22.3f}"
            )
        vertices, faces = trimesh.remesh.subdivide_loop(vertices, faces, iterations=1)
    quality = lod_quality(im)
    write_results(args.json, {"speed": rows, "quality": quality})
    return 0


QUALITY_METHODS = ("linear", "two-phase", "two-phase-frames", "intrinsic")
QUALITY_TIMES = (0.25, 0.5, 0.75)


def lod_quality(im: Any) -> list[dict[str, Any]]:
    import numpy as np

    sources = {
        "spot": DATA / "spot" / "spot_triangulated.obj",
        "cheburashka": DATA / "cheburashka-poses" / "cheburashka.obj",
    }
    rows: list[dict[str, Any]] = []
    print(
        f"\n{'mesh':>12} {'level':>6} {'method':>17} {'t':>5} {'volume ratio':>12} "
        f"{'edge err':>9} {'dihedral':>9} {'self-int':>8} {'NaN':>4}"
    )
    for name, path in sources.items():
        mesh = im.load(path)
        for fraction in (0.1, 0.01):
            _, correspondence = im.simplify(mesh, faces=max(4, int(mesh.face_count * fraction)))
            for method in QUALITY_METHODS:
                morph = im.Morph.general(correspondence, method=method)
                frames = morph.frames(list(QUALITY_TIMES))
                metrics = morph.metrics(list(QUALITY_TIMES), frames, self_intersections=True)
                for m in metrics:
                    row = {
                        "mesh": name,
                        "level": fraction,
                        "method": method,
                        "t": m["t"],
                        "volume_ratio": m["volume_ratio"],
                        "mean_edge_error": m["mean_edge_error"],
                        "mean_dihedral_error": m["mean_dihedral_error"],
                        "self_intersections": m["self_intersections"],
                        "nan": bool(not np.isfinite(frames).all()),
                    }
                    rows.append(row)
                    print(
                        f"{name:>12} {fraction:>6.0%} {method:>17} {row['t']:>5.2f} "
                        f"{row['volume_ratio']:>12.4f} {row['mean_edge_error']:>9.4f} "
                        f"{row['mean_dihedral_error']:>9.4f} {row['self_intersections']:>8} "
                        f"{'yes' if row['nan'] else 'no':>4}"
                    )
    return rows


if __name__ == "__main__":
    sys.exit(main())
