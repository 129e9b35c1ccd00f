"""The exact correspondence search (thesis ch. 7): relabelled copies are found with no
work, symmetric solids have as many matches as rotations, mirror images never match,
the metrics are rigid-motion invariant, and the found correspondence morphs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_criteria import diagonal, icosahedron, prism, relabelled

import intrimorph as im
from intrimorph.report import rigid_alignment_error

from conftest import (
    CUBE_FACES,
    CUBE_POSITIONS,
    OCTAHEDRON_FACES,
    OCTAHEDRON_POSITIONS,
    random_convex_mesh,
    random_rotation,
    random_star_mesh,
)


def relabelled_copy(mesh: im.Mesh, rng: np.random.Generator) -> tuple[im.Mesh, np.ndarray]:
    """A relabelled, rotated, translated copy and where each vertex of ``mesh`` went."""
    vertex_order = rng.permutation(mesh.vertex_count)
    copy = relabelled(mesh, vertex_order, rng.permutation(mesh.face_count))
    copy = copy.with_positions(copy.positions @ random_rotation(rng).T + rng.normal(size=3) * 5)
    inverse = np.empty_like(vertex_order)
    inverse[vertex_order] = np.arange(len(vertex_order))
    return copy, inverse


@pytest.mark.parametrize("metric", ["egi", "edi"])
def test_a_relabelled_moved_copy_is_found_with_no_work(metric: str) -> None:
    rng = np.random.default_rng(31)
    makers = [random_convex_mesh, random_star_mesh, prism]
    for k in range(24):
        points, faces = makers[k % 3](rng)
        a = im.Mesh.from_faces(points, faces)
        b, expected = relabelled_copy(a, rng)
        found = im.match(a, b, metric=metric)
        assert found.work <= 1e-9 * diagonal(points) * a.face_count, (k, found.work)
        if k % 3 != 2:  # random meshes have no symmetry: the relabelling is the only match
            np.testing.assert_array_equal(found.vertex_map, expected)
        error = rigid_alignment_error(b.positions[found.vertex_map], a.positions)
        assert error <= 1e-9 * diagonal(points)


def regular_prism(n: int) -> im.Mesh:
    angles = 2 * np.pi * np.arange(n) / n
    ring = np.c_[np.cos(angles), np.sin(angles)]
    points = np.array([[x, y, z] for z in (0.0, 1.0) for x, y in ring])
    faces = [list(range(n - 1, -1, -1)), list(range(n, 2 * n))]
    faces += [[i, (i + 1) % n, (i + 1) % n + n, i + n] for i in range(n)]
    return im.Mesh.from_faces(points, faces)


@pytest.mark.parametrize(
    ("name", "expected"),
    [("cube", 24), ("octahedron", 24), ("icosahedron", 60), ("prism5", 10), ("prism8", 16)],
)
def test_symmetric_solids_match_once_per_rotation(name: str, expected: int) -> None:
    if name == "cube":
        solid = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    elif name == "octahedron":
        solid = im.Mesh.from_faces(OCTAHEDRON_POSITIONS, OCTAHEDRON_FACES)
    elif name == "icosahedron":
        solid = im.Mesh.from_faces(*icosahedron())
    else:
        solid = regular_prism(int(name.removeprefix("prism")))
    found = im.match(solid, solid, k=100)
    assert found.isomorphisms == expected
    zero = [m for m, w in zip(found.vertex_maps, found.works, strict=True) if w < 1e-9]
    assert len(zero) == expected
    for vertex_map in zero:
        moved = solid.positions[vertex_map]
        # A proper rotation of the solid onto itself (Kabsch with det = +1, exact).
        assert rigid_alignment_error(moved, solid.positions) < 1e-9
        centred = moved - moved.mean(axis=0)
        rotation, *_ = np.linalg.lstsq(solid.positions - solid.positions.mean(axis=0), centred)
        assert np.linalg.det(rotation) > 0


def test_a_chiral_shape_never_matches_its_mirror_image() -> None:
    rng = np.random.default_rng(2)
    for _ in range(5):
        points, faces = random_convex_mesh(rng, count=12)
        a = im.Mesh.from_faces(points, faces)
        mirror = im.Mesh.from_faces(points * [-1, 1, 1], [f[::-1] for f in faces])
        found = im.match(a, mirror, k=1000)
        assert min(found.works) > 1e-3, min(found.works)
        assert im.match(a, a).work < 1e-12


@pytest.mark.parametrize("metric", ["egi", "edi"])
def test_the_work_is_invariant_under_rigid_motions(metric: str) -> None:
    """Properties 7.1/7.2 (EGI) and 7.4/7.5 (EDI); 7.3/7.6: zero only for congruent shapes."""
    rng = np.random.default_rng(8)
    for _ in range(8):
        points, faces = random_star_mesh(rng)
        a = im.Mesh.from_faces(points, faces)
        b = a.with_positions(points * rng.uniform(0.8, 1.2, 3))
        reference = im.match(a, b, metric=metric).work
        assert reference > 1e-6  # not congruent
        moved_a = a.with_positions(points @ random_rotation(rng).T + rng.normal(size=3))
        moved_b = b.with_positions(b.positions @ random_rotation(rng).T - rng.normal(size=3))
        assert abs(im.match(moved_a, moved_b, metric=metric).work - reference) <= 1e-9 * reference
        turned = a.with_positions(points @ random_rotation(rng).T)
        assert im.match(a, turned, metric=metric).work <= 1e-9


def test_inputs_of_different_topology_are_refused() -> None:
    cube = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    octahedron = im.Mesh.from_faces(OCTAHEDRON_POSITIONS, OCTAHEDRON_FACES)
    with pytest.raises(im.CorrespondenceError, match="not topologically equivalent") as error:
        im.match(cube, octahedron)
    assert error.value.rule == "not_equivalent"
    assert "general correspondence" in str(error.value)


def test_morph_with_a_searched_correspondence_equals_the_true_one(tmp_path: Path) -> None:
    from conftest import data_file

    a = im.load(data_file("cheburashka-poses", "cheburashka.obj"))
    b = im.load(data_file("cheburashka-poses", "cheburashka__cheburashka-01.obj"))
    rng = np.random.default_rng(4)
    b_relabelled, _ = relabelled_copy(b, rng)
    paths = {name: tmp_path / f"{name}.obj" for name in ("a", "b", "b2")}
    for name, mesh in (("a", a), ("b", b), ("b2", b_relabelled)):
        im.save(mesh, paths[name])
    run = [sys.executable, "-m", "intrimorph.cli"]
    common = ["--frames", "3", "-q"]
    true = subprocess.run(
        [*run, "morph", str(paths["a"]), str(paths["b"]), "-o", str(tmp_path / "t"), *common],
        capture_output=True, text=True,
    )  # fmt: skip
    assert true.returncode == 0, true.stderr
    searched = subprocess.run(
        [*run, "morph", str(paths["a"]), str(paths["b2"]), "--correspondence", "search",
         "-o", str(tmp_path / "s"), *common],
        capture_output=True, text=True,
    )  # fmt: skip
    assert searched.returncode == 0, searched.stderr
    middle_true = im.load(tmp_path / "t" / "frame_0001.obj").positions
    middle_searched = im.load(tmp_path / "s" / "frame_0001.obj").positions
    # The relabelled B was also moved rigidly: the in-betweens agree up to a rigid motion.
    assert rigid_alignment_error(middle_searched, middle_true) <= 1e-9 * diagonal(a.positions)
    matched = subprocess.run(
        [*run, "match", str(paths["a"]), str(paths["b2"]), "-o", str(tmp_path / "c.json")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert matched.returncode == 0 and "1 orientation-preserving isomorphism" in matched.stdout
    via_file = subprocess.run(
        [*run, "morph", str(paths["a"]), str(paths["b2"]), "--correspondence",
         str(tmp_path / "c.json"), "-o", str(tmp_path / "f"), *common],
        capture_output=True, text=True,
    )  # fmt: skip
    assert via_file.returncode == 0, via_file.stderr
    middle_file = im.load(tmp_path / "f" / "frame_0001.obj").positions
    np.testing.assert_allclose(middle_file, middle_searched, atol=1e-9 * diagonal(a.positions))


def test_cli_match_refuses_different_topology_with_exit_2(tmp_path: Path) -> None:
    cube, octahedron = tmp_path / "cube.obj", tmp_path / "octahedron.obj"
    im.save(im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES), cube)
    im.save(im.Mesh.from_faces(OCTAHEDRON_POSITIONS, OCTAHEDRON_FACES), octahedron)
    result = subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", "match", str(cube), str(octahedron),
         "-o", str(tmp_path / "corr.json")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 2
    assert "not topologically equivalent" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "corr.json").exists()
