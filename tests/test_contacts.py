"""`intrinsic`'s contact step (issue 22, docs/different-connectivity.md §7): on the
default domain of the hidden pairs (A → B Loop-remeshed, through the automatic map) the
default method crosses itself in no more face pairs than `linear` at t = .25, .5, .75 —
and at t = .6 and .9, which the plan's samples (k / 8) do not hit. Measured before the
step (t = .25 / .5 / .75): cheburashka 04 0 / 0 / 29 against `linear`'s 2 / 17 / 34,
cheburashka 08 3 / 51 / 78 against 2 / 16 / 91, the SMPL woman → the man′ 66 / 67 / 81
against 58 / 60 / 57. The constructed cases (two fingers pushed through each other, a
thin part pressed through itself, a frame without crossings left bit for bit, the
sampled moves' blend continuous and zero at the keys) are the core's unit tests
(`interpolate/contact.rs`)."""

from __future__ import annotations

import numpy as np
import pytest

import intrimorph as im

from conftest import data_file, loop_remeshed

HIDDEN_PAIRS = {
    "cheburashka 04": (
        ("cheburashka-poses", "cheburashka.obj"),
        ("cheburashka-poses", "cheburashka__cheburashka-04.obj"),
    ),
    "cheburashka 08": (
        ("cheburashka-poses", "cheburashka.obj"),
        ("cheburashka-poses", "cheburashka__cheburashka-08.obj"),
    ),
    "smpl woman-man'": (
        ("smpl-man-woman", "human_woman.obj"),
        ("smpl-man-woman", "human_man.obj"),
    ),
}

TIMES = (0.25, 0.5, 0.6, 0.75, 0.9)


def crossings(mesh: im.Mesh, morph: im.Morph) -> list[int]:
    return [len(mesh.with_positions(morph.evaluate(t)).self_intersections()) for t in TIMES]


@pytest.mark.parametrize("name", sorted(HIDDEN_PAIRS))
def test_intrinsic_crosses_itself_no_more_than_linear_on_the_default_domain(name: str) -> None:
    a_parts, b_parts = HIDDEN_PAIRS[name]
    a, truth = im.load(data_file(*a_parts)), im.load(data_file(*b_parts))
    near, far, _ = im.correspond(a, loop_remeshed(truth)).pair()
    mine = crossings(near, im.Morph(near, far))
    linear = crossings(near, im.Morph(near, far, method="linear"))
    assert all(m <= lin for m, lin in zip(mine, linear, strict=True)), (name, mine, linear)


def test_the_step_is_off_for_one_to_one_morphs_and_keeps_the_ends_when_asked() -> None:
    """A one-to-one morph has no contact step unless asked (issue 5's edge-length bars
    hold for it; quality.py's pairs are as before): cheburashka's rest pose → pose 08
    crosses itself in 37 pairs at t = .5, where neither pose does. Asked for
    (``contacts=True``) the step keeps both poses bit for bit and parts those pairs."""
    a = im.load(data_file("cheburashka-poses", "cheburashka.obj"))
    b = im.load(data_file("cheburashka-poses", "cheburashka__cheburashka-08.obj"))
    default, off = im.Morph(a, b), im.Morph(a, b, contacts=False)
    assert not default.contacts
    assert np.array_equal(default.evaluate(0.5), off.evaluate(0.5))
    assert len(a.with_positions(default.evaluate(0.5)).self_intersections()) == 37
    asked = im.Morph(a, b, contacts=True)
    assert np.array_equal(asked.evaluate(0.0), a.positions)
    assert np.array_equal(asked.evaluate(1.0), b.positions)
    assert len(a.with_positions(asked.evaluate(0.5)).self_intersections()) <= 5


def test_a_domain_pair_takes_contacts_apart_by_default() -> None:
    """The resampled domain's far end carries the default; the input meshes do not."""
    a = im.load(data_file("cheburashka-poses", "cheburashka.obj"))
    b = loop_remeshed(im.load(data_file("cheburashka-poses", "cheburashka__cheburashka-04.obj")))
    near, far, _ = im.correspond(a, b).pair()
    assert im.Morph(near, far).contacts and not im.Morph(near, near).contacts
    assert not a.takes_contacts_apart and not b.takes_contacts_apart
