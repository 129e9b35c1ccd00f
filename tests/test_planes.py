"""The thesis's chapter 5 methods, `fag-edi` and `fag-egi`: exact reconstruction, the
criteria of ch. 3.2, the thesis's findings (Figs. 5.6, 5.7) and clear refusals."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from test_criteria import PAIRS, TIMES, assert_moves_rigidly, diagonal

import intrimorph as im

from conftest import random_convex_mesh

#: Each method with each source of normals.
PLANE_METHODS = [("fag-edi", "frames"), ("fag-edi", "thesis"), ("fag-egi", "frames")]


def plan(a: im.Mesh, b: im.Mesh, method: str, normals: str) -> im.Morph:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", im.TriangulationWarning)
        return im.Morph(a, b, method=method, normals=normals)  # type: ignore[arg-type]


def applicable(method: str, normals: str) -> list[tuple[str, im.Mesh, im.Mesh]]:
    """The criteria pairs the method applies to; the others must be refused clearly."""
    chosen = []
    for name, a, b in PAIRS:
        try:
            plan(a, b, method, normals)
        except im.MethodNotApplicableError as error:
            text = str(error)
            assert text.startswith(f"{method} does not apply: "), text
            assert ("do not fix it" in text) or ("is not convex" in text), text
            continue
        chosen.append((name, a, b))
    return chosen


@pytest.fixture(scope="module", params=PLANE_METHODS, ids=lambda p: f"{p[0]}-{p[1]}")
def method_pairs(request: pytest.FixtureRequest) -> tuple[str, str, list]:
    method, normals = request.param
    pairs = applicable(method, normals)
    # Regular solids, random convex hulls, star meshes with reflex edges, prisms.
    assert len(pairs) >= 30, f"{method} applies to only {len(pairs)} pairs"
    return method, normals, pairs


def test_identity_preserving(method_pairs: tuple[str, str, list]) -> None:
    """A → A gives A: the own planes (EDI) and own areas (EGI) rebuild the mesh."""
    method, normals, pairs = method_pairs
    for name, a, _ in pairs:
        morph = plan(a, a, method, normals)
        for t in TIMES:
            error = np.abs(morph.evaluate(t) - a.positions).max()
            assert error <= 1e-9 * diagonal(a.positions), f"{name} at t={t}: {error:.3e}"


def test_endpoints_exact(method_pairs: tuple[str, str, list]) -> None:
    method, normals, pairs = method_pairs
    for name, a, b in pairs:
        morph = plan(a, b, method, normals)
        assert np.array_equal(morph.evaluate(0.0), a.positions), name
        assert np.array_equal(morph.evaluate(1.0), b.positions), name


def vertex_condition(mesh: im.Mesh) -> float:
    """The largest condition number of a vertex's Σ N Nᵀ over its faces: how weakly the
    planes fix the worst-placed vertex."""
    incident: list[list[int]] = [[] for _ in range(mesh.vertex_count)]
    for f, face in enumerate(mesh.faces):
        for v in face:
            incident[v].append(f)
    worst = 1.0
    for faces in incident:
        normals = mesh.face_normals[faces]
        eigenvalues = np.linalg.eigvalsh(normals.T @ normals)
        worst = max(worst, eigenvalues[-1] / max(eigenvalues[0], 1e-300))
    return worst


def test_translation_and_rotation_invariant(method_pairs: tuple[str, str, list]) -> None:
    """To 1e-9 of the diagonal. Where the planes barely fix a vertex (condition κ of its
    Σ N Nᵀ above 1e4: nearly coplanar faces of a random hull, one pair here) the fit
    amplifies the normals' rounding by ~κ²: measured 1.6e-8 (frame normals) and 2.5e-7
    (thesis normals) at κ = 6.9e4; the bound there is 1e-5."""
    method, normals, pairs = method_pairs
    rng = np.random.default_rng(17)
    for k, (name, a, b) in enumerate(pairs):
        condition = max(vertex_condition(a), vertex_condition(b))
        scale = diagonal(np.vstack([a.positions, b.positions])) * (1e4 if condition > 1e4 else 1)
        assert_moves_rigidly(
            name, a, b, lambda x, y: plan(x, y, method, normals), rng, k % 3 == 0, scale
        )


@pytest.mark.parametrize("method", ["fag-edi", "fag-egi"])
def test_random_convex_polyhedra_rebuild_from_their_own_data(method: str) -> None:
    rng = np.random.default_rng(23)
    rebuilt = 0
    for _ in range(12):
        points, faces = random_convex_mesh(rng)
        a = im.Mesh.from_faces(points, faces)
        try:
            morph = plan(a, a, method, "frames")
        except im.MethodNotApplicableError:
            continue  # a hull point on an edge: its planes meet in a line
        error = np.abs(morph.evaluate(0.37) - a.positions).max()
        assert error <= 1e-9 * diagonal(points), error
        rebuilt += 1
    assert rebuilt >= 8


@pytest.mark.parametrize("method", ["fag-edi", "fag-egi"])
def test_tetrahedra_do_not_turn_inside_out(method: str) -> None:
    """Fig. 5.6: the linear path inverts the 180°-apart tetrahedra, the connected EDI (and
    EGI) interpolation does not."""
    example = im.load_example("tetrahedra")
    times = np.linspace(0, 1, 101)
    linear = [m["volume"] for m in im.Morph(example.a, example.b, method="linear").metrics(times)]
    assert min(linear) <= 0
    metrics = plan(example.a, example.b, method, "frames").metrics(times)
    volumes = np.array([m["volume"] for m in metrics])
    lerped = np.array([m["volume_lerp"] for m in metrics])
    assert (volumes > 0).all()
    assert (np.abs(volumes / lerped - 1) <= 0.10).all()


@pytest.mark.parametrize("example", ["cubes", "octahedra"])
@pytest.mark.parametrize("method", ["fag-edi", "fag-egi"])
def test_vertices_on_more_than_three_faces_show_defects_in_between(
    example: str, method: str
) -> None:
    """Fig. 5.7: where more than three faces meet at a vertex their interpolated planes no
    longer meet at one point — non-zero defects in between, zero at the ends. The
    tetrahedra (three faces per vertex) have none."""
    times = np.linspace(0, 1, 11)
    pair = im.load_example(example)
    defects = [
        m["vertex_defect_max"]
        for m in plan(pair.a, pair.b, method, "frames").metrics(times, closure=True)
    ]
    assert defects[0] == 0 and defects[-1] == 0
    assert min(defects[1:-1]) > 1e-4, defects
    tetrahedra = im.load_example("tetrahedra")
    metrics = plan(tetrahedra.a, tetrahedra.b, method, "frames").metrics(times, closure=True)
    assert max(m["vertex_defect_max"] for m in metrics) < 1e-12


def test_area_fit_closes_the_areas_and_meets_them_where_it_can() -> None:
    """Lerped areas on interpolated normals break Minkowski's Σ A N = 0; after closing them
    the fit meets them to rounding on the tetrahedra (three faces per vertex) and settles
    at a least-squares minimum on the octahedra, never silently."""
    times = np.linspace(0.1, 0.9, 5)
    tetrahedra = im.load_example("tetrahedra")
    for m in plan(tetrahedra.a, tetrahedra.b, "fag-egi", "frames").metrics(times, closure=True):
        assert m["area_closure_change"] > 1e-5  # the lerped areas do not close
        assert m["area_residual_max"] < 1e-10 and m["area_converged"] is True
    octahedra = im.load_example("octahedra")
    for m in plan(octahedra.a, octahedra.b, "fag-egi", "frames").metrics(times, closure=True):
        assert 0 < m["area_residual_max"] < 1e-2 and m["area_converged"] is True
    for m in plan(octahedra.a, octahedra.b, "fag-edi", "frames").metrics(times, closure=True):
        assert m["area_residual_max"] is None and m["area_converged"] is None


def test_flat_regions_and_reflex_faces_are_refused_with_the_element() -> None:
    figure = im.load_example("figure")
    with pytest.raises(im.MethodNotApplicableError, match=r"vertex v\d+ of A: the planes"):
        plan(figure.a, figure.b, "fag-edi", "frames")
    corners = [[0, 0], [2, 0], [2, 0.6], [0.6, 0.6], [0.6, 2], [0, 2]]
    points = np.array([[x, y, z] for z in (0.0, 1.0) for x, y in corners], dtype=float)
    faces = [list(range(5, -1, -1)), list(range(6, 12))]
    faces += [[i, (i + 1) % 6, (i + 1) % 6 + 6, i + 6] for i in range(6)]
    l_prism = im.Mesh.from_faces(points, faces)
    plan(l_prism, l_prism, "fag-edi", "frames")  # planes do fix an L-prism
    with pytest.raises(im.MethodNotApplicableError, match=r"face f\d+ of A is not convex"):
        plan(l_prism, l_prism, "fag-egi", "frames")


def test_cli_refuses_a_method_that_does_not_apply(tmp_path: Path) -> None:
    figure = im.load_example("figure")
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    im.save(figure.a, a)
    im.save(figure.b, b)
    result = subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", "morph", str(a), str(b), "--method",
         "fag-edi", "-o", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    assert "fag-edi does not apply" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


def test_compare_leaves_out_methods_that_do_not_apply(tmp_path: Path) -> None:
    from intrimorph.report import compare

    horns = im.load_example("horns")
    with pytest.warns(im.MethodSkippedWarning, match="fag-egi does not apply"):
        document = compare(horns.a, horns.b, ["intrinsic", "fag-egi"], tmp_path / "cmp", frames=3)
    assert document["methods"] == ["intrinsic"] and "fag-egi" in document["skipped"]
    page = (tmp_path / "cmp" / "index.html").read_text()
    assert "Left out" in page and "fag-egi</code>: fag-egi does not apply" in page


def test_write_morph_records_the_defects(tmp_path: Path) -> None:
    import json

    pair = im.load_example("octahedra")
    im.write_morph(plan(pair.a, pair.b, "fag-edi", "thesis"), tmp_path / "m", 5)
    frames = json.loads((tmp_path / "m" / "metrics.json").read_text())["frames"]
    assert frames[2]["vertex_defect_max"] > 0 and frames[0]["vertex_defect_max"] == 0
