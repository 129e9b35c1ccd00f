"""The mesh model through the Python API: quantities against closed-form values."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import intrimorph as im

from conftest import (
    CUBE_FACES,
    CUBE_POSITIONS,
    OCTAHEDRON_FACES,
    OCTAHEDRON_POSITIONS,
    TETRAHEDRON_FACES,
    TETRAHEDRON_POSITIONS,
    random_rotation,
    random_star_mesh,
)


def test_cube_quantities() -> None:
    cube = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    assert (cube.vertex_count, cube.edge_count, cube.face_count) == (8, 12, 6)
    assert cube.genus == 0 and cube.euler_characteristic == 2
    assert cube.volume == pytest.approx(1.0, rel=1e-14)
    assert cube.surface_area == pytest.approx(6.0, rel=1e-14)
    np.testing.assert_allclose(cube.centroid, [0.5, 0.5, 0.5], rtol=1e-14)
    np.testing.assert_allclose(cube.face_areas, 1.0, rtol=1e-14)
    np.testing.assert_allclose(cube.edge_lengths, 1.0, rtol=1e-14)
    np.testing.assert_allclose(cube.dihedral_angles, np.pi / 2, rtol=1e-14)
    np.testing.assert_allclose(cube.interior_angles, np.pi / 2, rtol=1e-14)
    assert cube.face_size_histogram() == {4: 6}
    np.testing.assert_allclose(np.linalg.norm(cube.outface_normals, axis=1), 1.0)


def test_regular_tetrahedron_and_octahedron() -> None:
    tet = im.Mesh.from_faces(TETRAHEDRON_POSITIONS, TETRAHEDRON_FACES)
    edge = np.sqrt(8)
    assert tet.volume == pytest.approx(edge**3 / (6 * np.sqrt(2)), rel=1e-14)
    np.testing.assert_allclose(tet.face_areas, np.sqrt(3) / 4 * edge**2, rtol=1e-14)
    np.testing.assert_allclose(tet.dihedral_angles, np.pi - np.arccos(1 / 3), rtol=1e-14)
    np.testing.assert_allclose(tet.interior_angles, np.pi / 3, rtol=1e-14)
    octa = im.Mesh.from_faces(OCTAHEDRON_POSITIONS, OCTAHEDRON_FACES)
    assert octa.volume == pytest.approx(4 / 3, rel=1e-14)
    np.testing.assert_allclose(octa.dihedral_angles, np.pi - np.arccos(-1 / 3), rtol=1e-14)
    np.testing.assert_allclose(octa.edge_lengths, np.sqrt(2), rtol=1e-14)


def test_arrays_are_read_only_and_typed() -> None:
    cube = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    for name in (
        "positions",
        "face_normals",
        "edge_lengths",
        "dihedral_angles",
        "edges",
        "face_offsets",
        "face_vertices",
        "interior_angles",
        "outface_normals",
    ):
        array = getattr(cube, name)
        assert not array.flags.writeable, name
        with pytest.raises(ValueError):
            array[0] = 0
    assert cube.edges.dtype == np.int64 and cube.edges.shape == (12, 2)
    assert cube.face_normals.shape == (6, 3) and cube.face_normals.dtype == np.float64
    assert cube.interior_angles.shape == (24,)


def test_faces_as_lists_csr_and_arrays_agree() -> None:
    from_lists = im.Mesh.from_faces(TETRAHEDRON_POSITIONS, TETRAHEDRON_FACES)
    offsets = np.array([0, 3, 6, 9, 12])
    indices = np.array(TETRAHEDRON_FACES).reshape(-1)
    from_csr = im.Mesh.from_faces(TETRAHEDRON_POSITIONS, (offsets, indices))
    from_array = im.Mesh.from_faces(TETRAHEDRON_POSITIONS, np.array(TETRAHEDRON_FACES))
    assert from_lists.same_connectivity(from_csr) and from_lists.same_connectivity(from_array)
    assert from_lists.faces == TETRAHEDRON_FACES


def test_inward_orientation_is_flipped_with_a_warning() -> None:
    inward = [face[::-1] for face in CUBE_FACES]
    with pytest.warns(im.OrientationWarning, match="negative volume"):
        cube = im.Mesh.from_faces(CUBE_POSITIONS, inward, name="inside-out cube")
    assert cube.volume == pytest.approx(1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)


def test_quantities_are_invariant_under_rigid_motion(rng: np.random.Generator) -> None:
    for _ in range(20):
        points, faces = random_star_mesh(rng)
        mesh = im.Mesh.from_faces(points, faces)
        moved = im.Mesh.from_faces(points @ random_rotation(rng).T + rng.normal(size=3) * 10, faces)
        scale = np.abs(points).max()
        np.testing.assert_allclose(moved.edge_lengths, mesh.edge_lengths, atol=1e-12 * scale)
        np.testing.assert_allclose(moved.dihedral_angles, mesh.dihedral_angles, atol=1e-10)
        np.testing.assert_allclose(moved.interior_angles, mesh.interior_angles, atol=1e-10)
        assert moved.volume == pytest.approx(mesh.volume, rel=1e-10)
        assert (mesh.dihedral_angles < 0).any(), "star meshes must have reflex edges"


def test_dihedral_sign_follows_the_thesis_convention(rng: np.random.Generator) -> None:
    """N_a = R_T(l) N_b with T the edge tangent counter-clockwise in face b (Eq. 5.2)."""
    points, faces = random_star_mesh(rng)
    mesh = im.Mesh.from_faces(points, faces)
    offsets, ring = mesh.face_offsets, mesh.face_vertices
    normals = mesh.face_normals
    for e, (fb, fa) in enumerate(mesh.edge_faces):
        u, v = mesh.edges[e]
        face_b = list(ring[offsets[fb] : offsets[fb + 1]])
        i = face_b.index(u)
        tail, head = (u, v) if face_b[(i + 1) % len(face_b)] == v else (v, u)
        tangent = mesh.positions[head] - mesh.positions[tail]
        tangent /= np.linalg.norm(tangent)
        angle = mesh.dihedral_angles[e]
        nb = normals[fb]
        rotated = (
            nb * np.cos(angle)
            + np.cross(tangent, nb) * np.sin(angle)
            + tangent * (tangent @ nb) * (1 - np.cos(angle))
        )
        np.testing.assert_allclose(rotated, normals[fa], atol=1e-12)


def test_non_planarity_and_triangulation() -> None:
    lifted = CUBE_POSITIONS.copy()
    lifted[6, 2] = 1.2
    mesh = im.Mesh.from_faces(lifted, CUBE_FACES)
    assert mesh.nonplanar_faces().tolist() == [1]
    with pytest.warns(im.NonPlanarWarning, match="1 of 6 faces"):
        mesh.warn_nonplanar()
    split, source = mesh.triangulated(mesh.face_nonplanarity > 1e-4)
    assert split.face_count == 7 and source.tolist() == [0, 1, 1, 2, 3, 4, 5]
    assert split.volume == pytest.approx(mesh.volume, rel=1e-12)


@pytest.mark.parametrize(
    ("positions", "faces"),
    [(CUBE_POSITIONS, CUBE_FACES), (OCTAHEDRON_POSITIONS, OCTAHEDRON_FACES)],
)
def test_the_triangles_are_the_triangulated_meshs_faces(
    positions: np.ndarray, faces: list[list[int]]
) -> None:
    mesh = im.Mesh.from_faces(positions, faces)
    split = mesh.triangulated()[0]
    assert mesh.triangles.dtype == np.int64 and mesh.triangles.shape == (split.face_count, 3)
    assert np.array_equal(mesh.triangles, split.face_vertices.reshape(-1, 3))


def test_non_convex_polygon_triangulation_is_valid() -> None:
    """An L-prism: the caps are non-convex hexagons, ear-clipped without folding."""
    corners = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]
    points = np.array([[x, y, z] for z in (0.0, 1.0) for x, y in corners], dtype=float)
    faces = [list(range(5, -1, -1)), list(range(6, 12))]
    faces += [[i, (i + 1) % 6, (i + 1) % 6 + 6, i + 6] for i in range(6)]
    mesh = im.Mesh.from_faces(points, faces)
    assert mesh.volume == pytest.approx(3.0)
    assert (mesh.interior_angles > np.pi).sum() == 2
    split, _ = mesh.triangulated()
    assert split.face_count == 2 * 4 + 6 * 2
    assert split.volume == pytest.approx(3.0)
    assert (split.face_areas > 0.1).all(), "ear clipping must not create folded triangles"
