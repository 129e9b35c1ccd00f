"""Issue 22's "hidden pairs of the same kind": truth cases made like the shared ones, run
through the whole default pipeline (``im.correspond``: the automatic map, the common mesh
through it, the resampled domain).

Pairs: cheburashka's rest pose → pose 04 and → pose 08 (shared data cheburashka-poses/),
the SMPL woman → the man (the shared case's reverse direction) and spot → spot, each B
isotropically remeshed so that no vertex is shared: gpytoolbox's ``remesh_botsch`` when it
is installed (a benchmark-only dependency, never the package's), otherwise a Loop
subdivision simplified back to B's size with the project's simplifier and projected onto
B. The truth of A's vertex i is vertex i of the original B.

Per pair: the map error (|image of A's vertex i − original B's vertex i| over the original
B's diagonal, mean and p95), the map's confidence, the time, the share of A's vertices off
by more than 5 % and where they are (the centroid of those vertices in A's bounding box, 0
to 1 per axis, and the share whose image is nearer the truth's mirror image across A's
plane x = centre than the truth itself: a left-right swap); then the default domain's
``intrinsic`` against the one-to-one morph A → original B at t = .25/.5/.75 (shape
distance mean/p95 over the diagonal and the volume ratio; quality_common.py's measure,
imported, not copied), after the domain's far end: its self-intersecting face pairs beside
the remeshed B's and the original B's own; `linear` on the domain beside it (its
self-intersecting pairs are issue 22's bound), then both methods' self-intersecting pairs
at t = .05, .10, …, .95 (the contact step's plan samples k / 8 and 1 / 16, 15 / 16: most
of these lie between) and the time of a frame of `intrinsic` on the domain at those t
(median and least). With ``--pose-pair`` also bench_common.py's 10 k cheburashka pose pair
(issue 22's frame-time size: 10 k vertices).

Usage: python benchmarks/hidden_pairs.py [--json PATH] [--pairs NAME,NAME] [--pose-pair]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Any

import quality_common

from common import DATA, json_option, write_results

#: A → B (remeshed here), the truth being the original B.
PAIRS = {
    "cheburashka 04": ("cheburashka-poses/cheburashka.obj",
                       "cheburashka-poses/cheburashka__cheburashka-04.obj"),
    "cheburashka 08": ("cheburashka-poses/cheburashka.obj",
                       "cheburashka-poses/cheburashka__cheburashka-08.obj"),
    "smpl woman-man'": ("smpl-man-woman/human_woman.obj", "smpl-man-woman/human_man.obj"),
    "spot-spot'": ("spot/spot_triangulated.obj", "spot/spot_triangulated.obj"),
}  # fmt: skip

#: Beyond this share of the diagonal an A vertex's image is a gross error.
GROSS = 0.05

#: The in-betweens whose self-intersections and frame times are measured.
DENSE_TIMES = tuple(round(0.05 * k, 2) for k in range(1, 20))


def remeshed(mesh: Any) -> tuple[Any, str]:
    """Another isotropic meshing of ``mesh``'s surface, and how it was made."""
    import numpy as np

    import intrimorph as im

    faces = mesh.face_vertices.reshape(-1, 3)
    edges = np.linalg.norm(mesh.positions[faces[:, 1]] - mesh.positions[faces[:, 0]], axis=1)
    # About as many vertices as B (the shared remeshed cases have 1.08–1.11 times).
    length = float(edges.mean())
    try:
        # gpytoolbox's package imports scikit-image for other tools: its binding is enough.
        from gpytoolbox_bindings import _remesh_botsch_cpp_impl
    except ImportError:
        return quality_common.remeshed_copy(mesh), "loop+simplify"
    vertices, triangles = _remesh_botsch_cpp_impl(
        mesh.positions.copy(), faces.astype(np.int32), 10, length,
        np.zeros(0, dtype=np.int32), np.zeros((0, 2), dtype=np.int32), True,
    )  # fmt: skip
    return im.Mesh.from_faces(vertices, triangles, name=f"{mesh.name} remeshed"), "botsch"


def gross_errors(a: Any, images: Any, truth: Any) -> dict[str, Any]:
    """Where the images off by more than :data:`GROSS` of the diagonal are, and how many
    of them sit nearer the truth's mirror image across A's plane x = centre."""
    import numpy as np

    diagonal = float(np.linalg.norm(truth.max(axis=0) - truth.min(axis=0)))
    error = np.linalg.norm(images - truth, axis=1) / diagonal
    gross = error > GROSS
    lower, upper = a.positions.min(axis=0), a.positions.max(axis=0)
    found: dict[str, Any] = {"gross_share": float(gross.mean())}
    if gross.any():
        where = (a.positions[gross].mean(axis=0) - lower) / (upper - lower)
        centre = 0.5 * (truth.min(axis=0) + truth.max(axis=0))
        mirrored = truth.copy()
        mirrored[:, 0] = 2 * centre[0] - mirrored[:, 0]
        nearer_mirror = np.linalg.norm(images - mirrored, axis=1) < np.linalg.norm(
            images - truth, axis=1
        )
        found["gross_centroid"] = where.tolist()
        found["gross_nearer_mirror"] = float(nearer_mirror[gross].mean())
    return found


def far_end(common: Any, b: Any, truth: Any) -> dict[str, Any]:
    """The default domain's far end (the domain at t = 1): its self-intersecting face pairs
    with the overlay's points and after the relaxation, beside the remeshed B's and the
    original B's own, its triangles turned against the near end's and its deviation."""
    report = common.report
    found = {
        "far_crossings_overlay": report["far_crossings_overlay"],
        "far_crossings": report["far_crossings"],
        "b_crossings": len(b.self_intersections()),
        "truth_crossings": len(truth.self_intersections()),
        "turned_triangles": report["turned_triangles"],
        "deviation_mean": report["deviation_mean"],
        "deviation_max": report["deviation_max"],
    }
    print(f"{'far end':>16} self-intersecting pairs {found['far_crossings']} "
          f"({found['far_crossings_overlay']} with the overlay's points; B {found['b_crossings']}"
          f", the original B {found['truth_crossings']}), {found['turned_triangles']} triangles "
          f"turned, within {100 * found['deviation_mean']:.2f} % mean / "
          f"{100 * found['deviation_max']:.2f} % max of the diagonal", flush=True)  # fmt: skip
    return found


def run(name: str) -> dict[str, Any]:
    import intrimorph as im

    a_file, b_file = PAIRS[name]
    a, truth = im.load(DATA / a_file), im.load(DATA / b_file)
    b, how = remeshed(truth)
    start = time.perf_counter()
    common = im.correspond(a, b)
    seconds = time.perf_counter() - start
    report = common.report
    images = common.positions("b")[: a.vertex_count]
    mean, p95 = quality_common.map_error(images, truth.positions)
    row: dict[str, Any] = {
        "pair": name, "remesh": how, "a_vertices": a.vertex_count,
        "b_vertices": b.vertex_count, "mean": mean, "p95": p95, "seconds": seconds,
        "confidence": report.get("map_confidence"), "map_used": report.get("map_used"),
        "map_preimages": report.get("map_preimages"), "map_warning": report.get("map_warning"),
    }  # fmt: skip
    row.update(gross_errors(a, images, truth.positions))
    verdict = "meets" if mean <= 0.02 and p95 <= 0.05 else "MISSES"
    where = row.get("gross_centroid")
    print(f"{name:>16} {how:>13} {a.vertex_count:>6}/{b.vertex_count:<6} {100 * mean:6.2f} "
          f"{100 * p95:6.2f} {row['confidence'] or 0:5.2f} {seconds:6.1f}  {verdict} 2 %/5 %; "
          f"{100 * row['gross_share']:.1f} % of A's vertices off > 5 %"
          + (f" around {[round(x, 2) for x in where]} of A's box, "
             f"{100 * row['gross_nearer_mirror']:.0f} % of them nearer the mirror image"
             if where else ""), flush=True)  # fmt: skip
    if common.domain is not None:
        row.update(far_end(common, b, truth))
        quality_common.RECONSTRUCTION_METHODS = ("linear", "intrinsic")
        row["domain_reconstruction"] = quality_common.domain_reconstruction(a, truth, common)
        row["dense"] = dense(name, *common.domain.pair())
    return row


def dense(name: str, near: Any, far: Any) -> dict[str, Any]:
    """Self-intersecting face pairs of `intrinsic` and `linear` on the domain at
    :data:`DENSE_TIMES`, the times at which `intrinsic` has more, and `intrinsic`'s
    frame times there (median and least, seconds; the plan's time before)."""
    import intrimorph as im

    start = time.perf_counter()
    morph = im.Morph(near, far)
    morph.evaluate(0.5)
    plan = time.perf_counter() - start
    seconds = []
    for t in DENSE_TIMES:
        start = time.perf_counter()
        morph.evaluate(t)
        seconds.append(time.perf_counter() - start)
    linear = im.Morph(near, far, method="linear")

    def crossings(plan: Any) -> list[int]:
        return [
            len(near.with_positions(plan.evaluate(t)).self_intersections()) for t in DENSE_TIMES
        ]

    mine, lines = crossings(morph), crossings(linear)
    more = [t for t, m, n in zip(DENSE_TIMES, mine, lines, strict=True) if m > n]
    found = {"times": list(DENSE_TIMES), "intrinsic": mine, "linear": lines,
             "more_than_linear": more, "plan_and_frame_s": plan,
             "frame_s_median": statistics.median(seconds), "frame_s_least": min(seconds),
             "vertices": near.vertex_count}  # fmt: skip
    print(f"{name:>16} self-intersecting pairs at t = .05 … .95: intrinsic {mine}, linear {lines};"
          f" intrinsic more at {more or 'none'}; frame {1e3 * found['frame_s_median']:.2f} ms "
          f"median / {1e3 * found['frame_s_least']:.2f} ms least ({near.vertex_count} vertices),"
          f" plan and a frame {plan:.3f} s", flush=True)  # fmt: skip
    return found


def pose_pair() -> dict[str, Any]:
    """bench_common.py's 10 k cheburashka pose pair on its default domain: :func:`dense`."""
    import bench_common

    import intrimorph as im

    a, b = bench_common.make(im, "cheburashka-10k"), bench_common.make(im, "cheburashka-01-10k")
    common = im.correspond(a, b)
    return {
        "pair": "cheburashka 10k pose pair",
        "dense": dense("cheburashka 10k", *common.domain.pair()),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", default=",".join(PAIRS), help="comma-separated names")
    parser.add_argument("--pose-pair", action="store_true", help="also the 10 k pose pair")
    json_option(parser, "hidden_pairs")
    args = parser.parse_args()
    os.environ.setdefault("RAYON_NUM_THREADS", "2")
    print(f"{'pair':>16} {'B remeshed by':>13} {'V_A/V_B':>13} {'mean%':>6} {'p95%':>6} "
          f"{'conf':>5} {'s':>6}  verdict")  # fmt: skip
    rows = [run(name) for name in args.pairs.split(",") if name]
    if args.pose_pair:
        rows.append(pose_pair())
    write_results(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
