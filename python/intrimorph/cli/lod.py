"""``intrimorph lod``: simplify a triangle mesh and morph it into its level of detail."""

from __future__ import annotations

from argparse import Namespace
from pathlib import Path
from typing import Any

from ..export import write_morph
from ..morph import Morph
from .common import UsageError, load, progress_display, reading_options


def add_parser(commands: Any) -> None:
    lod = commands.add_parser(
        "lod", help="simplify a triangle mesh and morph it into its level of detail"
    )
    lod.add_argument("a", metavar="A", help="triangle mesh")
    lod.add_argument("--faces", type=int, required=True, metavar="N", help="at most N faces")
    lod.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder")
    lod.add_argument(
        "--method",
        choices=("linear", "intrinsic", "two-phase", "two-phase-frames"),
        default="linear",
        help="linear (default: a level of detail does not rotate, and measured on spot and "
        "cheburashka at 10 %% and 1 %% linear keeps the volume within 3 %% where intrinsic "
        "loses up to 47 %% and the two-phase methods drift by more than the shape), "
        "intrinsic, two-phase or two-phase-frames",
    )
    lod.add_argument("--frames", type=int, default=11, metavar="N")
    lod.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    reading_options(lod)
    lod.set_defaults(run=run)


def run(args: Namespace) -> int:
    from ..correspondence import simplify
    from ..export import atomic_directory
    from ..io import save

    if args.frames < 2:
        raise UsageError(f"--frames must be at least 2, got {args.frames}")
    if args.faces < 4:
        raise UsageError(f"--faces must be at least 4, got {args.faces}")
    with progress_display(args.quiet) as progress:
        a = load(args.a, args)
        simplified, correspondence = simplify(a, faces=args.faces)
        progress("simplify", 1, 1)
        plan = Morph.general(correspondence, method=args.method)
        with atomic_directory(Path(args.output)) as staging:
            save(simplified, staging / "simplified.obj")
            correspondence.save(staging / "correspondence.json")
            write_morph(
                plan, staging / "morph", args.frames, progress=progress, title=f"LOD {args.method}"
            )
    if not args.quiet:
        print(
            f"wrote {args.output}/simplified.obj ({simplified.face_count} faces, "
            f"{simplified.vertex_count} vertices), correspondence.json and morph/ "
            f"({args.frames} frames, {args.method})"
        )
    return 0
