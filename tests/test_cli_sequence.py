"""``intrimorph morph P0 P1 P2 -o OUT --frames N`` through every export (issue 24): what
each file holds for a keyframe sequence. The GLB has one morph target per frame and meets
every key at its frame; the viewer's page carries the N frames with the keys on theirs;
the strip shows six frames; the video has N frames, A first and the last key last. (The
``.blend``'s shape keys are tested in real Blender, tests/test_blender.py.)"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

import intrimorph as im

from conftest import chromium_or_skip, random_rotation, write_obj

FRAMES = 9
#: Key j falls on frame j·(N − 1)/n: 0, 4 and 8.
KEY_FRAMES = (0, 4, 8)
Positions = npt.NDArray[np.float64]


def sequence_keys() -> list[im.Mesh]:
    """Three poses of the built-in articulated figure (quads and triangles): A, B, and A
    turned and moved, so that the last segment is a rigid motion."""
    example = im.load_example("figure")
    turned = example.a.positions @ random_rotation(np.random.default_rng(24)).T + [0.5, 0, 0]
    return [example.a, example.b, example.a.with_positions(turned)]


def key_paths(folder: Path) -> list[str]:
    folder.mkdir(exist_ok=True)
    return [
        str(write_obj(folder / f"p{j}.obj", key.positions, key.faces))
        for j, key in enumerate(sequence_keys())
    ]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", *args], capture_output=True, text=True, timeout=600
    )


def float32_tolerance(reference: Positions) -> float:
    """What float32 storage of ``reference`` (and one float32 subtraction) may lose."""
    return 4 * float(np.finfo(np.float32).eps) * max(1.0, float(np.abs(reference).max()))


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One sequence written with the GLB, the viewer page and the strip."""
    folder = tmp_path_factory.mktemp("sequence")
    paths = key_paths(folder / "keys")
    out = folder / "out"
    result = run("morph", *paths, "-o", str(out), "--frames", str(FRAMES), "--html", "--strip")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith(f"through 3 keys to {out}")
    assert "morph.html" in result.stdout and "strip.png" in result.stdout
    return out


def frame_positions(out: Path) -> Positions:
    return np.stack([im.load(out / f"frame_{k:04d}.obj").positions for k in range(FRAMES)])


def test_the_frames_meet_every_key_at_its_frame(written: Path) -> None:
    frames = frame_positions(written)
    for key, frame in zip(sequence_keys(), KEY_FRAMES, strict=True):
        assert np.array_equal(frames[frame], key.positions), frame
    document = json.loads((written / "metrics.json").read_text())
    assert document["key_times"] == [0.0, 0.5, 1.0]
    assert document["n_frames"] == FRAMES


def glb_frames(path: Path) -> tuple[Positions, list[str], int]:
    """Every frame a GLB shows (base + each morph target), its target names and the
    number of keyframes of its animation."""
    import pygltflib

    gltf = pygltflib.GLTF2().load_binary(str(path))
    blob = gltf.binary_blob()

    def read(index: int) -> npt.NDArray[np.float32]:
        accessor = gltf.accessors[index]
        view = gltf.bufferViews[accessor.bufferView]
        start = (view.byteOffset or 0) + (accessor.byteOffset or 0)
        values = np.frombuffer(blob, dtype=np.float32, count=accessor.count * 3, offset=start)
        return values.reshape(-1, 3)

    (mesh,) = gltf.meshes
    (primitive,) = mesh.primitives
    base = read(primitive.attributes.POSITION).astype(np.float64)
    shown = np.stack([base + read(target["POSITION"]) for target in primitive.targets])
    (animation,) = gltf.animations
    (sampler,) = animation.samplers
    return shown, mesh.extras["targetNames"], gltf.accessors[sampler.input].count


def test_the_glb_has_a_morph_target_per_frame_and_the_keys_at_theirs(written: Path) -> None:
    shown, names, keyframes = glb_frames(written / "morph.glb")
    assert names == [f"frame_{k:04d}" for k in range(FRAMES)]
    assert keyframes == FRAMES
    frames = frame_positions(written)
    np.testing.assert_allclose(shown, frames, rtol=0, atol=float32_tolerance(frames))
    for key, frame in zip(sequence_keys(), KEY_FRAMES, strict=True):
        tolerance = float32_tolerance(key.positions)
        np.testing.assert_allclose(shown[frame], key.positions, rtol=0, atol=tolerance)


def test_the_viewer_page_carries_every_frame_with_the_keys_on_theirs(written: Path) -> None:
    from test_viewer import read_page

    meta, blobs = read_page(written / "morph.html")
    assert meta["times"] == [k / (FRAMES - 1) for k in range(FRAMES)]
    (method,) = meta["methods"]
    assert method["name"] == "intrinsic" and len(method["metrics"]) == FRAMES
    quantised = np.frombuffer(blobs[method["positions"]], dtype="<u2").reshape(FRAMES, -1, 3)
    step = np.asarray(meta["box"]["step"])
    decoded = np.asarray(meta["box"]["origin"]) + quantised * step
    for key, frame in zip(sequence_keys(), KEY_FRAMES, strict=True):
        assert np.abs(decoded[frame] - key.positions).max() <= step.max() / 2 * (1 + 1e-9)
    assert "p0.obj → p1.obj → p2.obj" in meta["title"]


def test_the_strip_shows_six_frames_of_the_sequence(written: Path) -> None:
    import matplotlib.image

    strip = matplotlib.image.imread(written / "strip.png")
    height, width = strip.shape[:2]
    # Six square panels side by side, under a title line.
    assert 4 < width / height < 6.5, strip.shape
    assert strip[..., :3].std() > 0.01  # not a blank image


def test_the_video_has_every_frame_from_a_to_the_last_key(tmp_path: Path) -> None:
    chromium_or_skip()
    iio = pytest.importorskip("imageio.v3", reason="the [video] extra is not installed")
    paths = key_paths(tmp_path / "keys")
    video = tmp_path / "out" / "morph.mp4"
    result = run(
        "morph", *paths, "-o", str(tmp_path / "out"), "--frames", str(FRAMES), "-q",
        "--video", str(video), "--size", "160x120",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    images = iio.imread(video, index=None)
    assert images.shape[:3] == (FRAMES, 120, 160)
    # The first segment moves; the last is a rigid motion: frames differ throughout.
    for k in range(FRAMES - 1):
        assert np.abs(images[k + 1].astype(int) - images[k].astype(int)).mean() > 0.05, k
    assert (tmp_path / "out" / "frame_0008.obj").exists()


def test_uneven_key_frames_put_each_key_on_its_frame_in_every_export(tmp_path: Path) -> None:
    paths = key_paths(tmp_path / "keys")
    out = tmp_path / "out"
    result = run(
        "morph", *paths, "-o", str(out), "--frames", "8", "--key-frames", "0,2,7", "-q",
        "--html",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    shown, names, _ = glb_frames(out / "morph.glb")
    assert len(names) == 8
    for key, frame in zip(sequence_keys(), (0, 2, 7), strict=True):
        tolerance = float32_tolerance(key.positions)
        np.testing.assert_allclose(shown[frame], key.positions, rtol=0, atol=tolerance)
    from test_viewer import read_page

    meta, _ = read_page(out / "morph.html")
    assert len(meta["times"]) == 8
    assert json.loads((out / "metrics.json").read_text())["key_times"] == [0.0, 2 / 7, 1.0]
