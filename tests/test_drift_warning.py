"""A breadth-first propagation that drifted says so (issue 24, "the first hour"): on the
cheburashka poses two-phase's in-betweens are 39 % off their lerped edge lengths, and they
used to come back silently."""

from __future__ import annotations

import warnings

import pytest

import intrimorph as im
from intrimorph.computed import DRIFT_EDGE_ERROR, compute_morph
from intrimorph.errors import DriftWarning

from conftest import data_file


def drift_warnings(method: str, a: im.Mesh, b: im.Mesh) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        computed = compute_morph(im.Morph(a, b, method=method), im.frame_times(3))
    worst = max(m["mean_edge_error"] for m in computed.metrics)
    messages = [str(w.message) for w in caught if issubclass(w.category, DriftWarning)]
    # The warning is given exactly when the measured drift crosses the line.
    assert bool(messages) == (worst > DRIFT_EDGE_ERROR), (method, worst, messages)
    return messages


def test_two_phase_on_dense_poses_warns_with_the_number_and_points_to_intrinsic() -> None:
    a = im.load(data_file("cheburashka-poses", "cheburashka.obj"))
    b = im.load(data_file("cheburashka-poses", "cheburashka__cheburashka-01.obj"))
    (message,) = drift_warnings("two-phase", a, b)
    assert "two-phase drifted" in message and "%" in message and "intrinsic" in message
    assert not drift_warnings("intrinsic", a, b)


@pytest.mark.parametrize("method", ["two-phase", "two-phase-frames"])
def test_a_propagation_that_stays_close_says_nothing(method: str) -> None:
    example = im.load_example("figure")
    assert not drift_warnings(method, example.a, example.b)
