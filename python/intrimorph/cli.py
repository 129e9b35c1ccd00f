"""The ``intrimorph`` command.

Exit codes: 0 success, 2 bad input (an unreadable file, an invalid mesh, wrong usage) with
one clear line on standard error and no traceback, 1 for a check that ran and failed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager, contextmanager, nullcontext
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from . import __version__
from .errors import (
    IntrimorphError,
    IntrimorphWarning,
    MeshFormatError,
    MethodNotApplicableError,
)
from .examples import AUTOMATIC_EXAMPLES, EXAMPLES, GENERAL_EXAMPLES, load_example
from .export import Progress, write_morph
from .io import load_spec
from .mesh import PLANARITY_TOLERANCE, Mesh
from .morph import DEFAULT_METHOD, METHODS, Morph, plan_morph

if TYPE_CHECKING:
    from .correspondence import Correspondence


class UsageError(IntrimorphError):
    """A command line that names no valid input or option."""


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "run"):
        parser.print_help(sys.stderr)
        return 2
    with _warnings_to_stderr():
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

    def reading_options(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--weld",
            action="store_true",
            help="merge vertices at identical positions (files split at seams)",
        )
        p.add_argument(
            "--weld-tolerance",
            type=float,
            default=0.0,
            metavar="D",
            help="with --weld: merge vertices within this distance (grid of "
            "spacing D); default 0, exact",
        )

    def method_options(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--refine",
            type=int,
            default=0,
            metavar="K",
            help="intrinsic: K Gauss-Newton steps per frame towards the lerped edge lengths and "
            "dihedral angles (default 0)",
        )
        p.add_argument(
            "--normals",
            choices=("frames", "thesis"),
            default="frames",
            help="fag-edi, fag-egi: face normals from the frame form of the FAG interpolation "
            "(default) or the thesis's rule",
        )

    def video_options(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--video",
            metavar="FILE",
            help="also write a video (.mp4 or .gif), rendered by the viewer in headless Chromium",
        )
        p.add_argument(
            "--size",
            type=_size,
            default=(640, 480),
            metavar="WxH",
            help="video size in pixels, all panes together (default 640x480)",
        )

    info = commands.add_parser("info", help="counts, face sizes, genus, volume, bounding box")
    info.add_argument("mesh", metavar="MESH", help="mesh file (FILE#K: pose K of a glTF)")
    reading_options(info)
    info.set_defaults(run=_info)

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
    validate.set_defaults(run=_validate)

    morph = commands.add_parser("morph", help="morph A into B and write frames, GLB, metrics")
    morph.add_argument("a", metavar="A", help="start mesh (FILE#K: pose K of a glTF)")
    morph.add_argument("b", metavar="B", help="end mesh, same connectivity as A")
    morph.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder")
    morph.add_argument(
        "--frames",
        type=int,
        default=11,
        metavar="N",
        help="number of frames, t = k/(N-1) (default 11)",
    )
    morph.add_argument(
        "--method",
        choices=METHODS,
        default=DEFAULT_METHOD,
        help=f"interpolation method (default {DEFAULT_METHOD})",
    )
    morph.add_argument(
        "--triangulate",
        choices=("nonplanar", "all", "none"),
        default="nonplanar",
        help="which polygons to split into triangles "
        "before morphing (default: the non-planar ones)",
    )
    morph.add_argument(
        "--planarity-tolerance", type=float, default=PLANARITY_TOLERANCE, metavar="X"
    )
    morph.add_argument("--fps", type=float, default=10.0, help="GLB animation frame rate")
    method_options(morph)
    correspondence_option(morph)
    morph.add_argument("--strip", action="store_true", help="also write strip.png")
    morph.add_argument(
        "--html", action="store_true", help="also write morph.html, the interactive viewer"
    )
    video_options(morph)
    morph.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    reading_options(morph)
    morph.set_defaults(run=_morph)

    compare = commands.add_parser(
        "compare", help="run several methods on one pair; metrics, plots, strips, HTML"
    )
    compare.add_argument("a", metavar="A")
    compare.add_argument("b", metavar="B")
    compare.add_argument("-o", "--output", required=True, metavar="OUT")
    compare.add_argument(
        "--methods",
        default=",".join(METHODS),
        help=f"comma-separated (default {','.join(METHODS)})",
    )
    compare.add_argument("--frames", type=int, default=11, metavar="N")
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
    compare.set_defaults(run=_compare)

    view = commands.add_parser(
        "view", help="one self-contained HTML page to watch the morph, methods side by side"
    )
    view.add_argument("a", metavar="A")
    view.add_argument("b", metavar="B")
    view.add_argument("-o", "--output", required=True, metavar="FILE.html")
    view.add_argument(
        "--methods",
        default=f"{DEFAULT_METHOD},linear",
        help=f"comma-separated, one pane each (default {DEFAULT_METHOD},linear)",
    )
    view.add_argument("--frames", type=int, default=30, metavar="N")
    view.add_argument("--fps", type=float, default=10.0, help="play and video frame rate")
    view.add_argument(
        "--up", choices=("y", "z"), default="y", help="the axis shown upwards (default y)"
    )
    method_options(view)
    correspondence_option(view)
    video_options(view)
    view.add_argument("-q", "--quiet", action="store_true")
    reading_options(view)
    view.set_defaults(run=_view)

    batch = commands.add_parser(
        "batch", help="many morphs from a manifest on Dask: resumable, fault tolerant"
    )
    batch.add_argument("manifest", metavar="MANIFEST", help="jobs: .csv or .jsonl")
    batch.add_argument("-o", "--output", required=True, metavar="OUT")
    batch.add_argument(
        "--scheduler",
        default="local",
        metavar="local|ADDRESS",
        help="'local' (default): a cluster of worker processes on this machine; or the "
        "address of a running Dask scheduler (e.g. tcp://host:8786)",
    )
    batch.add_argument(
        "--workers", type=int, default=None, metavar="N", help="local worker processes"
    )
    batch.add_argument(
        "--retries", type=int, default=2, metavar="K", help="extra attempts per job (2)"
    )
    batch.add_argument(
        "--shared-filesystem",
        action="store_true",
        help="the workers of --scheduler ADDRESS see the client's files: they read inputs "
        "and write outputs by path instead of receiving and sending bytes (always so on "
        "the local cluster)",
    )
    batch.add_argument("-q", "--quiet", action="store_true")
    batch.set_defaults(run=_batch)

    check = commands.add_parser(
        "check", help="identity, translation and rotation invariance errors of a method"
    )
    check.add_argument("a", metavar="A")
    check.add_argument("b", metavar="B")
    check.add_argument("--method", choices=METHODS, default=DEFAULT_METHOD)
    check.add_argument("--trials", type=int, default=5, metavar="K")
    check.add_argument(
        "--tolerance",
        type=float,
        default=1e-9,
        metavar="X",
        help="largest error, relative to the bounding-box diagonal, that "
        "passes (default 1e-9); exit 1 above it",
    )
    method_options(check)
    check.add_argument("-q", "--quiet", action="store_true")
    reading_options(check)
    check.set_defaults(run=_check)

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
            f"--k-{name}", type=float, default=default, help=f"stiffness of {what} ({default:g})"
        )
    reading_options(matching)
    matching.set_defaults(run=_match)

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
    corresponding.set_defaults(run=_correspond)

    lod = commands.add_parser(
        "lod", help="simplify a triangle mesh and morph it into its level of detail"
    )
    lod.add_argument("a", metavar="A", help="triangle mesh")
    lod.add_argument("--faces", type=int, required=True, metavar="N", help="at most N faces")
    lod.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder")
    lod.add_argument(
        "--method",
        choices=("linear", "intrinsic", "two-phase", "two-phase-frames"),
        default="linear",
        help="linear (default: a level of detail does not rotate, and measured on spot and "
        "cheburashka at 10 %% and 1 %% linear keeps the volume within 3 %% where intrinsic "
        "loses up to 47 %% and the two-phase methods drift by more than the shape), "
        "intrinsic, two-phase or two-phase-frames",
    )
    lod.add_argument("--frames", type=int, default=11, metavar="N")
    lod.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    reading_options(lod)
    lod.set_defaults(run=_lod)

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
    demo.set_defaults(run=_demo)
    return parser


# ---- commands ----------------------------------------------------------------------------


def _load(spec: str, args: argparse.Namespace) -> Mesh:
    return load_spec(spec, weld=args.weld, weld_tolerance=args.weld_tolerance)


def _info(args: argparse.Namespace) -> int:
    mesh = _load(args.mesh, args)
    lo, hi = mesh.bounding_box
    histogram = ", ".join(
        f"{size}-gons: {count}" if size > 4 else f"{('triangles', 'quads')[size - 3]}: {count}"
        for size, count in mesh.face_size_histogram().items()
    )
    nonplanar = mesh.nonplanar_faces()
    lines = [
        f"{args.mesh}",
        f"  vertices {mesh.vertex_count}, edges {mesh.edge_count}, faces {mesh.face_count}",
        f"  faces by size: {histogram}",
        f"  Euler characteristic {mesh.euler_characteristic}, genus {mesh.genus}",
        "  closed: yes, manifold: yes, consistently oriented: yes, connected: yes",
        f"  volume {mesh.volume:.9g}, surface area {mesh.surface_area:.9g}",
        f"  centroid {_vector(mesh.centroid)}",
        f"  bounding box {_vector(lo)} to {_vector(hi)}",
        f"  non-planar faces (> {PLANARITY_TOLERANCE:g}): {len(nonplanar)}"
        + (f", worst {mesh.face_nonplanarity.max():.3g}" if len(nonplanar) else ""),
    ]
    print("\n".join(lines))
    return 0


def _vector(v: Any) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"


def _validate(args: argparse.Namespace) -> int:
    if args.correspondence and len(args.meshes) != 2:
        raise UsageError("--correspondence needs exactly two meshes, A and B")
    failures = 0
    loaded = []
    for spec in args.meshes:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                mesh = _load(spec, args)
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
        from .correspondence import Correspondence

        correspondence = Correspondence.load(args.correspondence, *loaded)
        print(
            f"{args.correspondence}: valid correspondence (super-graph of "
            f"{correspondence.vertex_count} vertices and {len(correspondence.faces)} faces)"
        )
    return 2 if failures else 0


def _check_frames_and_video(args: argparse.Namespace) -> None:
    """Refuses, before any work, what would fail at the end."""
    if args.frames < 2:
        raise UsageError(f"--frames must be at least 2, got {args.frames}")
    if args.video:
        from .viewer import video_suffix

        video_suffix(Path(args.video))


def _morph(args: argparse.Namespace) -> int:
    _check_frames_and_video(args)
    output = Path(args.output)
    with _progress(args.quiet) as progress:
        a, b, general = _pair(args)
        plan = plan_morph(
            a,
            b,
            args.method,
            correspondence=general,
            refine=args.refine,
            normals=args.normals,
            triangulate=args.triangulate,
            planarity_tolerance=args.planarity_tolerance,
        )
        progress("plan", 1, 1)
        title = f"{args.method}: {Path(args.a).name} → {Path(args.b).name}"
        write_morph(
            plan,
            output,
            args.frames,
            strip=args.strip,
            frames_per_second=args.fps,
            progress=progress,
            title=title,
            html=args.html,
        )
        if args.video:
            from .viewer import write_video

            write_video(
                args.video, [plan], args.frames, size=args.size,
                frames_per_second=args.fps, title=title, progress=progress,
            )  # fmt: skip
    if not args.quiet:
        extra = ", morph.html" if args.html else ""
        video = f" and {args.video}" if args.video else ""
        print(f"wrote {args.frames} frames, morph.glb{extra} and metrics.json to {output}{video}")
    return 0


def _size(text: str) -> tuple[int, int]:
    width, _, height = text.lower().partition("x")
    if not (width.isdigit() and height.isdigit()) or min(int(width), int(height)) < 16:
        raise argparse.ArgumentTypeError(f"a size is WIDTHxHEIGHT of at least 16, got {text!r}")
    return int(width), int(height)


def _view(args: argparse.Namespace) -> int:
    from .viewer import write_video, write_viewer

    _check_frames_and_video(args)
    methods = _methods(args.methods)
    with _progress(args.quiet) as progress:
        a, b, general = _pair(args)
        plans = [
            plan_morph(
                a, b, method, correspondence=general, refine=args.refine, normals=args.normals
            )
            for method in methods
        ]
        progress("plan", 1, 1)
        title = f"{Path(args.a).name} → {Path(args.b).name}"
        write_viewer(
            args.output, plans, args.frames, title=title, up=args.up,
            frames_per_second=args.fps, progress=progress,
        )  # fmt: skip
        if args.video:
            write_video(
                args.video, plans, args.frames, size=args.size, up=args.up,
                frames_per_second=args.fps, title=title, progress=progress,
            )  # fmt: skip
    if not args.quiet:
        video = f" and {args.video}" if args.video else ""
        print(f"wrote the viewer of {', '.join(methods)} to {args.output}{video}")
    return 0


def correspondence_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--correspondence",
        metavar="FILE|search",
        help="a correspondence file (from `match`, `correspond`, `lod` or the API; collapses "
        "and surface points allowed), or 'search' for the exact search (EGI metric); "
        "default: vertex i of A is vertex i of B when A and B share connectivity, otherwise "
        "the correspondence `correspond` builds",
    )
    improve_option(parser)


def improve_option(parser: argparse.ArgumentParser) -> None:
    """The options of a correspondence built for meshes of different connectivity."""
    parser.add_argument(
        "--improve",
        type=int,
        default=60,
        metavar="N",
        help="for meshes of different connectivity: improvement steps of each spherical "
        "embedding (default 60; 0 keeps the starts)",
    )
    parser.add_argument(
        "--feature",
        action="append",
        default=[],
        metavar="I:J",
        help="for meshes of different connectivity: vertex I of A must become vertex J of "
        "B (repeatable)",
    )
    parser.add_argument(
        "--features",
        metavar="FILE",
        help="a JSON file of feature pairs [[I, J], ...], added to --feature",
    )
    size = parser.add_mutually_exclusive_group()
    size.add_argument(
        "--snap",
        type=float,
        metavar="EPS",
        help="for meshes of different connectivity: move each point of the common mesh "
        "within EPS (a fraction of its edge, 0 < EPS ≤ 1) of a corner onto it, on each side "
        "separately, and contract what collapses on both: fewer vertices and slivers, some "
        "faces degenerate at one end (default: the exact overlay)",
    )
    size.add_argument(
        "--compact",
        action="store_true",
        help="for meshes of different connectivity: snap every point (--snap 1), the "
        "thesis's super-graph of vertex-to-vertex maps, about the size of A and B together",
    )


def _features(args: argparse.Namespace) -> list[tuple[int, int]]:
    pairs: list[tuple[int, int]] = []
    for text in args.feature:
        try:
            i, j = (int(x) for x in text.split(":"))
        except ValueError:
            raise UsageError(f"--feature {text!r}: expected I:J, two vertex indices") from None
        pairs.append((i, j))
    if args.features:
        try:
            document = json.loads(Path(args.features).read_text())
            pairs += [(int(i), int(j)) for i, j in document]
        except OSError as error:
            raise UsageError(f"{args.features}: {error.strerror}") from None
        except (ValueError, TypeError) as error:
            raise UsageError(
                f"{args.features}: expected a JSON list of [I, J] pairs ({error})"
            ) from None
    return pairs


#: Common meshes with more vertices than this are reported as large.
LARGE_COMMON_MESH = 500_000


def _build_correspondence(args: argparse.Namespace, a: Mesh, b: Mesh) -> Correspondence:
    from .spherical import correspond, snap_fraction

    if args.improve < 0:
        raise UsageError(f"--improve must be 0 or more, got {args.improve}")
    try:
        snap = snap_fraction(args.snap, args.compact)
    except ValueError as error:
        raise UsageError(f"--{error}") from None
    mode = "exact overlay" if snap is None else "compact" if snap == 1.0 else f"snapped {snap:g}"
    if not args.quiet:
        print(
            f"{a.name or 'A'} ({a.vertex_count} vertices) and {b.name or 'B'} "
            f"({b.vertex_count} vertices) have different connectivity: building their "
            f"correspondence (spherical embeddings, alignment, {mode})",
            file=sys.stderr,
        )
    features = _features(args)
    status: AbstractContextManager[Any] = nullcontext()
    if not args.quiet and sys.stderr.isatty():
        from rich.console import Console

        status = Console(file=sys.stderr).status("spherical embeddings, alignment, overlay…")
    start = time.perf_counter()
    with status:
        common = correspond(a, b, improve=args.improve, features=features, snap=snap)
    seconds = time.perf_counter() - start
    report = common.report
    if not args.quiet:
        snapped = ""
        if snap is not None:
            snapped = (
                f", {report['contracted_vertices']} vertices contracted, "
                f"{sum(report['repaired_vertices'])} points kept exact"
            )
        print(
            f"common mesh: {report['vertices']} vertices, {report['faces']} faces, "
            f"{report['crossings']} edge crossings{snapped} ({seconds:.2f} s)",
            file=sys.stderr,
        )
    if report["vertices"] > LARGE_COMMON_MESH:
        hint = "; --compact makes it about the size of the inputs together" if snap is None else ""
        warnings.warn(
            f"the common mesh is large ({report['vertices']} vertices, {report['faces']} "
            "triangles): its morph needs about "
            f"{2 * report['faces'] // 1000} MB and planning it takes a while{hint}",
            IntrimorphWarning,
            stacklevel=2,
        )
    return common.correspondence


def _pair(args: argparse.Namespace) -> tuple[Mesh, Mesh, Correspondence | None]:
    """A and B as --correspondence says: a one-to-one pair on one connectivity, or the
    general correspondence (collapses, surface points) to morph under."""
    a = _load(args.a, args)
    b = _load(args.b, args)
    if args.correspondence == "search":
        from .correspondence import match

        return a, match(a, b).relabelled_b(), None
    if args.correspondence:
        from .correspondence import pair_under

        return pair_under(args.correspondence, a, b)
    if not a.same_connectivity(b):
        from .spherical import under

        return under(_build_correspondence(args, a, b), a, b)
    return a, b, None


def _correspond(args: argparse.Namespace) -> int:
    a, b = _load(args.a, args), _load(args.b, args)
    correspondence = _build_correspondence(args, a, b)
    correspondence.save(args.output)
    if not args.quiet:
        print(f"wrote {args.output}", file=sys.stderr)
    return 0


def _methods(text: str) -> list[str]:
    methods = [m.strip() for m in text.split(",") if m.strip()]
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise UsageError(
            f"unknown method(s) {', '.join(unknown) or '(none given)'}: choose from "
            f"{', '.join(METHODS)}"
        )
    return methods


def _lod(args: argparse.Namespace) -> int:
    from .correspondence import simplify
    from .export import atomic_directory
    from .io import save

    if args.frames < 2:
        raise UsageError(f"--frames must be at least 2, got {args.frames}")
    if args.faces < 4:
        raise UsageError(f"--faces must be at least 4, got {args.faces}")
    with _progress(args.quiet) as progress:
        a = _load(args.a, args)
        simplified, correspondence = simplify(a, faces=args.faces)
        progress("simplify", 1, 1)
        plan = Morph.general(correspondence, method=args.method)
        with atomic_directory(Path(args.output)) as staging:
            save(simplified, staging / "simplified.obj")
            correspondence.save(staging / "correspondence.json")
            write_morph(
                plan, staging / "morph", args.frames, progress=progress, title=f"LOD {args.method}"
            )
    if not args.quiet:
        print(
            f"wrote {args.output}/simplified.obj ({simplified.face_count} faces, "
            f"{simplified.vertex_count} vertices), correspondence.json and morph/ "
            f"({args.frames} frames, {args.method})"
        )
    return 0


def _match(args: argparse.Namespace) -> int:
    from .correspondence import match

    a, b = _load(args.a, args), _load(args.b, args)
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
    found.correspondence().save(args.output)
    print(
        f"best W_{args.metric.upper()} = {found.work:.6g} over {found.isomorphisms} "
        f"orientation-preserving isomorphism(s) ({found.candidates} candidate start(s)); "
        f"wrote {args.output}"
    )
    return 0


def _compare(args: argparse.Namespace) -> int:
    from .report import compare

    if args.frames < 2:
        raise UsageError(f"--frames must be at least 2, got {args.frames}")
    methods = _methods(args.methods)
    with _progress(args.quiet) as progress:
        a, b, general = _pair(args)
        compare(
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
        )
    if not args.quiet:
        print(f"wrote the comparison of {', '.join(methods)} to {args.output}/index.html")
    return 0


def _batch(args: argparse.Namespace) -> int:
    from .batching import batch, read_manifest

    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, got {args.workers}")
    if args.retries < 0:
        raise UsageError(f"--retries must be 0 or more, got {args.retries}")
    jobs = read_manifest(args.manifest)
    client = None
    if args.scheduler != "local":
        try:
            from distributed import Client
        except ImportError as error:
            raise UsageError("batches run on Dask: pip install 'intrimorph[batch]'") from error
        try:
            client = Client(args.scheduler, timeout="10s")
        except OSError as error:
            raise UsageError(
                f"cannot reach the Dask scheduler {args.scheduler}: {error}"
            ) from error

    def dashboard(link: str) -> None:
        if not args.quiet:
            print(f"Dask dashboard: {link}", file=sys.stderr)

    try:
        with _progress(args.quiet) as progress:
            summary = batch(
                jobs, args.output, client=client, workers=args.workers, retries=args.retries,
                shared_filesystem=args.shared_filesystem or client is None, progress=progress,
                on_dashboard=dashboard,
            )  # fmt: skip
    finally:
        if client is not None:
            client.close()
    counts = summary.status_counts()
    if not args.quiet:
        told = ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
        where = Path(args.output) / "batch.json"
        print(f"{len(summary.rows)} jobs ({told}) in {summary.seconds:.1f} s: {where}")
        for row in summary.rows:
            if row["status"] == "failed":
                print(f"  {row['name']}: {row.get('error')}", file=sys.stderr)
    return 1 if counts.get("failed") else 0


def _check(args: argparse.Namespace) -> int:
    from .report import check

    with _progress(args.quiet) as progress:
        a, b = _load(args.a, args), _load(args.b, args)
        errors = check(
            a,
            b,
            args.method,
            trials=args.trials,
            progress=progress,
            refine=args.refine,
            normals=args.normals,
        )
    failed = [name for name, value in errors.items() if value > args.tolerance]
    print(
        f"{'criterion':<12} {'error':>10}  (relative to the bounding-box diagonal, "
        f"{args.trials} trials, tolerance {args.tolerance:g})"
    )
    for name, value in errors.items():
        verdict = "FAIL" if name in failed else "ok"
        print(f"{name:<12} {value:>10.3e}  {verdict}")
    return 1 if failed else 0


def _demo(args: argparse.Namespace) -> int:
    root = Path(args.output)
    methods = [args.method] if args.method else list(METHODS)
    with _progress(args.quiet) as progress:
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
            from .spherical import correspond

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
    args: argparse.Namespace,
    progress: Progress,
    *,
    say_left_out: bool,
) -> None:
    """One example's folder: every method that applies (outputs and strip), and all of
    them side by side, one row each, as in the thesis's figures."""
    from .morph import frame_times
    from .render import render_strip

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
    args: argparse.Namespace,
    progress: Progress,
) -> None:
    """The example's viewer page and, where a Chromium is found, its video: every method
    side by side."""
    from .errors import IntrimorphError, ViewerNotBuiltError
    from .viewer import render_video, write_viewer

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


def _say_once(args: argparse.Namespace, message: str) -> None:
    said: set[str] = args.__dict__.setdefault("said", set())
    if message not in said and not args.quiet:
        print(f"intrimorph demo: {message}", file=sys.stderr)
    said.add(message)


# ---- terminal helpers ------------------------------------------------------------------


@contextmanager
def _progress(quiet: bool, stream: TextIO | None = None) -> Iterator[Progress]:
    """A progress callback: a rich progress display on a terminal, silent when piped or
    with --quiet."""
    stream = stream or sys.stderr
    if quiet or not stream.isatty():
        yield lambda stage, done, total: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TaskID, TextColumn

    tasks: dict[str, TaskID] = {}
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        console=Console(file=stream),
        transient=True,
    ) as bar:

        def update(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(stage, total=total)
            bar.update(tasks[stage], completed=done, total=total)

        yield update


@contextmanager
def _warnings_to_stderr() -> Iterator[None]:
    """Warnings as one plain line each ("intrimorph: warning: ..."), no source lines."""
    previous: Callable[..., None] = warnings.showwarning

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        print(f"intrimorph: warning: {message}", file=sys.stderr)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = previous


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())


__all__ = ["MeshFormatError", "main"]
