"""``intrimorph check``: a method's identity, translation and rotation invariance errors."""

from __future__ import annotations

from argparse import Namespace
from typing import Any

from ..morph import DEFAULT_METHOD, METHODS
from .common import (
    load,
    method_options,
    nonnegative_float,
    positive_int,
    progress_display,
    reading_options,
)


def add_parser(commands: Any) -> None:
    check = commands.add_parser(
        "check", help="identity, translation and rotation invariance errors of a method"
    )
    check.add_argument("a", metavar="A")
    check.add_argument("b", metavar="B")
    check.add_argument("--method", choices=METHODS, default=DEFAULT_METHOD)
    check.add_argument(
        "--trials",
        type=positive_int,
        default=5,
        metavar="K",
        help="random rigid motions of the inputs to try, half turns among them (default 5)",
    )
    check.add_argument(
        "--tolerance",
        type=nonnegative_float,
        default=1e-9,
        metavar="X",
        help="largest error, relative to the bounding-box diagonal, that "
        "passes (default 1e-9); exit 1 above it",
    )
    method_options(check)
    check.add_argument("-q", "--quiet", action="store_true")
    reading_options(check)
    check.set_defaults(run=run)


def run(args: Namespace) -> int:
    from ..report import check

    with progress_display(args.quiet) as progress:
        a, b = load(args.a, args), load(args.b, args)
        errors = check(
            a,
            b,
            args.method,
            trials=args.trials,
            progress=progress,
            refine=args.refine,
            normals=args.normals,
            volume=args.volume,
            sampling=args.sampling,
        )
    failed = [name for name, value in errors.items() if value > args.tolerance]
    print(
        f"{'criterion':<12} {'error':>10}  (relative to the bounding-box diagonal, "
        f"{args.trials} trials, tolerance {args.tolerance:g}, volume {args.volume})"
    )
    for name, value in errors.items():
        verdict = "FAIL" if name in failed else "ok"
        print(f"{name:<12} {value:>10.3e}  {verdict}")
    return 1 if failed else 0
