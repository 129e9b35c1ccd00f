"""A morph the add-on computes: planned (the correspondence built first when the two
meshes differ in connectivity) and evaluated frame by frame, in the caller's thread or in
a worker thread that reports progress and can be cancelled. Nothing here touches ``bpy``:
Blender's data may be changed only from its main thread, so the add-on reads the meshes
before and builds the object after."""

from __future__ import annotations

import threading
import warnings
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import IntrimorphError
from ..mesh import Mesh
from ..morph import frame_times, plan_morph
from ..pairing import prepare_pair
from ..sequence import Sequence


class MorphCancelledError(IntrimorphError):
    """The morph was cancelled before it finished (Esc in Blender)."""


@dataclass(frozen=True)
class MorphResult:
    """What a finished job made: the (F, V, 3) ``frames`` on ``mesh``'s polygons (A's, A's
    with non-planar polygons split, or the common mesh of A and B), and the ``notes``
    (warnings) to show."""

    mesh: Mesh
    frames: npt.NDArray[np.float64]
    notes: tuple[str, ...]


class MorphJob:
    """The morph from ``a`` to ``b`` with ``frames`` frames (t = k / (frames − 1)) by
    ``method``, with ``refine`` Gauss–Newton steps for ``intrinsic``; with ``through``
    (meshes of a's connectivity) the keyframe sequence a → through… → b, its keys at even
    times (any method).

    :meth:`run` computes it here; :meth:`start` in a worker thread, whose progress
    (``stage``, ``done`` of ``total`` frames) the caller polls and which :meth:`cancel`
    stops at the next chunk of frames (a correspondence or plan under way is finished, then
    dropped). Then ``result`` or ``error`` is set and ``finished`` is true."""

    def __init__(
        self,
        a: Mesh,
        b: Mesh,
        *,
        frames: int,
        method: str,
        refine: int,
        through: tuple[Mesh, ...] = (),
    ) -> None:
        if frames < 2:
            raise ValueError(f"a morph needs at least 2 frames, got {frames}")
        self.a, self.b = a, b
        self.through = through
        self.times = frame_times(frames)
        self.method, self.refine = method, refine
        self.stage = "planning"
        self.done = 0
        self.total = frames
        self.result: MorphResult | None = None
        self.error: BaseException | None = None
        self._cancelled = threading.Event()
        self._finished = threading.Event()
        self._worker: threading.Thread | None = None

    @property
    def finished(self) -> bool:
        return self._finished.is_set()

    def cancel(self) -> None:
        self._cancelled.set()

    def start(self) -> None:
        """Runs the job in a daemon thread (a cancelled one may still be finishing a plan
        when Blender quits; nothing of it is kept)."""
        self._worker = threading.Thread(target=self._run_caught, name="intrimorph", daemon=True)
        self._worker.start()

    def wait(self, timeout: float | None = None) -> bool:
        """Waits for a started job; true when it finished within ``timeout`` seconds."""
        return self._finished.wait(timeout)

    def run(self) -> MorphResult:
        """Plans and evaluates the morph here; :class:`MorphCancelledError` once cancelled."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            self._check_cancelled()
            if self.through:
                return self._run_sequence()
            a, b, correspondence = prepare_pair(self.a, self.b)
            self._check_cancelled()
            plan = plan_morph(a, b, self.method, correspondence=correspondence, refine=self.refine)
            self.stage = "evaluating"
            frames = plan.frames(self.times, progress=self._progress)
        notes = tuple(dict.fromkeys(str(warning.message) for warning in caught))
        if correspondence is not None or not self.a.same_connectivity(self.b):
            notes = (
                f"{self.a.name} and {self.b.name} have different connectivity: morphed on "
                f"their common mesh ({plan.a.vertex_count} vertices, {plan.a.face_count} "
                "faces)",
                *notes,
            )
        self.result = MorphResult(plan.a, frames, notes)
        return self.result

    def _run_sequence(self) -> MorphResult:
        """The keyframe sequence a → through… → b (one connectivity, keys at even times)."""
        sequence = Sequence([self.a, *self.through, self.b], method=self.method, refine=self.refine)
        self.stage = "evaluating"
        frames = sequence.frames(self.times, progress=self._progress)
        self.result = MorphResult(self.a, frames, ())
        return self.result

    def _progress(self, stage: str, done: int, total: int) -> None:
        self.done = done
        self._check_cancelled()

    def _check_cancelled(self) -> None:
        if self._cancelled.is_set():
            raise MorphCancelledError(
                f"the morph of {self.a.name} into {self.b.name} was cancelled"
            )

    def _run_caught(self) -> None:
        try:
            self.run()
        except BaseException as error:  # handed to the main thread, which reports it
            self.error = error
        finally:
            self._finished.set()
