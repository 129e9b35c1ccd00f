"""The default domain of meshes of different connectivity: the denser input's connectivity
resampled onto the other surface through the exact overlay
(docs/different-connectivity.md §4.3). The domain is at most 2 × max(V_A, V_B) vertices, its
own end is the input bit for bit, features and moved corners land exactly, no image
triangle is turned over by the corners, and `--domain overlay` is the overlay as before."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import intrimorph as im
from intrimorph.batching import Job, ManifestError, check_job
from intrimorph.domain import DENSER_BY, DEVIATION_WARNING, RELAX_RINGS

from conftest import (
    TRUTH_CASES,
    data_file,
    folded_sphere,
    loop_remeshed,
    one_ring,
    random_convex_mesh,
    random_star_mesh,
    truth_case,
    write_obj,
)


def random_pair(seed: int, count_a: int, count_b: int) -> tuple[im.Mesh, im.Mesh]:
    rng = np.random.default_rng(seed)
    a = im.Mesh.from_faces(*random_star_mesh(rng, count_a), name="A")
    b = im.Mesh.from_faces(*random_convex_mesh(rng, count_b), name="B")
    return a, b


def far_end_before_corners(common: im.CommonMesh) -> np.ndarray:
    """Each domain vertex's point on the far surface as the overlay gives it."""
    side = common.domain.side
    near = common.correspondence.to_a if side == "a" else common.correspondence.to_b
    rows = {p[1]: k for k, p in enumerate(near) if p[0] == "vertex"}
    order = np.array([rows[v] for v in range(len(rows))])
    return common.positions("b" if side == "a" else "a")[order]


def normals(positions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    p = positions[triangles]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


@pytest.mark.parametrize(("seed", "count_a", "count_b"), [(0, 40, 50), (1, 60, 30), (2, 30, 70)])
def test_the_domain_is_one_input_bit_for_bit_and_small(
    seed: int, count_a: int, count_b: int
) -> None:
    a, b = random_pair(seed, count_a, count_b)
    common = im.correspond(a, b)
    domain = common.domain
    assert domain is not None
    expected = "b" if b.vertex_count > DENSER_BY * a.vertex_count else "a"
    assert domain.side == expected == common.report["domain_side"]
    assert domain.at_a.vertex_count <= 2 * max(a.vertex_count, b.vertex_count)
    assert domain.at_a.same_connectivity(domain.at_b)
    frames = im.Morph(*domain.pair(), method="linear").frames([0.0, 1.0])
    if expected == "a":
        assert domain.at_a.same_connectivity(a)
        assert np.array_equal(frames[0], a.positions)
    else:
        assert domain.at_b.same_connectivity(b)
        assert np.array_equal(frames[-1], b.positions)
    # What pair_for and prepare_pair give by default is this pair.
    at_a, at_b, general = im.spherical.pair_for(a, b)
    assert general is None
    assert np.array_equal(at_a.positions, domain.at_a.positions)
    assert np.array_equal(at_b.positions, domain.at_b.positions)


@pytest.mark.parametrize(("seed", "count_a", "count_b"), [(3, 40, 50), (4, 30, 70)])
def test_corners_meet_the_far_vertices_without_turning_a_triangle(
    seed: int, count_a: int, count_b: int
) -> None:
    a, b = random_pair(seed, count_a, count_b)
    common = im.correspond(a, b)
    domain, report = common.domain, common.report
    near, far = (a, b) if domain.side == "a" else (b, a)
    far_end = (domain.at_b if domain.side == "a" else domain.at_a).positions
    before = far_end_before_corners(common)
    moved = np.flatnonzero((far_end != before).any(axis=1))
    far_rows = {tuple(p): j for j, p in enumerate(far.positions)}
    # Every moved domain vertex sits on a far vertex exactly, each far vertex at most once.
    met = [far_rows[tuple(far_end[v])] for v in moved]
    assert len(set(met)) == len(met)
    assert report["corners_met"] >= len(moved) > 0
    assert report["corners_met"] + report["corners_missed"] == far.vertex_count
    # These pairs' far ends do not cross themselves: no vertex was relaxed, every move is
    # a corner's.
    assert report["far_crossings"] == report["far_crossings_overlay"] == 0
    triangles = near.triangulated()[0].face_vertices.reshape(-1, 3)
    dots = np.einsum("ij,ij->i", normals(far_end, triangles), normals(before, triangles))
    assert (dots > 0).all()
    assert 0 <= report["deviation_mean"] <= report["deviation_max"]


def test_a_folded_far_end_slides_back_along_the_far_surface() -> None:
    """The relaxation of the far end where it crosses itself: the crossings go, every
    vertex stays on the far surface, pinned vertices and those away from the fold do not
    move, and no far-end triangle is turned over."""
    from intrimorph.domain import _relax_crossings, closest_points

    far, far_end, anchors, _ = folded_sphere()
    triangles = far.face_vertices.reshape(-1, 3)
    pinned = np.zeros(far.vertex_count, dtype=bool)
    ring = one_ring(triangles, 0)
    pinned[ring[1]] = True
    folded = far.with_positions(far_end)
    before = far_end.copy()
    crossings = _relax_crossings(folded, far, triangles, far_end, anchors, pinned)
    assert crossings[0] == len(folded.self_intersections()) > 0
    assert crossings[1] == len(far.with_positions(far_end).self_intersections()) == 0
    on_far = closest_points(far_end, far)
    assert np.abs(on_far - far_end).max() < 1e-12
    assert np.array_equal(far_end[ring[1]], before[ring[1]])
    moved = np.flatnonzero((far_end != before).any(axis=1))
    assert 0 in moved
    # Only the crossing triangles' vertices (within three rings of vertex 0) and
    # RELAX_RINGS rings around them move.
    edge = np.linalg.norm(far.positions[triangles[:, 0]] - far.positions[triangles[:, 1]], axis=1)
    distance = np.linalg.norm(far.positions - far.positions[0], axis=1)
    assert distance[moved].max() < (3 + RELAX_RINGS + 1) * edge.max() < 0.5 * distance.max()
    outward = np.einsum("ij,ij->i", normals(far_end, triangles), far_end[triangles].mean(axis=1))
    assert (outward > 0).all()


def test_relaxing_keeps_the_near_end_and_a_far_end_without_crossings() -> None:
    """A far end that does not cross itself is left as it is (and the near end is never
    touched by the relaxation: frame 0 stays the input)."""
    from intrimorph.domain import _relax_crossings

    far, _, _, _ = folded_sphere()
    triangles = far.face_vertices.reshape(-1, 3)
    far_end = far.positions.copy()
    anchors = np.arange(far.vertex_count)
    pinned = np.zeros(far.vertex_count, dtype=bool)
    assert _relax_crossings(far, far, triangles, far_end, anchors, pinned) == (0, 0)
    assert np.array_equal(far_end, far.positions)


def test_a_folded_far_end_is_filled_with_the_near_ends_shape() -> None:
    """The fill of the far end where it folds: the near end (here the far surface itself)
    carried by the harmonic fill of the displacement from the region's boundary (zero) and
    projected onto the far surface gives the unfolded far end back (to rounding); merged
    vertices and those beyond the filled rings do not move. A far end that does not cross
    itself is untouched."""
    from intrimorph.domain import FILL_RINGS, _fill_crossings

    far, far_end, anchors, moved_to = folded_sphere()
    triangles = far.face_vertices.reshape(-1, 3)
    merged = np.zeros(far.vertex_count, dtype=bool)
    ring = one_ring(triangles, 0)
    merged[ring[1]] = True
    folded = far.with_positions(far_end)
    before = far_end.copy()
    crossed, kept, pairs = _fill_crossings(
        folded, far, triangles, far_end, far.positions, anchors, merged
    )
    assert crossed == len(folded.self_intersections()) > 0 and kept
    assert len(pairs) == len(far.with_positions(far_end).self_intersections()) == 0
    assert np.array_equal(far_end[ring[1]], before[ring[1]])
    assert np.abs(far_end - far.positions).max() < 1e-12
    assert anchors[0] == 0 != moved_to
    # The first pass's rings around the crossing triangles (within three rings of vertex 0).
    edge = np.linalg.norm(far.positions[triangles[:, 0]] - far.positions[triangles[:, 1]], axis=1)
    distance = np.linalg.norm(far.positions - far.positions[0], axis=1)
    moved = np.flatnonzero((far_end != before).any(axis=1))
    assert distance[moved].max() < (3 + FILL_RINGS + 1) * edge.max() < 0.5 * distance.max()
    unfolded = far.positions.copy()
    assert _fill_crossings(far, far, triangles, unfolded, far.positions, anchors, merged)[:2] == (
        0,
        False,
    )
    assert np.array_equal(unfolded, far.positions)


def test_the_fill_carries_another_near_end_onto_the_far_surface() -> None:
    """Near ≠ far: the near end is the far sphere stretched and moved, so the fill carries
    its own shape by the displacement from the boundary; the fold goes, every vertex lies
    on the far surface, those beyond the filled rings and the merged one do not move."""
    from intrimorph.domain import FILL_RINGS, _fill_crossings, closest_points

    far, far_end, anchors, _ = folded_sphere()
    triangles = far.face_vertices.reshape(-1, 3)
    near = far.positions * np.array([1.3, 1.0, 0.7]) + np.array([0.2, -0.1, 0.3])
    merged = np.zeros(far.vertex_count, dtype=bool)
    ring = one_ring(triangles, 0)
    merged[ring[1]] = True
    before = far_end.copy()
    crossed, kept, pairs = _fill_crossings(
        far.with_positions(far_end), far, triangles, far_end, near, anchors, merged
    )
    assert crossed > 0 and kept
    assert len(pairs) == len(far.with_positions(far_end).self_intersections()) == 0
    assert np.abs(closest_points(far_end, far) - far_end).max() < 1e-12
    assert np.array_equal(far_end[ring[1]], before[ring[1]])
    edge = np.linalg.norm(far.positions[triangles[:, 0]] - far.positions[triangles[:, 1]], axis=1)
    distance = np.linalg.norm(far.positions - far.positions[0], axis=1)
    moved = np.flatnonzero((far_end != before).any(axis=1))
    assert 0 in moved
    assert distance[moved].max() < (3 + FILL_RINGS + 1) * edge.max() < 0.5 * distance.max()
    # The filled fan lies near the unfolded sphere's (within an edge), not elsewhere.
    assert np.linalg.norm(far_end[moved] - far.positions[moved], axis=1).max() < edge.max()


def test_a_part_the_fill_cannot_mend_is_taken_back() -> None:
    """Two folds: at vertex 0 (mended) and at the far side's vertex, where the near end
    folds the same way, so its fill carries the fold again and crosses no less: that part
    is taken back exactly while the other is kept."""
    from intrimorph.domain import _fill_crossings

    far, far_end, anchors, _ = folded_sphere()
    triangles = far.face_vertices.reshape(-1, 3)
    opposite = int(np.argmin(far.positions @ far.positions[0]))
    ring = one_ring(triangles, opposite)
    second = np.setdiff1d(np.unique(triangles[np.isin(triangles, ring).any(axis=1)]), ring)
    far_end[opposite] = far.positions[second[0]]
    near = far.positions.copy()
    near[opposite] = far_end[opposite]
    before = far_end.copy()
    folded = far.with_positions(far_end)
    crossed, kept, pairs = _fill_crossings(
        folded, far, triangles, far_end, near, anchors, np.zeros(far.vertex_count, dtype=bool)
    )
    assert kept and 0 < len(pairs) < crossed
    assert len(pairs) == len(far.with_positions(far_end).self_intersections())
    distance = np.linalg.norm(far.positions - far.positions[opposite], axis=1)
    half = distance < distance.max() / 2
    assert np.array_equal(far_end[half], before[half])
    assert np.abs(far_end[~half] - far.positions[~half]).max() < 1e-12


def test_a_fill_pass_not_kept_is_taken_up_again_farther_out(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A patch of seven rings turned across the sphere: the first pass mends most of its
    crossings, the passes from 2 and 4 rings cross more and are not kept, and the pass from
    8 rings (its boundary off the fold) mends the rest; the pairs returned are the whole
    far end's."""
    import trimesh

    import intrimorph.domain as domain
    from intrimorph.examples import rotation

    sphere = trimesh.creation.icosphere(subdivisions=3)
    far = im.Mesh.from_faces(sphere.vertices, sphere.faces, name="B")
    triangles = far.face_vertices.reshape(-1, 3)
    count = far.vertex_count
    neighbours, owner = domain._adjacency(triangles, count)
    patch = np.zeros(count, dtype=bool)
    patch[560] = True
    for _ in range(7):
        patch[neighbours[patch[owner]]] = True
    far_end = far.positions.copy()
    far_end[patch] = far_end[patch] @ rotation([0.0756, -1.4268, -0.1350], 0.7622).T
    folded = far.with_positions(far_end)
    seen: list[tuple[int, int]] = []
    counted = domain._crossings_after_move

    def spy(moved: im.Mesh, pairs: np.ndarray, touching: np.ndarray) -> np.ndarray:
        found = counted(moved, pairs, touching)
        seen.append((len(pairs), len(found)))
        return found

    anchors = np.arange(count)
    unpinned = np.zeros(count, dtype=bool)
    monkeypatch.setattr(domain, "_crossings_after_move", spy)
    crossed, kept, pairs = domain._fill_crossings(
        folded, far, triangles, far_end, far.positions, anchors, unpinned
    )
    assert crossed == len(folded.self_intersections()) > 0 and kept
    assert any(after >= before > 0 for before, after in seen), seen
    assert np.array_equal(pairs, far.with_positions(far_end).self_intersections())
    assert len(pairs) == 0, seen


def test_a_fill_region_covering_the_mesh_is_left_as_it_is() -> None:
    """A region with no boundary (it covers the mesh, nothing pinned) has nothing to fill
    it from: its system is singular, so it is left as it is instead of being replaced by
    the near end laid onto the far surface (which would throw the map away); a
    factorisation that fails skips its pass instead of escaping."""
    import trimesh

    from intrimorph.domain import _adjacency, _crossing_region, _fill_crossings

    sphere = trimesh.creation.icosphere(subdivisions=1)
    far = im.Mesh.from_faces(sphere.vertices, sphere.faces, name="B")
    triangles = far.face_vertices.reshape(-1, 3)
    count = far.vertex_count
    # The near end: the sphere turned half a turn about z and a quarter about x (another
    # map, no fold of its own); the far end: the sphere with every fourth vertex pushed
    # through the centre, its fans crossing the sphere everywhere.
    turn = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]])
    near = far.positions @ turn.T
    far_end = far.positions.copy()
    far_end[::4] *= -0.3
    folded = far.with_positions(far_end)
    pairs = folded.self_intersections()
    assert len(pairs) > 0
    neighbours, owner = _adjacency(triangles, count)
    turned = np.einsum("ij,ij->i", normals(far_end, triangles), normals(near, triangles)) <= 0
    assert _crossing_region(pairs, triangles, count, 1, neighbours, owner, turned).all()
    before = far_end.copy()
    anchors = np.arange(count)
    unpinned = np.zeros(count, dtype=bool)
    assert _fill_crossings(folded, far, triangles, far_end, near, anchors, unpinned)[:2] == (
        len(pairs),
        False,
    )
    assert np.array_equal(far_end, before) and np.array_equal(anchors, np.arange(count))


def test_a_failed_factorisation_skips_the_fill(monkeypatch: pytest.MonkeyPatch) -> None:
    """scipy's "Factor is exactly singular" (RuntimeError) does not escape the fill: the
    pass is skipped and the far end left as it is."""
    import scipy.sparse.linalg

    from intrimorph.domain import _fill_crossings

    def singular(matrix: object) -> object:
        raise RuntimeError("Factor is exactly singular")

    monkeypatch.setattr(scipy.sparse.linalg, "splu", singular)
    far, far_end, anchors, _ = folded_sphere()
    triangles = far.face_vertices.reshape(-1, 3)
    before = far_end.copy()
    unpinned = np.zeros(far.vertex_count, dtype=bool)
    folded = far.with_positions(far_end)
    crossed, kept, pairs = _fill_crossings(
        folded, far, triangles, far_end, far.positions, anchors, unpinned
    )
    assert crossed == len(pairs) > 0 and not kept
    assert np.array_equal(far_end, before)


@pytest.mark.parametrize(("count_a", "count_b"), [(40, 50), (30, 70)])
def test_features_land_exactly(count_a: int, count_b: int) -> None:
    a, b = random_pair(5, count_a, count_b)
    # Three features (the Möbius map takes them exactly): A vertices and the B vertex
    # nearest each in direction.
    directions = b.positions / np.linalg.norm(b.positions, axis=1, keepdims=True)
    features = []
    for i in (0, a.vertex_count // 3, 2 * a.vertex_count // 3):
        towards = a.positions[i] / np.linalg.norm(a.positions[i])
        features.append((i, int(np.argmax(directions @ towards))))
    common = im.correspond(a, b, features=features)
    domain = common.domain
    for i, j in features:
        if domain.side == "a":
            assert np.array_equal(domain.at_b.positions[i], b.positions[j])
        else:
            assert np.array_equal(domain.at_a.positions[j], a.positions[i])


def test_two_meshings_of_spot_resample_onto_each_other() -> None:
    """spot's quads and triangles share their vertex positions: the far end is (nearly)
    the other mesh's surface, and intrinsic's in-betweens keep spot's volume."""
    quads = im.load(data_file("spot", "spot_quadrangulated.obj"))
    triangles = im.load(data_file("spot", "spot_triangulated.obj"))
    common = im.correspond(quads, triangles)
    report = common.report
    assert common.domain.side == "a" and common.domain.at_a is quads
    assert report["deviation_mean"] < 1e-3 and report["deviation_max"] < 2 * DEVIATION_WARNING
    morph = im.Morph(*common.domain.pair(), method="intrinsic")
    for m in morph.metrics([0.25, 0.5, 0.75]):
        assert abs(m["volume_ratio"] - 1.0) < 0.005, m


def test_the_overlay_domain_is_the_overlay_as_before() -> None:
    a, b = random_pair(6, 40, 50)
    overlay = im.correspond(a, b, domain="overlay")
    assert overlay.domain is None and "domain_side" not in overlay.report
    at_a, at_b, general = im.spherical.pair_for(a, b, domain="overlay")
    assert general is None
    assert np.array_equal(at_a.positions, overlay.positions("a"))
    assert np.array_equal(at_b.positions, overlay.positions("b"))
    resampled = im.correspond(a, b)
    assert np.array_equal(resampled.positions("b"), overlay.positions("b"))
    assert at_a.vertex_count > resampled.domain.at_a.vertex_count
    # Snapping acts on the overlay: it implies it, and is refused with the resampled domain.
    assert im.correspond(a, b, snap=0.2).domain is None
    with pytest.raises(ValueError, match="overlay"):
        im.correspond(a, b, snap=0.2, domain="resampled")
    with pytest.raises(ValueError, match="domain"):
        im.correspond(a, b, domain="sphere")


def test_a_batch_job_names_its_domain() -> None:
    check_job(Job("j", "a.obj", "b.obj", domain="overlay"))
    check_job(Job("j", "a.obj", "b.obj", snap=0.2))
    for bad in (Job("j", "a.obj", "b.obj", domain="sphere"),
                Job("j", "a.obj", "b.obj", snap=0.2, domain="resampled")):  # fmt: skip
        with pytest.raises(ManifestError, match="domain"):
            check_job(bad)
    with pytest.raises(ManifestError, match="snap shapes a correspondence"):
        check_job(Job("j", "a.obj", "b.obj", snap=0.2, correspondence="c.json"))


def test_a_batch_job_with_a_correspondence_file_morphs_the_domain_it_names(
    tmp_path: Path,
) -> None:
    """A job with `correspondence`'s exact overlay: its resampled domain by default (A's
    vertices), the overlay with domain "overlay", as on the command line."""
    from intrimorph.batching import run_serially

    a, b = random_pair(7, 40, 55)
    a_file = write_obj(tmp_path / "a.obj", a.positions, a.faces)
    b_file = write_obj(tmp_path / "b.obj", b.positions, b.faces)
    saved = tmp_path / "c.json"
    im.correspond(im.load(a_file), im.load(b_file)).correspondence.save(saved)
    jobs = [
        Job(name, str(a_file), str(b_file), correspondence=str(saved), domain=domain, frames=3)
        for name, domain in (("default", None), ("overlay", "overlay"))
    ]
    summary = run_serially(jobs, tmp_path / "batch")
    assert summary.status_counts() == {"done": 2}, summary.rows
    first = {
        job.name: im.load(tmp_path / "batch" / job.name / "frame_0000.obj").vertex_count
        for job in jobs
    }
    assert first["default"] == a.vertex_count < first["overlay"]


def cli(*arguments: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", *arguments], capture_output=True, text=True
    )


def test_the_cli_reports_the_domain_warns_and_refuses(tmp_path: Path) -> None:
    a, b = random_pair(7, 40, 55)
    a_file = write_obj(tmp_path / "a.obj", a.positions, a.faces)
    b_file = write_obj(tmp_path / "b.obj", b.positions, b.faces)
    report = im.correspond(im.load(a_file), im.load(b_file)).report
    out = tmp_path / "morph"
    morphed = cli("morph", str(a_file), str(b_file), "-o", str(out), "--frames", "3")
    assert morphed.returncode == 0, morphed.stderr
    lines = [line for line in morphed.stderr.splitlines() if line.startswith("domain: ")]
    assert len(lines) == 1 and "resampled onto" in lines[0]
    assert f"{100 * report['deviation_max']:.2f} % max" in lines[0]
    # 40 and 55 vertices are below the automatic map's sizes: said, not silently skipped.
    assert "automatic map: skipped (the automatic map takes meshes of 200" in morphed.stderr
    crossings = report["far_crossings"]
    assert (f"{crossings} self-intersecting face pairs there" in lines[0]) == (crossings > 0)
    warned = "--domain overlay" in morphed.stderr and "intrimorph: warning:" in morphed.stderr
    assert warned == (report["deviation_mean"] > DEVIATION_WARNING)
    assert not warned  # 0.06 % mean: only a vertex or two of B lie farther off (1.1 %)
    coarse, detailed = random_pair(3, 20, 60)
    coarse_file = write_obj(tmp_path / "coarse.obj", coarse.positions, coarse.faces)
    detailed_file = write_obj(tmp_path / "detailed.obj", detailed.positions, detailed.faces)
    smoothed = cli(
        "morph", str(coarse_file), str(detailed_file), "-o", str(tmp_path / "s"), "--frames", "3"
    )  # fmt: skip
    assert smoothed.returncode == 0, smoothed.stderr
    # A's 20 vertices smooth B's detail: 1.2 % of its diagonal on average.
    warning = [line for line in smoothed.stderr.splitlines() if "warning" in line]
    assert len(warning) == 1 and "--domain overlay" in warning[0] and "smoothed" in warning[0]
    first = im.load(out / "frame_0000.obj")
    assert np.array_equal(first.positions, a.positions)
    for bad in (["--domain", "resampled", "--snap", "0.1"], ["--domain", "sphere"]):
        refused = cli("morph", str(a_file), str(b_file), "-o", str(tmp_path / "x"), *bad)
        assert refused.returncode == 2, bad
        assert "Traceback" not in refused.stderr
        # One line: ours, or argparse's after its usage.
        assert "--domain" in refused.stderr.strip().splitlines()[-1], refused.stderr
        if "--snap" in bad:
            assert len(refused.stderr.strip().splitlines()) == 1, refused.stderr


def test_a_saved_overlay_is_morphed_on_its_resampled_domain(tmp_path: Path) -> None:
    """`correspond`'s file morphed with --correspondence: the same resampled domain as the
    correspondence built in the morph (frame 0 is A bit for bit, A's vertex count, the
    domain's line), `--domain overlay` the overlay itself; metrics.json keeps the domain's
    report; options that shape a correspondence built here are refused with a file."""
    a, b = random_pair(7, 40, 55)
    a_file = write_obj(tmp_path / "a.obj", a.positions, a.faces)
    b_file = write_obj(tmp_path / "b.obj", b.positions, b.faces)
    saved = tmp_path / "corr.json"
    written = cli("correspond", str(a_file), str(b_file), "-o", str(saved))
    assert written.returncode == 0, written.stderr
    built = tmp_path / "built"
    assert cli("morph", str(a_file), str(b_file), "-o", str(built), "--frames", "3").returncode == 0
    out = tmp_path / "given"
    morphed = cli(
        "morph", str(a_file), str(b_file), "--correspondence", str(saved), "-o", str(out),
        "--frames", "3",
    )  # fmt: skip
    assert morphed.returncode == 0, morphed.stderr
    assert sum(line.startswith("domain: ") for line in morphed.stderr.splitlines()) == 1
    for k in range(3):
        given = im.load(out / f"frame_{k:04d}.obj")
        assert given.vertex_count == a.vertex_count
        assert np.array_equal(given.positions, im.load(built / f"frame_{k:04d}.obj").positions)
    assert np.array_equal(im.load(out / "frame_0000.obj").positions, a.positions)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["correspondence"]["domain_vertices"] == a.vertex_count
    assert 0 <= metrics["correspondence"]["deviation_mean"] <= 1
    overlay = tmp_path / "overlay"
    on_overlay = cli(
        "morph", str(a_file), str(b_file), "--correspondence", str(saved), "--domain",
        "overlay", "-o", str(overlay), "--frames", "3",
    )  # fmt: skip
    assert on_overlay.returncode == 0, on_overlay.stderr
    assert im.load(overlay / "frame_0000.obj").vertex_count > max(a.vertex_count, b.vertex_count)
    refused = cli(
        "morph", str(a_file), str(b_file), "--correspondence", str(saved), "--feature", "1:1",
        "-o", str(tmp_path / "x"),
    )  # fmt: skip
    assert refused.returncode == 2 and "--feature" in refused.stderr, refused.stderr
    assert "Traceback" not in refused.stderr and not (tmp_path / "x").exists()
    compared = cli(
        "compare", str(a_file), str(b_file), "--methods", "linear", "--frames", "3", "-o",
        str(tmp_path / "compared"),
    )  # fmt: skip
    assert compared.returncode == 0, compared.stderr
    kept = json.loads((tmp_path / "compared" / "metrics.json").read_text())["correspondence"]
    assert kept["domain_vertices"] == a.vertex_count and kept["vertices"] > a.vertex_count


def test_options_for_different_connectivity_on_one_connectivity_are_said_to_be_ignored(
    tmp_path: Path,
) -> None:
    a, _ = random_pair(7, 40, 55)
    a_file = write_obj(tmp_path / "a.obj", a.positions, a.faces)
    b_file = write_obj(tmp_path / "b.obj", 1.5 * a.positions, a.faces)
    morphed = cli(
        "morph", str(a_file), str(b_file), "--feature", "1:1", "--domain", "overlay", "-o",
        str(tmp_path / "m"), "--frames", "3",
    )  # fmt: skip
    assert morphed.returncode == 0, morphed.stderr
    warning = [line for line in morphed.stderr.splitlines() if "warning" in line]
    assert len(warning) == 1 and "--feature, --domain" in warning[0] and "ignored" in warning[0]
    # --compact is ignored there too, whatever the method (it collapses only what it builds).
    compact = cli(
        "morph", str(a_file), str(b_file), "--compact", "--method", "dg-blend", "-o",
        str(tmp_path / "c"), "--frames", "3",
    )  # fmt: skip
    assert compact.returncode == 0, compact.stderr
    assert "--compact applies to meshes of different connectivity: ignored" in compact.stderr


def rigidly_fitted(moving: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """``moving`` after the rigid motion that brings it nearest ``fixed`` (Kabsch)."""
    mc, fc = moving.mean(axis=0), fixed.mean(axis=0)
    u, _, vt = np.linalg.svd((moving - mc).T @ (fixed - fc))
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    return (moving - mc) @ (u @ np.diag([1.0, 1.0, d]) @ vt) + fc


@pytest.mark.parametrize("name", sorted(TRUTH_CASES))
def test_intrinsic_on_the_default_domain_stays_within_the_one_to_one_morph(name: str) -> None:
    """Issue 22 part 2: each in-between of the default method on the default domain lies
    within 0.5 % mean / 1.5 % p95 of the diagonal of the one-to-one in-between's surface
    (after a rigid fit), volume within 3 % (measured: 0.41 % / 1.38 % at worst)."""
    from intrimorph.domain import closest_points

    a, b, truth = truth_case(name)
    common = im.correspond(a, b, automatic=True)
    domain = common.domain
    assert domain.side == "a" and domain.at_a.vertex_count <= 2 * b.vertex_count
    lower, upper = truth.bounding_box
    diagonal = np.linalg.norm(upper - lower)
    times = [0.25, 0.5, 0.75]
    expected = im.Morph(a, truth).frames(times)
    frames = im.Morph(*domain.pair()).frames(times)
    for k in range(len(times)):
        fitted = rigidly_fitted(frames[k], expected[k])
        reference = a.with_positions(expected[k])
        distance = np.linalg.norm(closest_points(fitted, reference) - fitted, axis=1) / diagonal
        assert distance.mean() <= 0.005 and np.percentile(distance, 95) <= 0.015, (name, k)
        volume = a.with_positions(frames[k]).volume / reference.volume
        assert abs(volume - 1.0) <= 0.03, (name, k, volume)


@pytest.mark.parametrize("name", sorted(TRUTH_CASES))
def test_the_default_domain_adds_no_self_intersections(name: str) -> None:
    """Issue 22 part 2: `intrinsic` on the default domain crosses itself at t = .25, .5, .75
    no more than `linear` does there or than `intrinsic` does on the one-to-one morph A →
    original B (5 % and two pairs of slack: the far end is another surface). Measured:
    cheburashka 0 / 0 / 11 against linear 0 / 0 / 12 and the one-to-one 0 / 16 / 72; SMPL
    79 / 73 / 52 against 49 / 44 / 49 and 79 / 88 / 107 (before the far end's fill: 79 / 84 / 88
    against 49 / 51 / 102; before its relaxation and the map on simplified copies:
    68 / 96 / 597). The ends cross themselves (cheburashka 01:
    131 pairs, the man 76, the woman 122): that `intrinsic` keeps a limb's shape where `linear`
    shrinks it out of contact is the method's, as the one-to-one morph shows, not the
    domain's."""
    a, b, truth = truth_case(name)
    common = im.correspond(a, b, automatic=True)
    report = common.report
    assert report["far_crossings"] < report["far_crossings_overlay"]
    times = [0.25, 0.5, 0.75]

    def crossings(morph: im.Morph) -> list[int]:
        return [m["self_intersections"] for m in morph.metrics(times, self_intersections=True)]

    mine = crossings(im.Morph(*common.domain.pair()))
    linear = crossings(im.Morph(*common.domain.pair(), method="linear"))
    one_to_one = crossings(im.Morph(a, truth))
    for k, count in enumerate(mine):
        allowed = max(linear[k], 1.05 * one_to_one[k] + 2)
        assert count <= allowed, (name, times[k], mine, linear, one_to_one)


def test_the_default_domain_adds_no_self_intersections_where_the_map_folds() -> None:
    """Issue 22's hidden pair "smpl woman-man'" (the SMPL woman → the man Loop-remeshed):
    the map squeezes and turns the hands' images, so the far end with the overlay's points
    folds there (3195 self-intersecting pairs; the remeshed man 37, the man 76), which
    sliding along the surface left at 3134 and `intrinsic` on the domain at 105 / 594 /
    1679 against the one-to-one morph's 107 / 88 / 79. Filled (`_fill_crossings`), the far
    end crosses itself in 136 pairs, and `intrinsic` stays within the bound of
    test_the_default_domain_adds_no_self_intersections (measured 66 / 67 / 81 against
    `linear` 58 / 60 / 57 and that bound 114 / 94 / 85) and the shape targets."""
    from intrimorph.domain import closest_points

    a = im.load(data_file("smpl-man-woman", "human_woman.obj"))
    truth = im.load(data_file("smpl-man-woman", "human_man.obj"))
    common = im.correspond(a, loop_remeshed(truth))
    report = common.report
    assert report["far_crossings"] <= report["far_crossings_overlay"] / 10
    times = [0.25, 0.5, 0.75]
    morph = im.Morph(*common.domain.pair())
    mine = [m["self_intersections"] for m in morph.metrics(times, self_intersections=True)]
    linear = im.Morph(*common.domain.pair(), method="linear")
    lines = [m["self_intersections"] for m in linear.metrics(times, self_intersections=True)]
    reference = im.Morph(a, truth)
    one_to_one = [
        m["self_intersections"] for m in reference.metrics(times, self_intersections=True)
    ]
    expected, frames = reference.frames(times), morph.frames(times)
    lower, upper = truth.bounding_box
    diagonal = np.linalg.norm(upper - lower)
    for k, count in enumerate(mine):
        assert count <= max(lines[k], 1.05 * one_to_one[k] + 2), (times[k], mine, lines, one_to_one)
        fitted = rigidly_fitted(frames[k], expected[k])
        surface = a.with_positions(expected[k])
        distance = np.linalg.norm(closest_points(fitted, surface) - fitted, axis=1) / diagonal
        assert distance.mean() <= 0.005 and np.percentile(distance, 95) <= 0.015, k
        assert abs(a.with_positions(frames[k]).volume / surface.volume - 1.0) <= 0.03, k
