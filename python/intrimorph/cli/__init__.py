"""The ``intrimorph`` command: one module per command, each with its ``add_parser`` and
its ``run``; what they share is in :mod:`.common`.

Exit codes: 0 success, 2 bad input (an unreadable file, an invalid mesh, wrong usage, an
output that would destroy something) with one clear line on standard error and no
traceback, 1 for a check that ran and failed, 130 after Ctrl-C, 143 after SIGTERM, 129
after SIGHUP: an interrupted command removes what it had staged, like a failed one.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from types import FrameType

from .._version import __version__
from ..errors import IntrimorphError, MeshFormatError
from . import batch, check, compare, correspond, demo, info, lod, match, morph, validate, view
from .common import UsageError, check_method_options, warnings_to_stderr

#: The commands in the order ``intrimorph --help`` lists them.
COMMANDS = (info, validate, morph, compare, view, batch, check, match, correspond, lod, demo)


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "run"):
        parser.print_help(sys.stderr)
        return 2
    with warnings_to_stderr(), terminations_as_interrupts():
        try:
            check_method_options(args)
            result: int = args.run(args)
            return result
        except IntrimorphError as error:
            print(f"intrimorph: error: {error}", file=sys.stderr)
            return 2
        except Terminated as stop:
            print(f"intrimorph: terminated ({signal.Signals(stop.signal).name})", file=sys.stderr)
            return 128 + stop.signal
        except KeyboardInterrupt:
            print("intrimorph: interrupted", file=sys.stderr)
            return 130


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where Python runs next: every ``finally`` and staging
    clean-up runs as for Ctrl-C."""

    def __init__(self, number: int) -> None:
        super().__init__(number)
        self.signal = number


@contextmanager
def terminations_as_interrupts() -> Iterator[None]:
    """SIGTERM and SIGHUP handled like Ctrl-C while the command runs."""
    numbers = [getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)]

    def stop(number: int, frame: FrameType | None) -> None:
        # One clean-up: a second signal must not cut it short.
        for other in numbers:
            signal.signal(other, signal.SIG_IGN)
        raise Terminated(number)

    try:
        previous = {number: signal.signal(number, stop) for number in numbers}
    except ValueError:  # not the main thread: leave signals to the caller
        yield
        return
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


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
