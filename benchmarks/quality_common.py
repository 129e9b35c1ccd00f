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
after a rigid fit, over the diagonal, and the volume ratio): issue 22 part 2's measure,
on the overlay (the earlier rows) and on the default domain (the denser input resampled,
docs/different-connectivity.md §4.3), where it adds the shape distance (each in-between
vertex's distance to the one-to-one in-between's surface after the same fit, mean and
p95 over the diagonal) and the self-intersecting face pairs against `linear`'s.

The mode ``domain`` (first, the default) morphs the resampled domain; for the pairs of one
shape (spot quads-tris, spot-remeshed: spot → its Loop subdivision simplified back to
spot's size) it adds the in-betweens' mean distance to spot's surface over its diagonal.

Usage: python benchmarks/quality_common.py [--json PATH]
       [--modes domain,exact,0.05,0.2,compact] [--truth-only]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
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
    result.append(("spot-remeshed", triangles, remeshed_copy(triangles)))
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


def remeshed_copy(mesh: Any) -> Any:
    """Another meshing of ``mesh``'s surface (first used on spot): Loop-subdivided once,
    simplified back to its faces (quadric error), every vertex then moved onto its nearest
    point of ``mesh``; named after its file ("human_man remeshed"). The tests' copy is
    tests/conftest.py's ``loop_remeshed`` (benchmarks cannot import the tests)."""
    import trimesh

    import intrimorph as im

    vertices, faces = trimesh.remesh.subdivide_loop(
        mesh.positions, mesh.face_vertices.reshape(-1, 3), iterations=1
    )
    simplified, _ = im.simplify(im.Mesh.from_faces(vertices, faces), faces=mesh.face_count)
    from intrimorph.domain import closest_points

    on_surface = closest_points(simplified.positions, mesh)
    return simplified.with_positions(on_surface, name=f"{Path(mesh.name).stem} remeshed")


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

    snap = None if mode in ("exact", "domain") else 1.0 if mode == "compact" else float(mode)
    start = time.perf_counter()
    common = im.correspond(a, b, snap=snap, domain="resampled" if mode == "domain" else "overlay")
    seconds = time.perf_counter() - start
    domain = common.domain
    row: dict[str, Any] = {
        "pair": name,
        "mode": mode,
        "m_vertices": domain.at_a.vertex_count if domain else common.report["vertices"],
        "m_triangles": domain.at_a.face_count if domain else common.report["faces"],
        "seconds": seconds,
        "displacement": displacement(a, b, common.correspondence) if "quads" in name else None,
    }
    if domain is not None:
        keys = ("domain_side", "deviation_mean", "deviation_max", "corners_met", "corners_missed")
        row.update({key: common.report[key] for key in keys})
    for method in METHODS:
        if domain is not None:
            morph = im.Morph(*domain.pair(), method=method)
        elif snap is None:
            morph = im.Morph(*common.correspondence.one_to_one_pair(), method=method)
        else:
            morph = im.Morph.general(common.correspondence, method=method)
        frames = morph.frames(list(TIMES))
        metrics = morph.metrics(list(TIMES), frames)
        row[method] = [(m["volume_ratio"], m["mean_edge_error"]) for m in metrics]
        if domain is not None and name.startswith("spot") and name != "spot-sphere":
            row[f"{method}_on_spot"] = [surface_distance(frame, a) for frame in frames]
    return row


def surface_distance(points: Any, surface: Any) -> float:
    """Mean distance of ``points`` to ``surface`` (a mesh), over its diagonal."""
    import numpy as np

    lower, upper = surface.bounding_box
    return float(closest_distances(points, surface).mean() / np.linalg.norm(upper - lower))


def diagonal_of(mesh: Any) -> float:
    """The diagonal of ``mesh``'s bounding box."""
    import numpy as np

    lower, upper = mesh.bounding_box
    return float(np.linalg.norm(upper - lower))


def closest_distances(points: Any, surface: Any) -> Any:
    """Each point's distance to ``surface`` (a mesh)."""
    import numpy as np

    from intrimorph.domain import closest_points

    return np.linalg.norm(closest_points(points, surface) - points, axis=1)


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


def rigid_fit(moving: Any, fixed: Any) -> Any:
    """The best rigid motion of the rows of ``moving`` onto ``fixed``, as a function."""
    import numpy as np

    mc, fc = moving.mean(axis=0), fixed.mean(axis=0)
    u, _, vt = np.linalg.svd((moving - mc).T @ (fixed - fc))
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    rotation = (u @ np.diag([1.0, 1.0, d]) @ vt).T
    return lambda points: (points - mc) @ rotation.T + fc


def fitted_distance(moving: Any, fixed: Any) -> Any:
    """Each row's distance from ``fixed`` after the best rigid motion of ``moving``."""
    import numpy as np

    return np.linalg.norm(rigid_fit(moving, fixed)(moving) - fixed, axis=1)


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


def a_vertices_in_domain(a: Any, common: Any) -> Any:
    """(V_A, D) weights: each A vertex as a combination of the resampled domain's vertices
    (itself when the domain is A's; through the overlay's point on B when it is B's)."""
    import numpy as np
    from scipy.sparse import csr_matrix

    domain, n = common.domain, a.vertex_count
    if domain.side == "a":
        return csr_matrix((np.ones(n), (np.arange(n), np.arange(n))), shape=(n, n))
    b = common.correspondence.b
    offsets, corners = b.face_offsets, b.face_vertices
    rows, columns, values = [], [], []
    for row, point in enumerate(common.correspondence.to_a):
        if point[0] != "vertex":
            continue
        target = common.correspondence.to_b[row]
        if target[0] == "vertex":
            pairs = [(target[1], 1.0)]
        elif target[0] == "edge":
            pairs = [(target[1], 1.0 - target[3]), (target[2], target[3])]
        else:
            face = corners[offsets[target[1]] : offsets[target[1] + 1]]
            pairs = list(zip(face.tolist(), target[2], strict=True))
        for vertex, weight in pairs:
            rows.append(point[1])
            columns.append(vertex)
            values.append(weight)
    return csr_matrix((values, (rows, columns)), shape=(n, b.vertex_count))


def domain_reconstruction(a: Any, truth: Any, common: Any) -> dict[str, Any]:
    """Issue 22 part 2 on the resampled domain: each method against the one-to-one morph
    A → original B at the same t: (i) A's vertices (located in the domain) after a rigid
    fit, (ii) every in-between vertex's distance to the one-to-one in-between's surface
    after the same fit, both mean and p95 over the diagonal, the volume ratio and the
    self-intersecting face pairs, beside the one-to-one morph's own."""
    import numpy as np

    import intrimorph as im

    lower, upper = truth.bounding_box
    diagonal = float(np.linalg.norm(upper - lower))
    located = a_vertices_in_domain(a, common)
    result: dict[str, Any] = {}
    for method in RECONSTRUCTION_METHODS:
        start = time.perf_counter()
        reference = im.Morph(a, truth, method=method)
        morph = im.Morph(*common.domain.pair(), method=method)
        expected, frames = reference.frames(list(TIMES)), morph.frames(list(TIMES))
        metrics = morph.metrics(list(TIMES), frames, self_intersections=True)
        seconds = time.perf_counter() - start
        one_to_one = reference.metrics(list(TIMES), expected, self_intersections=True)
        cells = []
        for k, t in enumerate(TIMES):
            mine = located @ frames[k]
            fit = rigid_fit(mine, expected[k])
            distance = np.linalg.norm(fit(mine) - expected[k], axis=1) / diagonal
            shape = closest_distances(fit(frames[k]), a.with_positions(expected[k])) / diagonal
            volume = morph.a.with_positions(frames[k]).volume
            reference_volume = a.with_positions(expected[k]).volume
            cells.append({"t": t, "mean": float(distance.mean()),
                          "p95": float(np.percentile(distance, 95)),
                          "shape_mean": float(shape.mean()),
                          "shape_p95": float(np.percentile(shape, 95)),
                          "volume_ratio": volume / reference_volume,
                          "self_intersections": metrics[k]["self_intersections"],
                          "one_to_one_self_intersections":
                              one_to_one[k]["self_intersections"]})  # fmt: skip
        result[method] = {"frames": cells, "seconds": seconds}
        line = " ".join(
            f"{100 * c['mean']:.2f}/{100 * c['p95']:.2f}|{100 * c['shape_mean']:.2f}/"
            f"{100 * c['shape_p95']:.2f}/{c['volume_ratio']:.3f}/{c['self_intersections']}"
            f"({c['one_to_one_self_intersections']})"
            for c in cells
        )
        print(f"{'domain':>12} {method:>16}  t=.25 .5 .75 vertex mean%/p95% | shape "
              f"mean%/p95%/volume/self-int(one-to-one's): {line}", flush=True)  # fmt: skip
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
            common = im.correspond(
                a, b, automatic=automatic, domain=None if automatic else "overlay"
            )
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
                domain_keys = ("domain_side", "domain_vertices", "deviation_mean",
                               "deviation_max", "corners_met", "corners_missed",
                               "turned_triangles", "far_crossings_overlay", "far_crossings",
                               "domain_seconds")  # fmt: skip
                row.update({key: report[key] for key in domain_keys})
                far_end = common.domain.at_b if report["domain_side"] == "a" else common.domain.at_a
                own = {"a": len(a.self_intersections()), "b": len(b.self_intersections()),
                       "truth": len(truth.self_intersections())}  # fmt: skip
                true_deviation = closest_distances(b.positions, far_end) / diagonal_of(b)
                row.update({"own_self_intersections": own,
                            "true_deviation_mean": float(true_deviation.mean()),
                            "true_deviation_max": float(true_deviation.max())})  # fmt: skip
                print(f"{'domain':>12} {report['domain_side']}'s connectivity, "
                      f"{report['domain_vertices']} vertices, far end within "
                      f"{100 * report['deviation_mean']:.2f}/{100 * report['deviation_max']:.2f} "
                      f"% mean/max (B's vertices' nearest: {100 * true_deviation.mean():.2f}/"
                      f"{100 * true_deviation.max():.2f} %), {report['corners_met']} far "
                      f"vertices met, self-intersecting pairs: far end "
                      f"{report['far_crossings']} (overlay's points "
                      f"{report['far_crossings_overlay']}), A {own['a']}, B {own['b']}, "
                      f"original B {own['truth']} ({report['domain_seconds']:.2f} s)",
                      flush=True)  # fmt: skip
                row["domain_reconstruction"] = domain_reconstruction(a, truth, common)
            rows.append(row)
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", default="domain,exact,0.05,0.2,compact")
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
            if mode == "domain":
                on_spot = " ".join(
                    f"{method} " + " ".join(f"{100 * d:.3f}" for d in row[f"{method}_on_spot"])
                    for method in METHODS
                    if f"{method}_on_spot" in row
                )
                print(f"{'':>16} {row['domain_side']}'s connectivity, far end "
                      f"{100 * row['deviation_mean']:.3f}/{100 * row['deviation_max']:.3f} % "
                      f"mean/max, {row['corners_met']} met; mean % distance to spot's "
                      f"surface t=.25 .5 .75: {on_spot or '-'}", flush=True)  # fmt: skip
    rows += truth_rows()
    write_results(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
