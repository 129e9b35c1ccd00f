"""Benchmark of the per-frame metrics: the O(E) measures and the exact self-intersection
count (BVH + exact predicates) on subdivided icospheres up to 1.3 M faces, against the
linear morph's evaluate in the same run.

Usage: python benchmarks/bench_metrics.py [--max-faces N] [--json PATH]
Prints a table and writes JSON (default benchmarks/results/metrics.json). Medians of 3.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from common import json_option, write_results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-faces", type=int, default=1_400_000)
    json_option(parser, "metrics")
    args = parser.parse_args()
    import numpy as np
    import trimesh

    import intrimorph as im

    rows = []
    print(
        f"{'faces':>9} {'intersections s':>16} {'pairs':>6} {'O(E) metrics s':>15} "
        f"{'linear eval s':>14}"
    )
    for subdivisions in range(4, 9):
        sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
        if len(sphere.faces) > args.max_faces:
            break
        a = im.Mesh.from_faces(np.asarray(sphere.vertices), np.asarray(sphere.faces))
        b = a.with_positions(a.positions * [1.0, 1.2, 0.8])
        morph = im.Morph(a, b)
        frame = morph.frames([0.5])
        counts, intersections, metrics, linear = [], [], [], []
        for _ in range(3):
            start = time.perf_counter()
            counts.append(len(a.with_positions(frame[0]).self_intersections()))
            intersections.append(time.perf_counter() - start)
            start = time.perf_counter()
            morph.metrics([0.5], frame)
            metrics.append(time.perf_counter() - start)
            start = time.perf_counter()
            morph.evaluate(0.5)
            linear.append(time.perf_counter() - start)
        row = {
            "faces": a.face_count,
            "self_intersections_s": statistics.median(intersections),
            "pairs": counts[0],
            "metrics_s": statistics.median(metrics),
            "linear_evaluate_s": statistics.median(linear),
        }
        rows.append(row)
        print(
            f"{row['faces']:>9} {row['self_intersections_s']:>16.3f} {row['pairs']:>6} "
            f"{row['metrics_s']:>15.3f} {row['linear_evaluate_s']:>14.4f}",
            flush=True,
        )
    write_results(args.json, {"benchmark": "metrics", "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
