"""Benchmark of the exact correspondence search (thesis ch. 7): a mesh against a
relabelled, rotated copy of itself — irregular (Loop-subdivided spot) and highly
symmetric (geodesic icospheres) — with the time, the isomorphisms examined, the start
candidates tried and the peak memory per edge. One engine thread, medians of 3.

Usage: python benchmarks/bench_search.py [--max-faces N] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from common import child_environment, json_option, write_results

CHILD = r"""
import json, statistics, sys, time
import numpy as np
import intrimorph as im
from common import high_water_bytes

prefix = sys.argv[1]
points = np.load(prefix + ".points.npy"); faces = np.load(prefix + ".faces.npy")
a = im.Mesh.from_faces(points, faces)
rng = np.random.default_rng(0)
order = rng.permutation(a.vertex_count)
inverse = np.empty_like(order); inverse[order] = np.arange(len(order))
q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
q *= np.sign(np.linalg.det(q))
b = im.Mesh.from_faces(points[order] @ q.T, inverse[faces][rng.permutation(len(faces))])
a.face_areas, b.face_areas
baseline = high_water_bytes()
times = []
for _ in range(3):
    start = time.perf_counter()
    found = im.match(a, b)
    times.append(time.perf_counter() - start)
edges = a.vertex_count + a.face_count - 2
print(json.dumps({"seconds": statistics.median(times), "isomorphisms": found.isomorphisms,
                  "candidates": found.candidates, "work": found.work,
                  "exact": bool((found.vertex_map == inverse).all()),
                  "peak_bytes_per_edge": (high_water_bytes() - baseline) / edges}))
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-faces", type=int, default=400_000)
    json_option(parser, "search")
    args = parser.parse_args()
    import numpy as np
    from bench_interpolators import meshes  # the same icospheres and subdivided spot

    rows = []
    print(f"{'mesh':>14} {'faces':>8} {'seconds':>8} {'isos':>5} {'starts':>7} {'B/edge':>7}")
    with tempfile.TemporaryDirectory() as scratch:
        for name, points, faces in meshes(args.max_faces):
            prefix = str(Path(scratch) / name)
            np.save(prefix + ".points.npy", np.ascontiguousarray(points, dtype=np.float64))
            np.save(prefix + ".faces.npy", np.ascontiguousarray(faces, dtype=np.int64))
            result = subprocess.run(
                [sys.executable, "-c", CHILD, prefix],
                capture_output=True,
                text=True,
                env=child_environment(),
                check=True,
            )
            row = {"mesh": name, "faces": len(faces), **json.loads(result.stdout)}
            rows.append(row)
            print(
                f"{name:>14} {len(faces):>8} {row['seconds']:>8.3f} {row['isomorphisms']:>5} "
                f"{row['candidates']:>7} {row['peak_bytes_per_edge']:>7.0f}"
                + ("" if row["exact"] else "  (found another zero-work match)")
            )
    write_results(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
