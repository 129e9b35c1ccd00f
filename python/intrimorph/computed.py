"""A morph evaluated and measured once (:class:`ComputedMorph`): what every writer takes —
the frames, the GLB, the metrics, the strip, the viewer and the video — so that nothing is
evaluated twice, and what the writers share (the progress callback, JSON-safe values, the
frame-rate rule)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from .morph import CAPABILITIES, Morph

#: ``progress(stage, done, total)``: called as long work advances.
Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class MetricKey:
    """One key of a frame's metrics (metrics.json, :meth:`Morph.metrics`), from the
    engine's one table."""

    key: str
    description: str
    #: What it is measured in: ``"1"`` for a pure number, ``"rad"``, ``"edge length"``…
    unit: str
    #: ``"time"``, ``"compared"`` (a measure a comparison ranks and plots),
    #: ``"reference"`` (what the measures are taken against) or ``"flag"``.
    role: str
    #: Which value over the frames is the worst: ``"largest"``, ``"furthest_from_one"``
    #: or ``"unranked"``.
    worst: str


#: Every key a frame's metrics can have, in the order a report lists them.
METRIC_KEYS: tuple[MetricKey, ...] = tuple(MetricKey(**entry) for entry in _core.metric_keys())
#: :data:`METRIC_KEYS` by key.
METRIC: dict[str, MetricKey] = {entry.key: entry for entry in METRIC_KEYS}
#: The key of a frame's time.
TIME_KEY: str = next(entry.key for entry in METRIC_KEYS if entry.role == "time")


def jsonable(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN): a metric
    that is undefined at a frame, e.g. of a face collapsed there."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def check_frame_rate(frames_per_second: float) -> None:
    """:class:`ValueError` unless ``frames_per_second`` is finite and positive."""
    if not (math.isfinite(frames_per_second) and frames_per_second > 0):
        raise ValueError(f"frames_per_second must be finite and positive, got {frames_per_second}")


@dataclass(frozen=True)
class ComputedMorph:
    """A morph evaluated once, what every writer takes (the frames, the GLB, the
    metrics, the strip, the viewer and the video): nothing is evaluated again."""

    morph: Morph
    times: npt.NDArray[np.float64]
    positions: npt.NDArray[np.float64]
    metrics: list[dict[str, Any]]

    @property
    def method(self) -> str:
        return self.morph.method

    def nearest_frames(self, count: int) -> list[int]:
        """The indices of the frames nearest to ``count`` evenly spaced t (for a strip):
        every one of them when there are no more than ``count``. A sequence's keys are
        what its strip must show: each key takes the place of the evenly spaced t nearest
        to it (with more keys than ``count``, ``count`` evenly chosen keys)."""
        if len(self.times) <= count:
            return list(range(len(self.times)))
        wanted = np.linspace(0.0, 1.0, count)
        keys = getattr(self.morph, "key_times", None)
        if keys is not None:
            keys = np.asarray(keys, dtype=np.float64)
            if len(keys) >= count:
                wanted = keys[np.round(np.linspace(0, len(keys) - 1, count)).astype(int)]
            else:
                free = np.ones(count, dtype=bool)
                for key in keys:
                    slot = int(np.where(free, np.abs(wanted - key), np.inf).argmin())
                    wanted[slot], free[slot] = key, False
        picked = np.abs(self.times[None, :] - wanted[:, None]).argmin(axis=1)
        return sorted({int(k) for k in picked})


def compute_morph(
    morph_plan: Morph,
    times: npt.ArrayLike,
    *,
    self_intersections: bool = False,
    closure: bool | None = None,
    progress: Progress | None = None,
) -> ComputedMorph:
    """Evaluates ``morph_plan`` at ``times`` and measures every frame, once.
    ``closure``: the closure metrics (default: for the methods that report the defects
    of their planes, which are part of what they produce, thesis Fig. 5.7)."""
    at = np.ascontiguousarray(times, dtype=np.float64).reshape(-1)
    positions = morph_plan.frames(at, progress=progress)
    if closure is None:
        closure = CAPABILITIES[morph_plan.method].defects
    measured = morph_plan.metrics(
        at, positions, self_intersections=self_intersections, closure=closure
    )
    _warn_unconverged(morph_plan.method, measured)
    _warn_drifted(morph_plan.method, measured)
    return ComputedMorph(morph_plan, at, positions, measured)


#: A propagating method's in-between whose mean relative edge-length error against the
#: lerped lengths exceeds this has drifted (``intrinsic`` stays below 0.3 % on the public pose
#: pairs, the breadth-first methods reach 10–110 % on them).
DRIFT_EDGE_ERROR = 0.05


def _warn_drifted(method: str, measured: list[dict[str, Any]]) -> None:
    """Says when a breadth-first propagation's closure errors piled up into a drift (never
    silently garbage), with the number, and what to use instead."""
    if not CAPABILITIES[method].closure:
        return
    errors = [(m.get("mean_edge_error"), m["t"]) for m in measured]
    finite = [(e, t) for e, t in errors if e is not None and math.isfinite(e)]
    if not finite:
        return
    worst, at = max(finite)
    if worst > DRIFT_EDGE_ERROR:
        from .errors import DriftWarning

        warnings.warn(
            f"{method} drifted: its mean edge-length error against the lerped lengths reaches "
            f"{worst:.1%} (at t={at:.3g}); the breadth-first propagation piles up its closure "
            "errors (on dense meshes, under collapses). The default method, intrinsic, "
            "rebuilds the same interpolated parameters without that order dependence",
            DriftWarning,
            stacklevel=3,
        )


def _warn_unconverged(method: str, measured: list[dict[str, Any]]) -> None:
    """Says which frames an iterative fit left short of its tolerance (never silently)."""
    short = [m for m in measured if m.get("area_converged") is False]
    if short:
        from .errors import ConvergenceWarning

        worst = max(short, key=lambda m: m["area_residual_max"])
        warnings.warn(
            f"{method}: the area fit did not converge at {len(short)} of {len(measured)} "
            f"frames (worst at t={worst['t']:.3g}: relative area residual "
            f"{worst['area_residual_max']:.2e}); those frames are the closest polyhedra found",
            ConvergenceWarning,
            stacklevel=3,
        )
