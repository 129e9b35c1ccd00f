"""Benchmark of the common mesh of two meshes of different connectivity
(docs/different-connectivity.md §6): time of each step (both embeddings, run in
parallel; alignment; exact overlay; M and its positions), M's size, the crossings
against 6.6·√(V_A·V_B), and the peak memory of the whole plan, each pair in a fresh
child process; then what `intrimorph morph A B` does next, the default method's plan on
M_A → M_B and one frame, with the peak memory after it. Two engine threads (the targets
are for 2 cores). `map s` is the automatic functional map's share of `plan s` (meshes of
200 to 30 000 vertices), `conf` its confidence: the first two pairs are not poses of one
subject, so the map ends in a warning and is not used; the third is.

Pairs: an icosphere against a convex hull of random points, spot (subdivided once)
against an icosphere, the cheburashka rest pose against its pose 01 remeshed (issue 22's
truth case, each Loop-subdivided once and simplified to 10 k vertices: a pose pair), at
10 k + 10 k vertices, and two random hulls at 100 k + 100 k; each
with the default domain (`domain`: the denser input resampled, docs/different-connectivity.md
§4.3, its `M` column the common mesh's step and the resampled domain's, `dom` the domain's
alone), the exact overlay and the compact
super-graph (`--compact`), whose morph is the general plan (`Morph.general`); `eval ms` is
one more frame of the default method.

Usage: python benchmarks/bench_common.py [--json PATH] [--quick]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from typing import Any

from common import DATA, child_environment, high_water_bytes, json_option, write_results

PAIRS = [
    ("icosphere-5", "hull-10k"),
    ("spot-subdivided", "icosphere-5"),
    ("cheburashka-10k", "cheburashka-01-10k"),
    ("hull-100k", "hull-100k-b"),
]


def make(im: Any, name: str) -> Any:
    import numpy as np
    import trimesh

    if name.startswith("icosphere-"):
        sphere = trimesh.creation.icosphere(subdivisions=int(name.split("-")[1]))
        return im.Mesh.from_faces(sphere.vertices, sphere.faces, name=name)
    if name.startswith("hull-"):
        from scipy.spatial import ConvexHull

        count = 10_000 if "10k" in name else 100_000
        rng = np.random.default_rng(7 if name.endswith("-b") else 3)
        points = rng.normal(size=(count, 3))
        points /= np.linalg.norm(points, axis=1, keepdims=True)
        hull = ConvexHull(points)
        faces = hull.simplices.copy()
        flip = np.einsum("ij,ij->i", np.cross(points[faces[:, 1]] - points[faces[:, 0]],
                                              points[faces[:, 2]] - points[faces[:, 0]]),
                         points[faces[:, 0]]) < 0  # fmt: skip
        faces[flip] = faces[flip][:, ::-1]
        return im.Mesh.from_faces(points, faces, name=name)
    if name.startswith("cheburashka"):
        source = {
            "cheburashka-10k": "cheburashka-poses/cheburashka.obj",
            "cheburashka-01-10k": "remeshed/cheburashka-01_remeshed.obj",
        }[name]
        original = im.load(DATA / source)
        vertices, faces = trimesh.remesh.subdivide_loop(
            original.positions, original.face_vertices.reshape(-1, 3), iterations=1
        )
        return im.simplify(im.Mesh.from_faces(vertices, faces, name=name), faces=19_996)[0]
    if name == "spot-subdivided":
        spot = im.load(DATA / "spot" / "spot_triangulated.obj")
        triangles = spot.face_vertices.reshape(-1, 3)
        vertices, faces = trimesh.remesh.subdivide(spot.positions, triangles)
        return im.Mesh.from_faces(vertices, faces, name=name)
    raise ValueError(name)


def child(a_name: str, b_name: str, mode: str) -> dict[str, Any]:
    import intrimorph as im

    a, b = make(im, a_name), make(im, b_name)
    start = time.perf_counter()
    domain = "resampled" if mode == "domain" else "overlay"
    common = im.correspond(a, b, compact=mode == "compact", domain=domain)
    total = time.perf_counter() - start
    report = common.report
    correspondence_peak = high_water_bytes()
    # What `intrimorph morph A B` plans next: the default method on M_A → M_B.
    start = time.perf_counter()
    morph_plan: float | None = None
    evaluate: float | None = None
    morph_error = None
    try:
        if mode == "compact":
            plan = im.Morph.general(common.correspondence)
        elif common.domain is not None:
            plan = im.Morph(*common.domain.pair())
        else:
            plan = im.Morph(*common.correspondence.one_to_one_pair())
        plan.evaluate(0.5)
        morph_plan = time.perf_counter() - start
        start = time.perf_counter()
        plan.evaluate(0.25)
        evaluate = time.perf_counter() - start
    except im.IntrimorphError as error:
        # The compact super-graph of a pose pair through the map collapses faces on both
        # sides, which the default method refuses: the row keeps the correspondence's times.
        morph_error = str(error)
    expected = 6.6 * (a.vertex_count * b.vertex_count) ** 0.5
    return {
        "a": a_name,
        "b": b_name,
        "mode": mode,
        "a_vertices": a.vertex_count,
        "b_vertices": b.vertex_count,
        "embedding_a_s": report["embedding_seconds"][0],
        "embedding_b_s": report["embedding_seconds"][1],
        "alignment_s": report["alignment_seconds"],
        "overlay_s": report["overlay_seconds"],
        "common_mesh_s": report["common_mesh_seconds"] + report.get("domain_seconds", 0.0),
        "domain_s": report.get("domain_seconds", 0.0),
        "plan_s": total,
        "m_vertices": common.domain.at_a.vertex_count if common.domain else report["vertices"],
        "m_triangles": common.domain.at_a.face_count if common.domain else report["faces"],
        "crossings": report["crossings"],
        "crossings_over_buffon": report["crossings"] / expected,
        "min_area_ratio": report["min_area_ratio"],
        "map_s": report.get("map_seconds", 0.0),
        "map_confidence": report.get("map_confidence"),
        "peak_bytes": correspondence_peak,
        "morph_plan_s": morph_plan,
        "evaluate_s": evaluate,
        "morph_error": morph_error,
        "deviation_max": report.get("deviation_max"),
        "morph_peak_bytes": high_water_bytes(),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    json_option(parser, "common")
    parser.add_argument("--quick", action="store_true", help="only the 10 k pairs")
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(*args.child)))
        return 0
    rows = []
    print(
        f"{'A':>16} {'B':>12} {'mode':>7} {'V_A':>7} {'V_B':>7} {'emb A':>6} {'emb B':>6} "
        f"{'align':>6} "
        f"{'overlay':>7} {'M':>6} {'dom':>5} {'plan s':>7} {'MB':>6} {'V_M':>8} {'K/6.6√':>7} "
        f"{'+morph s':>8} {'eval ms':>7} {'MB':>6} {'map s':>6} {'conf':>5}"
    )
    runs = [(a, b, mode) for a, b in PAIRS for mode in ("domain", "exact", "compact")]
    for a_name, b_name, mode in runs[:9] if args.quick else runs:
        done = subprocess.run(
            [sys.executable, __file__, "--child", a_name, b_name, mode],
            capture_output=True,
            text=True,
            env=child_environment(threads=2),
            check=True,
        )
        row = json.loads(done.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(
            f"{a_name:>16} {b_name:>12} {mode:>7} {row['a_vertices']:>7} {row['b_vertices']:>7} "
            f"{row['embedding_a_s']:>6.2f} {row['embedding_b_s']:>6.2f} "
            f"{row['alignment_s']:>6.3f} {row['overlay_s']:>7.3f} {row['common_mesh_s']:>6.3f} "
            f"{row['domain_s']:>5.2f} "
            f"{row['plan_s']:>7.2f} {row['peak_bytes'] / 2**20:>6.0f} {row['m_vertices']:>8} "
            f"{row['crossings_over_buffon']:>7.3f} "
            + (
                f"{row['morph_plan_s']:>8.2f} {1000 * row['evaluate_s']:>7.1f} "
                if row["morph_error"] is None
                else f"{'refused':>8} {'-':>7} "
            )
            + f"{row['morph_peak_bytes'] / 2**20:>6.0f} {row['map_s']:>6.2f} "
            + (f"{row['map_confidence']:>5.2f}" if row["map_confidence"] is not None else "    -")
        )
    write_results(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
