"""General correspondences from Python and the CLI: the file round-trips, names its pair
by content, and every refusal carries the rule it breaks (thesis §4.2.1)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import intrimorph as im
from intrimorph.correspondence import SurfacePoint

from conftest import CUBE_FACES, CUBE_POSITIONS


def pyramid() -> im.Mesh:
    """A square pyramid over the cube's bottom face."""
    points = np.vstack([CUBE_POSITIONS[:4], CUBE_POSITIONS[4:].mean(axis=0) + [0, 0, 0.2]])
    sides = [[a, b, 4] for a, b in ((0, 1), (1, 2), (2, 3), (3, 0))]
    return im.Mesh.from_faces(points, [CUBE_FACES[0], *sides])


def cube() -> im.Mesh:
    return im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)


def apex_collapse(c: im.Mesh, p: im.Mesh) -> im.Correspondence:
    return im.Correspondence.by_collapse(c, p, [0, 1, 2, 3, 4, 4, 4, 4])


def test_a_collapse_round_trips_through_its_file(tmp_path: Path) -> None:
    c, p = cube(), pyramid()
    correspondence = apex_collapse(c, p)
    path = tmp_path / "corr.json"
    correspondence.save(path)
    document = json.loads(path.read_text())
    assert document["format"] == "intrimorph-correspondence" and document["version"] == 1
    assert document["a"]["sha256"] == im.mesh_hash(c)
    again = im.Correspondence.load(path, c, p)
    assert again.to_b == correspondence.to_b and again.faces == correspondence.faces
    np.testing.assert_array_equal(again.positions("b")[4:], np.tile(p.positions[4], (4, 1)))
    np.testing.assert_array_equal(again.positions("a"), c.positions)


def test_a_file_is_refused_for_another_pair_or_version(tmp_path: Path) -> None:
    c, p = cube(), pyramid()
    path = tmp_path / "corr.json"
    apex_collapse(c, p).save(path)
    moved = c.with_positions(c.positions + 1e-9)
    with pytest.raises(im.CorrespondenceError, match="made for another A") as error:
        im.Correspondence.load(path, moved, p)
    assert error.value.rule == "mesh_hash"
    document = json.loads(path.read_text())
    document["version"] = 2
    path.write_text(json.dumps(document))
    with pytest.raises(im.CorrespondenceError, match="version 2 is not supported"):
        im.Correspondence.load(path, c, p)
    path.write_text("{")
    with pytest.raises(im.CorrespondenceError, match="cannot read") as error:
        im.Correspondence.load(path, c, p)
    assert error.value.rule == "format"


@pytest.mark.parametrize(
    ("to_b", "rule", "fragment"),
    [
        # Edge 1–7 of the cube goes to the pyramid's base diagonal (inside a face), but
        # then the pyramid's edge 3–4 is covered by nothing.
        ([0, 1, 2, 3, 4, 4, 4, 1], "edge_coverage", r"edge v3–v4 of B is the image of no"),
        ([0, 1, 2, 2, 4, 4, 4, 4], "onto", "vertex v3 of B is the image of no"),
        ([0, 1, 2, 3, 4, 4, 4], "map_length", "A has 8 vertices"),
    ],
)
def test_broken_collapses_name_their_condition(to_b: list[int], rule: str, fragment: str) -> None:
    with pytest.raises(im.CorrespondenceError, match=fragment) as error:
        im.Correspondence.by_collapse(cube(), pyramid(), to_b)
    assert error.value.rule == rule


def test_an_edge_onto_two_corners_of_no_common_face_breaks_condition_2() -> None:
    # Swapping vertices 1 and 6 sends edge 0–1 to opposite corners of the cube.
    with pytest.raises(im.CorrespondenceError, match=r"condition 2 \(edge image\)") as error:
        im.Correspondence.by_collapse(cube(), cube(), [0, 6, 2, 3, 4, 5, 1, 7])
    assert error.value.rule == "edge_image"
    assert "nor corners of one face" in str(error.value)


def test_surface_points_place_super_graph_vertices_on_the_surface() -> None:
    c = cube()
    # Split the bottom face (0, 3, 2, 1) into four triangles around a point inside it.
    faces = [f for f in CUBE_FACES[1:]] + [[0, 3, 8], [3, 2, 8], [2, 1, 8], [1, 0, 8]]
    to_a = [("vertex", v) for v in range(8)] + [("face", 0, [0.25, 0.25, 0.25, 0.25])]
    correspondence = im.Correspondence(c, c, faces, to_a, to_a)
    np.testing.assert_allclose(correspondence.positions("a")[8], [0.5, 0.5, 0.0])
    with pytest.raises(im.CorrespondenceError, match="sum to 1") as error:
        im.Correspondence(c, c, faces, to_a[:8] + [("face", 0, [0.5, 0.5, 0.5, 0.5])], to_a)
    assert error.value.rule == "surface_point"


def test_cli_validates_a_correspondence_file(tmp_path: Path) -> None:
    c, p = cube(), pyramid()
    a_path, b_path, corr = tmp_path / "a.obj", tmp_path / "b.obj", tmp_path / "corr.json"
    im.save(c, a_path)
    im.save(p, b_path)
    apex_collapse(im.load(a_path), im.load(b_path)).save(corr)
    run = [sys.executable, "-m", "intrimorph.cli", "validate", str(a_path), str(b_path)]
    ok = subprocess.run([*run, "--correspondence", str(corr)], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert "valid correspondence (super-graph of 8 vertices and 6 faces)" in ok.stdout
    swapped = [sys.executable, "-m", "intrimorph.cli", "validate", str(b_path), str(a_path)]
    bad = subprocess.run([*swapped, "--correspondence", str(corr)], capture_output=True, text=True)
    assert bad.returncode == 2 and "made for another A" in bad.stderr
    assert "Traceback" not in bad.stderr


def collapsed_copy(mesh: im.Mesh, rng: np.random.Generator) -> tuple[im.Mesh, list[int]] | None:
    """B made from ``mesh`` by collapsing one random edge (v into u, u at the midpoint),
    then moved by a random affine map; with the collapse map. None when the collapse is not
    valid (a pinch, a vertex left on two faces)."""
    edges = mesh.edges
    u, v = (int(x) for x in edges[rng.integers(len(edges))])
    keep = [w for w in range(mesh.vertex_count) if w != v]
    index = {w: k for k, w in enumerate(keep)}
    to_b = [index[u] if w == v else index[w] for w in range(mesh.vertex_count)]
    faces = [[to_b[w] for w in f] for f in mesh.faces]
    faces = [f for f in faces if len(set(f)) == len(f)]
    points = mesh.positions[keep].copy()
    points[index[u]] = (mesh.positions[u] + mesh.positions[v]) / 2
    points = points @ (np.eye(3) + rng.normal(size=(3, 3)) * 0.2).T
    try:
        return im.Mesh.from_faces(points, faces), to_b
    except im.IntrimorphError:
        return None


GENERAL_METHODS = [
    ("linear", 0),
    ("two-phase", 0),
    ("two-phase-frames", 0),
    ("intrinsic", 0),
    ("intrinsic", 2),
]


@pytest.mark.parametrize(("method", "refine"), GENERAL_METHODS)
def test_morphs_under_collapses_are_exact_at_the_ends_and_invariant(
    method: str, refine: int
) -> None:
    from conftest import random_convex_mesh, random_rotation, random_star_mesh

    rng = np.random.default_rng(12)
    checked = 0
    for k in range(30):
        points, faces = (random_convex_mesh if k % 2 else random_star_mesh)(rng)
        a = im.Mesh.from_faces(points, faces)
        made = collapsed_copy(a, rng)
        if made is None:
            continue
        b, to_b = made
        correspondence = im.Correspondence.by_collapse(a, b, to_b)
        times = [0.0, 0.3, 0.7, 1.0]
        frames = im.Morph.general(correspondence, method=method, refine=refine).frames(times)
        assert np.isfinite(frames).all()
        assert np.array_equal(frames[0], a.positions)
        assert np.array_equal(frames[-1], b.positions[to_b])
        scale = np.ptp(np.vstack([a.positions, b.positions]), axis=0).max()
        ra, rb = random_rotation(rng), random_rotation(rng)
        xa, xb = rng.normal(size=3) * 5, rng.normal(size=3) * 5
        moved_a = a.with_positions(a.positions @ ra.T + xa)
        moved_b = b.with_positions(b.positions @ rb.T + xb)
        moved = im.Morph.general(
            im.Correspondence.by_collapse(moved_a, moved_b, to_b), method=method, refine=refine
        ).frames(times)
        if method != "linear":  # linear is not rotation invariant, by design
            for i in (1, 2):
                error = im.report.rigid_alignment_error(moved[i], frames[i])
                assert error <= 1e-9 * scale, (k, error)
        checked += 1
    assert checked >= 15


def refined_super_graph(
    mesh: im.Mesh, rng: np.random.Generator, splits: int = 12
) -> tuple[list[list[int]], list[SurfacePoint]]:
    """A super-graph of the triangle mesh ``mesh`` with vertices at random points of it:
    each split puts a new vertex inside a random edge of the original mesh (splitting the
    two triangles at it) or inside a random triangle (fanning it into three)."""
    faces = [list(map(int, f)) for f in mesh.faces]
    points: list[SurfacePoint] = [("vertex", v) for v in range(mesh.vertex_count)]
    original = {frozenset(e): None for e in map(tuple, mesh.edges.tolist())}
    for _ in range(splits):
        w = len(points)
        if rng.random() < 0.5:
            k = int(rng.integers(len(faces)))
            weights = rng.dirichlet([2.0, 2.0, 2.0])
            # Only faces of the original mesh can host a face point.
            if k >= mesh.face_count or faces[k] != list(map(int, mesh.faces[k])):
                continue
            a, b, c = faces[k]
            faces[k : k + 1] = [[a, b, w], [b, c, w], [c, a, w]]
            # The split face moved; keep original face indices valid by appending.
            faces.append(faces.pop(k + 2))
            faces.append(faces.pop(k + 1))
            points.append(("face", k, weights.tolist()))
        else:
            u, v = (int(x) for x in mesh.edges[rng.integers(len(mesh.edges))])
            sides = [f for f in faces if u in f and v in f and _adjacent(f, u, v)]
            if len(sides) != 2 or frozenset((u, v)) not in original:
                continue
            for f in sides:
                i = f.index(u)
                first, second = (u, v) if f[(i + 1) % 3] == v else (v, u)
                x = next(z for z in f if z not in (u, v))
                faces.remove(f)
                faces += [[first, w, x], [w, second, x]]
            del original[frozenset((u, v))]
            points.append(("edge", u, v, float(rng.uniform(0.2, 0.8))))
    return faces, points


def _adjacent(face: list[int], u: int, v: int) -> bool:
    i = face.index(u)
    return v in (face[(i + 1) % 3], face[(i - 1) % 3])


@pytest.mark.parametrize(("method", "refine"), GENERAL_METHODS)
def test_surface_points_keep_identity_and_ends_exact(method: str, refine: int) -> None:
    """A → A through a super-graph with vertices inside A's edges and faces: nothing is
    degenerate, so every in-between is M_A itself (identity preserving, thesis §3.2)."""
    from conftest import random_convex_mesh, random_star_mesh

    rng = np.random.default_rng(5)
    for k in range(12):
        points, faces = (random_convex_mesh if k % 2 else random_star_mesh)(rng)
        a = im.Mesh.from_faces(points, faces)
        super_faces, surface = refined_super_graph(a, rng)
        correspondence = im.Correspondence(a, a, super_faces, surface, surface)
        assert correspondence.vertex_count > a.vertex_count
        expected = correspondence.positions("a")
        frames = im.Morph.general(correspondence, method=method, refine=refine).frames(
            [0.0, 0.3, 0.7, 1.0]
        )
        scale = float(np.linalg.norm(np.ptp(expected, axis=0)))
        assert np.array_equal(frames[0], expected) and np.array_equal(frames[-1], expected)
        for frame in frames[1:-1]:
            assert np.abs(frame - expected).max() <= 1e-9 * scale, (k, method)


def test_methods_not_available_under_collapses_say_so() -> None:
    c, p = cube(), pyramid()
    with pytest.raises(im.MethodNotApplicableError, match="only linear, two-phase"):
        im.Morph.general(apex_collapse(c, p), method="fag-edi")
    with pytest.raises(im.MethodNotApplicableError, match="triangle super-graph"):
        im.Morph.general(apex_collapse(c, p), method="intrinsic")
    with pytest.raises(ValueError, match="refine must be at least 0"):
        im.Morph.general(apex_collapse(c, p), method="two-phase", refine=-1)
    with pytest.raises(ValueError, match="unknown method 'magic'"):
        im.Morph.general(apex_collapse(c, p), method="magic")


def test_the_turned_apex_inverts_the_linear_path_but_not_intrinsic() -> None:
    """Thesis Fig. 6.10: under the collapse to an upside-down pyramid the linear path turns
    inside out around t = 1/3; `intrinsic` keeps a positive volume all the way."""
    example = im.examples.GENERAL_EXAMPLES["cube-to-turned-apex"]()
    times = np.linspace(0, 1, 101)
    correspondence = example.correspondence()
    linear = [m["volume"] for m in im.Morph.general(correspondence, method="linear").metrics(times)]
    inverted = [t for t, v in zip(times, linear, strict=True) if v <= 0]
    assert inverted and 0.2 <= min(inverted) <= 0.4, inverted
    intrinsic = im.Morph.general(correspondence, method="intrinsic").metrics(times)
    assert min(m["volume"] for m in intrinsic) > 0


@pytest.mark.parametrize(
    ("mesh", "fraction"),
    [("spot", 0.1), ("spot", 0.01), ("cheburashka", 0.1)],
)
def test_levels_of_detail_are_valid_and_morph(mesh: str, fraction: float) -> None:
    from conftest import data_file

    path = (
        data_file("spot", "spot_triangulated.obj")
        if mesh == "spot"
        else data_file("cheburashka-poses", "cheburashka.obj")
    )
    a = im.load(path)
    target = max(4, int(a.face_count * fraction))
    simplified, correspondence = im.simplify(a, faces=target)  # both validated on the way
    assert target - 2 <= simplified.face_count <= target
    assert simplified.euler_characteristic == 2
    for method in ("linear", "intrinsic"):
        frames = im.Morph.general(correspondence, method=method).frames([0.0, 0.5, 1.0])
        assert np.isfinite(frames).all()
        assert np.array_equal(frames[0], a.positions)
        assert np.array_equal(frames[-1], simplified.positions[correspondence.vertex_map_b()])


def test_cli_lod_writes_mesh_correspondence_and_morph(tmp_path: Path) -> None:
    from conftest import data_file

    source = data_file("spot", "spot_triangulated.obj")
    out = tmp_path / "lod"
    result = subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", "lod", str(source), "--faces", "586",
         "-o", str(out), "-q", "--frames", "3"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    simplified = im.load(out / "simplified.obj")
    assert simplified.face_count <= 586
    im.Correspondence.load(out / "correspondence.json", im.load(source), simplified)
    assert len(list((out / "morph").glob("frame_*.obj"))) == 3
    compared = tmp_path / "compare"
    result = subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", "compare", str(source),
         str(out / "simplified.obj"), "--correspondence", str(out / "correspondence.json"),
         "--methods", "linear,two-phase,intrinsic,fag-edi", "--frames", "3", "-q",
         "-o", str(compared)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    document = json.loads((compared / "metrics.json").read_text())
    assert document["methods"] == ["linear", "two-phase", "intrinsic"]
    assert "fag-edi" in document["skipped"]
    for rows in document["frames"].values():
        assert all(np.isfinite(row["volume_ratio"]) for row in rows)
