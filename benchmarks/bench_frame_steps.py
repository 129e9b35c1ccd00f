"""A frame of ``intrinsic`` split into its steps (issue 26), from the core's example
``intrinsic_steps`` (built here with cargo in release): per step the median and the least
time over ``--frames`` frames at distinct t, the plan's time, the memory after the inputs,
the plan and one frame, the CPU time per frame of the whole evaluations (all threads), and
a hash of three frames' bits (a reorganisation that keeps them gives the same hash).

Usage: python benchmarks/bench_frame_steps.py [--meshes cheburashka,icosphere-6]
                                              [--threads N] [--frames N] [--json PATH]

Meshes: cheburashka rest → pose 01 (skipped when the public data is absent) and the twisted
icospheres of bench_interpolators.py (icosphere-8: 1.31 M faces, about 2.7 GB). The least
time is the one a shared machine disturbs least.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_interpolators import meshes, twisted

from common import DATA, REPO, json_option, write_results


def pairs(names: set[str]):  # noqa: ANN201 - (name, a, b, faces) numpy arrays
    import numpy as np

    rest = DATA / "cheburashka-poses" / "cheburashka.obj"
    if "cheburashka" in names and rest.exists():
        import intrimorph as im

        a = im.load(rest)
        b = im.load(rest.with_name("cheburashka__cheburashka-01.obj"))
        yield "cheburashka", a.positions, b.positions, a.face_vertices.reshape(-1, 3)
    for name, vertices, faces in meshes(1_400_000):
        if name in names:
            points = np.asarray(vertices, dtype=np.float64)
            yield name, points, twisted(points), faces


def parse(text: str) -> dict[str, object]:
    """The example's lines as a row: each step's median and least milliseconds, the plan's
    seconds, the memory lines and the hash."""
    row: dict[str, object] = {"steps_ms": {}}
    for line in text.splitlines():
        words = line.split()
        if "plan" in words and line.endswith(" s"):
            row["plan_s"] = float(words[-2])
        elif line.startswith("CPU per frame"):
            row["cpu_ms_per_frame"] = float(words[-2])
        elif line.startswith("frames' hash"):
            row["hash"] = words[-1]
        elif line.endswith("GB peak"):
            row[line.split(":")[0].replace(" ", "_") + "_peak_gb"] = float(words[-3])
        elif len(words) >= 3 and words[0] != "ms":
            try:
                median, least = float(words[-2]), float(words[-1])
            except ValueError:
                continue
            row["steps_ms"][" ".join(words[:-2])] = {"median": median, "least": least}  # type: ignore[index]
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", default="cheburashka,icosphere-6")
    parser.add_argument("--threads", type=int, default=1, help="engine threads (rayon)")
    parser.add_argument("--frames", type=int, default=41)
    json_option(parser, "frame_steps")
    args = parser.parse_args()
    import numpy as np

    environment = {**os.environ, "RAYON_NUM_THREADS": str(args.threads)}
    build = ["cargo", "build", "--release", "-q", "--example", "intrinsic_steps"]
    subprocess.run(build, cwd=REPO, check=True, env=environment)
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    example = target / "release" / "examples" / "intrinsic_steps"
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for name, a, b, faces in pairs(set(args.meshes.split(","))):
            prefix = str(Path(scratch) / name)
            np.save(prefix + ".a.npy", np.ascontiguousarray(a, dtype=np.float64))
            np.save(prefix + ".b.npy", np.ascontiguousarray(b, dtype=np.float64))
            np.save(prefix + ".faces.npy", np.ascontiguousarray(faces, dtype=np.int64))
            result = subprocess.run(
                [str(example), prefix, str(args.frames)],
                capture_output=True,
                text=True,
                env=environment,
                check=True,
            )
            print(f"{name} ({len(faces)} faces, {args.threads} threads)")
            print(result.stderr + result.stdout, flush=True)
            rows.append({"mesh": name, "faces": len(faces), **parse(result.stderr + result.stdout)})
    document = {"benchmark": "frame_steps", "threads": args.threads, "frames": args.frames}
    write_results(args.json, {**document, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
