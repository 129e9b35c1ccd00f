"""The engine's numeric promises: a documented coordinate range enforced at validation,
no native panic reaching Python, times refused outside [0, 1], and A → A giving A for
every method on polygon meshes whose faces are off their planes."""

from __future__ import annotations

import json
import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import intrimorph as im
from intrimorph import _core
from intrimorph.errors import (
    CoordinateRangeError,
    InternalError,
    IntrimorphError,
    InvalidMeshError,
    MethodNotApplicableError,
)

from conftest import CUBE_FACES, CUBE_POSITIONS, OCTAHEDRON_FACES, OCTAHEDRON_POSITIONS, data_file


def bumpy_quad_sphere(rings: int = 9, segments: int = 12, bump: float = 2e-5) -> im.Mesh:
    """A latitude–longitude sphere of quads (triangle fans at the poles) whose vertices'
    radii vary, so that every quad is off its plane — by less than the default planarity
    tolerance, so the morph keeps them whole."""
    positions = [[0.0, 0.0, 1.0]]
    for r in range(1, rings):
        polar = math.pi * r / rings
        for s in range(segments):
            azimuth = math.tau * s / segments
            radius = 1.0 + bump * (((5 * r + 3 * s) % 7) - 3.0)
            positions.append(
                [
                    radius * math.sin(polar) * math.cos(azimuth),
                    radius * math.sin(polar) * math.sin(azimuth),
                    radius * math.cos(polar),
                ]
            )
    positions.append([0.0, 0.0, -1.0])
    south = len(positions) - 1

    def ring(r: int, s: int) -> int:
        return 1 + (r - 1) * segments + s % segments

    faces: list[list[int]] = []
    for s in range(segments):
        faces.append([0, ring(1, s), ring(1, s + 1)])
        faces.append([south, ring(rings - 1, s + 1), ring(rings - 1, s)])
        for r in range(1, rings - 1):
            faces.append([ring(r, s), ring(r + 1, s), ring(r + 1, s + 1), ring(r, s + 1)])
    return im.Mesh.from_faces(np.array(positions), faces, name="bumpy")


def identity_errors(mesh: im.Mesh) -> dict[str, float]:
    """Per method, the largest distance of A → A from A at t = 1/4, 1/2, 3/4 over the
    bounding-box diagonal (what `intrimorph check` reports as `identity`)."""
    positions = mesh.positions
    diagonal = float(np.linalg.norm(positions.max(axis=0) - positions.min(axis=0)))
    errors = {}
    for method in im.METHODS:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", im.TriangulationWarning)
                morph = im.Morph(mesh, mesh, method=method)
        except MethodNotApplicableError:
            continue
        frames = morph.frames([0.25, 0.5, 0.75])
        errors[method] = float(np.abs(frames - positions).max()) / diagonal
    return errors


# --- the coordinate range ------------------------------------------------------------


@pytest.mark.parametrize("value", [1e308, -1e31, 2 * _core.COORDINATE_LIMIT])
def test_a_coordinate_beyond_the_limit_is_refused_naming_the_vertex(value: float) -> None:
    positions = CUBE_POSITIONS.copy()
    positions[6, 2] = value
    with pytest.raises(CoordinateRangeError) as raised:
        im.Mesh.from_faces(positions, CUBE_FACES, name="big.obj")
    message = str(raised.value)
    assert raised.value.rule == "coordinate_range"
    assert isinstance(raised.value, InvalidMeshError)
    assert message.startswith("big.obj: vertex v6 has coordinate") and "1e30" in message


def test_a_mesh_too_small_for_the_range_is_refused() -> None:
    with pytest.raises(CoordinateRangeError, match="spans only 1.7"):
        im.Mesh.from_faces(CUBE_POSITIONS * 1e-150, CUBE_FACES)


def test_in_betweens_are_refused_outside_the_range_too() -> None:
    cube = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    with pytest.raises(CoordinateRangeError):
        cube.with_positions(CUBE_POSITIONS * 1e40)


@pytest.mark.parametrize(
    ("scale_a", "scale_b"), [(1e29, 1e29), (1e-29, 1e-29), (1.0, 1e20), (1e-10, 1e10)]
)
def test_every_output_is_finite_across_the_range(scale_a: float, scale_b: float) -> None:
    turn = np.array([[0.8, -0.6, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.3]])
    a = im.Mesh.from_faces(OCTAHEDRON_POSITIONS * scale_a, OCTAHEDRON_FACES)
    b = im.Mesh.from_faces(OCTAHEDRON_POSITIONS @ turn.T * scale_b, OCTAHEDRON_FACES)
    for mesh in (a, b):
        assert all(math.isfinite(x) for x in (mesh.volume, mesh.surface_area, *mesh.centroid))
    times = im.frame_times(5)
    for method in im.METHODS:
        morph = im.Morph(a, b, method=method)
        frames = morph.frames(times)
        assert np.isfinite(frames).all(), method
        metrics = morph.metrics(times, frames, closure=True)
        # metrics.json refuses non-finite floats: every measure is finite or None.
        json.dumps(metrics, allow_nan=False)


# --- no panic across the boundary --------------------------------------------------


@pytest.mark.parametrize("on_worker", [False, True])
def test_an_engine_panic_is_an_internal_error_not_a_base_exception(on_worker: bool) -> None:
    """A panic in the engine (on the calling thread or a worker it waits for) arrives as
    an `IntrimorphError`, which `except Exception` catches, saying where it happened and
    asking for a report — not as pyo3's `PanicException`, a `BaseException`."""
    try:
        _core._panic_for_tests("the index 7 is out of range", on_worker)
    except Exception as error:  # noqa: BLE001 - the point: a plain Exception
        assert isinstance(error, InternalError) and isinstance(error, IntrimorphError)
        message = str(error)
        assert "_panic_for_tests" in message and "the index 7 is out of range" in message
        assert (
            re.search(r"crates/intrimorph-py/src/\w+\.rs:\d+", message)
            and "report" in message
            and "\n" not in message
        )
    else:
        pytest.fail("the engine's panic did not arrive as an exception")


# --- times -------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, -0.1, 1.5, 2.0])
def test_times_outside_the_unit_interval_are_refused(bad: float) -> None:
    cube = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    morph = im.Morph(cube, cube.with_positions(CUBE_POSITIONS * 2.0))
    with pytest.raises(ValueError, match=r"\(entry 1\) .*0 ≤ t ≤ 1"):
        morph.frames([0.5, bad])
    with pytest.raises(ValueError):
        morph.evaluate(bad)
    with pytest.raises(ValueError):
        morph.metrics([bad])
    with pytest.raises(ValueError):
        morph.frames([bad], progress=lambda *_: None)


def test_write_morph_refuses_times_outside_the_unit_interval_writing_nothing(
    tmp_path: Path,
) -> None:
    cube = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    morph = im.Morph(cube, cube.with_positions(CUBE_POSITIONS * 2.0))
    with pytest.raises(ValueError, match="outside"):
        im.write_morph(morph, tmp_path / "out", times=[0.0, 2.0])
    assert list(tmp_path.iterdir()) == []


def test_the_ends_of_the_unit_interval_are_accepted() -> None:
    cube = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    b = cube.with_positions(CUBE_POSITIONS * 2.0)
    frames = im.Morph(cube, b).frames([0.0, 1.0])
    assert np.array_equal(frames[0], cube.positions) and np.array_equal(frames[1], b.positions)


# --- A → A gives A -----------------------------------------------------------------


#: How far A → A may be from A, over the diagonal, per method (1e-12 for the others).
#: `two-phase` follows the thesis's rule, which rebuilds an edge's outface normal from
#: the cross product of two neighbouring face normals: where they are nearly coplanar
#: (a polygon's triangles, folded by its small non-planarity) that loses the digits the
#: fold angle lacks. (The plane methods' vertex fit was biased by its regularisation, 1e-9
#: of the diagonal on smooth meshes, until one step of iterative refinement took it out.)
IDENTITY_BOUNDS = {"two-phase": 1e-8}


def assert_identity(errors: dict[str, float]) -> None:
    for method, error in errors.items():
        bound = IDENTITY_BOUNDS.get(method, 1e-12)
        assert error <= bound, f"{method}: A → A is off A by {error:.1e} of the diagonal"


def test_a_to_a_gives_a_on_quads_off_their_planes() -> None:
    """Quads below the default planarity tolerance, which the morph keeps whole: their
    parameters, measured in their best-fit planes, used to lose their distance from
    those planes (two-phase off by about 1e-4 of the diagonal here, intrinsic 1e-6)."""
    mesh = bumpy_quad_sphere(bump=2e-5)
    assert 1e-6 < mesh.face_nonplanarity.max() < im.PLANARITY_TOLERANCE
    errors = identity_errors(mesh)
    assert {"linear", "two-phase", "two-phase-frames", "intrinsic"} <= errors.keys()
    assert_identity(errors)


def test_a_morph_of_near_planar_quads_keeps_them_as_quads() -> None:
    """The engine morphs such quads as their triangles, but its frames are positions of
    the pair's own vertices: the morph's meshes keep their quads."""
    mesh = bumpy_quad_sphere()
    morph = im.Morph(mesh, mesh, method="two-phase")
    assert morph.split_faces == 0 and morph.a.face_count == mesh.face_count


@pytest.mark.parametrize(
    "parts",
    [
        ("spot", "spot_quadrangulated.obj"),
        ("spot", "spot_control_mesh.obj"),
        ("spot", "spot_triangulated.obj"),
        ("cheburashka-poses", "cheburashka.obj"),
    ],
)
def test_a_to_a_gives_a_on_the_public_meshes(parts: tuple[str, str]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", im.IntrimorphWarning)
        mesh = im.load(data_file(*parts))
    assert_identity(identity_errors(mesh))
