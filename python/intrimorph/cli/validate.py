"""``intrimorph validate``: check meshes, and a correspondence between two; exit 2 if any
is invalid."""

from __future__ import annotations

import sys
import warnings
from argparse import Namespace
from pathlib import Path
from typing import Any

from ..errors import IntrimorphError
from .common import UsageError, load, planarity_option, reading_options


def add_parser(commands: Any) -> None:
    validate = commands.add_parser("validate", help="check meshes; exit 2 if any is invalid")
    validate.add_argument("meshes", metavar="MESH", nargs="+")
    reading_options(validate)
    planarity_option(validate, "report faces")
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
                print(_naming(spec, str(error)), file=sys.stderr)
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


def _naming(spec: str, message: str) -> str:
    """``message`` naming the file once: most errors name it already (as given, or as
    ``FILE`` of ``FILE#K``)."""
    file = spec.rpartition("#")[0] if "#" in spec else spec
    names = {spec, file, str(Path(file))} - {""}
    return message if any(name in message for name in names) else f"{spec}: {message}"
