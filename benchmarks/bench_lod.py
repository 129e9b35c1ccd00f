"""Benchmark of levels of detail: quadric-error simplification of Loop-subdivided spot
(5.9 k to 375 k faces) to 1 % of its faces and to 1 k faces, and the validation of the
resulting collapse correspondence (the four conditions of thesis 4.2.1) per 100 k
super-graph edges. One engine thread, medians of 3. Then the quality of the morphs from
spot and the cheburashka rest pose to their 10 % and 1 % levels of detail, per method:
volume ratio against the lerp of the ends' volumes, mean relative edge error, mean
dihedral error and self-intersections at t = 0.25, 0.5, 0.75, and whether any value
is NaN: under the collapse correspondence (``collapse``, the thesis's geomorph) and on the
default domain of meshes of different connectivity (``resampled``: the spherical pipeline,
the finer mesh's connectivity resampled onto the level of detail,
docs/different-connectivity.md §4.3), with its far end's deviation and self-intersections.

Usage: python benchmarks/bench_lod.py [--max-faces N] [--quality-only] [--json PATH]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Any

from common import DATA, json_option, write_results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-faces", type=int, default=400_000)
    parser.add_argument("--quality-only", action="store_true", help="only the morphs' quality")
    json_option(parser, "lod")
    args = parser.parse_args()
    os.environ["RAYON_NUM_THREADS"] = "1"
    import numpy as np
    import trimesh

    import intrimorph as im

    spot = im.load(DATA / "spot" / "spot_triangulated.obj")
    vertices, faces = np.asarray(spot.positions), spot.face_vertices.reshape(-1, 3)
    rows = []
    print(
        f"{'faces':>8} {'target':>7} {'result':>7} {'simplify s':>10} {'validate s/100k edges':>22}"
    )
    while len(faces) <= args.max_faces and not args.quality_only:
        mesh = im.Mesh.from_faces(vertices, faces)
        for target in (1000, max(4, len(faces) // 100)):
            if target >= len(faces):
                continue
            times, checks = [], []
            for _ in range(3):
                start = time.perf_counter()
                positions, triangles, vertex_map = im._core.simplify(mesh._core, target)
                times.append(time.perf_counter() - start)
            simplified = im.Mesh.from_faces(positions, triangles)
            for _ in range(3):
                start = time.perf_counter()
                im.Correspondence.by_collapse(mesh, simplified, vertex_map.tolist())
                checks.append(time.perf_counter() - start)
            edges = mesh.vertex_count + mesh.face_count - 2
            row = {
                "faces": len(faces),
                "target": target,
                "result_faces": simplified.face_count,
                "simplify_s": statistics.median(times),
                "validate_s_per_100k_edges": statistics.median(checks) * 1e5 / edges,
            }
            rows.append(row)
            print(
                f"{row['faces']:>8} {target:>7} {row['result_faces']:>7} "
                f"{row['simplify_s']:>10.3f} {row['validate_s_per_100k_edges']:>22.3f}"
            )
        vertices, faces = trimesh.remesh.subdivide_loop(vertices, faces, iterations=1)
    quality = lod_quality(im)
    write_results(args.json, {"speed": rows, "quality": quality})
    return 0


QUALITY_METHODS = ("linear", "two-phase", "two-phase-frames", "intrinsic")
QUALITY_TIMES = (0.25, 0.5, 0.75)


def lod_quality(im: Any) -> list[dict[str, Any]]:
    import numpy as np

    sources = {
        "spot": DATA / "spot" / "spot_triangulated.obj",
        "cheburashka": DATA / "cheburashka-poses" / "cheburashka.obj",
    }
    rows: list[dict[str, Any]] = []
    print(
        f"\n{'mesh':>12} {'level':>6} {'domain':>9} {'method':>17} {'t':>5} "
        f"{'volume ratio':>12} {'edge err':>9} {'dihedral':>9} {'self-int':>8} {'NaN':>4}"
    )
    for name, path in sources.items():
        mesh = im.load(path)
        for fraction in (0.1, 0.01):
            simplified, correspondence = im.simplify(
                mesh, faces=max(4, int(mesh.face_count * fraction))
            )
            common = im.correspond(mesh, simplified)
            assert common.domain is not None
            report = common.report
            print(
                f"{name:>12} {fraction:>6.0%} resampled: {report['domain_side']}'s connectivity, "
                f"far end within {100 * report['deviation_mean']:.3f}/"
                f"{100 * report['deviation_max']:.3f} % mean/max of the diagonal, far end "
                f"crossing itself in {report['far_crossings']} face pairs (the overlay's "
                f"points: {report['far_crossings_overlay']})"
            )
            for domain, method in [
                (d, m) for d in ("collapse", "resampled") for m in QUALITY_METHODS
            ]:
                if domain == "collapse":
                    morph = im.Morph.general(correspondence, method=method)
                else:
                    morph = im.Morph(*common.domain.pair(), method=method)
                frames = morph.frames(list(QUALITY_TIMES))
                metrics = morph.metrics(list(QUALITY_TIMES), frames, self_intersections=True)
                for m in metrics:
                    row = {
                        "mesh": name,
                        "level": fraction,
                        "domain": domain,
                        "method": method,
                        "t": m["t"],
                        "volume_ratio": m["volume_ratio"],
                        "mean_edge_error": m["mean_edge_error"],
                        "mean_dihedral_error": m["mean_dihedral_error"],
                        "self_intersections": m["self_intersections"],
                        "nan": bool(not np.isfinite(frames).all()),
                    }
                    rows.append(row)
                    print(
                        f"{name:>12} {fraction:>6.0%} {domain:>9} {method:>17} {row['t']:>5.2f} "
                        f"{row['volume_ratio']:>12.4f} {row['mean_edge_error']:>9.4f} "
                        f"{row['mean_dihedral_error']:>9.4f} {row['self_intersections']:>8} "
                        f"{'yes' if row['nan'] else 'no':>4}"
                    )
    return rows


if __name__ == "__main__":
    sys.exit(main())
