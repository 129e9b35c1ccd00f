"""``intrimorph match``: the exact search for the least-work one-to-one correspondence
(thesis ch. 7)."""

from __future__ import annotations

from argparse import Namespace
from typing import Any

from .common import checked_output_file, load, nonnegative_float, reading_options


def add_parser(commands: Any) -> None:
    matching = commands.add_parser(
        "match",
        help="exact search for the least-work one-to-one correspondence (thesis ch. 7)",
    )
    matching.add_argument("a", metavar="A")
    matching.add_argument("b", metavar="B", help="topologically equivalent to A")
    matching.add_argument("-o", "--output", required=True, metavar="FILE", help="correspondence")
    matching.add_argument("--metric", choices=("egi", "edi"), default="egi")
    for name, default, what in (
        ("omega", 1.0, "area"),
        ("b", 1.0, "interior-angle bending"),
        ("s", 0.0, "edge stretching"),
        ("d", 1.0, "dihedral bending"),
        ("p", 1.0, "face sliding (EDI)"),
    ):
        matching.add_argument(
            f"--k-{name}",
            type=nonnegative_float,
            default=default,
            help=f"stiffness of {what} ({default:g})",
        )
    reading_options(matching)
    matching.set_defaults(run=run)


def run(args: Namespace) -> int:
    from ..correspondence import match
    from ..outputs import atomic_file

    sources = checked_output_file(args)
    a, b = load(args.a, args), load(args.b, args)
    found = match(
        a,
        b,
        metric=args.metric,
        k_omega=args.k_omega,
        k_b=args.k_b,
        k_s=args.k_s,
        k_d=args.k_d,
        k_p=args.k_p,
    )
    # Staged by intrimorph's own rule, so that a killed run's file is recognised.
    with atomic_file(args.output, inputs=sources) as temporary:
        found.correspondence().save(temporary)
    print(
        f"best W_{args.metric.upper()} = {found.work:.6g} over {found.isomorphisms} "
        f"orientation-preserving isomorphism(s) ({found.candidates} candidate start(s)); "
        f"wrote {args.output}"
    )
    return 0
