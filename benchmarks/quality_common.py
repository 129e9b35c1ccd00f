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
map, of that map refined by registering A onto B, of the whole automatic pipeline (A's
vertices through the common mesh built through the map) and of the rigid alignment
without the map, with the map's confidence, what the untangling did and the times; then,
on the automatic common mesh, each of `linear`, `dg-blend` and `intrinsic` against the
one-to-one morph A → original B at t = .25/.5/.75 (mean and p95 distance of A's vertices
after a rigid fit, over the diagonal, and the volume ratio): issue 22 part 2's measure.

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


RECONSTRUCTION_METHODS = ("linear", "dg-blend", "intrinsic")


def fitted_distance(moving: Any, fixed: Any) -> Any:
    """Each row's distance from ``fixed`` after the best rigid motion of ``moving``."""
    import numpy as np

    mc, fc = moving.mean(axis=0), fixed.mean(axis=0)
    u, _, vt = np.linalg.svd((moving - mc).T @ (fixed - fc))
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    rotation = (u @ np.diag([1.0, 1.0, d]) @ vt).T
    return np.linalg.norm((moving - mc) @ rotation.T + fc - fixed, axis=1)


def reconstruction(a: Any, truth: Any, common: Any) -> dict[str, Any]:
    """Issue 22 part 2: each method's in-betweens on the common mesh against the
    one-to-one morph A → original B at the same t: the mean and p95 distance of A's
    vertices (M's first rows) after a rigid fit, over the diagonal, and the volume ratio."""
    import numpy as np

    import intrimorph as im

    lower, upper = truth.bounding_box
    diagonal = float(np.linalg.norm(upper - lower))
    n = a.vertex_count
    result: dict[str, Any] = {}
    for method in RECONSTRUCTION_METHODS:
        start = time.perf_counter()
        reference = im.Morph(a, truth, method=method)
        morph = im.Morph(*common.correspondence.one_to_one_pair(), method=method)
        expected, frames = reference.frames(list(TIMES)), morph.frames(list(TIMES))
        cells = []
        for k, t in enumerate(TIMES):
            distance = fitted_distance(frames[k][:n], expected[k]) / diagonal
            volume = im.Mesh.from_faces(frames[k], common.faces).volume
            reference_volume = a.with_positions(expected[k]).volume
            cells.append({"t": t, "mean": float(distance.mean()),
                          "p95": float(np.percentile(distance, 95)),
                          "volume_ratio": volume / reference_volume})  # fmt: skip
        result[method] = {"frames": cells, "seconds": time.perf_counter() - start}
        line = " ".join(
            f"{100 * c['mean']:.2f}/{100 * c['p95']:.2f}/{c['volume_ratio']:.3f}" for c in cells
        )
        print(f"{'':>12} {method:>16}  t=.25 .5 .75 mean%/p95%/volume: {line}", flush=True)
    return result


def truth_rows() -> list[dict[str, Any]]:
    """The map errors and times on the truth cases (skipped when the data is absent): the
    functional map's vertex map alone, the common mesh through it (automatic), and the
    common mesh of the rigid alignment (no map) for reference."""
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
              f"  confidence {mapped.confidence:.2f} (functional map alone; the time "
              "includes the registration)", flush=True)  # fmt: skip
        mean, p95 = map_error(b.positions[mapped.vertex_map], truth.positions)
        rows.append({"case": name, "step": "registered", "mean": mean, "p95": p95})
        print(f"{name:>12} {'registered':>9} {100 * mean:6.2f} {100 * p95:6.2f} {'':>6}"
              "  A registered onto B, seeded by the map", flush=True)  # fmt: skip
        for step, automatic in (("pipeline", True), ("rigid", False)):
            start = time.perf_counter()
            common = im.correspond(a, b, automatic=automatic)
            seconds = time.perf_counter() - start
            report = common.report
            mean, p95 = map_error(common.positions("b")[: a.vertex_count], truth.positions)
            row = {"case": name, "step": step, "mean": mean, "p95": p95, "seconds": seconds,
                   "m_vertices": report["vertices"]}  # fmt: skip
            notes = f"M {report['vertices']} vertices"
            if automatic:
                keys = ("map_seconds", "map_used", "inverted_by_map", "untangled_vertices",
                        "restored_vertices", "embedding_seconds", "overlay_seconds")  # fmt: skip
                row.update({key: report.get(key) for key in keys})
                notes += (
                    f", map {report['map_seconds']:.1f} s (used: {report['map_used']}), "
                    f"{report.get('inverted_by_map')} B triangles inverted by it, "
                    f"{report.get('untangled_vertices')} vertices untangled "
                    f"({report.get('restored_vertices')} back on the map)"
                )
            print(f"{name:>12} {step:>9} {100 * mean:6.2f} {100 * p95:6.2f} {seconds:6.1f}"
                  f"  {notes}", flush=True)  # fmt: skip
            if automatic:
                row["reconstruction"] = reconstruction(a, truth, common)
            rows.append(row)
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
