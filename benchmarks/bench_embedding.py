"""Benchmark of the bijective spherical embedding: time of the Tutte start (E1) and of
the improvement (E2, 60 iterations at most), and the smallest and largest spherical
triangle area over the mean before and after, on the public meshes and on icospheres
subdivided 3 to 5 times and stretched onto an ellipsoid (642 to 10 k vertices). One
engine thread, medians of 3 (E2 once: it is deterministic). `cpu s` is the whole embedding's
processor time (start, choice of start, improvement): on a shared machine it moves far less
than the wall clock.

Usage: python benchmarks/bench_embedding.py [--json PATH]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Any

from common import DATA, json_option, write_results

PUBLIC = [
    "spot/spot_control_mesh.obj",
    "spot/spot_triangulated.obj",
    "spot/spot_quadrangulated.obj",
    "cheburashka-poses/cheburashka.obj",
    "smpl-man-woman/human_man.obj",
]


def ellipsoid(im: Any, levels: int) -> Any:
    """An icosphere subdivided ``levels`` times, stretched to the ellipsoid with axes 3,
    1, 0.5."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=levels)
    return im.Mesh.from_faces(sphere.vertices * [3.0, 1.0, 0.5], sphere.faces,
                              name=f"ellipsoid-{levels}")  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    json_option(parser, "embedding")
    args = parser.parse_args()
    os.environ["RAYON_NUM_THREADS"] = "1"
    import intrimorph as im

    meshes = [(p, im.load(DATA / p)) for p in PUBLIC if (DATA / p).exists()]
    meshes += [(f"ellipsoid-{k}", ellipsoid(im, k)) for k in (3, 4, 5)]
    rows = []
    print(
        f"{'mesh':>36} {'V':>6} {'E1 s':>6} {'E2 s':>6} {'cpu s':>6} {'it':>3} "
        f"{'start min/max':>18} {'improved min/max':>18}"
    )
    for name, mesh in meshes:
        starts = []
        for _ in range(3):
            t = time.perf_counter()
            start = im.embed_on_sphere(mesh, improve=0)
            starts.append(time.perf_counter() - t)
        t, cpu = time.perf_counter(), time.process_time()
        improved = im.embed_on_sphere(mesh)
        total, cpu = time.perf_counter() - t, time.process_time() - cpu
        before, after = start.validity(), improved.validity()
        row = {
            "mesh": name,
            "vertices": mesh.vertex_count,
            "start_s": statistics.median(starts),
            "improve_s": total - statistics.median(starts),
            "cpu_s": cpu,
            "iterations": improved.iterations,
            "start_min_area_ratio": before.min_area_ratio,
            "start_max_area_ratio": before.max_area_ratio,
            "min_area_ratio": after.min_area_ratio,
            "max_area_ratio": after.max_area_ratio,
            "bijective": after.bijective,
        }
        rows.append(row)
        print(
            f"{name:>36} {mesh.vertex_count:>6} {row['start_s']:>6.3f} {row['improve_s']:>6.2f} "
            f"{cpu:>6.2f} "
            f"{improved.iterations:>3} {before.min_area_ratio:>8.1e}/{before.max_area_ratio:<9.3g} "
            f"{after.min_area_ratio:>8.1e}/{after.max_area_ratio:<9.3g}"
        )
    write_results(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
