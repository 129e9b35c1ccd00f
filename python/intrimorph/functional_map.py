"""The automatic correspondence of one subject in two poses: functional maps on
Laplace–Beltrami eigenfunctions (issue 22, part 1).

A rigid rotation of two spherical embeddings cannot find the map between two poses, and
bilateral symmetry makes it a coin toss. Poses of one subject are nearly isometric, so
their Laplace–Beltrami eigenfunctions correspond up to a near-diagonal change of basis:
the functional map C. The steps, each of the field's standard form:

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
  exactly (conjugate gradients on its normal equations) rather than by L-BFGS;
* ZoomOut (Melzi et al. 2019): point-to-point map, the map's functional form one size
  up, repeated up to 130 eigenfunctions, the nearest neighbours searched on a
  farthest-point sample of each mesh until the last round;
* both directions are computed; a vertex whose forward then backward image comes back
  near itself is *consistent*: the share of consistent vertices is the map's
  ``confidence``, and consistent farthest-point samples are the landmarks handed to the
  spherical pipeline (:func:`intrimorph.correspond`) as features.

Why not a library for the whole of it: ``pyfmaps`` 1.3.1 implements these terms and was
measured on the shared truth cases (0.40 % mean / 1.00 % p95 of the diagonal on the SMPL
pair, 1.68 % / 6.17 % on cheburashka), but it pulls in scikit-learn, potpourri3d and tqdm
for what scipy already does here, its pipeline took 60–90 s per pair on two busy cores
(deep copies of both meshes, L-BFGS, nearest neighbours at full resolution in every
ZoomOut round), and its 1.3 API is still renaming things under deprecation warnings. The
formulas here are the same (its weights' normalisation included), on the two maintained
libraries that do the numerical work: ``robust-laplacian`` (the Laplacian) and scipy
(eigen-solve, conjugate gradients, k-d trees).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg  # type: ignore[import-untyped]
import scipy.sparse  # type: ignore[import-untyped]
import scipy.sparse.linalg  # type: ignore[import-untyped]

from .mesh import Mesh

FloatArray = npt.NDArray[np.float64]
IndexArray = npt.NDArray[np.int64]

#: Eigenpairs computed per mesh: ZoomOut's last size and a margin for the descriptors.
EIGENPAIRS = 140
#: Size of the functional map fitted from descriptors (then refined by ZoomOut).
FIT_SIZE = 30
#: ZoomOut's final size and step.
ZOOMOUT_SIZE = 130
#: The step trades the map's time for the common mesh's quality, measured on the truth
#: cases (map error through the common mesh, mean / p95 of the diagonal; the map alone
#: hardly changes): SMPL step 4 0.77 % / 3.6 %, step 6 0.98 % / 4.2 %, step 10 1.6 % / 7.0 %
#: (its vertex map is as good, 0.33 % / 0.82 %, but it inverts the same ~770 B triangles
#: in larger clusters, so more vertices are untangled away from the map); the map at step
#: 10 takes 12 s instead of 19 s (cheburashka, one BLAS thread, two loaded cores).
ZOOMOUT_STEP = 4
#: Vertices sampled per mesh for ZoomOut's nearest neighbours (all in the last round).
ZOOMOUT_SAMPLES = 2000
#: Wave kernel signature energies.
DESCRIPTORS = 100
#: Relative weights of the fit's terms (pyfmaps's defaults, the orientation term on).
WEIGHT_DESCRIPTORS = 0.1
WEIGHT_LAPLACIAN = 1e-3
WEIGHT_COMMUTATIVITY = 1.0
WEIGHT_ORIENTATION = 1.0
#: Query rows per block of the exhaustive nearest-neighbour search (memory: block ×
#: points × 8 bytes).
NEAREST_BLOCK = 1024
#: A vertex is consistent when its forward-then-backward image lands within this share
#: of A's bounding-box diagonal.
CONSISTENCY_TOLERANCE = 0.02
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
    import robust_laplacian  # type: ignore[import-untyped]

    triangle_mesh = mesh.triangulated()[0]
    triangles = np.ascontiguousarray(triangle_mesh.face_vertices.reshape(-1, 3), dtype=np.int64)
    scale = 1.0 / np.sqrt(triangle_mesh.surface_area)
    positions = np.ascontiguousarray(mesh.positions * scale)
    stiffness, mass_matrix = robust_laplacian.mesh_laplacian(positions, triangles)
    mass = np.asarray(mass_matrix.diagonal(), dtype=np.float64)
    count = max(2, min(count, mesh.vertex_count - 2))
    # Shift-invert just below zero: the Laplacian is singular (the constants).
    # A fixed start vector: ARPACK's default is random, and the common mesh through the
    # map is sensitive to the eigenbasis (SMPL 0.73 % to 1.14 % mean error between runs).
    start = np.random.default_rng(0).standard_normal(mesh.vertex_count)
    values, vectors = scipy.sparse.linalg.eigsh(
        stiffness.tocsc(), k=count, M=mass_matrix.tocsc(), sigma=-1e-2, which="LM", v0=start
    )
    order = np.argsort(values)
    return Spectrum(
        positions, triangles, mass, np.abs(values[order]), vectors[:, order], float(scale)
    )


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
    # (T, size, 3): the gradient of each basis function on each face, times the area.
    basis_gradients = sum(
        basis[triangles[:, k]][:, :, None] * directions[k][:, None, :] for k in range(3)
    )
    # ⟨n × ∇d, ∇g⟩ averaged onto each face's corners: the operator's (i, j) entry is
    # Σ_faces ⟨n × ∇d, ∇φ_j⟩ (φ_i summed over the corners) / 3, in the mass inner product
    # the vertex average's 1 / (vertex area) cancels.
    corner_sums = basis[triangles].sum(axis=1) / 3.0  # (T, size)
    operators = np.empty((descriptors.shape[1], size, size))
    for column in range(descriptors.shape[1]):
        values = descriptors[triangles, column]  # (T, 3)
        gradient = sum(values[:, k, None] * directions[k] for k in range(3)) / areas[:, None]
        rotated = np.cross(normal, gradient)  # (T, 3)
        face_values = np.matmul(basis_gradients, rotated[:, :, None])[:, :, 0] / areas[:, None]
        operators[column] = corner_sums.T @ (areas[:, None] * face_values)
    return operators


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


def fit_functional_map(
    source: Spectrum,
    target: Spectrum,
    source_descriptors: FloatArray,
    target_descriptors: FloatArray,
    size: int = FIT_SIZE,
    orientation: bool = True,
) -> FloatArray:
    """(size, size) C taking functions on ``source`` to functions on ``target``: the
    minimiser of the quadratic energy of the module's description."""
    size = min(size, source.vectors.shape[1], target.vectors.shape[1])
    a = source.project(source_descriptors, size)
    b = target.project(target_descriptors, size)
    multiply_a = multiplication_operators(source, source_descriptors, size)
    multiply_b = multiplication_operators(target, target_descriptors, size)
    mask = _resolvent_mask(source.values[:size], target.values[:size])
    operator_pairs = [(multiply_a, multiply_b, WEIGHT_COMMUTATIVITY, False)]
    if orientation:
        orient_a = orientation_operators(source, source_descriptors, size)
        orient_b = orientation_operators(target, target_descriptors, size)
        operator_pairs.append((orient_a, ORIENT_SIGN * orient_b, WEIGHT_ORIENTATION, True))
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

    def normal_operator(flat: FloatArray) -> FloatArray:
        c = flat.reshape(size, size)
        result = descriptor_weight * (c @ a) @ a.T + laplacian_weight * mask * c
        for ops_a, ops_b, weight in weighted:
            residual = c[None] @ ops_a - ops_b @ c[None]
            result = result + weight * (
                (residual @ ops_a.transpose(0, 2, 1)).sum(axis=0)
                - (ops_b.transpose(0, 2, 1) @ residual).sum(axis=0)
            )
        flat_result: FloatArray = result.ravel()
        return flat_result

    right_side = (descriptor_weight * b @ a.T).ravel()
    linear = scipy.sparse.linalg.LinearOperator((size * size, size * size), matvec=normal_operator)
    start = np.zeros((size, size))
    start[0, 0] = np.sign(source.vectors[0, 0] * target.vectors[0, 0])
    solution, _ = scipy.sparse.linalg.cg(
        linear, right_side, x0=start.ravel(), rtol=1e-10, maxiter=2000
    )
    fitted: FloatArray = solution.reshape(size, size)
    return fitted


def nearest_rows(queries: FloatArray, points: FloatArray) -> IndexArray:
    """(Q,) int64: for each row of ``queries`` the index of the nearest row of ``points``.
    Exhaustive, by matrix products in blocks: in a hundred dimensions a k-d tree
    visits nearly every point anyway, and measured four times slower."""
    squared = np.einsum("ij,ij->i", points, points)
    nearest = np.empty(len(queries), dtype=np.int64)
    for start in range(0, len(queries), NEAREST_BLOCK):
        block = queries[start : start + NEAREST_BLOCK]
        nearest[start : start + len(block)] = np.argmin(
            squared[None, :] - 2 * block @ points.T, axis=1
        )
    return nearest


def pointwise(
    c: FloatArray, source: Spectrum, target: Spectrum, rows: IndexArray | None = None
) -> IndexArray:
    """For each target vertex (of ``rows``, all by default), the source vertex C sends
    to it: the source vertex whose delta, carried by C (row of Φ_A Cᵀ), is nearest the
    target vertex's (row of Φ_B), as ZoomOut matches them."""
    k_target, k_source = c.shape
    queries = target.vectors[:, :k_target] if rows is None else target.vectors[rows, :k_target]
    return nearest_rows(queries, source.vectors[:, :k_source] @ c.T)


def farthest_point_sample(positions: FloatArray, count: int, first: int = 0) -> IndexArray:
    """``count`` vertex indices spread over ``positions`` (Euclidean farthest points)."""
    count = min(count, len(positions))
    chosen = np.empty(count, dtype=np.int64)
    chosen[0] = first
    distance = np.linalg.norm(positions - positions[first], axis=1)
    for k in range(1, count):
        chosen[k] = int(distance.argmax())
        distance = np.minimum(distance, np.linalg.norm(positions - positions[chosen[k]], axis=1))
    return chosen


def zoomout(
    c: FloatArray,
    source: Spectrum,
    target: Spectrum,
    size: int = ZOOMOUT_SIZE,
    step: int = ZOOMOUT_STEP,
    samples: int = ZOOMOUT_SAMPLES,
) -> FloatArray:
    """C (source → target) refined by ZoomOut up to ``size`` eigenfunctions (at most
    those computed), the nearest neighbours on ``samples`` target vertices."""
    size = min(size, source.vectors.shape[1], target.vectors.shape[1])
    rows = farthest_point_sample(target.positions, samples)
    # The least-squares fits of every round share one QR factorisation: the first
    # `grow` columns of Q R are Q's first `grow` columns times R's leading block
    # (one SVD-based lstsq per round took 0.9 s, most of ZoomOut's time).
    orthonormal, triangular = np.linalg.qr(target.vectors[rows, :size])
    current = c
    while current.shape[0] < size:
        grow = min(current.shape[0] + step, size)
        matched = pointwise(current, source, target, rows)
        current = scipy.linalg.solve_triangular(
            triangular[:grow, :grow], orthonormal[:, :grow].T @ source.vectors[matched, :grow]
        )
    return current


def _rowwise_dot(x: FloatArray, y: FloatArray) -> FloatArray:
    products: FloatArray = np.einsum("ij,ij->i", x, y)
    return products


def _nearest_in_triangles(
    embedding: FloatArray, triangles: IndexArray, queries: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """For each row k, the barycentric weights (3,) of the point of triangle
    ``triangles[k]`` (its corners' rows of ``embedding``) nearest ``queries[k]``, and the
    squared distance: the plane's nearest point if it lies inside, else the nearest of
    the three edges' nearest points."""
    corner = [embedding[triangles[:, c]] for c in range(3)]
    first, second, offset = corner[1] - corner[0], corner[2] - corner[0], queries - corner[0]
    ff, fs, ss = (
        _rowwise_dot(first, first),
        _rowwise_dot(first, second),
        _rowwise_dot(second, second),
    )
    of, os_ = _rowwise_dot(offset, first), _rowwise_dot(offset, second)
    determinant = np.maximum(ff * ss - fs * fs, 1e-300)
    u, v = (ss * of - fs * os_) / determinant, (ff * os_ - fs * of) / determinant
    options = [np.stack([1 - u - v, u, v], axis=1)]
    for x, y in ((0, 1), (1, 2), (2, 0)):
        direction = corner[y] - corner[x]
        length = np.maximum(_rowwise_dot(direction, direction), 1e-300)
        along = np.clip(_rowwise_dot(queries - corner[x], direction) / length, 0, 1)
        option = np.zeros((len(queries), 3))
        option[:, x], option[:, y] = 1 - along, along
        options.append(option)
    best = np.empty((len(queries), 3))
    best_distance = np.full(len(queries), np.inf)
    for option in options:
        point = sum(option[:, c, None] * corner[c] for c in range(3))
        distance = np.where(
            (option >= 0).all(axis=1), np.sum(np.square(point - queries), axis=1), np.inf
        )
        nearer = distance < best_distance
        best[nearer], best_distance[nearer] = option[nearer], distance[nearer]
    return best, best_distance


@dataclass(frozen=True)
class PoseMap:
    """Vertex maps both ways between two meshes: ``forward`` (V_A,) the B vertex of each
    A vertex, ``backward`` (V_B,) the A vertex of each B vertex; ``cycle_error`` (V_A,)
    how far each A vertex's forward-then-backward image lands from it, over A's
    bounding-box diagonal; ``confidence``: the share of A's vertices within
    :data:`CONSISTENCY_TOLERANCE`; ``to_b`` (size, size) the functional map A → B."""

    forward: IndexArray
    backward: IndexArray
    cycle_error: FloatArray
    confidence: float
    to_b: FloatArray
    source: Spectrum
    target: Spectrum

    def preimages(self) -> tuple[IndexArray, FloatArray]:
        """Each B vertex's point on A's surface: (V_B, 3) A vertices of one of A's
        triangles and (V_B, 3) barycentric weights. Of the triangles around the A
        vertex the map sends to the B vertex (``backward``), the point whose spectral
        embedding, carried to B by the functional map, is nearest the B vertex's own
        (a vertex-to-vertex map sends several B vertices to one A vertex and turns a
        quarter of B's triangles over on the sphere; these points turn 0.4 %)."""
        size = self.to_b.shape[0]
        carried = self.source.vectors[:, :size] @ self.to_b.T
        queries = self.target.vectors[:, :size]
        triangles = self.source.triangles
        # The triangles around each A vertex, as compressed rows.
        order = np.argsort(triangles.ravel(), kind="stable")
        counts = np.bincount(triangles.ravel(), minlength=len(carried))
        offsets = np.concatenate([[0], np.cumsum(counts)])
        per_vertex = counts[self.backward]
        owner = np.repeat(np.arange(len(queries)), per_vertex)
        within = np.arange(len(owner)) - np.repeat(np.cumsum(per_vertex) - per_vertex, per_vertex)
        candidates = triangles[order[offsets[self.backward][owner] + within] // 3]
        weights, distance = _nearest_in_triangles(carried, candidates, queries[owner])
        # The nearest candidate of each B vertex: owners are sorted, so the first of
        # each run after sorting by (owner, distance).
        ranked = np.lexsort((distance, owner))
        first = ranked[np.concatenate([[True], owner[ranked][1:] != owner[ranked][:-1]])]
        return candidates[first], weights[first]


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


def pose_map(a: Mesh, b: Mesh, features: list[tuple[int, int]] | None = None) -> PoseMap:
    """The functional maps between ``a`` and ``b`` both ways (module description), and
    the vertex maps and their consistency; ``features`` (A vertex, B vertex) pairs
    given by the user add their distance functions' signatures as descriptors."""
    with _one_blas_thread():
        return _pose_map(a, b, features)


def _pose_map(a: Mesh, b: Mesh, features: list[tuple[int, int]] | None) -> PoseMap:
    source, target = spectrum(a), spectrum(b)
    descriptors_a, descriptors_b = wave_kernel_signature(source), wave_kernel_signature(target)
    if features:
        extra_a = _landmark_descriptors(source, [i for i, _ in features])
        extra_b = _landmark_descriptors(target, [j for _, j in features])
        descriptors_a = np.hstack([descriptors_a, extra_a])
        descriptors_b = np.hstack([descriptors_b, extra_b])
    to_b = zoomout(fit_functional_map(source, target, descriptors_a, descriptors_b), source, target)
    to_a = zoomout(fit_functional_map(target, source, descriptors_b, descriptors_a), target, source)
    backward = pointwise(to_b, source, target)
    forward = pointwise(to_a, target, source)
    lower, upper = a.bounding_box
    diagonal = float(np.linalg.norm(upper - lower))
    cycle = np.linalg.norm(a.positions[backward[forward]] - a.positions, axis=1) / diagonal
    confidence = float(np.mean(cycle <= CONSISTENCY_TOLERANCE))
    return PoseMap(forward, backward, cycle, confidence, to_b, source, target)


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
#: Fewer vertices than this on either mesh: too few eigenfunctions for a map.
MINIMUM_VERTICES = 200
#: More than this on either mesh: the eigen-solve would dominate (minutes and gigabytes
#: at 100 k vertices); such pairs keep the rigid alignment (or the user's features).
MAXIMUM_VERTICES = 30_000


def applies(a: Mesh, b: Mesh) -> bool:
    """Whether both meshes are large enough for a functional map, and small enough."""
    counts = (a.vertex_count, b.vertex_count)
    return min(counts) >= MINIMUM_VERTICES and max(counts) <= MAXIMUM_VERTICES
