"""Meshes of different connectivity: the common mesh M built from both spherical
embeddings and their exact overlay (docs/different-connectivity.md §4). M(0) must be A
and M(1) must be B exactly, every interpolator must run on M, and the CLI must build M
by itself when the connectivity differs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import intrimorph as im

from conftest import data_file, random_convex_mesh, random_star_mesh, write_obj


def spot(name: str) -> Path:
    """One of spot's public meshes, or a skip with the reason when the data is absent."""
    return data_file("spot", name)


def assert_exact_ends(a: im.Mesh, b: im.Mesh, common: im.CommonMesh) -> None:
    """M_A is A and M_B is B: original vertices bitwise, equal volume and area, every M
    vertex on the surface it maps to, every M triangle inside one face."""
    pa, pb = common.positions("a"), common.positions("b")
    faces = common.faces
    ma, mb = im.Mesh.from_faces(pa, faces), im.Mesh.from_faces(pb, faces)
    to_a, to_b = common.correspondence.to_a, common.correspondence.to_b
    for points, mesh, side in ((pa, a, to_a), (pb, b, to_b)):
        vertices = [(k, p[1]) for k, p in enumerate(side) if p[0] == "vertex"]
        assert len({v for _, v in vertices}) == mesh.vertex_count  # onto
        rows = np.array([k for k, _ in vertices])
        targets = np.array([v for _, v in vertices])
        assert np.array_equal(points[rows], mesh.positions[targets])  # bitwise
    # A non-planar polygon stands for the triangles the engine splits it into.
    for m, mesh in ((ma, a), (mb, b)):
        surface = mesh.triangulated()[0]
        assert m.volume == pytest.approx(surface.volume, rel=1e-9)
        assert m.surface_area == pytest.approx(surface.surface_area, rel=1e-9)
    # A's vertices come first, unchanged, in A's order.
    assert np.array_equal(pa[: a.vertex_count], a.positions)


def pair_of_random_meshes(rng: np.random.Generator, kind: str) -> tuple[im.Mesh, im.Mesh]:
    make = random_convex_mesh if kind == "convex" else random_star_mesh
    a = im.Mesh.from_faces(*make(rng, int(rng.integers(20, 80))), name="A")
    b = im.Mesh.from_faces(*make(rng, int(rng.integers(20, 80))), name="B")
    return a, b


@pytest.mark.parametrize("seed", range(12))
def test_random_pairs_give_an_exact_common_mesh(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = pair_of_random_meshes(rng, "convex" if seed % 2 else "star")
    common = im.correspond(a, b)
    assert_exact_ends(a, b, common)
    report = common.report
    assert report["vertices"] == len(common.positions("a"))
    assert report["faces"] == len(common.faces)
    assert common.faces.shape == (report["faces"], 3) and common.faces.dtype == np.int64
    # Euler: M is a closed genus-zero triangle mesh.
    mesh = im.Mesh.from_faces(common.positions("a"), common.faces)
    assert mesh.vertex_count - len(mesh.edges) + mesh.face_count == 2
    # Every crossing adds one vertex: V_M = V_A + V_B + crossings (+ Steiner points).
    assert report["vertices"] == a.vertex_count + b.vertex_count + report["crossings"] + 2


def test_spot_polygons_against_its_triangles_morph_with_every_method() -> None:
    control = im.load(spot("spot_control_mesh.obj"))
    triangles = im.load(spot("spot_triangulated.obj"))
    common = im.correspond(control, triangles)
    assert_exact_ends(control, triangles, common)
    for method in ("linear", "intrinsic", "two-phase-frames"):
        plan = im.Morph.general(common.correspondence, method=method)
        frames = plan.frames([0.0, 0.5, 1.0])
        assert np.isfinite(frames).all(), method
        np.testing.assert_allclose(frames[0], common.positions("a"), atol=1e-9)
        np.testing.assert_allclose(frames[-1], common.positions("b"), atol=1e-9)


def test_a_mesh_against_itself_under_another_connectivity_is_close_to_the_identity() -> None:
    """spot's quads and spot's triangles share their vertex positions, so the ideal map is
    the identity; the automatic one must at least keep every vertex on the right side of
    the shape (a loose bound: alignment without features is approximate)."""
    quads = im.load(spot("spot_quadrangulated.obj"))
    triangles = im.load(spot("spot_triangulated.obj"))
    common = im.correspond(triangles, quads)
    assert_exact_ends(triangles, quads, common)
    pa, pb = common.positions("a"), common.positions("b")
    n = triangles.vertex_count
    displacement = np.linalg.norm(pa[:n] - pb[:n], axis=1)
    size = np.linalg.norm(np.ptp(triangles.positions, axis=0))
    assert np.median(displacement) < 0.5 * size


def test_the_cli_builds_the_correspondence_by_itself_and_writes_it_for_reuse(
    tmp_path: Path,
) -> None:
    rng = np.random.default_rng(5)
    a_file = write_obj(tmp_path / "a.obj", *random_star_mesh(rng, 40))
    b_file = write_obj(tmp_path / "b.obj", *random_convex_mesh(rng, 60))
    run = [sys.executable, "-m", "intrimorph.cli"]
    made = subprocess.run(
        [*run, "correspond", str(a_file), str(b_file), "-o", str(tmp_path / "c.json")],
        capture_output=True,
        text=True,
    )
    assert made.returncode == 0, made.stderr
    document = json.loads((tmp_path / "c.json").read_text())
    assert document["format"] == "intrimorph-correspondence"
    out = tmp_path / "morph"
    # The overlay, as the file holds it (the default domain is resampled: tests/test_domain.py).
    morphed = subprocess.run(
        [*run, "morph", str(a_file), str(b_file), "-o", str(out), "--frames", "3"]
        + ["--domain", "overlay"],
        capture_output=True,
        text=True,
    )
    assert morphed.returncode == 0, morphed.stderr
    assert "different connectivity" in morphed.stderr
    reused = subprocess.run(
        [
            *run,
            "morph",
            str(a_file),
            str(b_file),
            "-o",
            str(tmp_path / "again"),
            "--frames",
            "3",
            "--correspondence",
            str(tmp_path / "c.json"),
            "--domain",
            "overlay",
            "--quiet",
        ],
        capture_output=True,
        text=True,
    )
    assert reused.returncode == 0, reused.stderr
    assert reused.stderr == ""
    for k in range(3):
        name = f"frame_{k:04d}.obj"
        assert (out / name).read_bytes() == (tmp_path / "again" / name).read_bytes()
    a, b = im.load(a_file), im.load(b_file)
    first, last = im.load(out / "frame_0000.obj"), im.load(out / "frame_0002.obj")
    assert first.volume == pytest.approx(a.volume, rel=1e-6)
    assert last.volume == pytest.approx(b.volume, rel=1e-6)
    bad = subprocess.run(
        [
            *run,
            "correspond",
            str(a_file),
            str(b_file),
            "-o",
            str(tmp_path / "x.json"),
            "--improve",
            "-1",
        ],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "--improve" in bad.stderr
    assert not (tmp_path / "x.json").exists()


def test_correspond_refuses_a_negative_improvement() -> None:
    rng = np.random.default_rng(1)
    a, b = pair_of_random_meshes(rng, "convex")
    with pytest.raises(ValueError, match="improve"):
        im.correspond(a, b, improve=-1)


def mean_edge(mesh: im.Mesh) -> float:
    edges = mesh.edges
    return float(
        np.linalg.norm(mesh.positions[edges[:, 0]] - mesh.positions[edges[:, 1]], axis=1).mean()
    )


@pytest.mark.parametrize("count", [1, 3, 10])
def test_features_land_exactly(count: int) -> None:
    triangles = im.load(spot("spot_triangulated.obj"))
    quads = im.load(spot("spot_quadrangulated.obj"))
    rng = np.random.default_rng(count)
    picks = rng.choice(triangles.vertex_count, count, replace=False)
    # The two share vertex positions and order: vertex i of one is vertex i of the other.
    features = [(int(i), int(i)) for i in picks]
    # Three through the automatic map (the default), the others through the alignment's
    # warp alone (the map takes seconds).
    common = im.correspond(triangles, quads, features=features, automatic=count == 3)
    assert_exact_ends(triangles, quads, common)
    to_a, to_b = common.correspondence.to_a, common.correspondence.to_b
    pa, pb = common.positions("a"), common.positions("b")
    for i, j in features:
        rows = [m for m, p in enumerate(to_a) if p == ("vertex", i)]
        assert len(rows) == 1
        assert to_b[rows[0]] == ("vertex", j)
        assert np.array_equal(pa[rows[0]], triangles.positions[i])
        assert np.array_equal(pb[rows[0]], quads.positions[j])
    # The ideal map is the identity: A's vertices land within an edge of themselves.
    n = triangles.vertex_count
    displacement = np.linalg.norm(pa[:n] - pb[:n], axis=1) / mean_edge(triangles)
    assert np.median(displacement) < 1.0


def test_features_land_exactly_in_a_compact_mesh() -> None:
    """A feature pair is one M vertex at a vertex on both sides: snapping leaves it, and
    contractions keep its index (A's vertices come first)."""
    triangles = im.load(spot("spot_triangulated.obj"))
    quads = im.load(spot("spot_quadrangulated.obj"))
    picks = np.random.default_rng(11).choice(triangles.vertex_count, 10, replace=False)
    features = [(int(i), int(i)) for i in picks]
    common = im.correspond(triangles, quads, features=features, compact=True, automatic=False)
    assert_on_both_surfaces(triangles, quads, common)
    to_b = common.correspondence.to_b
    for i, j in features:
        assert common.correspondence.to_a[i] == ("vertex", i)
        assert to_b[i] == ("vertex", j)


def test_bad_features_are_refused_with_the_rule() -> None:
    rng = np.random.default_rng(3)
    a, b = pair_of_random_meshes(rng, "convex")
    for features, message in (
        ([(0, 0), (0, 1)], "both use vertex 0 of A"),
        ([(a.vertex_count, 0)], f"vertex {a.vertex_count} is not a vertex of A"),
        ([(-1, 0)], "0 or more"),
    ):
        with pytest.raises(im.CorrespondenceError, match=message) as caught:
            im.correspond(a, b, features=features)
        assert caught.value.rule == "feature"


def mirror_partners(mesh: im.Mesh, vertices: np.ndarray) -> np.ndarray:
    """For each of ``vertices``, the vertex nearest its mirror image in x (spot is
    mirror-symmetric in x)."""
    mirrored = mesh.positions[vertices] * np.array([-1.0, 1.0, 1.0])
    distances = np.linalg.norm(mesh.positions[None] - mirrored[:, None], axis=2)
    partners: np.ndarray = distances.argmin(axis=1)
    return partners


def spread_vertices(mesh: im.Mesh, count: int) -> np.ndarray:
    """``count`` farthest-point samples of the mesh's vertices, off its mirror plane."""
    from intrimorph.functional_map import farthest_point_sample

    off_plane = np.flatnonzero(np.abs(mesh.positions[:, 0]) > 0.1)
    return off_plane[farthest_point_sample(mesh.positions[off_plane], count)]


def test_mirrored_features_are_refused_and_three_never_are() -> None:
    """Spot's triangles against its quads (the same vertices): features on spread
    vertices pass, the same vertices sent to their mirror partners are mirrored (every
    neighbouring triple turns over), through the alignment and through a map. Three
    points of a sphere carry no orientation (a Möbius map takes any three onto any
    three), so three swapped picks are not refused as mirrored."""
    triangles = im.load(spot("spot_triangulated.obj"))
    quads = im.load(spot("spot_quadrangulated.obj"))
    picks = spread_vertices(triangles, 6)
    identity = [(int(i), int(i)) for i in picks]
    im.correspond(triangles, quads, features=identity, automatic=False)
    mirrored = [(int(i), int(j)) for i, j in zip(picks, mirror_partners(quads, picks), strict=True)]
    with pytest.raises(im.CorrespondenceError, match="mirrored") as caught:
        im.correspond(triangles, quads, features=mirrored, automatic=False)
    assert caught.value.rule == "feature"
    with pytest.raises(im.CorrespondenceError, match="mirrored"):
        im.correspond(triangles, quads, features=mirrored, preimages=identity_preimages(triangles))
    # Swapped, the warp folds on these (their paths cross), but they are not mirrored.
    swapped = [(100, 1400), (1400, 100), (2500, 2500)]
    with pytest.raises(im.CorrespondenceError) as caught:
        im.correspond(triangles, quads, features=swapped, automatic=False)
    assert "mirrored" not in str(caught.value)


def identity_preimages(a: im.Mesh) -> tuple[np.ndarray, np.ndarray]:
    """The map taking B's vertex j to A's vertex j (B shares A's vertices): one of A's
    triangles around each vertex, all weight on the vertex."""
    faces = a.triangulated()[0].face_vertices.reshape(-1, 3)
    first = np.full(a.vertex_count, -1)
    for f in range(len(faces) - 1, -1, -1):
        first[faces[f]] = f
    corners = faces[first]
    weights = (corners == np.arange(a.vertex_count)[:, None]).astype(float)
    return corners, weights


def test_a_map_is_reproduced_through_the_common_mesh() -> None:
    """Spot's triangles against its quads through the identity map: B's embedding is
    A's, so every A vertex lands on itself on B (the quads' diagonals differ from A's
    triangles, so a few B triangles may need untangling), and the ends stay exact."""
    triangles = im.load(spot("spot_triangulated.obj"))
    quads = im.load(spot("spot_quadrangulated.obj"))
    common = im.correspond(triangles, quads, preimages=identity_preimages(triangles))
    assert_exact_ends(triangles, quads, common)
    assert common.report["rotation_from"] == "map"
    n = triangles.vertex_count
    landed = np.linalg.norm(common.positions("b")[:n] - triangles.positions, axis=1)
    # Through the rigid alignment A's vertices land 0.15 mean edge lengths away.
    assert np.median(landed) <= 1e-9 * mean_edge(triangles)
    assert landed.mean() <= 0.01 * mean_edge(triangles)


def test_a_noisy_map_is_untangled_into_a_bijection_and_features_are_pinned() -> None:
    """The identity map with every B vertex moved up to a third across a triangle
    around it turns B triangles over on the sphere: they are untangled (the common mesh
    is validated, so its embeddings were bijective), A's vertices still land near
    themselves, and features land exactly."""
    triangles = im.load(spot("spot_triangulated.obj"))
    quads = im.load(spot("spot_quadrangulated.obj"))
    corners, exact = identity_preimages(triangles)
    rng = np.random.default_rng(5)
    # Up to a third of the way across one of the vertex's triangles.
    weights = 2 / 3 * exact + rng.dirichlet([1.0, 1.0, 1.0], size=len(corners)) / 3
    features = [(int(i), int(i)) for i in spread_vertices(triangles, 5)]
    common = im.correspond(triangles, quads, features=features, preimages=(corners, weights))
    report = common.report
    assert report["inverted_by_map"] > 0 and report["untangled_vertices"] > 0
    assert_exact_ends(triangles, quads, common)
    for i, j in features:
        assert common.correspondence.to_b[i] == ("vertex", j)
    n = triangles.vertex_count
    landed = np.linalg.norm(common.positions("b")[:n] - triangles.positions, axis=1)
    assert np.median(landed) <= mean_edge(triangles)


def test_a_map_that_is_not_a_point_of_a_is_refused() -> None:
    triangles = im.load(spot("spot_triangulated.obj"))
    quads = im.load(spot("spot_quadrangulated.obj"))
    corners, weights = identity_preimages(triangles)
    with pytest.raises(ValueError, match="not a point of A"):
        im.correspond(triangles, quads, preimages=(corners, -weights))
    with pytest.raises(ValueError, match="preimages for B's"):
        im.correspond(triangles, quads, preimages=(corners[1:], weights[1:]))


@pytest.mark.parametrize("seed", range(3))
def test_a_turned_remeshing_is_found_turned(seed: int) -> None:
    """B = spot's quads turned by a random rotation Q: the shape rotation found is Q
    within 5°, and turned back, A's vertices land near themselves."""
    from scipy.spatial.transform import Rotation

    triangles = im.load(spot("spot_triangulated.obj"))
    quads = im.load(spot("spot_quadrangulated.obj"))
    turn = Rotation.random(random_state=seed).as_matrix()
    turned = quads.with_positions(quads.positions @ turn.T)
    common = im.correspond(triangles, turned, automatic=False)  # the rigid alignment's test
    found = np.array(common.report["shape_rotation"])
    error = np.degrees(np.arccos(np.clip((np.trace(found.T @ turn) - 1) / 2, -1, 1)))
    assert error < 5.0
    n = triangles.vertex_count
    pa, pb = common.positions("a"), common.positions("b")
    displacement = np.linalg.norm(pa[:n] - pb[:n] @ turn, axis=1) / mean_edge(triangles)
    assert np.median(displacement) < 2.0


def triangle_volume_and_area(positions: np.ndarray, faces: list[list[int]]) -> tuple[float, float]:
    """Signed volume and area of a closed triangle mesh, degenerate triangles allowed."""
    t = np.asarray(faces)
    p, q, r = positions[t[:, 0]], positions[t[:, 1]], positions[t[:, 2]]
    volume = float(np.einsum("ij,ij->i", p, np.cross(q, r)).sum() / 6.0)
    area = float(0.5 * np.linalg.norm(np.cross(q - p, r - p), axis=1).sum())
    return volume, area


def assert_on_both_surfaces(a: im.Mesh, b: im.Mesh, common: im.CommonMesh) -> None:
    """A snapped M: A's vertices first, in A's order, bitwise; every A and B vertex the
    image of an M vertex; M_A with A's volume and area, M_B with B's (degenerate faces
    add nothing)."""
    pa, pb = common.positions("a"), common.positions("b")
    assert np.array_equal(pa[: a.vertex_count], a.positions)
    for points, mesh, side in (
        (pa, a, common.correspondence.to_a),
        (pb, b, common.correspondence.to_b),
    ):
        rows = [k for k, p in enumerate(side) if p[0] == "vertex"]
        targets = [p[1] for p in side if p[0] == "vertex"]
        assert set(targets) == set(range(mesh.vertex_count))  # onto
        assert np.array_equal(points[rows], mesh.positions[targets])  # bitwise
        surface = mesh.triangulated()[0]
        volume, area = triangle_volume_and_area(points, common.faces)
        assert volume == pytest.approx(surface.volume, rel=1e-9)
        assert area == pytest.approx(surface.surface_area, rel=1e-9)


@pytest.mark.parametrize("snap", [0.05, 0.3, 1.0])
@pytest.mark.parametrize("seed", range(4))
def test_snapped_common_meshes_stay_on_both_surfaces_and_shrink(seed: int, snap: float) -> None:
    rng = np.random.default_rng(100 + seed)
    a, b = pair_of_random_meshes(rng, "convex" if seed % 2 else "star")
    exact = im.correspond(a, b)
    snapped = im.correspond(a, b, snap=snap)
    assert_on_both_surfaces(a, b, snapped)
    report = snapped.report
    assert report["vertices"] == len(snapped.positions("a"))
    assert report["vertices"] == exact.report["vertices"] - report["contracted_vertices"]
    assert report["vertices"] < exact.report["vertices"]
    # Euler: still a closed genus-zero triangle mesh.
    edges = {tuple(sorted((f[k], f[k - 1]))) for f in snapped.faces for k in range(3)}
    assert report["vertices"] - len(edges) + len(snapped.faces) == 2


def test_compact_spot_is_about_the_size_of_both_inputs_and_morphs_smoothly() -> None:
    quads = im.load(spot("spot_quadrangulated.obj"))
    triangles = im.load(spot("spot_triangulated.obj"))
    # The rigid alignment: through the automatic map the identity is found and the exact
    # overlay of the two merges nearly every vertex (4.5 k), about the compact size.
    exact = im.correspond(quads, triangles, automatic=False)
    compact = im.correspond(quads, triangles, compact=True, automatic=False)
    assert_on_both_surfaces(quads, triangles, compact)
    inputs = quads.vertex_count + triangles.vertex_count
    assert compact.report["vertices"] < 0.5 * exact.report["vertices"]
    assert compact.report["vertices"] < 2 * inputs
    size = float(np.linalg.norm(np.ptp(quads.positions, axis=0)))
    pa, pb = compact.positions("a"), compact.positions("b")
    for method in ("linear", "intrinsic"):
        plan = im.Morph.general(compact.correspondence, method=method)
        frames = plan.frames([0.0, 1e-7, 0.5, 1 - 1e-7, 1.0])
        assert np.isfinite(frames).all(), method
        assert np.array_equal(frames[0], pa) and np.array_equal(frames[-1], pb), method
        # No jump next to the ends: the approximated normals of collapsed faces agree
        # with the shapes there (a needle or a bend about a collapsed edge would not).
        assert np.abs(frames[1] - pa).max() < 1e-4 * size, method
        assert np.abs(frames[3] - pb).max() < 1e-4 * size, method
    # The same surface twice: the in-between keeps its volume (loosely: degenerate faces
    # take lerped lengths that no surface has).
    middle = im.Morph.general(compact.correspondence, method="intrinsic").metrics([0.5])[0]
    assert 0.8 < middle["volume_ratio"] < 1.2


def test_snap_and_compact_are_checked() -> None:
    rng = np.random.default_rng(3)
    a, b = pair_of_random_meshes(rng, "convex")
    for bad in (0.0, -0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="snap"):
            im.correspond(a, b, snap=bad)
    with pytest.raises(ValueError, match="not both"):
        im.correspond(a, b, snap=0.1, compact=True)


def test_the_cli_snaps_and_compacts(tmp_path: Path) -> None:
    rng = np.random.default_rng(8)
    a_file = write_obj(tmp_path / "a.obj", *random_star_mesh(rng, 40))
    b_file = write_obj(tmp_path / "b.obj", *random_convex_mesh(rng, 60))
    run = [sys.executable, "-m", "intrimorph.cli"]
    made = subprocess.run(
        [*run, "correspond", str(a_file), str(b_file), "--compact", "-o", str(tmp_path / "c.json")],
        capture_output=True,
        text=True,
    )
    assert made.returncode == 0, made.stderr
    assert "compact" in made.stderr and "contracted" in made.stderr
    a, b = im.load(a_file), im.load(b_file)
    loaded = im.Correspondence.load(tmp_path / "c.json", a, b)
    assert loaded.vertex_count < im.correspond(a, b).report["vertices"]
    for extra in (["--correspondence", str(tmp_path / "c.json")], ["--snap", "0.2"]):
        out = tmp_path / f"morph{len(extra[1])}"
        morphed = subprocess.run(
            [*run, "morph", str(a_file), str(b_file), "-o", str(out), "--frames", "3", *extra],
            capture_output=True,
            text=True,
        )
        assert morphed.returncode == 0, morphed.stderr
        # Frames of a snapped M have degenerate faces at the ends: files, not meshes.
        assert (out / "frame_0000.obj").stat().st_size > 0
        assert "warning" not in morphed.stderr, morphed.stderr
    # A method that cannot morph collapsed faces is refused before any work.
    early = subprocess.run(
        [*run, "morph", str(a_file), str(b_file), "-o", str(tmp_path / "e"), "--compact",
         "--method", "dg-blend"],
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert early.returncode == 2 and "--compact" in early.stderr and "dg-blend" in early.stderr
    assert "building" not in early.stderr and not (tmp_path / "e").exists()
    # A compact file has no resampled domain: asked for, it is refused, nothing written.
    refused_domain = subprocess.run(
        [*run, "morph", str(a_file), str(b_file), "-o", str(tmp_path / "r"), "--domain",
         "resampled", "--correspondence", str(tmp_path / "c.json")],
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert refused_domain.returncode == 2 and "exact overlay" in refused_domain.stderr
    assert "Traceback" not in refused_domain.stderr and not (tmp_path / "r").exists()
    for bad in (["--snap", "0"], ["--snap", "2"], ["--snap", "0.1", "--compact"]):
        refused = subprocess.run(
            [*run, "correspond", str(a_file), str(b_file), "-o", str(tmp_path / "x.json"), *bad],
            capture_output=True,
            text=True,
        )
        assert refused.returncode == 2, bad
        assert "snap" in refused.stderr and "Traceback" not in refused.stderr
        assert not (tmp_path / "x.json").exists()
