"""How far ``intrinsic``'s sampled frames are from its reconstructed ones (issue 26,
docs/large-meshes.md "Sampled frames"): per pair, what the plan kept (the intervals between
its samples, or ``reconstructed`` where its estimate was beyond the tolerance), its
estimate, and — against the same pair with ``sampling="off"`` at t = 0.03, 0.1, 0.25, 0.5,
0.61, 0.75, 0.9, 0.97 — the vertices' mean and largest distance over the keys' size (the
plan's measure: twice a vertex's largest distance from their mean) and the
largest relative change of the mean edge error. ``sampling="on"`` throughout, so that the
smaller pairs are sampled too.

Pairs: twisted icospheres (as ``bench_interpolators.py`` twists them) of 10 k and 41 k
vertices and by 3 rad, the cheburashka rest pose → poses 01, 04, 08 and SMPL man → woman
(public data; skipped when absent) as they are and Loop-subdivided once.

Usage: python benchmarks/sampling.py [--pairs NAME,NAME] [--json PATH]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from typing import Any

from common import DATA, json_option, write_results

TIMES = (0.03, 0.1, 0.25, 0.5, 0.61, 0.75, 0.9, 0.97)
REST = "cheburashka-poses/cheburashka.obj"
POSES = {
    **{f"cheb{k}": (REST, f"cheburashka-poses/cheburashka__cheburashka-{k}.obj")
       for k in ("01", "04", "08")},
    "smpl": ("smpl-man-woman/human_man.obj", "smpl-man-woman/human_woman.obj"),
}  # fmt: skip


def pairs() -> Iterator[tuple[str, Any, Any]]:
    import numpy as np
    import trimesh
    from bench_interpolators import twisted

    import intrimorph as im

    for subdivisions, twist in ((5, 1.2), (6, 1.2), (5, 2.5)):
        sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
        points = np.asarray(sphere.vertices)
        a = im.Mesh.from_faces(points, np.asarray(sphere.faces))
        b = a.with_positions(twisted(points) if twist == 1.2 else _twisted_by(points, twist))
        yield f"icosphere-{subdivisions} twist {twist}", a, b
    for name, (path_a, path_b) in POSES.items():
        if not (DATA / path_a).exists():
            print(f"{name}: skipped, no {path_a}", file=sys.stderr)
            continue
        a, b = im.load(DATA / path_a), im.load(DATA / path_b)
        yield name, a, b
        vertices, faces = trimesh.remesh.subdivide_loop(a.positions, a.triangles, iterations=1)
        moved, _ = trimesh.remesh.subdivide_loop(b.positions, a.triangles, iterations=1)
        finer = im.Mesh.from_faces(vertices, faces)
        yield f"{name} ×4", finer, finer.with_positions(moved)


def _twisted_by(points: Any, twist: float) -> Any:
    import numpy as np

    height = (points[:, 2] - points[:, 2].min()) / np.ptp(points[:, 2])
    angle = twist * height
    x, y = points[:, 0], points[:, 1]
    return np.c_[x * np.cos(angle) - y * np.sin(angle), x * np.sin(angle) + y * np.cos(angle),
                 1.25 * points[:, 2]]  # fmt: skip


def measure(a: Any, b: Any) -> dict[str, Any]:
    import numpy as np

    import intrimorph as im

    sampled = im.Morph(a, b, sampling="on")
    row: dict[str, Any] = {"vertices": a.vertex_count, "sampling": sampled.sampling}
    if sampled.sampling is None:
        return row
    reconstructed = im.Morph(a, b, sampling="off")
    # The plan's own measure of size: twice a key's vertex's largest distance from its mean.
    size = max(2 * float(np.linalg.norm(m.positions - m.positions.mean(axis=0), axis=1).max())
               for m in (a, b))  # fmt: skip
    frames, exact = sampled.frames(TIMES), reconstructed.frames(TIMES)
    distance = np.linalg.norm(frames - exact, axis=2) / size
    errors = zip(sampled.metrics(TIMES, frames), reconstructed.metrics(TIMES, exact), strict=True)
    change = max(abs(s["mean_edge_error"] / r["mean_edge_error"] - 1) for s, r in errors)
    row.update(mean=float(distance.mean()), largest=float(distance.max()), edge_error=change)
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", default="", help="only these pairs (names as printed)")
    json_option(parser, "sampling")
    args = parser.parse_args()
    wanted = {p for p in args.pairs.split(",") if p}
    header = (
        f"{'pair':>26} {'vertices':>8} {'kept':>13} {'estimate':>9} {'mean':>9} {'largest':>9} "
        f"{'edge err':>9}"
    )
    print(header)
    print("-" * len(header))
    rows = []
    for name, a, b in pairs():
        if wanted and name not in wanted:
            continue
        row = {"pair": name, **measure(a, b)}
        rows.append(row)
        kept = row["sampling"]
        if kept is None:
            print(f"{name:>26} {row['vertices']:>8} {'reconstructed':>13}", flush=True)
            continue
        print(
            f"{name:>26} {row['vertices']:>8} {kept['intervals']:>4} intervals "
            f"{kept['deviation']:>9.2e} {row['mean']:>9.2e} {row['largest']:>9.2e} "
            f"{row['edge_error']:>9.1e}",
            flush=True,
        )
    write_results(args.json, {"benchmark": "sampling", "times": list(TIMES), "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
