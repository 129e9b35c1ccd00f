"""Nothing a user had is lost: outputs never touch an input, replace only what intrimorph
wrote, are staged and renamed, survive signals; option values are refused by name; the
GLB animation grows linearly with the frames."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import intrimorph as im
from intrimorph.cli import main
from intrimorph.errors import DiskSpaceError, OutputExistsError, OutputIsInputError

from conftest import CUBE_FACES, CUBE_POSITIONS, chromium_or_skip, write_obj

STAGING_GLOB = ".*.intrimorph-staging-*"


def command(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )


def refused(result: subprocess.CompletedProcess[str], *fragments: str) -> str:
    """The one line a refused command printed (exit 2, no traceback)."""
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.fixture
def project(tmp_path: Path) -> Path:
    """A user's folder: two inputs and a file of their own."""
    folder = tmp_path / "project"
    folder.mkdir()
    write_obj(folder / "a.obj", CUBE_POSITIONS, CUBE_FACES)
    write_obj(folder / "b.obj", CUBE_POSITIONS * [1.0, 2.0, 1.0], CUBE_FACES)
    (folder / "notes.txt").write_text("mine\n")
    return folder


@pytest.mark.parametrize(
    "arguments",
    [
        ["morph", "{a}", "{b}", "--frames", "3", "-o", "{project}"],
        ["compare", "{a}", "{b}", "--methods", "linear", "--frames", "3", "-o", "{project}"],
        ["lod", "{a}", "--faces", "6", "--frames", "3", "-o", "{project}"],
        ["morph", "{a}", "{b}", "--frames", "3", "-o", "{a}"],
        ["morph", "{a}", "{b}", "--frames", "3", "-o", "{project}/.."],
        ["view", "{a}", "{b}", "--frames", "3", "-o", "{a}"],
        ["match", "{a}", "{b}", "-o", "{b}"],
        ["correspond", "{a}", "{b}", "-o", "{a}"],
        ["morph", "{a}", "{b}", "-o", "{a}/inside"],
    ],
    ids=[
        "morph",
        "compare",
        "lod",
        "morph-onto-a",
        "parent",
        "view",
        "match",
        "correspond",
        "inside-a",
    ],  # fmt: skip
)
def test_an_output_on_an_input_is_refused_and_nothing_changes(
    project: Path, arguments: list[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(project.parent)
    before = snapshot(project.parent)
    names = {"a": str(project / "a.obj"), "b": str(project / "b.obj"), "project": str(project)}
    refused(command(*(part.format(**names) for part in arguments)), "input")
    assert snapshot(project.parent) == before, "every file still there, byte for byte"
    assert (project / "a.obj").is_file()
    assert not list(project.parent.rglob(STAGING_GLOB))


def test_links_to_an_input_count_as_the_input(project: Path) -> None:
    a = project / "a.obj"
    (project / "soft.obj").symlink_to(a)
    os.link(a, project / "hard.obj")
    before = a.read_bytes()
    for name in ("soft.obj", "hard.obj"):
        refused(command("view", str(a), str(a), "-o", str(project / name)), "input")
    refused(command("morph", str(project / "soft.obj"), str(a), "-o", str(project)), "input")
    assert a.read_bytes() == before


def test_a_folder_intrimorph_did_not_write_needs_overwrite(project: Path, tmp_path: Path) -> None:
    a, b = str(project / "a.obj"), str(project / "b.obj")
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "thesis.tex").write_text("years of work\n")
    refused(command("morph", a, b, "--frames", "3", "-o", str(theirs)), "--overwrite")
    assert (theirs / "thesis.tex").read_text() == "years of work\n"
    # Written by intrimorph: replaced on the next run without asking.
    out = tmp_path / "out"
    assert command("morph", a, b, "--frames", "3", "-o", str(out)).returncode == 0
    assert json.loads((out / ".intrimorph").read_text())["command"] == "morph"
    (out / "stale.txt").write_text("left by intrimorph's last run\n")
    assert command("morph", a, b, "--frames", "4", "-o", str(out)).returncode == 0
    assert (out / "frame_0003.obj").exists() and not (out / "stale.txt").exists()
    # An empty folder is used; a non-intrimorph folder is replaced only when asked.
    empty = tmp_path / "empty"
    empty.mkdir()
    assert command("morph", a, b, "--frames", "3", "-o", str(empty)).returncode == 0
    result = command("morph", a, b, "--frames", "3", "-o", str(theirs), "--overwrite")
    assert result.returncode == 0, result.stderr
    assert not (theirs / "thesis.tex").exists() and (theirs / "frame_0002.obj").exists()
    # A file where a folder goes is refused, never replaced.
    (tmp_path / "report.pdf").write_text("pdf\n")
    refused(command("morph", a, b, "-o", str(tmp_path / "report.pdf")), "not a folder")
    assert (tmp_path / "report.pdf").read_text() == "pdf\n"


def test_the_current_folder_is_never_an_output_folder(
    project: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    work = project.parent / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    a, b = str(project / "a.obj"), str(project / "b.obj")
    for output in (".", ".."):
        refused(command("morph", a, b, "-o", output), "current folder")
    assert list(work.iterdir()) == [] and not list(project.parent.glob(".*"))


def test_single_file_outputs_overwrite_other_files(project: Path, tmp_path: Path) -> None:
    a = str(project / "a.obj")
    target = tmp_path / "corr.json"
    target.write_text("old\n")
    result = command("match", a, a, "-o", str(target))
    assert result.returncode == 0, result.stderr
    assert json.loads(target.read_text())["format"] == "intrimorph-correspondence"
    (tmp_path / "folder").mkdir()
    refused(command("match", a, a, "-o", str(tmp_path / "folder")), "is a folder")


def test_a_video_that_cannot_be_made_writes_nothing_and_makes_no_folder(
    project: Path, tmp_path: Path
) -> None:
    a, b = str(project / "a.obj"), str(project / "b.obj")
    out, deeper = tmp_path / "out", tmp_path / "new" / "deeper" / "m.mp4"
    no_chromium = {**os.environ, "PATH": str(Path(sys.executable).parent)}
    no_chromium.pop("INTRIMORPH_CHROMIUM", None)
    for video, env, fragment in (
        (str(deeper), no_chromium, "Chromium"),
        (str(tmp_path / "m.avi"), None, ".mp4 or .gif"),
        (str(project / "a.obj" / "m.mp4"), None, "input"),
        (str(project / "b.obj"), None, ".mp4 or .gif"),
    ):
        before = snapshot(tmp_path)
        result = command("morph", a, b, "--frames", "3", "-o", str(out), "--video", video, env=env)
        refused(result, fragment)
        assert snapshot(tmp_path) == before and not out.exists()
        assert not (tmp_path / "new").exists(), "no folder made along the video path"
    result = command("view", a, b, "-o", str(tmp_path / "v.html"), "--video", str(deeper),
                     env=no_chromium)  # fmt: skip
    refused(result, "Chromium")
    assert not (tmp_path / "v.html").exists() and not (tmp_path / "new").exists()


def test_a_video_inside_the_output_folder_is_part_of_it(project: Path, tmp_path: Path) -> None:
    chromium_or_skip()
    out = tmp_path / "out"
    result = command("morph", str(project / "a.obj"), str(project / "b.obj"), "--frames", "3",
                     "-o", str(out), "--video", str(out / "m.gif"), "--size", "64x48")  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert (out / "m.gif").stat().st_size > 0 and (out / "frame_0002.obj").exists()


#: The CLI's entry, with Ctrl-C raising KeyboardInterrupt whatever the inherited handling.
INTERRUPTIBLE_CLI = (
    "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "sys.argv[0] = 'intrimorph'; runpy.run_module('intrimorph.cli', run_name='__main__')"
)


def start_long_morph(project: Path, out: Path) -> subprocess.Popen[str]:
    """A morph whose writing lasts long enough to be interrupted: many frames."""
    # Ctrl-C raises in the run even where the test runner was started with SIGINT ignored
    # (a shell's background job without job control): Python then ignores it too, as a
    # user's background run should. With the fault handler, a run that hangs can be made
    # to print its threads' stacks (communicate_or_dump).
    return subprocess.Popen(
        [sys.executable, "-X", "faulthandler", "-c", INTERRUPTIBLE_CLI, "morph",
         str(project / "a.obj"), str(project / "b.obj"), "--frames", "50000", "-o", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def communicate_or_dump(process: subprocess.Popen[str], timeout: float) -> str:
    """The stopped run's stderr; a run still alive after ``timeout`` seconds is aborted
    so that the fault handler prints where each of its threads waits (a hang once seen in
    a fresh clone's run started with SIGINT ignored, before the run's own handler)."""
    try:
        return process.communicate(timeout=timeout)[1]
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGABRT)
        _, stderr = process.communicate(timeout=60)
        raise AssertionError(f"still running {timeout:g} s after the signal:\n{stderr}") from None


def wait_for_staging(folder: Path, process: subprocess.Popen[str]) -> Path:
    for _ in range(12000):
        found = list(folder.glob(STAGING_GLOB))
        if found and any((found[0] / "output").glob("frame_*.obj")):
            return found[0]
        assert process.poll() is None, process.communicate()
        time.sleep(0.01)
    raise AssertionError("the morph never started writing")


@pytest.mark.parametrize(("name", "code"), [("SIGTERM", 143), ("SIGHUP", 129), ("SIGINT", 130)])
def test_a_terminated_run_removes_its_staging(
    project: Path, tmp_path: Path, name: str, code: int
) -> None:
    out = tmp_path / "out"
    process = start_long_morph(project, out)
    wait_for_staging(tmp_path, process)
    process.send_signal(getattr(signal, name))
    stderr = communicate_or_dump(process, timeout=120)
    assert process.returncode == code, stderr
    assert len(stderr.strip().splitlines()) == 1 and "Traceback" not in stderr, stderr
    assert not out.exists() and not list(tmp_path.glob(STAGING_GLOB))


def test_staging_left_by_a_killed_run_is_removed_by_the_next_run(
    project: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    process = start_long_morph(project, out)
    staging = wait_for_staging(tmp_path, process)
    process.kill()
    process.communicate(timeout=60)
    assert staging.is_dir() and not out.exists(), "SIGKILL cannot clean up"
    # A live owner's staging and a look-alike without an owner marker are kept.
    alive = tmp_path / f".x.intrimorph-staging-{'a' * 32}"
    alive.mkdir()
    owner = {"token": "a" * 32, "host": socket.gethostname(), "pid": os.getpid()}
    (alive / "owner.json").write_text(json.dumps(owner))
    stranger = tmp_path / f".y.intrimorph-staging-{'b' * 32}"
    stranger.mkdir()
    (stranger / "keep.txt").write_text("not intrimorph's\n")
    result = command("morph", str(project / "a.obj"), str(project / "b.obj"), "--frames", "3",
                     "-o", str(out))  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert not staging.exists() and alive.is_dir() and (stranger / "keep.txt").exists()


# ---- options ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("arguments", "option"),
    [
        (["morph", "A", "B", "-o", "O", "--fps", value], "--fps")
        for value in ("0", "nan", "-5", "inf")
    ]
    + [
        (["morph", "A", "B", "-o", "O", "--refine", "-1"], "--refine"),
        (["morph", "A", "B", "-o", "O", "--weld-tolerance", "-1"], "--weld-tolerance"),
        (["morph", "A", "B", "-o", "O", "--weld-tolerance", "nan"], "--weld-tolerance"),
        (["morph", "A", "B", "-o", "O", "--planarity-tolerance", "nan"], "--planarity-tolerance"),
        (["morph", "A", "B", "-o", "O", "--planarity-tolerance", "-1"], "--planarity-tolerance"),
        (["morph", "A", "B", "-o", "O", "--frames", "1"], "--frames"),
        (["morph", "A", "B", "-o", "O", "--frames", "10000000000"], "--frames"),
        (["view", "A", "B", "-o", "O", "--frames", "0"], "--frames"),
        (["view", "A", "B", "-o", "O", "--size", "100000x10"], "--size"),
        (["morph", "A", "B", "-o", "O", "--snap", "0"], "--snap"),
        (["morph", "A", "B", "-o", "O", "--improve", "-2"], "--improve"),
        (["check", "A", "B", "--trials", "0"], "--trials"),
        (["check", "A", "B", "--tolerance", "nan"], "--tolerance"),
        (["lod", "A", "-o", "O", "--faces", "3"], "--faces"),
        (["compare", "A", "B", "-o", "O", "--frames", "x"], "--frames"),
        (["match", "A", "B", "-o", "O", "--k-s", "-1"], "--k-s"),
        (["batch", "M.csv", "-o", "O", "--workers", "0"], "--workers"),
        (["validate", "A", "--planarity-tolerance", "inf"], "--planarity-tolerance"),
    ],
)
def test_bad_option_values_are_refused_by_name(
    arguments: list[str], option: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(arguments)
    assert exit_.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"argument {option}" in error and "Traceback" not in error, error


def test_the_options_that_had_no_help_have_it(capsys: pytest.CaptureFixture[str]) -> None:
    for name, option in (("morph", "--frames"), ("check", "--trials"),
                         ("morph", "--planarity-tolerance")):  # fmt: skip
        with pytest.raises(SystemExit):
            main([name, "--help"])
        lines = capsys.readouterr().out.splitlines()
        start = next(k for k, line in enumerate(lines) if line.strip().startswith(option))
        end = next(k for k in range(start + 1, len(lines)) if lines[k].strip().startswith("-"))
        described = " ".join(lines[start:end]).split(maxsplit=2)[2:]
        assert described and len(described[0].split()) > 3, (option, lines[start:end])


# ---- the GLB and the free space --------------------------------------------------------


def played(path: Path, seconds: float) -> np.ndarray:
    """The positions a glTF player shows at ``seconds``: the visible node's base plus its
    weighted targets (sparse accessors and step samplers read by their definition)."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob()

    def read(index: int) -> np.ndarray:
        accessor = gltf.accessors[index]
        width = {"SCALAR": 1, "VEC3": 3}[accessor.type]
        kind = {pygltflib.FLOAT: np.float32, pygltflib.UNSIGNED_INT: np.uint32}
        values = np.zeros(accessor.count * width, dtype=kind[accessor.componentType])
        if accessor.bufferView is not None:
            view = gltf.bufferViews[accessor.bufferView]
            values = np.frombuffer(blob, values.dtype, len(values), view.byteOffset).copy()
        if accessor.sparse is not None:
            sparse = accessor.sparse
            where = np.frombuffer(
                blob,
                np.uint32,
                sparse.count,
                gltf.bufferViews[sparse.indices.bufferView].byteOffset,
            )
            start = gltf.bufferViews[sparse.values.bufferView].byteOffset
            values[where] = np.frombuffer(blob, values.dtype, sparse.count, start)
        return values.reshape(accessor.count, width) if width > 1 else values

    def sample(sampler: pygltflib.AnimationSampler, width: int) -> np.ndarray:
        assert sampler.interpolation == pygltflib.ANIM_STEP
        times, values = read(sampler.input), read(sampler.output).reshape(-1)
        k = max(0, int(np.searchsorted(times, seconds, side="right")) - 1)
        return values.reshape(len(times), -1)[k][:width]

    animation = gltf.animations[0]
    shown = []
    for index, node in enumerate(gltf.nodes):
        primitive = gltf.meshes[node.mesh].primitives[0]
        scale = np.asarray(node.scale if node.scale is not None else [1.0, 1.0, 1.0])
        weights = np.zeros(len(primitive.targets))
        for channel in animation.channels:
            if channel.target.node != index:
                continue
            sampler = animation.samplers[channel.sampler]
            if channel.target.path == "scale":
                scale = sample(sampler, 3)
            else:
                weights = sample(sampler, len(weights))
        if scale.min() > 0:
            positions = read(primitive.attributes.POSITION).astype(np.float64)
            for weight, target in zip(weights, primitive.targets, strict=True):
                positions = positions + weight * read(target["POSITION"])
            shown.append(positions)
    assert len(shown) == 1, f"{len(shown)} nodes visible at {seconds} s"
    return shown[0]


@pytest.mark.parametrize("count", [5, 600])
def test_the_glb_plays_every_frame(tmp_path: Path, count: int) -> None:
    """600 frames span three meshes of targets, shown in turn."""
    from intrimorph.export import FRAMES_PER_MESH, write_glb

    mesh = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    rng = np.random.default_rng(3)
    frames = CUBE_POSITIONS + rng.normal(size=(count, 8, 3)) * 0.1
    write_glb(tmp_path / "m.glb", mesh, frames, frames_per_second=10.0)
    assert count <= FRAMES_PER_MESH or count > 2 * FRAMES_PER_MESH
    for k in sorted({0, 1, count // 2, FRAMES_PER_MESH - 1, FRAMES_PER_MESH, count - 1}):
        if k < count:
            shown = played(tmp_path / "m.glb", k / 10.0 + 1e-3)
            assert np.allclose(shown, frames[k], atol=1e-6), k


def test_the_glb_animation_grows_linearly_with_the_frames(tmp_path: Path) -> None:
    """5000 frames: a dense weights matrix alone would be 100 MB (and 37 GiB at 100 000)."""
    from intrimorph.export import write_glb

    mesh = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    frames = np.broadcast_to(CUBE_POSITIONS, (5000, 8, 3)) * np.linspace(1, 2, 5000)[:, None, None]
    tracemalloc.start()
    try:
        write_glb(tmp_path / "m.glb", mesh, frames)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 60e6, peak
    assert (tmp_path / "m.glb").stat().st_size < 3e6


def test_a_morph_stages_its_folder_once_whatever_its_frame_count(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Frames are written in place inside the staged folder: a staging folder per frame
    listed the growing folder for each one (4 000 frames took 25 s, 50 000 hours)."""
    import intrimorph.outputs as outputs

    made: list[Path] = []
    staging = outputs._staging

    def counted(target: Path, shown: str | os.PathLike[str]) -> object:
        made.append(target)
        return staging(target, shown)

    monkeypatch.setattr(outputs, "_staging", counted)
    mesh = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    morph = im.Morph(mesh, mesh.with_positions(CUBE_POSITIONS * 2.0), method="linear")
    counts = []
    for frames in (3, 40):
        made.clear()
        im.write_morph(morph, tmp_path / f"m{frames}", frames=frames)
        counts.append(len(made))
        written = sorted(p.name for p in (tmp_path / f"m{frames}").glob("frame_*.obj"))
        assert written == [f"frame_{k:04d}.obj" for k in range(frames)]
    assert counts[0] == counts[1], counts
    assert not list(tmp_path.glob(".*intrimorph-staging*"))


def test_outputs_that_would_not_fit_on_the_disk_are_refused_first(
    project: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import shutil

    real = shutil.disk_usage
    monkeypatch.setattr(
        "intrimorph.outputs.shutil.disk_usage",
        lambda path: real(path)._replace(free=50_000_000),
    )
    out = tmp_path / "out"
    code = main(["morph", str(project / "a.obj"), str(project / "b.obj"), "--frames", "100000",
                 "-o", str(out)])  # fmt: skip
    assert code == 2
    error = capsys.readouterr().err.strip()
    assert "--frames 100000 would write about" in error and "50 MB free" in error, error
    assert not out.exists() and not list(tmp_path.glob(STAGING_GLOB))
    with pytest.raises(DiskSpaceError):
        im.write_morph(im.Morph(im.load(project / "a.obj"), im.load(project / "b.obj")), out,
                       frames=200000)  # fmt: skip


def test_the_api_writers_follow_the_same_rule(project: Path, tmp_path: Path) -> None:
    a, b = im.load(project / "a.obj"), im.load(project / "b.obj")
    morph = im.Morph(a, b)
    with pytest.raises(OutputExistsError):
        im.write_morph(morph, project, frames=3)
    with pytest.raises(OutputIsInputError):
        im.write_morph(morph, project, frames=3, overwrite=True, inputs=[project / "a.obj"])
    with pytest.raises(OutputIsInputError):
        im.write_viewer(project / "a.obj", [morph], 3, inputs=[project / "a.obj"])
    assert (project / "notes.txt").read_text() == "mine\n"
    with pytest.raises(ValueError, match="frames_per_second"):
        im.write_morph(morph, tmp_path / "m", frames=3, frames_per_second=0.0)
    assert not (tmp_path / "m").exists()


# ---- the first hour's surprises ---------------------------------------------------------


def test_compare_names_only_the_methods_it_wrote(tmp_path: Path) -> None:
    example = im.load_example("figure")
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    im.save(example.a, a)
    im.save(example.b, b)
    result = command("compare", str(a), str(b), "--methods", "linear,fag-edi", "--frames", "3",
                     "-o", str(tmp_path / "out"))  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "left out fag-edi" in result.stderr
    assert "wrote the comparison of linear to" in result.stdout, result.stdout


def test_lod_triangulates_polygons_itself_and_says_so(project: Path, tmp_path: Path) -> None:
    out = tmp_path / "lod"
    result = command("lod", str(project / "a.obj"), "--faces", "8", "--frames", "3",
                     "-o", str(out))  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "split 6 polygon faces into triangles" in result.stderr
    assert im.load(out / "simplified.obj").face_count <= 8
    assert (out / "morph" / "frame_0002.obj").exists()


def test_validate_names_the_file_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    write_obj(tmp_path / "open.obj", CUBE_POSITIONS, CUBE_FACES[:5])
    line = refused(command("validate", "./open.obj"), "open.obj")
    assert line.count("open.obj") == 1, line


def test_the_demo_videos_last_a_few_seconds() -> None:
    from intrimorph.cli import _parser

    frames = _parser().parse_args(["demo"]).frames
    assert frames / 10.0 >= 3.0, "the demo's clips play at 10 frames per second"


def test_a_batch_resumes_only_in_its_own_folder(project: Path, tmp_path: Path) -> None:
    manifest = project / "jobs.csv"
    manifest.write_text("name,a,b\nstretch,a.obj,b.obj\n")
    before = snapshot(project)
    refused(command("batch", str(manifest), "-o", str(project)), "input")
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "results.csv").write_text("mine\n")
    refused(command("batch", str(manifest), "-o", str(theirs)), "did not write it")
    assert snapshot(project) == before and (theirs / "results.csv").read_text() == "mine\n"
