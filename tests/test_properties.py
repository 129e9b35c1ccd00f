"""The thesis's criteria as properties over random inputs (hypothesis): for every
method of ``intrimorph.METHODS`` that applies to a pair, at random t, the ends are the
inputs bit for bit, A → A gives A, and moving both ends by a rigid motion (a
translation, a rotation, both) moves every in-between by that motion."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import intrimorph as im
from intrimorph.errors import MethodNotApplicableError

from conftest import random_convex_mesh_from, random_rotation

# Distances rounding may leave, over the shape's diagonal, per method (measured
# at most 4e-15, and 9e-14 for fag-egi, whose plane offsets come from a
# Gauss–Newton stopped at a tolerance, so a moved input can stop at another iterate).
ROUNDING = {method: 1e-11 for method in im.METHODS} | {"fag-egi": 1e-9}
# A `fag-egi` fit that meets no polyhedron (`area_converged` false: lerped areas that no
# shape with these planes has) stops where its Gauss–Newton settles, a relative decrease of
# the squared residual of 1e-9 per step: its in-between is defined only to about the square
# root of that, and rounding of a moved input may stop it one step earlier or later.
SETTLED_FIT = 1e-5

PROPERTY_SETTINGS = settings(
    max_examples=15,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)

seeds = st.integers(min_value=0, max_value=2**32 - 1)
times = st.one_of(st.floats(min_value=0.01, max_value=0.99), st.sampled_from([0.25, 0.5]))
Positions = npt.NDArray[np.float64]


def random_pair(seed: int, convex: bool) -> tuple[im.Mesh, im.Mesh]:
    """Two shapes on one random triangulated connectivity: convex (points on an
    ellipsoid, stretched differently) or star-shaped (the same directions at other
    radii, with reflex edges)."""
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(int(rng.integers(12, 28)), 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    unit, faces = random_convex_mesh_from(directions)
    if convex:
        shapes = [unit * rng.uniform(0.5, 2.0, size=3) for _ in range(2)]
    else:
        shapes = [unit * rng.uniform(0.7, 1.3, size=(len(unit), 1)) for _ in range(2)]
    a = im.Mesh.from_faces(shapes[0], faces)
    return a, a.with_positions(shapes[1] @ random_rotation(rng).T)


def morphs(a: im.Mesh, b: im.Mesh) -> dict[str, im.Morph]:
    """A morph of every method that applies to (A, B)."""
    planned = {}
    for method in im.METHODS:
        try:
            planned[method] = im.Morph(a, b, method=method)
        except MethodNotApplicableError:
            continue
    return planned


def diagonal(positions: Positions) -> float:
    return float(np.linalg.norm(positions.max(axis=0) - positions.min(axis=0)))


def largest_distance(p: Positions, q: Positions) -> float:
    return float(np.linalg.norm(p - q, axis=1).max())


@PROPERTY_SETTINGS
@given(seed=seeds, convex=st.booleans())
def test_the_ends_are_the_inputs_bit_for_bit(seed: int, convex: bool) -> None:
    a, b = random_pair(seed, convex)
    planned = morphs(a, b)
    assert {"linear", "intrinsic", "dg-blend"} <= planned.keys()
    for method, morph in planned.items():
        assert np.array_equal(morph.evaluate(0.0), a.positions), method
        assert np.array_equal(morph.evaluate(1.0), b.positions), method


@PROPERTY_SETTINGS
@given(seed=seeds, convex=st.booleans(), t=times)
def test_a_to_a_gives_a(seed: int, convex: bool, t: float) -> None:
    a, _ = random_pair(seed, convex)
    size = diagonal(a.positions)
    for method, morph in morphs(a, a).items():
        off = largest_distance(morph.evaluate(t), a.positions)
        assert off <= ROUNDING[method] * size, f"{method} at t={t}: {off / size:.3g}"


@PROPERTY_SETTINGS
@given(
    seed=seeds,
    convex=st.booleans(),
    t=times,
    motion=st.sampled_from(["translation", "rotation", "both"]),
)
def test_a_rigid_motion_of_both_ends_moves_every_in_between(
    seed: int, convex: bool, t: float, motion: str
) -> None:
    a, b = random_pair(seed, convex)
    rng = np.random.default_rng(seed + 1)
    rotation = random_rotation(rng) if motion != "translation" else np.eye(3)
    shift = rng.normal(scale=5.0, size=3) if motion != "rotation" else np.zeros(3)

    def moved(mesh: im.Mesh) -> im.Mesh:
        return mesh.with_positions(mesh.positions @ rotation.T + shift)

    size = diagonal(a.positions)
    reference = morphs(a, b)
    for method, morph in morphs(moved(a), moved(b)).items():
        expected = reference[method].evaluate(t) @ rotation.T + shift
        off = largest_distance(morph.evaluate(t), expected)
        tolerance = ROUNDING[method]
        measured = reference[method].metrics([t])[0]
        if method == "fag-egi" and not measured.get("area_converged", True):
            tolerance = SETTLED_FIT
        assert off <= tolerance * size, f"{method}, {motion}, t={t}: {off / size:.3g}"
