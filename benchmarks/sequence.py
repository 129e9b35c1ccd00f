"""Benchmark of keyframe sequences (issue 24): a sequence through 3 and 4 cheburashka poses
against separate two-key morphs between the same consecutive keys.

Usage: python benchmarks/sequence.py [--json PATH] [--methods M,M,...]

For every interior key: the velocity jump ``|v⁺ − v⁻| / |v|`` (one-sided differences of
step 1e-4 in the sequence's t, a pair's local time scaled to it; |v| the mean of the two
speeds) of the sequence and of the two separate morphs meeting there (target: the
sequence's at most half the pairs'), and the time per frame of the sequence against a
pair's (medians of the CPU time of single evaluations, one engine thread), for every
method (default) or those given; a method that does not apply to the poses (``fag-*``:
vertices whose planes do not fix them) is listed with the reason. Needs the public
cheburashka poses (skips with the reason without them).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable

os.environ.setdefault("RAYON_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402

import intrimorph as im  # noqa: E402

from common import DATA, json_option, write_results  # noqa: E402

POSES = ("cheburashka.obj", *(f"cheburashka__cheburashka-{k}.obj" for k in ("01", "04", "08")))
STEP = 1e-4
REPEATS = 10


def velocity_jump(
    left: npt.NDArray[np.float64], key: npt.NDArray[np.float64], right: npt.NDArray[np.float64]
) -> float:
    minus, plus = (key - left) / STEP, (right - key) / STEP
    return float(np.linalg.norm(plus - minus) / np.linalg.norm(0.5 * (plus + minus)))


def per_frame(evaluates: list[Callable[[float], object]], ts: list[float]) -> list[float]:
    """Median CPU seconds (one engine thread: steadier than wall time on a shared machine)
    of one evaluation over ``ts`` for each of ``evaluates``, interleaved round by round so
    that a change of the machine's load falls on all of them alike."""
    samples: list[list[float]] = [[] for _ in evaluates]
    for _ in range(REPEATS):
        for evaluate, own in zip(evaluates, samples, strict=True):
            for t in ts:
                start = time.process_time()
                evaluate(t)
                own.append(time.process_time() - start)
    return [statistics.median(own) for own in samples]


def measure(keys: list[im.Mesh], names: list[str], method: str) -> dict[str, object]:
    start = time.perf_counter()
    sequence = im.Sequence(keys, method=method)
    plan_seconds = time.perf_counter() - start
    pairs = [im.Morph(a, b, method=method) for a, b in zip(keys, keys[1:], strict=False)]
    times = sequence.key_times
    interior = []
    for j in range(1, len(keys) - 1):
        t, key = float(times[j]), keys[j].positions
        spline = velocity_jump(sequence.evaluate(t - STEP), key, sequence.evaluate(t + STEP))
        before, after = times[j] - times[j - 1], times[j + 1] - times[j]
        separate = velocity_jump(
            pairs[j - 1].evaluate(1 - STEP / before), key, pairs[j].evaluate(STEP / after)
        )
        interior.append(
            {"key": j, "pose": names[j], "sequence_jump": spline, "pairs_jump": separate}
        )
    inner = [0.1, 0.3, 0.45, 0.6, 0.85]
    sequence_frame, pair_frame = per_frame([sequence.evaluate, pairs[0].evaluate], inner)
    return {
        "method": method,
        "poses": names,
        "vertices": keys[0].vertex_count,
        "plan_seconds": plan_seconds,
        "interior_keys": interior,
        "sequence_seconds_per_frame": sequence_frame,
        "pair_seconds_per_frame": pair_frame,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    json_option(parser, "sequence")
    parser.add_argument(
        "--methods", default=",".join(im.METHODS), help="comma-separated methods to measure"
    )
    args = parser.parse_args()
    folder = DATA / "cheburashka-poses"
    if not all((folder / name).exists() for name in POSES):
        print(f"skipped: the cheburashka poses are not in {folder} (set INTRIMORPH_TEST_DATA)")
        return 0
    meshes = [im.load(folder / name) for name in POSES]
    names = ["rest", "01", "04", "08"]
    results = []
    for count in (3, 4):
        for method in args.methods.split(","):
            try:
                results.append(measure(meshes[:count], names[:count], method))
            except im.errors.MethodNotApplicableError as error:
                print(f"{method}: {error}")
    print(
        f"{'method':<16} {'cheburashka poses':<20} {'key':>4} {'seq jump':>9} {'pairs jump':>10} "
        f"{'ratio':>6} {'ms/frame seq':>12} {'ms/frame pair':>13}"
    )
    for r in results:
        for k in r["interior_keys"]:  # type: ignore[attr-defined]
            ratio = k["sequence_jump"] / k["pairs_jump"]
            print(
                f"{r['method']:<16} {' → '.join(r['poses']):<20} {k['key']:>4} "  # type: ignore[arg-type]
                f"{k['sequence_jump']:>9.4f} {k['pairs_jump']:>10.4f} {ratio:>6.3f} "
                f"{1e3 * r['sequence_seconds_per_frame']:>12.1f} "  # type: ignore[operator]
                f"{1e3 * r['pair_seconds_per_frame']:>13.1f}"  # type: ignore[operator]
            )
    write_results(args.json, {"benchmark": "sequence", "results": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
