"""Quality of the in-betweens on the public pose pairs and the built-in figure: mean
relative edge-length error against the lerped lengths, mean dihedral error, volume ratio
to the lerp of the end volumes and self-intersecting face pairs, at t = 0.25, 0.5, 0.75,
for every method (and ``intrinsic`` with refinement), with the time per frame.
``intrinsic`` runs twice, with ``--volume none`` (before issue 25's correction) and
``lerp`` (the default), with how far the correction moved the vertices (mean and largest
distance from the uncorrected frame at t = 0.5, in mean edge lengths).

Usage: python benchmarks/quality.py [--methods linear,dg-blend,two-phase,intrinsic]
                                    [--refine 4] [--pairs cheb01,smpl] [--json PATH]

Pairs: cheburashka rest pose → poses 01, 04, 08 and SMPL man → woman from the public
data (skipped when absent), the built-in articulated figure, and strongly articulated
pairs: the figure with its arm swung by 110°, a capsule bent by 150° over its middle,
and that capsule grown by 1.3 (lerped lengths then miss the lerped volume by ~5 %).
One engine thread.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from common import DATA, json_option, write_results

TIMES = (0.25, 0.5, 0.75)


def pairs(selected: set[str] | None):  # noqa: ANN201 - yields (name, a, b)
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

    runs = []
    for method in args.methods.split(","):
        volumes = ("none", "lerp") if method == "intrinsic" else ("lerp",)
        runs.extend((method, 0, volume) for volume in volumes)
    if args.refine > 0:
        runs.extend(("intrinsic", args.refine, volume) for volume in ("none", "lerp"))
    selected = set(args.pairs.split(",")) if args.pairs else None
    header = (
        f"{'pair':>7} {'method':>19} {'edge % t=.25/.5/.75':>22} {'dihedral rad':>13} "
        f"{'vol ratio t=.25/.5/.75':>23} {'moved':>11} {'self-int':>12} {'ms/frame':>9}"
    )
    print(header)
    print("-" * len(header))
    rows = []
    for name, a, b in pairs(selected):
        ends = [len(a.self_intersections()), len(b.self_intersections())]
        uncorrected = {}
        for method, refine, volume in runs:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                morph = im.Morph(a, b, method=method, refine=refine, volume=volume)
            out = morph.evaluate(0.5)
            times = []
            for k in range(args.repeats):
                start = time.perf_counter()
                morph.evaluate(0.3 + 0.4 * k / max(args.repeats - 1, 1), out)
                times.append(time.perf_counter() - start)
            metrics = morph.metrics(list(TIMES), self_intersections=True)
            label = method if refine == 0 else f"{method}+r{refine}"
            if method == "intrinsic":
                label += f" {volume}"
            middle = morph.evaluate(0.5)
            if volume == "none":
                uncorrected[refine] = middle
            moved = (
                ""
                if method != "intrinsic" or volume == "none"
                else moved_by(a, middle, uncorrected[refine])
            )
            row = {
                "pair": name,
                "method": label,
                "ends_self_intersections": ends,
                "ms_per_frame": 1e3 * statistics.median(times),
                "moved_mean_max_edge_lengths": moved,
                "frames": metrics,
            }
            rows.append(row)
            edge = "/".join(f"{100 * f['mean_edge_error']:.3f}" for f in metrics)
            ratios = "/".join(f"{f['volume_ratio']:.4f}" for f in metrics)
            print(
                f"{name:>7} {label:>19} {edge:>22} "
                f"{metrics[1]['mean_dihedral_error']:>13.4f} "
                f"{ratios:>23} {moved:>11} "
                f"{'/'.join(str(f['self_intersections']) for f in metrics):>12} "
                f"{row['ms_per_frame']:>9.2f}",
                flush=True,
            )
        print(f"{'':>7} ends' self-intersections: {ends[0]} / {ends[1]}")
    write_results(args.json, {"benchmark": "quality", "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
