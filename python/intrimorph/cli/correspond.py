"""``intrimorph correspond``: the correspondence of two meshes of different connectivity,
written for reuse."""

from __future__ import annotations

import sys
from argparse import Namespace
from typing import Any

from .common import build_correspondence, checked_output_file, improve_option, load, reading_options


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
    from ..outputs import atomic_file

    sources = checked_output_file(args)
    a, b = load(args.a, args), load(args.b, args)
    correspondence = build_correspondence(args, a, b)
    # Staged by intrimorph's own rule, so that a killed run's file is recognised.
    with atomic_file(args.output, inputs=sources) as temporary:
        correspondence.save(temporary)
    if not args.quiet:
        print(f"wrote {args.output}", file=sys.stderr)
    return 0
