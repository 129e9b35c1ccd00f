"""General correspondences from Python and the CLI: the file round-trips, names its pair
by content, and every refusal carries the rule it breaks (thesis §4.2.1)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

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


# ---- hostile files: each refusal names the file, the element and the rule --------------


def edited_file(tmp_path: Path, change: Any) -> Path:
    """The cube → pyramid collapse's file with ``change(document)`` applied."""
    document = apex_collapse(cube(), pyramid()).to_json()
    change(document)
    path = tmp_path / "corr.json"
    path.write_text(json.dumps(document))
    return path


def setter(key: str, index: int | None, value: Any) -> Any:
    def change(document: dict[str, Any]) -> None:
        if index is None:
            document[key] = value
        else:
            document[key][index] = value

    return change


def faces_set(value: Any) -> Any:
    def change(document: dict[str, Any]) -> None:
        document["super_graph"]["faces"] = value

    return change


@pytest.mark.parametrize(
    ("change", "rule", "fragment"),
    [
        (setter("to_b", 0, {"vertex": -1}), "surface_point", "to_b[0]: vertex -1 is not one of"),
        (setter("to_b", 0, {"vertex": 2**70}), "surface_point", "vertex 11805916207174113034"),
        (setter("to_b", 0, {"vertex": 2**32}), "surface_point", "to_b[0]: vertex 4294967296"),
        (setter("to_b", 0, {"vertex": 5}), "surface_point", "(a whole number from 0 to 4)"),
        (setter("to_b", 0, {"vertex": 1.5}), "surface_point", "to_b[0]: vertex 1.5 is not one of"),
        (setter("to_b", 0, {"vertex": True}), "surface_point", "to_b[0]: vertex True"),
        (setter("to_b", 0, {"vertex": "0"}), "surface_point", "to_b[0]: vertex '0'"),
        (setter("to_a", 1, {"edge": [0, 1], "s": "half"}), "surface_point", "s 'half' is not a"),
        (setter("to_a", 1, {"edge": [0], "s": 0.5}), "format", "to_a[1]: an edge point is"),
        (setter("to_a", 1, {"edge": [0, 2**40], "s": 0.5}), "surface_point", "to_a[1]: vertex 1"),
        (setter("to_a", 1, {"face": -3, "weights": [1, 0]}), "surface_point", "to_a[1]: face -3"),
        (setter("to_a", 1, {"face": 0, "weights": "abc"}), "format", "to_a[1]: a face point is"),
        (setter("to_a", 1, {"face": 0, "weights": [1, None]}), "surface_point", "weight None"),
        (setter("to_a", 1, 7), "format", "to_a[1] is 7: a surface point is an object"),
        (setter("to_a", 1, {"vertex": 0, "face": 1}), "format", "with one of 'vertex'"),
        (setter("to_a", None, {"vertex": 0}), "format", "to_a must be a list"),
        (faces_set("abc"), "super_graph", "super_graph.faces must be a list of faces, not 'abc'"),
        (faces_set({"a": 1}), "super_graph", "super_graph.faces must be a list"),
        (faces_set(5), "super_graph", "super_graph.faces must be a list of faces, not 5"),
        (faces_set([[0, 1, 2], "abc"]), "super_graph", "super_graph.faces[1] must be a list"),
        (faces_set([[0, 1, -1]]), "super_graph", "super_graph.faces[0][2] is -1"),
        (faces_set([[0, 1, 2**70]]), "super_graph", "faces[0][2] is 1180591620717411303424"),
        (faces_set([[0, 1, 2.0]]), "super_graph", "super_graph.faces[0][2] is 2.0"),
        (setter("version", None, True), "format", "version True is not supported"),
        (setter("version", None, "1"), "format", "version '1' is not supported"),
        (setter("format", None, "other"), "format", "not an intrimorph-correspondence file"),
        (setter("a", None, "abc"), "mesh_hash", "made for another A"),
        (setter("super_graph", None, []), "format", "super_graph must be an object"),
    ],
)  # fmt: skip
def test_malformed_correspondence_files_name_the_element_and_the_rule(
    change: Any, rule: str, fragment: str, tmp_path: Path
) -> None:
    path = edited_file(tmp_path, change)
    with pytest.raises(im.CorrespondenceError) as caught:
        im.Correspondence.load(path, cube(), pyramid())
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and fragment in message, message
    assert caught.value.rule == rule and "\n" not in message


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ('{"format": NaN}', "NaN is not a number JSON allows"),
        ('{"format": Infinity}', "Infinity is not a number JSON allows"),
        ('{"format": -Infinity}', "-Infinity is not a number JSON allows"),
        ('{"format": 1e400}', "the number '1e400' is too large for a float"),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        ('{"format": ' + "9" * 5000 + "}", "cannot read"),
        ("\xff\xfe", "not UTF-8 text"),
    ],
)
def test_unreadable_correspondence_json_is_one_line(
    text: str, fragment: str, tmp_path: Path
) -> None:
    path = tmp_path / "corr.json"
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(im.CorrespondenceError, match=re.escape(fragment)) as caught:
        im.Correspondence.load(path, cube(), pyramid())
    assert caught.value.rule == "format" and "\n" not in str(caught.value)
    assert str(caught.value).startswith(str(path))


def test_infinity_in_a_point_is_refused_and_a_directory_says_so(tmp_path: Path) -> None:
    document = apex_collapse(cube(), pyramid()).to_json()
    text = json.dumps(document).replace('{"vertex": 1}', '{"edge": [0, 1], "s": Infinity}', 1)
    path = tmp_path / "corr.json"
    path.write_text(text)
    with pytest.raises(im.CorrespondenceError, match="Infinity is not a number"):
        im.Correspondence.load(path, cube(), pyramid())
    with pytest.raises(im.CorrespondenceError, match="is a directory"):
        im.Correspondence.load(tmp_path, cube(), pyramid())


def test_the_api_refuses_out_of_range_points_before_the_engine() -> None:
    """Indices beyond 32 bits overflowed in the engine's conversion (OverflowError)."""
    c, p = cube(), pyramid()
    identity = [("vertex", v) for v in range(8)]
    for bad in (-1, 2**32, 2**70):
        with pytest.raises(im.CorrespondenceError, match=f"to_b\\[0\\]: vertex {bad}") as caught:
            im.Correspondence(c, p, c.faces, identity, [("vertex", bad), *identity[1:]])
        assert caught.value.rule == "surface_point"
    with pytest.raises(im.CorrespondenceError, match="to_b has 7 entries"):
        im.Correspondence.by_collapse(c, p, [0] * 7)


def test_cli_validate_with_a_hostile_correspondence_exits_2_on_one_line(tmp_path: Path) -> None:
    c, p = cube(), pyramid()
    im.save(c, tmp_path / "a.obj")
    im.save(p, tmp_path / "b.obj")
    a, b = im.load(tmp_path / "a.obj"), im.load(tmp_path / "b.obj")
    document = im.Correspondence.by_collapse(a, b, [0, 1, 2, 3, 4, 4, 4, 4]).to_json()
    document["to_b"][0] = {"vertex": 2**70}
    path = tmp_path / "corr.json"
    path.write_text(json.dumps(document))
    result = subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", "validate", str(tmp_path / "a.obj"),
         str(tmp_path / "b.obj"), "--correspondence", str(path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and "to_b[0]: vertex 1180591620717411303424" in errors[0]
