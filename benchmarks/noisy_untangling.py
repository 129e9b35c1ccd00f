"""Issue 22's noise experiment (docs/different-connectivity.md §2.4): the hidden pair
cheburashka rest → pose 04, B remeshed by ``hidden_pairs.py``'s fallback (Loop subdivision
simplified back, projected onto B), B's vertices moved by Gaussian noise of 1e-16 … 1e-12
of its diagonal, 4 seeds a level (and the pair unperturbed), each run through the whole
default pipeline (``im.correspond``).

Per run: which points the map used (``map_preimages``: the registered ones, or the
spectral ones where those could not be untangled; none when the rigid alignment was
used), the map error through the common mesh (|image of A's vertex i − original B's vertex
i| over the original B's diagonal, mean and p95), the untangling's ``inverted_by_map``,
``untangled_vertices`` and ``untangling_rounds``, and the time.

Usage: python benchmarks/noisy_untangling.py [--json PATH] [--levels 1e-16,…] [--seeds 4]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from typing import Any

import quality_common

from common import DATA, json_option, write_results

A_FILE = "cheburashka-poses/cheburashka.obj"
B_FILE = "cheburashka-poses/cheburashka__cheburashka-04.obj"
LEVELS = "0,1e-16,1e-15,1e-14,1e-13,1e-12"


def run(a: Any, truth: Any, b: Any, level: float, seed: int) -> dict[str, Any]:
    import numpy as np

    import intrimorph as im

    if level > 0:
        diagonal = float(np.linalg.norm(b.positions.max(axis=0) - b.positions.min(axis=0)))
        noise = np.random.default_rng(seed).standard_normal(b.positions.shape)
        b = b.with_positions(b.positions + level * diagonal * noise, name="B with noise")
    start = time.perf_counter()
    common = im.correspond(a, b)
    seconds = time.perf_counter() - start
    report = common.report
    mean, p95 = quality_common.map_error(common.positions("b")[: a.vertex_count], truth.positions)
    row: dict[str, Any] = {
        "level": level, "seed": seed, "map_preimages": report.get("map_preimages"),
        "mean": mean, "p95": p95, "inverted_by_map": report.get("inverted_by_map"),
        "untangled_vertices": report.get("untangled_vertices"),
        "untangling_rounds": report.get("untangling_rounds"), "seconds": seconds,
    }  # fmt: skip
    print(f"{level:>7.0e} {seed:>4} {row['map_preimages'] or 'rigid':>10} {100 * mean:6.2f} "
          f"{100 * p95:6.2f} {row['inverted_by_map'] or 0:>8} {row['untangled_vertices'] or 0:>8} "
          f"{row['untangling_rounds'] or 0:>6} {seconds:6.1f}", flush=True)  # fmt: skip
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", default=LEVELS, help="comma-separated noise levels")
    parser.add_argument("--seeds", type=int, default=4, help="seeds per noise level")
    json_option(parser, "noisy_untangling")
    args = parser.parse_args()
    os.environ.setdefault("RAYON_NUM_THREADS", "2")
    import intrimorph as im

    # The resampled domain's deviation warning is not what is measured here.
    warnings.simplefilter("ignore", im.IntrimorphWarning)
    a, truth = im.load(DATA / A_FILE), im.load(DATA / B_FILE)
    b = quality_common.remeshed_copy(truth)
    print(f"{'noise':>7} {'seed':>4} {'points':>10} {'mean%':>6} {'p95%':>6} "
          f"{'inverted':>8} {'moved':>8} {'rounds':>6} {'s':>6}")  # fmt: skip
    rows = []
    for level in (float(x) for x in args.levels.split(",")):
        for seed in range(args.seeds if level > 0 else 1):
            rows.append(run(a, truth, b, level, seed))
    registered = sum(row["map_preimages"] == "registered" for row in rows)
    worst = max(row["p95"] for row in rows)
    print(f"{registered} of {len(rows)} runs on the registered points; worst p95 "
          f"{100 * worst:.2f} %")  # fmt: skip
    write_results(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
