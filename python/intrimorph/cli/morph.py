"""``intrimorph morph``: morph A into B and write the frames, the GLB and the metrics."""

from __future__ import annotations

from argparse import Namespace
from pathlib import Path
from typing import Any

from ..export import write_morph
from ..morph import DEFAULT_METHOD, METHODS, plan_morph
from .common import (
    check_video_option,
    checked_output_folder,
    correspondence_option,
    fps_option,
    frames_option,
    inputs_of,
    method_options,
    overwrite_option,
    pair,
    planarity_option,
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
    overwrite_option(morph)
    frames_option(morph, 11)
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
    planarity_option(morph, "with --triangulate nonplanar: split the polygons of A or B")
    fps_option(morph, "GLB animation and video frame rate")
    method_options(morph)
    correspondence_option(morph)
    morph.add_argument("--strip", action="store_true", help="also write strip.png")
    morph.add_argument(
        "--html", action="store_true", help="also write morph.html, the interactive viewer"
    )
    morph.add_argument(
        "--blend",
        action="store_true",
        help="also write morph.blend: the frames as animated shape keys of one object "
        "(needs Blender's bpy: pip install 'intrimorph[blender]', CPython 3.11)",
    )
    video_options(morph)
    morph.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    reading_options(morph)
    morph.set_defaults(run=run)


def run(args: Namespace) -> int:
    # Refused before any work: what would fail or destroy something at the end.
    checked_output_folder(args)
    check_video_option(args)
    if args.blend:
        from ..blender import require_bpy

        require_bpy()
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
            volume=args.volume,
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
            video=args.video,
            video_size=args.size,
            overwrite=args.overwrite,
            inputs=inputs_of(args),
            blend_name=Path(args.a.split("#")[0]).stem if args.blend else None,
        )
    if not args.quiet:
        print(
            f"wrote {', '.join(_written(args))} to {output}"
            + (f" and {args.video}" if args.video else "")
        )
    return 0


def _written(args: Namespace) -> list[str]:
    """What ``morph`` wrote into its folder, as the summary line names it."""
    written = [f"{args.frames} frames", "morph.glb", "metrics.json"]
    if args.strip:
        written.append("strip.png")
    if args.html:
        written.append("morph.html")
    if args.blend:
        written.append("morph.blend")
    return written
