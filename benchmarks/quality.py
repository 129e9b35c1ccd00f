"""Quality of the in-betweens on the public pose pairs and the built-in figure: mean
relative edge-length error against the lerped lengths, mean dihedral error, volume ratio
to the lerp of the end volumes and self-intersecting face pairs, at t = 0.25, 0.5, 0.75,
for every method (and ``intrinsic`` with refinement), with the CPU time per frame.
``intrinsic`` runs twice, with ``--volume none`` (before issue 25's correction) and
``lerp`` (the default). For ``lerp``, where the correction went, at t = 0.5 against the
uncorrected frame: ``moved``, the mean and largest vertex distance in mean edge lengths;
``where``, how local the volume's change is — the share of Σ|ΔV_v| (ΔV_v = ∇_v V · Δx_v,
the volume each vertex's move adds) carried by the vertices of the 10 % of the area where
|ΔV_v| per area is largest (0.10 for a uniform change, towards 1 for a local one) and
ΣΔV_v / Σ|ΔV_v| (1 when every vertex moves the volume the same way, near 0 when most of
the movement only redistributes it); ``cost``, the largest ratio over the three t of the
edge error to the same run's with ``none``.

Usage: python benchmarks/quality.py [--methods linear,dg-blend,two-phase,intrinsic]
                                    [--refine 4] [--pairs cheb01,smpl] [--json PATH]

Pairs: cheburashka rest pose → poses 01, 04, 08 and SMPL man → woman from the public
data (skipped when absent), the built-in articulated figure, and strongly articulated
pairs: the figure with its arm swung by 110°, a capsule bent by 150° over its middle,
and that capsule grown by 1.3 (lerped lengths then miss the lerped volume by ~5 %).
With ``--pairs`` naming them (not by default: their common mesh takes seconds to
build): ``spot`` (the common mesh of spot's quads and its triangles, exact overlay, from
the public data), ``apex`` (the general correspondence of the demo's cube whose top
collapses to a turned pyramid's apex) and ``lprism`` (the L-prism whose reflex edge
collapses). One engine thread.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from common import DATA, json_option, write_results

TIMES = (0.25, 0.5, 0.75)
#: The pairs built only when named: a common mesh and general correspondences.
NAMED_ONLY = ("spot", "apex", "lprism")


def pairs(selected: set[str] | None):  # noqa: ANN201 - yields (name, a, b, correspondence)
    """Each pair as (name, A, B, None), or (name, A, B, a general correspondence)."""
    for name, a, b in one_to_one_pairs(selected):
        yield name, a, b, None
    import intrimorph as im

    if selected and "spot" in selected:
        spot = DATA / "spot"
        quads, triangles = spot / "spot_quadrangulated.obj", spot / "spot_triangulated.obj"
        if quads.exists() and triangles.exists():
            common = im.correspond(im.load(quads), im.load(triangles))
            yield "spot", *common.correspondence.one_to_one_pair(), None
    for name, example in (("apex", "cube-to-turned-apex"), ("lprism", "l-prism-reflex-collapse")):
        if selected and name in selected:
            correspondence = im.examples.GENERAL_EXAMPLES[example]().correspondence()
            yield name, correspondence.a, correspondence.b, correspondence


def one_to_one_pairs(selected: set[str] | None):  # noqa: ANN201 - yields (name, a, b)
    import intrimorph as im
    from intrimorph.examples import load_example

    cheb = DATA / "cheburashka-poses"
    candidates = [
        ("cheb01", cheb / "cheburashka.obj", cheb / "cheburashka__cheburashka-01.obj"),
        ("cheb04", cheb / "cheburashka.obj", cheb / "cheburashka__cheburashka-04.obj"),
        ("cheb08", cheb / "cheburashka.obj", cheb / "cheburashka__cheburashka-08.obj"),
        (
            "smpl",
            DATA / "smpl-man-woman" / "human_man.obj",
            DATA / "smpl-man-woman" / "human_woman.obj",
        ),
    ]
    for name, a, b in candidates:
        if (selected is None or name in selected) and a.exists() and b.exists():
            yield name, im.load(a), im.load(b)
    if selected is None or "figure" in selected:
        example = load_example("figure")
        yield "figure", example.a, example.b
    from intrimorph.examples import bent_capsule, figure

    if selected is None or "fig110" in selected:
        example = figure(110.0)
        yield "fig110", example.a, example.b
    capsule = bent_capsule(150.0)
    if selected is None or "cap150" in selected:
        yield "cap150", capsule.a, capsule.b
    if selected is None or "cap150g" in selected:
        yield "cap150g", capsule.a, capsule.b.with_positions(1.3 * capsule.b.positions)


def moved_by(a, corrected, uncorrected) -> str:  # noqa: ANN001 - a Mesh, two (V, 3)
    """Mean/largest vertex distance between two frames, in A's mean edge lengths."""
    import numpy as np

    ring = np.split(a.face_vertices, a.face_offsets[1:-1])
    lengths = [
        np.linalg.norm(a.positions[f] - a.positions[np.roll(f, 1)], axis=1).mean() for f in ring
    ]
    distances = np.linalg.norm(corrected - uncorrected, axis=1) / float(np.mean(lengths))
    return f"{distances.mean():.3f}/{distances.max():.3f}"


def where_the_volume_goes(a, corrected, uncorrected) -> str:  # noqa: ANN001 - a Mesh, two (V, 3)
    """The share of Σ|ΔV_v| in the 10 % of the area where it is densest, and ΣΔV/Σ|ΔV|."""
    import numpy as np

    middle = 0.5 * (corrected + uncorrected)
    gradient = np.zeros_like(middle)
    area = np.zeros(len(middle))
    for ring in np.split(a.face_vertices, a.face_offsets[1:-1]):
        for k in range(1, len(ring) - 1):
            corner = ring[[0, k, k + 1]]
            p, q, r = middle[corner]
            doubled = np.cross(q - p, r - p)
            gradient[corner] += doubled / 6.0
            area[corner] += np.linalg.norm(doubled) / 6.0
    change = np.einsum("ij,ij->i", gradient, corrected - uncorrected)
    total = np.abs(change).sum()
    if total == 0.0:
        return "-"
    order = np.argsort(-np.abs(change) / np.maximum(area, 1e-300))
    # The vertices that start within the first tenth of the area (at least one).
    densest = np.cumsum(area[order]) - area[order] < 0.1 * area.sum()
    return f"{np.abs(change[order][densest]).sum() / total:.2f}/{change.sum() / total:+.2f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", default="linear,dg-blend,two-phase,intrinsic")
    parser.add_argument("--refine", type=int, default=4, help="0 to skip the refined run")
    parser.add_argument("--pairs", default=None, help="comma-separated subset")
    parser.add_argument("--repeats", type=int, default=5)
    json_option(parser, "quality")
    args = parser.parse_args()
    os.environ.setdefault("RAYON_NUM_THREADS", "1")
    import warnings

    import intrimorph as im
    from intrimorph.morph import plan_morph

    runs = []
    for method in args.methods.split(","):
        volumes = ("none", "lerp") if method == "intrinsic" else ("lerp",)
        runs.extend((method, 0, volume) for volume in volumes)
    if args.refine > 0:
        runs.extend(("intrinsic", args.refine, volume) for volume in ("none", "lerp"))
    selected = set(args.pairs.split(",")) if args.pairs else None
    header = (
        f"{'pair':>7} {'method':>19} {'edge % t=.25/.5/.75':>22} {'dihedral rad .25/.5/.75':>23} "
        f"{'vol ratio t=.25/.5/.75':>23} {'moved':>11} {'where':>10} {'cost':>5} "
        f"{'self-int':>12} {'ms/frame':>9}"
    )
    print(header)
    print("-" * len(header))
    rows = []
    for name, a, b, correspondence in pairs(selected):
        ends = [len(a.self_intersections()), len(b.self_intersections())]
        uncorrected = {}
        for method, refine, volume in runs:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    morph = plan_morph(
                        a, b, method, correspondence=correspondence, refine=refine, volume=volume
                    )
                except im.MethodNotApplicableError:
                    continue
            out = morph.evaluate(0.5)
            times = []
            for k in range(args.repeats):
                start = time.process_time()
                morph.evaluate(0.3 + 0.4 * k / max(args.repeats - 1, 1), out)
                times.append(time.process_time() - start)
            metrics = morph.metrics(list(TIMES), self_intersections=True)
            label = method if refine == 0 else f"{method}+r{refine}"
            if method == "intrinsic":
                label += f" {volume}"
            middle = morph.evaluate(0.5)
            edges = [f["mean_edge_error"] for f in metrics]
            moved = where = cost = ""
            if volume == "none":
                uncorrected[refine] = (middle, edges)
            elif method == "intrinsic":
                free, free_edges = uncorrected[refine]
                moved = moved_by(morph.a, middle, free)
                where = where_the_volume_goes(morph.a, middle, free)
                cost = f"{max(e / f for e, f in zip(edges, free_edges, strict=True)):.2f}"
            row = {
                "pair": name,
                "method": label,
                "ends_self_intersections": ends,
                "ms_per_frame": 1e3 * statistics.median(times),
                "moved_mean_max_edge_lengths": moved,
                "volume_change_densest_tenth_net": where,
                "edge_error_over_none": cost,
                "frames": metrics,
            }
            rows.append(row)
            edge = "/".join(f"{100 * e:.3f}" for e in edges)
            bend = "/".join(f"{f['mean_dihedral_error']:.4f}" for f in metrics)
            ratios = "/".join(f"{f['volume_ratio']:.4f}" for f in metrics)
            print(
                f"{name:>7} {label:>19} {edge:>22} {bend:>23} {ratios:>23} {moved:>11} "
                f"{where:>10} {cost:>5} "
                f"{'/'.join(str(f['self_intersections']) for f in metrics):>12} "
                f"{row['ms_per_frame']:>9.2f}",
                flush=True,
            )
        print(f"{'':>7} ends' self-intersections: {ends[0]} / {ends[1]}")
    write_results(args.json, {"benchmark": "quality", "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
