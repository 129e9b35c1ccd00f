"""Benchmark of the foundation: building + validating the half-edge mesh from arrays, its
peak memory, and the linear morph's evaluate against a plain numpy lerp.

Usage: python benchmarks/bench_foundation.py [--max-faces N] [--repeats K] [--json PATH]

Prints a table and writes JSON (default benchmarks/results/foundation.json). Each size
runs in a fresh subprocess so that peak RSS measures that size alone. Times are medians.
The engine is pinned to one thread (RAYON_NUM_THREADS=1) as the targets are per core.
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

positions, faces = np.load(sys.argv[1] + ".positions.npy"), np.load(sys.argv[1] + ".faces.npy")
repeats = int(sys.argv[2])
offsets = np.arange(len(faces) + 1, dtype=np.int64) * 3
indices = faces.reshape(-1)
baseline = high_water_bytes()
start = time.perf_counter()
mesh = im.Mesh.from_faces(positions, (offsets, indices))
first_build = time.perf_counter() - start
peak = high_water_bytes()
builds = [first_build]
for _ in range(repeats - 1):
    start = time.perf_counter()
    im.Mesh.from_faces(positions, (offsets, indices))
    builds.append(time.perf_counter() - start)

rng = np.random.default_rng(1)
q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
other = mesh.with_positions(positions @ q.T * 1.3 + 0.5)
morph = im.Morph(mesh, other, method="linear")
a, b = mesh.positions, other.positions
evaluations, lerps = [], []
for k in range(max(repeats, 5) * 3):
    t = (k + 0.5) / (max(repeats, 5) * 3)
    start = time.perf_counter(); morph.evaluate(t); evaluations.append(time.perf_counter() - start)
    start = time.perf_counter(); (1 - t) * a + t * b; lerps.append(time.perf_counter() - start)
print(json.dumps({
    "faces": len(faces), "vertices": len(positions),
    "build_s": statistics.median(builds),
    "build_s_per_million_faces": statistics.median(builds) / len(faces) * 1e6,
    "build_peak_bytes_per_face": (peak - baseline) / len(faces),
    "linear_evaluate_s": statistics.median(evaluations),
    "numpy_lerp_s": statistics.median(lerps),
    "ratio_to_numpy_lerp": statistics.median(evaluations) / statistics.median(lerps),
}))
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-faces", type=int, default=1_400_000)
    parser.add_argument("--repeats", type=int, default=5)
    json_option(parser, "foundation")
    args = parser.parse_args()
    import numpy as np
    import trimesh

    environment = child_environment()
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for subdivisions in range(2, 9):
            if 20 * 4**subdivisions > args.max_faces:
                break
            # The sphere is made here, so the child's peak memory is the build's alone.
            sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
            arrays = Path(scratch) / f"sphere{subdivisions}"
            np.save(f"{arrays}.positions.npy", np.asarray(sphere.vertices, dtype=np.float64))
            np.save(f"{arrays}.faces.npy", np.asarray(sphere.faces, dtype=np.int64))
            result = subprocess.run(
                [sys.executable, "-c", CHILD, str(arrays), str(args.repeats)],
                capture_output=True,
                text=True,
                env=environment,
                check=True,
            )
            rows.append(json.loads(result.stdout))
    header = (
        f"{'faces':>9} {'build ms':>9} {'s / Mface':>9} {'peak B/face':>11} "
        f"{'linear us':>10} {'numpy us':>9} {'ratio':>6}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['faces']:>9} {r['build_s'] * 1e3:>9.2f} {r['build_s_per_million_faces']:>9.3f} "
            f"{r['build_peak_bytes_per_face']:>11.0f} {r['linear_evaluate_s'] * 1e6:>10.1f} "
            f"{r['numpy_lerp_s'] * 1e6:>9.1f} {r['ratio_to_numpy_lerp']:>6.2f}"
        )
    write_results(args.json, {"benchmark": "foundation", "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
