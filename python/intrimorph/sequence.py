"""Keyframe sequences: a morph through poses P0 … Pn of one connectivity (issue 24).

A :class:`Sequence` interpolates the intrinsic parameters along a C¹ spline through every
key (cubic Hermite with three-point slopes on the key times; edge lengths in their
logarithm, dihedral angles unwrapped along the keys) and reconstructs each frame by the
same methods as a pair (``intrinsic`` by default, every other of :data:`METHODS` too),
passing exactly through every key: at a key's time the frame is that key, bit for bit.
``method="linear"`` blends consecutive keys instead (piecewise linear, what chained shape
keys do: the baseline); ``dg-blend`` splines its own parameters, each face's rotation
vector and stretch from key 0 to every key. A two-key sequence is the pair's
:class:`Morph`, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from collections.abc import Sequence as Listing
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from . import _core
from .errors import ConnectivityMismatchError
from .mesh import FloatArray, Mesh
from .morph import (
    DEFAULT_METHOD,
    METHODS,
    NormalsForm,
    SamplingMode,
    check_refine_size,
    check_sampling,
    checked_times,
    frame_times,
    frames_in_chunks,
    sampling_report,
    triangle_count,
)

#: The methods that morph a sequence: every method.
SEQUENCE_METHODS: tuple[str, ...] = METHODS


class Sequence:
    """A planned morph through ``meshes`` (n + 1 ≥ 2 poses of one connectivity).

    ``times``: the keys' times, strictly increasing from exactly 0 to exactly 1 (default
    ``j / n``; :class:`ValueError` otherwise). ``method``: one of :data:`METHODS` (default
    ``"intrinsic"``); any other raises :class:`ValueError` naming these.
    ``refine`` and ``volume`` (``"lerp"``: within the band of :class:`Morph` around the
    spline of the keys' volumes, or ``"none"``) as for :class:`Morph`'s ``intrinsic``;
    ``normals`` as for its ``fag-edi`` and ``fag-egi``; ``sampling`` as for :class:`Morph`
    (two keys, a pair's morph, only: a sequence through more keys is reconstructed, and
    ``"on"`` is refused for it). Meshes that do not share
    connectivity raise :class:`ConnectivityMismatchError`; a method that does not apply
    to a key (``fag-egi`` with a non-convex face) raises
    :class:`~intrimorph.errors.MethodNotApplicableError`.
    """

    def __init__(
        self,
        meshes: Listing[Mesh],
        times: npt.ArrayLike | None = None,
        *,
        method: str = DEFAULT_METHOD,
        refine: int = 0,
        normals: NormalsForm = "frames",
        volume: Literal["lerp", "none"] = "lerp",
        sampling: SamplingMode = "auto",
    ) -> None:
        keys = list(meshes)
        if len(keys) < 2:
            raise ValueError(f"a sequence needs at least 2 meshes, got {len(keys)}")
        if method not in SEQUENCE_METHODS:
            raise ValueError(
                f"unknown method {method!r}: choose one of {', '.join(SEQUENCE_METHODS)}"
            )
        if refine < 0:
            raise ValueError(f"refine must be 0 or more, got {refine}")
        if normals not in ("frames", "thesis"):
            raise ValueError(f"normals must be 'frames' or 'thesis', got {normals!r}")
        if volume not in ("lerp", "none"):
            raise ValueError(f"volume must be 'lerp' or 'none', got {volume!r}")
        check_sampling(sampling, refine)
        if sampling == "on" and len(keys) > 2:
            raise ValueError(
                "sampling='on' does not apply to a sequence through more than two keys: its "
                "frames are reconstructed"
            )
        for j, key in enumerate(keys[1:], start=1):
            if not keys[0].same_connectivity(key):
                raise ConnectivityMismatchError(
                    f"{key.name} (key {j}: {key.vertex_count} vertices, {key.face_count} faces) "
                    f"and {keys[0].name} (key 0: {keys[0].vertex_count} vertices, "
                    f"{keys[0].face_count} faces) do not share connectivity: a sequence needs "
                    "the same faces on the same vertices in every key"
                )
        key_times = None if times is None else _checked_key_times(times, len(keys))
        check_refine_size(method, refine, triangle_count(keys[0]))
        self.method = method
        self.refine = refine
        self.normals = normals
        self.volume = volume
        self.keys = keys
        self.a = keys[0]
        self._plan = _core.CoreSequence(
            [k._core for k in keys], key_times, method, refine, normals, volume, sampling
        )
        self._segments: list[_core.CorePlan] | None = None

    @property
    def sampling(self) -> dict[str, Any] | None:
        """As :attr:`Morph.sampling` (only a two-key sequence can be sampled)."""
        return sampling_report(self._plan.sampled_frames)

    @property
    def key_times(self) -> FloatArray:
        """(n + 1,) float64 key times, 0 first and 1 last."""
        return np.array(self._plan.key_times, dtype=np.float64)

    @property
    def vertex_count(self) -> int:
        return self.a.vertex_count

    def key_frames(self, count: int) -> list[int]:
        """The frame index of every key among ``count`` evenly spaced frames (key j at
        frame j·(count − 1)/n); :class:`ValueError` when a key falls between frames."""
        n = len(self.keys) - 1
        if (count - 1) % n:
            raise ValueError(
                f"{count} frames do not put the {n + 1} keys on frames: key j falls on frame "
                f"j·({count} − 1)/{n}; choose a frame count N with N − 1 a multiple of {n}"
            )
        return [j * (count - 1) // n for j in range(n + 1)]

    def evaluate(self, t: float, out: FloatArray | None = None) -> FloatArray:
        """(V, 3) float64 vertex positions at time ``t`` (0 ≤ t ≤ 1, else
        :class:`ValueError`); ``out``: an optional C-contiguous (V, 3) float64 array to
        write into (returned)."""
        (time,) = checked_times([t])
        if out is None:
            out = np.empty((self.vertex_count, 3), dtype=np.float64)
        self._plan.evaluate_into(float(time), out)
        return out

    def evaluate_frames(self, times: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(N, V, 3) float64 vertex positions at each of the (N,) ``times``, in parallel."""
        return self.frames(times)

    def frames(
        self,
        times: npt.ArrayLike | int,
        *,
        progress: Callable[[str, int, int], None] | None = None,
    ) -> npt.NDArray[np.float64]:
        """(N, V, 3) float64 positions at the (N,) ``times`` (or at ``count`` evenly spaced
        t when given an int), in parallel; ``progress`` as for :meth:`Morph.frames`."""
        ts = frame_times(times) if isinstance(times, int) else checked_times(times)
        return frames_in_chunks(
            lambda part: self._plan.evaluate_frames(ts[part]), len(ts), self.vertex_count, progress
        )

    def metrics(
        self,
        times: npt.ArrayLike,
        frames: npt.NDArray[np.float64] | None = None,
        *,
        self_intersections: bool = False,
        closure: bool = False,
    ) -> list[dict[str, Any]]:
        """Per-frame measures as :meth:`Morph.metrics` gives them, each frame measured
        against the segment it lies in: its references (``volume_lerp``, the lerped edge
        lengths, dihedral and interior angles) are the lerp between the segment's two keys
        at the frame's place in it. A spline leaves that lerp by design (it bends through
        the keys), so its edge and angle errors measure how far, not a defect. ``t`` is
        the sequence's time."""
        del closure  # measured against each segment's linear pair, which has none
        ts = checked_times(times)
        positions = self.frames(ts) if frames is None else np.ascontiguousarray(frames)
        keys = self.key_times
        segment = np.clip(np.searchsorted(keys, ts, side="right") - 1, 0, len(keys) - 2)
        measured: list[dict[str, Any]] = [{} for _ in ts]
        for j in np.unique(segment):
            picked = np.flatnonzero(segment == j)
            local = (ts[picked] - keys[j]) / (keys[j + 1] - keys[j])
            local = np.clip(local, 0.0, 1.0)
            rows = self._segment(int(j)).measure(
                np.ascontiguousarray(local),
                np.ascontiguousarray(positions[picked]),
                self_intersections,
                False,
            )
            for k, row in zip(picked, rows, strict=True):
                measured[k] = {**row, "t": float(ts[k])}
        return measured

    def _segment(self, j: int) -> _core.CorePlan:
        """The pair (key j, key j + 1) whose lerp the metrics of segment j are taken
        against (a linear plan: its metrics only read the pair)."""
        if self._segments is None:
            self._segments = [
                _core.CorePlan(a._core, b._core, "linear")
                for a, b in zip(self.keys, self.keys[1:], strict=False)
            ]
        return self._segments[j]


def _checked_key_times(times: npt.ArrayLike, count: int) -> list[float]:
    """``times`` as a list of ``count`` floats strictly increasing from 0 to 1, or a
    :class:`ValueError` naming the first that is not."""
    values = np.asarray(times, dtype=np.float64).reshape(-1)
    if len(values) != count:
        raise ValueError(f"{len(values)} key times for {count} meshes: give one time per mesh")
    if not np.isfinite(values).all():
        raise ValueError(f"key times must be finite numbers, got {values.tolist()}")
    if values[0] != 0.0 or values[-1] != 1.0:
        raise ValueError(f"key times must run from 0 to 1, got {values[0]:g} to {values[-1]:g}")
    steps = np.diff(values)
    if (steps <= 0).any():
        j = int(np.argmax(steps <= 0)) + 1
        raise ValueError(
            f"key times must be strictly increasing: time {j} ({values[j]:g}) is not after "
            f"time {j - 1} ({values[j - 1]:g})"
        )
    return [float(v) for v in values]
