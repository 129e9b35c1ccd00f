"""Batches of morphs on Dask (``dask.distributed``): many pairs, on this machine's cores
or on a cluster the user already has, resumable and with nothing lost when a worker dies.

A job is one morph: A, B, a method, frames (or t values) and options, and a name; its
outputs (those of ``intrimorph morph``: OBJ frames, ``morph.glb``, ``metrics.json``, and
optionally ``morph.html`` and a video) go to ``OUT/<name>/``, with ``job.json``: the job,
its key, and the SHA-256 of every output file.

* **Where the work happens.** Planning and evaluation run on the workers. On a cluster
  given by its scheduler's address, the client reads each job's input files and sends
  their bytes, and the worker sends the output files' bytes back; the client writes them.
  So the workers need intrimorph, not the client's file system. With
  ``shared_filesystem=True`` (CLI ``--shared-filesystem``), and always on the local
  cluster (the same machine), the workers read the inputs and write the outputs
  themselves, by path; the client only renames finished folders into place.
* **Atomic.** A job folder appears complete or not at all: outputs are written to a
  temporary folder next to it and renamed into place (``OUT/.staging`` when the workers
  write). The summary, ``OUT/batch.json`` and ``OUT/batch.csv``, is rewritten atomically
  after every job, so an interrupted batch leaves a true one.
* **Resumable.** A job's key is the SHA-256 of the intrimorph version, its options and
  the content of its input files. A rerun skips (status ``cached``) every job whose
  folder has the same key and whose output files all still have their recorded hashes.
* **Fault tolerant.** An invalid input or a method that does not apply fails its own job
  (status ``failed``, the clear error message, no folder) and never the batch; it is
  recorded (``OUT/.failed/<name>.json``) so that a rerun with the same inputs reports it
  without running it again, and runs it once the inputs change. Other
  errors are retried up to ``retries`` times. A worker that dies loses only its running
  job, which the scheduler runs again elsewhere (Dask reschedules the tasks of a lost
  worker up to ``distributed.scheduler.allowed-failures`` times, then the job fails with
  that message). Every job appears exactly once in the summary.
* **Order.** Jobs are started largest first (input size × frames), so that the batch
  does not end waiting on one big job.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import shutil
import tempfile
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields
from pathlib import Path, PurePosixPath
from typing import Any

from . import strict_json
from .errors import IntrimorphError

#: The frame metrics (keys of :data:`intrimorph.computed.METRIC`) a job's summary
#: reduces over its frames, and how: column ``<key>_<reduction>``.
SUMMARISED_METRICS: dict[str, tuple[str, ...]] = {
    "volume_ratio": ("min", "max"),
    "mean_edge_error": ("max",),
}
_REDUCTIONS: dict[str, Callable[[list[float]], float]] = {"min": min, "max": max}

#: The summary's columns, in order (batch.csv).
SUMMARY_COLUMNS = (
    "name",
    "status",
    "method",
    "frames",
    "seconds",
    "plan_s",
    "evaluate_and_write_s",
    *(
        f"{key}_{reduction}"
        for key, reductions in SUMMARISED_METRICS.items()
        for reduction in reductions
    ),
    "worker",
    "error",
)

_NAME_RULE = "letters, digits, '-', '_' and '.', not starting with '.'"

#: The files a batch writes beside the job folders (compared without case: some file
#: systems ignore it); the hidden ones (.failed, .staging) are excluded by the name rule.
_RESERVED_NAMES = ("batch.json", "batch.csv")

#: The longest job name, in UTF-8 bytes: a job's staging folder adds 33 characters to it
#: and the file-name limit of common file systems is 255 bytes.
NAME_BYTES = 200


class ManifestError(IntrimorphError):
    """A batch manifest that cannot be read: the message names the file, the line and
    the field."""


@dataclass(frozen=True)
class Job:
    """One morph of a batch. ``a``, ``b``: mesh files (``FILE#K`` for pose K of a glTF);
    ``times``: t values instead of ``frames`` evenly spaced ones; ``video``: ``"mp4"``
    or ``"gif"``; ``snap``: for inputs of different connectivity, the common mesh snapped
    within it (1: compact; see :func:`intrimorph.correspond`); ``domain``: for inputs of
    different connectivity, ``"resampled"`` (the default, or ``"overlay"`` with ``snap``) or
    ``"overlay"`` (docs/different-connectivity.md §4.3); ``volume``: ``"lerp"`` (each
    in-between's volume kept near the lerp of the end volumes) or ``"none"``, as the CLI's
    ``--volume``; ``sampling``: ``"auto"``, ``"on"`` or ``"off"``, as the CLI's
    ``--sampling``."""

    name: str
    a: str
    b: str
    method: str = "intrinsic"
    frames: int = 11
    times: tuple[float, ...] | None = None
    refine: int = 0
    normals: str = "frames"
    volume: str = "lerp"
    sampling: str = "auto"
    weld: bool = False
    weld_tolerance: float = 0.0
    correspondence: str | None = None
    snap: float | None = None
    domain: str | None = None
    html: bool = False
    video: str | None = None
    blend: bool = False

    def options(self) -> dict[str, Any]:
        """Everything but the name and the inputs that decides the outputs."""
        skip = {"name", "a", "b", "correspondence"}
        return {k: v for k, v in asdict(self).items() if k not in skip}

    def input_specs(self) -> dict[str, str]:
        specs = {"a": self.a, "b": self.b}
        if self.correspondence:
            specs["correspondence"] = self.correspondence
        return specs


def check_job(job: Job, where: str = "") -> None:
    """Refuses a job that cannot run, naming ``where`` it came from and the field."""
    from .domain import domain_for
    from .morph import METHODS
    from .spherical import snap_fraction

    prefix = f"{where}: " if where else ""
    name = job.name
    if not name or name.startswith(".") or any(not (c.isalnum() or c in "-_.") for c in name):
        raise ManifestError(f"{prefix}name {_shown(name)}: a job name has {_NAME_RULE}")
    if name.lower() in _RESERVED_NAMES:
        raise ManifestError(
            f"{prefix}name {name!r}: the batch writes its own {name.lower()} there; "
            "choose another name"
        )
    if len(name.encode()) > NAME_BYTES:
        raise ManifestError(
            f"{prefix}name {_shown(name)}: {len(name.encode())} bytes, but a job name has at "
            f"most {NAME_BYTES} (it names folders)"
        )
    if job.method not in METHODS:
        raise ManifestError(f"{prefix}method {job.method!r}: choose one of {', '.join(METHODS)}")
    if job.times is None and job.frames < 2:
        raise ManifestError(f"{prefix}frames {job.frames}: a morph needs at least 2")
    if job.times is not None and (
        len(job.times) < 1 or any(not 0.0 <= t <= 1.0 for t in job.times)
    ):
        raise ManifestError(f"{prefix}times: one or more values in [0, 1]")
    if not (job.weld_tolerance >= 0 and math.isfinite(job.weld_tolerance)):
        raise ManifestError(f"{prefix}weld_tolerance {job.weld_tolerance}: a finite distance ≥ 0")
    if job.refine < 0:
        raise ManifestError(f"{prefix}refine {job.refine}: must be 0 or more")
    if job.normals not in ("frames", "thesis"):
        raise ManifestError(f"{prefix}normals {job.normals!r}: 'frames' or 'thesis'")
    if job.volume not in ("lerp", "none"):
        raise ManifestError(f"{prefix}volume {job.volume!r}: 'lerp' or 'none'")
    if job.sampling not in ("auto", "on", "off"):
        raise ManifestError(f"{prefix}sampling {job.sampling!r}: 'auto', 'on' or 'off'")
    try:
        domain_for(job.domain, snap_fraction(job.snap))
    except ValueError as error:
        raise ManifestError(f"{prefix}{error}") from None
    if job.snap is not None and job.correspondence:
        raise ManifestError(
            f"{prefix}snap shapes a correspondence built for the job: it does not apply with "
            "correspondence (a file has its own; leave one of them out)"
        )
    if job.video not in (None, "mp4", "gif"):
        raise ManifestError(f"{prefix}video {job.video!r}: 'mp4' or 'gif'")


# ---- manifests ------------------------------------------------------------------------

_FIELDS = {f.name: f for f in fields(Job)}


def read_manifest(path: str | os.PathLike[str]) -> list[Job]:
    """The jobs of a manifest: CSV (a header row naming Job's fields; ``times`` as
    numbers separated by spaces or ';') or JSON lines (``.jsonl``/``.ndjson``: one
    object per line). Relative paths are relative to the manifest's folder. Refused with
    the line and the field named when anything is wrong; names must be unique."""
    manifest = Path(path)
    if manifest.suffix.lower() not in (".csv", ".jsonl", ".ndjson"):
        raise ManifestError(f"{manifest}: a manifest is .csv, .jsonl or .ndjson")
    if manifest.is_dir():
        raise ManifestError(f"{manifest}: is a directory, not a manifest")
    try:
        text = strict_json.decoded(manifest.read_bytes())
    except OSError as error:
        raise ManifestError(f"{manifest}: cannot read the manifest: {error.strerror}") from None
    except strict_json.StrictJsonError as error:
        raise ManifestError(f"{manifest}: {error}") from None
    rows: list[tuple[int, dict[str, Any]]] = []
    if manifest.suffix.lower() in (".jsonl", ".ndjson"):
        for number, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            try:
                item = strict_json.parse(line)
            except strict_json.StrictJsonError as error:
                raise ManifestError(f"{manifest}:{number}: {error}") from None
            if not isinstance(item, dict):
                raise ManifestError(f"{manifest}:{number}: a job is a JSON object")
            # null means "not given", as an empty CSV cell does.
            rows.append((number, {k: v for k, v in item.items() if v is not None}))
    else:
        reader = csv.DictReader(io.StringIO(text, newline=""))
        try:
            for row in reader:
                number = reader.line_num
                if None in row:
                    raise ManifestError(
                        f"{manifest}:{number}: more cells than the header has columns"
                    )
                rows.append((number, {k: v for k, v in row.items() if v not in (None, "")}))
        except csv.Error as error:
            raise ManifestError(f"{manifest}:{reader.line_num}: not CSV: {error}") from None
    jobs = [_job(item, manifest, number) for number, item in rows]
    seen: dict[str, int] = {}
    for (number, _), job in zip(rows, jobs, strict=True):
        if job.name in seen:
            raise ManifestError(
                f"{manifest}:{number}: name {job.name!r} is also the job of line {seen[job.name]}"
            )
        seen[job.name] = number
    if not jobs:
        raise ManifestError(f"{manifest}: the manifest has no jobs")
    return jobs


def _job(item: dict[str, Any], manifest: Path, number: int) -> Job:
    where = f"{manifest}:{number}"
    unknown = sorted(set(item) - set(_FIELDS))
    if unknown:
        raise ManifestError(f"{where}: unknown field {unknown[0]!r}; fields: {', '.join(_FIELDS)}")
    for required in ("name", "a", "b"):
        if required not in item:
            raise ManifestError(f"{where}: the field {required!r} is missing")
    values: dict[str, Any] = {}
    for key, raw in item.items():
        try:
            values[key] = _field_value(key, raw)
        except (TypeError, ValueError, OverflowError) as error:
            raise ManifestError(f"{where}: {key} {_shown(raw)}: {error}") from None
    base = manifest.parent
    for key in ("a", "b", "correspondence"):
        if values.get(key):
            values[key] = _resolved(str(values[key]), base)
    job = Job(**values)
    check_job(job, where)
    return job


def _field_value(key: str, raw: Any) -> Any:
    """A manifest cell (text) or JSON value as the field's type; ValueError or TypeError
    say what the field takes."""
    if key in ("frames", "refine"):
        if isinstance(raw, bool) or not isinstance(raw, int | float | str):
            raise ValueError("a whole number")
        number = float(raw)
        if not math.isfinite(number) or number != int(number):
            raise ValueError("a whole number")
        return int(number)
    if key in ("weld_tolerance", "snap"):
        if isinstance(raw, bool) or not isinstance(raw, int | float | str):
            raise ValueError("a number")
        return float(raw)
    if key in ("weld", "html", "blend"):
        if isinstance(raw, bool):
            return raw
        text = str(raw).strip().lower()
        if not isinstance(raw, str | int) or text not in ("true", "false", "1", "0", "yes", "no"):
            raise ValueError("true or false")
        return text in ("true", "1", "yes")
    if key == "times":
        values = raw if isinstance(raw, list) else str(raw).replace(";", " ").split()
        if any(isinstance(v, bool) or not isinstance(v, int | float | str) for v in values):
            raise ValueError("numbers")
        return tuple(float(v) for v in values)
    if not isinstance(raw, str):
        raise ValueError("a text")
    return raw


def _shown(value: Any) -> str:
    """A value of a manifest shown in a message, shortened to keep the message one line."""
    text = repr(value)
    return text if len(text) <= 60 else text[:60] + "…"


def _resolved(spec: str, base: Path) -> str:
    path, hash_, pose = spec.partition("#")
    full = Path(path) if Path(path).is_absolute() else base / path
    return f"{full}{hash_}{pose}"


# ---- keys and verification -----------------------------------------------------------


def _input_files(spec: str) -> list[Path]:
    """The files a mesh spec reads: the file, and for a .gltf the buffers and images it
    names beside it. A uri the reader would refuse (a URL, an absolute path, one leaving
    the folder) is not read here either: the worker's reader names it."""
    from .errors import MeshFormatError
    from .io import gltf_resource

    path = Path(spec.partition("#")[0])
    files = [path]
    if path.suffix.lower() == ".gltf":
        try:
            document = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):
            return files  # the reader names the problem
        if not isinstance(document, dict):
            return files
        for kind in ("buffers", "images"):
            entries = document.get(kind)
            for index, entry in enumerate(entries if isinstance(entries, list) else []):
                uri = entry.get("uri") if isinstance(entry, dict) else None
                if not isinstance(uri, str) or uri.startswith("data:"):
                    continue
                try:
                    files.append(gltf_resource(path, uri, f"{kind}[{index}]"))
                except MeshFormatError:
                    continue
    return files


def _confined(folder: Path, name: str) -> Path:
    """``folder / name`` for a file name that came from elsewhere (the client's input
    names on a worker, a worker's output names on the client), refused unless it is a
    plain relative path that stays inside ``folder``."""
    relative = PurePosixPath(name)
    if (
        not name
        or "\\" in name
        or "\0" in name
        or relative.is_absolute()
        or any(part in ("", ".", "..") for part in name.split("/"))
    ):
        raise IntrimorphError(f"refused the file name {_shown(name)}: it would leave {folder}")
    return folder.joinpath(*relative.parts)


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def job_key(job: Job, contents: dict[str, dict[str, bytes]]) -> str:
    """SHA-256 of the intrimorph version, the job's options and its inputs' content."""
    from ._version import __version__

    digest = hashlib.sha256()
    digest.update(json.dumps({"v": __version__, **job.options()}, sort_keys=True).encode())
    for role in sorted(contents):
        digest.update(role.encode())
        for name in sorted(contents[role]):
            digest.update(name.encode() + b"\0" + _digest(contents[role][name]).encode())
    return digest.hexdigest()


def read_inputs(job: Job) -> dict[str, dict[str, bytes]]:
    """Per role (a, b, correspondence): file name → bytes (a missing file is left out;
    the worker's reader names it)."""
    contents: dict[str, dict[str, bytes]] = {}
    for role, spec in job.input_specs().items():
        files = {}
        main = Path(spec.partition("#")[0])
        for path in _input_files(spec):
            try:
                if path.is_file():  # not a folder, and never a pipe (it would wait)
                    files[path.relative_to(main.parent).as_posix()] = path.read_bytes()
            except OSError:
                continue
        contents[role] = files
    return contents


def completed(folder: Path, key: str) -> dict[str, Any] | None:
    """The recorded job of ``folder`` when its key is ``key`` and every output file
    still has its recorded hash; None otherwise."""
    try:
        record = json.loads((folder / "job.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("key") != key:
        return None
    recorded = record.get("files")
    if not isinstance(recorded, dict) or not recorded:
        return None
    for name, digest in recorded.items():
        try:
            if _digest((folder / name).read_bytes()) != digest:
                return None
        except OSError:
            return None
    return record


# ---- the work, on a worker ------------------------------------------------------------


def run_job(
    job: Job,
    contents: dict[str, dict[str, bytes]] | None,
    staging_root: str | None,
) -> dict[str, Any]:
    """Runs one job (on a worker). ``contents``: the inputs' bytes, or None to read the
    job's paths. Writes the outputs into a fresh temporary folder; returns them as bytes,
    or with ``staging_root`` (a shared file system) leaves them in a folder under it and
    returns its path. Errors of the input (IntrimorphError) are the job's result; any
    other exception propagates, for the scheduler to retry."""
    check_job(job)  # what reaches a worker is checked there too: names become paths
    started = time.perf_counter()
    worker = _worker_address()
    with tempfile.TemporaryDirectory(prefix="intrimorph-job-") as scratch:
        try:
            specs = _materialised(job, contents, Path(scratch) / "inputs")
            result = _morph(job, specs, Path(scratch) / "outputs", staging_root)
        except IntrimorphError as error:
            return {
                "status": "failed",
                "error": str(error),
                "worker": worker,
                "seconds": time.perf_counter() - started,
            }
    result.update(worker=worker, seconds=time.perf_counter() - started)
    return result


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "local"


def _materialised(
    job: Job, contents: dict[str, dict[str, bytes]] | None, folder: Path
) -> dict[str, str]:
    """The job's input specs, pointing into ``folder`` where the bytes were written."""
    specs = job.input_specs()
    if contents is None:
        return specs
    for role, spec in specs.items():
        path, hash_, pose = spec.partition("#")
        place = folder / role
        place.mkdir(parents=True)
        for name, data in contents.get(role, {}).items():
            target = _confined(place, name)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        specs[role] = f"{place / Path(path).name}{hash_}{pose}"
    return specs


def _morph(
    job: Job, specs: dict[str, str], outputs: Path, staging_root: str | None
) -> dict[str, Any]:
    from .export import write_morph
    from .io import load_spec, weld_option_named
    from .morph import plan_morph
    from .pairing import prepare_pair
    from .spherical import correspond

    start = time.perf_counter()
    with weld_option_named('"weld": true'):
        a = load_spec(specs["a"], weld=job.weld, weld_tolerance=job.weld_tolerance)
        b = load_spec(specs["b"], weld=job.weld, weld_tolerance=job.weld_tolerance)
    # Different connectivity without a file: the correspondence is made here (deterministic).
    a, b, general = prepare_pair(
        a,
        b,
        specs.get("correspondence"),
        domain=job.domain,
        build=lambda a, b: correspond(a, b, snap=job.snap, domain=job.domain),
    )
    plan = plan_morph(
        a, b, job.method, correspondence=general, refine=job.refine,
        normals=job.normals, volume=job.volume,  # type: ignore[arg-type]
        sampling=job.sampling,  # type: ignore[arg-type]
    )  # fmt: skip
    planned = time.perf_counter()
    title = f"{job.method}: {Path(job.a).name} → {Path(job.b).name}"
    if staging_root is not None and not Path(staging_root).is_dir():
        # A recomputation the scheduler started after the batch ended (the result of a
        # killed worker, lost): the batch removed its staging folder, so nothing is
        # written, and no folder is made again.
        raise RuntimeError(f"{job.name}: the batch has ended; nothing written")
    target = (
        outputs if staging_root is None else Path(staging_root) / f"{job.name}-{uuid.uuid4().hex}"
    )
    document = write_morph(
        plan, target, job.frames, title=title, html=job.html,
        times=list(job.times) if job.times is not None else None,
        video=target / f"morph.{job.video}" if job.video else None,
        blend_name=Path(job.a.partition("#")[0]).stem if job.blend else None,
    )  # fmt: skip
    written = time.perf_counter()
    rows = document["frames"]
    files = sorted(p for p in target.rglob("*") if p.is_file())
    result: dict[str, Any] = {
        "status": "done",
        "frames": len(rows),
        "plan_s": planned - start,
        "evaluate_and_write_s": written - planned,
    }
    for key, reductions in SUMMARISED_METRICS.items():
        values = [r[key] for r in rows if r.get(key) is not None]
        for reduction in reductions:
            result[f"{key}_{reduction}"] = _REDUCTIONS[reduction](values) if values else None
    if staging_root is None:
        result["files"] = {str(p.relative_to(target)): p.read_bytes() for p in files}
    else:
        result["folder"] = str(target)
        result["hashes"] = {str(p.relative_to(target)): _digest(p.read_bytes()) for p in files}
    return result


# ---- the client -----------------------------------------------------------------------


@dataclass
class BatchSummary:
    """What a batch did: one row per job (``SUMMARY_COLUMNS``), in manifest order, and
    the wall time."""

    rows: list[dict[str, Any]]
    seconds: float
    output: Path

    def status_counts(self) -> dict[str, int]:
        counts: dict[str, int] = {}
        for row in self.rows:
            counts[row["status"]] = counts.get(row["status"], 0) + 1
        return counts


def batch(
    jobs: Iterable[Job],
    output: str | os.PathLike[str],
    *,
    client: Any = None,
    workers: int | None = None,
    retries: int = 2,
    shared_filesystem: bool | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    on_dashboard: Callable[[str], None] | None = None,
) -> BatchSummary:
    """Runs ``jobs`` on Dask and writes their folders and the summary under ``output``.

    ``client``: a ``distributed.Client`` to run on; by default a ``LocalCluster`` of
    ``workers`` processes (default: the cores, at most 8), one thread each, is started
    and closed. Jobs already complete under ``output`` are not run again (status
    ``cached``). ``retries``: extra attempts for a job that raised something other than
    an input error. ``shared_filesystem``: whether the workers see this machine's files
    (then they read inputs and write outputs by path, not bytes); by default true for
    the LocalCluster this function starts, false for a given ``client``.
    ``progress("jobs", done, total)`` after every job; ``on_dashboard``
    gets the Dask dashboard's address when there is one. Returns the summary, also
    written to ``output/batch.json`` and ``output/batch.csv``.
    """
    job_list = list(jobs)
    for job in job_list:
        check_job(job)
    names = [job.name for job in job_list]
    if len(set(names)) != len(names):
        duplicate = next(n for n in names if names.count(n) > 1)
        raise ManifestError(f"two jobs are named {duplicate!r}")
    if shared_filesystem is None:
        shared_filesystem = client is None
    root = Path(output)
    claim_batch_folder(root, job_inputs(job_list))
    staging = root / ".staging"
    shutil.rmtree(staging, ignore_errors=True)  # left by a worker that died last time
    started = time.perf_counter()
    rows: dict[str, dict[str, Any]] = {}
    pending: list[tuple[Job, str, dict[str, dict[str, bytes]]]] = []
    for job in job_list:
        contents = read_inputs(job)
        key = job_key(job, contents)
        record = completed(root / job.name, key)
        if record is not None:
            rows[job.name] = {**record.get("summary", {}), "status": "cached", "name": job.name}
            continue
        failure = _recorded_failure(root, job, key)
        if failure is not None:
            rows[job.name] = failure
            continue
        pending.append((job, key, contents))
    done = len(rows)
    if progress:
        progress("jobs", done, len(job_list))

    def summary() -> BatchSummary:
        ordered = [rows[n] for n in names if n in rows]
        return BatchSummary(ordered, time.perf_counter() - started, root)

    try:
        if pending:
            with _client(client, workers, on_dashboard) as dask_client:
                from distributed import as_completed

                if shared_filesystem:
                    staging.mkdir(exist_ok=True)
                futures = {}
                for job, key, contents in pending:
                    future = dask_client.submit(
                        run_job,
                        job,
                        None if shared_filesystem else contents,
                        str(staging) if shared_filesystem else None,
                        key=f"intrimorph-{job.name}-{key[:12]}-{uuid.uuid4().hex[:8]}",
                        retries=retries,
                        pure=False,
                        priority=_estimated_work(job, contents),
                    )
                    futures[future] = (job, key)
                for future in as_completed(futures):
                    job, key = futures[future]
                    rows[job.name] = _finish(job, key, future, root)
                    # Released at once: a result the scheduler loses later (a worker
                    # killed) is then not computed again behind the batch's back.
                    future.release()
                    done += 1
                    _write_summary(summary())
                    if progress:
                        progress("jobs", done, len(job_list))
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        _write_summary(summary())
    return summary()


def _estimated_work(job: Job, contents: dict[str, dict[str, bytes]]) -> int:
    """A job's size, for the largest-first order that keeps a batch's tail short: its
    input bytes times its frames (work is about linear in both)."""
    size = sum(len(data) for files in contents.values() for data in files.values())
    frames = len(job.times) if job.times is not None else job.frames
    return size * frames


@contextmanager
def _client(
    client: Any, workers: int | None, on_dashboard: Callable[[str], None] | None
) -> Iterator[Any]:
    if client is not None:
        _say_dashboard(client, on_dashboard)
        yield client
        return
    try:
        import bokeh  # noqa: F401  (the dashboard needs it)

        dashboard = True
    except ImportError:
        dashboard = False
    with local_client(workers, dashboard=dashboard) as local:
        if dashboard:
            _say_dashboard(local, on_dashboard)
        yield local


@contextmanager
def local_client(workers: int | None = None, *, dashboard: bool = False) -> Iterator[Any]:
    """A ``distributed.Client`` of a LocalCluster on this machine: ``workers`` processes
    (default: the cores, at most 8) of one thread each, with one engine thread each —
    the workers are the parallelism. Closed on exit."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as error:
        raise IntrimorphError(
            "batches run on Dask: pip install 'intrimorph[batch]' (dask[distributed])"
        ) from error
    import logging

    with (
        LocalCluster(
            n_workers=workers or min(8, os.cpu_count() or 1),
            threads_per_worker=1,
            processes=True,
            dashboard_address="127.0.0.1:0" if dashboard else None,
            silence_logs=logging.ERROR,
            env={"RAYON_NUM_THREADS": "1"},
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def _say_dashboard(client: Any, on_dashboard: Callable[[str], None] | None) -> None:
    link = getattr(client, "dashboard_link", None)
    if on_dashboard and link:
        on_dashboard(str(link))


def _finish(job: Job, key: str, future: Any, root: Path) -> dict[str, Any]:
    """The job's summary row; its folder written when it succeeded."""
    from .outputs import atomic_directory

    row: dict[str, Any] = {"name": job.name, "method": job.method}
    try:
        result = future.result()
    except Exception as error:  # the scheduler gave up: retries spent or workers lost
        return {**row, "status": "failed", "error": f"{type(error).__name__}: {error}"}
    row.update({k: v for k, v in result.items() if k in SUMMARY_COLUMNS})
    if result["status"] != "done":
        _record_failure(root, job, key, row)
        return row
    (root / FAILURES / f"{job.name}.json").unlink(missing_ok=True)
    folder = root / job.name
    if "files" in result:
        files: dict[str, bytes] = result["files"]
        with atomic_directory(folder) as temporary:
            for name, data in files.items():
                target = _confined(temporary, name)
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
            _write_record(temporary, job, key, {n: _digest(d) for n, d in files.items()}, row)
    else:
        produced = Path(result["folder"])
        if produced.parent != root / ".staging":
            misplaced = "the worker's outputs are not in the batch's staging folder"
            return {**row, "status": "failed", "error": misplaced}
        _write_record(produced, job, key, result["hashes"], row)
        with atomic_directory(folder) as temporary:
            temporary.rmdir()
            os.replace(produced, temporary)
    return row


#: Under the output folder: one file per job whose input was refused, with its key, so
#: that a rerun with the same inputs reports the failure again without running it.
FAILURES = ".failed"


def _record_failure(root: Path, job: Job, key: str, row: dict[str, Any]) -> None:
    from .outputs import atomic_file

    (root / FAILURES).mkdir(exist_ok=True)
    with atomic_file(root / FAILURES / f"{job.name}.json") as temporary:
        temporary.write_text(json.dumps({"key": key, "summary": row}) + "\n", encoding="utf-8")


def _recorded_failure(root: Path, job: Job, key: str) -> dict[str, Any] | None:
    try:
        record = json.loads((root / FAILURES / f"{job.name}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("key") != key:
        return None
    return {**record.get("summary", {}), "name": job.name, "status": "failed", "cached": True}


def _write_record(
    folder: Path, job: Job, key: str, hashes: dict[str, str], row: dict[str, Any]
) -> None:
    record = {
        "format": "intrimorph-batch-job",
        "version": 1,
        "key": key,
        "job": asdict(job),
        "files": hashes,
        "summary": row,
    }
    (folder / "job.json").write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")


def _write_summary(summary: BatchSummary) -> None:
    from .computed import jsonable
    from .outputs import atomic_file

    document = {
        "format": "intrimorph-batch",
        "version": 1,
        "seconds": summary.seconds,
        "counts": summary.status_counts(),
        "jobs": summary.rows,
    }
    with atomic_file(summary.output / "batch.json") as temporary:
        temporary.write_text(json.dumps(jsonable(document), indent=2) + "\n", encoding="utf-8")
    with atomic_file(summary.output / "batch.csv") as temporary:
        with temporary.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=SUMMARY_COLUMNS, extrasaction="ignore")
            writer.writeheader()
            for row in summary.rows:
                writer.writerow({k: _cell(row.get(k)) for k in SUMMARY_COLUMNS})


def _cell(value: Any) -> Any:
    if isinstance(value, float):
        return f"{value:.6g}"
    return "" if value is None else value


def run_serially(jobs: Sequence[Job], output: str | os.PathLike[str]) -> BatchSummary:
    """The same jobs one after another in this process, without Dask (the reference a
    batch is compared with: same outputs, bit for bit)."""

    class Done:
        def __init__(self, value: dict[str, Any]) -> None:
            self.value = value

        def result(self) -> dict[str, Any]:
            return self.value

    root = Path(output)
    root.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    rows = []
    for job in jobs:
        contents = read_inputs(job)
        rows.append(_finish(job, job_key(job, contents), Done(run_job(job, contents, None)), root))
    result = BatchSummary(rows, time.perf_counter() - started, root)
    _write_summary(result)
    return result


def job_inputs(jobs: Iterable[Job]) -> list[str]:
    """Every file the jobs read."""
    return [spec for job in jobs for spec in job.input_specs().values()]


def claim_batch_folder(folder: Path, inputs: list[str]) -> None:
    """A batch adds its jobs to its own folder (a rerun resumes): a new or empty folder
    is made its own (the marker), one with the marker or a batch's summary is resumed,
    anything else is refused; nothing may lie on an input."""
    from .errors import OutputExistsError
    from .outputs import (
        MARKER,
        check_output_folder,
        input_paths,
        marker_text,
        written_by_intrimorph,
    )

    check_output_folder(folder, input_paths(inputs), overwrite=True)
    ours = (folder / "batch.json").is_file() or not folder.is_dir() or written_by_intrimorph(folder)
    if not ours:
        raise OutputExistsError(
            f"{folder}: the folder exists and intrimorph did not write it; a batch writes into "
            "a new or empty folder, or resumes in its own"
        )
    if not (folder / MARKER).exists():
        folder.mkdir(parents=True, exist_ok=True)
        (folder / MARKER).write_text(marker_text("batch"), encoding="utf-8")
