"""Keyframe sequences (issue 24): ``im.Sequence`` and ``intrimorph morph P0 P1 … Pn``.

The thesis's criteria through many keys as hypothesis properties over random meshes (every
key met bit for bit, all keys equal → that key at every t, a rigid motion of every key →
the same motion of every frame), a two-key sequence equal to the pair's morph bit for bit,
a C¹ path (the velocity continuous at the interior keys where separate pair morphs jump),
the CLI round trip and the refusals of bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import intrimorph as im
from intrimorph.errors import ConnectivityMismatchError

from conftest import random_convex_mesh_from, random_rotation, write_obj

PROPERTY_SETTINGS = settings(
    max_examples=10,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
ROUNDING = 1e-10
seeds = st.integers(min_value=0, max_value=2**32 - 1)
times = st.one_of(st.floats(min_value=0.01, max_value=0.99), st.sampled_from([0.25, 0.5]))
Positions = npt.NDArray[np.float64]
OPTIONS: list[dict[str, object]] = [
    {"method": "intrinsic"},
    {"method": "intrinsic", "volume": "none"},
    {"method": "intrinsic", "refine": 2},
    {"method": "linear"},
    {"method": "two-phase"},
    {"method": "two-phase-frames"},
    {"method": "fag-edi"},
    {"method": "fag-edi", "normals": "thesis"},
    {"method": "fag-egi"},
    {"method": "dg-blend"},
]


def rounding(options: dict[str, object]) -> float:
    """What rounding may leave of a frame, over the diagonal: ``fag-egi``'s Gauss–Newton
    stops where it settles, which a moved input may reach one step apart (as for pairs)."""
    return 1e-6 if options["method"] == "fag-egi" else ROUNDING


def test_every_method_is_tested_through_sequences() -> None:
    assert im.SEQUENCE_METHODS == im.METHODS
    assert {str(o["method"]) for o in OPTIONS} == set(im.METHODS)


def random_keys(seed: int, count: int) -> list[im.Mesh]:
    """``count`` star-shaped poses of one random triangulated connectivity, each turned."""
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(int(rng.integers(12, 24)), 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    unit, faces = random_convex_mesh_from(directions)
    a = im.Mesh.from_faces(unit * rng.uniform(0.8, 1.2, size=(len(unit), 1)), faces)
    keys = [a]
    for _ in range(count - 1):
        shape = unit * rng.uniform(0.8, 1.2, size=(len(unit), 1))
        keys.append(a.with_positions(shape @ random_rotation(rng).T))
    return keys


def largest_distance(p: Positions, q: Positions) -> float:
    return float(np.linalg.norm(p - q, axis=1).max())


def diagonal(positions: Positions) -> float:
    return float(np.linalg.norm(positions.max(axis=0) - positions.min(axis=0)))


@PROPERTY_SETTINGS
@given(seed=seeds, count=st.integers(min_value=3, max_value=4), uneven=st.booleans())
def test_every_key_is_met_bit_for_bit(seed: int, count: int, uneven: bool) -> None:
    keys = random_keys(seed, count)
    key_times = [0.0, 0.15, 0.7, 1.0][: count - 1] + [1.0] if uneven else None
    for options in OPTIONS:
        sequence = im.Sequence(keys, key_times, **options)  # type: ignore[arg-type]
        frames = sequence.frames(sequence.key_times)
        for key, frame in zip(keys, frames, strict=True):
            assert np.array_equal(frame, key.positions), options


@PROPERTY_SETTINGS
@given(seed=seeds, t=times)
def test_equal_keys_give_that_key_at_every_t(seed: int, t: float) -> None:
    (key,) = random_keys(seed, 1)
    for options in OPTIONS:
        sequence = im.Sequence([key, key, key], **options)  # type: ignore[arg-type]
        off = largest_distance(sequence.evaluate(t), key.positions)
        assert off <= rounding(options) * diagonal(key.positions), (options, off)


@PROPERTY_SETTINGS
@given(seed=seeds, t=times, count=st.integers(min_value=3, max_value=4))
def test_a_rigid_motion_of_every_key_moves_every_frame(seed: int, t: float, count: int) -> None:
    keys = random_keys(seed, count)
    rng = np.random.default_rng(seed + 1)
    rotation, shift = random_rotation(rng), rng.normal(size=3) * 3
    moved = [k.with_positions(k.positions @ rotation.T + shift) for k in keys]
    for options in OPTIONS:
        expected = im.Sequence(keys, **options).evaluate(t) @ rotation.T + shift  # type: ignore[arg-type]
        got = im.Sequence(moved, **options).evaluate(t)  # type: ignore[arg-type]
        off = largest_distance(got, expected)
        assert off <= rounding(options) * diagonal(keys[0].positions), (options, off)


@PROPERTY_SETTINGS
@given(seed=seeds, t=times)
def test_two_keys_are_the_pair_bit_for_bit(seed: int, t: float) -> None:
    a, b = random_keys(seed, 2)
    for options in OPTIONS:
        pair = im.Morph(a, b, **options)  # type: ignore[arg-type]
        sequence = im.Sequence([a, b], **options)  # type: ignore[arg-type]
        assert np.array_equal(sequence.evaluate(t), pair.evaluate(t)), options


def bent_tube(bend: float) -> im.Mesh:
    """A sphere stretched into a tube whose cross-sections turn about y in proportion to
    their height: real bending."""
    directions = np.array(
        [
            [np.sin(p) * np.cos(a), np.sin(p) * np.sin(a), np.cos(p)]
            for p in np.linspace(0.15, np.pi - 0.15, 12)
            for a in np.linspace(0, 2 * np.pi, 10, endpoint=False)
        ]
        + [[0, 0, 1], [0, 0, -1]]
    )
    unit, faces = random_convex_mesh_from(directions)
    height = 3.0 * unit[:, 2] + 3.0
    angle = bend * height / 6.0
    x = np.cos(angle) * unit[:, 0] + np.sin(angle) * height
    z = -np.sin(angle) * unit[:, 0] + np.cos(angle) * height - 3.0
    return im.Mesh.from_faces(np.stack([x, unit[:, 1], z], axis=1), faces)


def velocity_jump(left: Positions, key: Positions, right: Positions, h: float) -> float:
    """|v⁺ − v⁻| / |v| at a key by one-sided differences of step h."""
    minus, plus = (key - left) / h, (right - key) / h
    return float(np.linalg.norm(plus - minus) / np.linalg.norm(0.5 * (plus + minus)))


def test_the_velocity_is_continuous_at_the_interior_keys() -> None:
    keys = [bent_tube(b) for b in (0.0, 0.6, 1.5, 1.8)]
    sequence = im.Sequence(keys)
    pairs = [im.Morph(a, b) for a, b in zip(keys, keys[1:], strict=False)]
    step = 1e-4
    times = sequence.key_times
    for j in (1, 2):
        t, key = times[j], keys[j].positions
        spline = velocity_jump(sequence.evaluate(t - step), key, sequence.evaluate(t + step), step)
        before, after = times[j] - times[j - 1], times[j + 1] - times[j]
        left = pairs[j - 1].evaluate(1 - step / before)
        right = pairs[j].evaluate(step / after)
        separate = velocity_jump(left, key, right, step)
        assert separate > 0.1, separate
        assert spline < 0.01, spline
        assert spline <= 0.5 * separate


def test_bad_inputs_are_refused(tmp_path: Path) -> None:
    keys = random_keys(7, 3)
    with pytest.raises(ValueError, match="strictly increasing"):
        im.Sequence(keys, [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="from 0 to 1"):
        im.Sequence(keys, [0.0, 0.5, 0.9])
    with pytest.raises(ValueError, match="one time per mesh"):
        im.Sequence(keys, [0.0, 1.0])
    with pytest.raises(ValueError, match="unknown method 'bogus': choose one of linear, two-phase"):
        im.Sequence(keys, method="bogus")
    with pytest.raises(ValueError, match="at least 2"):
        im.Sequence(keys[:1])
    other = random_keys(8, 1)[0]
    with pytest.raises(ConnectivityMismatchError, match="key 2"):
        im.Sequence([*keys[:2], other])
    with pytest.raises(ValueError, match="outside"):
        im.Sequence(keys).evaluate(1.5)


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_the_cli_writes_a_sequence_with_its_keys_on_frames(tmp_path: Path) -> None:
    keys = random_keys(11, 3)
    paths = [
        str(write_obj(tmp_path / f"p{j}.obj", k.positions, k.faces)) for j, k in enumerate(keys)
    ]
    result = run("morph", *paths, "-o", str(tmp_path / "out"), "--frames", "9", "-q")
    assert result.returncode == 0, result.stderr
    for j, frame in ((0, 0), (1, 4), (2, 8)):
        written = im.load(tmp_path / "out" / f"frame_{frame:04d}.obj")
        assert np.array_equal(written.positions, keys[j].positions)
    document = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert document["key_times"] == [0.0, 0.5, 1.0]
    assert len(document["frames"]) == 9
    for method in ("two-phase", "fag-edi", "dg-blend"):
        other = run(
            "morph", *paths, "-o", str(tmp_path / method), "--frames", "5", "--method", method, "-q"
        )
        assert other.returncode == 0, other.stderr
        written = im.load(tmp_path / method / "frame_0002.obj")
        assert np.array_equal(written.positions, keys[1].positions)
    explicit = run(
        "morph", *paths, "-o", str(tmp_path / "k"), "--frames", "8", "--key-frames", "0,2,7", "-q"
    )
    assert explicit.returncode == 0, explicit.stderr
    written = im.load(tmp_path / "k" / "frame_0002.obj")
    assert np.array_equal(written.positions, keys[1].positions)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--frames", "10"], "does not put the 3 keys on frames"),
        (["--frames", "9", "--key-frames", "0,4"], "names 2 frames for 3 keys"),
        (["--frames", "9", "--key-frames", "0,5,4"], "must start at 0 and end"),
        (["--frames", "9", "--key-frames", "0,8,8"], "must increase"),
        (["--frames", "9", "--correspondence", "search"], "does not apply to a keyframe"),
    ],
)
def test_the_cli_refuses_what_a_sequence_cannot_do(
    tmp_path: Path, options: list[str], message: str
) -> None:
    keys = random_keys(12, 3)
    paths = [
        str(write_obj(tmp_path / f"p{j}.obj", k.positions, k.faces)) for j, k in enumerate(keys)
    ]
    result = run("morph", *paths, "-o", str(tmp_path / "out"), *options)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr


@pytest.mark.parametrize(
    ("key_times", "frames"),
    [([0.0, 0.5, 1.0], 9), ([0.0, 2 / 7, 1.0], 8), ([0.0, 0.1, 0.2, 0.8, 1.0], 31)],
)
def test_a_sequence_strip_shows_every_key(key_times: list[float], frames: int) -> None:
    from intrimorph.computed import compute_morph

    keys = random_keys(5, len(key_times))
    times = np.linspace(0.0, 1.0, frames)
    computed = compute_morph(im.Sequence(keys, times=key_times), times)
    shown = computed.nearest_frames(6)
    for key in key_times:
        assert int(np.abs(times - key).argmin()) in shown, (key, shown)
    assert len(shown) == 6
