"""The automatic correspondence of one subject in two poses (issue 22, part 1):
functional maps with the orientation-preserving term and ZoomOut. The truth cases:
vertex i of the rest pose (the SMPL man) truly maps to vertex i of the original pose
(the woman), which lies on the remeshed surface; errors are over B's bounding-box
diagonal."""

from __future__ import annotations

import platform
from pathlib import Path

import numpy as np
import pytest

import intrimorph as im
from intrimorph import functional_map
from intrimorph.nearest import (
    nearest_in_triangles,
    nearest_point_around,
    nearest_point_around_numpy,
)
from intrimorph.registration import REGISTRATION_SPECTRAL_SIZE, register

from conftest import TRUTH_CASES, data_file, truth_case, write_obj


def load_case(name: str) -> tuple[im.Mesh, im.Mesh, np.ndarray]:
    """A, the remeshed B and the true image of each A vertex."""
    a, b, truth = truth_case(name)
    return a, b, truth.positions


def map_error(images: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """Mean and 95th percentile of |image − truth| over the truth's bounding-box diagonal."""
    diagonal = float(np.linalg.norm(truth.max(axis=0) - truth.min(axis=0)))
    error = np.linalg.norm(images - truth, axis=1) / diagonal
    return float(error.mean()), float(np.percentile(error, 95))


@pytest.fixture(scope="module", params=sorted(TRUTH_CASES))
def mapped_case(request: pytest.FixtureRequest) -> tuple[str, im.Mesh, im.Mesh, np.ndarray, object]:
    a, b, truth = load_case(request.param)
    return request.param, a, b, truth, functional_map.pose_map(a, b)


def test_the_vertex_map_meets_the_error_targets_on_the_truth_cases(mapped_case: tuple) -> None:
    name, a, b, truth, mapped = mapped_case
    mean, p95 = map_error(b.positions[mapped.vertex_map], truth)
    assert mean <= 0.02, (name, mean)
    # Cheburashka's skinned pose is no isometry (12 % less area): the intrinsic map alone
    # slides the head (5.1 % p95); the registration onto B turns it back (3.4 %).
    assert p95 <= 0.05, (name, p95)
    # Both poses are of one subject: most vertices come back onto themselves.
    assert mapped.confidence >= 0.5, (name, mapped.confidence)


@pytest.fixture(scope="module")
def guided_case() -> tuple[im.Mesh, im.Mesh, np.ndarray, list[tuple[int, int]], object, object]:
    """Cheburashka with and without three true features (the B vertex nearest each
    truth); the engine's Möbius map takes these three."""
    a, b, truth = load_case("cheburashka")
    picks = (0, 1123, 5008)
    nearest = [int(np.argmin(np.linalg.norm(b.positions - truth[i], axis=1))) for i in picks]
    features = list(zip(picks, nearest, strict=True))
    automatic = im.correspond(a, b, automatic=True)
    with_features = im.correspond(a, b, features=features, automatic=True)
    return a, b, truth, features, automatic, with_features


def test_user_features_are_honoured_exactly(guided_case: tuple) -> None:
    a, b, truth, features, plain, guided = guided_case
    on_b = guided.positions("b")
    for i, j in features:
        # A's vertices come first in M: the feature's M vertex is B's vertex bitwise.
        assert np.array_equal(on_b[i], b.positions[j])
    assert plain.report["map_used"] and guided.report["map_used"]


def test_user_features_improve_the_map_through_the_common_mesh(guided_case: tuple) -> None:
    """True features keep the map without them (it is reliable: its seed is kept), are
    pinned in the registration and honoured exactly: the map through the common mesh gets
    no worse, in the mean and the p95 (measured: 1.07 % / 3.22 % without, 1.06 % / 3.07 %
    with three)."""
    a, b, truth, features, plain, guided = guided_case
    without, without_p95 = map_error(plain.positions("b")[: a.vertex_count], truth)
    with_features, with_p95 = map_error(guided.positions("b")[: a.vertex_count], truth)
    assert with_features <= without + 1e-4, (with_features, without)
    assert with_p95 <= without_p95 + 1e-4, (with_p95, without_p95)
    assert with_features <= 0.02, with_features


@pytest.mark.parametrize("name", sorted(TRUTH_CASES))
def test_the_automatic_map_through_the_common_mesh_meets_the_targets(name: str) -> None:
    """B's embedding is A's through the registered map, untangled: the common mesh keeps
    the map's quality (measured: SMPL 0.32 % mean / 0.96 % p95, cheburashka 1.07 % / 3.22 %)."""
    a, b, truth = load_case(name)
    common = im.correspond(a, b)  # the automatic map is the default
    assert common.report["map_used"], common.report.get("map_warning")
    mean, p95 = map_error(common.positions("b")[: a.vertex_count], truth)
    assert mean <= 0.02, (name, mean)
    assert p95 <= 0.05, (name, p95)


@pytest.fixture(scope="module")
def mirrored_pair() -> tuple[im.Mesh, im.Mesh, np.ndarray]:
    """Spot is mirror-symmetric in x. A: spot with its left side (x > 0) bulged, a chiral
    feature; B: A mirrored and its vertices relabelled, so its bulge is on the right.
    The mirror map is an exact isometry and matches bulge to bulge; an orientation-
    preserving map must keep A's left side (``left``) on B's left side (x > 0) instead."""
    spot = im.load(data_file("spot", "spot_triangulated.obj"))
    positions = spot.positions.copy()
    left = positions[:, 0] > 0.15
    positions[left, 0] *= 1.25
    a = spot.with_positions(positions)
    rng = np.random.default_rng(7)
    order = rng.permutation(a.vertex_count)  # B's vertex k is A's vertex order[k]
    relabel = np.empty_like(order)
    relabel[order] = np.arange(len(order))
    mirrored = positions[order] * np.array([-1.0, 1.0, 1.0])
    faces = relabel[a.face_vertices.reshape(-1, 3)][:, ::-1]  # mirrored: reverse the faces
    return a, im.Mesh.from_faces(mirrored, faces), left


def test_the_map_of_a_mirrored_copy_keeps_left_on_the_left(mirrored_pair: tuple) -> None:
    a, b, left = mirrored_pair
    mapped = functional_map.pose_map(a, b)
    # The mirror map would keep none (measured: 0.69 kept by the functional map made on
    # copies of 1500 vertices, 0.79 by the registration seeded by it; the bulge is no
    # isometry), and the registration must not turn it over.
    for vertex_map, least in ((mapped.forward, 0.6), (mapped.vertex_map, 0.75)):
        kept = float(np.mean(b.positions[vertex_map[left], 0] > 0))
        assert kept >= least, kept


def test_the_common_mesh_through_the_map_keeps_left_on_the_left(mirrored_pair: tuple) -> None:
    """Through the common mesh too: B's embedding is A's through the map (never its
    mirror), untangled into a bijection (the common mesh is validated)."""
    a, b, left = mirrored_pair
    common = im.correspond(a, b)  # the automatic map is the default
    assert common.report["map_used"] and common.report["rotation_from"] == "map"
    images = common.positions("b")[: a.vertex_count]
    kept = float(np.mean(images[left, 0] > 0))
    assert kept >= 0.75, kept


def test_the_spectrum_of_a_sphere_has_its_closed_form() -> None:
    """On the unit-area sphere the first nonzero eigenvalue is 2 / r² = 8π, three times."""
    trimesh = pytest.importorskip("trimesh")
    ball = trimesh.creation.icosphere(subdivisions=4)
    mesh = im.Mesh.from_faces(ball.vertices, ball.faces)
    spectrum = functional_map.spectrum(mesh, 10)
    assert spectrum.values[0] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(spectrum.values[1:4], 8 * np.pi, rtol=0.02)
    # Mass-orthonormal eigenvectors.
    gram = spectrum.vectors.T @ (spectrum.mass[:, None] * spectrum.vectors)
    np.testing.assert_allclose(gram, np.eye(len(gram)), atol=1e-8)


def test_dissimilar_shapes_get_a_warning_and_the_map_is_not_used() -> None:
    """spot against a ball is no pair of poses: the maps do not come back, the report
    says so with the measured confidence, and only the rigid alignment is used."""
    trimesh = pytest.importorskip("trimesh")
    spot = im.load(data_file("spot", "spot_triangulated.obj"))
    ball = trimesh.creation.icosphere(subdivisions=3)
    ball_mesh = im.Mesh.from_faces(ball.vertices, ball.faces)
    with pytest.warns(im.IntrimorphWarning, match="unreliable") as caught:
        common = im.correspond(spot, ball_mesh, automatic=True)
    report = common.report
    assert report["map_confidence"] < functional_map.MINIMUM_CONFIDENCE
    # Said to the API's callers too, in both the command line's and the API's words.
    assert report["map_warning"] in [str(warning.message) for warning in caught]
    assert "give matching vertices (--feature I:J, or features=" in report["map_warning"]
    assert not report["map_used"] and report["rotation_from"] != "map"


def test_small_meshes_keep_the_rigid_alignment() -> None:
    tetrahedron = im.Mesh.from_faces(
        [[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]],
        [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]],
    )
    octahedron = im.Mesh.from_faces(
        [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
        [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]],
    )
    report = im.correspond(tetrahedron, octahedron, automatic=True).report
    assert "map_confidence" not in report and "map_used" not in report


def explicit_nearest_in_triangles(
    points: np.ndarray, triangles: np.ndarray, queries: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The reference: the nearest of the plane's point (when inside) and the three edges'
    nearest points, each point made and measured explicitly (the former search)."""
    corner = [points[triangles[:, c]] for c in range(3)]
    first, second, offset = corner[1] - corner[0], corner[2] - corner[0], queries - corner[0]
    dot = lambda x, y: np.einsum("ij,ij->i", x, y)  # noqa: E731
    ff, fs, ss = dot(first, first), dot(first, second), dot(second, second)
    of, os_ = dot(offset, first), dot(offset, second)
    determinant = ff * ss - fs * fs
    u, v = (ss * of - fs * os_) / determinant, (ff * os_ - fs * of) / determinant
    options = [np.stack([1 - u - v, u, v], axis=1)]
    for x, y in ((0, 1), (1, 2), (2, 0)):
        direction = corner[y] - corner[x]
        along = np.clip(dot(queries - corner[x], direction) / dot(direction, direction), 0, 1)
        option = np.zeros((len(queries), 3))
        option[:, x], option[:, y] = 1 - along, along
        options.append(option)
    best, best_distance = np.zeros((len(queries), 3)), np.full(len(queries), np.inf)
    for option in options:
        point = sum(option[:, c, None] * corner[c] for c in range(3))
        distance = np.where(
            (option >= 0).all(axis=1), np.sum(np.square(point - queries), axis=1), np.inf
        )
        nearer = distance < best_distance
        best[nearer], best_distance[nearer] = option[nearer], distance[nearer]
    return best, best_distance


@pytest.mark.parametrize("dimension", [3, 12])
def test_the_nearest_point_in_triangles_is_the_explicit_searchs(dimension: int) -> None:
    """The preimages' search from six dot products per row gives the explicit search's
    points: the same weights and squared distances, inside and outside the triangles,
    in 3-D (the registration) and in spectral dimensions."""
    rng = np.random.default_rng(dimension)
    points = rng.standard_normal((300, dimension))
    triangles = rng.choice(300, size=(2000, 3))
    distinct = np.array([len(set(t)) == 3 for t in triangles.tolist()])
    triangles = triangles[distinct]
    # Queries near the triangles (inside, near edges and corners) and far from them.
    inside = rng.dirichlet([1.0, 1.0, 1.0], size=len(triangles))
    near = np.einsum("tk,tkd->td", inside, points[triangles])
    queries = (
        near + rng.standard_normal(near.shape) * rng.choice([0.01, 0.5, 3.0], len(near))[:, None]
    )
    weights, distance = nearest_in_triangles(points, triangles, queries)
    expected_weights, expected_distance = explicit_nearest_in_triangles(points, triangles, queries)
    assert (weights >= 0).all()
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(distance, expected_distance, rtol=1e-9, atol=1e-12)
    # Where the nearest point is unique the weights agree too (ties between two edges at
    # a corner give the same point).
    point = np.einsum("tk,tkd->td", weights, points[triangles])
    expected_point = np.einsum("tk,tkd->td", expected_weights, points[triangles])
    np.testing.assert_allclose(point, expected_point, rtol=0, atol=1e-7)


def test_the_nearest_point_searches_refuse_bad_arrays() -> None:
    """Bad shapes and indices are a ValueError naming what is wrong, never an engine
    error: rows of no coordinates, queries that do not match, a corner out of range."""
    triangles = np.array([[0, 1, 2]])
    points = np.eye(3)
    with pytest.raises(ValueError, match=r"points must have at least one coordinate"):
        nearest_point_around(np.zeros((3, 0)), triangles, np.array([0]), np.zeros((1, 0)))
    with pytest.raises(ValueError, match=r"one row per vertex \(1\)"):
        nearest_point_around(points, triangles, np.array([0]), np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"triangle 1's corner 7 is not one of the 3 points"):
        nearest_in_triangles(points, np.array([[0, 1, 2], [0, 1, 7]]), np.zeros((2, 3)))


def test_the_nearest_point_around_a_vertex_is_the_nearest_of_its_triangles() -> None:
    """The engine's search around a vertex gives, for each query, the point of the
    triangles around its vertex nearest it (each triangle searched on its own as the
    reference), whatever the arrays' memory order: a Fortran-ordered solve's result and a
    column slice read as rows, not as their memory."""
    spot = im.load(data_file("spot/spot_triangulated.obj"))
    triangles = spot.triangles
    rng = np.random.default_rng(5)
    points = np.asfortranarray(
        np.hstack([spot.positions, rng.standard_normal((len(spot.positions), 2))])
    )
    vertices = rng.choice(len(points), 500)
    queries = points[vertices] + 0.05 * rng.standard_normal((500, 5))
    corners, weights = nearest_point_around(points, triangles, vertices, queries[:, :])
    found = np.einsum("vk,vkd->vd", weights, points[corners])
    for k in range(0, 500, 25):
        around = triangles[(triangles == vertices[k]).any(axis=1)]
        candidate_weights, squared = nearest_in_triangles(
            np.ascontiguousarray(points), around, np.repeat(queries[None, k], len(around), axis=0)
        )
        best = int(np.argmin(squared))
        expected = candidate_weights[best] @ points[around[best]]
        np.testing.assert_allclose(found[k], expected, rtol=0, atol=1e-12)
        assert vertices[k] in corners[k]
    # Only the first three columns: a strided view, searched as its rows.
    sliced_corners, sliced_weights = nearest_point_around(
        points[:, :3], triangles, vertices, np.asfortranarray(queries[:, :3])
    )
    expected_corners, expected_weights = nearest_point_around(
        np.ascontiguousarray(points[:, :3]),
        triangles,
        vertices,
        np.ascontiguousarray(queries[:, :3]),
    )
    np.testing.assert_array_equal(sliced_corners, expected_corners)
    np.testing.assert_array_equal(sliced_weights, expected_weights)
    # In 3-D the engine's search is numpy's bit for bit on x86-64 (the automatic map's
    # points turn on their last bits): the same corners, ties included, and the same
    # weights. Elsewhere numpy's einsum may fuse its multiply-adds: equal to rounding.
    numpy_corners, numpy_weights = nearest_point_around_numpy(
        np.ascontiguousarray(points[:, :3]), triangles, vertices, queries[:, :3]
    )
    np.testing.assert_array_equal(sliced_corners, numpy_corners)
    if platform.machine().lower() in ("x86_64", "amd64"):
        np.testing.assert_array_equal(sliced_weights, numpy_weights)
    else:
        np.testing.assert_allclose(sliced_weights, numpy_weights, rtol=0, atol=1e-14)


@pytest.fixture(scope="module")
def turned_copy() -> tuple[im.Mesh, im.Mesh, np.ndarray, np.ndarray, object]:
    """A: spot; B: spot turned by a proper rotation and its vertices relabelled (B's
    vertex k is A's vertex ``order[k]``): the true map is known exactly."""
    spot = im.load(data_file("spot", "spot_triangulated.obj"))
    rng = np.random.default_rng(3)
    order = rng.permutation(spot.vertex_count)
    relabel = np.empty_like(order)
    relabel[order] = np.arange(len(order))
    angle = 0.7
    rotation = np.array(
        [[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]]
    )
    faces = relabel[spot.face_vertices.reshape(-1, 3)]
    b = im.Mesh.from_faces(spot.positions[order] @ rotation.T, faces)
    return spot, b, order, rotation, functional_map.pose_map(spot, b)


def test_the_registration_recovers_a_turned_relabelled_copy(turned_copy: tuple) -> None:
    """The true map of a turned copy is an isometry the registration can fit exactly:
    A's vertices find their own B vertex, and each B vertex's preimage is its own A
    point (to a small share of the diagonal)."""
    a, b, order, rotation, mapped = turned_copy
    relabel = np.empty_like(order)
    relabel[order] = np.arange(len(order))
    found = float(np.mean(mapped.vertex_map == relabel))
    assert found >= 0.95, found
    corners, weights = mapped.preimages()
    points = np.einsum("vk,vkd->vd", weights, a.positions[corners])
    lower, upper = a.bounding_box
    diagonal = float(np.linalg.norm(upper - lower))
    error = np.linalg.norm(points - a.positions[order], axis=1) / diagonal
    assert np.percentile(error, 95) <= 1e-3, np.percentile(error, 95)


def test_the_registration_keeps_the_features_targets(turned_copy: tuple) -> None:
    """A feature's A vertex keeps its B partner as its target and its nearest B vertex,
    even one the map disagrees with (a neighbour of the true partner)."""
    a, b, order, rotation, mapped = turned_copy
    relabel = np.empty_like(order)
    relabel[order] = np.arange(len(order))
    size = REGISTRATION_SPECTRAL_SIZE
    level_a, level_b = mapped.level_a, mapped.level_b
    # The guards at the meshes' own vertices (the map is made on simplified copies).
    guard_a = level_a.lift(mapped.source.vectors[:, : mapped.to_b.shape[1]] @ mapped.to_b[:size].T)
    guard_b = level_b.lift(mapped.target.vectors[:, :size])
    neighbour = int(b.face_vertices.reshape(-1, 3)[np.argmax(
        (b.face_vertices.reshape(-1, 3) == relabel[100]).any(axis=1))][0])  # fmt: skip
    if neighbour == relabel[100]:
        neighbour = int(b.face_vertices.reshape(-1, 3)[np.argmax(
            (b.face_vertices.reshape(-1, 3) == relabel[100]).any(axis=1))][1])  # fmt: skip
    features = [(100, neighbour), (2000, int(relabel[2000]))]
    registration = register(
        level_a.positions, level_a.triangles, level_b.positions, level_b.triangles,
        mapped.forward, guard_a, guard_b, features, iterations=5,
    )  # fmt: skip
    for i, j in features:
        assert registration.nearest[i] == j


def bumpy_ellipsoid_and_relabelled_copy() -> tuple[im.Mesh, im.Mesh]:
    """An asymmetric ellipsoid of 642 vertices and its copy with the vertices relabelled
    (B's vertex k is A's vertex ``order[k]``): small, but above ``applies``' floor."""
    trimesh = pytest.importorskip("trimesh")
    ball = trimesh.creation.icosphere(subdivisions=3)
    positions = ball.vertices * np.array([1.0, 0.6, 0.4])
    positions[:, 0] += 0.3 * np.maximum(positions[:, 1], 0) ** 2
    order = np.random.default_rng(2).permutation(len(positions))
    relabel = np.empty_like(order)
    relabel[order] = np.arange(len(order))
    a = im.Mesh.from_faces(positions, ball.faces)
    return a, im.Mesh.from_faces(positions[order], relabel[ball.faces])


def test_the_cli_can_turn_the_automatic_map_off(tmp_path: Path) -> None:
    """--automatic-map is the default and --no-automatic-map turns it off (the report
    line of the map appears only with it)."""
    import subprocess
    import sys

    a, b = bumpy_ellipsoid_and_relabelled_copy()
    paths = []
    for name, mesh in (("a", a), ("b", b)):
        faces = mesh.face_vertices.reshape(-1, 3).tolist()
        paths.append(str(write_obj(tmp_path / f"{name}.obj", mesh.positions, faces)))
    for flag, shown in (([], True), (["--no-automatic-map"], False)):
        result = subprocess.run(
            [sys.executable, "-m", "intrimorph.cli", "morph", *paths,
             "-o", str(tmp_path / f"out{len(flag)}"), "--frames", "2", *flag],
            capture_output=True, text=True, timeout=600,
        )  # fmt: skip
        assert result.returncode == 0, result.stderr
        assert ("automatic map: confidence" in result.stderr) == shown, result.stderr


def test_the_functional_maps_own_points_are_tried_when_the_registered_ones_fold(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Where the registered points cannot be untangled, the functional map's own points
    are tried before the rigid alignment (an asymmetric ellipsoid against its relabelled
    copy, the registered points scrambled on purpose): the map is still used and A's
    vertices land on themselves."""
    a, b = bumpy_ellipsoid_and_relabelled_copy()
    positions = a.positions
    assert im.correspond(a, b).report["map_preimages"] == "registered"
    original = functional_map.PoseMap.preimages

    def scrambled(self: functional_map.PoseMap) -> tuple[np.ndarray, np.ndarray]:
        corners, weights = original(self)
        if self.registration is not None:
            corners = corners[np.random.default_rng(0).permutation(len(corners))]
        return corners, weights

    monkeypatch.setattr(functional_map.PoseMap, "preimages", scrambled)
    common = im.correspond(a, b)
    report = common.report
    assert report["map_used"] and report["map_preimages"] == "spectral", report
    assert "map_warning" not in report
    landed = np.linalg.norm(common.positions("b")[: a.vertex_count] - positions, axis=1)
    lower, upper = a.bounding_box
    assert np.median(landed) <= 0.01 * np.linalg.norm(upper - lower)


def test_features_are_honoured_exactly_through_the_automatic_map() -> None:
    """Features on a small pair (an asymmetric ellipsoid against its relabelled copy): one
    true pair and one that disagrees with the map (a neighbour of the true partner). Both
    are honoured exactly through the common mesh (the feature's M vertex is B's vertex
    bitwise), the map is still used, and the other vertices stay on the map."""
    a, b = bumpy_ellipsoid_and_relabelled_copy()
    # B's vertex k sits at A's vertex order[k]: the true partner of A's vertex i is the
    # B vertex at the same position.
    partner = {
        i: int(np.argmin(np.linalg.norm(b.positions - a.positions[i], axis=1)))
        for i in range(a.vertex_count)
    }
    triangles_b = b.face_vertices.reshape(-1, 3)
    around = triangles_b[(triangles_b == partner[300]).any(axis=1)][0]
    neighbour = int(next(v for v in around if v != partner[300]))
    features = [(10, partner[10]), (300, neighbour)]
    common = im.correspond(a, b, features=features)
    assert common.report["map_used"], common.report.get("map_warning")
    on_b = common.positions("b")
    for i, j in features:
        assert np.array_equal(on_b[i], b.positions[j])
    landed = np.linalg.norm(on_b[: a.vertex_count] - a.positions, axis=1)
    lower, upper = a.bounding_box
    assert np.median(landed) <= 0.01 * np.linalg.norm(upper - lower)


def test_features_keep_the_map_of_a_good_pair() -> None:
    """Where the map without features is reliable, the features do not change the
    functional map (its seed is kept: true features cannot make it worse); they act in
    the registration, where they keep their targets."""
    a, b = bumpy_ellipsoid_and_relabelled_copy()
    partner = [
        int(np.argmin(np.linalg.norm(b.positions - a.positions[i], axis=1))) for i in (10, 200)
    ]
    plain = functional_map.pose_map(a, b)
    guided = functional_map.pose_map(a, b, [(10, partner[0]), (200, partner[1])])
    assert plain.confidence >= functional_map.LOW_CONFIDENCE
    np.testing.assert_array_equal(plain.to_b, guided.to_b)
    assert guided.registration is not None and guided.frame is not None
    for i, j in ((10, partner[0]), (200, partner[1])):
        assert guided.registration.nearest[guided.frame.collapsed[i]] == j


def test_the_common_mesh_on_an_embedding_made_beforehand_is_the_same() -> None:
    """The automatic map embeds A in a thread while it finds the preimages, then builds the
    common mesh on that embedding: bit for bit the common mesh the one-call binding makes,
    through the map (preimages given) and without it (B's own embedding aligned)."""
    from intrimorph import _core

    a, b = bumpy_ellipsoid_and_relabelled_copy()
    corners, weights = functional_map.pose_map(a, b).preimages()
    points = (np.ascontiguousarray(corners, dtype=np.int64), np.ascontiguousarray(weights))
    embedding, b_embedding = (
        _core.embed_for_map(a._core, 60, "A"),
        _core.embed_for_map(b._core, 60, "B"),
    )
    for preimages in (points, None):
        one_call = _core.correspond(a._core, b._core, 60, [], None, preimages)
        beforehand = _core.correspond_on_embedding(
            a._core, embedding, b._core, [], None, preimages, b_embedding
        )
        for k in (1, 2):  # the faces (CSR)
            np.testing.assert_array_equal(one_call[k], beforehand[k])
        assert one_call[3] == beforehand[3] and one_call[4] == beforehand[4]  # both maps
        for key in ("vertices", "crossings", "rotation", "rotation_from"):
            assert one_call[5][key] == beforehand[5][key]
