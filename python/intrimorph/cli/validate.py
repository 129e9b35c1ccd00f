"""``intrimorph validate``: check meshes, and a correspondence between two; exit 2 if any
is invalid."""

from __future__ import annotations

import sys
import warnings
from argparse import Namespace
from typing import Any

from ..errors import IntrimorphError
from ..mesh import PLANARITY_TOLERANCE
from .common import UsageError, load, reading_options


def add_parser(commands: Any) -> None:
    validate = commands.add_parser("validate", help="check meshes; exit 2 if any is invalid")
    validate.add_argument("meshes", metavar="MESH", nargs="+")
    reading_options(validate)
    validate.add_argument(
        "--planarity-tolerance",
        type=float,
        default=PLANARITY_TOLERANCE,
        metavar="X",
        help="report faces off their plane by more than X of "
        f"their diameter (default {PLANARITY_TOLERANCE:g})",
    )
    validate.add_argument(
        "--correspondence",
        metavar="FILE",
        help="with two meshes A B: also check this correspondence file against them "
        "(the four conditions of thesis 4.2.1)",
    )
    validate.set_defaults(run=run)


def run(args: Namespace) -> int:
    if args.correspondence and len(args.meshes) != 2:
        raise UsageError("--correspondence needs exactly two meshes, A and B")
    failures = 0
    loaded = []
    for spec in args.meshes:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                mesh = load(spec, args)
            except IntrimorphError as error:
                failures += 1
                message = str(error)
                print(
                    message if message.startswith(spec) else f"{spec}: {message}", file=sys.stderr
                )
                continue
            mesh.warn_nonplanar(args.planarity_tolerance)
        for warning in caught:
            print(f"warning: {warning.message}", file=sys.stderr)
        print(f"{spec}: valid ({mesh.vertex_count} vertices, {mesh.face_count} faces)")
        loaded.append(mesh)
    if args.correspondence and not failures:
        from ..correspondence import Correspondence

        correspondence = Correspondence.load(args.correspondence, *loaded)
        print(
            f"{args.correspondence}: valid correspondence (super-graph of "
            f"{correspondence.vertex_count} vertices and {len(correspondence.faces)} faces)"
        )
    return 2 if failures else 0
