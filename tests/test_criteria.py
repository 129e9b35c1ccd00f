"""The thesis's criteria (ch. 3.2) as property tests over many random valid meshes and
rigid motions: identity preserving, endpoints exact, translation and rotation invariant."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator

import numpy as np
import pytest

import intrimorph as im
from intrimorph.report import rigid_alignment_error

from conftest import (
    CUBE_FACES,
    CUBE_POSITIONS,
    OCTAHEDRON_FACES,
    OCTAHEDRON_POSITIONS,
    TETRAHEDRON_FACES,
    TETRAHEDRON_POSITIONS,
    random_convex_mesh,
    random_rotation,
    random_star_mesh,
)

INTRINSIC_METHODS = ["two-phase", "two-phase-frames", "intrinsic", "intrinsic+refine", "dg-blend"]
TIMES = [0.13, 0.5, 0.81]


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    return im.examples.rotation(axis, angle)


def prism(rng: np.random.Generator) -> tuple[np.ndarray, list[list[int]]]:
    """A prism over a random convex n-gon (quads and two n-gons), sheared."""
    n = int(rng.integers(3, 9))
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    radii = rng.uniform(0.7, 1.3, n)
    base = np.c_[radii * np.cos(angles), radii * np.sin(angles)]
    from scipy.spatial import ConvexHull

    base = base[ConvexHull(base).vertices]  # counter-clockwise, convex
    n = len(base)
    height = rng.uniform(0.5, 2)
    shear = rng.normal(size=2) * 0.3
    points = np.array(
        [[x, y, 0.0] for x, y in base] + [[x + shear[0], y + shear[1], height] for x, y in base]
    )
    faces = [list(range(n - 1, -1, -1)), list(range(n, 2 * n))]
    faces += [[i, (i + 1) % n, (i + 1) % n + n, i + n] for i in range(n)]
    return points, faces


def l_prism(rng: np.random.Generator) -> tuple[np.ndarray, list[list[int]]]:
    """An L-shaped prism: non-convex hexagon caps and one reflex edge."""
    w, h = rng.uniform(0.3, 0.8, 2)
    corners = [[0, 0], [2, 0], [2, w], [w, w], [w, 2], [0, 2]]
    height = rng.uniform(0.5, 2)
    points = np.array([[x, y, z] for z in (0.0, height) for x, y in corners], dtype=float)
    del h
    faces = [list(range(5, -1, -1)), list(range(6, 12))]
    faces += [[i, (i + 1) % 6, (i + 1) % 6 + 6, i + 6] for i in range(6)]
    return points, faces


def icosahedron() -> tuple[np.ndarray, list[list[int]]]:
    import trimesh

    ico = trimesh.creation.icosahedron()
    return np.asarray(ico.vertices), np.asarray(ico.faces).tolist()


def affine_copy(points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A non-rigid linear image (keeps every face planar): stretch, shear, turn."""
    matrix = np.eye(3) + rng.normal(size=(3, 3)) * 0.25
    if np.linalg.det(matrix) < 0.2:
        matrix = np.eye(3) * rng.uniform(0.6, 1.5)
    return points @ matrix.T @ random_rotation(rng).T


def mesh_pairs(count: int = 56) -> Iterator[tuple[str, im.Mesh, im.Mesh]]:
    """Random valid pairs with identical connectivity, and regular solids."""
    rng = np.random.default_rng(7)
    fixed = [
        ("cube", CUBE_POSITIONS, CUBE_FACES),
        ("tetrahedron", TETRAHEDRON_POSITIONS, TETRAHEDRON_FACES),
        ("octahedron", OCTAHEDRON_POSITIONS, OCTAHEDRON_FACES),
        ("icosahedron", *icosahedron()),
    ]
    for name, points, faces in fixed:
        a = im.Mesh.from_faces(points, faces, name=name)
        # The regular solid against a stretched, turned copy, and against itself turned:
        # every dihedral ties, so the start must be chosen by topology.
        yield name, a, a.with_positions(affine_copy(points, rng))
        yield f"{name} turned", a, a.with_positions(points @ random_rotation(rng).T)
    for name in im.EXAMPLES:  # coplanar faces (figure, horns), ties (regular shapes)
        example = im.load_example(name)
        yield f"example {name}", example.a, example.b
    makers = [random_convex_mesh, random_star_mesh, prism, l_prism]
    for k in range(count - 2 * len(fixed) - len(im.EXAMPLES)):
        maker = makers[k % len(makers)]
        points, faces = maker(rng)
        a = im.Mesh.from_faces(points, faces, name=f"{maker.__name__} {k}")
        if maker in (random_convex_mesh, random_star_mesh) and k % 8 < 4:
            # A non-affine change: move every vertex on its own.
            other = points + rng.normal(size=points.shape) * 0.05 * np.abs(points).max()
            other = other @ random_rotation(rng).T
        else:
            other = affine_copy(points, rng)
        yield a.name, a, a.with_positions(other)


PAIRS = list(mesh_pairs())


def diagonal(points: np.ndarray) -> float:
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def plan(a: im.Mesh, b: im.Mesh, method: str) -> im.Morph:
    """``intrinsic+refine`` stands for `intrinsic` with two refinement steps."""
    refine = 2 if method == "intrinsic+refine" else 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", im.TriangulationWarning)
        return im.Morph(a, b, method=method.removesuffix("+refine"), refine=refine)


def test_enough_meshes_of_every_kind() -> None:
    assert len(PAIRS) >= 50
    sizes = {s for _, a, _ in PAIRS for s in a.face_size_histogram()}
    assert {3, 4}.issubset(sizes) and max(sizes) >= 5, "triangles, quads and larger polygons"
    assert any((a.dihedral_angles < 0).any() for _, a, _ in PAIRS), "reflex edges"


@pytest.mark.parametrize("method", INTRINSIC_METHODS)
def test_identity_preserving(method: str) -> None:
    for name, a, _ in PAIRS:
        morph = plan(a, a, method)
        tolerance = 1e-9 * diagonal(a.positions)
        for t in TIMES:
            error = np.abs(morph.evaluate(t) - a.positions).max()
            assert error <= tolerance, f"{name} at t={t}: {error:.3e}"


@pytest.mark.parametrize("method", [*INTRINSIC_METHODS, "linear"])
def test_endpoints_exact(method: str) -> None:
    for name, a, b in PAIRS:
        morph = plan(a, b, method)
        assert np.array_equal(morph.evaluate(0.0), a.positions), name
        assert np.array_equal(morph.evaluate(1.0), b.positions), name


def assert_moves_rigidly(
    name: str,
    a: im.Mesh,
    b: im.Mesh,
    make: Callable[[im.Mesh, im.Mesh], im.Morph],
    rng: np.random.Generator,
    half_turns: bool,
    scale: float,
) -> None:
    """Moving A and B by rigid motions (exact half turns when ``half_turns``) moves every
    in-between rigidly, and translating them translates it by the lerp, to 1e-9·scale."""
    reference = make(a, b).frames(TIMES)
    if half_turns:
        ra = rotation_about(rng.normal(size=3), np.pi)
        rb = rotation_about(rng.normal(size=3), np.pi)
    else:
        ra, rb = random_rotation(rng), random_rotation(rng)
    xa, xb = rng.normal(size=3) * 10, rng.normal(size=3) * 10
    moved = make(
        a.with_positions(a.positions @ ra.T + xa), b.with_positions(b.positions @ rb.T + xb)
    ).frames(TIMES)
    translated = make(
        a.with_positions(a.positions + xa), b.with_positions(b.positions + xb)
    ).frames(TIMES)
    for i, t in enumerate(TIMES):
        error = rigid_alignment_error(moved[i], reference[i])
        assert error <= 1e-9 * scale, f"{name} rotated, t={t}: {error:.3e}"
        shift = (1 - t) * xa + t * xb
        error = np.abs(translated[i] - shift - reference[i]).max()
        assert error <= 1e-9 * scale, f"{name} translated, t={t}: {error:.3e}"


@pytest.mark.parametrize("method", INTRINSIC_METHODS)
def test_translation_and_rotation_invariant(method: str) -> None:
    rng = np.random.default_rng(11)
    for k, (name, a, b) in enumerate(PAIRS):
        scale = diagonal(np.vstack([a.positions, b.positions]))
        # Random motions, and exact half turns every third pair.
        assert_moves_rigidly(name, a, b, lambda x, y: plan(x, y, method), rng, k % 3 == 0, scale)


def relabelled(mesh: im.Mesh, vertex_order: np.ndarray, face_order: np.ndarray) -> im.Mesh:
    """The same surface with vertex k moved to position k of ``vertex_order``'s inverse and
    faces listed in ``face_order``, each starting at a different corner."""
    inverse = np.empty_like(vertex_order)
    inverse[vertex_order] = np.arange(len(vertex_order))
    all_faces = mesh.faces
    faces = [all_faces[f] for f in face_order]
    faces = [
        [int(inverse[v]) for v in f[k % len(f) :] + f[: k % len(f)]] for k, f in enumerate(faces)
    ]
    return im.Mesh.from_faces(mesh.positions[vertex_order], faces, name=mesh.name)


@pytest.mark.parametrize("name", ["cheburashka"])
def test_intrinsic_is_independent_of_labels(name: str) -> None:
    """Relabelling the vertices and faces of both inputs by one random permutation gives
    the same in-betweens (relabelled) for `intrinsic`; `two-phase` changes."""
    from conftest import data_file

    if name == "figure":
        example = im.load_example("figure")
        a, b = example.a, example.b
    else:
        a = im.load(data_file("cheburashka-poses", "cheburashka.obj"))
        b = im.load(data_file("cheburashka-poses", "cheburashka__cheburashka-01.obj"))
    rng = np.random.default_rng(5)
    vertex_order = rng.permutation(a.vertex_count)
    face_order = rng.permutation(a.face_count)
    a2, b2 = relabelled(a, vertex_order, face_order), relabelled(b, vertex_order, face_order)
    scale = diagonal(np.vstack([a.positions, b.positions]))
    changes = {}
    for method in ("intrinsic", "intrinsic+refine", "dg-blend", "two-phase"):
        original = plan(a, b, method).frames(TIMES)
        again = plan(a2, b2, method).frames(TIMES)
        changes[method] = float(np.abs(again - original[:, vertex_order]).max()) / scale
    print(f"relabelling changes (relative): {changes}")
    assert max(changes[m] for m in ("intrinsic", "intrinsic+refine", "dg-blend")) <= 1e-9, changes
    if name == "cheburashka":
        assert changes["two-phase"] > 1e-3, "the thesis's propagation depends on the order"


def test_linear_is_not_rotation_invariant() -> None:
    """The criterion can fail: the baseline fails it."""
    _, a, b = PAIRS[0]
    rng = np.random.default_rng(3)
    reference = plan(a, b, "linear").evaluate(0.5)
    moved = plan(a, b.with_positions(b.positions @ random_rotation(rng).T), "linear").evaluate(0.5)
    assert rigid_alignment_error(moved, reference) > 1e-3 * diagonal(a.positions)


@pytest.mark.parametrize("method", INTRINSIC_METHODS)
def test_thesis_tetrahedra_stay_outside_in(method: str) -> None:
    """Figs. 2.4/6.3: over 101 samples the linear path's signed volume reaches ≤ 0, the
    two-phase methods keep it positive and within 10 % of the lerped volume."""
    example = im.load_example("tetrahedra")
    times = np.linspace(0, 1, 101)
    linear = [m["volume"] for m in plan(example.a, example.b, "linear").metrics(times)]
    assert min(linear) <= 0
    metrics = plan(example.a, example.b, method).metrics(times)
    volumes = np.array([m["volume"] for m in metrics])
    lerped = np.array([m["volume_lerp"] for m in metrics])
    assert (volumes > 0).all()
    assert (np.abs(volumes / lerped - 1) <= 0.10).all()


@pytest.mark.parametrize("method", INTRINSIC_METHODS)
def test_parallel_frames_match_single_evaluations(method: str) -> None:
    _, a, b = PAIRS[20]
    morph = plan(a, b, method)
    times = np.linspace(0.01, 0.99, 40)
    frames = morph.frames(times)
    for t, frame in zip(times, frames, strict=True):
        assert np.array_equal(frame, morph.evaluate(t))


@pytest.mark.parametrize("method", INTRINSIC_METHODS)
def test_real_poses_give_finite_in_betweens(method: str) -> None:
    from conftest import data_file

    a = im.load(data_file("smpl-man-woman", "human_man.obj"))
    b = im.load(data_file("smpl-man-woman", "human_woman.obj"))
    frames = plan(a, b, method).frames([0.25, 0.5, 0.75])
    assert np.isfinite(frames).all()


@pytest.mark.parametrize(
    ("pose", "bound"),
    [
        (("cheburashka-poses", "cheburashka.obj", "cheburashka__cheburashka-01.obj"), 0.0035),
        (("cheburashka-poses", "cheburashka.obj", "cheburashka__cheburashka-08.obj"), 0.0035),
        (("smpl-man-woman", "human_man.obj", "human_woman.obj"), 0.001),
    ],
)
def test_intrinsic_quality_on_public_pose_pairs(pose: tuple[str, str, str], bound: float) -> None:
    """Issue #5's quality bar at t = 0.25, 0.5, 0.75: mean relative edge error within the
    bound and below `dg-blend`'s on every frame, and refinement lowers it further."""
    from conftest import data_file

    folder, first, second = pose
    a, b = im.load(data_file(folder, first)), im.load(data_file(folder, second))
    times = [0.25, 0.5, 0.75]

    def errors(method: str, refine: int = 0) -> list[float]:
        morph = im.Morph(a, b, method=method, refine=refine)
        return [frame["mean_edge_error"] for frame in morph.metrics(times)]

    intrinsic, baseline, refined = errors("intrinsic"), errors("dg-blend"), errors("intrinsic", 2)
    for t, ours, theirs, better in zip(times, intrinsic, baseline, refined, strict=True):
        assert ours <= bound, f"t={t}: {ours:.5f} > {bound}"
        assert ours < theirs, f"t={t}: intrinsic {ours:.5f} ≥ dg-blend {theirs:.5f}"
        assert better < 0.7 * ours, f"t={t}: refined {better:.5f} against {ours:.5f}"
