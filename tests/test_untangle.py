"""The untangling of B's embedding through the automatic map must not hinge on the last
bits of B's positions (issue 22; docs/different-connectivity.md §2.4): the truth case with
B's vertices moved by noise far below any modelling precision still uses the map, and the
map error through the common mesh stays within the targets."""

from __future__ import annotations

import numpy as np
import pytest

import intrimorph as im

from conftest import data_file, loop_remeshed, truth_case


def map_error(images: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """Mean and 95th percentile of |image − truth| over the truth's bounding-box diagonal."""
    diagonal = float(np.linalg.norm(truth.max(axis=0) - truth.min(axis=0)))
    error = np.linalg.norm(images - truth, axis=1) / diagonal
    return float(error.mean()), float(np.percentile(error, 95))


@pytest.mark.parametrize(("seed", "relative_noise"), [(0, 1e-15), (1, 1e-14), (2, 1e-12)])
def test_noise_in_bs_last_bits_keeps_the_map(seed: int, relative_noise: float) -> None:
    a, b, truth = truth_case("cheburashka")
    diagonal = float(np.linalg.norm(b.positions.max(axis=0) - b.positions.min(axis=0)))
    noise = np.random.default_rng(seed).standard_normal(b.positions.shape)
    moved = b.positions + relative_noise * diagonal * noise
    assert not np.array_equal(moved, b.positions)
    noisy = im.Mesh.from_faces(moved, b.face_vertices.reshape(-1, 3), name="B with noise")
    common = im.correspond(a, noisy)
    report = common.report
    assert report["map_used"], report.get("map_warning")
    mean, p95 = map_error(common.positions("b")[: a.vertex_count], truth.positions)
    assert mean <= 0.02, (seed, mean, report)
    assert p95 <= 0.05, (seed, p95, report)


@pytest.mark.parametrize("seed", [0, 3])
def test_a_pair_whose_noisy_map_folds_past_a_hemisphere_uses_the_registered_points(
    seed: int,
) -> None:
    """The hidden pair cheburashka rest → pose 04, B remeshed as ``hidden_pairs.py`` does
    without gpytoolbox and moved by noise of 1e-13 of the diagonal: the registered points
    fold a patch whose region no gnomonic chart holds, so the rounds left them folded and
    the convex growth refused them, and the map fell to the spectral points (measured
    1.35 % mean / 5.00 % p95); the untangling beyond a hemisphere (stereographic charts)
    untangles the registered points (measured 1.02 % / 4.14 % and 4.05 %)."""
    a = im.load(data_file("cheburashka-poses", "cheburashka.obj"))
    truth = im.load(data_file("cheburashka-poses", "cheburashka__cheburashka-04.obj"))
    b = loop_remeshed(truth)
    diagonal = float(np.linalg.norm(b.positions.max(axis=0) - b.positions.min(axis=0)))
    noise = np.random.default_rng(seed).standard_normal(b.positions.shape)
    noisy = b.with_positions(b.positions + 1e-13 * diagonal * noise, name="B with noise")
    common = im.correspond(a, noisy)
    report = common.report
    assert report["map_used"], report.get("map_warning")
    assert report["map_preimages"] == "registered", report
    assert report["untangling_rounds"] > 60, report
    mean, p95 = map_error(common.positions("b")[: a.vertex_count], truth.positions)
    assert mean <= 0.02, (seed, mean)
    assert p95 <= 0.05, (seed, p95)
