"""Shared fixtures: closed-form solids, random valid meshes, the public test data."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from intrimorph.report import random_rotation  # noqa: F401  (shared with the tests)

REPO = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("INTRIMORPH_TEST_DATA", REPO.parent / "shared" / "data"))


def data_file(*parts: str) -> Path:
    """A file of the public test data, or a skip with the reason when it is absent."""
    path = DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"public test data not found at {path} (set INTRIMORPH_TEST_DATA)")
    return path


#: The truth cases of issue 22: A, B remeshed, and the original B, whose vertex i is the
#: true image of A's vertex i (it lies on the remeshed surface).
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


def truth_case(name: str) -> tuple[Any, Any, Any]:
    """The meshes of truth case ``name``: A, the remeshed B and the original B (a skip
    with the reason when the data is absent)."""
    import intrimorph as im

    a, b, truth = (im.load(data_file(*parts)) for parts in TRUTH_CASES[name])
    return a, b, truth


CUBE_POSITIONS = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
    dtype=np.float64,
)
CUBE_FACES = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]

TETRAHEDRON_POSITIONS = np.array(
    [[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=np.float64
)
TETRAHEDRON_FACES = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]

OCTAHEDRON_POSITIONS = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64
)
OCTAHEDRON_FACES = [
    [0, 2, 4],
    [2, 1, 4],
    [1, 3, 4],
    [3, 0, 4],
    [2, 0, 5],
    [1, 2, 5],
    [3, 1, 5],
    [0, 3, 5],
]


ARTIFACTS = REPO / "test-artifacts"


def chromium_or_skip() -> str:
    """The Chromium the browser tests drive; CI must have one (``.ci/run`` installs
    Debian's), elsewhere the test is skipped."""
    import pytest

    from intrimorph.viewer import chromium_path

    found = chromium_path()
    if found is None:
        if os.environ.get("CI"):
            pytest.fail("CI must install Debian's chromium (see .ci/run)")
        pytest.skip("chromium is not installed")
    pytest.importorskip("playwright.sync_api")
    return found


@contextmanager
def browser_page(path: Path, width: int, height: int) -> Iterator[tuple[Any, list[str]]]:
    """A headless Chromium page opened on the local file ``path`` (file://), and the
    list that collects its console errors and uncaught exceptions from the start; the
    test is skipped where there is no Chromium (failed on CI)."""
    executable = chromium_or_skip()
    from playwright.sync_api import sync_playwright

    from intrimorph.viewer import CHROMIUM_FLAGS

    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=executable, args=CHROMIUM_FLAGS)
        page = browser.new_page(viewport={"width": width, "height": height})
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(path.as_uri())
        try:
            yield page, errors
        finally:
            browser.close()


def write_obj(path: Path, positions: np.ndarray, faces: list[list[int]]) -> Path:
    lines = [f"v {p[0]!r} {p[1]!r} {p[2]!r}" for p in np.asarray(positions, dtype=float).tolist()]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def random_convex_mesh(
    rng: np.random.Generator, count: int = 30
) -> tuple[np.ndarray, list[list[int]]]:
    """Triangulated convex hull of random points on an ellipsoid-ish cloud."""
    from scipy.spatial import ConvexHull

    points = rng.normal(size=(count, 3)) * rng.uniform(0.5, 2.0, size=3)
    hull = ConvexHull(points)
    used = np.unique(hull.simplices)
    remap = -np.ones(count, dtype=int)
    remap[used] = np.arange(len(used))
    faces = []
    centre = points[used].mean(axis=0)
    for tri in hull.simplices:
        a, b, c = points[tri]
        if np.cross(b - a, c - a) @ (a - centre) < 0:
            tri = tri[[0, 2, 1]]
        faces.append(remap[tri].tolist())
    return points[used], faces


def random_star_mesh(
    rng: np.random.Generator, count: int = 40
) -> tuple[np.ndarray, list[list[int]]]:
    """A non-convex star-shaped mesh: a convex hull of directions with random radii, so
    that it has reflex edges."""
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    unit, faces = random_convex_mesh_from(directions)
    radii = rng.uniform(0.6, 1.4, size=len(unit))
    return unit * radii[:, None], faces


def random_convex_mesh_from(points: np.ndarray) -> tuple[np.ndarray, list[list[int]]]:
    from scipy.spatial import ConvexHull

    hull = ConvexHull(points)
    faces = []
    for tri in hull.simplices:
        a, b, c = points[tri]
        if np.cross(b - a, c - a) @ a < 0:
            tri = tri[[0, 2, 1]]
        faces.append(tri.tolist())
    return points, faces


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def loop_remeshed(mesh: Any) -> Any:
    """Another meshing of ``mesh``'s surface, no vertex shared: Loop-subdivided once,
    simplified back to its faces, every vertex moved onto its nearest point of ``mesh``
    (the hidden pairs' remesher: benchmarks/quality_common.py's ``remeshed_copy``, kept
    there too since benchmarks do not import the tests)."""
    import trimesh

    import intrimorph as im
    from intrimorph.domain import closest_points

    vertices, faces = trimesh.remesh.subdivide_loop(
        mesh.positions, mesh.face_vertices.reshape(-1, 3), iterations=1
    )
    simplified, _ = im.simplify(im.Mesh.from_faces(vertices, faces), faces=mesh.face_count)
    return simplified.with_positions(closest_points(simplified.positions, mesh))


def one_ring(triangles: np.ndarray, vertex: int) -> np.ndarray:
    """(k,) int64, sorted: ``vertex`` and its neighbours in ``triangles`` (T, 3)."""
    return np.unique(triangles[(triangles == vertex).any(axis=1)])


def folded_sphere() -> tuple[Any, np.ndarray, np.ndarray, int]:
    """An icosphere and a far end on it whose vertex 0 sits on a vertex two rings away
    (its fan folds through its neighbours), with the anchors such a far end has, and the
    folded vertex's new far vertex."""
    import trimesh

    import intrimorph as im

    sphere = trimesh.creation.icosphere(subdivisions=3)
    far = im.Mesh.from_faces(sphere.vertices, sphere.faces, name="B")
    triangles = far.face_vertices.reshape(-1, 3)
    ring = one_ring(triangles, 0)
    second = np.setdiff1d(np.unique(triangles[np.isin(triangles, ring).any(axis=1)]), ring)
    far_end = far.positions.copy()
    far_end[0] = far.positions[second[0]]
    anchors = np.arange(far.vertex_count)
    anchors[0] = second[0]
    return far, far_end, anchors, int(second[0])
