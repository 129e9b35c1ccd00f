"""``intrimorph compare``: several methods on one pair; metrics, plots, strips, HTML."""

from __future__ import annotations

from argparse import Namespace
from pathlib import Path
from typing import Any

from ..morph import METHODS
from .common import (
    checked_output_folder,
    correspondence_metrics,
    correspondence_option,
    frames_option,
    inputs_of,
    method_options,
    overwrite_option,
    pair,
    parse_methods,
    progress_display,
    reading_options,
)


def add_parser(commands: Any) -> None:
    compare = commands.add_parser(
        "compare", help="run several methods on one pair; metrics, plots, strips, HTML"
    )
    compare.add_argument("a", metavar="A")
    compare.add_argument("b", metavar="B")
    compare.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder")
    overwrite_option(compare)
    compare.add_argument(
        "--methods",
        default=",".join(METHODS),
        help=f"comma-separated (default {','.join(METHODS)})",
    )
    frames_option(compare, 11)
    compare.add_argument(
        "--up",
        choices=("y", "z"),
        default="y",
        help="the axis drawn upwards in the strips (default y)",
    )
    method_options(compare)
    correspondence_option(compare)
    compare.add_argument("-q", "--quiet", action="store_true")
    reading_options(compare)
    compare.set_defaults(run=run)


def run(args: Namespace) -> int:
    from ..report import compare

    checked_output_folder(args)
    methods = parse_methods(args.methods)
    with progress_display(args.quiet) as progress:
        reports: list[dict[str, Any]] = []
        a, b, general = pair(args, reports)
        document = compare(
            a,
            b,
            methods,
            Path(args.output),
            correspondence=general,
            frames=args.frames,
            progress=progress,
            title=f"{Path(args.a).name} → {Path(args.b).name}",
            up=args.up,
            refine=args.refine,
            normals=args.normals,
            volume=args.volume,
            sampling=args.sampling,
            overwrite=args.overwrite,
            inputs=inputs_of(args),
            extra=correspondence_metrics(reports),
        )
    if not args.quiet:
        # Only what was written: the methods that do not apply were left out (and said so).
        written = ", ".join(document["methods"])
        print(f"wrote the comparison of {written} to {Path(args.output) / 'index.html'}")
    return 0
