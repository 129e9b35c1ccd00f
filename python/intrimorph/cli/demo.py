"""``intrimorph demo``: every built-in example, each method's outputs, strips, viewer and video."""

from __future__ import annotations

import sys
from argparse import Namespace
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import MethodNotApplicableError
from ..examples import AUTOMATIC_EXAMPLES, EXAMPLES, GENERAL_EXAMPLES, load_example
from ..export import Progress, write_morph
from ..mesh import Mesh
from ..morph import METHODS, Morph
from .common import progress_display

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
    demo.add_argument("--frames", type=int, default=11, metavar="N")
    demo.add_argument(
        "--method", choices=METHODS, default=None, help="only this method (default: every method)"
    )
    demo.add_argument(
        "--no-video", action="store_true", help="viewer pages only, no MP4 per example"
    )
    demo.add_argument("-q", "--quiet", action="store_true")
    demo.set_defaults(run=run)


def run(args: Namespace) -> int:
    root = Path(args.output)
    methods = [args.method] if args.method else list(METHODS)
    with progress_display(args.quiet) as progress:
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
                methods,
                root,
                args,
                progress,
                say_left_out=False,
            )
        # Different connectivity, the correspondence made automatically.
        for name, make_pair in AUTOMATIC_EXAMPLES.items():
            from ..spherical import correspond

            pair = make_pair()
            one, other = correspond(pair.a, pair.b).correspondence.one_to_one_pair()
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
            f"wrote {len(names)} examples ({', '.join(names)}) × {len(methods)} method(s) to {root}"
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
    from ..morph import frame_times
    from ..render import render_strip

    rows, plans = [], []
    for method in methods:
        try:
            plan = plan_for(method)
        except MethodNotApplicableError as error:
            if say_left_out and not args.quiet:
                print(f"{name}: left out {error}", file=sys.stderr)
            continue
        plans.append(plan)
        write_morph(
            plan,
            root / name / method,
            args.frames,
            strip=True,
            title=f"{title} — {method}",
            progress=progress,
            up="z",
        )
        rows.append(plan.frames(frame_times(6)))
    if plans:
        render_strip(
            root / name / "comparison.png",
            plans[0].a,
            np.stack(rows),
            frame_times(6).tolist(),
            rows=[p.method for p in plans],
            title=title,
        )
        _demo_viewer(name, title, plans, root, args, progress)
    progress(f"example {name}", 1, 1)


def _demo_viewer(
    name: str,
    title: str,
    plans: Sequence[Morph],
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
        write_viewer(page, plans, args.frames, title=title, up="z")
    except ViewerNotBuiltError as error:
        _say_once(args, f"viewer pages left out: {error}")
        return
    if getattr(args, "no_video", False):
        return
    size = (min(1680, 240 * len(plans)), 260)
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
