"""The automatic correspondence of one subject in two poses: functional maps on
Laplace–Beltrami eigenfunctions (issue 22, part 1).

A rigid rotation of two spherical embeddings cannot find the map between two poses, and
bilateral symmetry makes it a coin toss. Poses of one subject are nearly isometric, so
their Laplace–Beltrami eigenfunctions correspond up to a near-diagonal change of basis:
the functional map C. The steps, each of the field's standard form:

* the copies: everything below runs on both meshes simplified to about
  :data:`SPECTRAL_VERTICES` vertices (:class:`Level`; the registration on A's copy of
  :data:`REGISTRATION_VERTICES`), the maps then lifted to the meshes: on the meshes
  themselves the map took 6 s of CPU at 7 k + 7 k vertices and 10 s at 10 k + 10 k, the
  eigen-solves, the orientation operators, ZoomOut and the registration each about as
  much as the whole map now;
* the spectrum: the cotangent (intrinsic Delaunay, "robust") Laplacian and lumped mass of
  ``robust-laplacian``, each mesh scaled to unit area (poses change the area: the skinned
  cheburashka loses 12 %), the lowest eigenpairs by ``scipy.sparse.linalg.eigsh`` in
  shift-invert mode;
* descriptors: the wave kernel signature (Aubry et al. 2011) at evenly spaced log-energies;
* the fit: C of size 30 minimising descriptor preservation, commutativity with the
  Laplacian (the bounded resolvent mask of Ren et al. 2019), commutativity with each
  descriptor's multiplication operator, and with each descriptor's *orientation operator*
  g ↦ ⟨n × ∇d, ∇g⟩ (Ren et al. 2018): without that term the descriptors are blind to
  left and right and the map of a bilaterally symmetric subject may come out mirrored, or
  twisted in parts (the cheburashka head). The energy is quadratic in C, so it is solved
  exactly (its normal equations, one 900 × 900 system) rather than by L-BFGS;
* ZoomOut (Melzi et al. 2019): point-to-point map, the map's functional form one size
  up, repeated up to 80 eigenfunctions, the nearest neighbours searched between the
  copies' vertices (farthest-point samples of larger ones);
* both directions are computed; a (copy's) vertex whose forward then backward image
  comes back near itself is *consistent*: the share of consistent vertices is the map's
  ``confidence``; below :data:`MINIMUM_CONFIDENCE` the map stops there;
* the registration (:func:`register`): the map is intrinsic, and where a pose is no
  isometry it slides coherently (the cheburashka head turned 25° off the truth); A's copy
  is deformed onto B by an as-rigid-as-possible non-rigid ICP seeded by the map and
  guarded by its spectral coordinates, and each B vertex's preimage is its nearest point
  of the deformed copy, carried to A (:meth:`PoseMap.preimages`), handed to the spherical
  pipeline (:func:`intrimorph.correspond`).

Why not a library for the whole of it: ``pyfmaps`` 1.3.1 implements these terms and was
measured on the shared truth cases (0.40 % mean / 1.00 % p95 of the diagonal on the SMPL
pair, 1.68 % / 6.17 % on cheburashka), but it pulls in scikit-learn, potpourri3d and tqdm
for what scipy already does here, its pipeline took 60–90 s per pair on two busy cores
(deep copies of both meshes, L-BFGS, nearest neighbours at full resolution in every
ZoomOut round), and its 1.3 API is still renaming things under deprecation warnings. The
formulas here are the same (its weights' normalisation included), on the two maintained
libraries that do the numerical work: ``robust-laplacian`` (the Laplacian) and scipy
(eigen-solve, sparse and dense solves, k-d trees).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt
import scipy.linalg  # type: ignore[import-untyped]
import scipy.sparse  # type: ignore[import-untyped]
import scipy.sparse.linalg  # type: ignore[import-untyped]

from . import _core
from .errors import IntrimorphError
from .mesh import Mesh
from .nearest import nearest_member, nearest_point_around, nearest_point_around_numpy
from .registration import (
    REGISTRATION_SPECTRAL_SIZE,
    Registration,
    register,
)

FloatArray = npt.NDArray[np.float64]
IndexArray = npt.NDArray[np.int64]

#: The functional map is made on copies of both meshes simplified to about this many
#: vertices (:func:`level`), and A's copy registered onto B (:func:`register`) has about
#: as many as the second; the maps are then lifted to the meshes themselves. Meshes of up
#: to :data:`COARSE_MARGIN` times as many are used as they are.
SPECTRAL_VERTICES = 1500
REGISTRATION_VERTICES = 3000
COARSE_MARGIN = 1.25
#: Eigenpairs computed per mesh: ZoomOut's last size and a margin for the descriptors.
EIGENPAIRS = 80
#: Size of the functional map fitted from descriptors (then refined by ZoomOut).
FIT_SIZE = 30
#: ZoomOut's final size and step. The registration (:func:`register`) refines the map in
#: 3-D, but the SMPL hands need the finer eigenfunctions: on the copies, at 70 one hand's
#: crowded fingers untangled far off the map (1.9 % / 12 % through the common mesh), at
#: 80 in steps of 6 0.32 % / 0.96 % (on the meshes themselves: 100 in steps of 4).
ZOOMOUT_SIZE = 80
#: The step trades the map's time for the common mesh's quality (measured on the meshes
#: themselves before the registration, map error through the common mesh, mean / p95 of
#: the diagonal): SMPL step 4 0.77 % / 3.6 %, step 6 0.98 % / 4.2 %, step 10 1.6 % / 7.0 %
#: (its vertex map is as good, but it inverts the same B triangles in larger clusters).
ZOOMOUT_STEP = 6
#: Vertices sampled per mesh for ZoomOut's nearest neighbours, on both sides (the
#: pointwise maps at full size are made once, after ZoomOut); 1000 lost 0.3 % p95 (SMPL).
ZOOMOUT_SAMPLES = 2000
#: Wave kernel signature energies (100 took twice the fit's time for the same maps after
#: the registration; the confidence on cheburashka drops from 0.99 to 0.91).
DESCRIPTORS = 50
#: Relative weights of the fit's terms (pyfmaps's defaults, the orientation term on).
WEIGHT_DESCRIPTORS = 0.1
WEIGHT_LAPLACIAN = 1e-3
WEIGHT_COMMUTATIVITY = 1.0
WEIGHT_ORIENTATION = 1.0
#: Query rows per block of the exhaustive nearest-neighbour search (memory: block ×
#: points × 8 bytes).
NEAREST_BLOCK = 1024
#: Faces per block of the orientation operators' products (memory: block × size² × 8
#: bytes).
ORIENTATION_BLOCK = 2048
#: A vertex is consistent when its forward-then-backward image lands within this share
#: of A's bounding-box diagonal.
CONSISTENCY_TOLERANCE = 0.02
#: The fitted map's consistency is judged within this tolerance before ZoomOut: below
#: :data:`MINIMUM_CONFIDENCE` there the pair stops (measured on the copies, the share
#: within 5 %: poses 0.72 cheburashka, 0.98 SMPL; not poses 0.18 an icosphere against a
#: random hull, 0.007 spot against an icosphere; within 2 % the poses had 0.17 and 0.55).
EARLY_TOLERANCE = 0.05
ORIENT_SIGN = 1.0


@dataclass(frozen=True)
class Spectrum:
    """A triangle mesh's Laplace–Beltrami eigenpairs, the mesh scaled to unit area:
    ``positions`` (V, 3) scaled, ``triangles`` (T, 3), ``mass`` (V,) lumped vertex
    areas, ``values`` (K,) ascending, ``vectors`` (V, K) mass-orthonormal."""

    positions: FloatArray
    triangles: IndexArray
    mass: FloatArray
    values: FloatArray
    vectors: FloatArray
    scale: float

    def project(self, functions: FloatArray, size: int) -> FloatArray:
        """(size, p): the first ``size`` coefficients of (V, p) functions."""
        projected: FloatArray = self.vectors[:, :size].T @ (self.mass[:, None] * functions)
        return projected


def spectrum(mesh: Mesh, count: int = EIGENPAIRS) -> Spectrum:
    """The lowest ``count`` (at most V − 1) eigenpairs of ``mesh`` (polygons split into
    triangles), scaled to unit area."""
    return surface_spectrum(mesh.positions, mesh.triangles, count)


def surface_spectrum(
    positions: FloatArray, triangles: IndexArray, count: int = EIGENPAIRS
) -> Spectrum:
    """:func:`spectrum` of the triangle surface (``positions``, ``triangles``)."""
    import robust_laplacian  # type: ignore[import-untyped]

    corners = positions[triangles]
    area = (
        0.5
        * np.linalg.norm(
            np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
        ).sum()
    )
    scale = 1.0 / np.sqrt(area)
    positions = np.ascontiguousarray(positions * scale)
    stiffness, mass_matrix = robust_laplacian.mesh_laplacian(positions, triangles)
    mass = np.asarray(mass_matrix.diagonal(), dtype=np.float64)
    vertex_count = len(positions)
    count = max(2, min(count, vertex_count - 2))
    # Shift-invert just below zero: the Laplacian is singular (the constants).
    # A fixed start vector: ARPACK's default is random, and the common mesh through the
    # map is sensitive to the eigenbasis (SMPL 0.73 % to 1.14 % mean error between runs).
    start = np.random.default_rng(0).standard_normal(vertex_count)
    values, vectors = scipy.sparse.linalg.eigsh(
        stiffness.tocsc(), k=count, M=mass_matrix.tocsc(), sigma=-1e-2, which="LM", v0=start
    )
    order = np.argsort(values)
    return Spectrum(
        positions, triangles, mass, np.abs(values[order]), vectors[:, order], float(scale)
    )


@dataclass(frozen=True)
class Level:
    """A triangle mesh (``positions``, ``triangles``) and the simplified copy the map is
    made on (``coarse_positions``, ``coarse_triangles``; the mesh itself when it is small):
    ``collapsed`` (V,) the coarse vertex each vertex collapsed into, ``corners`` and
    ``weights`` (V, 3) each vertex's nearest point of the coarse surface."""

    positions: FloatArray
    triangles: IndexArray
    coarse_positions: FloatArray
    coarse_triangles: IndexArray
    collapsed: IndexArray
    corners: IndexArray
    weights: FloatArray

    @property
    def simplified(self) -> bool:
        return len(self.coarse_positions) < len(self.positions)

    def lift(self, values: FloatArray, rows: IndexArray | None = None) -> FloatArray:
        """(V, ...): per-coarse-vertex ``values`` (V_coarse, ...) at each vertex's (of
        ``rows``, all by default) point of the coarse surface (barycentric
        interpolation)."""
        if not self.simplified:
            return values if rows is None else values[rows]
        corners, weights = (
            (self.corners, self.weights)
            if rows is None
            else (self.corners[rows], self.weights[rows])
        )
        lifted: FloatArray = np.einsum("vk,vk...->v...", weights, values[corners])
        return lifted

    def representatives(self) -> IndexArray:
        """(V_coarse,): each coarse vertex's nearest vertex among those collapsed into it."""
        coarse = np.arange(len(self.coarse_positions))
        if not self.simplified:
            return coarse
        return nearest_member(
            self.positions, self.collapsed, coarse[:, None], self.coarse_positions
        )

    def to_full(self, corners: IndexArray, weights: FloatArray) -> tuple[IndexArray, FloatArray]:
        """Points of the coarse surface (corners, weights) as points of the mesh: the
        nearest, among the triangles around the vertex nearest it of those collapsed into
        the point's corners (a point on a coarse finger stays on that finger)."""
        if not self.simplified:
            return corners, weights
        points = np.einsum("vk,vkd->vd", weights, self.coarse_positions[corners])
        start = nearest_member(self.positions, self.collapsed, corners, points)
        return nearest_point_around(self.positions, self.triangles, start, points)

    def nearest_coarse(self, rows: IndexArray | None = None) -> IndexArray:
        """(V,): the corner of each vertex's (of ``rows``) coarse point with the largest
        weight."""
        if rows is None:
            return _nearest_corner(self.corners, self.weights)
        return _nearest_corner(self.corners[rows], self.weights[rows])


def level(mesh: Mesh, count: int) -> Level:
    """``mesh`` and its copy simplified to about ``count`` vertices (``simplify``'s edge
    collapses by quadric error); the mesh itself below :data:`COARSE_MARGIN` times
    ``count`` vertices or where the simplification fails."""
    positions, triangles = mesh.positions, mesh.triangles
    vertices = np.arange(len(positions))
    if len(positions) > COARSE_MARGIN * count:
        try:
            coarse_positions, coarse_triangles, collapsed = _core.simplify(
                mesh.triangulated()[0]._core, 2 * count - 4
            )
        except IntrimorphError:
            pass
        else:
            coarse_triangles = np.ascontiguousarray(coarse_triangles, dtype=np.int64)
            corners, weights = nearest_point_around(
                coarse_positions, coarse_triangles, collapsed, positions
            )
            return Level(
                positions, triangles, coarse_positions, coarse_triangles, collapsed, corners,
                weights,
            )  # fmt: skip
    weights = np.zeros((len(positions), 3))
    weights[:, 0] = 1.0
    return Level(
        positions, triangles, positions, triangles, vertices,
        np.repeat(vertices[:, None], 3, axis=1), weights,
    )  # fmt: skip


def wave_kernel_signature(spectrum: Spectrum, count: int = DESCRIPTORS) -> FloatArray:
    """(V, count): the wave kernel signature at ``count`` log-energies spread over the
    spectrum (the constant eigenpair left out), each column scaled to unit L² norm."""
    keep = spectrum.values > 1e-8 * spectrum.values.max()
    logs = np.log(spectrum.values[keep])
    sigma = 7.0 * (logs.max() - logs.min()) / count
    energies = np.linspace(logs.min() + 2 * sigma, logs.max() - 2 * sigma, count)
    weights = np.exp(-np.square(energies[:, None] - logs[None, :]) / (2 * sigma**2))
    signature = np.square(spectrum.vectors[:, keep]) @ weights.T / weights.sum(axis=1)
    norms = np.sqrt(spectrum.mass @ np.square(signature))
    normalised: FloatArray = signature / norms[None, :]
    return normalised


def _gradient_directions(spectrum: Spectrum) -> tuple[FloatArray, list[FloatArray]]:
    """Unit face normals and, per corner, n × (opposite edge) / 2 (the gradient of the
    corner's hat function times the face's area)."""
    p = spectrum.positions[spectrum.triangles]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    directions = [np.cross(normal, p[:, (k + 2) % 3] - p[:, (k + 1) % 3]) / 2 for k in range(3)]
    return normal, directions


def orientation_operators(spectrum: Spectrum, descriptors: FloatArray, size: int) -> FloatArray:
    """(p, size, size): each descriptor d's orientation operator g ↦ ⟨n × ∇d, ∇g⟩
    (vertex averages of the face values) in the first ``size`` eigenfunctions."""
    normal, directions = _gradient_directions(spectrum)
    triangles = spectrum.triangles
    areas = 0.5 * np.linalg.norm(
        np.cross(
            spectrum.positions[triangles[:, 1]] - spectrum.positions[triangles[:, 0]],
            spectrum.positions[triangles[:, 2]] - spectrum.positions[triangles[:, 0]],
        ),
        axis=1,
    )
    basis = spectrum.vectors[:, :size]
    # ⟨n × ∇d, ∇g⟩ averaged onto each face's corners: the operator's (i, j) entry is
    # Σ_faces (φ_i summed over the corners) / 3 · ⟨n × ∇d, ∇φ_j⟩ · area; in the mass inner
    # product the vertex average's 1 / (vertex area) cancels. With the basis gradients
    # times the area (per axis c, G_c: (T, size)), entry (i, j) of descriptor p is
    # Σ_c Σ_faces (n × ∇d_p)_c · corner_sum_i · G_c,j: one product of (p, T) by
    # (T, size²) per axis and block of faces (a loop over descriptors took 0.6 s a mesh).
    corner_sums = basis[triangles].sum(axis=1) / 3.0  # (T, size)
    values = descriptors[triangles]  # (T, 3, p)
    operators = np.zeros((descriptors.shape[1], size * size))
    for start in range(0, len(triangles), ORIENTATION_BLOCK):
        faces = slice(start, start + ORIENTATION_BLOCK)
        gradient = (
            sum(values[faces, k, :, None] * directions[k][faces, None, :] for k in range(3))
            / areas[faces, None, None]
        )  # (t, p, 3)
        rotated = np.cross(normal[faces, None, :], gradient)  # (t, p, 3)
        for c in range(3):
            basis_gradient: FloatArray = np.add.reduce(
                [basis[triangles[faces, k]] * directions[k][faces, c, None] for k in range(3)]
            )
            products = (corner_sums[faces, :, None] * basis_gradient[:, None, :]).reshape(
                -1, size * size
            )
            operators += rotated[:, :, c].T @ products
    stacked: FloatArray = operators.reshape(-1, size, size)
    return stacked


def multiplication_operators(spectrum: Spectrum, descriptors: FloatArray, size: int) -> FloatArray:
    """(p, size, size): multiplication by each descriptor in the first ``size``
    eigenfunctions (Φᵀ M diag(d) Φ)."""
    basis = spectrum.vectors[:, :size]
    weighted = (basis * spectrum.mass[:, None]).T
    return np.stack([weighted @ (descriptors[:, [k]] * basis) for k in range(descriptors.shape[1])])


def _resolvent_mask(source: FloatArray, target: FloatArray, gamma: float = 0.5) -> FloatArray:
    """(k_target, k_source): the Laplacian commutativity mask of Ren et al. 2019
    (bounded, unlike (λ_i − μ_j)²)."""
    scale = max(source.max(), target.max())
    lam, mu = (source / scale) ** gamma, (target / scale) ** gamma
    real = np.square(lam / (lam**2 + 1)[None, :] - (mu / (mu**2 + 1))[:, None])
    imaginary = np.square(1 / (lam**2 + 1)[None, :] - (1 / (mu**2 + 1))[:, None])
    mask: FloatArray = real + imaginary
    return mask


@dataclass(frozen=True)
class FitTerms:
    """One mesh's part of the fit (:func:`fit_terms`): its descriptors' first ``size``
    coefficients (size, p), their multiplication operators and, with the orientation
    term, their orientation operators (p, size, size)."""

    projected: FloatArray
    multiplication: FloatArray
    orientation: FloatArray | None


def fit_terms(
    spectrum: Spectrum, descriptors: FloatArray, size: int, orientation: bool = True
) -> FitTerms:
    """The fit's terms of one mesh, the same for both directions (computed once: the
    orientation operators are most of the fit's time)."""
    return FitTerms(
        spectrum.project(descriptors, size),
        multiplication_operators(spectrum, descriptors, size),
        orientation_operators(spectrum, descriptors, size) if orientation else None,
    )


def fit_functional_map(
    source: Spectrum,
    target: Spectrum,
    source_descriptors: FloatArray,
    target_descriptors: FloatArray,
    size: int = FIT_SIZE,
    orientation: bool = True,
    terms: tuple[FitTerms, FitTerms] | None = None,
) -> FloatArray:
    """(size, size) C taking functions on ``source`` to functions on ``target``: the
    minimiser of the quadratic energy of the module's description; ``terms`` (source's,
    target's), when given, are :func:`fit_terms` of the same descriptors, size and
    orientation."""
    size = min(size, source.vectors.shape[1], target.vectors.shape[1])
    if terms is None:
        terms = (
            fit_terms(source, source_descriptors, size, orientation),
            fit_terms(target, target_descriptors, size, orientation),
        )
    source_terms, target_terms = terms
    a, b = source_terms.projected, target_terms.projected
    mask = _resolvent_mask(source.values[:size], target.values[:size])
    operator_pairs = [
        (source_terms.multiplication, target_terms.multiplication, WEIGHT_COMMUTATIVITY, False)
    ]
    if source_terms.orientation is not None and target_terms.orientation is not None:
        operator_pairs.append(
            (
                source_terms.orientation,
                ORIENT_SIGN * target_terms.orientation,
                WEIGHT_ORIENTATION,
                True,
            )
        )
    # pyfmaps's normalisation: each term divided by its typical size, so that only the
    # weights' ratios matter.
    gram = a[1:].T @ a[1:]
    effective = float(np.trace(gram) ** 2 / max(np.sum(np.square(gram)), 1e-300))
    total = WEIGHT_DESCRIPTORS + WEIGHT_LAPLACIAN + sum(w for _, _, w, _ in operator_pairs)
    descriptor_weight = WEIGHT_DESCRIPTORS / total / (np.sum(np.square(a[1:])) / effective)
    laplacian_weight = WEIGHT_LAPLACIAN / total / (float(mask.sum()) / size)
    weighted = []
    for ops_a, ops_b, weight, skew in operator_pairs:
        typical = size * np.sum(np.square(ops_a)) + size * np.sum(np.square(ops_b))
        if not skew:
            typical -= 2 * float(
                np.sum(np.trace(ops_a, axis1=1, axis2=2) * np.trace(ops_b, axis1=1, axis2=2))
            )
        typical = max(typical, 1e-300) / size / effective
        weighted.append((ops_a, ops_b, weight / total / typical))

    # The energy's normal equations as one (size², size²) matrix on C's row-major
    # entries (vec(X C Y) = (X ⊗ Yᵀ) vec(C)), solved directly: conjugate gradients on the
    # operator form took hundreds of iterations over every descriptor's operators.
    identity = np.eye(size)
    normal = np.kron(identity, descriptor_weight * (a @ a.T))
    normal += np.diag(laplacian_weight * mask.ravel())
    for ops_a, ops_b, weight in weighted:
        # ‖C A_k − B_k C‖²: I ⊗ Σ A_k A_kᵀ + Σ B_kᵀ B_k ⊗ I − Σ (B_k ⊗ A_k + B_kᵀ ⊗ A_kᵀ).
        count = len(ops_a)
        squares_a = np.einsum("kij,klj->il", ops_a, ops_a)
        squares_b = np.einsum("kji,kjl->il", ops_b, ops_b)
        cross_terms = (ops_b.reshape(count, -1).T @ ops_a.reshape(count, -1)).reshape(
            size, size, size, size
        )
        cross_terms = cross_terms.transpose(0, 2, 1, 3).reshape(size * size, size * size)
        normal += weight * (
            np.kron(identity, squares_a)
            + np.kron(squares_b, identity)
            - cross_terms
            - cross_terms.T
        )
    right_side = (descriptor_weight * b @ a.T).ravel()
    solution = scipy.linalg.solve(normal, right_side, assume_a="sym")
    fitted: FloatArray = solution.reshape(size, size)
    return fitted


def nearest_rows(queries: FloatArray, points: FloatArray) -> IndexArray:
    """(Q,) int64: for each row of ``queries`` the index of the nearest row of ``points``.
    Exhaustive, by matrix products in blocks: in a hundred dimensions a k-d tree
    visits nearly every point anyway, and measured four times slower."""
    # In single precision: twice the products' speed, and a rounding of 10⁻⁷ of the
    # embeddings' norms only decides between points that near.
    points = np.ascontiguousarray(points, dtype=np.float32)
    squared = np.einsum("ij,ij->i", points, points)
    nearest = np.empty(len(queries), dtype=np.int64)
    for start in range(0, len(queries), NEAREST_BLOCK):
        block = np.asarray(queries[start : start + NEAREST_BLOCK], dtype=np.float32)
        nearest[start : start + len(block)] = np.argmin(
            squared[None, :] - 2 * block @ points.T, axis=1
        )
    return nearest


def pointwise(
    c: FloatArray,
    source: Spectrum,
    target: Spectrum,
    rows: IndexArray | None = None,
    candidates: IndexArray | None = None,
) -> IndexArray:
    """For each target vertex (of ``rows``, all by default), the source vertex C sends
    to it: the source vertex (of ``candidates``, all by default; the result indexes
    them) whose delta, carried by C (row of Φ_A Cᵀ), is nearest the target vertex's
    (row of Φ_B), as ZoomOut matches them."""
    k_target, k_source = c.shape
    queries = target.vectors[:, :k_target] if rows is None else target.vectors[rows, :k_target]
    points = (
        source.vectors[:, :k_source]
        if candidates is None
        else source.vectors[candidates, :k_source]
    )
    return nearest_rows(queries, points @ c.T)


def farthest_point_sample(positions: FloatArray, count: int, first: int = 0) -> IndexArray:
    """``count`` vertex indices spread over ``positions`` (Euclidean farthest points)."""
    count = min(count, len(positions))
    chosen = np.empty(count, dtype=np.int64)
    chosen[0] = first
    offset = positions - positions[first]
    squared = np.einsum("ij,ij->i", offset, offset)
    for k in range(1, count):
        chosen[k] = int(squared.argmax())
        offset = positions - positions[chosen[k]]
        np.minimum(squared, np.einsum("ij,ij->i", offset, offset), out=squared)
    return chosen


def zoomout(
    c: FloatArray,
    source: Spectrum,
    target: Spectrum,
    source_rows: IndexArray,
    target_rows: IndexArray,
    size: int = ZOOMOUT_SIZE,
    step: int = ZOOMOUT_STEP,
) -> FloatArray:
    """C (source → target) refined by ZoomOut up to ``size`` eigenfunctions (at most
    those computed), the nearest neighbours of the ``target_rows`` among the
    ``source_rows`` (farthest-point samples of each mesh: the full meshes' search was
    most of the map's time, and the final pointwise map is made at full size)."""
    size = min(size, source.vectors.shape[1], target.vectors.shape[1])
    # The least-squares fits of every round share one QR factorisation: the first
    # `grow` columns of Q R are Q's first `grow` columns times R's leading block
    # (one SVD-based lstsq per round took 0.9 s, most of ZoomOut's time).
    orthonormal, triangular = np.linalg.qr(target.vectors[target_rows, :size])
    sampled = source.vectors[source_rows]
    current = c
    while current.shape[0] < size:
        grow = min(current.shape[0] + step, size)
        matched = pointwise(current, source, target, target_rows, source_rows)
        current = scipy.linalg.solve_triangular(
            triangular[:grow, :grow], orthonormal[:, :grow].T @ sampled[matched, :grow]
        )
    return current


@dataclass(frozen=True)
class PoseMap:
    """Maps both ways between two meshes, made on their simplified copies
    (:class:`Level`, ``level_a`` and ``level_b``) and lifted to the meshes:
    ``coarse_forward`` (V_A', ) the coarse B vertex of each coarse A vertex,
    ``coarse_backward`` (V_B',) the coarse A vertex of each coarse B vertex (the functional
    maps' pointwise maps); ``cycle_error`` (V_A',) how far each coarse A vertex's
    forward-then-backward image lands from it, over A's bounding-box diagonal;
    ``confidence``: the share of them within :data:`CONSISTENCY_TOLERANCE`; ``to_b``
    (size, size) the functional map A → B, ``to_a`` B → A, between the coarse copies'
    spectra ``source`` and ``target``; ``registration``: A's copy ``frame`` (a
    :class:`Level` of :data:`REGISTRATION_VERTICES`) deformed onto B seeded by the map
    (:func:`register`; None when not asked for).
    :attr:`forward`, :attr:`backward` and :attr:`vertex_map` are on the meshes
    themselves."""

    coarse_forward: IndexArray
    coarse_backward: IndexArray
    cycle_error: FloatArray
    confidence: float
    to_b: FloatArray
    to_a: FloatArray
    source: Spectrum
    target: Spectrum
    level_a: Level
    level_b: Level
    registration: Registration | None = None
    frame: Level | None = None

    @cached_property
    def forward(self) -> IndexArray:
        """(V_A,): each A vertex's B vertex by the functional map B → A (``to_a``)."""
        return _forward(
            self.level_a, self.level_b, self.coarse_forward, self.to_a, self.source, self.target
        )

    @cached_property
    def backward(self) -> IndexArray:
        """(V_B,): each B vertex's A vertex by the functional map A → B (``to_b``)."""
        return _nearest_corner(*self._spectral_preimages())

    @cached_property
    def vertex_map(self) -> IndexArray:
        """(V_A,): each A vertex's B vertex, the registration's where there is one: the
        B vertex nearest the A vertex's point of the registered coarse A."""
        if self.registration is None:
            return self.forward
        from scipy.spatial import cKDTree

        assert self.frame is not None
        deformed = self.frame.lift(self.registration.positions)
        nearest: IndexArray = cKDTree(self.level_b.positions).query(deformed, workers=2)[1]
        return nearest

    def _spectral_preimages(self) -> tuple[IndexArray, FloatArray]:
        size = self.to_b.shape[0]
        carried = self.source.vectors[:, : self.to_b.shape[1]] @ self.to_b.T
        return _through_coarse(
            self.level_b, self.level_a, self.coarse_backward, carried,
            self.target.vectors[:, :size],
        )  # fmt: skip

    def preimages(self) -> tuple[IndexArray, FloatArray]:
        """Each B vertex's point on A's surface: (V_B, 3) A vertices of one of A's
        triangles and (V_B, 3) barycentric weights (a vertex-to-vertex map sends several
        B vertices to one A vertex and turns a quarter of B's triangles over on the
        sphere; these points turn 0.4 %). With the registration: the point of the
        registered coarse A nearest the B vertex, among the triangles around the
        registered vertex nearest it in the registration's features (position, normal,
        spectral guard), carried to A (:meth:`Level.to_full`). Without: of the coarse
        triangles around the coarse A vertex the map sends to the B vertex's coarse
        vertex, the point whose spectral embedding, carried to B by the functional map,
        is nearest the B vertex's own (interpolated), carried to A."""
        if self.registration is None:
            return self._spectral_preimages()
        from scipy.spatial import cKDTree

        registration, frame = self.registration, self.frame
        assert frame is not None
        nearest = cKDTree(registration.features_a).query(registration.features_b, workers=2)[1]
        corners, weights = nearest_point_around(
            registration.positions, frame.coarse_triangles, nearest, registration.features_b[:, :3]
        )
        return frame.to_full(corners, weights)


def _forward(
    level_a: Level,
    level_b: Level,
    coarse_forward: IndexArray,
    to_a: FloatArray,
    source: Spectrum,
    target: Spectrum,
    rows: IndexArray | None = None,
) -> IndexArray:
    """Each A vertex's (of ``rows``) B vertex by the functional map B → A ``to_a``."""
    carried = target.vectors[:, : to_a.shape[1]] @ to_a.T
    corners, weights = _through_coarse(
        level_a, level_b, coarse_forward, carried, source.vectors[:, : to_a.shape[0]], rows
    )
    return _nearest_corner(corners, weights)


def _nearest_corner(corners: IndexArray, weights: FloatArray) -> IndexArray:
    """(N,): the corner of each point (corners, weights) with the largest weight."""
    chosen: IndexArray = corners[np.arange(len(corners)), weights.argmax(1)]
    return chosen


def _through_coarse(
    source: Level,
    target: Level,
    coarse_map: IndexArray,
    target_points: FloatArray,
    source_values: FloatArray,
    rows: IndexArray | None = None,
) -> tuple[IndexArray, FloatArray]:
    """For each vertex of the ``source`` mesh (of ``rows``, all by default), the point of
    the ``target`` mesh a map between the coarse copies sends it to: its values
    (``source_values`` per coarse vertex, interpolated at its coarse point) are matched
    to the nearest point of the
    coarse ``target_points`` among the triangles around the coarse target vertex
    ``coarse_map`` sends its nearest coarse vertex to, then carried to the target
    mesh (:meth:`Level.to_full`)."""
    queries = source.lift(source_values, rows)
    start = coarse_map[source.nearest_coarse(rows)]
    # In the spectral dimensions numpy's own search (see nearest_point_around_numpy).
    corners, weights = nearest_point_around_numpy(
        target_points, target.coarse_triangles, start, queries
    )
    return target.to_full(corners, weights)


def _one_blas_thread() -> contextlib.AbstractContextManager[object]:
    """BLAS limited to one thread while the map is computed, where threadpoolctl is
    installed: its products are of small matrices, and OpenBLAS's threads spin while they
    wait, which on two shared cores made a 2000 × 130 QR take 4 s instead of 0.02 s and
    the whole map 91 s instead of 19 s (cheburashka)."""
    try:
        from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]
    except ImportError:
        return contextlib.nullcontext()
    limits: contextlib.AbstractContextManager[object] = threadpool_limits(1, user_api="blas")
    return limits


def pose_map(
    a: Mesh, b: Mesh, features: list[tuple[int, int]] | None = None, registered: bool = True
) -> PoseMap:
    """The functional maps between ``a`` and ``b`` both ways (module description), the
    vertex maps and their consistency, and (``registered``, and the confidence at least
    :data:`MINIMUM_CONFIDENCE`) A deformed onto B seeded by them; ``features`` (A vertex, B
    vertex) pairs given by the user add their distance functions' signatures as descriptors
    and keep their targets in the registration."""
    with _one_blas_thread():
        return _pose_map(a, b, features, registered)


def _pose_map(
    a: Mesh, b: Mesh, features: list[tuple[int, int]] | None, registered: bool
) -> PoseMap:
    level_a, level_b = level(a, SPECTRAL_VERTICES), level(b, SPECTRAL_VERTICES)
    source = surface_spectrum(level_a.coarse_positions, level_a.coarse_triangles, EIGENPAIRS)
    target = surface_spectrum(level_b.coarse_positions, level_b.coarse_triangles, EIGENPAIRS)
    descriptors_a, descriptors_b = wave_kernel_signature(source), wave_kernel_signature(target)
    coarse_features = [
        (int(level_a.collapsed[i]), int(level_b.collapsed[j])) for i, j in features or []
    ]
    samples_a = _samples(source.positions)
    samples_b = _samples(target.positions)
    maps = _functional_maps(
        source, target, descriptors_a, descriptors_b, samples_a, samples_b, early=True
    )
    cycle, confidence = _consistency(level_a.coarse_positions, *maps[2:])
    if coarse_features and confidence < LOW_CONFIDENCE:
        # The user's features join the descriptors only where the map without them is
        # doubtful: where it is good, its seed is kept and the features act in the
        # registration alone, so that true features cannot make the map worse.
        extra_a = _landmark_descriptors(source, [i for i, _ in coarse_features])
        extra_b = _landmark_descriptors(target, [j for _, j in coarse_features])
        guided = _functional_maps(
            source, target, np.hstack([descriptors_a, extra_a]),
            np.hstack([descriptors_b, extra_b]), samples_a, samples_b,
        )  # fmt: skip
        guided_cycle, guided_confidence = _consistency(level_a.coarse_positions, *guided[2:])
        if guided_confidence > confidence:
            maps, cycle, confidence = guided, guided_cycle, guided_confidence
    to_b, to_a, forward, backward = maps
    registration, frame = None, None
    # Below the minimum confidence the map is not used (the shapes are not poses of one
    # subject): its registration would cost a third of the map's time for nothing.
    if registered and confidence >= MINIMUM_CONFIDENCE:
        # A's copy of REGISTRATION_VERTICES registered onto B itself (B's vertices the
        # targets: a coarse B's were too far apart to turn the cheburashka head back),
        # seeded by the map at the A vertex each coarse vertex stands for; the guard: the
        # first spectral coordinates of each coarse A vertex carried to B, and B's own
        # (interpolated).
        frame = level(a, REGISTRATION_VERTICES)
        rows = frame.representatives()
        seed = _forward(level_a, level_b, forward, to_a, source, target, rows)
        size = REGISTRATION_SPECTRAL_SIZE
        guard_a = level_a.lift(source.vectors[:, : to_b.shape[1]] @ to_b[:size].T, rows)
        pinned = [(int(frame.collapsed[i]), j) for i, j in features or []]
        registration = register(
            frame.coarse_positions, frame.coarse_triangles, level_b.positions,
            level_b.triangles, seed, guard_a, level_b.lift(target.vectors[:, :size]), pinned,
        )  # fmt: skip
    return PoseMap(
        forward, backward, cycle, confidence, to_b, to_a, source, target, level_a, level_b,
        registration, frame,
    )  # fmt: skip


def _samples(positions: FloatArray) -> IndexArray:
    """ZoomOut's vertices: all, or :data:`ZOOMOUT_SAMPLES` farthest points."""
    if len(positions) <= ZOOMOUT_SAMPLES:
        return np.arange(len(positions))
    return farthest_point_sample(positions, ZOOMOUT_SAMPLES)


def _functional_maps(
    source: Spectrum,
    target: Spectrum,
    descriptors_a: FloatArray,
    descriptors_b: FloatArray,
    samples_a: IndexArray,
    samples_b: IndexArray,
    early: bool = False,
) -> tuple[FloatArray, FloatArray, IndexArray, IndexArray]:
    """The functional maps both ways, fitted and refined by ZoomOut, and their pointwise
    maps: (to_b, to_a, forward (V_A,) B vertices, backward (V_B,) A vertices). ``early``:
    the fitted maps themselves when their pointwise maps are not consistent even within
    :data:`EARLY_TOLERANCE` (:func:`_consistency` below :data:`MINIMUM_CONFIDENCE`, so
    below it within the usual tolerance too: the map is not used, and ZoomOut is not
    made)."""
    size = min(FIT_SIZE, source.vectors.shape[1], target.vectors.shape[1])
    terms_a, terms_b = (
        fit_terms(source, descriptors_a, size),
        fit_terms(target, descriptors_b, size),
    )
    fitted_to_b = fit_functional_map(
        source, target, descriptors_a, descriptors_b, size, terms=(terms_a, terms_b)
    )
    fitted_to_a = fit_functional_map(
        target, source, descriptors_b, descriptors_a, size, terms=(terms_b, terms_a)
    )
    if early:
        forward, backward = (
            pointwise(fitted_to_a, target, source),
            pointwise(fitted_to_b, source, target),
        )
        if (
            _consistency(source.positions, forward, backward, EARLY_TOLERANCE)[1]
            < MINIMUM_CONFIDENCE
        ):
            return fitted_to_b, fitted_to_a, forward, backward
    to_b = zoomout(fitted_to_b, source, target, samples_a, samples_b, ZOOMOUT_SIZE, ZOOMOUT_STEP)
    to_a = zoomout(fitted_to_a, target, source, samples_b, samples_a, ZOOMOUT_SIZE, ZOOMOUT_STEP)
    return to_b, to_a, pointwise(to_a, target, source), pointwise(to_b, source, target)


def _consistency(
    positions: FloatArray,
    forward: IndexArray,
    backward: IndexArray,
    tolerance: float = CONSISTENCY_TOLERANCE,
) -> tuple[FloatArray, float]:
    """How far each (copy's) A vertex (``positions``) lands from itself forward then
    backward, over A's bounding-box diagonal, and the share within ``tolerance``."""
    diagonal = float(np.linalg.norm(positions.max(axis=0) - positions.min(axis=0)))
    cycle = np.linalg.norm(positions[backward[forward]] - positions, axis=1) / diagonal
    return cycle, float(np.mean(cycle <= tolerance))


def _landmark_descriptors(
    spectrum: Spectrum, vertices: list[int], energies: int = 10
) -> FloatArray:
    """(V, len(vertices) · energies): each landmark's wave kernel at a few energies, the
    functions that tie a user's feature to its partner in the fit."""
    keep = spectrum.values > 1e-8 * spectrum.values.max()
    logs = np.log(spectrum.values[keep])
    sigma = 7.0 * (logs.max() - logs.min()) / energies
    levels = np.linspace(logs.min() + 2 * sigma, logs.max() - 2 * sigma, energies)
    weights = np.exp(-np.square(levels[:, None] - logs[None, :]) / (2 * sigma**2))
    basis = spectrum.vectors[:, keep]
    columns = [basis @ (weights[e] * basis[v]) for v in vertices for e in range(energies)]
    kernel = np.stack(columns, axis=1)
    norms = np.sqrt(spectrum.mass @ np.square(kernel))
    normalised: FloatArray = kernel / norms[None, :]
    return normalised


#: Below this confidence the map is not used: the shapes are not poses of one subject.
MINIMUM_CONFIDENCE = 0.2
#: Below this confidence the map is used with a warning (the truth cases: 0.91 and 1.00).
LOW_CONFIDENCE = 0.5
#: Fewer vertices than this on either mesh: too few eigenfunctions for a map.
MINIMUM_VERTICES = 200
#: More than this on either mesh: the eigen-solve would dominate (minutes and gigabytes
#: at 100 k vertices); such pairs keep the rigid alignment (or the user's features).
MAXIMUM_VERTICES = 30_000


def applies(a: Mesh, b: Mesh) -> bool:
    """Whether both meshes are large enough for a functional map, and small enough."""
    counts = (a.vertex_count, b.vertex_count)
    return min(counts) >= MINIMUM_VERTICES and max(counts) <= MAXIMUM_VERTICES
