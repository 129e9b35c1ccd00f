"""``intrinsic``'s sampled frames (issue 26, docs/large-meshes.md "Sampled frames") through
the Python API and the command line: a sampled morph stays within its own estimate of the
reconstructed one, keeps its ends and its volume band, is what ``auto`` gives from 30 000
vertices on, and the option is checked where it is taken."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

import intrimorph as im

from conftest import write_obj

TIMES = np.array([0.03, 0.2, 0.25, 0.5, 0.61, 0.9, 0.97])


def twisted_pair(subdivisions: int, twist: float) -> tuple[im.Mesh, im.Mesh]:
    """An icosphere stretched along z and its copy twisted by ``twist`` radians from bottom to
    top."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    points = np.asarray(sphere.vertices) * [1.0, 0.8, 1.3]
    angle = twist * (points[:, 2] + 1.3) / 2.6
    cos, sin = np.cos(angle), np.sin(angle)
    turned = np.c_[
        points[:, 0] * cos - points[:, 1] * sin,
        points[:, 0] * sin + points[:, 1] * cos,
        1.2 * points[:, 2],
    ]
    a = im.Mesh.from_faces(points, np.asarray(sphere.faces))
    return a, a.with_positions(turned)


def diagonal(mesh: im.Mesh) -> float:
    return float(np.linalg.norm(np.ptp(mesh.positions, axis=0)))


def size(*meshes: im.Mesh) -> float:
    """The plan's measure of the keys' size: twice a vertex's largest distance from its
    key's mean, the largest over the keys."""
    return max(
        2 * float(np.linalg.norm(m.positions - m.positions.mean(axis=0), axis=1).max())
        for m in meshes
    )


def test_sampled_frames_stay_within_their_estimate_and_keep_the_ends() -> None:
    a, b = twisted_pair(4, 1.2)
    sampled = im.Morph(a, b, sampling="on")
    reconstructed = im.Morph(a, b, sampling="off")
    deviation = sampled.sampling_deviation
    assert deviation is not None and 0 < deviation <= 4e-5
    assert reconstructed.sampling_deviation is None
    frames = sampled.frames(TIMES)
    off = np.linalg.norm(frames - reconstructed.frames(TIMES), axis=2).max() / size(a, b)
    assert 0 < off <= deviation
    ends = sampled.frames([0.0, 1.0])
    assert np.array_equal(ends[0], a.positions) and np.array_equal(ends[1], b.positions)
    # One frame at a time is the same frame as in a batch, bit for bit.
    assert np.array_equal(sampled.evaluate(0.61), frames[4])
    for measured in sampled.metrics(TIMES, frames):
        assert abs(measured["volume_ratio"] - 1.0) <= 0.0125 + 1e-12


def test_a_volume_function_is_met_by_sampled_frames() -> None:
    a, b = twisted_pair(3, 1.0)
    grown = im.Morph(
        a, b, sampling="on", volume=lambda t: 1.1 * ((1 - t) * a.volume + t * b.volume)
    )
    assert grown.sampling_deviation is not None
    for t in TIMES:
        target = 1.1 * ((1 - t) * a.volume + t * b.volume)
        assert a.with_positions(grown.evaluate(float(t))).volume == pytest.approx(target, rel=1e-9)


def test_sampling_is_automatic_from_30000_vertices_and_never_with_refine() -> None:
    """``auto`` from 30 000 vertices on, never with ``refine`` nor for another method."""
    a, b = twisted_pair(3, 1.0)
    assert im.Morph(a, b).sampling_deviation is None  # 642 vertices: reconstructed
    assert im.Morph(a, b, refine=1).sampling_deviation is None
    assert im.Morph(a, b, method="linear", sampling="on").sampling_deviation is None
    large_a, large_b = twisted_pair(6, 1.2)  # 40 962 vertices
    assert large_a.vertex_count >= 30_000
    assert im.Morph(large_a, large_b).sampling_deviation is not None


def test_a_morph_too_far_for_its_samples_is_reconstructed() -> None:
    a, b = twisted_pair(3, 6 * np.pi)
    with pytest.warns(im.IntrimorphWarning, match="every frame is reconstructed"):
        sampled = im.Morph(a, b, sampling="on")
    assert sampled.sampling_deviation is None
    assert np.array_equal(sampled.frames(TIMES), im.Morph(a, b, sampling="off").frames(TIMES))


def test_an_unknown_sampling_is_refused() -> None:
    a, b = twisted_pair(2, 1.0)
    with pytest.raises(ValueError, match="sampling must be 'auto', 'on' or 'off'"):
        im.Morph(a, b, sampling="always")  # type: ignore[arg-type]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", *args], capture_output=True, text=True, timeout=600
    )


def test_the_command_line_takes_sampling_for_a_pair_but_not_for_a_sequence(
    tmp_path: Path,
) -> None:
    a, b = twisted_pair(3, 1.0)
    paths = [
        str(write_obj(tmp_path / f"{name}.obj", mesh.positions, mesh.faces))
        for name, mesh in (("a", a), ("b", b), ("c", a))
    ]
    done = run("morph", paths[0], paths[1], "-o", str(tmp_path / "pair"), "--frames", "3",
               "--sampling", "on", "--quiet")  # fmt: skip
    assert done.returncode == 0, done.stderr
    document = json.loads((tmp_path / "pair" / "metrics.json").read_text())
    assert document["sampling"]["intervals"] == 6
    assert 0 < document["sampling"]["deviation"] <= 4e-5
    frame = im.load(tmp_path / "pair" / "frame_0001.obj")
    expected = im.Morph(a, b, sampling="on").evaluate(0.5)
    assert np.allclose(frame.positions, expected, atol=1e-6 * diagonal(a))
    off = run("morph", paths[0], paths[1], "-o", str(tmp_path / "off"), "--frames", "3",
              "--sampling", "off", "--quiet")  # fmt: skip
    assert off.returncode == 0, off.stderr
    assert json.loads((tmp_path / "off" / "metrics.json").read_text())["sampling"] is None
    refined = run("morph", paths[0], paths[1], "-o", str(tmp_path / "refined"), "--refine", "1",
                  "--sampling", "on")  # fmt: skip
    assert refined.returncode == 2 and "does not apply with --refine" in refined.stderr
    assert "Traceback" not in refined.stderr
    refused = run("morph", *paths, "-o", str(tmp_path / "sequence"), "--sampling", "on")
    assert refused.returncode == 2
    assert "--sampling on does not apply to a keyframe sequence" in refused.stderr
    assert "Traceback" not in refused.stderr


def test_sampling_on_is_refused_with_refine_and_warned_when_nothing_is_kept() -> None:
    a, b = twisted_pair(3, 1.0)
    with pytest.raises(ValueError, match="does not apply with refine"):
        im.Morph(a, b, sampling="on", refine=1)
    far_a, far_b = twisted_pair(3, 6 * np.pi)
    with pytest.warns(im.IntrimorphWarning, match="every frame is reconstructed"):
        assert im.Morph(far_a, far_b, sampling="on").sampling is None


def test_a_two_key_sequence_is_the_pair_sampled_or_not() -> None:
    a, b = twisted_pair(3, 1.0)
    for mode in ("on", "off"):
        pair, sequence = im.Morph(a, b, sampling=mode), im.Sequence([a, b], sampling=mode)
        assert sequence.sampling == pair.sampling
        assert np.array_equal(sequence.frames(TIMES), pair.frames(TIMES))
    assert im.Sequence([a, b], sampling="on").sampling is not None
    with pytest.raises(ValueError, match="more than two keys"):
        im.Sequence([a, b, a], sampling="on")


def test_a_geomorph_collapsing_edges_is_reconstructed() -> None:
    a, _ = twisted_pair(3, 1.0)
    _, correspondence = im.simplify(a, faces=300)
    with pytest.warns(im.IntrimorphWarning, match="collapses edges"):
        morph = im.Morph.general(correspondence, sampling="on")
    assert morph.sampling is None
