"""The engine's count of self-intersecting face pairs touching given faces
(`Mesh.self_intersections(touching=...)`, which the resampled domain's fill and relaxation
count with where only some vertices moved): the whole count's pairs that have one of the
faces, on random meshes (triangles and non-planar quads) and on a known fold."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import intrimorph as im

from conftest import folded_sphere


def restricted(pairs: np.ndarray, faces: np.ndarray) -> np.ndarray:
    chosen = np.zeros(int(pairs.max(initial=0)) + 1 + int(faces.max(initial=0)) + 1, dtype=bool)
    chosen[faces] = True
    kept: np.ndarray = pairs[chosen[pairs].any(axis=1)]
    return kept


def noisy_sphere(seed: int) -> im.Mesh:
    """An icosphere with every vertex moved at random by up to a third of the radius: its
    fans cross each other in many places."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.default_rng(seed)
    positions = sphere.vertices + rng.uniform(-0.33, 0.33, size=sphere.vertices.shape)
    return im.Mesh.from_faces(positions, sphere.faces, name=f"noisy sphere {seed}")


def noisy_globe(seed: int, around: int = 16, rings: int = 8) -> im.Mesh:
    """A sphere of quads between parallels and meridians (triangles at the poles), its
    vertices moved at random: non-planar quads, split into triangles by the count as by
    the morph, crossing each other."""
    rng = np.random.default_rng(seed)
    theta = 2 * np.pi * np.arange(around) / around
    phi = np.pi * np.arange(1, rings) / rings
    ring_points = np.stack(
        [
            np.outer(np.sin(phi), np.cos(theta)).ravel(),
            np.outer(np.sin(phi), np.sin(theta)).ravel(),
            np.repeat(np.cos(phi), around),
        ],
        axis=1,
    )
    positions = np.vstack([[0.0, 0.0, 1.0], ring_points, [0.0, 0.0, -1.0]])
    positions += rng.uniform(-0.3, 0.3, size=positions.shape)
    south = len(positions) - 1

    def index(ring: int, step: int) -> int:
        return 1 + ring * around + step % around

    faces = [[0, index(0, k), index(0, k + 1)] for k in range(around)]
    faces += [
        [index(r, k), index(r + 1, k), index(r + 1, k + 1), index(r, k + 1)]
        for r in range(rings - 2)
        for k in range(around)
    ]
    faces += [[index(rings - 2, k + 1), index(rings - 2, k), south] for k in range(around)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", im.NonPlanarWarning)
        return im.Mesh.from_faces(positions, faces, name=f"noisy globe {seed}")


@pytest.mark.parametrize("make", [noisy_sphere, noisy_globe])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_touching_pairs_are_the_whole_counts_restricted(make: object, seed: int) -> None:
    mesh = make(seed)  # type: ignore[operator]
    whole = mesh.self_intersections()
    assert len(whole) > 10
    rng = np.random.default_rng(seed)
    for share in (0.02, 0.2, 0.7):
        faces = rng.choice(mesh.face_count, size=max(1, int(share * mesh.face_count)))
        touching = mesh.self_intersections(touching=faces)
        assert touching.dtype == np.int64 and touching.shape[1] == 2
        np.testing.assert_array_equal(touching, restricted(whole, faces))
    everything = mesh.self_intersections(touching=np.arange(mesh.face_count))
    np.testing.assert_array_equal(everything, whole)
    assert mesh.self_intersections(touching=np.zeros(0, dtype=np.int64)).shape == (0, 2)


def test_a_known_fold_is_found_from_its_fan_and_not_from_afar() -> None:
    """An icosphere whose vertex 0 sits on a vertex two rings away: its fan folds through
    its neighbours. The pairs touching the fan are all the crossing pairs; the faces on the
    other side of the sphere touch none."""
    mesh, positions, _, _ = folded_sphere()
    triangles = mesh.face_vertices.reshape(-1, 3)
    folded = mesh.with_positions(positions)
    whole = folded.self_intersections()
    assert len(whole) > 0 and len(mesh.self_intersections()) == 0
    fan = np.flatnonzero((triangles == 0).any(axis=1))
    np.testing.assert_array_equal(folded.self_intersections(touching=fan), whole)
    far = np.flatnonzero(mesh.positions[triangles].mean(axis=1) @ mesh.positions[0] < 0)
    assert folded.self_intersections(touching=far).shape == (0, 2)


def test_a_face_outside_the_mesh_is_refused() -> None:
    mesh = noisy_sphere(1)
    with pytest.raises(ValueError, match=f"face {mesh.face_count} is not one of"):
        mesh.self_intersections(touching=[0, mesh.face_count])


def test_a_mask_of_faces_is_taken_as_its_indices_and_other_kinds_are_refused() -> None:
    mesh = noisy_sphere(2)
    mask = np.zeros(mesh.face_count, dtype=bool)
    mask[::3] = True
    np.testing.assert_array_equal(
        mesh.self_intersections(touching=mask),
        mesh.self_intersections(touching=np.flatnonzero(mask)),
    )
    np.testing.assert_array_equal(
        mesh.self_intersections(touching=np.ones(mesh.face_count, dtype=bool)),
        mesh.self_intersections(),
    )
    with pytest.raises(TypeError, match="face indices"):
        mesh.self_intersections(touching=np.array([0.0, 1.5]))
