"""Bijective spherical embeddings: the first step of morphing meshes of different
connectivity (docs/different-connectivity.md §1).

:func:`embed_on_sphere` gives the Tutte start: polygons split into triangles, the face at
the middle of a longest path of the face graph on an equilateral triangle around the
origin, every other vertex at the average of its neighbours (one sparse Cholesky solve),
lifted to the plane z = 1 (straight edges become great arcs) and the start face
stellated with a Steiner vertex at (0, 0, −1). Tutte's theorem makes it bijective; the
validity predicate (:func:`sphere_validity`: every triangle positive by the exact
``orient3d``, signed spherical areas summing to 4π) checks it all the same. Such starts
are crowded far from the start face (``min_area_ratio``); the improvement then spreads
them: the Möbius dilation about the north pole of least energy, then Newton-like steps
on the conformal (MIPS) and area distortion of the map from each mesh triangle to its
chord triangle, each step halved until the energy decreases and the predicate holds, so
every accepted iterate is bijective.
"""

from __future__ import annotations

import contextlib
import gc
import time
import warnings
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from . import _core
from .correspondence import Correspondence, under
from .domain import RESAMPLED, ResampledDomain, domain_for, resample
from .errors import CorrespondenceError, EmbeddingError, IntrimorphWarning
from .mesh import Mesh

if TYPE_CHECKING:
    # Only for the annotation: the map's module needs scipy, imported when the map runs.
    from .functional_map import PoseMap

#: Improvement steps by default (docs/different-connectivity.md §1.4: at most 60).
IMPROVE_ITERATIONS = 60


@dataclass(frozen=True)
class SphereValidity:
    """The validity predicate's verdict: ``inverted`` triangles (det ≤ 0, exactly) and the
    first of them (−1 for none), ``degree`` (Σ signed spherical areas / 4π), and the
    smallest and largest spherical area over the mean (crowding)."""

    inverted: int
    first_inverted: int
    degree: float
    min_area_ratio: float
    max_area_ratio: float

    @property
    def bijective(self) -> bool:
        return self.inverted == 0 and abs(self.degree - 1.0) < 1e-6


@dataclass(frozen=True)
class SphereEmbedding:
    """``points``: (V + 1, 3) float64 sphere points of any positive length (the mesh's
    vertices, then the Steiner vertex); ``triangles``: (T, 3) int64, counter-clockwise
    seen from outside; ``source_face``: (T,) int64, the mesh face each triangle lies in;
    ``start_face``: the triangle that went to the outer triangle; ``steiner``: the
    Steiner vertex's index."""

    points: npt.NDArray[np.float64]
    triangles: npt.NDArray[np.int64]
    source_face: npt.NDArray[np.int64]
    start_face: int
    steiner: int
    iterations: int = 0
    energy_before: float = float("nan")
    energy_after: float = float("nan")

    def unit_points(self) -> npt.NDArray[np.float64]:
        """(V + 1, 3) float64: the points normalised onto the unit sphere."""
        unit: npt.NDArray[np.float64] = self.points / np.linalg.norm(
            self.points, axis=1, keepdims=True
        )
        return unit

    def validity(self) -> SphereValidity:
        return sphere_validity(self.points, self.triangles)


def embed_on_sphere(
    mesh: Mesh, *, improve: int = IMPROVE_ITERATIONS, start: str = "best"
) -> SphereEmbedding:
    """``mesh``'s bijective spherical embedding: the Tutte start (checked by the validity
    predicate; :class:`MethodNotApplicableError` if floating point broke it), then at most
    ``improve`` improvement steps, each accepted only if the predicate still holds (0:
    the start itself, on the plane z = 1; otherwise the points are unit vectors).
    ``iterations``, ``energy_before`` and ``energy_after`` report the improvement."""
    if improve < 0:
        raise ValueError(f"improve must be 0 or more, got {improve}")
    points, triangles, source, first, steiner, report = _core.sphere_embedding(
        mesh._core, improve, start
    )
    done, before, after = report
    return SphereEmbedding(
        points, triangles, source, int(first), int(steiner), int(done), before, after
    )


def sphere_validity(points: npt.ArrayLike, triangles: npt.ArrayLike) -> SphereValidity:
    """The validity predicate on (T, 3) int ``triangles`` over (N, 3) float ``points``."""
    result = _core.sphere_validity(
        np.ascontiguousarray(points, dtype=np.float64),
        np.ascontiguousarray(triangles, dtype=np.int64),
    )
    return SphereValidity(*result)


@dataclass(frozen=True)
class CommonMesh:
    """What :func:`correspond` built: ``correspondence`` (its super-graph is the common
    mesh M; ``correspondence.positions("a")`` and ``("b")`` are M_A and M_B, (N, 3)
    float64), and ``report``: seconds per step (``embedding_seconds`` for A and B,
    ``alignment_seconds``, ``overlay_seconds``, ``common_mesh_seconds``), the sphere
    ``rotation`` applied to B's embedding (3 × 3 rows) and its ``rotation_degrees``, each
    embedding's ``min_area_ratio``, the number of ``crossings``, ``merged_vertices``,
    and M's ``vertices`` and ``faces``; with snapping, ``snapped_vertices`` and
    ``repaired_vertices`` (on A and on B) and ``contracted_vertices``; the automatic
    map's and the domain's keys (:func:`correspond`). ``domain``: the resampled domain
    (:class:`~intrimorph.domain.ResampledDomain`: ``at_a``, ``at_b``, ``side``, its own
    ``report``), which :meth:`pair` morphs; None on the overlay."""

    correspondence: Correspondence
    report: dict[str, Any]
    #: The resampled domain (``domain="resampled"``), None on the overlay.
    domain: ResampledDomain | None = None

    def pair(self) -> tuple[Mesh, Mesh, Correspondence | None]:
        """What to morph: the resampled domain at A and at B (a one-to-one pair), or on
        the overlay M_A and M_B when nothing collapses, else A, B and the correspondence
        (:meth:`Morph.general`)."""
        if self.domain is not None:
            return self.domain.at_a, self.domain.at_b, None
        return under(self.correspondence, self.correspondence.a, self.correspondence.b)

    @property
    def faces(self) -> npt.NDArray[np.int64]:
        """(F, 3) int64: M's triangles (every face of the common mesh is one), vertex
        indices counter-clockwise seen from outside."""
        return np.asarray(self.correspondence.faces, dtype=np.int64).reshape(-1, 3)

    def positions(self, side: str) -> npt.NDArray[np.float64]:
        """(N, 3) float64: M's vertices on A (``"a"``, M_A) or on B (``"b"``, M_B)."""
        return self.correspondence.positions(side)


def correspond(
    a: Mesh,
    b: Mesh,
    *,
    features: Sequence[tuple[int, int]] = (),
    improve: int = IMPROVE_ITERATIONS,
    snap: float | None = None,
    compact: bool = False,
    automatic: bool = True,
    preimages: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    domain: str | None = None,
) -> CommonMesh:
    """The common mesh of ``a`` and ``b``, closed genus-zero meshes of any connectivity
    (docs/different-connectivity.md): both embedded on the sphere (:func:`embed_on_sphere`,
    in parallel); B's embedding turned onto A's — B's shape may be given turned (the
    shape rotation is the identity or one between the principal axes, whichever brings
    the shapes nearest), the sphere rotation is the closed form from the shapes'
    first-order spherical moments or the Kabsch fit of nearest vertices, whichever lands
    B's vertices nearer A's — and with ``features`` ((vertex of A, vertex of B) pairs)
    warped in steps, each checked by the validity predicate, until every B feature sits
    on its A feature exactly; then the exact overlay of the two spherical triangulations.
    Every face of M lies in one face of A and one face of B; M's vertices
    are placed on both by central-projection barycentrics, so M_A is exactly A (A's
    vertices bitwise) and M_B exactly B. Every interpolator runs on the result
    (``Morph.general``). :class:`EmbeddingError` when an embedding cannot stay bijective;
    :class:`CorrespondenceError` with rule ``feature`` for features out of range, on one
    vertex twice, mirrored (most neighbouring triples of four or more turn opposite ways
    on A and B) or unreachable
    without folding, rule ``overlay`` for an inconsistent overlay. The M vertex of a
    feature pair is A's vertex at t = 0 and B's at t = 1.

    M is exact by default: about nine times the vertices of A and B together, with
    slivers where crossings fall near vertices. ``snap=ε`` (0 < ε ≤ 1) moves, on each
    side separately, every point within ε of a corner of its edge (its parameter) or face
    (1 − its largest barycentric weight) onto that corner, and contracts the M edges
    collapsed on both sides: M_A still lies on A and M_B on B, some faces collapse (the
    thesis's degenerate elements, approximated from the other side by
    :meth:`Morph.general`), and a face whose snapped image would be flipped or too flat
    keeps its exact points. ``compact=True`` snaps every point (ε = 1): the thesis's
    super-graph of vertex-to-vertex maps, about the size of A and B together. Snapped
    correspondences collapse elements, so they morph under :meth:`Morph.general`
    (``linear``, ``two-phase``, ``two-phase-frames``, ``intrinsic``).

    ``automatic`` (on by default; about 2 s of CPU for the map of a 7 k + 7 k pair, found while
    A is embedded in a thread), for meshes of
    200 to 30 000 vertices (:func:`~intrimorph.functional_map.applies`; others keep the
    rigid alignment) that are poses of one subject: the functional map between them,
    refined by a registration of A onto B (:mod:`intrimorph.functional_map`), gives each
    B vertex's point on A, B's
    embedding is A's through that map — every B vertex at its preimage's point of A's
    embedding, the few triangles the map turns over untangled locally, ``features``
    pinned (docs/different-connectivity.md §2.4) — and the overlay then reproduces the
    map instead of a rigid alignment. The report adds ``map_confidence`` (the share of
    A's vertices that the maps both ways bring back onto themselves), ``map_seconds``,
    ``map_used``, ``map_preimages`` (``"registered"``, or ``"spectral"``: the functional
    map's own points, where the registered ones could not be untangled), the
    untangling's ``inverted_by_map``, ``untangled_vertices`` and ``restored_vertices``,
    a ``map_skipped`` where the meshes are outside its sizes, and a ``map_warning`` when
    the map is not used: below
    :data:`~intrimorph.functional_map.MINIMUM_CONFIDENCE` (the shapes are not poses of
    one subject) or when it could not be untangled; then B's own embedding is aligned
    as with ``automatic=False`` (the rigid alignment, also for pairs outside
    ``applies``). The map is used with a ``map_warning`` below
    :data:`~intrimorph.functional_map.LOW_CONFIDENCE`. ``preimages`` (``corners``:
    (V_B, 3) A vertices of one of A's triangles, ``weights``: (V_B, 3) barycentric
    weights) is a map of one's own from each B vertex to a point of A, used as the
    automatic one is (instead of it; an :class:`EmbeddingError` when it cannot be
    untangled).

    ``domain`` (docs/different-connectivity.md §4.3): ``"resampled"`` (the default) adds
    the denser input's connectivity resampled onto the other surface through M
    (:func:`intrimorph.domain.resample`, ``CommonMesh.domain``, its keys in the report:
    ``domain_side``, ``deviation_mean``, ``deviation_max``, …), what :meth:`CommonMesh.pair`
    then morphs (where it cannot be made a valid mesh, M with a ``domain_warning``);
    ``"overlay"`` morphs M itself. ``snap`` and ``compact`` act on M and
    imply the overlay (with ``domain="resampled"`` they are refused, :class:`ValueError`)."""
    if improve < 0:
        raise ValueError(f"improve must be 0 or more, got {improve}")
    snap = snap_fraction(snap, compact)
    domain = domain_for(domain, snap)
    pairs = [(int(i), int(j)) for i, j in features]
    if any(i < 0 or j < 0 for i, j in pairs):
        raise CorrespondenceError(f"feature vertices must be 0 or more: {pairs}", "feature")
    for index, ends in enumerate(pairs):
        # The core's own words for it, said before the automatic map indexes with it.
        for vertex, side, mesh in zip(ends, "AB", (a, b), strict=True):
            if vertex >= mesh.vertex_count:
                raise CorrespondenceError(
                    f"feature {index}: vertex {vertex} is not a vertex of {side} "
                    f"({mesh.vertex_count} vertices)",
                    "feature",
                )
    found: dict[str, Any] = {}
    built: tuple[Any, ...] | None = None
    mapped = False
    if preimages is not None:
        with _collection_paused():
            built = _core.correspond(a._core, b._core, improve, pairs, snap, _arrays(*preimages))
    else:
        embedding: Future[Any] | None = None
        b_embedding: Future[Any] | None = None
        if automatic:
            # Imported here: scipy and robust-laplacian are needed only for the automatic map.
            from . import functional_map

            if functional_map.applies(a, b):
                # A's embedding is the same with the map and without it: made in a thread
                # (the binding releases the GIL) while the map is found on the other core.
                pool = ThreadPoolExecutor(2)
                try:
                    embedding = pool.submit(_core.embed_for_map, a._core, improve, "A")
                    candidates, found = _automatic_preimages(a, b, pairs)
                    if not candidates:
                        # The map is not used: B's own embedding beside A's.
                        b_embedding = pool.submit(_core.embed_for_map, b._core, improve, "B")
                    # The first candidate's points are found while A is still embedded;
                    # A's own embedding failing is the error of any correspondence of A,
                    # so a failure here is raised only after A's embedding is known.
                    first = None
                    first_failure: Exception | None = None
                    if candidates:
                        try:
                            first = _arrays(*candidates[0][1].preimages())
                        except Exception as error:  # noqa: BLE001 - raised below
                            first_failure = error
                    a_embedded = embedding.result()
                    if first_failure is not None:
                        raise first_failure
                    earlier = found.pop("map_warning", None)
                    failure: EmbeddingError | None = None
                    for index, (kind, source) in enumerate(candidates):
                        points = (
                            first
                            if index == 0 and first is not None
                            else _arrays(*source.preimages())
                        )
                        try:
                            with _collection_paused():
                                built = _core.correspond_on_embedding(
                                    a._core, a_embedded, b._core, pairs, snap, points
                                )
                            found["map_preimages"] = kind
                            mapped = True
                            break
                        except EmbeddingError as error:
                            failure = error
                    if built is None and failure is not None:
                        found["map_warning"] = (
                            f"the automatic map could not be made a bijection ({failure}); "
                            f"B's own embedding is aligned instead: {_features_hint(pairs)}"
                        )
                        b_embedding = pool.submit(_core.embed_for_map, b._core, improve, "B")
                    elif earlier is not None:
                        found["map_warning"] = earlier
                    if built is None and b_embedding is not None:
                        b_embedded = b_embedding.result()
                        with _collection_paused():
                            built = _core.correspond_on_embedding(
                                a._core, a_embedded, b._core, pairs, snap, b_embedding=b_embedded
                            )
                finally:
                    pool.shutdown(wait=False, cancel_futures=True)
            else:
                found["map_skipped"] = (
                    f"the automatic map takes meshes of {functional_map.MINIMUM_VERTICES} to "
                    f"{functional_map.MAXIMUM_VERTICES} vertices each (these have "
                    f"{a.vertex_count} and {b.vertex_count}): the spherical embeddings are "
                    "aligned rigidly"
                )
        if "map_confidence" in found:
            found["map_used"] = mapped
        if built is None:
            with _collection_paused():
                built = _core.correspond(a._core, b._core, improve, pairs, snap)
    core, offsets, corner_list, to_a, to_b, report = built
    correspondence = Correspondence._from_core(a, b, core, offsets, corner_list, to_a, to_b)
    report = dict(report)
    report.update(found)
    resampled = None
    if domain == RESAMPLED:
        try:
            resampled = resample(a, b, correspondence)
            report.update(resampled.report)
        except CorrespondenceError as error:
            report["domain_warning"] = f"{error}: morphed on the exact overlay instead"
    # Said where it is found, so that the API's callers see it as the command line's do.
    for key in ("map_warning", "domain_warning"):
        if key in report:
            warnings.warn(str(report[key]), IntrimorphWarning, stacklevel=2)
    return CommonMesh(correspondence, report, resampled)


def _features_hint(pairs: Sequence[tuple[int, int]]) -> str:
    """What to give where the automatic map falls short, in the command line's and the
    API's words; with features given, more of them."""
    more = "more " if pairs else ""
    return f"give {more}matching vertices (--feature I:J, or features=[(i, j), …])"


@contextlib.contextmanager
def _collection_paused() -> Iterator[None]:
    """Python's cyclic garbage collector paused while the binding hands over M's two maps
    (a surface point object per M vertex and side, ~2 × 10⁵ at 10 k + 10 k, none of them
    in a cycle): each few hundred new objects started a collection that walked them all,
    which more than doubled the hand-over's time. The pause is process-wide and lasts the
    whole engine call it wraps (the GIL is released for most of it)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def _arrays(
    corners: npt.ArrayLike, weights: npt.ArrayLike
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Preimages (corners, weights) as the binding takes them: contiguous int64 and float64."""
    return (
        np.ascontiguousarray(corners, dtype=np.int64),
        np.ascontiguousarray(weights, dtype=np.float64),
    )


def _automatic_preimages(
    a: Mesh, b: Mesh, pairs: list[tuple[int, int]]
) -> tuple[list[tuple[str, PoseMap]], dict[str, Any]]:
    """The automatic map's candidates for each B vertex's point on A, to try in order
    (none when the map is not reliable), each a map whose ``preimages()`` give the points
    (computed only when tried): the registered map (``"registered"``), then the
    functional map's own (``"spectral"``: coarser, but where the registered points cannot
    be untangled it still beats the rigid alignment); and what it found
    (``map_confidence``, ``map_seconds``, a ``map_warning`` when it is not reliable)."""
    from . import functional_map

    start = time.perf_counter()
    mapped = functional_map.pose_map(a, b, pairs or None)
    found: dict[str, Any] = {"map_confidence": mapped.confidence}
    candidates: list[tuple[str, PoseMap]] = []
    if mapped.confidence >= functional_map.MINIMUM_CONFIDENCE:
        candidates = [("registered", mapped), ("spectral", replace(mapped, registration=None))]
        if mapped.confidence < functional_map.LOW_CONFIDENCE:
            found["map_warning"] = (
                f"the automatic correspondence may be unreliable (only {mapped.confidence:.0%} "
                "of A's vertices map back onto themselves): check the morph, or "
                + _features_hint(pairs)
            )
    else:
        found["map_warning"] = (
            f"the automatic correspondence is unreliable (only {mapped.confidence:.0%} of A's "
            "vertices map back onto themselves): the shapes may not be poses of one "
            f"subject; {_features_hint(pairs)}"
        )
    found["map_seconds"] = time.perf_counter() - start
    return candidates, found


def snap_fraction(snap: float | None, compact: bool = False) -> float | None:
    """The snapping fraction ``snap`` and ``compact`` ask for (None: the exact overlay;
    compact is 1), checked: :class:`ValueError` outside (0, 1] or for both at once."""
    if compact and snap is not None:
        raise ValueError("give snap or compact, not both (compact is snap=1)")
    if compact:
        return 1.0
    if snap is not None and not 0.0 < snap <= 1.0:
        raise ValueError(f"snap must lie in (0, 1] (1 snaps everything), got {snap}")
    return snap


def pair_for(
    a: Mesh,
    b: Mesh,
    *,
    features: Sequence[tuple[int, int]] = (),
    improve: int = IMPROVE_ITERATIONS,
    snap: float | None = None,
    compact: bool = False,
    domain: str | None = None,
    automatic: bool = True,
) -> tuple[Mesh, Mesh, Correspondence | None]:
    """What to morph from ``a`` to ``b``: the pair itself when they share connectivity;
    otherwise (:func:`correspond`, :meth:`CommonMesh.pair`) the resampled domain at A and
    at B by default, or with ``domain="overlay"`` (implied by ``snap`` and ``compact``)
    the common mesh as the one-to-one pair (M_A, M_B) when nothing collapses (every method
    applies), else ``a``, ``b`` and the correspondence to morph under
    (:meth:`Morph.general`); ``automatic``: :func:`correspond`'s."""
    if a.same_connectivity(b):
        return a, b, None
    common = correspond(
        a, b, features=features, improve=improve, snap=snap, compact=compact, domain=domain,
        automatic=automatic,
    )  # fmt: skip
    return common.pair()


__all__ = [
    "CommonMesh",
    "SphereEmbedding",
    "SphereValidity",
    "correspond",
    "embed_on_sphere",
    "pair_for",
    "sphere_validity",
    "under",
]
