"""``intrimorph demo``: every built-in example, each method's outputs, strips, viewer and video."""

from __future__ import annotations

import sys
from argparse import Namespace
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..computed import ComputedMorph, Progress
from ..errors import MethodNotApplicableError
from ..examples import AUTOMATIC_EXAMPLES, EXAMPLES, GENERAL_EXAMPLES, load_example
from ..export import write_morph
from ..mesh import Mesh
from ..morph import CAPABILITIES, METHODS, Morph
from .common import frames_option, overwrite_option, progress_display

#: The demo's frames: its videos play them at 10 per second, long enough to watch.
DEMO_FRAMES = 31

if TYPE_CHECKING:
    from ..correspondence import Correspondence


def add_parser(commands: Any) -> None:
    demo = commands.add_parser("demo", help="run every built-in example")
    demo.add_argument(
        "-o",
        "--output",
        default="intrimorph-demo",
        metavar="DIR",
        help="output folder (default ./intrimorph-demo)",
    )
    overwrite_option(demo)
    frames_option(demo, DEMO_FRAMES)
    demo.add_argument(
        "--method", choices=METHODS, default=None, help="only this method (default: every method)"
    )
    demo.add_argument(
        "--no-video", action="store_true", help="viewer pages only, no MP4 per example"
    )
    demo.add_argument("-q", "--quiet", action="store_true")
    demo.set_defaults(run=run)


def run(args: Namespace) -> int:
    from ..outputs import atomic_directory

    methods = [args.method] if args.method else list(METHODS)
    with (
        progress_display(args.quiet) as progress,
        atomic_directory(
            args.output, command="demo", overwrite=args.overwrite, overwrite_named="--overwrite"
        ) as root,
    ):
        for name in EXAMPLES:
            example = load_example(name)
            _demo_example(
                name,
                example.title,
                partial(_one_to_one_plan, example.a, example.b),
                methods,
                root,
                args,
                progress,
                # Part of what the demo shows: where a thesis method does not apply.
                say_left_out=True,
            )
        # General correspondences (thesis Figs. 6.8–6.10): the methods available there.
        for name, make in GENERAL_EXAMPLES.items():
            general = make()
            _demo_example(
                name,
                general.title,
                partial(_general_plan, general.correspondence()),
                [m for m in methods if CAPABILITIES[m].general_correspondence],
                root,
                args,
                progress,
                say_left_out=False,
            )
        # Different connectivity, the correspondence made automatically.
        for name, make_pair in AUTOMATIC_EXAMPLES.items():
            from ..spherical import correspond

            pair = make_pair()
            # The exact overlay, whose ends are the inputs exactly (the default domain
            # resamples one end: docs/different-connectivity.md §4.3).
            overlay = correspond(pair.a, pair.b, domain="overlay")
            one, other = overlay.correspondence.one_to_one_pair()
            _demo_example(
                name,
                pair.title,
                partial(_one_to_one_plan, one, other),
                methods,
                root,
                args,
                progress,
                say_left_out=True,
            )
    names = [*EXAMPLES, *GENERAL_EXAMPLES, *AUTOMATIC_EXAMPLES]
    if not args.quiet:
        print(
            f"wrote {len(names)} examples ({', '.join(names)}) × {len(methods)} method(s) to "
            f"{args.output}"
        )
    return 0


def _one_to_one_plan(a: Mesh, b: Mesh, method: str) -> Morph:
    return Morph(a, b, method=method)


def _general_plan(correspondence: Correspondence, method: str) -> Morph:
    return Morph.general(correspondence, method=method)


def _demo_example(
    name: str,
    title: str,
    plan_for: Callable[[str], Morph],
    methods: Sequence[str],
    root: Path,
    args: Namespace,
    progress: Progress,
    *,
    say_left_out: bool,
) -> None:
    """One example's folder: every method that applies (outputs and strip), and all of
    them side by side, one row each, as in the thesis's figures."""
    from ..computed import compute_morph
    from ..morph import frame_times
    from ..render import render_strip

    times = frame_times(args.frames)
    results = []
    for method in methods:
        try:
            plan = plan_for(method)
        except MethodNotApplicableError as error:
            if say_left_out and not args.quiet:
                print(f"{name}: left out {error}", file=sys.stderr)
            continue
        # One evaluation per method for its outputs, the comparison, the page and the video.
        computed = compute_morph(plan, times, self_intersections=True, progress=progress)
        write_morph(
            plan,
            root / name / method,
            strip=True,
            title=f"{title} — {method}",
            progress=progress,
            up="z",
            computed=computed,
        )
        results.append(computed)
    if results:
        shown = results[0].nearest_frames(6)
        render_strip(
            root / name / "comparison.png",
            results[0].morph.a,
            np.stack([c.positions[shown] for c in results]),
            times[shown].tolist(),
            rows=[c.method for c in results],
            title=title,
        )
        _demo_viewer(name, title, results, root, args, progress)
    progress(f"example {name}", 1, 1)


def _demo_viewer(
    name: str,
    title: str,
    results: Sequence[ComputedMorph],
    root: Path,
    args: Namespace,
    progress: Progress,
) -> None:
    """The example's viewer page and, where a Chromium is found, its video: every method
    side by side."""
    from ..errors import IntrimorphError, ViewerNotBuiltError
    from ..viewer import render_video, write_viewer

    page = root / name / "viewer.html"
    try:
        write_viewer(page, [c.morph for c in results], title=title, up="z", computed=results)
    except ViewerNotBuiltError as error:
        _say_once(args, f"viewer pages left out: {error}")
        return
    if getattr(args, "no_video", False):
        return
    size = (min(1680, 240 * len(results)), 260)
    try:
        # The video is the page just written, rendered: nothing is evaluated again.
        render_video(page, root / name / "morph.mp4", size=size, progress=progress)
    except IntrimorphError as error:
        _say_once(args, f"videos left out: {error}")
        args.no_video = True


def _say_once(args: Namespace, message: str) -> None:
    said: set[str] = args.__dict__.setdefault("said", set())
    if message not in said and not args.quiet:
        print(f"intrimorph demo: {message}", file=sys.stderr)
    said.add(message)
