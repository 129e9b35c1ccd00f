"""Benchmark of levels of detail: quadric-error simplification of Loop-subdivided spot
(5.9 k to 375 k faces) to 1 % of its faces and to 1 k faces, and the validation of the
resulting collapse correspondence (the four conditions of thesis 4.2.1) per 100 k
super-graph edges. One engine thread, medians of 3.

Usage: python benchmarks/bench_lod.py [--max-faces N] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("INTRIMORPH_TEST_DATA", REPO.parent / "shared" / "data"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-faces", type=int, default=400_000)
    parser.add_argument("--json", type=Path, default=Path(__file__).parent / "results" / "lod.json")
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
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(rows, indent=2) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
