"""The linear morph behind the shared plan/evaluate interface, its outputs and the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import intrimorph as im

from conftest import CUBE_FACES, CUBE_POSITIONS, data_file, random_rotation, random_star_mesh

METRIC_KEYS = {
    "t",
    "volume",
    "volume_lerp",
    "area",
    "mean_edge_error",
    "mean_dihedral_error",
    "max_face_nonplanarity",
}


def test_frame_times_are_exact_at_both_ends() -> None:
    times = im.frame_times(11)
    assert times[0] == 0.0 and times[-1] == 1.0 and times[5] == 0.5
    with pytest.raises(ValueError):
        im.frame_times(1)


def test_linear_endpoints_are_the_inputs_bit_for_bit(rng: np.random.Generator) -> None:
    for _ in range(20):
        points, faces = random_star_mesh(rng)
        a = im.Mesh.from_faces(points, faces)
        b = a.with_positions(
            points @ random_rotation(rng).T * rng.uniform(0.5, 2) + rng.normal(size=3)
        )
        morph = im.Morph(a, b, method="linear")
        assert np.array_equal(morph.evaluate(0.0), a.positions)
        assert np.array_equal(morph.evaluate(1.0), b.positions)
        frames = morph.frames([0.0, 0.3, 1.0])
        assert np.array_equal(frames[0], a.positions) and np.array_equal(frames[2], b.positions)
        np.testing.assert_allclose(
            frames[1], 0.7 * a.positions + 0.3 * b.positions, rtol=1e-15, atol=1e-15
        )


def test_linear_is_identity_preserving(rng: np.random.Generator) -> None:
    points, faces = random_star_mesh(rng)
    a = im.Mesh.from_faces(points, faces)
    frames = im.Morph(a, a, method="linear").frames(np.linspace(0, 1, 7))
    assert all(np.array_equal(f, a.positions) for f in frames)


def test_parallel_frames_equal_single_evaluations(rng: np.random.Generator) -> None:
    points, faces = random_star_mesh(rng, 200)
    a = im.Mesh.from_faces(points, faces)
    b = a.with_positions(points * 1.5)
    morph = im.Morph(a, b, method="linear")
    times = rng.uniform(size=64)
    frames = morph.frames(times)
    for t, frame in zip(times, frames, strict=True):
        assert np.array_equal(frame, morph.evaluate(t))


def test_linear_turns_the_thesis_tetrahedra_inside_out() -> None:
    example = im.load_example("tetrahedra")
    metrics = im.Morph(example.a, example.b, method="linear").metrics(np.linspace(0, 1, 101))
    volumes = np.array([m["volume"] for m in metrics])
    assert volumes.min() <= 0, "the linear path must invert the turned tetrahedron"
    assert volumes[0] == pytest.approx(example.a.volume)
    assert volumes[-1] == pytest.approx(example.b.volume)


def test_metrics_against_hand_computed_values() -> None:
    a = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    b = a.with_positions(CUBE_POSITIONS * 3.0)
    m = im.Morph(a, b, method="linear").metrics([0.5])[0]
    assert METRIC_KEYS <= set(m)
    assert m["volume"] == pytest.approx(8.0)  # edge 2
    assert m["volume_lerp"] == pytest.approx(14.0)  # (1 + 27) / 2
    assert m["area"] == pytest.approx(24.0)
    assert m["mean_edge_error"] == pytest.approx(0.0, abs=1e-15)  # uniform scaling
    assert m["mean_dihedral_error"] == pytest.approx(0.0, abs=1e-15)


def test_edge_error_of_a_twisted_box() -> None:
    """The top face turned by 90°: at t = 1/2 the linear path puts each top corner on the
    chord, so the top edges shrink to 1/√2 and the side edges to √1.25, while the lerped
    lengths are 1 and (1 + √2)/2 — the mean relative error over the 12 edges follows."""
    a = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    twisted = CUBE_POSITIONS.copy()
    twisted[4:, :2] = (twisted[4:, :2] - 0.5) @ np.array([[0.0, -1.0], [1.0, 0.0]]).T + 0.5
    b = a.with_positions(twisted)
    metrics = im.Morph(a, b, triangulate="none", method="linear").metrics([0.0, 0.5, 1.0])
    assert metrics[0]["mean_edge_error"] == 0.0 and metrics[2]["mean_edge_error"] == 0.0
    side_lerp = (1 + np.sqrt(2)) / 2
    top_error = 1 - 1 / np.sqrt(2)
    side_error = abs(np.sqrt(1.25) - side_lerp) / side_lerp
    expected = (4 * top_error + 4 * side_error) / 12
    assert metrics[1]["mean_edge_error"] == pytest.approx(expected, rel=1e-12)
    assert metrics[1]["max_face_nonplanarity"] > 0.01  # the side quads twist


def test_refinement_brings_edges_closer_to_their_lerped_lengths() -> None:
    a = im.load(data_file("cheburashka-poses", "cheburashka.obj"))
    b = im.load(data_file("cheburashka-poses", "cheburashka__cheburashka-04.obj"))
    errors = [im.Morph(a, b, refine=k).metrics([0.5])[0]["mean_edge_error"] for k in (0, 2, 4)]
    assert errors[0] > errors[1] > errors[2]
    with pytest.raises(ValueError, match="refine"):
        im.Morph(a, b, refine=-1)


def test_different_connectivity_is_refused() -> None:
    a = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    b = im.load_example("tetrahedra").a
    with pytest.raises(im.ConnectivityMismatchError, match="do not share connectivity"):
        im.Morph(a, b)
    with pytest.raises(ValueError, match="unknown method"):
        im.Morph(a, a, method="nope")


def test_nonplanar_faces_are_split_and_said_so() -> None:
    a = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    lifted = CUBE_POSITIONS.copy()
    lifted[6, 2] = 1.3
    b = a.with_positions(lifted)
    with pytest.warns(im.TriangulationWarning, match="split 1 polygon faces"):
        morph = im.Morph(a, b)
    assert morph.a.face_count == 7 and morph.split_faces == 1
    with pytest.warns(im.TriangulationWarning, match="split 6"):
        assert im.Morph(a, b, triangulate="all").a.face_count == 12
    assert im.Morph(a, b, triangulate="none").a.face_count == 6


def validate_glb(path: Path, vertex_count: int, frame_count: int) -> None:
    """Structural checks of a morph GLB, reloaded with pygltflib."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(path))
    assert gltf.asset.version == "2.0"
    blob = gltf.binary_blob()
    assert len(gltf.meshes) == 1 and len(gltf.meshes[0].primitives) == 1
    primitive = gltf.meshes[0].primitives[0]
    assert len(primitive.targets) == frame_count
    assert len(gltf.meshes[0].weights) == frame_count
    for index, accessor in enumerate(gltf.accessors):
        if accessor.bufferView is None:
            # The animation's weights: sparse, one non-zero per keyframe.
            assert accessor.sparse is not None and accessor.sparse.count == frame_count
            continue
        view = gltf.bufferViews[accessor.bufferView]
        width = {"SCALAR": 1, "VEC3": 3}[accessor.type]
        size = {5126: 4, 5125: 4}[accessor.componentType] * width * accessor.count
        assert view.byteOffset + view.byteLength <= len(blob)
        assert view.byteLength == size, f"accessor {index}"
    position = gltf.accessors[primitive.attributes.POSITION]
    assert position.count == vertex_count and position.min and position.max
    for target in primitive.targets:
        assert gltf.accessors[target["POSITION"]].count == vertex_count
        assert gltf.accessors[target["POSITION"]].min is not None
    indices = gltf.accessors[primitive.indices]
    assert indices.count % 3 == 0 and indices.max[0] < vertex_count
    (animation,) = gltf.animations
    sampler = animation.samplers[0]
    assert sampler.interpolation == "STEP"
    assert gltf.accessors[sampler.input].count == frame_count
    assert gltf.accessors[sampler.output].count == frame_count * frame_count
    assert animation.channels[0].target.path == "weights"


def test_morph_cli_on_cheburashka(tmp_path: Path) -> None:
    import trimesh

    a = data_file("cheburashka-poses", "cheburashka.obj")
    b = data_file("cheburashka-poses", "cheburashka__cheburashka-01.obj")
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", "morph", str(a), str(b), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    frames = sorted(out.glob("frame_*.obj"))
    assert [f.name for f in frames] == [f"frame_{k:04d}.obj" for k in range(11)]
    mesh_a, mesh_b = im.load(a), im.load(b)
    assert np.array_equal(im.load(frames[0]).positions, mesh_a.positions)
    assert np.array_equal(im.load(frames[-1]).positions, mesh_b.positions)
    validate_glb(out / "morph.glb", mesh_a.vertex_count, 11)
    scene = trimesh.load(out / "morph.glb")
    assert sum(len(g.vertices) for g in scene.geometry.values()) == mesh_a.vertex_count
    assert len(im.load_poses(out / "morph.glb")) == 12
    document = json.loads((out / "metrics.json").read_text())
    assert document["method"] == im.DEFAULT_METHOD == "intrinsic"
    assert document["n_frames"] == 11
    assert len(document["frames"]) == 11
    for k, frame in enumerate(document["frames"]):
        assert METRIC_KEYS <= set(frame)
        assert frame["t"] == k / 10
        assert all(np.isfinite(v) for v in frame.values())
    assert document["frames"][0]["mean_edge_error"] == 0.0
    assert document["frames"][-1]["mean_edge_error"] == 0.0
    assert 0 < document["frames"][5]["mean_edge_error"] < 0.01
    assert document["frames"][0]["volume"] == pytest.approx(mesh_a.volume, rel=1e-12)


def test_morph_cli_reads_gltf_poses(tmp_path: Path) -> None:
    path = data_file("gltf-morph", "AnimatedMorphCube", "AnimatedMorphCube.gltf")
    out = tmp_path / "cube"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "intrimorph.cli",
            "morph",
            f"{path}#0",
            f"{path}#2",
            "--weld",
            "-o",
            str(out),
            "--frames",
            "5",
            "-q",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    validate_glb(out / "morph.glb", 8, 5)


def test_info_command(tmp_path: Path) -> None:
    path = tmp_path / "cube.obj"
    im.save(im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES), path)
    result = subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", "info", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0
    assert "vertices 8, edges 12, faces 6" in result.stdout
    assert "quads: 6" in result.stdout and "genus 0" in result.stdout
    assert "volume 1" in result.stdout


#: The demo's test writes 3 frames of every example (the ends and t = 0.5): what it
#: checks does not depend on the count, and its strips, OBJ frames and videos cost
#: about as many frames as they show.
DEMO_TEST_FRAMES = 3


def test_demo_writes_every_example(tmp_path: Path) -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "intrimorph.cli",
            "demo",
            "-o",
            str(tmp_path / "demo"),
            "--frames",
            str(DEMO_TEST_FRAMES),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    for name in im.EXAMPLES:
        for method in im.METHODS:
            folder = tmp_path / "demo" / name / method
            if method.startswith("fag-") and name in ("horns", "figure"):
                # Flat box sides: the face planes do not fix their inner vertices.
                assert f"{name}: left out {method} does not apply" in result.stderr
                assert not folder.exists()
                continue
            assert len(list(folder.glob("frame_*.obj"))) == DEMO_TEST_FRAMES
            assert (folder / "morph.glb").stat().st_size > 0
            assert json.loads((folder / "metrics.json").read_text())["n_frames"] == DEMO_TEST_FRAMES
            png = (folder / "strip.png").read_bytes()
            assert png.startswith(b"\x89PNG")
    for name in im.examples.GENERAL_EXAMPLES:  # general correspondences
        for method in ("linear", "two-phase", "two-phase-frames", "intrinsic"):
            folder = tmp_path / "demo" / name / method
            assert len(list(folder.glob("frame_*.obj"))) == DEMO_TEST_FRAMES
        assert (tmp_path / "demo" / name / "comparison.png").read_bytes().startswith(b"\x89PNG")
    # Different connectivity, correspondence made automatically: every method that
    # applies to a one-to-one pair, with exact ends (A's and the ball's volumes).
    for name, make in im.examples.AUTOMATIC_EXAMPLES.items():
        pair = make()
        assert not pair.a.same_connectivity(pair.b)
        for method in ("linear", "two-phase-frames", "intrinsic", "dg-blend"):
            folder = tmp_path / "demo" / name / method
            frames = sorted(folder.glob("frame_*.obj"))
            assert len(frames) == DEMO_TEST_FRAMES
            first, last = im.load(frames[0]), im.load(frames[-1])
            assert first.volume == pytest.approx(pair.a.volume, rel=1e-6)
            assert last.volume == pytest.approx(pair.b.volume, rel=1e-6)
    # Every example also has its viewer page and, with a Chromium, its video.
    from intrimorph.viewer import chromium_path

    for name in [*im.EXAMPLES, *im.examples.GENERAL_EXAMPLES, *im.examples.AUTOMATIC_EXAMPLES]:
        page = (tmp_path / "demo" / name / "viewer.html").read_text()
        assert 'id="intrimorph-meta"' in page
        if chromium_path() is not None:
            assert (tmp_path / "demo" / name / "morph.mp4").stat().st_size > 1000
        else:
            assert "videos left out" in result.stderr


def test_examples_are_valid_pairs() -> None:
    for name in im.EXAMPLES:
        example = im.load_example(name)
        assert example.a.same_connectivity(example.b)
        assert example.a.volume > 0 and example.b.volume > 0
        assert len(example.a.nonplanar_faces()) == 0 and len(example.b.nonplanar_faces()) == 0
    figure = im.load_example("figure")
    assert figure.a.face_size_histogram()[4] > 50, "the figure is a polygon (quad) surface"


def test_frames_report_progress_in_chunks_and_can_be_cancelled(tmp_path: Path) -> None:
    example = im.load_example("figure")
    morph = im.Morph(example.a, example.b, method="intrinsic")
    times = np.linspace(0.0, 1.0, 41)
    calls: list[tuple[str, int, int]] = []
    chunked = morph.frames(times, progress=lambda *call: calls.append(call))
    assert np.array_equal(chunked, morph.frames(times))
    done = [d for _, d, _ in calls]
    assert done == sorted(done) and done[-1] == len(times) and len(calls) >= 1
    assert {(stage, total) for stage, _, total in calls} == {("evaluate", len(times))}

    class Stop(Exception):
        pass

    def cancel(stage: str, done: int, total: int) -> None:
        raise Stop

    target = tmp_path / "cancelled"
    with pytest.raises(Stop):
        im.write_morph(morph, target, frames=41, progress=cancel)
    assert not target.exists()
    assert list(tmp_path.iterdir()) == [], "nothing partial is left behind"
