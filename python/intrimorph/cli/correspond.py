"""``intrimorph correspond``: the correspondence of two meshes of different connectivity,
written for reuse."""

from __future__ import annotations

import sys
from argparse import Namespace
from typing import Any

from .common import build_correspondence, improve_option, inputs_of, load, reading_options


def add_parser(commands: Any) -> None:
    corresponding = commands.add_parser(
        "correspond",
        help="build the correspondence of two meshes of different connectivity (spherical "
        "embedding, alignment, exact overlay) and write it for reuse",
    )
    corresponding.add_argument("a", metavar="A")
    corresponding.add_argument("b", metavar="B", help="any connectivity, closed genus zero")
    corresponding.add_argument(
        "-o", "--output", required=True, metavar="FILE", help="correspondence file (JSON)"
    )
    improve_option(corresponding)
    corresponding.add_argument("-q", "--quiet", action="store_true")
    reading_options(corresponding)
    corresponding.set_defaults(run=run)


def run(args: Namespace) -> int:
    from ..outputs import check_output_file, input_paths

    check_output_file(args.output, input_paths(inputs_of(args)))
    a, b = load(args.a, args), load(args.b, args)
    correspondence = build_correspondence(args, a, b)
    correspondence.save(args.output)
    if not args.quiet:
        print(f"wrote {args.output}", file=sys.stderr)
    return 0
