"""Planning and evaluating a morph between two meshes.

A :class:`Morph` is planned once for a pair (A, B) and a method; evaluating it at any
t in [0, 1] is cheap and allocation-free in the engine, and many t are evaluated in
parallel. t = 0 gives A and t = 1 gives B exactly.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from . import _core
from .errors import (
    ConnectivityMismatchError,
    IntrimorphWarning,
    MethodNotApplicableError,
    TriangulationWarning,
)
from .mesh import PLANARITY_TOLERANCE, FloatArray, Mesh, TriangulateMode

if TYPE_CHECKING:
    from .correspondence import Correspondence

#: Which form of the FAG interpolation gives ``fag-edi``'s and ``fag-egi``'s normals.
NormalsForm = Literal["frames", "thesis"]

#: The volume an ``intrinsic`` in-between is given (docs/design.md §4.7): ``"lerp"`` (the lerp
#: of the end volumes), ``"none"`` (as the reconstruction gives it), or a function of t
#: returning the target volume.
VolumeProfile = Literal["lerp", "none"] | Callable[[float], float]

#: Whether ``intrinsic``'s frames are sampled in the plan (docs/large-meshes.md, "Sampled
#: frames"): ``"auto"`` (from 30 000 vertices on), ``"on"`` (whatever the size) or ``"off"``
#: (every frame reconstructed).
SamplingMode = Literal["auto", "on", "off"]

#: Names of the interpolation methods, in the order they are documented.
METHODS: tuple[str, ...] = tuple(_core.methods())


@dataclass(frozen=True)
class MethodCapabilities:
    """What a method takes and reports, from the engine's one table (read this instead
    of naming methods)."""

    #: Morphs under a general correspondence (:meth:`Morph.general`; ``intrinsic``
    #: there needs a triangle super-graph); the others raise
    #: :class:`~intrimorph.errors.MethodNotApplicableError` there.
    general_correspondence: bool
    #: Reproduces any polygon, so its non-planar polygons are never split for it.
    any_polygon: bool
    #: Takes ``refine``.
    refine: bool
    #: Takes ``normals``.
    normals: bool
    #: Takes ``volume``.
    volume: bool
    #: Reports the closure error of the candidates it averages.
    closure: bool
    #: Reports the defects of the planes it builds the in-between from.
    defects: bool


#: Per method name, in the order of :data:`METHODS`, what it takes and reports.
CAPABILITIES: dict[str, MethodCapabilities] = {
    name: MethodCapabilities(**flags) for name, flags in _core.method_capabilities()
}


def methods_with(capability: str) -> tuple[str, ...]:
    """The methods, in the order of :data:`METHODS`, that have ``capability`` (a field
    of :class:`MethodCapabilities`)."""
    if capability not in MethodCapabilities.__dataclass_fields__:
        raise ValueError(f"unknown capability {capability!r}")
    return tuple(name for name, c in CAPABILITIES.items() if getattr(c, capability))


#: The product's default: order-independent reconstruction from the interpolated
#: intrinsic parameters (docs/design.md §4.7).
DEFAULT_METHOD = "intrinsic"

#: The most triangles (polygons counted as their fans) that ``refine`` steps are taken
#: on. Each frame factors the steps' matrix (3 rows per vertex) anew, in memory that
#: every worker holds: measured on icospheres, 20 k triangles 0.17 s and 89 MB per frame
#: and worker, 82 k 1.2–1.6 s and 0.38 GB, 328 k 14–20 s and 1.8 GB; at 1.31 M that
#: grows to about 8 GB and minutes per frame, which no machine of the targets has.
REFINE_TRIANGLE_LIMIT = 400_000


def check_refine_size(method: str, refine: int, triangles: int) -> None:
    """:class:`MethodNotApplicableError` for ``refine`` steps of ``method`` on a mesh of
    more than :data:`REFINE_TRIANGLE_LIMIT` ``triangles`` (nothing when the method does
    not take ``refine``)."""
    if refine > 0 and triangles > REFINE_TRIANGLE_LIMIT and CAPABILITIES[method].refine:
        raise MethodNotApplicableError(
            f"refine {refine} on {triangles} triangles: the refinement steps are taken on "
            f"meshes of at most {REFINE_TRIANGLE_LIMIT} triangles (each frame factors a "
            "matrix of 3 rows per vertex: 14-20 s and 1.8 GB per frame at 328 k triangles, "
            "minutes and about 8 GB at 1.3 M); morph without refine (the volume is still "
            "kept within 1.25 % of the lerp), or simplify the meshes first (intrimorph lod)"
        )


def frame_times(count: int) -> FloatArray:
    """(count,) float64 times ``k / (count − 1)``: exactly 0 first and exactly 1 last."""
    if count < 2:
        raise ValueError(f"a morph needs at least 2 frames, got {count}")
    return np.array([k / (count - 1) for k in range(count)], dtype=np.float64)


def checked_times(times: npt.ArrayLike) -> FloatArray:
    """``times`` as a contiguous (N,) float64 array, each a finite t in [0, 1].

    The interpolation is defined on [0, 1]: past the ends the angles would be
    extrapolated, which is not meaningful for every method (a dihedral angle past ±π,
    lengths below zero). Raises :class:`ValueError` naming the first bad t.
    """
    ts = np.ascontiguousarray(times, dtype=np.float64).reshape(-1)
    bad = ~((ts >= 0.0) & (ts <= 1.0))
    if bad.any():
        index = int(np.argmax(bad))
        value = float(ts[index])
        reason = "not a finite number" if not np.isfinite(value) else "outside [0, 1]"
        raise ValueError(
            f"time t = {value!r} (entry {index}) is {reason}: a morph is evaluated at "
            "0 ≤ t ≤ 1 (t = 0 gives A, t = 1 gives B)"
        )
    return ts


class Morph:
    """A planned morph from ``a`` to ``b``.

    ``a`` and ``b`` must share connectivity (vertex i of A corresponds to vertex i of B).
    ``method``: one of :data:`METHODS`. ``triangulate``: which polygon faces to split into
    triangles before morphing: ``"nonplanar"`` (default: the faces off their plane by more
    than ``planarity_tolerance`` in A or in B, whose intrinsic parameters are undefined),
    ``"all"`` or ``"none"``. Splitting warns with a :class:`TriangulationWarning`.
    ``refine``: for ``intrinsic``, damped Gauss–Newton steps per frame towards the lerped edge
    lengths (relative errors) and dihedral angles (weight 0.1); ignored by the other methods.
    ``normals``: for ``fag-edi`` and ``fag-egi``, which form of the FAG interpolation gives
    the face normals: ``"frames"`` (default; defined on coplanar faces too) or ``"thesis"``
    (the thesis's rule, Eqs. 5.3–5.4); ignored by the other methods.
    ``volume``: for ``intrinsic`` (with or without ``refine``), the volume of each
    in-between: ``"lerp"`` (default: within 1.25 % — 0.5 % with ``refine`` — of
    ``(1 − t)·vol(A) + t·vol(B)``; a frame outside is moved to the band's edge by a smooth
    correction, one inside is untouched), ``"none"`` (the reconstruction's own, bit for bit
    as before the correction), or a function of t returning the target volume, met
    exactly (called once per frame; the ends stay A and B); ignored by the other methods.
    ``sampling``: for ``intrinsic`` without ``refine``, whether the plan reconstructs the
    in-between at seven evenly spaced times (thirteen where seven are near but not within
    its tolerance) and every frame is the cubic through the four nearest samples (then
    moved into the volume band and placed as a reconstructed frame is): ``"auto"``
    (default: from 30 000 vertices on), ``"on"`` (any size; :class:`ValueError` with
    ``refine``, an :class:`IntrimorphWarning` when the plan keeps no samples) or ``"off"``.
    The plan keeps the samples only when its own estimate of their largest deviation from
    the reconstruction is within 4e-5 of the keys' size, twice a vertex's largest distance
    from their mean (:attr:`sampling`); on the twisted icospheres of
    ``bench_interpolators.py`` the estimate is 1.8e-5 and the frames are 2.0e-6 away at
    most. A frame then costs a few reads of the positions instead of two sparse solves (a
    million faces: 50–60 ms instead of half a second), for five reconstructions more in the
    plan. Levels of detail (collapsed edges) are not sampled. Ignored by the other methods.
    ``contacts``: for ``intrinsic``, take apart the in-betweens' self-intersections that
    neither end has (docs/different-connectivity.md §7); by default (None) on for a
    resampled domain's pair (:meth:`~intrimorph.spherical.CommonMesh.pair`), off otherwise.

    Raises :class:`MethodNotApplicableError` when the method cannot morph this pair.
    """

    def __init__(
        self,
        a: Mesh,
        b: Mesh,
        *,
        method: str = DEFAULT_METHOD,
        triangulate: TriangulateMode = "nonplanar",
        planarity_tolerance: float = PLANARITY_TOLERANCE,
        refine: int = 0,
        normals: NormalsForm = "frames",
        volume: VolumeProfile = "lerp",
        sampling: SamplingMode = "auto",
        contacts: bool | None = None,
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"unknown method '{method}': choose one of {', '.join(METHODS)}")
        if not a.same_connectivity(b):
            raise ConnectivityMismatchError(
                f"{a.name} ({a.vertex_count} vertices, {a.face_count} faces) and {b.name} "
                f"({b.vertex_count} vertices, {b.face_count} faces) do not share "
                "connectivity: a one-to-one morph needs the same faces on the same vertices "
                "(for meshes of different connectivity, morph the pair that "
                "intrimorph.correspond(a, b).pair() gives)"
            )
        self.method = method
        self.split_faces = 0
        if contacts is None:
            contacts = a.takes_contacts_apart or b.takes_contacts_apart
        self.contacts = contacts
        a, b = self._split(a, b, triangulate, planarity_tolerance)
        self.a = a
        self.b = b
        if refine < 0:
            raise ValueError(f"refine must be 0 or more, got {refine}")
        check_refine_size(method, refine, triangle_count(a))
        self.refine = refine
        if normals not in ("frames", "thesis"):
            raise ValueError(f"normals must be 'frames' or 'thesis', got {normals!r}")
        self.normals = normals
        self.volume, core_volume = _volume_option(volume)
        check_sampling(sampling, refine)
        self._plan = _core.CorePlan(
            a._core, b._core, method, refine, normals, core_volume, sampling, contacts
        )
        warn_unsampled(sampling, self._plan.sampled_frames, method)

    @classmethod
    def general(
        cls,
        correspondence: Correspondence,
        *,
        method: str = DEFAULT_METHOD,
        refine: int = 0,
        volume: VolumeProfile = "lerp",
        sampling: SamplingMode = "auto",
    ) -> Morph:
        """A morph under a general correspondence (thesis ch. 6.5): from the super-graph's
        node values on A (M_A) to those on B (M_B), on the super-graph's connectivity, with
        the normals and angles of elements that collapse on one side approximated from the
        other. Methods: those of ``methods_with("general_correspondence")`` (``intrinsic``
        on triangle super-graphs; ``refine`` Gauss–Newton steps, ``volume`` and
        ``sampling`` as for :class:`Morph`); the others raise
        :class:`MethodNotApplicableError`. t = 0 gives M_A and t = 1 gives M_B exactly
        (collapsed elements at their collapsed positions)."""
        if method not in METHODS:
            raise ValueError(f"unknown method '{method}': choose one of {', '.join(METHODS)}")
        if refine < 0:
            raise ValueError(f"refine must be at least 0, got {refine}")
        morph = cls.__new__(cls)
        morph.method, morph.split_faces, morph.refine, morph.normals = method, 0, refine, "frames"
        morph.volume, core_volume = _volume_option(volume)
        # The super-graph's triangles (its polygons as fans), before any planning.
        offsets = correspondence._offsets
        check_refine_size(method, refine, int(offsets[-1]) - 2 * (len(offsets) - 1))
        check_sampling(sampling, refine)
        morph._plan = _core.CorePlan.general(
            correspondence._core, method, refine, core_volume, sampling
        )
        warn_unsampled(sampling, morph._plan.sampled_frames, method)
        start, end = morph._plan.ends()
        morph.a = Mesh(start, name=correspondence.a.name)
        morph.b = Mesh(end, name=correspondence.b.name)
        return morph

    def _split(
        self, a: Mesh, b: Mesh, mode: TriangulateMode, tolerance: float
    ) -> tuple[Mesh, Mesh]:
        if mode not in ("nonplanar", "all", "none"):
            raise ValueError(f"triangulate must be 'nonplanar', 'all' or 'none', got {mode!r}")
        # A mesh of triangles has nothing to split (its faces' non-planarity,
        # computed for the check, would be 0 everywhere: 0.1 s at 1.3 M faces).
        if mode == "none" or a.halfedge_count == 3 * a.face_count:
            return a, b
        if mode == "all":
            mask = a.face_sizes > 3
        else:
            mask = (a.face_nonplanarity > tolerance) | (b.face_nonplanarity > tolerance)
        count = int(mask.sum())
        if count == 0:
            return a, b
        split_a, _ = a.triangulated(mask)
        split_b = Mesh.from_faces(
            b.positions, (split_a.face_offsets, split_a.face_vertices), name=b.name
        )
        self.split_faces = count
        reason = "" if mode == "all" else f" (off their plane by more than {tolerance:g})"
        warnings.warn(
            f"split {count} polygon faces{reason} into triangles before morphing: "
            f"{a.face_count} faces became {split_a.face_count}",
            TriangulationWarning,
            stacklevel=2,
        )
        return split_a, split_b

    @property
    def vertex_count(self) -> int:
        return self.a.vertex_count

    @property
    def sampling_deviation(self) -> float | None:
        """For frames sampled in the plan (``sampling``), the plan's estimate of the largest
        distance of a frame's vertex from the reconstructed frame's, over the keys' size
        (twice a vertex's largest distance from their mean); ``None`` when every frame is
        reconstructed."""
        report = self.sampling
        return None if report is None else float(report["deviation"])

    @property
    def sampling(self) -> dict[str, Any] | None:
        """For frames sampled in the plan, ``{"intervals": K, "deviation": d}``: the samples
        are at t = k / K, and ``d`` is :attr:`sampling_deviation`; ``None`` when every frame
        is reconstructed (what ``metrics.json`` records as ``sampling``)."""
        return sampling_report(self._plan.sampled_frames)

    def evaluate(self, t: float, out: FloatArray | None = None) -> FloatArray:
        """(V, 3) float64 vertex positions of the in-between at time ``t`` (0 ≤ t ≤ 1,
        else :class:`ValueError`).

        ``out``: an optional C-contiguous (V, 3) float64 array to write into (no
        allocation per call); it is returned.
        """
        # A float within [0, 1] as it is (the check through numpy costs ~3 µs a call).
        if not (isinstance(t, float) and 0.0 <= t <= 1.0):
            (t,) = checked_times([t])
        if out is None:
            out = np.empty((self.vertex_count, 3), dtype=np.float64)
        t = float(t)
        if callable(self.volume):
            self._plan.evaluate_into(t, out, _target_volume(self.volume, t))
        else:
            self._plan.evaluate_into(t, out)
        return out

    def frames(
        self,
        times: npt.ArrayLike,
        *,
        progress: Callable[[str, int, int], None] | None = None,
    ) -> npt.NDArray[np.float64]:
        """(N, V, 3) float64 vertex positions at each of the (N,) ``times``, in parallel.

        Every t must be finite and in [0, 1] (:class:`ValueError` otherwise).

        With ``progress``, the frames are evaluated in chunks of a few per engine thread and
        ``progress("evaluate", done, N)`` is called after each: a long run reports as it
        goes, and it can be cancelled between chunks — by Ctrl-C (KeyboardInterrupt) or by
        raising from ``progress`` — within one chunk's time (the engine itself does not stop
        mid-chunk). The result is the same as without chunks, bit for bit.
        """
        ts = checked_times(times)
        volumes = None
        if callable(self.volume):
            profile = self.volume
            volumes = np.array([_target_volume(profile, float(t)) for t in ts], dtype=np.float64)
        return frames_in_chunks(
            lambda part: self._plan.evaluate_frames(
                ts[part], None if volumes is None else volumes[part]
            ),
            len(ts),
            self.vertex_count,
            progress,
        )

    def mesh_at(self, t: float) -> Mesh:
        """The in-between at time ``t`` as a :class:`Mesh` (same connectivity as A)."""
        return self.a.with_positions(self.evaluate(t), name=f"{self.method} t={t:g}")

    def metrics(
        self,
        times: npt.ArrayLike,
        frames: npt.NDArray[np.float64] | None = None,
        *,
        self_intersections: bool = False,
        closure: bool = False,
    ) -> list[dict[str, Any]]:
        """Per-frame measures (the ``frames`` entries of metrics.json) at ``times``.

        ``frames``: (N, V, 3) positions from :meth:`frames`, computed when omitted. Keys:
        ``t``, ``volume``, ``volume_lerp`` ((1−t)·vol(A) + t·vol(B)), ``volume_ratio``,
        ``area``, ``mean_edge_error`` / ``max_edge_error`` (relative difference of edge
        lengths from their lerp), ``mean_dihedral_error`` / ``max_dihedral_error``
        (|bend(t) − lerp(bend)|, radians), ``mean_interior_angle_error`` /
        ``max_interior_angle_error`` (radians), ``max_face_nonplanarity``. With
        ``self_intersections``: ``self_intersections``, the number of face pairs that
        intersect other than where they meet. With ``closure``: ``closure_normal_mean`` /
        ``_max`` (radians) and ``closure_vertex_mean`` / ``_max`` (over the mean edge
        length), the spread of the candidates an averaging method combines (None for
        methods that do not average); and ``vertex_defect_mean`` / ``_max`` (root mean
        square distance of a vertex from the planes of its faces, over the mean edge
        length: the thesis's Fig. 5.7 defects) for ``fag-edi`` and ``fag-egi``, with
        ``area_residual_mean`` / ``_max`` (relative) and ``area_converged`` for ``fag-egi``
        (None for the other methods).
        """
        ts = checked_times(times)
        positions = self.frames(ts) if frames is None else np.ascontiguousarray(frames)
        return list(self._plan.measure(ts, positions, self_intersections, closure))


def triangle_count(mesh: Mesh) -> int:
    """The triangles of ``mesh`` with each polygon counted as its fan: a face of k corners
    is k − 2 triangles (from the counts; no per-face array is made)."""
    return mesh.halfedge_count - 2 * mesh.face_count


def frames_in_chunks(
    evaluate: Callable[[slice], npt.NDArray[np.float64]],
    count: int,
    vertex_count: int,
    progress: Callable[[str, int, int], None] | None,
) -> npt.NDArray[np.float64]:
    """The (count, vertex_count, 3) frames that ``evaluate(part)`` gives for the slice
    ``part`` of the times: all at once without ``progress``; else in chunks of a few per
    engine thread, calling ``progress("evaluate", done, count)`` after each (see
    :meth:`Morph.frames`)."""
    if progress is None:
        return evaluate(slice(0, count))
    out = np.empty((count, vertex_count, 3), dtype=np.float64)
    chunk = max(1, 2 * (os.cpu_count() or 1))
    for start in range(0, count, chunk):
        stop = min(start + chunk, count)
        out[start:stop] = evaluate(slice(start, stop))
        progress("evaluate", stop, count)
    return out


def check_sampling(sampling: str, refine: int) -> None:
    """A ValueError naming the choices for an unknown ``sampling``, or for ``"on"`` with
    ``refine`` (a refined frame is always reconstructed)."""
    if sampling not in ("auto", "on", "off"):
        raise ValueError(f"sampling must be 'auto', 'on' or 'off', got {sampling!r}")
    if sampling == "on" and refine > 0:
        raise ValueError("sampling='on' does not apply with refine: every refined frame is solved")


def sampling_report(sampled: tuple[int, float] | None) -> dict[str, Any] | None:
    """The engine's ``(intervals, deviation)`` as :attr:`Morph.sampling` gives it."""
    if sampled is None:
        return None
    return {"intervals": sampled[0], "deviation": sampled[1]}


def warn_unsampled(sampling: str, sampled: tuple[int, float] | None, method: str) -> None:
    """An :class:`IntrimorphWarning` when ``sampling="on"`` was asked of ``intrinsic`` and
    the plan kept no samples."""
    if sampling == "on" and method == "intrinsic" and sampled is None:
        warnings.warn(
            "sampling='on': the plan's samples missed the reconstruction by more than its "
            "tolerance (4e-5 of the keys' size), or the pair collapses edges: every frame is "
            "reconstructed",
            IntrimorphWarning,
            stacklevel=3,
        )


def _volume_option(volume: VolumeProfile) -> tuple[VolumeProfile, str]:
    """The checked ``volume`` option and the engine's name for it (a function's targets
    are handed over frame by frame, on a plan that corrects the volume)."""
    if callable(volume):
        return volume, "lerp"
    if volume not in ("lerp", "none"):
        raise ValueError(f"volume must be 'lerp', 'none' or a function of t, got {volume!r}")
    return volume, volume


def _target_volume(profile: Callable[[float], float], t: float) -> float:
    """``profile(t)`` as a finite float, or a ValueError naming t."""
    value = profile(t)
    try:
        target = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"volume function returned {value!r} at t={t:g}: not a number") from None
    if not np.isfinite(target):
        raise ValueError(f"volume function returned {target} at t={t:g}: not finite")
    return target


def plan_morph(
    a: Mesh,
    b: Mesh,
    method: str,
    *,
    correspondence: Correspondence | None = None,
    refine: int = 0,
    normals: NormalsForm = "frames",
    volume: VolumeProfile = "lerp",
    sampling: SamplingMode = "auto",
    **options: Any,
) -> Morph:
    """``Morph(a, b, ...)``, or under ``correspondence`` (a general one between them)
    ``Morph.general(...)``, where the one-to-one options (``options``, ``normals``) do
    not apply."""
    if correspondence is None:
        return Morph(
            a,
            b,
            method=method,
            refine=refine,
            normals=normals,
            volume=volume,
            sampling=sampling,
            **options,
        )
    return Morph.general(
        correspondence, method=method, refine=refine, volume=volume, sampling=sampling
    )


def morph(
    a: Mesh, b: Mesh, frames: int = 11, *, method: str = DEFAULT_METHOD
) -> npt.NDArray[np.float64]:
    """Convenience: (frames, V, 3) positions of the morph from ``a`` to ``b`` at
    t = k / (frames − 1)."""
    return Morph(a, b, method=method).frames(frame_times(frames))
