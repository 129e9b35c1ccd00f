"""The Tutte start of the bijective spherical embedding, judged by the validity predicate
(every triangle positive by the exact orient3d, spherical areas summing to 4π): on every
public mesh, the built-in examples, random convex and star-shaped meshes and capsules."""

from __future__ import annotations

import numpy as np
import pytest

import intrimorph as im

from conftest import DATA, random_convex_mesh, random_star_mesh

OCTAHEDRON = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
# Counter-clockwise seen from outside: det[a, b, c] > 0.
OCTAHEDRON_TRIANGLES = np.array(
    [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
)


def test_the_predicate_pins_its_sign_convention_and_counts_the_degree() -> None:
    good = im.sphere_validity(OCTAHEDRON, OCTAHEDRON_TRIANGLES)
    assert good.bijective and good.inverted == 0 and good.degree == pytest.approx(1.0)
    assert good.min_area_ratio == pytest.approx(1.0) and good.max_area_ratio == pytest.approx(1.0)
    # Any positive scale of a point changes nothing: the predicate is scale invariant.
    scaled = OCTAHEDRON * np.array([[3.0], [0.5], [7.0], [1.0], [2.0], [0.1]])
    assert im.sphere_validity(scaled, OCTAHEDRON_TRIANGLES).bijective
    reversed_ = im.sphere_validity(OCTAHEDRON, OCTAHEDRON_TRIANGLES[:, ::-1])
    assert reversed_.inverted == 8 and reversed_.degree == pytest.approx(-1.0)
    # A point pulled through the sphere folds its triangles over.
    folded = OCTAHEDRON.copy()
    folded[4] = [0.1, 0.1, -0.5]
    verdict = im.sphere_validity(folded, OCTAHEDRON_TRIANGLES)
    assert not verdict.bijective and verdict.inverted >= 1 and verdict.first_inverted >= 0
    # Covering the sphere twice with positive triangles is caught by the degree.
    twice = np.vstack([OCTAHEDRON_TRIANGLES, OCTAHEDRON_TRIANGLES])
    double = im.sphere_validity(OCTAHEDRON, twice)
    assert double.inverted == 0 and not double.bijective and double.degree == pytest.approx(2.0)
    with pytest.raises(ValueError, match="not one of the 6 points"):
        im.sphere_validity(OCTAHEDRON, [[0, 1, 9]])


def assert_embeds(mesh: im.Mesh, improve: int = 0) -> im.SphereEmbedding:
    embedding = im.embed_on_sphere(mesh, improve=improve)
    verdict = embedding.validity()
    assert verdict.bijective, (mesh.name, verdict)
    assert len(embedding.points) == mesh.vertex_count + 1
    assert embedding.steiner == mesh.vertex_count
    triangles_of_faces = int((mesh.face_sizes - 2).sum())
    assert len(embedding.triangles) == triangles_of_faces + 2  # the start face stellated
    # A closed triangulated sphere: V − E + F = 2, every edge in two triangles.
    edges = np.sort(embedding.triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    assert (counts == 2).all()
    assert len(embedding.points) - len(unique) + len(embedding.triangles) == 2
    assert set(np.unique(embedding.source_face)) == set(range(mesh.face_count))
    assert np.isfinite(embedding.points).all()
    if improve:
        assert embedding.energy_after <= embedding.energy_before
        np.testing.assert_allclose(np.linalg.norm(embedding.points, axis=1), 1.0)
    return embedding


@pytest.mark.parametrize(
    "path",
    [
        "spot/spot_triangulated.obj",
        "spot/spot_quadrangulated.obj",
        "spot/spot_control_mesh.obj",
        "cheburashka-poses/cheburashka.obj",
        "cheburashka-poses/cheburashka__cheburashka-01.obj",
        "smpl-man-woman/human_man.obj",
        "smpl-man-woman/human_woman.obj",
    ],
)
def test_every_public_mesh_embeds_bijectively(path: str) -> None:
    if not (DATA / path).exists():
        pytest.skip(f"{path} not found under {DATA}")
    mesh = im.load(DATA / path)
    assert_embeds(mesh)
    assert_embeds(mesh, improve=60)  # every accepted step bijective, the energy lower


def test_the_improvement_spreads_spot_evenly() -> None:
    path = DATA / "spot" / "spot_triangulated.obj"
    if not path.exists():
        pytest.skip(f"{path} not found")
    verdict = im.embed_on_sphere(im.load(path)).validity()
    assert verdict.bijective
    assert verdict.min_area_ratio > 1e-3 and verdict.max_area_ratio < 10  # start: 1e-8, 1800


def test_built_in_examples_and_random_meshes_embed_bijectively() -> None:
    for name in im.EXAMPLES:
        example = im.load_example(name)
        for improve in (0, 60):
            assert_embeds(example.a, improve)
            assert_embeds(example.b, improve)
    rng = np.random.default_rng(3)
    for k in range(30):
        points, faces = (random_convex_mesh if k % 2 else random_star_mesh)(rng)
        mesh = im.Mesh.from_faces(points, faces)
        assert_embeds(mesh)
        assert_embeds(mesh, improve=60)


def capsule(ratio: int, around: int = 16) -> im.Mesh:
    """A capsule of radius 1 and cylinder length 2·ratio with edges of about equal length
    everywhere (rings along it as far apart as points around it): the long protrusion
    that crowds a Tutte start."""
    step = 2 * np.pi / around
    angles = np.arange(around) * step
    # Ring heights and radii: the bottom cap, the cylinder, the top cap.
    polar = np.arange(1, around // 4) * step
    heights = [*(-ratio - np.cos(polar)), *np.arange(-ratio, ratio + 1e-9, step)]
    radii = [*np.sin(polar), *np.ones(len(heights) - len(polar))]
    heights += [ratio + np.cos(p) for p in polar[::-1]]
    radii += list(np.sin(polar[::-1]))
    order = np.argsort(heights, kind="stable")
    rings = [np.column_stack([radii[i] * np.cos(angles), radii[i] * np.sin(angles),
                              np.full(around, heights[i])]) for i in order]  # fmt: skip
    count = len(rings) * around
    points = np.vstack(
        [*rings, [0, 0, min(heights) - 0.5 * step], [0, 0, max(heights) + 0.5 * step]]
    )
    faces = []
    for i in range(len(rings) - 1):
        for j in range(around):
            a, b = i * around + j, i * around + (j + 1) % around
            faces += [[a, b, b + around], [a, b + around, a + around]]
    top = (len(rings) - 1) * around
    for j in range(around):
        faces.append([count, (j + 1) % around, j])
        faces.append([count + 1, top + j, top + (j + 1) % around])
    return im.Mesh.from_faces(points, faces, name=f"capsule {ratio}")


@pytest.mark.parametrize("ratio", [2, 8, 32])
def test_capsules_embed_bijectively_up_to_length_32_radii(ratio: int) -> None:
    mesh = capsule(ratio)
    embedding = assert_embeds(mesh)
    # Valid, but crowded: the area spread is what the improvement step is for.
    assert embedding.validity().min_area_ratio < 1e-2
    assert_embeds(mesh, improve=60)


def test_a_start_too_crowded_for_floating_point_falls_back_to_coarse_to_fine() -> None:
    """At length/radius 64 the Tutte start loses its faces below f64 resolution: the
    predicate fails and that start is refused with the reason, never handed on invalid;
    the coarse-to-fine start (collapses to a tetrahedron, re-insertion inside each ring's
    kernel) embeds it, and the default takes it."""
    mesh = capsule(64)
    with pytest.raises(im.MethodNotApplicableError, match="too crowded"):
        im.embed_on_sphere(mesh, improve=0, start="tutte")
    for start in ("coarse-to-fine", "best"):
        embedding = im.embed_on_sphere(mesh, start=start)
        assert embedding.validity().bijective, start
    with pytest.raises(ValueError, match="unknown start"):
        im.embed_on_sphere(mesh, start="planar")


@pytest.mark.parametrize("start", ["tutte", "coarse-to-fine"])
def test_both_starts_embed_every_public_mesh(start: str) -> None:
    paths = sorted(DATA.glob("*/*.obj"))
    if not paths:
        pytest.skip(f"public test data not found at {DATA} (set INTRIMORPH_TEST_DATA)")
    for path in paths:
        mesh = im.load(path)
        embedding = im.embed_on_sphere(mesh, improve=10, start=start)
        assert embedding.validity().bijective, (start, path.name)


def test_the_start_face_goes_around_the_origin() -> None:
    example = im.load_example("figure")
    embedding = im.embed_on_sphere(example.a, improve=0)
    # The Steiner vertex is the south pole; every mesh vertex lies on z = 1.
    assert np.array_equal(embedding.points[embedding.steiner], [0.0, 0.0, -1.0])
    assert (embedding.points[:-1, 2] == 1.0).all()
    unit = embedding.unit_points()
    np.testing.assert_allclose(np.linalg.norm(unit, axis=1), 1.0)


def test_a_negative_improvement_count_is_refused() -> None:
    with pytest.raises(ValueError, match="improve must be 0 or more"):
        im.embed_on_sphere(im.load_example("cubes").a, improve=-1)


@pytest.mark.parametrize("automatic", [True, False])
@pytest.mark.parametrize("feature", [(-1, 0), (0, -1), (0, 10**6), (10**6, 0)])
def test_a_feature_naming_no_vertex_is_refused(automatic: bool, feature: tuple[int, int]) -> None:
    from intrimorph.errors import CorrespondenceError

    meshes = [
        im.Mesh.from_faces(*random_convex_mesh(np.random.default_rng(seed), count))
        for seed, count in ((3, 300), (4, 320))
    ]
    a, b = meshes
    with pytest.raises(CorrespondenceError, match="feature") as refused:
        im.correspond(a, b, features=[feature], automatic=automatic)
    assert refused.value.rule == "feature"


def test_an_embedding_is_used_only_with_its_own_mesh() -> None:
    from intrimorph import _core

    a, b = (
        im.Mesh.from_faces(*random_convex_mesh(np.random.default_rng(seed), count))
        for seed, count in ((5, 30), (6, 30))
    )
    of_a, of_b = _core.embed_for_map(a._core, 0, "A"), _core.embed_for_map(b._core, 0, "B")
    with pytest.raises(ValueError, match="given for A was made for another mesh"):
        _core.correspond_on_embedding(a._core, of_b, b._core, [], None, b_embedding=of_b)
    with pytest.raises(ValueError, match="given for B was made for another mesh"):
        _core.correspond_on_embedding(a._core, of_a, b._core, [], None, b_embedding=of_a)
    built = _core.correspond_on_embedding(a._core, of_a, b._core, [], None, b_embedding=of_b)
    assert len(built) == 6
