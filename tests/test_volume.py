"""Volume-faithful in-betweens (issue 25): the default ``intrinsic`` keeps each frame's
volume near the lerp of the end volumes, ``volume="none"`` leaves it, a function of t is
met exactly, and the criteria (exact ends, invariance, labels) hold with the correction."""

from __future__ import annotations

import numpy as np
import pytest

import intrimorph as im
from intrimorph.examples import bent_capsule, figure, rotation
from intrimorph.morph import Morph
from intrimorph.report import rigid_alignment_error

from conftest import data_file

TIMES = [0.25, 0.5, 0.75]
BAND = {0: 0.0125, 4: 0.005}


def grown_capsule() -> tuple[im.Mesh, im.Mesh]:
    """The capsule bent by 150° and grown by 1.3: lerped lengths give a scale of 1.15 at
    t = 0.5, about 5 % below the lerp of the volumes, so the correction must act."""
    example = bent_capsule(150.0)
    return example.a, example.b.with_positions(1.3 * example.b.positions)


def articulated() -> list[tuple[str, im.Mesh, im.Mesh]]:
    figure_pair = figure(110.0)
    capsule = bent_capsule(150.0)
    return [
        ("figure-110", figure_pair.a, figure_pair.b),
        ("capsule-150", capsule.a, capsule.b),
        ("capsule-150-grown", *grown_capsule()),
    ]


def volume_ratios(morph: Morph, times: list[float]) -> np.ndarray:
    return np.array([frame["volume_ratio"] for frame in morph.metrics(times)])


@pytest.mark.parametrize("refine", [0, 4])
@pytest.mark.parametrize("name, a, b", articulated())
def test_in_betweens_keep_the_lerped_volume(name: str, a: im.Mesh, b: im.Mesh, refine: int) -> None:
    band = BAND[refine]
    ratios = volume_ratios(Morph(a, b, refine=refine), TIMES)
    assert np.all(np.abs(ratios - 1) <= band + 1e-12), f"{name}: {ratios}"
    free = volume_ratios(Morph(a, b, refine=refine, volume="none"), TIMES)
    outside = np.abs(free - 1) > band
    if refine:
        # The robust steps on the target volume may end inside the band, never further
        # from the lerp than the free steps.
        assert np.all(np.abs(ratios - 1)[outside] < np.abs(free - 1)[outside]), (ratios, free)
        return
    # Outside the band the correction meets its edge; inside it nothing moves.
    assert np.allclose(ratios[outside], 1 - band * np.sign(1 - free[outside]), atol=1e-12)
    assert np.array_equal(ratios[~outside], free[~outside])


def mean_edge_errors(morph: Morph) -> np.ndarray:
    return np.array([frame["mean_edge_error"] for frame in morph.metrics(TIMES)])


@pytest.mark.parametrize("name", ["cheburashka-04", "figure-110", "capsule-150"])
def test_refined_volume_costs_little_edge_fidelity(name: str) -> None:
    """Issue 25's refinement target: within 0.5 % of the lerped volume at every t, mean
    edge error at most 10 % above the refinement without a volume. Cheburashka 04 (its
    free refinement is 1.3 % too fat at t = 0.5) is the case the plain least squares on
    the target volume missed: 23 % more edge error at t = 0.5, 31 % at t = 0.75."""
    if name == "cheburashka-04":
        a = im.load(data_file("cheburashka-poses", "cheburashka.obj"))
        b = im.load(data_file("cheburashka-poses", "cheburashka__cheburashka-04.obj"))
    else:
        _, a, b = next(pair for pair in articulated() if pair[0] == name)
    kept, free = Morph(a, b, refine=4), Morph(a, b, refine=4, volume="none")
    assert np.all(np.abs(volume_ratios(kept, TIMES) - 1) <= BAND[4] + 1e-12)
    errors, before = mean_edge_errors(kept), mean_edge_errors(free)
    assert np.all(errors <= 1.1 * before), (errors, before)


def test_the_grown_capsule_is_corrected() -> None:
    a, b = grown_capsule()
    free = volume_ratios(Morph(a, b, volume="none"), TIMES)
    assert np.all(free < 0.98), free
    kept = Morph(a, b)
    ratios = volume_ratios(kept, TIMES)
    assert np.allclose(ratios, 1 - BAND[0], atol=1e-12)
    # The correction costs edge fidelity, but not much: within twice the uncorrected error.
    errors = [frame["mean_edge_error"] for frame in kept.metrics(TIMES)]
    before = [frame["mean_edge_error"] for frame in Morph(a, b, volume="none").metrics(TIMES)]
    assert all(e < 2 * f + 0.01 for e, f in zip(errors, before, strict=True)), (errors, before)


@pytest.mark.parametrize("refine", [0, 2])
def test_a_volume_profile_is_met_exactly(refine: int) -> None:
    a, b = grown_capsule()
    profile = lambda t: (1 + 0.2 * t * (1 - t)) * a.volume  # noqa: E731
    morph = Morph(a, b, refine=refine, volume=profile)
    frames = morph.frames(TIMES)
    for t, frame in zip(TIMES, frames, strict=True):
        volume = a.with_positions(frame).volume
        assert volume == pytest.approx(profile(t), rel=1e-12)
        single = morph.evaluate(t)
        assert np.array_equal(single, frame)


def test_a_profile_of_the_uncorrected_volume_leaves_the_shape() -> None:
    """The correction moves a frame only by its volume deficit: asked for the volume the
    reconstruction has anyway, it gives the reconstruction back (to rounding)."""
    a, b = grown_capsule()
    free = Morph(a, b, volume="none")
    volumes = {t: a.with_positions(free.evaluate(t)).volume for t in TIMES}
    same = Morph(a, b, volume=lambda t: volumes[t])
    for t in TIMES:
        scale = np.abs(free.evaluate(t)).max()
        assert np.abs(same.evaluate(t) - free.evaluate(t)).max() <= 1e-12 * scale
    assert not np.array_equal(Morph(a, b).evaluate(0.5), free.evaluate(0.5))


@pytest.mark.parametrize("volume", ["lerp", "none", "profile"])
def test_ends_are_the_inputs(volume: str) -> None:
    a, b = grown_capsule()
    option = (lambda t: 3.0) if volume == "profile" else volume
    morph = Morph(a, b, refine=2, volume=option)  # type: ignore[arg-type]
    frames = morph.frames([0.0, 1.0])
    assert np.array_equal(frames[0], a.positions)
    assert np.array_equal(frames[1], b.positions)
    assert np.array_equal(morph.evaluate(1.0), b.positions)


@pytest.mark.parametrize("refine", [0, 3])
def test_rigid_motions_and_labels_change_nothing_but_rounding(refine: int) -> None:
    # Noise breaks the capsule's symmetry, whose exact ties of the frame tree would
    # otherwise depend on the labels (docs/design.md §4.7).
    a, b = grown_capsule()
    noise = np.random.default_rng(9).normal(scale=0.01, size=a.positions.shape)
    a, b = a.with_positions(a.positions + noise), b.with_positions(b.positions + noise)
    reference = Morph(a, b, refine=refine).evaluate(0.5)
    scale = np.abs(reference).max()
    turn = rotation([0.3, -1.0, 0.4], 1.1)
    shift = np.array([5.0, -2.0, 7.5])
    moved = Morph(a, b.with_positions(b.positions @ turn.T + shift), refine=refine).evaluate(0.5)
    # Turning B turns the in-between by the fraction t of the turn: compare shapes.
    aligned = rigid_alignment_error(reference, moved)
    assert aligned <= 1e-9 * scale
    both = Morph(
        a.with_positions(a.positions @ turn.T + shift),
        b.with_positions(b.positions @ turn.T + shift),
        refine=refine,
    ).evaluate(0.5)
    assert np.abs(both - (reference @ turn.T + shift)).max() <= 1e-9 * scale
    order = np.random.default_rng(4).permutation(a.vertex_count)
    inverse = np.argsort(order)
    faces = inverse[a.face_vertices]
    relabel = lambda m: im.Mesh.from_faces(m.positions[order], (m.face_offsets, faces))  # noqa: E731
    relabelled = Morph(relabel(a), relabel(b), refine=refine).evaluate(0.5)
    assert np.abs(relabelled[inverse] - reference).max() <= 1e-8 * scale


def test_general_correspondences_keep_the_volume() -> None:
    example = im.examples.GENERAL_EXAMPLES["cube-to-turned-apex"]()
    correspondence = example.correspondence()
    kept = Morph.general(correspondence)
    free = Morph.general(correspondence, volume="none")
    ratios, before = volume_ratios(kept, TIMES), volume_ratios(free, TIMES)
    assert np.all(np.abs(ratios - 1) <= BAND[0] + 1e-12), ratios
    assert np.any(np.abs(before - 1) > BAND[0]), before
    exact = Morph.general(correspondence, volume=lambda t: 1.0 + t)
    for t, frame in zip(TIMES, exact.frames(TIMES), strict=True):
        assert exact.a.with_positions(frame).volume == pytest.approx(1.0 + t, rel=1e-12)


def test_bad_volume_options_are_refused() -> None:
    a, b = grown_capsule()
    with pytest.raises(ValueError, match="volume must be"):
        Morph(a, b, volume="exact")  # type: ignore[arg-type]
    morph = Morph(a, b, volume=lambda t: float("nan"))
    with pytest.raises(ValueError, match="not finite"):
        morph.evaluate(0.5)
    with pytest.raises(ValueError, match="not a number"):
        Morph(a, b, volume=lambda t: "big").frames([0.5])  # type: ignore[arg-type, return-value]


def test_the_cli_option() -> None:
    import argparse

    from intrimorph.cli.common import method_options

    parser = argparse.ArgumentParser()
    method_options(parser)
    assert parser.parse_args([]).volume == "lerp"
    assert parser.parse_args(["--volume", "none"]).volume == "none"
    with pytest.raises(SystemExit):
        parser.parse_args(["--volume", "exact"])
