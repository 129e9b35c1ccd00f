"""Batches on Dask: a LocalCluster of 2 workers runs a manifest of 20+ jobs from the
public meshes and the built-in examples with the same outputs, bit for bit, as each job
alone; invalid inputs fail their jobs only; a worker killed mid-batch loses nothing; an
interrupted batch resumes with only the missing jobs."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import intrimorph as im
from intrimorph.batching import (
    Job,
    _finish,
    _materialised,
    batch,
    completed,
    local_client,
    read_inputs,
    read_manifest,
    run_serially,
)

from conftest import DATA, write_obj

distributed = pytest.importorskip("distributed")

CHEBURASHKA = DATA / "cheburashka-poses"
SMPL = DATA / "smpl-man-woman"


@pytest.fixture(scope="module")
def client() -> Iterator[object]:
    with local_client(2) as dask_client:
        yield dask_client


def example_files(folder: Path) -> list[tuple[str, Path, Path]]:
    pairs = []
    for name in im.EXAMPLES:
        example = im.load_example(name)
        a, b = folder / f"{name}-a.obj", folder / f"{name}-b.obj"
        im.save(example.a, a)
        im.save(example.b, b)
        pairs.append((name, a, b))
    return pairs


def manifest_jobs(folder: Path) -> list[Job]:
    """21 jobs: cheburashka rest → 3 poses and SMPL man → woman with two methods, the 5
    built-in examples with two methods, the figure into a ball (different connectivity),
    and 2 invalid inputs."""
    if not (CHEBURASHKA / "cheburashka.obj").exists():
        pytest.skip(f"public test meshes not found under {DATA}")
    jobs = []
    rest = str(CHEBURASHKA / "cheburashka.obj")
    for pose in ("01", "04", "08"):
        target = str(CHEBURASHKA / f"cheburashka__cheburashka-{pose}.obj")
        for method in ("intrinsic", "linear"):
            jobs.append(Job(f"cheb{pose}-{method}", rest, target, method=method, frames=5))
    for method in ("intrinsic", "linear"):
        jobs.append(
            Job(f"smpl-{method}", str(SMPL / "human_man.obj"), str(SMPL / "human_woman.obj"),
                method=method, frames=4)
        )  # fmt: skip
    for name, a, b in example_files(folder):
        jobs.append(Job(f"{name}-intrinsic", str(a), str(b), frames=6))
        times = (0.0, 0.25, 0.5, 1.0)
        jobs.append(Job(f"{name}-two-phase", str(a), str(b), method="two-phase", times=times))
    # Different connectivity: the correspondence is made in the job.
    figure = im.examples.figure_to_ball()
    im.save(figure.a, folder / "figure.obj")
    im.save(figure.b, folder / "ball.obj")
    figure_files = (str(folder / "figure.obj"), str(folder / "ball.obj"))
    jobs.append(Job("figure-to-ball", *figure_files, frames=4))
    # Two invalid inputs: an edge with three faces, and a file that is not a mesh.
    bad = write_obj(
        folder / "fin.obj",
        im.load_example("tetrahedra").a.positions.tolist() + [[0.3, 0.3, 2.0]],
        [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2], [0, 1, 4]],
    )
    garbage = folder / "garbage.obj"
    garbage.write_text("v 1 2\nf 1 2 x\n")
    tetra = str(folder / "tetrahedra-a.obj")
    jobs.append(Job("invalid-fin", str(bad), tetra))
    jobs.append(Job("invalid-garbage", tetra, str(garbage)))
    assert len(jobs) >= 20
    return jobs


def alone(job: Job, folder: Path) -> Path:
    """The job run by itself, through the public API (the correspondence made
    automatically for meshes of different connectivity)."""
    from intrimorph.spherical import pair_for

    a, b, general = pair_for(im.load(job.a), im.load(job.b))
    if general is not None:
        morph = im.Morph.general(general, method=job.method)
    else:
        morph = im.Morph(a, b, method=job.method)
    title = f"{job.method}: {Path(job.a).name} → {Path(job.b).name}"
    im.write_morph(morph, folder, job.frames, title=title, times=job.times)
    return folder


def output_files(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != "job.json"
    }


def assert_no_partial_folders(out: Path, jobs: list[Job]) -> None:
    by_name = {job.name: job for job in jobs}
    for entry in out.iterdir():
        if entry.is_file():
            assert entry.name in ("batch.json", "batch.csv", ".intrimorph"), entry
            continue
        if entry.name == ".failed":
            continue
        assert entry.name in by_name, f"unexpected folder {entry.name}"
        record = json.loads((entry / "job.json").read_text())
        assert completed(entry, record["key"]) is not None, entry


def test_a_batch_matches_each_job_alone_and_reports_invalid_inputs(
    tmp_path: Path, client: object
) -> None:
    jobs = manifest_jobs(tmp_path)
    out = tmp_path / "out"
    seen: list[int] = []
    summary = batch(jobs, out, client=client, progress=lambda stage, done, total: seen.append(done))
    assert [row["name"] for row in summary.rows] == [job.name for job in jobs]
    assert seen[-1] == len(jobs)
    statuses = {row["name"]: row["status"] for row in summary.rows}
    failed = {name for name, status in statuses.items() if status == "failed"}
    assert failed == {"invalid-fin", "invalid-garbage"}
    errors = {row["name"]: row["error"] for row in summary.rows if row["status"] == "failed"}
    assert "fin.obj" in errors["invalid-fin"] and "3 faces" in errors["invalid-fin"]
    assert "garbage.obj" in errors["invalid-garbage"]
    assert not (out / "invalid-fin").exists()
    for job in jobs:
        if job.name in failed:
            continue
        reference = output_files(alone(job, tmp_path / "alone" / job.name))
        assert output_files(out / job.name) == reference, job.name  # bit for bit
    document = json.loads((out / "batch.json").read_text())
    assert document["counts"] == {"done": len(jobs) - 2, "failed": 2}
    header = (out / "batch.csv").read_text().splitlines()[0]
    assert header.startswith("name,status,method,frames,seconds")
    assert_no_partial_folders(out, jobs)
    # A rerun runs nothing: complete jobs are verified, refused inputs remembered.
    again = batch(jobs, out, client=client)
    assert again.status_counts() == {"cached": len(jobs) - 2, "failed": 2}
    assert all(row.get("cached") for row in again.rows if row["status"] == "failed")


class KillOnce(distributed.WorkerPlugin):  # type: ignore[misc]
    """A Dask worker plugin that kills its worker's process (SIGKILL) when the worker
    starts a task whose key begins with ``prefix``, the first time only (``marker`` is
    created then): the fault is injected from the test, not through the product."""

    name = "intrimorph-test-kill-once"

    def __init__(self, prefix: str, marker: str) -> None:
        self.prefix, self.marker = prefix, marker

    def transition(self, key: object, start: str, finish: str, **kwargs: object) -> None:
        import os
        import signal

        if finish == "executing" and str(key).startswith(self.prefix):
            try:
                descriptor = os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                return  # killed once already
            os.close(descriptor)
            os.kill(os.getpid(), signal.SIGKILL)


def test_a_killed_worker_loses_nothing(tmp_path: Path, client: Any) -> None:
    import cloudpickle

    jobs = [job for job in manifest_jobs(tmp_path) if not job.name.startswith("invalid")]
    marker = tmp_path / "killed"
    # The fifth job kills the worker running it, once; the scheduler runs it again.
    victim = jobs[4]
    # The plugin's class lives in this test module, which the workers cannot import.
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    client.register_plugin(KillOnce(f"intrimorph-{victim.name}-", str(marker)))
    try:
        out = tmp_path / "out"
        # The workers write their own outputs here: a dying one leaves only staging behind.
        summary = batch(jobs, out, client=client, shared_filesystem=True)
    finally:
        client.unregister_worker_plugin(KillOnce.name)
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert marker.exists(), "the worker was killed"
    assert not (out / ".staging").exists()
    names = [row["name"] for row in summary.rows]
    assert sorted(names) == sorted(job.name for job in jobs)  # each exactly once
    assert summary.status_counts() == {"done": len(jobs)}
    assert_no_partial_folders(out, jobs)
    rerun = batch(jobs, out, client=client)
    assert rerun.status_counts() == {"cached": len(jobs)}


def test_the_manifest_has_no_test_hooks() -> None:
    """The fault injection of the test above is not part of the product's input."""
    assert "kill_worker_once" not in {f.name for f in dataclasses.fields(Job)}


def test_an_interrupted_batch_resumes_with_only_the_missing_jobs(
    tmp_path: Path, client: object
) -> None:
    jobs = [job for job in manifest_jobs(tmp_path) if not job.name.startswith("invalid")]
    out = tmp_path / "out"

    def interrupt(stage: str, done: int, total: int) -> None:
        if done >= 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        batch(jobs, out, client=client, progress=interrupt)
    assert_no_partial_folders(out, jobs)
    first = json.loads((out / "batch.json").read_text())
    finished = {row["name"] for row in first["jobs"] if row["status"] == "done"}
    assert 6 <= len(finished) < len(jobs)
    resumed = batch(jobs, out, client=client)
    statuses = {row["name"]: row["status"] for row in resumed.rows}
    assert {n for n, s in statuses.items() if s == "cached"} == finished
    assert {n for n, s in statuses.items() if s == "done"} == {j.name for j in jobs} - finished


def test_a_changed_input_runs_again(tmp_path: Path, client: object) -> None:
    example = im.load_example("cubes")
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    im.save(example.a, a)
    im.save(example.b, b)
    jobs = [Job("cubes", str(a), str(b), frames=3)]
    out = tmp_path / "out"
    assert batch(jobs, out, client=client).status_counts() == {"done": 1}
    im.save(example.b.with_positions(example.b.positions * 2), b)
    assert batch(jobs, out, client=client).status_counts() == {"done": 1}
    (out / "cubes" / "frame_0001.obj").write_text("tampered\n")
    assert batch(jobs, out, client=client).status_counts() == {"done": 1}


def test_manifests_in_csv_and_json_lines_and_their_errors(tmp_path: Path) -> None:
    (tmp_path / "meshes").mkdir()
    csv_manifest = tmp_path / "jobs.csv"
    csv_manifest.write_text(
        "name,a,b,method,frames,times,html\n"
        "one,meshes/a.obj,meshes/b.obj,linear,5,,\n"
        "two,meshes/a.obj,meshes/b.obj,,,0 0.5;1,true\n"
    )
    jobs = read_manifest(csv_manifest)
    assert jobs[0] == Job("one", str(tmp_path / "meshes/a.obj"), str(tmp_path / "meshes/b.obj"),
                          method="linear", frames=5)  # fmt: skip
    assert jobs[1].times == (0.0, 0.5, 1.0) and jobs[1].html and jobs[1].method == "intrinsic"
    lines = tmp_path / "jobs.jsonl"
    lines.write_text('{"name": "x", "a": "/m/a.glb#1", "b": "b.obj", "times": [0, 1]}\n\n')
    (job,) = read_manifest(lines)
    assert job.a == "/m/a.glb#1" and job.b == str(tmp_path / "b.obj")
    cases = {
        "name,a,b,colour\nx,a,b,red\n": "jobs.csv:2: unknown field 'colour'",
        "name,a\nx,a\n": "jobs.csv:2: the field 'b' is missing",
        "name,a,b,frames\nx,a,b,1\n": "frames 1: a morph needs at least 2",
        "name,a,b,frames\nx,a,b,2.5\n": "frames '2.5': a whole number",
        "name,a,b,method\nx,a,b,magic\n": "method 'magic': choose one of",
        "name,a,b\nx/y,a,b\n": "name 'x/y'",
        "name,a,b,times\nx,a,b,0 1.5\n": "times: one or more values in",
        "name,a,b,refine\nx,a,b,-1\n": "refine -1: must be 0 or more",
        "name,a,b,normals\nx,a,b,sideways\n": "normals 'sideways'",
        "name,a,b,volume\nx,a,b,full\n": "volume 'full': 'lerp' or 'none'",
        "name,a,b,snap\nx,a,b,1.5\n": "jobs.csv:2: snap must lie in (0, 1]",
        "name,a,b,domain\nx,a,b,sphere\n": "jobs.csv:2: domain must be one of resampled, overlay",
        "name,a,b,domain,snap\nx,a,b,resampled,0.1\n": "jobs.csv:2: snap and compact act on",
        "name,a,b,video\nx,a,b,avi\n": "video 'avi'",
        "name,a,b,html\nx,a,b,maybe\n": "html 'maybe': true or false",
        "name,a,b\nx,a,b\nx,c,d\n": "jobs.csv:3: name 'x' is also the job of line 2",
        "name,a,b\n": "has no jobs",
    }
    for text, message in cases.items():
        csv_manifest.write_text(text)
        with pytest.raises(im.IntrimorphError, match=message.replace("(", r"\(")):
            read_manifest(csv_manifest)


def test_cli_batch_runs_a_manifest_and_exits_1_when_a_job_failed(tmp_path: Path) -> None:
    (name, a, b), *_ = example_files(tmp_path)
    manifest = tmp_path / "jobs.jsonl"
    manifest.write_text(
        json.dumps({"name": "ok", "a": a.name, "b": b.name, "frames": 3}) + "\n"
        + json.dumps({"name": "missing", "a": "nowhere.obj", "b": b.name}) + "\n"
    )  # fmt: skip
    out = tmp_path / "out"
    run = [sys.executable, "-m", "intrimorph.cli", "batch", str(manifest), "-o", str(out)]
    result = subprocess.run([*run, "--workers", "2"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 1, result.stderr
    assert "2 jobs (1 done, 1 failed)" in result.stdout
    assert "missing: " in result.stderr and "nowhere.obj" in result.stderr
    assert "Traceback" not in result.stderr
    assert len(list((out / "ok").glob("frame_*.obj"))) == 3
    bad = subprocess.run(
        [*run[:-3], str(tmp_path / "jobs.txt"), "-o", str(out)], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "a manifest is .csv, .jsonl or .ndjson" in bad.stderr
    for option, value, message in (
        ("--workers", "0", "--workers:? must be at least 1"),
        ("--retries", "-1", "--retries:? must be (0 or more|at least 0)"),
    ):
        refused = subprocess.run([*run, option, value], capture_output=True, text=True)
        assert refused.returncode == 2 and re.search(message, refused.stderr), refused.stderr


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name,a,b\nbatch.json,a,b\n", "name 'batch.json': the batch writes its own batch.json"),
        ("name,a,b\nBATCH.CSV,a,b\n", "the batch writes its own batch.csv"),
        ("name,a,b\n.failed,a,b\n", "name '.failed': a job name has"),
        ("name,a,b\n.staging,a,b\n", "name '.staging'"),
        ("name,a,b\n..,a,b\n", "name '..'"),
        ("name,a,b\na\\b,a,b\n", "name 'a\\\\b'"),
        ("name,a,b\n" + "x" * 201 + ",a,b\n", "201 bytes, but a job name has at most 200"),
        ("name,a,b\n" + "é" * 101 + ",a,b\n", "202 bytes"),
        ("name,a,b\nx,a,b,extra\n", "jobs.csv:2: more cells than the header has columns"),
        ("name,a,b,frames\nx,a,b,inf\n", "frames 'inf': a whole number"),
        ("name,a,b,frames\nx,a,b,nan\n", "frames 'nan': a whole number"),
        ("name,a,b,weld_tolerance\nx,a,b,nan\n", "weld_tolerance nan: a finite distance"),
        ("name,a,b,weld_tolerance\nx,a,b,-1\n", "weld_tolerance -1.0: a finite distance"),
        ("name,a,b,times\nx,a,b,0 nan\n", "times: one or more values in"),
        ("name,a,b,kill_worker_once\nx,a,b,/tmp/k\n", "unknown field 'kill_worker_once'"),
    ],
)
def test_manifest_names_that_collide_or_are_too_long_and_bad_cells(
    text: str, message: str, tmp_path: Path
) -> None:
    manifest = tmp_path / "jobs.csv"
    manifest.write_text(text, encoding="utf-8")
    with pytest.raises(im.IntrimorphError, match=re.escape(message)) as caught:
        read_manifest(manifest)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ('{"name": "x", "a": "a.obj", "b": "b.obj", "kill_worker_once": "/tmp/k"}',
         "jobs.jsonl:1: unknown field 'kill_worker_once'"),
        ('{"name": "x", "a": ["a.obj"], "b": "b.obj"}', "a ['a.obj']: a text"),
        ('{"name": 5, "a": "a.obj", "b": "b.obj"}', "name 5: a text"),
        ('{"name": null, "a": "a.obj", "b": "b.obj"}', "the field 'name' is missing"),
        ('{"name": "x", "a": "a.obj", "b": "b.obj", "frames": 1e999}',
         "jobs.jsonl:1: the number '1e999' is too large for a float"),
        ('{"name": "x", "a": "a.obj", "b": "b.obj", "frames": NaN}', "NaN is not a number"),
        ('{"name": "x", "a": "a.obj", "b": "b.obj", "times": [true]}', "times [True]: numbers"),
        ('{"name": "x", "a": "a.obj", "b": "b.obj", "weld": "maybe"}', "weld 'maybe': true or"),
        ('{"name": "x", "a": "a.obj", "b": "b.obj", "sampling": "yes"}',
         "sampling 'yes': 'auto', 'on' or 'off'"),
        ("[" * 100_000, "jobs.jsonl:1: the JSON is nested too deeply"),
        ("\udcff", "not UTF-8 text"),
    ],
)  # fmt: skip
def test_json_lines_manifest_values_are_typed(line: str, message: str, tmp_path: Path) -> None:
    manifest = tmp_path / "jobs.jsonl"
    manifest.write_bytes(line.encode("utf-8", errors="surrogateescape") + b"\n")
    with pytest.raises(im.IntrimorphError, match=re.escape(message)) as caught:
        read_manifest(manifest)
    assert "\n" not in str(caught.value)


def test_null_optional_fields_mean_not_given_and_a_folder_is_no_manifest(tmp_path: Path) -> None:
    manifest = tmp_path / "jobs.jsonl"
    manifest.write_text('{"name": "x", "a": "a.obj", "b": "b.obj", "correspondence": null}\n')
    (job,) = read_manifest(manifest)
    assert job.correspondence is None
    folder = tmp_path / "jobs.csv"
    folder.mkdir()
    with pytest.raises(im.IntrimorphError, match="is a directory"):
        read_manifest(folder)


def test_a_jobs_inputs_are_its_files_and_the_gltf_buffers_beside_them(tmp_path: Path) -> None:
    """A glTF's uris that leave its folder are not read by the client (nor shipped to a
    worker): the reader on the worker refuses them by name."""
    folder = tmp_path / "model"
    folder.mkdir()
    (folder / "cube.bin").write_bytes(b"buffer")
    (folder / "texture.png").write_bytes(b"image")
    (tmp_path / "secret.bin").write_bytes(b"TOP-SECRET")
    document = {
        "asset": {"version": "2.0"},
        "buffers": [
            {"uri": "cube.bin"},
            {"uri": "/etc/passwd"},
            {"uri": "../secret.bin"},
            {"uri": "%2e%2e/secret.bin"},
            {"uri": "data:application/octet-stream;base64,AAAA"},
            {"uri": "https://example.org/x.bin"},
        ],
        "images": [{"uri": "texture.png"}, {"uri": "../secret.bin"}],
    }
    (folder / "scene.gltf").write_text(json.dumps(document))
    link = folder / "link.gltf"
    link.write_text(json.dumps({"buffers": [{"uri": "out.bin"}]}))
    (folder / "out.bin").symlink_to(tmp_path / "secret.bin")
    job = Job("x", str(folder / "scene.gltf"), str(link))
    contents = read_inputs(job)
    assert sorted(contents["a"]) == ["cube.bin", "scene.gltf", "texture.png"]
    assert sorted(contents["b"]) == ["link.gltf"]
    assert all(b"TOP-SECRET" not in data for files in contents.values() for data in files.values())


@pytest.mark.parametrize("name", ["../escape.obj", "/abs.obj", "a/../../x", "a\\..\\x", "", "a//b"])
def test_file_names_shipped_between_client_and_workers_stay_in_their_folder(
    name: str, tmp_path: Path
) -> None:
    job = Job("x", str(tmp_path / "a.obj"), str(tmp_path / "b.obj"))
    contents = {"a": {"a.obj": b"v 0 0 0\n", name: b"evil"}, "b": {"b.obj": b""}}
    scratch = tmp_path / "scratch"
    with pytest.raises(im.IntrimorphError, match="refused the file name"):
        _materialised(job, contents, scratch / "inputs")
    assert not (tmp_path / "escape.obj").exists() and not (tmp_path / "x").exists()

    class Returned:
        def result(self) -> dict[str, Any]:
            return {"status": "done", "files": {"frame_0000.obj": b"", name: b"evil"}}

    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(im.IntrimorphError, match="refused the file name"):
        _finish(job, "key", Returned(), out)
    assert sorted(p.name for p in out.iterdir()) == [], "nothing written"


def test_a_jobs_volume_field_is_the_morphs_volume_option(tmp_path: Path) -> None:
    """``volume`` in a manifest is ``morph --volume``: ``none`` gives the in-betweens the
    reconstruction gives, ``lerp`` (the default) the volume-corrected ones, each bit for
    bit as the API's morph with that option (on the cubes, whose in-between the
    reconstruction inflates by 9 %)."""
    example = im.load_example("cubes")
    im.save(example.a, tmp_path / "a.obj")
    im.save(example.b, tmp_path / "b.obj")
    manifest = tmp_path / "jobs.jsonl"
    manifest.write_text(
        json.dumps({"name": "lerp", "a": "a.obj", "b": "b.obj", "frames": 3}) + "\n"
        + json.dumps({"name": "none", "a": "a.obj", "b": "b.obj", "frames": 3,
                      "volume": "none"}) + "\n"
    )  # fmt: skip
    jobs = read_manifest(manifest)
    assert [job.volume for job in jobs] == ["lerp", "none"]
    summary = run_serially(jobs, tmp_path / "out")
    assert [row["status"] for row in summary.rows] == ["done", "done"], summary.rows
    a, b = im.load(tmp_path / "a.obj"), im.load(tmp_path / "b.obj")
    middle = {}
    for volume in ("lerp", "none"):
        written = (tmp_path / "out" / volume / "frame_0001.obj").read_bytes()
        alone = tmp_path / f"alone-{volume}"
        im.write_morph(im.Morph(a, b, volume=volume), alone, 3)
        assert written == (alone / "frame_0001.obj").read_bytes(), volume
        middle[volume] = im.load(tmp_path / "out" / volume / "frame_0001.obj").volume
    lerped = (a.volume + b.volume) / 2
    assert abs(middle["lerp"] / lerped - 1) < abs(middle["none"] / lerped - 1)


def test_a_job_on_a_file_split_at_seams_is_told_the_manifests_weld_field(
    tmp_path: Path,
) -> None:
    from conftest import CUBE_FACES, CUBE_POSITIONS

    faces = [list(f) for f in CUBE_FACES]
    faces[1] = [8, 9, 10, 11]
    seams = write_obj(tmp_path / "seams.obj", np.vstack([CUBE_POSITIONS, CUBE_POSITIONS[4:]]),
                      faces)  # fmt: skip
    cube = write_obj(tmp_path / "cube.obj", CUBE_POSITIONS, CUBE_FACES)
    jobs = [Job("open", str(seams), str(cube)), Job("welded", str(seams), str(cube), weld=True)]
    rows = run_serially(jobs, tmp_path / "out").rows
    assert rows[0]["status"] == "failed"
    assert rows[0]["error"].endswith('weld coincident vertices ("weld": true)'), rows[0]
    assert rows[1]["status"] == "done", rows[1]
