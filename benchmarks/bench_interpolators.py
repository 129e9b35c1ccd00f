"""Benchmark of the interpolators: plan time, evaluate time per frame, peak memory, and
the ratio of each to the linear vertex path measured in the same run.

Usage: python benchmarks/bench_interpolators.py [--methods two-phase,two-phase-frames]
                                                [--max-faces N] [--meshes icosphere-8]
                                                [--threads N] [--frames N] [--json PATH]

Meshes: subdivided icospheres (1.3k to 1.3M faces) and spot subdivided by Loop steps
(5.9k to 1.5M faces; skipped when the public data is absent), each against a twisted,
stretched copy of itself. Every mesh and method runs in a fresh subprocess, so peak memory
is that plan's alone: per face above the process after loading its arrays, and the whole
process's (inputs, plan and one frame's workspace; VmHWM). One engine thread by default
(RAYON_NUM_THREADS=1: the targets are per core); ``--threads 2`` shows what a second core
gives a single frame (its independent parts) and a batch of ``--frames`` frames (frames in
parallel, ``Morph.frames``). Times are medians; the per-frame CPU time (all threads) is
given too (and the plan's), since on a shared machine it varies less with the load than the
wall time. A method named ``intrinsic/off`` (or ``/on``) runs with that ``sampling``
(docs/large-meshes.md, "Sampled frames"); ``intrinsic`` alone with the default, ``auto``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from common import DATA, child_environment, json_option, write_results

CHILD = r"""
import json, statistics, sys, time
import numpy as np
import intrimorph as im
from common import high_water_bytes

prefix, (method, _, sampling) = sys.argv[1], sys.argv[2].partition("/")
repeats, frame_count = int(sys.argv[3]), int(sys.argv[4])
a_points = np.load(prefix + ".a.npy"); b_points = np.load(prefix + ".b.npy")
faces = np.load(prefix + ".faces.npy")
a = im.Mesh.from_faces(a_points, faces)
b = a.with_positions(b_points)
a.face_normals, b.face_normals  # inputs' own quantities are not the plan's cost
baseline = high_water_bytes()
start, cpu_start = time.perf_counter(), time.process_time()
morph = im.Morph(a, b, method=method, sampling=sampling or "auto")
plan, plan_cpu = time.perf_counter() - start, time.process_time() - cpu_start
out = np.empty((a.vertex_count, 3))
morph.evaluate(0.5, out)  # first call makes the workspace
peak = high_water_bytes()
times, cpu_times = [], []
for k in range(repeats):
    t = (k + 0.5) / repeats
    start, cpu_start = time.perf_counter(), time.process_time()
    morph.evaluate(t, out)
    times.append(time.perf_counter() - start)
    cpu_times.append(time.process_time() - cpu_start)
start = time.perf_counter()
morph.frames(np.linspace(0.0, 1.0, frame_count + 2)[1:-1])  # interior frames: no copied ends
throughput = frame_count / (time.perf_counter() - start)
frames_peak = high_water_bytes()  # the whole process's, the frames' workspaces and output too
metrics = morph.metrics([0.5])[0]
print(json.dumps({"plan_s": plan, "plan_cpu_s": plan_cpu, "evaluate_s": statistics.median(times),
                  "evaluate_cpu_s": statistics.median(cpu_times),
                  "frames_per_s": throughput,
                  "peak_bytes_per_face": (peak - baseline) / a.face_count,
                  "peak_bytes": peak, "frames_peak_bytes": frames_peak,
                  "finite": bool(np.isfinite(out).all()),
                  "sampling_deviation": morph.sampling_deviation,
                  "edge_error_t05": metrics["mean_edge_error"]}))
"""


def twisted(points):  # noqa: ANN001, ANN201 - numpy in, numpy out
    import numpy as np

    lo, hi = points.min(axis=0), points.max(axis=0)
    height = (points[:, 2] - lo[2]) / max(hi[2] - lo[2], 1e-12)
    angle = 1.2 * height
    x, y = points[:, 0], points[:, 1]
    return np.c_[
        x * np.cos(angle) - y * np.sin(angle),
        x * np.sin(angle) + y * np.cos(angle),
        points[:, 2] * 1.25,
    ]


def meshes(max_faces: int):  # noqa: ANN201
    import numpy as np
    import trimesh

    for subdivisions in range(3, 9):
        sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
        if len(sphere.faces) > max_faces:
            break
        yield f"icosphere-{subdivisions}", np.asarray(sphere.vertices), np.asarray(sphere.faces)
    spot = DATA / "spot" / "spot_triangulated.obj"
    if spot.exists():
        import intrimorph as im

        mesh = im.load(spot)
        vertices, faces = np.array(mesh.positions), mesh.face_vertices.reshape(-1, 3)
        for level in range(5):
            if len(faces) > max_faces:
                break
            yield f"spot-loop{level}", vertices, faces
            vertices, faces = trimesh.remesh.subdivide_loop(vertices, faces, iterations=1)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", default="two-phase,two-phase-frames,intrinsic")
    parser.add_argument("--max-faces", type=int, default=1_600_000)
    parser.add_argument(
        "--meshes", default="", help="only these meshes (comma-separated names, e.g. icosphere-8)"
    )
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--threads", type=int, default=1, help="engine threads (rayon)")
    parser.add_argument("--frames", type=int, default=30, help="frames of the throughput run")
    parser.add_argument(
        "--max-egi-faces", type=int, default=25_000, help="largest mesh fag-egi runs on"
    )
    json_option(parser, "interpolators")
    args = parser.parse_args()
    import numpy as np

    methods = ["linear", *[m for m in args.methods.split(",") if m != "linear"]]
    environment = child_environment(args.threads)
    counts = [str(args.repeats), str(args.frames)]
    rows = []
    header = (
        f"{'mesh':>14} {'faces':>8} {'method':>17} {'plan ms':>9} {'plan cpu':>9} {'eval ms':>8} "
        f"{'cpu ms':>8} {'frame/s':>8} {'B/face':>7} {'peak GB':>7} {'at end':>6} {'plan/lin':>8} "
        f"{'eval/lin':>8} {'edge err':>9}"
    )
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory() as scratch:
        selected = {m for m in args.meshes.split(",") if m}
        for name, vertices, faces in meshes(args.max_faces):
            if selected and name not in selected:
                continue
            prefix = str(Path(scratch) / name)
            np.save(prefix + ".a.npy", np.ascontiguousarray(vertices, dtype=np.float64))
            np.save(prefix + ".b.npy", twisted(np.asarray(vertices, dtype=np.float64)))
            np.save(prefix + ".faces.npy", np.ascontiguousarray(faces, dtype=np.int64))
            linear = None
            for method in methods:
                if method == "fag-egi" and len(faces) > args.max_egi_faces:
                    continue  # seconds to minutes per frame: one factorisation per iteration
                result = subprocess.run(
                    [sys.executable, "-c", CHILD, prefix, method, *counts],
                    capture_output=True,
                    text=True,
                    env=environment,
                )
                if result.returncode != 0 and "does not apply" in result.stderr:
                    reason = result.stderr.strip().splitlines()[-1].split(": ", 1)[-1]
                    print(f"{name:>14} {len(faces):>8} {method:>17}  n/a: {reason[:60]}")
                    rows.append({"mesh": name, "faces": len(faces), "method": method,
                                 "not_applicable": reason})  # fmt: skip
                    continue
                result.check_returncode()
                row = {
                    "mesh": name,
                    "faces": len(faces),
                    "method": method,
                    **json.loads(result.stdout),
                }
                if method == "linear":
                    linear = row
                row["plan_ratio_to_linear"] = row["plan_s"] / linear["plan_s"]
                row["evaluate_ratio_to_linear"] = row["evaluate_s"] / linear["evaluate_s"]
                rows.append(row)
                print(
                    f"{name:>14} {row['faces']:>8} {method:>17} {row['plan_s'] * 1e3:>9.1f} "
                    f"{row['plan_cpu_s'] * 1e3:>9.1f} "
                    f"{row['evaluate_s'] * 1e3:>8.2f} {row['evaluate_cpu_s'] * 1e3:>8.2f} "
                    f"{row['frames_per_s']:>8.1f} {row['peak_bytes_per_face']:>7.0f} "
                    f"{row['peak_bytes'] / 1e9:>7.2f} {row['frames_peak_bytes'] / 1e9:>6.2f} "
                    f"{row['plan_ratio_to_linear']:>8.1f} "
                    f"{row['evaluate_ratio_to_linear']:>8.1f} "
                    f"{100 * row['edge_error_t05']:>8.3f}%",
                    flush=True,
                )
    document = {"benchmark": "interpolators", "threads": args.threads, "frames": args.frames}
    write_results(args.json, {**document, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
