"""Benchmark of batches on Dask: 20 jobs (cheburashka rest → 3 poses and SMPL man →
woman, intrinsic and linear, 30 frames each, repeated to 20) run one after another in
this process (no Dask), on a LocalCluster of 1 worker and of 2 workers, all in the same
run, one engine thread per job. Reports the speed-up of 2 workers over the serial run
(cluster start included and excluded) and the overhead per job: (1-worker batch −
serial) / jobs, cluster start excluded. Median of 3 runs each.

Usage: python benchmarks/bench_batch.py [--repeats N] [--json PATH]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from common import DATA, json_option, write_results


def jobs() -> list:
    from intrimorph.batching import Job

    rest = str(DATA / "cheburashka-poses" / "cheburashka.obj")
    pairs = [
        (rest, str(DATA / "cheburashka-poses" / f"cheburashka__cheburashka-{p}.obj"))
        for p in ("01", "04", "08")
    ]
    pairs.append((str(DATA / "smpl-man-woman" / "human_man.obj"),
                  str(DATA / "smpl-man-woman" / "human_woman.obj")))  # fmt: skip
    out = []
    k = 0
    while len(out) < 20:
        a, b = pairs[k % len(pairs)]
        method = ("intrinsic", "linear")[(k // len(pairs)) % 2]
        out.append(Job(f"job{k:02d}", a, b, method=method, frames=30))
        k += 1
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    json_option(parser, "batch")
    args = parser.parse_args()
    os.environ["RAYON_NUM_THREADS"] = "1"
    from intrimorph.batching import batch, local_client, run_serially

    job_list = jobs()
    timings: dict[str, list[float]] = {"serial": [], "1 worker": [], "2 workers": []}
    starts: dict[str, list[float]] = {"1 worker": [], "2 workers": []}
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            run_serially(job_list, Path(folder) / "serial")
            timings["serial"].append(time.perf_counter() - start)
            for workers, label in ((1, "1 worker"), (2, "2 workers")):
                start = time.perf_counter()
                with local_client(workers) as client:
                    client.wait_for_workers(workers)
                    started = time.perf_counter()
                    # This machine's cluster: the workers write their outputs themselves.
                    summary = batch(
                        job_list, Path(folder) / label, client=client, shared_filesystem=True
                    )
                    finished = time.perf_counter()
                assert summary.status_counts() == {"done": len(job_list)}, summary.status_counts()
                starts[label].append(started - start)
                timings[label].append(finished - started)
    serial = statistics.median(timings["serial"])
    one = statistics.median(timings["1 worker"])
    two = statistics.median(timings["2 workers"])
    start_two = statistics.median(starts["2 workers"])
    result = {
        "jobs": len(job_list),
        "serial_s": serial,
        "one_worker_s": one,
        "two_workers_s": two,
        "cluster_start_s": start_two,
        "speedup_two_workers": serial / two,
        "speedup_two_workers_with_start": serial / (two + start_two),
        "overhead_per_job_s": (one - serial) / len(job_list),
        "runs": timings,
    }
    print(f"{'run':>12} {'median s':>9}")
    for label, values in timings.items():
        print(f"{label:>12} {statistics.median(values):>9.2f}")
    print(
        f"speed-up of 2 workers: {result['speedup_two_workers']:.2f}× "
        f"({result['speedup_two_workers_with_start']:.2f}× with the cluster's start, "
        f"{start_two:.2f} s); overhead per job {result['overhead_per_job_s'] * 1000:.0f} ms"
    )
    write_results(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
