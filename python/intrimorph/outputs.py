"""Where intrimorph writes, and how: nothing a user had is ever lost.

The rule, for every command and for the API's writers:

* An output path that is, contains or lies inside an input is refused (exit 2, one line).
  Inputs are every file the user named — A, B, a correspondence or features file, a
  manifest and the files its jobs name — and the buffer and image files a ``.gltf`` names;
  paths are compared resolved (symlinks followed) and as files (hard links count).
* An existing output folder is replaced only if intrimorph wrote it: every folder it
  writes holds a small marker file, ``.intrimorph`` (JSON naming the command and the
  version); it is replaced as a whole, files put into it since included. An empty
  folder is used as well. Any other folder is refused, and the message says that
  ``--overwrite`` replaces it (with everything in it). The current folder, or a
  folder holding it, is never an output folder. ``batch`` adds jobs to its own folder
  (resuming); it refuses a non-empty folder that it did not write.
* A single-file output (``view``'s page, ``match``'s and ``correspond``'s file,
  ``--video``) never overwrites an input and is never a folder; overwriting another
  existing file is what was asked for.
* Everything is written under a temporary name next to the destination, in the nearest
  folder that exists, and renamed into place at the end; folders along the output path
  that do not exist yet are made only then. A failed or interrupted run (Ctrl-C, SIGTERM,
  SIGHUP) removes what it wrote and leaves the destination as it was. The temporary
  folders are named ``.NAME.intrimorph-staging-TOKEN`` and hold an owner marker (host,
  process id, token); one left behind by a killed process (SIGKILL) is removed by the
  next run that writes in the same folder, once its owner process is gone.
"""

from __future__ import annotations

import functools
import json
import os
import re
import shutil
import signal
import socket
import uuid
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import DiskSpaceError, OutputError, OutputExistsError, OutputIsInputError

#: The marker file in every output folder intrimorph writes.
MARKER = ".intrimorph"
#: Inside a staging folder: who owns it.
OWNER = "owner.json"
_STAGING_NAME = re.compile(r"^\..*\.intrimorph-staging-(?P<token>[0-9a-f]{32})$")
_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


def input_paths(specs: Iterable[str | os.PathLike[str] | None]) -> list[Path]:
    """The files that ``specs`` (as given on the command line: ``FILE`` or ``FILE#K``; None
    skipped) read: each file and, for a ``.gltf``, the files its buffers and images
    name."""
    paths: list[Path] = []
    for spec in specs:
        if spec is None or str(spec) == "search":
            continue
        text = str(spec)
        path = Path(text)
        if not path.exists() and "#" in text:
            path = Path(text.rpartition("#")[0])
        paths.append(path)
        if path.suffix.lower() == ".gltf":
            paths += _gltf_references(path)
    return paths


def _gltf_references(path: Path) -> list[Path]:
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []  # the reader says what is wrong with it
    found = []
    for kind in ("buffers", "images"):
        items = document.get(kind, []) if isinstance(document, dict) else []
        for item in items if isinstance(items, list) else []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and uri and not uri.startswith("data:"):
                found.append(path.parent / uri)
    return found


def _same_file(one: Path, other: Path) -> bool:
    try:
        return os.path.samefile(one, other)
    except OSError:
        return False


def refuse_input_overlap(output: str | os.PathLike[str], inputs: Iterable[Path]) -> None:
    """:class:`OutputIsInputError` when ``output`` is, contains or lies inside one of
    ``inputs``."""
    target = Path(output).resolve()
    for source in inputs:
        real = Path(source).resolve()
        if real == target or _same_file(real, target):
            raise OutputIsInputError(f"{output}: the output is the input {source}; name another")
        if real.is_relative_to(target):
            raise OutputIsInputError(
                f"{output}: the output would hold the input {source}; name another"
            )
        if target.is_relative_to(real):
            raise OutputIsInputError(
                f"{output}: the output lies inside the input {source}; name another"
            )


def written_by_intrimorph(folder: Path) -> bool:
    """Whether ``folder`` holds intrimorph's marker (or is empty): it may be replaced."""
    try:
        return (folder / MARKER).is_file() or not any(folder.iterdir())
    except OSError:
        return False


def check_output_folder(
    path: str | os.PathLike[str],
    inputs: Iterable[Path] = (),
    *,
    overwrite: bool = False,
    overwrite_named: str = "overwrite=True",
) -> None:
    """Refuses, before any work, an output folder that must not be written (the rule in
    this module's documentation); the message names the way to overwrite as
    ``overwrite_named`` (the command line's ``--overwrite``)."""
    folder = Path(path)
    target = folder.resolve()
    here = Path.cwd().resolve()
    if here.is_relative_to(target):
        where = "the current folder" if here == target else "a folder holding the current folder"
        raise OutputExistsError(
            f"{path}: the output folder is replaced as a whole and this is {where}: name a "
            "new folder"
        )
    refuse_input_overlap(folder, inputs)
    if target.exists() or target.is_symlink():
        if not target.is_dir():
            raise OutputExistsError(f"{path}: exists and is not a folder; name a folder")
        if not overwrite and not written_by_intrimorph(target):
            raise OutputExistsError(
                f"{path}: the folder exists and intrimorph did not write it; "
                f"{overwrite_named} replaces it with everything in it"
            )
    _writable_anchor(target, path)


def check_output_file(path: str | os.PathLike[str], inputs: Iterable[Path] = ()) -> None:
    """Refuses, before any work, a single-file output that is an input or a folder."""
    target = Path(path).resolve()
    refuse_input_overlap(path, inputs)
    if target.is_dir():
        raise OutputExistsError(f"{path}: is a folder; name a file")
    _writable_anchor(target, path)


def _writable_anchor(target: Path, shown: str | os.PathLike[str]) -> Path:
    """The nearest existing folder above ``target`` (where the temporary output goes),
    refused when it cannot be written or something on the way is a file."""
    anchor = target.parent
    while not anchor.exists():
        anchor = anchor.parent
    if not anchor.is_dir():
        raise OutputExistsError(f"{shown}: {anchor} is a file, not a folder")
    if not os.access(anchor, os.W_OK | os.X_OK):
        raise OutputError(f"{shown}: cannot write in {anchor} (permission denied)")
    return anchor


def check_free_space(path: str | os.PathLike[str], size: int, what: str) -> None:
    """:class:`DiskSpaceError` when ``size`` bytes (``what`` would write them, e.g.
    "--frames 100000") do not fit in the free space where ``path`` goes."""
    anchor = _writable_anchor(Path(path).resolve(), path)
    free = shutil.disk_usage(anchor).free
    if size > free:
        raise DiskSpaceError(
            f"{what} would write about {_bytes(size)}; {_bytes(free)} free in {anchor}"
        )


def _bytes(count: float) -> str:
    for unit in ("bytes", "kB", "MB", "GB", "TB"):
        if count < 1000 or unit == "TB":
            return f"{count:.0f} {unit}" if unit == "bytes" else f"{count:.3g} {unit}"
        count /= 1000
    raise AssertionError("unreachable")


# ---- staging ---------------------------------------------------------------------------


def _owner_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_abandoned_staging(folder: Path) -> list[Path]:
    """Removes the staging folders in ``folder`` whose owner (a process of this host named
    in their marker) is gone: left by a killed run. Returns what it removed."""
    removed: list[Path] = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = _STAGING_NAME.match(entry.name)
        if match is None or entry.is_symlink() or not entry.is_dir():
            continue
        try:
            owner = json.loads((entry / OWNER).read_text(encoding="utf-8"))
            token, host, pid = owner["token"], owner["host"], int(owner["pid"])
        except (OSError, ValueError, KeyError, TypeError):
            continue  # not ours, or not ours to judge
        if token != match["token"] or host != socket.gethostname() or _owner_alive(pid):
            continue
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    return removed


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Ctrl-C, SIGTERM and SIGHUP wait until the block is done (a rename pair that must
    not be cut in half)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextmanager
def _staging(target: Path, shown: str | os.PathLike[str]) -> Iterator[Path]:
    """A staging folder for ``target`` in the nearest existing folder above it, with its
    owner marker; removed at the end whatever happens."""
    anchor = _writable_anchor(target, shown)
    remove_abandoned_staging(anchor)
    token = uuid.uuid4().hex
    staging = anchor / f".{target.name}.intrimorph-staging-{token}"
    staging.mkdir()
    try:
        owner = {"token": token, "host": socket.gethostname(), "pid": os.getpid()}
        (staging / OWNER).write_text(json.dumps(owner) + "\n", encoding="utf-8")
        yield staging
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _default_mode(path: Path) -> None:
    """mkstemp and mkdtemp make private files (0600) and folders (0700); an output gets
    the mode any new file or folder would (the umask's)."""
    os.chmod(path, (0o777 if path.is_dir() else 0o666) & ~_umask())


@functools.cache
def _umask() -> int:
    # Reading the umask means setting it: done once, not around every output.
    mask = os.umask(0)
    os.umask(mask)
    return mask


def marker_text(command: str) -> str:
    from ._version import __version__

    document = {"format": "intrimorph-output", "version": 1, "command": command}
    return json.dumps({**document, "intrimorph": __version__}) + "\n"


@contextmanager
def atomic_directory(
    path: str | os.PathLike[str],
    *,
    command: str = "intrimorph",
    overwrite: bool = False,
    overwrite_named: str = "overwrite=True",
    inputs: Iterable[Path] = (),
) -> Iterator[Path]:
    """Yields an empty folder to write into; on success it becomes ``path`` (with the
    marker ``.intrimorph`` naming ``command``, unless the folder has one already), and an
    existing folder there is removed only after the new one is complete. Refused first
    by :func:`check_output_folder`; on failure nothing is left and ``path`` is as it
    was."""
    inputs = list(inputs)
    check_output_folder(path, inputs, overwrite=overwrite, overwrite_named=overwrite_named)
    target = Path(path).resolve()
    with _staging(target, path) as staging:
        output = staging / "output"
        output.mkdir()
        _default_mode(output)
        yield output
        if not (output / MARKER).exists():
            (output / MARKER).write_text(marker_text(command), encoding="utf-8")
        # The destination may have changed while the outputs were computed.
        check_output_folder(path, inputs, overwrite=overwrite, overwrite_named=overwrite_named)
        with signals_deferred():
            target.parent.mkdir(parents=True, exist_ok=True)
            if target.exists() or target.is_symlink():
                os.replace(target, staging / "previous")
                try:
                    os.replace(output, target)
                except OSError:
                    os.replace(staging / "previous", target)
                    raise
            else:
                os.replace(output, target)


@contextmanager
def atomic_file(path: str | os.PathLike[str], *, inputs: Iterable[Path] = ()) -> Iterator[Path]:
    """Yields a temporary path to write one file to; on success it is renamed to
    ``path``. Refused first by :func:`check_output_file`; on failure nothing is left."""
    inputs = list(inputs)
    check_output_file(path, inputs)
    target = Path(path).resolve()
    with _staging(target, path) as staging:
        temporary = staging / target.name
        temporary.touch()
        _default_mode(temporary)
        yield temporary
        check_output_file(path, inputs)
        with signals_deferred():
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(temporary, target)
