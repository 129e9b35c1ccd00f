"""What the readers share: the raw mesh they return and the pieces of their one-line
messages."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import MeshFormatError
from ..mesh import FloatArray, IndexArray

RawMesh = tuple[FloatArray, IndexArray, IndexArray]


def read_text(path: Path) -> str:
    try:
        return path.read_bytes().decode("utf-8", errors="replace")
    except OSError as error:
        raise MeshFormatError(f"{path}: cannot read the file: {error.strerror}") from None


def reason_of(error: BaseException) -> str:
    """An exception's message on one line, for a library's error that is not ours."""
    reason = " ".join(str(error).split()) or type(error).__name__
    return reason if len(reason) <= 200 else reason[:200] + "…"


def quoted(text: str) -> str:
    """A piece of a file quoted in a message, shortened: a message stays one short line."""
    return repr(text if len(text) <= 60 else text[:60] + "…")


def shown(value: Any) -> str:
    """A value of a parsed file shown in a message, shortened likewise."""
    text = repr(value)
    return text if len(text) <= 60 else text[:60] + "…"
