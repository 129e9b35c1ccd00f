"""Comparing methods on one pair: metrics for every method on the same t samples, CSV,
plots of every metric against t, strips, and a self-contained HTML page (docs/design.md §5).

Also the criteria check of ch. 3.2: random rigid motions of the inputs and the identity,
translation and rotation invariance errors of a method.
"""

from __future__ import annotations

import csv
import html
import json
import math
import os
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .computed import METRIC_KEYS, jsonable
from .errors import MethodNotApplicableError, MethodSkippedWarning
from .mesh import Mesh
from .morph import Morph, NormalsForm, SamplingMode, VolumeProfile, frame_times, plan_morph
from .outputs import atomic_directory

if TYPE_CHECKING:
    from .correspondence import Correspondence

Progress = Callable[[str, int, int], None]

#: The metrics a comparison ranks and plots, in report order, with what they mean and
#: which of their values is the worst (the engine's table, :data:`METRIC_KEYS`).
METRICS: dict[str, tuple[str, str]] = {
    entry.key: (entry.description, entry.worst) for entry in METRIC_KEYS if entry.role == "compared"
}
#: The columns of metrics.csv after the method: every key but the flags.
CSV_KEYS: tuple[str, ...] = tuple(entry.key for entry in METRIC_KEYS if entry.role != "flag")


def worst(values: Sequence[float | None], kind: str) -> float | None:
    """The worst of a metric's values over the frames (None when undefined)."""
    present = [v for v in values if v is not None and math.isfinite(v)]
    if not present or kind == "unranked":
        return None
    if kind == "furthest_from_one":
        return max(present, key=lambda v: abs(v - 1.0))
    return max(present)


def compare(
    a: Mesh,
    b: Mesh,
    methods: Sequence[str],
    output: Path,
    *,
    frames: int = 11,
    progress: Progress | None = None,
    title: str | None = None,
    up: str = "y",
    refine: int = 0,
    normals: NormalsForm = "frames",
    volume: VolumeProfile = "lerp",
    sampling: SamplingMode = "auto",
    correspondence: Correspondence | None = None,
    overwrite: bool = False,
    inputs: Sequence[str | os.PathLike[str]] = (),
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Runs every method on the same t samples and writes, atomically (the rules of
    :mod:`intrimorph.outputs`; ``overwrite``, ``inputs``), ``metrics.json``,
    ``metrics.csv``, ``plot_<metric>.png`` for each metric, ``strip_<method>.png``,
    ``comparison.png`` (one row per method) and ``index.html``. Returns the document.
    With ``correspondence`` (a general one between ``a`` and ``b``) the methods morph
    under it (:meth:`Morph.general`); those that do not apply there are left out.
    ``refine``, ``normals``, ``volume`` and ``sampling`` are :class:`Morph`'s, for the
    methods that take them: the frames measured are those ``morph`` would write.
    ``extra``: more keys of ``metrics.json`` (the command line's ``correspondence``
    report)."""
    from .computed import compute_morph
    from .outputs import check_output_folder, input_paths
    from .render import render_strip

    sources = input_paths(inputs)
    check_output_folder(output, sources, overwrite=overwrite)
    times = frame_times(frames)
    results: dict[str, list[dict[str, Any]]] = {}
    strips = []
    shown: list[int] = []
    plan = None
    skipped: dict[str, str] = {}
    sampled: dict[str, dict[str, Any] | None] = {}
    for k, method in enumerate(methods):
        try:
            plan = plan_morph(
                a,
                b,
                method,
                correspondence=correspondence,
                refine=refine,
                normals=normals,
                volume=volume,
                sampling=sampling,
            )
        except MethodNotApplicableError as error:
            if len(methods) == 1:
                raise
            skipped[method] = str(error)
            warnings.warn(f"left out {error}", MethodSkippedWarning, stacklevel=2)
            continue
        computed = compute_morph(plan, times, self_intersections=True, closure=True)
        results[method] = computed.metrics
        sampled[method] = plan.sampling
        shown = computed.nearest_frames(6)
        strips.append(computed.positions[shown])
        if progress:
            progress("methods", k + 1, len(methods))
    if plan is None:
        raise MethodNotApplicableError("no method applies: " + "; ".join(skipped.values()))
    methods = [m for m in methods if m not in skipped]
    table = {
        method: {key: worst([f.get(key) for f in rows], kind) for key, (_, kind) in METRICS.items()}
        for method, rows in results.items()
    }
    document: dict[str, Any] = {
        "a": a.name,
        "b": b.name,
        "n_frames": frames,
        "volume": volume if isinstance(volume, str) else "function",
        # The option; each method's frames say whether they were sampled by their
        # plan's record (``Morph.sampling``), and only intrinsic's can be.
        "sampling": sampling,
        "sampled": sampled,
        "methods": list(methods),
        "frames": results,
        "worst": table,
        "skipped": skipped,
        **(extra or {}),
    }
    strip_times = times[shown].tolist()
    with atomic_directory(
        output, command="compare", overwrite=overwrite, inputs=sources
    ) as staging:
        (staging / "metrics.json").write_text(
            json.dumps(jsonable(document), indent=2, allow_nan=False) + "\n"
        )
        _write_csv(staging / "metrics.csv", results)
        plots = _plot_metrics(staging, results)
        if progress:
            progress("plots", 1, 1)
        for method, strip in zip(methods, strips, strict=True):
            render_strip(
                staging / f"strip_{method}.png",
                plan.a,
                strip,
                strip_times,
                title=f"{method}",
                up=up,
            )
        render_strip(
            staging / "comparison.png",
            plan.a,
            np.stack(strips),
            strip_times,
            rows=list(methods),
            title=title,
            up=up,
        )
        if progress:
            progress("strips", 1, 1)
        (staging / "index.html").write_text(_html(document, plots, methods, title))
    return document


def _write_csv(path: Path, results: dict[str, list[dict[str, Any]]]) -> None:
    keys = CSV_KEYS
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["method", *keys])
        for method, rows in results.items():
            for row in rows:
                writer.writerow([method, *["" if row.get(k) is None else row.get(k) for k in keys]])


def _plot_metrics(directory: Path, results: dict[str, list[dict[str, Any]]]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    for key, (label, _) in METRICS.items():
        if all(row.get(key) is None for rows in results.values() for row in rows):
            continue
        figure, axes = plt.subplots(figsize=(5, 3.2), dpi=100)
        for method, rows in results.items():
            ts = [r["t"] for r in rows if r.get(key) is not None]
            values = [r[key] for r in rows if r.get(key) is not None]
            if values:
                axes.plot(ts, values, marker="o", markersize=3, label=method)
        axes.set_xlabel("t")
        axes.set_title(label, fontsize=10)
        axes.grid(alpha=0.3)
        axes.legend(fontsize=8)
        figure.tight_layout()
        name = f"plot_{key}.png"
        figure.savefig(directory / name)
        plt.close(figure)
        names.append(name)
    return names


def _format(value: float | None) -> str:
    if value is None:
        return "–"
    if isinstance(value, int) or float(value).is_integer() and abs(value) < 1e9:
        return f"{value:g}"
    return f"{value:.4g}"


def _html(
    document: dict[str, Any], plots: list[str], methods: Sequence[str], title: str | None
) -> str:
    heading = html.escape(title or f"{document['a']} → {document['b']}")
    header = "".join(f"<th>{html.escape(m)}</th>" for m in methods)
    rows = []
    for key, (label, kind) in METRICS.items():
        if kind == "unranked":
            continue
        cells = "".join(f"<td>{_format(document['worst'][m][key])}</td>" for m in methods)
        rows.append(
            f"<tr><th scope='row' title='{html.escape(key)}'>{html.escape(label)}</th>{cells}</tr>"
        )
    images = "\n".join(
        f"<figure><img src='{html.escape(p)}' alt='{html.escape(p)}'></figure>" for p in plots
    )
    strips = "\n".join(
        f"<figure><img src='strip_{html.escape(m)}.png' alt='strip {html.escape(m)}'>"
        f"<figcaption>{html.escape(m)}</figcaption></figure>"
        for m in methods
    )
    skipped = "".join(
        f"<li><code>{html.escape(m)}</code>: {html.escape(reason)}</li>"
        for m, reason in document.get("skipped", {}).items()
    )
    skipped = (
        f"<p>Left out (they do not apply to this pair):</p><ul id='skipped'>{skipped}</ul>"
        if skipped
        else ""
    )
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>intrimorph compare — {heading}</title>
<style>
body {{ font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }}
table {{ border-collapse: collapse; margin: 1em 0; }}
th, td {{ border: 1px solid #ccc; padding: 0.3em 0.7em; text-align: right; }}
th[scope=row] {{ text-align: left; font-weight: normal; }}
.plots {{ display: flex; flex-wrap: wrap; gap: 0.5em; }}
figure {{ margin: 0.3em; }} img {{ max-width: 100%; }}
</style></head>
<body>
<h1>{heading}</h1>
<p>{document["n_frames"]} frames at t = k/{document["n_frames"] - 1}.
A: {html.escape(document["a"])}; B: {html.escape(document["b"])}.
Volume (the methods that take it): {html.escape(document["volume"])}.</p>
{skipped}
<h2>Worst value of each metric over the frames</h2>
<table id="worst"><thead><tr><th>metric</th>{header}</tr></thead>
<tbody>{"".join(rows)}</tbody></table>
<h2>In-betweens</h2>
<figure><img src="comparison.png" alt="comparison"></figure>
{strips}
<h2>Metrics against t</h2>
<div class="plots">{images}</div>
<p>Data: <a href="metrics.json">metrics.json</a>, <a href="metrics.csv">metrics.csv</a>.</p>
</body></html>
"""


# ---- the criteria check (ch. 3.2) -------------------------------------------------------


def random_rotation(rng: np.random.Generator) -> npt.NDArray[np.float64]:
    """A uniformly random rotation matrix (3, 3)."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rigid_alignment_error(moving: npt.NDArray[np.float64], fixed: npt.NDArray[np.float64]) -> float:
    """Largest distance after the best rigid motion of ``moving`` onto ``fixed``
    (Kabsch)."""
    mc, fc = moving.mean(axis=0), fixed.mean(axis=0)
    u, _, vt = np.linalg.svd((moving - mc).T @ (fixed - fc))
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    rotation = (u @ np.diag([1.0, 1.0, d]) @ vt).T
    return float(np.abs((moving - mc) @ rotation.T + fc - fixed).max())


def check(
    a: Mesh,
    b: Mesh,
    method: str,
    *,
    trials: int = 5,
    times: Sequence[float] = (0.25, 0.5, 0.75),
    seed: int = 0,
    progress: Progress | None = None,
    refine: int = 0,
    normals: NormalsForm = "frames",
    volume: VolumeProfile = "lerp",
    sampling: SamplingMode = "auto",
) -> dict[str, float]:
    """The criteria errors of ``method`` on (A, B), relative to the bounding-box diagonal
    of both inputs, the largest over ``trials`` random rigid motions (half turns
    included) and ``times``: ``identity`` (A → A against A), ``translation`` and
    ``rotation`` (moving the inputs moves the in-between rigidly). ``refine``,
    ``normals``, ``volume`` and ``sampling`` are :class:`Morph`'s."""
    rng = np.random.default_rng(seed)
    both = np.vstack([a.positions, b.positions])
    scale = float(np.linalg.norm(both.max(axis=0) - both.min(axis=0))) or 1.0
    ts = np.asarray(times, dtype=np.float64)

    def morph(x: Mesh, y: Mesh) -> Morph:
        return Morph(
            x, y, method=method, refine=refine, normals=normals, volume=volume, sampling=sampling
        )

    reference = morph(a, b).frames(ts)
    identity = morph(a, a).frames(ts)
    errors = {
        "identity": float(np.abs(identity - a.positions).max()) / scale,
        "translation": 0.0,
        "rotation": 0.0,
    }
    for trial in range(trials):
        xa, xb = rng.normal(size=3) * scale, rng.normal(size=3) * scale
        moved = morph(
            a.with_positions(a.positions + xa), b.with_positions(b.positions + xb)
        ).frames(ts)
        shift = (1 - ts)[:, None, None] * xa + ts[:, None, None] * xb
        errors["translation"] = max(
            errors["translation"], float(np.abs(moved - shift - reference).max()) / scale
        )
        if trial % 2:
            from .examples import rotation

            ra = rotation(rng.normal(size=3).tolist(), np.pi)
            rb = rotation(rng.normal(size=3).tolist(), np.pi)
        else:
            ra, rb = random_rotation(rng), random_rotation(rng)
        turned = morph(
            a.with_positions(a.positions @ ra.T), b.with_positions(b.positions @ rb.T)
        ).frames(ts)
        for k in range(len(ts)):
            errors["rotation"] = max(
                errors["rotation"], rigid_alignment_error(turned[k], reference[k]) / scale
            )
        if progress:
            progress("trials", trial + 1, trials)
    return errors
