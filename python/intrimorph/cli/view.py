"""``intrimorph view``: one self-contained HTML page to watch the morph, methods side by side."""

from __future__ import annotations

from argparse import Namespace
from pathlib import Path
from typing import Any

from ..morph import DEFAULT_METHOD, plan_morph
from .common import (
    check_frames_and_video,
    correspondence_option,
    method_options,
    pair,
    parse_methods,
    progress_display,
    reading_options,
    video_options,
)


def add_parser(commands: Any) -> None:
    view = commands.add_parser(
        "view", help="one self-contained HTML page to watch the morph, methods side by side"
    )
    view.add_argument("a", metavar="A")
    view.add_argument("b", metavar="B")
    view.add_argument("-o", "--output", required=True, metavar="FILE.html")
    view.add_argument(
        "--methods",
        default=f"{DEFAULT_METHOD},linear",
        help=f"comma-separated, one pane each (default {DEFAULT_METHOD},linear)",
    )
    view.add_argument("--frames", type=int, default=30, metavar="N")
    view.add_argument("--fps", type=float, default=10.0, help="play and video frame rate")
    view.add_argument(
        "--up", choices=("y", "z"), default="y", help="the axis shown upwards (default y)"
    )
    method_options(view)
    correspondence_option(view)
    video_options(view)
    view.add_argument("-q", "--quiet", action="store_true")
    reading_options(view)
    view.set_defaults(run=run)


def run(args: Namespace) -> int:
    from ..viewer import write_video, write_viewer

    check_frames_and_video(args)
    methods = parse_methods(args.methods)
    with progress_display(args.quiet) as progress:
        a, b, general = pair(args)
        plans = [
            plan_morph(
                a, b, method, correspondence=general, refine=args.refine, normals=args.normals
            )
            for method in methods
        ]
        progress("plan", 1, 1)
        title = f"{Path(args.a).name} → {Path(args.b).name}"
        write_viewer(
            args.output, plans, args.frames, title=title, up=args.up,
            frames_per_second=args.fps, progress=progress,
        )  # fmt: skip
        if args.video:
            write_video(
                args.video, plans, args.frames, size=args.size, up=args.up,
                frames_per_second=args.fps, title=title, progress=progress,
            )  # fmt: skip
    if not args.quiet:
        video = f" and {args.video}" if args.video else ""
        print(f"wrote the viewer of {', '.join(methods)} to {args.output}{video}")
    return 0
