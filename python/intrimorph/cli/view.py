"""``intrimorph view``: one self-contained HTML page to watch the morph, methods side by side."""

from __future__ import annotations

from argparse import Namespace
from pathlib import Path
from typing import Any

from ..morph import DEFAULT_METHOD, frame_times, plan_morph
from .common import (
    check_video_option,
    checked_output_file,
    correspondence_option,
    fps_option,
    frames_option,
    inputs_of,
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
    frames_option(view, 30)
    fps_option(view, "play and video frame rate")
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
    from ..export import viewer_bytes
    from ..outputs import check_free_space
    from ..viewer import computed_for, write_video, write_viewer

    checked_output_file(args)
    check_video_option(args)
    methods = parse_methods(args.methods)
    with progress_display(args.quiet) as progress:
        a, b, general = pair(args)
        plans = [
            plan_morph(
                a,
                b,
                method,
                correspondence=general,
                refine=args.refine,
                normals=args.normals,
                volume=args.volume,
                sampling=args.sampling,
            )
            for method in methods
        ]
        progress("plan", 1, 1)
        title = f"{Path(args.a).name} → {Path(args.b).name}"
        triangles = len(a.face_vertices) - 2 * a.face_count
        check_free_space(
            args.output,
            viewer_bytes(a.vertex_count, triangles, args.frames, len(plans)),
            f"--frames {args.frames}",
        )
        # One evaluation for the page and the video; the video first, as it is the one
        # that can fail (Chromium), so that a failed run writes nothing.
        computed = computed_for(
            plans, args.frames, frame_times(args.frames).tolist(), None,
            self_intersections=True, progress=progress,
        )  # fmt: skip
        if args.video:
            write_video(
                args.video, plans, size=args.size, up=args.up, frames_per_second=args.fps,
                title=title, progress=progress, computed=computed, inputs=inputs_of(args),
            )  # fmt: skip
        write_viewer(
            args.output, plans, title=title, up=args.up, frames_per_second=args.fps,
            computed=computed, inputs=inputs_of(args),
        )  # fmt: skip
    if not args.quiet:
        video = f" and {args.video}" if args.video else ""
        print(f"wrote the viewer of {', '.join(methods)} to {args.output}{video}")
    return 0
