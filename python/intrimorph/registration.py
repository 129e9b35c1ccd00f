"""The registration of one mesh onto another, seeded by a vertex map (issue 22, part 1):
an as-rigid-as-possible non-rigid ICP, the automatic map's 3-D step
(:mod:`intrimorph.functional_map`). The functional map is intrinsic, and where a pose is no
isometry it slides coherently (the cheburashka head turned 25° off the truth); a
near-rigid part cannot keep that slide and fit the other surface at once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.sparse  # type: ignore[import-untyped]
import scipy.sparse.linalg  # type: ignore[import-untyped]

from .nearest import nearest_point_around

FloatArray = npt.NDArray[np.float64]
IndexArray = npt.NDArray[np.int64]

#: The registration of A onto B seeded by the map (:func:`register`), calibrated on the
#: truth cases: iterations; the data term's weight against the rigidity of A's rings
#: (0.1: stiffer parts turn as a whole and fit B, 1 kept the slide, 0.01 drifted); the
#: normals' and the spectral guard's weights in the nearest-point query, in diagonals
#: (the guard at 0.01 kept the cheburashka slide, at 0.001 let the SMPL woman's body
#: shape pull the man's vertices off the map: 2.7 % p95); the guard's spectral size;
#: the look-ahead (1 halved the iterations; 2 diverged).
REGISTRATION_ITERATIONS = 50
REGISTRATION_DATA_WEIGHT = 0.1
REGISTRATION_NORMAL_WEIGHT = 0.05
REGISTRATION_SPECTRAL_WEIGHT = 0.003
REGISTRATION_SPECTRAL_SIZE = 30
REGISTRATION_MOMENTUM = 1.0
#: The final steps onto B's surface (:func:`register`): the data term's weight, steps.
REGISTRATION_SNAP_WEIGHT = 10.0
REGISTRATION_SNAP_ITERATIONS = 3
#: A feature's target's weight, in times the others' (:func:`register`).
REGISTRATION_FEATURE_WEIGHT = 100.0


def vertex_normals(positions: FloatArray, triangles: IndexArray) -> FloatArray:
    """(V, 3) unit normals: the area-weighted sums of the faces' normals."""
    face_normals = np.cross(
        positions[triangles[:, 1]] - positions[triangles[:, 0]],
        positions[triangles[:, 2]] - positions[triangles[:, 0]],
    )
    summed = np.zeros_like(positions)
    for corner in range(3):
        summed += np.stack(
            [
                np.bincount(triangles[:, corner], face_normals[:, c], len(positions))
                for c in range(3)
            ],
            axis=1,
        )
    normals: FloatArray = summed / np.maximum(np.linalg.norm(summed, axis=1, keepdims=True), 1e-300)
    return normals


def _best_rotations(covariances: FloatArray) -> FloatArray:
    """(V, 3, 3): the rotations R maximising tr(R S) of each covariance S (Kabsch)."""
    u, _, vt = np.linalg.svd(covariances)
    rotations: FloatArray = np.transpose(vt, (0, 2, 1)) @ np.transpose(u, (0, 2, 1))
    reflected = np.linalg.det(rotations) < 0
    vt[reflected, 2, :] *= -1
    rotations[reflected] = np.transpose(vt[reflected], (0, 2, 1)) @ np.transpose(
        u[reflected], (0, 2, 1)
    )
    return rotations


@dataclass(frozen=True)
class Registration:
    """A deformed onto B (:func:`register`): ``positions`` (V_A, 3), ``nearest`` (V_A,)
    each deformed A vertex's nearest B vertex, the k-d tree query's ``features`` of the
    deformed A and of B (position, weighted normal, weighted spectral guard), and the
    weights of the normal and of the guard in them."""

    positions: FloatArray
    nearest: IndexArray
    features_a: FloatArray
    features_b: FloatArray
    normal_scale: float
    guard_scale: float


def register(
    rest: FloatArray,
    triangles_a: IndexArray,
    target_positions: FloatArray,
    triangles_b: IndexArray,
    seed: IndexArray,
    guard_a: FloatArray,
    guard_b: FloatArray,
    features: list[tuple[int, int]] | None = None,
    iterations: int | None = None,
) -> Registration:
    """A (``rest``, ``triangles_a``) deformed onto B's surface (``target_positions``,
    ``triangles_b``), seeded by the vertex map ``seed`` (V_A,): an
    as-rigid-as-possible non-rigid ICP. Each iteration fits A's edges, each vertex's
    ring turned by its best rotation (Sorkine and Alexa 2007, uniform weights), to the
    current targets (weight :data:`REGISTRATION_DATA_WEIGHT`), then re-finds each
    vertex's target: the B vertex nearest in position, normal and the functional map's
    spectral coordinates (``guard_a`` carried to B, ``guard_b`` B's own: the guard
    against jumping to a touching part), queried one step ahead (momentum: the targets
    creep over a slide one edge at a time otherwise). The intrinsic map slides where a
    pose is no isometry (the cheburashka head turned 25° off the truth); a near-rigid
    part cannot keep that slide and fit B's surface at once. ``features`` (A vertex,
    B vertex) keep their targets."""
    from scipy.spatial import cKDTree  # type: ignore[import-untyped]

    iterations = REGISTRATION_ITERATIONS if iterations is None else iterations
    lower, upper = target_positions.min(axis=0), target_positions.max(axis=0)
    diagonal = float(np.linalg.norm(upper - lower))
    edges = np.unique(np.sort(triangles_a[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    count = len(edges)
    rows = np.concatenate([np.arange(count), np.arange(count)])
    difference = scipy.sparse.csr_matrix(
        (np.concatenate([np.ones(count), -np.ones(count)]), (rows, edges.T.ravel())),
        shape=(count, len(rest)),
    )
    transposed = difference.T.tocsr()
    endpoints = abs(difference).T.tocsr()
    # Features' targets weigh REGISTRATION_FEATURE_WEIGHT times the others', so that a
    # feature holds against its ring's rigidity (three true cheburashka features, through
    # the common mesh: 0.89 % / 3.53 % at the common weight, 0.89 % / 3.37 % at 100; without
    # features 0.80 % / 2.78 %: they change the functional map, the registration's seed).
    pinned = np.array([i for i, _ in features or []], dtype=np.int64)
    partners = np.array([j for _, j in features or []], dtype=np.int64)
    data_weights = np.full(len(rest), REGISTRATION_DATA_WEIGHT)
    data_weights[pinned] *= REGISTRATION_FEATURE_WEIGHT
    system = difference.T @ difference + scipy.sparse.diags(data_weights)
    solve = scipy.sparse.linalg.splu(system.tocsc()).solve
    rest_edges = difference @ rest
    # The guard scaled so that the map's typical spectral mismatch weighs
    # REGISTRATION_SPECTRAL_WEIGHT of the diagonal.
    mismatch = float(np.sqrt(np.mean(np.sum(np.square(guard_b[seed] - guard_a), axis=1))))
    guard_scale = REGISTRATION_SPECTRAL_WEIGHT * diagonal / max(mismatch, 1e-300)
    normal_scale = REGISTRATION_NORMAL_WEIGHT * diagonal
    features_b = np.hstack(
        [
            target_positions,
            normal_scale * vertex_normals(target_positions, triangles_b),
            guard_scale * guard_b,
        ]
    )
    tree = cKDTree(features_b)
    nearest = seed.copy()
    nearest[pinned] = partners
    deformed = target_positions[nearest]
    previous = deformed
    guard = guard_scale * guard_a

    def turned_edges(positions: FloatArray) -> FloatArray:
        """Σ over each vertex's edges of the rest edge turned by its ends' rotations."""
        covariances = endpoints @ (
            rest_edges[:, :, None] * (difference @ positions)[:, None, :]
        ).reshape(count, 9)
        rotations = _best_rotations(covariances.reshape(-1, 3, 3))
        turned = 0.5 * np.einsum(
            "eab,eb->ea", rotations[edges[:, 0]] + rotations[edges[:, 1]], rest_edges
        )
        summed: FloatArray = transposed @ turned
        return summed

    for _ in range(iterations):
        right_side = turned_edges(deformed) + data_weights[:, None] * target_positions[nearest]
        deformed, previous = solve(right_side), deformed
        ahead = deformed + REGISTRATION_MOMENTUM * (deformed - previous)
        query = np.hstack([ahead, normal_scale * vertex_normals(ahead, triangles_a), guard])
        nearest = tree.query(query, workers=2)[1]
        nearest[pinned] = partners
    # Then onto B's surface: a few steps of a stiff data term towards each vertex's
    # nearest point of B's triangles (not vertices). The deformed A then lies on B
    # within a small fraction of an edge, and B's vertices' nearest points on it (the
    # preimages) do not collapse onto its edges where it ran below B in a concave part
    # (those collapsed B triangles could not be untangled on cheburashka).
    data_weights *= REGISTRATION_SNAP_WEIGHT / REGISTRATION_DATA_WEIGHT
    system = difference.T @ difference + scipy.sparse.diags(data_weights)
    solve = scipy.sparse.linalg.splu(system.tocsc()).solve
    for _ in range(REGISTRATION_SNAP_ITERATIONS):
        corners, weights = nearest_point_around(target_positions, triangles_b, nearest, deformed)
        on_b = np.einsum("vk,vkd->vd", weights, target_positions[corners])
        on_b[pinned] = target_positions[partners]
        deformed = solve(turned_edges(deformed) + data_weights[:, None] * on_b)
        query = np.hstack([deformed, normal_scale * vertex_normals(deformed, triangles_a), guard])
        nearest = tree.query(query, workers=2)[1]
        nearest[pinned] = partners
    features_a = np.hstack([deformed, normal_scale * vertex_normals(deformed, triangles_a), guard])
    return Registration(deformed, nearest, features_a, features_b, normal_scale, float(guard_scale))


__all__ = ["Registration", "register", "vertex_normals"]
