"""Quality of morphs between meshes of different connectivity, for each mode of the
common mesh (exact overlay, snapped within ε, compact): M's size and build time, the
known-truth displacement where the ideal map is the identity (spot's quads against its
triangles share vertex positions: how far each A vertex's point on B is from itself, in
mean edge lengths), and the volume ratio to the lerp of the end volumes and the mean
relative edge-length error at t = 0.25, 0.5, 0.75 for `linear`, `intrinsic` and
`two-phase-frames`.

Pairs: spot's quads ↔ its triangles, spot ↔ an icosphere of the same area, and, when
gpytoolbox is installed (it is not a dependency), the SMPL man ↔ a remeshed woman.

Then, for each shared truth case of issue 22 (cheburashka rest pose → pose 01 remeshed,
SMPL man → woman remeshed; the true image of A's vertex i is the original B's vertex i),
the map error (mean, p95, over B's bounding-box diagonal) of the functional map's vertex
map and of the whole automatic pipeline (A's vertices through the common mesh), with
the map's confidence, the landmarks the pipeline took and the times.

Usage: python benchmarks/quality_common.py [--json PATH] [--modes exact,0.05,0.2,compact]
       [--truth-only]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

from common import DATA, json_option, write_results

TIMES = (0.25, 0.5, 0.75)
METHODS = ("linear", "intrinsic", "two-phase-frames")


def pairs() -> list[tuple[str, Any, Any]]:
    import numpy as np
    import trimesh

    import intrimorph as im

    spot = DATA / "spot"
    quads = im.load(spot / "spot_quadrangulated.obj")
    triangles = im.load(spot / "spot_triangulated.obj")
    result = [("spot quads-tris", quads, triangles)]
    sphere = trimesh.creation.icosphere(subdivisions=4)
    scale = np.sqrt(triangles.surface_area / sphere.area)
    ball = im.Mesh.from_faces(sphere.vertices * scale, sphere.faces, name="icosphere-4")
    result.append(("spot-sphere", triangles, ball))
    smpl = DATA / "smpl-man-woman"
    try:
        import gpytoolbox
    except ImportError:
        return result
    man, woman = im.load(smpl / "human_man.obj"), im.load(smpl / "human_woman.obj")
    faces = woman.face_vertices.reshape(-1, 3)
    edges = np.linalg.norm(woman.positions[faces[:, 1]] - woman.positions[faces[:, 0]], axis=1)
    vertices, remeshed = gpytoolbox.remesh_botsch(
        woman.positions.copy(), faces.astype(np.int32), 10, 1.4 * float(edges.mean())
    )
    result.append(("smpl man-woman'", man, im.Mesh.from_faces(vertices, remeshed)))
    return result


def displacement(a: Any, b: Any, correspondence: Any) -> float:
    """Mean distance of A's vertices from their points on B, in mean edge lengths."""
    import numpy as np

    on_a, on_b = correspondence.positions("a"), correspondence.positions("b")
    mine = {tuple(p): k for k, p in enumerate(on_a)}
    index = np.array([mine[tuple(p)] for p in a.positions])
    distance = np.linalg.norm(on_b[index] - a.positions, axis=1)
    faces = a.faces
    edges = [np.linalg.norm(a.positions[f[k]] - a.positions[f[k - 1]]) for f in faces
             for k in range(len(f))]  # fmt: skip
    return float(distance.mean() / np.mean(edges))


def run(name: str, a: Any, b: Any, mode: str) -> dict[str, Any]:
    import intrimorph as im

    snap = None if mode == "exact" else 1.0 if mode == "compact" else float(mode)
    start = time.perf_counter()
    common = im.correspond(a, b, snap=snap)
    seconds = time.perf_counter() - start
    row: dict[str, Any] = {
        "pair": name,
        "mode": mode,
        "m_vertices": common.report["vertices"],
        "m_triangles": common.report["faces"],
        "seconds": seconds,
        "displacement": displacement(a, b, common.correspondence) if "quads" in name else None,
    }
    for method in METHODS:
        if snap is None:
            morph = im.Morph(*common.correspondence.one_to_one_pair(), method=method)
        else:
            morph = im.Morph.general(common.correspondence, method=method)
        metrics = morph.metrics(list(TIMES))
        row[method] = [(m["volume_ratio"], m["mean_edge_error"]) for m in metrics]
    return row


TRUTH_CASES = {
    "cheburashka": (
        "cheburashka-poses/cheburashka.obj",
        "remeshed/cheburashka-01_remeshed.obj",
        "cheburashka-poses/cheburashka__cheburashka-01.obj",
    ),
    "smpl": (
        "smpl-man-woman/human_man.obj",
        "remeshed/human_woman_remeshed.obj",
        "smpl-man-woman/human_woman.obj",
    ),
}


def map_error(images: Any, truth: Any) -> tuple[float, float]:
    """Mean and 95th percentile of |image − truth| over the truth's diagonal."""
    import numpy as np

    diagonal = float(np.linalg.norm(truth.max(axis=0) - truth.min(axis=0)))
    error = np.linalg.norm(images - truth, axis=1) / diagonal
    return float(error.mean()), float(np.percentile(error, 95))


def truth_rows() -> list[dict[str, Any]]:
    """The map errors and times on the truth cases (skipped when the data is absent)."""
    import intrimorph as im
    from intrimorph import functional_map

    rows = []
    print(f"{'truth case':>12} {'step':>9} {'mean%':>6} {'p95%':>6} {'s':>6}  notes")
    for name, files in TRUTH_CASES.items():
        if not all((DATA / f).exists() for f in files):
            print(f"{name:>12} skipped: {DATA} lacks {files}")
            continue
        a, b, truth = (im.load(DATA / f) for f in files)
        start = time.perf_counter()
        mapped = functional_map.pose_map(a, b)
        map_seconds = time.perf_counter() - start
        mean, p95 = map_error(b.positions[mapped.forward], truth.positions)
        rows.append({"case": name, "step": "vertex map", "mean": mean, "p95": p95,
                     "seconds": map_seconds, "confidence": mapped.confidence})  # fmt: skip
        print(f"{name:>12} {'map':>9} {100 * mean:6.2f} {100 * p95:6.2f} {map_seconds:6.1f}"
              f"  confidence {mapped.confidence:.2f}", flush=True)  # fmt: skip
        start = time.perf_counter()
        common = im.correspond(a, b)
        seconds = time.perf_counter() - start
        mean, p95 = map_error(common.positions("b")[: a.vertex_count], truth.positions)
        landmarks = len(common.report.get("landmarks", []))
        rows.append({"case": name, "step": "pipeline", "mean": mean, "p95": p95,
                     "seconds": seconds, "landmarks": landmarks})  # fmt: skip
        print(f"{name:>12} {'pipeline':>9} {100 * mean:6.2f} {100 * p95:6.2f} {seconds:6.1f}"
              f"  {landmarks} landmarks, map {common.report.get('map_seconds', 0):.1f} s",
              flush=True)  # fmt: skip
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", default="exact,0.05,0.2,compact")
    parser.add_argument("--truth-only", action="store_true", help="only the truth cases")
    json_option(parser, "quality_common")
    args = parser.parse_args()
    os.environ.setdefault("RAYON_NUM_THREADS", "2")
    rows: list[dict[str, Any]] = []
    if args.truth_only:
        write_results(args.json, truth_rows())
        return 0
    header = f"{'pair':>16} {'mode':>8} {'V_M':>7} {'s':>5} {'disp':>5}"
    for method in METHODS:
        header += f" | {method + ' vol/edge% t=.25 .5 .75':>44}"
    print(header)
    for name, a, b in pairs():
        for mode in args.modes.split(","):
            row = run(name, a, b, mode)
            rows.append(row)
            line = f"{name:>16} {mode:>8} {row['m_vertices']:>7} {row['seconds']:>5.2f} "
            line += f"{row['displacement']:>5.3f}" if row["displacement"] is not None else " " * 5
            for method in METHODS:
                cells = " ".join(f"{v:.3f}/{100 * e:.2f}" for v, e in row[method])
                line += f" | {cells:>44}"
            print(line, flush=True)
    rows += truth_rows()
    write_results(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
