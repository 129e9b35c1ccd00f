"""``intrimorph lod``: simplify a mesh and morph it into its level of detail."""

from __future__ import annotations

import warnings
from argparse import Namespace
from pathlib import Path
from typing import Any

from ..errors import TriangulationWarning
from ..export import write_morph
from ..morph import Morph, methods_with
from .common import (
    checked_output_folder,
    face_count,
    frames_option,
    load,
    overwrite_option,
    progress_display,
    reading_options,
)


def add_parser(commands: Any) -> None:
    lod = commands.add_parser("lod", help="simplify a mesh and morph it into its level of detail")
    lod.add_argument(
        "a", metavar="A", help="the mesh (polygons are split into triangles first, with a warning)"
    )
    lod.add_argument(
        "--faces", type=face_count, required=True, metavar="N", help="at most N faces (4 or more)"
    )
    lod.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder")
    overwrite_option(lod)
    lod.add_argument(
        "--method",
        # A level of detail is a general correspondence to the original.
        choices=methods_with("general_correspondence"),
        default="linear",
        help="linear (default: a level of detail does not rotate, and measured on spot and "
        "cheburashka at 10 %% and 1 %% linear keeps the volume within 3 %% where intrinsic "
        "loses up to 47 %% and the two-phase methods drift by more than the shape), or one of "
        + ", ".join(m for m in methods_with("general_correspondence") if m != "linear"),
    )
    frames_option(lod, 11)
    lod.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    reading_options(lod)
    lod.set_defaults(run=run)


def run(args: Namespace) -> int:
    from ..correspondence import simplify
    from ..io import save
    from ..outputs import atomic_directory

    sources = checked_output_folder(args)
    with progress_display(args.quiet) as progress:
        a = load(args.a, args)
        if bool((a.face_sizes > 3).any()):
            # Simplification collapses edges of triangles; A's polygons are split in
            # their plane first (no new vertices), and the morph starts from that.
            polygons = int((a.face_sizes > 3).sum())
            a = a.triangulated()[0]
            warnings.warn(
                f"{args.a}: split {polygons} polygon faces into triangles before "
                f"simplifying ({a.face_count} triangles)",
                TriangulationWarning,
                stacklevel=1,
            )
        simplified, correspondence = simplify(a, faces=args.faces)
        progress("simplify", 1, 1)
        plan = Morph.general(correspondence, method=args.method)
        with atomic_directory(
            args.output,
            command="lod",
            overwrite=args.overwrite,
            overwrite_named="--overwrite",
            inputs=sources,
        ) as staging:
            save(simplified, staging / "simplified.obj")
            correspondence.save(staging / "correspondence.json")
            write_morph(
                plan, staging / "morph", args.frames, progress=progress, title=f"LOD {args.method}"
            )
    if not args.quiet:
        print(
            f"wrote {Path(args.output) / 'simplified.obj'} ({simplified.face_count} faces, "
            f"{simplified.vertex_count} vertices), correspondence.json and morph/ "
            f"({args.frames} frames, {args.method})"
        )
    return 0
