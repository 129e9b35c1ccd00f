"""``intrimorph morph``: morph A into B (or through poses P0 … Pn) and write the frames, the
GLB and the metrics."""

from __future__ import annotations

from argparse import ArgumentTypeError, Namespace
from pathlib import Path
from typing import Any, cast

from ..computed import Progress
from ..export import write_morph
from ..morph import DEFAULT_METHOD, METHODS, Morph, plan_morph
from ..sequence import Sequence
from .common import (
    UsageError,
    check_video_option,
    checked_output_folder,
    correspondence_metrics,
    correspondence_option,
    fps_option,
    frames_option,
    inputs_of,
    load,
    method_options,
    overwrite_option,
    pair,
    planarity_option,
    progress_display,
    reading_options,
    video_options,
)


def add_parser(commands: Any) -> None:
    morph = commands.add_parser(
        "morph", help="morph A into B (or through poses P0 … Pn) and write frames, GLB, metrics"
    )
    morph.add_argument("a", metavar="A", help="start mesh (FILE#K: pose K of a glTF)")
    morph.add_argument(
        "b",
        metavar="B",
        help="end mesh: the same connectivity as A (vertex i is vertex i), or any other closed "
        "genus-zero mesh (the correspondence is then built automatically)",
    )
    morph.add_argument(
        "meshes",
        nargs="*",
        metavar="P",
        help="further poses: a keyframe sequence A, B, P… of one connectivity, morphed along "
        "a C1 spline through every key (intrinsic, or linear between consecutive keys)",
    )
    morph.add_argument("-o", "--output", required=True, metavar="OUT", help="output folder")
    overwrite_option(morph)
    frames_option(morph, 11)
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
    planarity_option(morph, "with --triangulate nonplanar: split the polygons of A or B")
    fps_option(morph, "GLB animation and video frame rate")
    method_options(morph)
    correspondence_option(morph)
    morph.add_argument("--strip", action="store_true", help="also write strip.png")
    morph.add_argument(
        "--html", action="store_true", help="also write morph.html, the interactive viewer"
    )
    morph.add_argument(
        "--blend",
        action="store_true",
        help="also write morph.blend: the frames as animated shape keys of one object "
        "(needs Blender's bpy: pip install 'intrimorph[blender]', CPython 3.11)",
    )
    video_options(morph)
    morph.add_argument("-q", "--quiet", action="store_true", help="no progress display")
    morph.add_argument(
        "--key-frames",
        type=_key_frames,
        metavar="K0,K1,…",
        help="a sequence's key frames, 0 first and N-1 last, increasing (default: key j at "
        "frame j(N-1)/n, which must be whole)",
    )
    reading_options(morph)
    morph.set_defaults(run=run)


def _key_frames(text: str) -> list[int]:
    try:
        return [int(part) for part in text.split(",")]
    except ValueError:
        raise ArgumentTypeError(f"expected frame numbers K0,K1,…, got {text!r}") from None


def run(args: Namespace) -> int:
    # Refused before any work: what would fail or destroy something at the end.
    checked_output_folder(args)
    check_video_option(args)
    if args.blend:
        from ..blender import require_bpy

        require_bpy()
    output = Path(args.output)
    if args.meshes:
        return _run_sequence(args, output)
    if args.key_frames is not None:
        raise UsageError("--key-frames places the keys of a sequence: give three or more poses")
    with progress_display(args.quiet) as progress:
        reports: list[dict[str, Any]] = []
        a, b, general = pair(args, reports)
        plan = plan_morph(
            a,
            b,
            args.method,
            correspondence=general,
            refine=args.refine,
            normals=args.normals,
            volume=args.volume,
            sampling=args.sampling,
            triangulate=args.triangulate,
            planarity_tolerance=args.planarity_tolerance,
        )
        progress("plan", 1, 1)
        title = f"{args.method}: {Path(args.a).name} → {Path(args.b).name}"
        _write(args, plan, output, title, progress, correspondence_metrics(reports))
    if not args.quiet:
        print(
            f"wrote {', '.join(_written(args))} to {output}"
            + (f" and {args.video}" if args.video else "")
        )
    return 0


def _written(args: Namespace) -> list[str]:
    """What ``morph`` wrote into its folder, as the summary line names it."""
    written = [f"{args.frames} frames", "morph.glb", "metrics.json"]
    if args.strip:
        written.append("strip.png")
    if args.html:
        written.append("morph.html")
    if args.blend:
        written.append("morph.blend")
    return written


def _sequence_times(args: Namespace, keys: int) -> list[float]:
    """The key times that put every key on a frame: ``--key-frames`` over N − 1, or key j
    at frame j·(N − 1)/n (refused when that is not whole)."""
    last = args.frames - 1
    n = keys - 1
    frames = args.key_frames
    if frames is None:
        if last % n:
            raise UsageError(
                f"--frames {args.frames} does not put the {keys} keys on frames (key j at frame "
                f"j·{last}/{n}): choose N with N − 1 a multiple of {n}, or give --key-frames"
            )
        frames = [j * last // n for j in range(keys)]
    if len(frames) != keys:
        raise UsageError(f"--key-frames names {len(frames)} frames for {keys} keys")
    if frames[0] != 0 or frames[-1] != last:
        raise UsageError(
            f"--key-frames must start at 0 and end at the last frame {last}, got {frames[0]} "
            f"to {frames[-1]}"
        )
    if any(b <= a for a, b in zip(frames, frames[1:], strict=False)):
        raise UsageError(f"--key-frames must increase, got {','.join(map(str, frames))}")
    # k / (N − 1), the very division that gives frame k its t: a key's frame is the key.
    return [k / last for k in frames]


def _run_sequence(args: Namespace, output: Path) -> int:
    """``morph P0 P1 … Pn``: the keyframe sequence through every pose."""
    specs = [args.a, args.b, *args.meshes]
    refused = [
        ("--correspondence", args.correspondence is not None),
        ("--triangulate", args.triangulate != "nonplanar"),
    ]
    for option, given in refused:
        if given:
            raise UsageError(
                f"{option} does not apply to a keyframe sequence (every pose must share A's "
                "connectivity; its non-planar polygons are split for the morph by itself)"
            )
    if args.sampling == "on":
        raise UsageError(
            "--sampling on does not apply to a keyframe sequence: its frames are reconstructed "
            "(sampled frames are made for a pair)"
        )
    with progress_display(args.quiet) as progress:
        keys = [load(spec, args) for spec in specs]
        times = _sequence_times(args, len(keys))
        try:
            sequence = Sequence(
                keys,
                times,
                method=args.method,
                refine=args.refine,
                normals=args.normals,
                volume=args.volume,
            )
        except ValueError as error:
            raise UsageError(str(error)) from None
        progress("plan", 1, 1)
        title = f"{args.method}: " + " → ".join(Path(s.split("#")[0]).name for s in specs)
        # A Sequence has what the writers read of a morph (a, method, frames, metrics).
        extra = {"key_times": times, "metrics_reference": "segment lerp"}
        _write(args, cast(Morph, sequence), output, title, progress, extra)
    if not args.quiet:
        print(
            f"wrote {', '.join(_written(args))} through {len(keys)} keys to {output}"
            + (f" and {args.video}" if args.video else "")
        )
    return 0


def _write(
    args: Namespace,
    morph: Morph,
    output: Path,
    title: str,
    progress: Progress,
    extra_metrics: dict[str, Any] | None = None,
) -> None:
    """Writes ``morph``'s frames and every export the options ask for (pairs and sequences)."""
    write_morph(
        morph,
        output,
        args.frames,
        strip=args.strip,
        frames_per_second=args.fps,
        progress=progress,
        title=title,
        html=args.html,
        video=args.video,
        video_size=args.size,
        overwrite=args.overwrite,
        inputs=inputs_of(args),
        blend_name=Path(args.a.split("#")[0]).stem if args.blend else None,
        extra_metrics=extra_metrics,
    )
