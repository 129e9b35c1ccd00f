"""The ``intrimorph`` command: one module per command, each with its ``add_parser`` and
its ``run``; what they share is in :mod:`.common`.

Exit codes: 0 success, 2 bad input (an unreadable file, an invalid mesh, wrong usage) with
one clear line on standard error and no traceback, 1 for a check that ran and failed.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import IntrimorphError, MeshFormatError
from . import batch, check, compare, correspond, demo, info, lod, match, morph, validate, view
from .common import UsageError, warnings_to_stderr

#: The commands in the order ``intrimorph --help`` lists them.
COMMANDS = (info, validate, morph, compare, view, batch, check, match, correspond, lod, demo)


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "run"):
        parser.print_help(sys.stderr)
        return 2
    with warnings_to_stderr():
        try:
            result: int = args.run(args)
            return result
        except IntrimorphError as error:
            print(f"intrimorph: error: {error}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print("intrimorph: interrupted", file=sys.stderr)
            return 130


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="intrimorph",
        description="Morph closed genus-zero polyhedral meshes by interpolating intrinsic "
        "shape parameters.",
    )
    parser.add_argument("--version", action="version", version=f"intrimorph {__version__}")
    commands = parser.add_subparsers(title="commands", metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(commands)
    return parser


__all__ = ["MeshFormatError", "UsageError", "main"]
