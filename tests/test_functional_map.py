"""The automatic correspondence of one subject in two poses (issue 22, part 1):
functional maps with the orientation-preserving term and ZoomOut. The truth cases:
vertex i of the rest pose (the SMPL man) truly maps to vertex i of the original pose
(the woman), which lies on the remeshed surface; errors are over B's bounding-box
diagonal."""

from __future__ import annotations

import os

import numpy as np
import pytest

import intrimorph as im
from intrimorph import functional_map

from conftest import data_file

#: The truth cases fit the map on 7 k-vertex pairs, 30-100 s each on two cores (10 minutes for
#: this file): they run with INTRIMORPH_SLOW_TESTS=1 (benchmarks/quality_common.py reports
#: the same map errors), the rest of the file always.
slow = pytest.mark.skipif(
    not os.environ.get("INTRIMORPH_SLOW_TESTS"),
    reason="the automatic map on the truth cases takes minutes: set INTRIMORPH_SLOW_TESTS=1",
)

TRUTH_CASES = {
    "cheburashka": (
        ("cheburashka-poses", "cheburashka.obj"),
        ("remeshed", "cheburashka-01_remeshed.obj"),
        ("cheburashka-poses", "cheburashka__cheburashka-01.obj"),
    ),
    "smpl": (
        ("smpl-man-woman", "human_man.obj"),
        ("remeshed", "human_woman_remeshed.obj"),
        ("smpl-man-woman", "human_woman.obj"),
    ),
}


def load_case(name: str) -> tuple[im.Mesh, im.Mesh, np.ndarray]:
    """A, the remeshed B and the true image of each A vertex."""
    a, b, truth = (im.load(data_file(*parts)) for parts in TRUTH_CASES[name])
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


@slow
def test_the_vertex_map_meets_the_error_targets_on_the_truth_cases(mapped_case: tuple) -> None:
    name, a, b, truth, mapped = mapped_case
    mean, p95 = map_error(b.positions[mapped.forward], truth)
    assert mean <= 0.02, (name, mean)
    # Cheburashka's skinned pose is no isometry (12 % less area): the intrinsic map
    # slides the head (measured 5.4 %); the 5 % needs 3-D information.
    assert p95 <= (0.05 if name == "smpl" else 0.06), (name, p95)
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


@slow
def test_user_features_are_honoured_exactly(guided_case: tuple) -> None:
    a, b, truth, features, plain, guided = guided_case
    on_b = guided.positions("b")
    for i, j in features:
        # A's vertices come first in M: the feature's M vertex is B's vertex bitwise.
        assert np.array_equal(on_b[i], b.positions[j])
    assert plain.report["map_used"] and guided.report["map_used"]


@slow
def test_user_features_improve_the_map_through_the_common_mesh(guided_case: tuple) -> None:
    """True features join the map's descriptors and are honoured exactly: the map
    through the common mesh gets no worse (measured: 1.51 % / 5.59 % → 1.50 % / 5.52 %)."""
    a, b, truth, features, plain, guided = guided_case
    without, _ = map_error(plain.positions("b")[: a.vertex_count], truth)
    with_features, _ = map_error(guided.positions("b")[: a.vertex_count], truth)
    assert with_features <= without + 1e-3, (with_features, without)
    assert with_features <= 0.02, with_features


@slow
@pytest.mark.parametrize("name", sorted(TRUTH_CASES))
def test_the_automatic_map_through_the_common_mesh_meets_the_targets(name: str) -> None:
    """B's embedding is A's through the map, untangled: the common mesh keeps the
    map's quality (measured: SMPL 0.58 % mean / 2.4 % p95, cheburashka 1.51 % / 5.6 %,
    where the map alone slides the head: 5.4 % p95)."""
    a, b, truth = load_case(name)
    common = im.correspond(a, b, automatic=True)
    assert common.report["map_used"], common.report.get("map_warning")
    mean, p95 = map_error(common.positions("b")[: a.vertex_count], truth)
    assert mean <= 0.02, (name, mean)
    assert p95 <= (0.05 if name == "smpl" else 0.06), (name, p95)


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
    kept = float(np.mean(b.positions[mapped.forward[left], 0] > 0))
    # The mirror map would keep none (measured: 0.81 kept; the bulge is no isometry).
    assert kept >= 0.75, kept


def test_the_common_mesh_through_the_map_keeps_left_on_the_left(mirrored_pair: tuple) -> None:
    """Through the common mesh too: B's embedding is A's through the map (never its
    mirror), untangled into a bijection (the common mesh is validated)."""
    a, b, left = mirrored_pair
    common = im.correspond(a, b, automatic=True)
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
    common = im.correspond(spot, im.Mesh.from_faces(ball.vertices, ball.faces), automatic=True)
    report = common.report
    assert report["map_confidence"] < functional_map.MINIMUM_CONFIDENCE
    assert "--feature" in report["map_warning"]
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
