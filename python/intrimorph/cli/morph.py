"""``intrimorph morph``: morph A into B and write the frames, the GLB and the metrics."""

from __future__ import annotations

from argparse import Namespace
from pathlib import Path
from typing import Any

from ..export import write_morph
from ..mesh import PLANARITY_TOLERANCE
from ..morph import DEFAULT_METHOD, METHODS, plan_morph
from .common import (
    check_frames_and_video,
    correspondence_option,
    method_options,
    pair,
    progress_display,
    reading_options,
    video_options,
)


def add_parser(commands: Any) -> None:
    morph = commands.add_parser("morph", help="morph A into B and write frames, GLB, metrics")
    morph.add_argument("a", metavar="A", help="start mesh (FILE#K: pose K of a glTF)")
    morph.add_argument(
        "b",
        metavar="B",
        help="end mesh: the same connectivity as A (vertex i is vertex i), or any other closed "
        "genus-zero mesh (the correspondence is then built automatically)",
    )
    morph.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder")
    morph.add_argument(
        "--frames",
        type=int,
        default=11,
        metavar="N",
        help="number of frames, t = k/(N-1) (default 11)",
    )
    morph.add_argument(
        "--method",
        choices=METHODS,
        default=DEFAULT_METHOD,
        help=f"interpolation method (default {DEFAULT_METHOD})",
    )
    morph.add_argument(
        "--triangulate",
        choices=("nonplanar", "all", "none"),
        default="nonplanar",
        help="which polygons to split into triangles "
        "before morphing (default: the non-planar ones)",
    )
    morph.add_argument(
        "--planarity-tolerance", type=float, default=PLANARITY_TOLERANCE, metavar="X"
    )
    morph.add_argument("--fps", type=float, default=10.0, help="GLB animation frame rate")
    method_options(morph)
    correspondence_option(morph)
    morph.add_argument("--strip", action="store_true", help="also write strip.png")
    morph.add_argument(
        "--html", action="store_true", help="also write morph.html, the interactive viewer"
    )
    video_options(morph)
    morph.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    reading_options(morph)
    morph.set_defaults(run=run)


def run(args: Namespace) -> int:
    check_frames_and_video(args)
    output = Path(args.output)
    with progress_display(args.quiet) as progress:
        a, b, general = pair(args)
        plan = plan_morph(
            a,
            b,
            args.method,
            correspondence=general,
            refine=args.refine,
            normals=args.normals,
            triangulate=args.triangulate,
            planarity_tolerance=args.planarity_tolerance,
        )
        progress("plan", 1, 1)
        title = f"{args.method}: {Path(args.a).name} → {Path(args.b).name}"
        write_morph(
            plan,
            output,
            args.frames,
            strip=args.strip,
            frames_per_second=args.fps,
            progress=progress,
            title=title,
            html=args.html,
        )
        if args.video:
            from ..viewer import write_video

            write_video(
                args.video, [plan], args.frames, size=args.size,
                frames_per_second=args.fps, title=title, progress=progress,
            )  # fmt: skip
    if not args.quiet:
        extra = ", morph.html" if args.html else ""
        video = f" and {args.video}" if args.video else ""
        print(f"wrote {args.frames} frames, morph.glb{extra} and metrics.json to {output}{video}")
    return 0
