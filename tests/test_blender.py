"""intrimorph in Blender, tested in real Blender: the bpy module (``bpy==5.0.1``, Python 3.11,
numpy < 2), run as ``python -m pytest tests/test_blender.py`` in a virtual environment that
has it. The ``.blend`` round trip, the add-on's operator on imported OBJs (one connectivity
and two), the shape-key path, the extension zip. Without bpy only the tests that need no
Blender run (the rest skip, saying why)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import intrimorph as im
from intrimorph.blender import BlenderNotAvailableError, write_blend
from intrimorph.blender.job import MorphCancelledError, MorphJob
from intrimorph.blender.package import (
    EXTENSION_ID,
    PackagingError,
    blender_extension_tool,
    blender_platforms,
    build_extension,
)

from conftest import CUBE_FACES, CUBE_POSITIONS, OCTAHEDRON_FACES, OCTAHEDRON_POSITIONS

HAVE_BPY = importlib.util.find_spec("bpy") is not None
needs_bpy = pytest.mark.skipif(
    not HAVE_BPY,
    reason="Blender's Python module bpy is not installed here (pip install bpy==5.0.1 "
    "'numpy<2' in a Python 3.11 environment)",
)

#: float32 keeps 24 bits: a coordinate of magnitude m is stored within m · 2⁻²⁴.
FLOAT32_STEP = float(np.finfo(np.float32).eps)


def float32_tolerance(reference: npt.NDArray[np.float64]) -> float:
    return 2 * FLOAT32_STEP * max(1.0, float(np.abs(reference).max()))


@pytest.fixture(scope="session")
def blender_user_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Blender's user folder for these tests (it writes a cache there on start): private,
    so the tests leave the user's own Blender configuration alone."""
    folder = tmp_path_factory.mktemp("blender-user")
    if "bpy" not in sys.modules:  # Blender reads it once, on import
        os.environ.setdefault("BLENDER_USER_RESOURCES", str(folder))
    return folder


@pytest.fixture
def bpy(blender_user_folder: Path) -> Iterator[Any]:
    """Blender with an empty scene and the add-on registered."""
    if not HAVE_BPY:
        pytest.skip("Blender's Python module bpy is not installed here")
    import bpy as blender

    import intrimorph.blender as addon

    blender.ops.wm.read_factory_settings(use_empty=True)
    addon.register()
    try:
        yield blender
    finally:
        addon.unregister()


def evaluated_positions(bpy: Any, target: Any, frame: float) -> npt.NDArray[np.float64]:
    """Object-space vertex positions of ``target`` as the depsgraph evaluates it at
    ``frame`` (subframes allowed)."""
    scene = bpy.context.scene
    whole = int(np.floor(frame))
    scene.frame_set(whole, subframe=frame - whole)
    evaluated = target.evaluated_get(bpy.context.evaluated_depsgraph_get())
    data = evaluated.to_mesh()
    try:
        points = np.empty(len(data.vertices) * 3, dtype=np.float32)
        data.vertices.foreach_get("co", points)
    finally:
        evaluated.to_mesh_clear()
    return points.reshape(-1, 3).astype(np.float64)


def local_positions(target: Any) -> npt.NDArray[np.float64]:
    points = np.empty(len(target.data.vertices) * 3, dtype=np.float32)
    target.data.vertices.foreach_get("co", points)
    return points.reshape(-1, 3).astype(np.float64)


def polygons(target: Any) -> list[list[int]]:
    return [list(polygon.vertices) for polygon in target.data.polygons]


def world(target: Any, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    matrix = np.array(target.matrix_world, dtype=np.float64)
    return points @ matrix[:3, :3].T + matrix[:3, 3]  # type: ignore[no-any-return]


def nearest_distances(
    points: npt.NDArray[np.float64], among: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Each of ``points``' distance from the nearest of ``among``."""
    gaps = np.linalg.norm(points[:, None, :] - among[None, :, :], axis=2)
    return gaps.min(axis=1)  # type: ignore[no-any-return]


# ---- without Blender ------------------------------------------------------------------


def test_without_bpy_the_error_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch) -> None:
    example = im.load_example("tetrahedra")
    monkeypatch.setitem(sys.modules, "bpy", None)  # makes `import bpy` fail
    with pytest.raises(BlenderNotAvailableError, match=r"pip install 'intrimorph\[blender\]'"):
        write_blend("never.blend", example.a, example.a.positions[None])
    assert issubclass(BlenderNotAvailableError, im.IntrimorphError)
    assert not Path("never.blend").exists()


def test_job_evaluates_every_frame_of_the_morph() -> None:
    example = im.load_example("figure")
    job = MorphJob(example.a, example.b, frames=6, method="intrinsic", refine=0)
    result = job.run()
    expected = im.Morph(example.a, example.b).frames(im.frame_times(6))
    np.testing.assert_array_equal(result.frames, expected)
    assert (job.done, job.total) == (6, 6)
    assert result.mesh.same_connectivity(example.a)


def test_a_cancelled_job_leaves_no_result() -> None:
    example = im.load_example("figure")
    job = MorphJob(example.a, example.b, frames=40, method="intrinsic", refine=0)
    job.cancel()
    job.start()
    assert job.wait(timeout=60)
    assert job.result is None
    assert isinstance(job.error, MorphCancelledError)


def test_job_on_different_connectivity_morphs_on_the_common_mesh() -> None:
    cube = im.Mesh.from_faces(CUBE_POSITIONS - 0.5, CUBE_FACES, name="cube")
    octahedron = im.Mesh.from_faces(OCTAHEDRON_POSITIONS, OCTAHEDRON_FACES, name="octahedron")
    result = MorphJob(cube, octahedron, frames=3, method="linear", refine=0).run()
    assert "different connectivity" in result.notes[0]
    # The default domain is the cube's connectivity (docs/different-connectivity.md §4.3):
    # the cube bit for bit at t = 0, resampled onto the octahedron (|x| + |y| + |z| = 1) at 1.
    assert np.array_equal(result.frames[0], cube.positions)
    assert np.abs(np.abs(result.frames[-1]).sum(axis=1) - 1.0).max() < 1e-12


def test_wheel_platforms_in_blender_names() -> None:
    assert blender_platforms(Path("intrimorph-0.1.0-cp310-abi3-manylinux_2_34_x86_64.whl")) == [
        "linux-x64"
    ]
    assert blender_platforms(Path("x-1-cp310-abi3-manylinux2014_aarch64.whl")) == ["linux-arm64"]
    assert blender_platforms(Path("x-1-cp310-abi3-win_amd64.whl")) == ["windows-x64"]
    assert blender_platforms(Path("x-1-cp310-abi3-macosx_10_12_universal2.whl")) == [
        "macos-x64",
        "macos-arm64",
    ]
    assert blender_platforms(Path("x-1-py3-none-any.whl")) == []
    with pytest.raises(PackagingError, match="not a wheel file name"):
        blender_platforms(Path("intrimorph.zip"))


# ---- the .blend file ------------------------------------------------------------------


@needs_bpy
def test_blend_round_trip_shows_frame_k_at_scene_frame_k_plus_one(bpy: Any, tmp_path: Path) -> None:
    example = im.load_example("figure")  # quads and triangles: polygons must stay
    morph = im.Morph(example.a, example.b)
    frames = morph.frames(im.frame_times(7))
    objects_before = sorted(item.name for item in bpy.data.objects)
    path = write_blend(tmp_path / "out" / "morph.blend", morph.a, frames, name="figure")
    assert path == tmp_path / "out" / "morph.blend"
    assert [p.name for p in path.parent.iterdir()] == ["morph.blend"]  # no temporary left
    # The session that wrote the file keeps exactly what it had.
    assert sorted(item.name for item in bpy.data.objects) == objects_before

    bpy.ops.wm.open_mainfile(filepath=str(path))
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (1, 7)
    assert scene.render.fps / scene.render.fps_base == pytest.approx(10.0)
    assert [item.name for item in scene.objects] == ["figure"]
    target = scene.objects["figure"]
    assert polygons(target) == morph.a.faces
    assert [block.name for block in target.data.shape_keys.key_blocks] == [
        "Basis",
        *(f"frame_{k:04d}" for k in range(1, 7)),
    ]
    for k, expected in enumerate(frames):
        shown = evaluated_positions(bpy, target, k + 1)
        np.testing.assert_allclose(shown, expected, rtol=0, atol=float32_tolerance(expected))
    # Between two scene frames the neighbouring frames blend linearly; after the end the
    # last frame holds.
    halfway = evaluated_positions(bpy, target, 3.5)
    np.testing.assert_allclose(halfway, (frames[2] + frames[3]) / 2, atol=1e-5)
    np.testing.assert_allclose(evaluated_positions(bpy, target, 9), frames[-1], atol=1e-5)
    # OBJ's up axis (y) stands up in Blender: the object is turned, its vertices are not.
    assert tuple(target.rotation_euler) == pytest.approx((np.pi / 2, 0, 0))


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_morph_blend_without_bpy_exits_2_before_any_work(tmp_path: Path) -> None:
    if HAVE_BPY:
        pytest.skip("bpy is installed here: the refusal needs an environment without it")
    example = im.load_example("figure")
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    im.save(example.a, a)
    im.save(example.b, b)
    result = run_cli("morph", str(a), str(b), "-o", str(tmp_path / "out"), "--blend")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "intrimorph[blender]" in result.stderr
    assert not (tmp_path / "out").exists()


@needs_bpy
def test_morph_blend_writes_the_frames_as_shape_keys(bpy: Any, tmp_path: Path) -> None:
    """``morph --blend``: scene frame k + 1 of morph.blend shows frame_kkkk.obj."""
    example = im.load_example("figure")
    a, b = tmp_path / "rest.obj", tmp_path / "pose.obj"
    im.save(example.a, a)
    im.save(example.b, b)
    out = tmp_path / "out"
    result = run_cli("morph", str(a), str(b), "-o", str(out), "--frames", "5", "--blend", "-q")
    assert result.returncode == 0, result.stderr
    bpy.ops.wm.open_mainfile(filepath=str(out / "morph.blend"))
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (1, 5)
    target = scene.objects["rest"]
    for k in range(5):
        expected = im.load(out / f"frame_{k:04d}.obj").positions
        shown = evaluated_positions(bpy, target, k + 1)
        np.testing.assert_allclose(shown, expected, rtol=0, atol=float32_tolerance(expected))


@needs_bpy
def test_morph_blend_of_a_sequence_meets_every_key_at_its_scene_frame(
    bpy: Any, tmp_path: Path
) -> None:
    """``morph P0 P1 P2 --frames 9 --blend``: a shape key per frame after the Basis, scene
    frame k + 1 showing frame_kkkk.obj, and key j at scene frame 4j + 1."""
    example = im.load_example("figure")
    turned = example.a.positions @ np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]).T + 0.5
    keys = [example.a, example.b, example.a.with_positions(turned)]
    paths = [tmp_path / f"p{j}.obj" for j in range(3)]
    for key, path in zip(keys, paths, strict=True):
        im.save(key, path)
    out = tmp_path / "out"
    result = run_cli("morph", *map(str, paths), "-o", str(out), "--frames", "9", "--blend", "-q")
    assert result.returncode == 0, result.stderr
    bpy.ops.wm.open_mainfile(filepath=str(out / "morph.blend"))
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (1, 9)
    target = scene.objects["p0"]
    assert polygons(target) == example.a.faces
    assert [block.name for block in target.data.shape_keys.key_blocks] == [
        "Basis",
        *(f"frame_{k:04d}" for k in range(1, 9)),
    ]
    for k in range(9):
        expected = im.load(out / f"frame_{k:04d}.obj").positions
        shown = evaluated_positions(bpy, target, k + 1)
        np.testing.assert_allclose(shown, expected, rtol=0, atol=float32_tolerance(expected))
    for j, key in enumerate(keys):
        shown = evaluated_positions(bpy, target, 4 * j + 1)
        np.testing.assert_allclose(
            shown, key.positions, rtol=0, atol=float32_tolerance(key.positions)
        )


@needs_bpy
def test_blend_keeps_a_fractional_rate_and_any_number_of_keys(bpy: Any, tmp_path: Path) -> None:
    example = im.load_example("tetrahedra")
    poses = np.stack([example.a.positions * (1 + 0.05 * k) for k in range(23)])
    path = write_blend(tmp_path / "t.blend", example.a, poses, frames_per_second=29.97, up="z")
    bpy.ops.wm.open_mainfile(filepath=str(path))
    scene = bpy.context.scene
    assert scene.frame_end == 23
    assert scene.render.fps / scene.render.fps_base == pytest.approx(29.97, rel=1e-6)
    target = scene.objects[example.a.name]
    assert tuple(target.rotation_euler) == (0, 0, 0)
    for frame in (1, 12, 23):
        np.testing.assert_allclose(
            evaluated_positions(bpy, target, frame),
            poses[frame - 1],
            atol=float32_tolerance(poses),
        )


@needs_bpy
def test_blend_refuses_frames_that_do_not_fit_and_writes_nothing(bpy: Any, tmp_path: Path) -> None:
    example = im.load_example("tetrahedra")
    with pytest.raises(ValueError, match=r"shape \(F, 4, 3\)"):
        write_blend(tmp_path / "bad.blend", example.a, np.zeros((3, 5, 3)))
    broken = np.stack([example.a.positions, example.a.positions])
    broken[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="frame 1 has a non-finite coordinate"):
        write_blend(tmp_path / "bad.blend", example.a, broken)
    with pytest.raises(ValueError, match="frames_per_second must be positive"):
        write_blend(tmp_path / "bad.blend", example.a, broken[:1], frames_per_second=0)
    assert list(tmp_path.iterdir()) == []
    assert len(bpy.data.scenes) == 1 and len(bpy.data.meshes) == 0


# ---- the add-on's operator -------------------------------------------------------------


def import_obj(bpy: Any, path: Path) -> Any:
    bpy.ops.wm.obj_import(filepath=str(path))
    (imported,) = bpy.context.selected_objects
    return imported


def select(bpy: Any, source: Any, target: Any) -> None:
    for item in bpy.context.selected_objects:
        item.select_set(False)
    source.select_set(True)
    target.select_set(True)
    bpy.context.view_layer.objects.active = target


def morph_object(bpy: Any, name: str) -> Any:
    return bpy.data.objects[name]


@needs_bpy
def test_operator_morphs_two_imported_objs_of_one_connectivity(bpy: Any, tmp_path: Path) -> None:
    example = im.load_example("figure")
    im.save(example.a, tmp_path / "rest.obj")
    im.save(example.b, tmp_path / "pose.obj")
    rest = import_obj(bpy, tmp_path / "rest.obj")
    pose = import_obj(bpy, tmp_path / "pose.obj")
    pose.location = (3.0, 0.0, 1.0)  # world transforms are applied
    bpy.context.view_layer.update()
    select(bpy, rest, pose)

    assert bpy.ops.object.intrimorph_morph(frames=5, method="intrinsic") == {"FINISHED"}
    created = bpy.context.active_object
    assert created.name == "rest to pose"
    assert polygons(created) == example.a.faces  # the figure's quads are kept
    # Blender holds float32 positions: the morph starts from those.
    a = example.a.with_positions(world(rest, local_positions(rest)))
    b = example.b.with_positions(world(pose, local_positions(pose)))
    expected = im.Morph(a, b).frames(im.frame_times(5))
    assert len(created.data.shape_keys.key_blocks) == 5
    for k in range(5):
        np.testing.assert_allclose(evaluated_positions(bpy, created, 1 + k), expected[k], atol=1e-5)
    assert bpy.context.scene.frame_end >= 5


@needs_bpy
def test_operator_builds_the_correspondence_for_different_connectivity(
    bpy: Any, tmp_path: Path
) -> None:
    cube = im.Mesh.from_faces(CUBE_POSITIONS - 0.5, CUBE_FACES, name="cube")
    octahedron = im.Mesh.from_faces(OCTAHEDRON_POSITIONS, OCTAHEDRON_FACES, name="octahedron")
    im.save(cube, tmp_path / "cube.obj")
    im.save(octahedron, tmp_path / "octahedron.obj")
    source = import_obj(bpy, tmp_path / "cube.obj")
    target = import_obj(bpy, tmp_path / "octahedron.obj")
    select(bpy, source, target)

    assert bpy.ops.object.intrimorph_morph(frames=4, method="linear") == {"FINISHED"}
    created = morph_object(bpy, "cube to octahedron")
    start = evaluated_positions(bpy, created, 1)
    end = evaluated_positions(bpy, created, 4)
    # The default domain: the cube's connectivity resampled onto the octahedron
    # (docs/different-connectivity.md §4.3), on its surface |x| + |y| + |z| = 1 at the end.
    assert len(start) == 8
    np.testing.assert_allclose(start, world(source, cube.positions), atol=1e-6)
    matrix = np.array(target.matrix_world, dtype=np.float64)
    local = np.linalg.solve(matrix[:3, :3], (end - matrix[:3, 3]).T).T
    assert np.abs(np.abs(local).sum(axis=1) - 1.0).max() < 1e-5


@needs_bpy
def test_operator_morphs_the_basis_into_a_shape_key(bpy: Any) -> None:
    example = im.load_example("figure")
    data = bpy.data.meshes.new("figure")
    data.from_pydata(example.a.positions.tolist(), [], example.a.faces)
    target = bpy.data.objects.new("figure", data)
    bpy.context.scene.collection.objects.link(target)
    target.shape_key_add(name="Basis")
    pose = target.shape_key_add(name="pose")
    pose.data.foreach_set("co", example.b.positions.astype(np.float32).ravel())
    target.location = (0.0, 2.0, 0.0)
    bpy.context.view_layer.update()
    bpy.context.view_layer.objects.active = target
    target.select_set(True)

    assert bpy.ops.object.intrimorph_morph(frames=3, shape_key="pose") == {"FINISHED"}
    created = morph_object(bpy, "figure Basis to pose")
    shift = np.array([0.0, 2.0, 0.0])
    a32 = example.a.positions.astype(np.float32).astype(np.float64) + shift
    b32 = example.b.positions.astype(np.float32).astype(np.float64) + shift
    expected = im.Morph(example.a.with_positions(a32), example.b.with_positions(b32)).frames(
        im.frame_times(3)
    )
    for k in range(3):
        np.testing.assert_allclose(evaluated_positions(bpy, created, 1 + k), expected[k], atol=1e-5)


@needs_bpy
def test_operator_morphs_through_every_shape_key_as_a_sequence(bpy: Any) -> None:
    """Through All Shape Keys: Basis → every key in order, the frames those of
    `im.Sequence` on the keys (float32, as Blender holds them), each key met at its frame."""
    example = im.load_example("figure")
    a, b = example.a.positions, example.b.positions
    middle = 0.5 * (a + b) + np.array([0.0, 0.0, 0.3])
    data = bpy.data.meshes.new("keyed")
    data.from_pydata(a.tolist(), [], example.a.faces)
    target = bpy.data.objects.new("keyed", data)
    bpy.context.scene.collection.objects.link(target)
    target.shape_key_add(name="Basis")
    for name, positions in (("bent", middle), ("pose", b)):
        key = target.shape_key_add(name=name)
        key.data.foreach_set("co", positions.astype(np.float32).ravel())
    bpy.context.view_layer.update()
    bpy.context.view_layer.objects.active = target
    target.select_set(True)

    assert bpy.ops.object.intrimorph_morph(frames=5, all_shape_keys=True) == {"FINISHED"}
    created = morph_object(bpy, "keyed through its shape keys")
    keys = [
        example.a.with_positions(p.astype(np.float32).astype(np.float64)) for p in (a, middle, b)
    ]
    expected = im.Sequence(keys).frames(5)
    for k in range(5):
        np.testing.assert_allclose(evaluated_positions(bpy, created, 1 + k), expected[k], atol=1e-5)
    np.testing.assert_allclose(evaluated_positions(bpy, created, 3), keys[1].positions, atol=1e-6)


@needs_bpy
def test_operator_through_shape_keys_needs_a_key_besides_the_basis(bpy: Any) -> None:
    example = im.load_example("figure")
    data = bpy.data.meshes.new("plain")
    data.from_pydata(example.a.positions.tolist(), [], example.a.faces)
    target = bpy.data.objects.new("plain", data)
    bpy.context.scene.collection.objects.link(target)
    target.shape_key_add(name="Basis")
    bpy.context.view_layer.objects.active = target
    target.select_set(True)
    before = set(bpy.data.objects.keys())

    with pytest.raises(RuntimeError, match="at least one other shape key"):
        bpy.ops.object.intrimorph_morph(all_shape_keys=True)
    assert set(bpy.data.objects.keys()) == before


@needs_bpy
def test_operator_errors_name_the_object_and_create_nothing(bpy: Any) -> None:
    bpy.ops.mesh.primitive_plane_add()  # open: not a closed surface
    plane = bpy.context.active_object
    bpy.ops.mesh.primitive_cube_add(location=(3, 0, 0))
    cube = bpy.context.active_object
    with pytest.raises(RuntimeError, match="select two mesh objects"):
        bpy.ops.object.intrimorph_morph()
    with pytest.raises(RuntimeError, match="Cube: has no shape key 'pose'"):
        bpy.ops.object.intrimorph_morph(shape_key="pose")
    select(bpy, plane, cube)
    with pytest.raises(RuntimeError, match=r"Plane: .*(open|boundary).*Merge by Distance"):
        bpy.ops.object.intrimorph_morph()
    assert sorted(item.name for item in bpy.data.objects) == ["Cube", "Plane"]


@needs_bpy
def test_invoked_in_background_mode_it_runs_at_once(bpy: Any, tmp_path: Path) -> None:
    example = im.load_example("tetrahedra")
    im.save(example.a, tmp_path / "a.obj")
    im.save(example.b, tmp_path / "b.obj")
    source, target = import_obj(bpy, tmp_path / "a.obj"), import_obj(bpy, tmp_path / "b.obj")
    select(bpy, source, target)
    result = bpy.ops.object.intrimorph_morph("INVOKE_DEFAULT", frames=3, method="linear")
    assert result == {"FINISHED"}
    assert morph_object(bpy, "a to b").data.shape_keys.key_blocks[-1].name == "frame_0002"


@needs_bpy
def test_the_window_path_uses_blenders_progress_and_timer_api(bpy: Any) -> None:
    # The modal path needs a window, which background Blender has not: check at least that
    # every call it makes exists in this Blender's API.
    manager = set(bpy.types.WindowManager.bl_rna.functions.keys())
    assert {"progress_begin", "progress_update", "progress_end"} <= manager
    assert {"event_timer_add", "event_timer_remove", "modal_handler_add"} <= manager
    assert callable(bpy.types.WorkSpace.status_text_set)


@needs_bpy
def test_the_menu_offers_the_operator(bpy: Any) -> None:
    from intrimorph.blender.addon import menu_entry

    assert bpy.ops.object.intrimorph_morph.get_rna_type().name == "Intrinsic Morph"
    assert menu_entry in bpy.types.VIEW3D_MT_object_animation._dyn_ui_initialize()


# ---- the extension ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The intrimorph wheel to bundle: ``INTRIMORPH_WHEEL`` (CI builds it once), else a
    skip (a release build takes minutes)."""
    given = os.environ.get("INTRIMORPH_WHEEL")
    if not given:
        pytest.skip("set INTRIMORPH_WHEEL to an intrimorph wheel to test the extension zip")
    return Path(given)


def test_extension_zip_has_the_manifest_the_entry_and_the_wheel(
    wheel: Path, tmp_path: Path
) -> None:
    tomllib = pytest.importorskip("tomllib", reason="reading TOML needs Python 3.11")
    archive = build_extension(tmp_path, wheel)
    assert archive.name == f"intrimorph-{im.__version__}.zip"
    with zipfile.ZipFile(archive) as bundle:
        names = set(bundle.namelist())
        manifest = tomllib.loads(bundle.read("blender_manifest.toml").decode())
        entry = bundle.read("__init__.py").decode()
    assert names == {"blender_manifest.toml", "__init__.py", f"wheels/{wheel.name}"}
    assert manifest["schema_version"] == "1.0.0"
    assert manifest["id"] == EXTENSION_ID and manifest["type"] == "add-on"
    assert manifest["version"] == im.__version__
    assert manifest["wheels"] == [f"./wheels/{wheel.name}"]
    assert "linux-x64" in manifest["platforms"]
    assert "from intrimorph.blender import register, unregister" in entry


@needs_bpy
def test_blenders_extension_tool_accepts_the_zip_and_installs_a_working_add_on(
    wheel: Path, tmp_path: Path
) -> None:
    tool = blender_extension_tool()
    assert tool is not None
    archive = build_extension(tmp_path / "dist", wheel)
    checked = subprocess.run(
        [sys.executable, str(tool), "validate", str(archive)], capture_output=True, text=True
    )
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert "error" not in (checked.stdout + checked.stderr).lower()
    # Install it the way Install from Disk does, into a private user folder, in a fresh
    # Blender that imports intrimorph only from there: the bundled wheel must work alone.
    script = f"""
import importlib.machinery, json, sys

class OnlyTheExtensionsIntrimorph:
    # However this environment has intrimorph installed, take the extension's own.
    @staticmethod
    def find_spec(name, path=None, target=None):
        if name != "intrimorph":
            return None
        bundled = [entry for entry in sys.path if entry.startswith({str(tmp_path / "user")!r})]
        spec = importlib.machinery.PathFinder.find_spec(name, bundled)
        if spec is None:
            raise ImportError("intrimorph is not in the installed extension")
        return spec

sys.meta_path.insert(0, OnlyTheExtensionsIntrimorph)
import bpy
bpy.ops.extensions.package_install_files(
    filepath={str(archive)!r}, repo="user_default", enable_on_install=True)
import intrimorph
bpy.ops.mesh.primitive_cube_add()
bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=1, location=(3, 0, 0))
bpy.data.objects["Cube"].select_set(True)
morphed = bpy.ops.object.intrimorph_morph(frames=3, method="linear")
print(json.dumps({{
    "module": intrimorph.__file__,
    "enabled": [name for name in bpy.context.preferences.addons.keys() if "intrimorph" in name],
    "morphed": sorted(morphed),
    "keys": len(bpy.data.objects["Cube to Icosphere"].data.shape_keys.key_blocks),
    "heavy": sorted(set(sys.modules) & {{"meshio", "rich", "matplotlib", "trimesh", "pygltflib"}}),
}}))
"""
    environment = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    run = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=environment,
        timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    report = json.loads(run.stdout.strip().splitlines()[-1])
    assert report["enabled"] == ["bl_ext.user_default.intrimorph"]
    assert str(tmp_path / "user") in report["module"]  # the bundled wheel's intrimorph
    assert report["morphed"] == ["FINISHED"] and report["keys"] == 3
    # What the add-on runs needs nothing but numpy, which Blender ships.
    assert report["heavy"] == []


class WindowManagerRecorder:
    """Stands in for a window's manager and workspace, which background Blender has not,
    recording the calls of the operator's window path."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, Any]] = []

    def progress_begin(self, low: int, high: int) -> None:
        self.calls.append(("progress_begin", (low, high)))

    def progress_update(self, value: int) -> None:
        self.calls.append(("progress_update", value))

    def progress_end(self) -> None:
        self.calls.append(("progress_end", None))

    def event_timer_add(self, seconds: float, window: Any = None) -> str:
        self.calls.append(("event_timer_add", seconds))
        return "timer"

    def event_timer_remove(self, timer: str) -> None:
        self.calls.append(("event_timer_remove", timer))

    def modal_handler_add(self, operator: Any) -> None:
        self.calls.append(("modal_handler_add", None))

    def status_text_set(self, text: str | None) -> None:
        self.calls.append(("status", text))


def window_path(bpy: Any, **options: Any) -> tuple[Any, Any, WindowManagerRecorder]:
    """The operator's window path (``_start``, then ``modal`` on events) driven with the
    real scene and a recorded window manager."""
    from types import SimpleNamespace

    from intrimorph.blender.addon import INTRIMORPH_OT_morph

    recorder = WindowManagerRecorder()
    context = SimpleNamespace(
        window="window", window_manager=recorder, workspace=recorder,
        active_object=bpy.context.active_object, selected_objects=bpy.context.selected_objects,
        evaluated_depsgraph_get=bpy.context.evaluated_depsgraph_get, scene=bpy.context.scene,
        collection=bpy.context.collection, view_layer=bpy.context.view_layer,
    )  # fmt: skip
    reports: list[tuple[str, str]] = []
    members = {
        name: getattr(INTRIMORPH_OT_morph, name)
        for name in ("_start", "modal", "_job", "_show_status", "_stop", "_finish")
    }
    operator_type = type("RecordedOperator", (), members)
    operator = operator_type()
    operator.__dict__.update(
        {"frames": 11, "method": "intrinsic", "refine": 0, "shape_key": "", "all_shape_keys": False}
        | options
    )
    operator.report = lambda kind, text: reports.append((next(iter(kind)), text))
    operator.reports = reports
    return operator, context, recorder


@needs_bpy
def test_window_path_shows_progress_and_finishes_on_the_timer(bpy: Any, tmp_path: Path) -> None:
    from types import SimpleNamespace

    example = im.load_example("figure")
    im.save(example.a, tmp_path / "rest.obj")
    im.save(example.b, tmp_path / "pose.obj")
    select(bpy, import_obj(bpy, tmp_path / "rest.obj"), import_obj(bpy, tmp_path / "pose.obj"))
    operator, context, recorder = window_path(bpy, frames=9)
    assert operator._start(context) == {"RUNNING_MODAL"}
    assert recorder.calls[0] == ("progress_begin", (0, 9))
    assert operator._running.wait(timeout=120)
    assert operator.modal(context, SimpleNamespace(type="MOUSEMOVE")) == {"PASS_THROUGH"}
    assert operator.modal(context, SimpleNamespace(type="TIMER")) == {"FINISHED"}
    assert ("progress_end", None) in recorder.calls
    assert recorder.calls[-1] == ("status", None)  # the status bar is given back
    created = morph_object(bpy, "rest to pose")
    assert len(created.data.shape_keys.key_blocks) == 9


@needs_bpy
def test_window_path_cancelled_by_escape_creates_nothing(bpy: Any, tmp_path: Path) -> None:
    from types import SimpleNamespace

    example = im.load_example("figure")
    im.save(example.a, tmp_path / "rest.obj")
    im.save(example.b, tmp_path / "pose.obj")
    select(bpy, import_obj(bpy, tmp_path / "rest.obj"), import_obj(bpy, tmp_path / "pose.obj"))
    operator, context, recorder = window_path(bpy, frames=200)
    assert operator._start(context) == {"RUNNING_MODAL"}
    assert operator.modal(context, SimpleNamespace(type="ESC")) == {"CANCELLED"}
    assert operator._running.wait(timeout=120)  # the worker stops; what it made is dropped
    assert ("event_timer_remove", "timer") in recorder.calls
    assert recorder.calls[-1] == ("status", None)
    assert operator.reports == [("WARNING", "Intrinsic Morph cancelled: nothing was created")]
    assert sorted(item.name for item in bpy.data.objects) == ["pose", "rest"]
