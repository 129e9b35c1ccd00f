"""What the commands share: their common options, loading the inputs (and pairing them
under a correspondence), progress on a terminal and warnings as plain lines."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from argparse import Namespace
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from ..computed import Progress
from ..errors import IntrimorphError, IntrimorphWarning
from ..io import load_spec, weld_option_named
from ..mesh import PLANARITY_TOLERANCE, Mesh
from ..morph import METHODS, REFINE_TRIANGLE_LIMIT, methods_with

if TYPE_CHECKING:
    from ..correspondence import Correspondence
    from ..pairing import MorphPair
    from ..spherical import CommonMesh


class UsageError(IntrimorphError):
    """A command line that names no valid input or option."""


# ---- option values: argparse refuses a bad one, naming the option (exit 2) --------------

#: The most frames a command accepts: far more than any animation needs; the free disk
#: space is checked as well.
MOST_FRAMES = 1_000_000
#: The largest video side, in pixels.
LARGEST_VIDEO_SIDE = 8192


def _number(text: str, kind: type[float] | type[int]) -> float:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    value = _number(text, float)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be more than 0, got {text}")
    return value


def nonnegative_float(text: str) -> float:
    value = _number(text, float)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {text}")
    return value


def fraction(text: str) -> float:
    """A number in (0, 1]."""
    value = _number(text, float)
    if not 0 < value <= 1:
        raise argparse.ArgumentTypeError(f"must be more than 0 and at most 1, got {text}")
    return value


def _integer(text: str, least: int, most: int | None = None) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < least or (most is not None and value > most):
        bound = f"at least {least}" + (f" and at most {most}" if most is not None else "")
        raise argparse.ArgumentTypeError(f"must be {bound}, got {text}")
    return value


def nonnegative_int(text: str) -> int:
    return _integer(text, 0)


def positive_int(text: str) -> int:
    return _integer(text, 1)


def frame_count(text: str) -> int:
    """At least 2 frames (t = 0 and t = 1), at most :data:`MOST_FRAMES`."""
    return _integer(text, 2, MOST_FRAMES)


def face_count(text: str) -> int:
    """At least 4 faces: the smallest closed polyhedron."""
    return _integer(text, 4)


def frames_option(parser: argparse.ArgumentParser, default: int) -> None:
    parser.add_argument(
        "--frames",
        type=frame_count,
        default=default,
        metavar="N",
        help=f"number of frames, t = k/(N-1), 2 to {MOST_FRAMES} (default {default}); the "
        "end frames are the inputs exactly (for meshes of different connectivity, the end "
        "whose connectivity the frames have; the other lies on its surface)",
    )


def fps_option(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--fps", type=positive_float, default=10.0, help=f"{what} (frames per second, default 10)"
    )


def overwrite_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing output folder that intrimorph did not write, with "
        "everything in it (without it such a folder is refused; a folder intrimorph wrote "
        "is replaced anyway)",
    )


def planarity_option(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument(
        "--planarity-tolerance",
        type=nonnegative_float,
        default=PLANARITY_TOLERANCE,
        metavar="X",
        help=f"{what} off their plane by more than X of their diameter (largest distance of "
        f"a vertex from the best-fit plane over the face's diameter; default "
        f"{PLANARITY_TOLERANCE:g})",
    )


def inputs_of(args: Namespace) -> list[str]:
    """Every file the command line names as an input (outputs must not touch them)."""
    named = [getattr(args, key, None) for key in ("a", "b", "mesh", "manifest")]
    named += list(getattr(args, "meshes", None) or [])
    named += [getattr(args, "correspondence", None), getattr(args, "features", None)]
    return [str(n) for n in named if n]


def checked_output_folder(args: Namespace) -> list[Path]:
    """Refuses, before any work, an output folder that must not be written (the rule of
    :mod:`intrimorph.outputs`); returns the inputs, resolved, for the writers."""
    from ..outputs import check_output_folder, input_paths

    sources = input_paths(inputs_of(args))
    check_output_folder(
        args.output, sources, overwrite=args.overwrite, overwrite_named="--overwrite"
    )
    return sources


def checked_output_file(args: Namespace) -> list[Path]:
    """Refuses, before any work, a single-file output that is an input or a folder;
    returns the inputs, resolved, for the writer."""
    from ..outputs import check_output_file, input_paths

    sources = input_paths(inputs_of(args))
    check_output_file(args.output, sources)
    return sources


def reading_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--weld",
        action="store_true",
        help="merge vertices at identical positions (files split at seams)",
    )
    p.add_argument(
        "--weld-tolerance",
        type=nonnegative_float,
        default=0.0,
        metavar="D",
        help="with --weld: merge vertices within this distance (grid of "
        "spacing D); default 0, exact",
    )


def method_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--refine",
        type=nonnegative_int,
        default=0,
        metavar="K",
        help=f"{', '.join(methods_with('refine'))}: K Gauss-Newton steps per frame towards "
        f"the lerped edge lengths and dihedral angles (default 0; refused above "
        f"{REFINE_TRIANGLE_LIMIT:,} triangles, where each frame would need gigabytes)",
    )
    p.add_argument(
        "--volume",
        choices=("lerp", "none"),
        default="lerp",
        help=f"{', '.join(methods_with('volume'))}: keep each in-between's volume within "
        "1.25 %% (0.5 %% with --refine) of the lerp of the end volumes (default), or leave it "
        "as the reconstruction gives it",
    )
    p.add_argument(
        "--sampling",
        choices=("auto", "on", "off"),
        default="auto",
        help="intrinsic without --refine: reconstruct the in-between at 7 times in the plan "
        "(13 where 7 are near enough) and make every frame the cubic through the 4 nearest "
        "samples (a frame then costs milliseconds instead of two sparse solves); kept only "
        "where the plan's estimate of the frames' deviation is within 4e-5 of the keys' size. "
        "auto (default): from 30,000 vertices on; on: any size; off: never",
    )
    p.add_argument(
        "--normals",
        choices=("frames", "thesis"),
        default="frames",
        help=f"{', '.join(methods_with('normals'))}: face normals from the frame form of the "
        "FAG interpolation (default) or the thesis's rule",
    )


def check_method_options(args: Namespace) -> None:
    """The method options that exclude each other, refused before any work."""
    if getattr(args, "sampling", None) == "on" and getattr(args, "refine", 0) > 0:
        raise UsageError(
            "--sampling on does not apply with --refine: every refined frame is solved"
        )


def video_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--video",
        metavar="FILE",
        help="also write a video (.mp4 or .gif), rendered by the viewer in headless Chromium",
    )
    p.add_argument(
        "--size",
        type=size,
        default=(640, 480),
        metavar="WxH",
        help="video size in pixels, all panes together (default 640x480)",
    )


def correspondence_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--correspondence",
        metavar="FILE|search",
        help="a correspondence file (from `match`, `correspond`, `lod` or the API; collapses "
        "and surface points allowed), or 'search' for the exact search (EGI metric); "
        "default: vertex i of A is vertex i of B when A and B share connectivity, otherwise "
        "the correspondence `correspond` builds",
    )
    parser.add_argument(
        "--domain",
        choices=("resampled", "overlay"),
        help="for meshes of different connectivity: what is morphed. 'resampled' (the "
        "default): the connectivity of A (of B when B has more than 1.5 times A's vertices) "
        "resampled onto the other surface through the correspondence, that end within the "
        "deviation reported; 'overlay': the exact overlay (exact ends, about nine times the "
        "vertices, slivers; implied by --snap and --compact)",
    )
    improve_option(parser)


def improve_option(parser: argparse.ArgumentParser) -> None:
    """The options of a correspondence built for meshes of different connectivity."""
    parser.add_argument(
        "--improve",
        type=nonnegative_int,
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
    parser.add_argument(
        "--automatic-map",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="for meshes of different connectivity that are poses of one subject (200 to "
        "30 000 vertices each): fit a functional map between them, refine it by "
        "registering A onto B, and build the common mesh through it; where the map is "
        "unreliable it is not used, with a warning (on by default, 2-4 s at 7 k "
        "vertices; --no-automatic-map aligns the spherical embeddings rigidly instead)",
    )
    size = parser.add_mutually_exclusive_group()
    size.add_argument(
        "--snap",
        type=fraction,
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


def load(spec: str, args: Namespace) -> Mesh:
    with weld_option_named("--weld"):
        return load_spec(spec, weld=args.weld, weld_tolerance=args.weld_tolerance)


def check_video_option(args: Namespace) -> None:
    """Refuses, before any work, a --video that would fail at the end (suffix, Chromium,
    the video packages, a folder that cannot be written, an input's path)."""
    if args.video:
        from ..outputs import input_paths
        from ..viewer import check_video

        check_video(args.video, input_paths(inputs_of(args)))


def size(text: str) -> tuple[int, int]:
    width, _, height = text.lower().partition("x")
    if not (width.isdigit() and height.isdigit()) or not all(
        16 <= int(side) <= LARGEST_VIDEO_SIDE for side in (width, height)
    ):
        raise argparse.ArgumentTypeError(
            f"a size is WIDTHxHEIGHT, each 16 to {LARGEST_VIDEO_SIDE}, got {text!r}"
        )
    return int(width), int(height)


def parse_methods(text: str) -> list[str]:
    methods = [m.strip() for m in text.split(",") if m.strip()]
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise UsageError(
            f"unknown method(s) {', '.join(unknown) or '(none given)'}: choose from "
            f"{', '.join(METHODS)}"
        )
    return methods


def parse_features(args: Namespace, a: Mesh, b: Mesh) -> list[tuple[int, int]]:
    """The feature pairs of ``--feature I:J`` and ``--features FILE``: whole vertex indices of
    A and of B, checked here so that a bad one is named by its option, not by the engine."""
    pairs: list[tuple[int, int]] = []
    for text in args.feature:
        parts = text.split(":")
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise UsageError(f"--feature {text!r}: expected I:J, two vertex indices")
        pairs.append((int(parts[0]), int(parts[1])))
    if args.features:
        pairs += _feature_file(args.features)
    for i, j in pairs:
        for index, mesh, side in ((i, a, "A"), (j, b, "B")):
            if index >= mesh.vertex_count:
                raise UsageError(
                    f"feature {i}:{j}: {side} has no vertex v{index} (it has "
                    f"{mesh.vertex_count} vertices)"
                )
    return pairs


def _feature_file(path: str) -> list[tuple[int, int]]:
    from ..strict_json import StrictJsonError, parse

    try:
        document = parse(Path(path).read_bytes())
    except IsADirectoryError:
        raise UsageError(f"--features {path}: is a directory") from None
    except OSError as error:
        raise UsageError(f"--features {path}: {error.strerror}") from None
    except StrictJsonError as error:
        raise UsageError(f"--features {path}: {error}") from None
    expected = f"--features {path}: expected a JSON list of [I, J] vertex index pairs"
    if not isinstance(document, list):
        raise UsageError(expected)
    pairs = []
    for k, pair in enumerate(document):
        if not (
            isinstance(pair, list)
            and len(pair) == 2
            and all(type(x) is int and x >= 0 for x in pair)
        ):
            raise UsageError(f"{expected}; item {k} is {json.dumps(pair)[:40]}")
        pairs.append((pair[0], pair[1]))
    return pairs


#: Common meshes with more vertices than this are reported as large.
LARGE_COMMON_MESH = 500_000


def build_correspondence(args: Namespace, a: Mesh, b: Mesh) -> Correspondence:
    """The exact overlay's correspondence (snapped as the options say), for `correspond`."""
    return build_common(args, a, b, domain="overlay").correspondence


def build_common(args: Namespace, a: Mesh, b: Mesh, *, domain: str | None) -> CommonMesh:
    """The common mesh the options ask for, with one line on each step (without --quiet);
    the domain refused with snapping in one line (:class:`UsageError`)."""
    from ..domain import RESAMPLED, domain_for
    from ..spherical import correspond, snap_fraction

    try:
        snap = snap_fraction(args.snap, args.compact)
    except ValueError as error:
        raise UsageError(f"--{error}") from None
    try:
        domain = domain_for(domain, snap)
    except ValueError:
        raise UsageError(
            "--domain resampled: --snap and --compact act on the exact overlay; give "
            "--domain overlay with them (or leave --domain out)"
        ) from None
    mode = "exact overlay" if snap is None else "compact" if snap == 1.0 else f"snapped {snap:g}"
    if domain == RESAMPLED:
        mode += ", resampled domain"
    features = parse_features(args, a, b)
    if not args.quiet:
        print(
            f"{a.name or 'A'} ({a.vertex_count} vertices) and {b.name or 'B'} "
            f"({b.vertex_count} vertices) "
            + (
                "share their connectivity (a morph needs no correspondence: vertex i is "
                "vertex i); building their common mesh as asked"
                if a.same_connectivity(b)
                else "have different connectivity: building their correspondence"
            )
            + f" (spherical embeddings, alignment, {mode})",
            file=sys.stderr,
        )
    status: AbstractContextManager[Any] = nullcontext()
    if not args.quiet and sys.stderr.isatty():
        from rich.console import Console

        status = Console(file=sys.stderr).status("spherical embeddings, alignment, overlay…")
    start = time.perf_counter()
    with status:
        common = correspond(
            a, b, improve=args.improve, features=features, snap=snap,
            automatic=args.automatic_map, domain=domain,
        )  # fmt: skip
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
        if "map_confidence" in report:
            print(
                f"automatic map: confidence {report['map_confidence']:.0%}, "
                f"{'used' if report['map_used'] else 'not used'} ({report['map_seconds']:.1f} s)",
                file=sys.stderr,
            )
        elif "map_skipped" in report:
            print(f"automatic map: skipped ({report['map_skipped']})", file=sys.stderr)
        if "domain_side" in report:
            print(domain_line(a, b, report), file=sys.stderr)
    if "domain_side" not in report and report["vertices"] > LARGE_COMMON_MESH:
        hint = "; --compact makes it about the size of the inputs together" if snap is None else ""
        warnings.warn(
            f"the common mesh is large ({report['vertices']} vertices, {report['faces']} "
            "triangles): its morph needs about "
            f"{2 * report['faces'] // 1000} MB and planning it takes a while{hint}",
            IntrimorphWarning,
            stacklevel=2,
        )
    return common


def domain_line(a: Mesh, b: Mesh, report: dict[str, Any]) -> str:
    """The resampled domain in one line: whose connectivity, how far its other end lies
    from that surface, how many of that mesh's vertices it meets exactly."""
    near, far = (a, b) if report["domain_side"] == "a" else (b, a)
    crossings = report.get("far_crossings", -1)
    crossing = f", {crossings} self-intersecting face pairs there" if crossings > 0 else ""
    return (
        f"domain: {near.name or 'the mesh'}'s connectivity ({report['domain_vertices']} "
        f"vertices) resampled onto {far.name or 'the other'}, within "
        f"{100 * report['deviation_mean']:.2f} % mean / {100 * report['deviation_max']:.2f} % "
        f"max of its diagonal, {report['corners_met']} of its {far.vertex_count} vertices "
        f"met exactly{crossing} ({report['domain_seconds']:.2f} s)"
    )


def pair(args: Namespace, reports: list[dict[str, Any]] | None = None) -> MorphPair:
    """A and B as --correspondence says (:func:`~intrimorph.pairing.prepare_pair`), the
    correspondence of meshes of different connectivity built with the command's options;
    a correspondence file's exact overlay is morphed on its resampled domain (as one built
    here), with its line on the domain. ``reports``: the common mesh's or the domain's
    report is appended to it."""
    from ..pairing import prepare_pair

    a = load(args.a, args)
    b = load(args.b, args)
    domain = getattr(args, "domain", None)
    search = args.correspondence == "search"
    given = args.correspondence is not None and not search
    built_options = [
        ("--feature", bool(args.feature)),
        ("--features", bool(args.features)),
        ("--snap", getattr(args, "snap", None) is not None),
        ("--compact", bool(getattr(args, "compact", False))),
    ]
    for option, used in built_options:
        if used and args.correspondence is not None:
            raise UsageError(
                f"{option} shapes a correspondence built here: it does not apply with "
                + (
                    "--correspondence search (the exact search relabels B onto A)"
                    if search
                    else "--correspondence (a file has its own; leave one of them out)"
                )
            )
    # Checked once: a pair of meshes is compared vertex by vertex.
    one_connectivity = args.correspondence is None and a.same_connectivity(b)
    ignored = [option for option, used in built_options if used] if one_connectivity else []
    if domain is not None and (search or one_connectivity):
        ignored.append("--domain")
    if ignored:
        why = (
            "the exact search gives a one-to-one pair"
            if search
            else f"{a.name or 'A'} and {b.name or 'B'} share theirs: vertex i is vertex i"
        )
        warnings.warn(
            f"{', '.join(ignored)} {'applies' if len(ignored) == 1 else 'apply'} to meshes of "
            f"different connectivity: ignored ({why})",
            IntrimorphWarning,
            stacklevel=2,
        )
    method = getattr(args, "method", None)
    collapsing = methods_with("general_correspondence")
    building = args.correspondence is None and not one_connectivity
    if building and getattr(args, "compact", False) and method and method not in collapsing:
        # Compact always collapses faces at an end, so it is morphed under the general
        # correspondence: refused here rather than after the correspondence is built.
        raise UsageError(
            f"--compact collapses faces at an end, which --method {method} cannot "
            f"morph: use one of {', '.join(collapsing)} (or leave out --compact)"
        )
    found: list[dict[str, Any]] = [] if reports is None else reports
    morphed = prepare_pair(
        a,
        b,
        args.correspondence,
        domain=domain,
        build=lambda a, b: build_common(args, a, b, domain=domain),
        reports=found,
    )
    if given and found and "domain_side" in found[-1] and not args.quiet:
        print(domain_line(a, b, found[-1]), file=sys.stderr)
    return morphed


def correspondence_metrics(reports: list[dict[str, Any]]) -> dict[str, Any] | None:
    """What ``metrics.json`` keeps of the correspondence built or the domain resampled
    (the map's confidence and use, the domain's size and deviation, the warnings): the
    report's numbers, flags and texts, under ``"correspondence"``; None without one."""
    if not reports:
        return None
    import numpy as np

    kept = {
        key: value.item() if isinstance(value, np.generic) else value
        for key, value in reports[-1].items()
        if isinstance(value, bool | int | float | str | np.integer | np.floating)
    }
    return {"correspondence": kept}


@contextmanager
def progress_display(quiet: bool, stream: TextIO | None = None) -> Iterator[Progress]:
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
def warnings_to_stderr() -> Iterator[None]:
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
