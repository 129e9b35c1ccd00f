"""JSON read strictly, for every JSON file a user hands intrimorph (batch manifests,
correspondence files, feature files): only what RFC 8259 allows.

Python's reader takes ``NaN`` and ``Infinity``, turns ``1e400`` into infinity, and fails on
deep nesting or on a whole number of thousands of digits with errors of its own; here each
is refused with a :class:`StrictJsonError` whose message is one line, to which the caller
adds the file (and line) and turns into its own error class. Whole numbers below that limit
are kept exact: each caller checks their range (a vertex index, a frame count).
"""

from __future__ import annotations

import json
import sys
from typing import Any


class StrictJsonError(ValueError):
    """A text refused as JSON; the message (one line) says why."""


def decoded(data: bytes) -> str:
    """``data`` as UTF-8 text."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise StrictJsonError(f"not UTF-8 text (byte {error.start})") from None


def parse(text: str | bytes) -> Any:
    """The value of the JSON ``text`` (bytes are decoded as UTF-8)."""
    if isinstance(text, bytes):
        text = decoded(text)
    try:
        return json.loads(text, parse_constant=_refuse_constant, parse_float=_float)
    except StrictJsonError:
        raise
    except RecursionError:
        raise StrictJsonError("the JSON is nested too deeply") from None
    except json.JSONDecodeError as error:
        # A manifest's line names its line itself.
        line = f"line {error.lineno}, " if "\n" in text else ""
        raise StrictJsonError(f"not JSON: {error.msg} ({line}column {error.colno})") from None
    except ValueError:
        # Python's limit on the digits of a whole number it converts (thousands; whole
        # numbers are not hooked: that would slow the reading of large files twofold).
        raise StrictJsonError("a whole number has too many digits") from None


def _refuse_constant(name: str) -> None:
    raise StrictJsonError(f"not JSON: {name} is not a number JSON allows")


def _float(text: str) -> float:
    value = float(text)
    if abs(value) > sys.float_info.max:
        shown = text if len(text) <= 40 else text[:40] + "…"
        raise StrictJsonError(f"the number {shown!r} is too large for a float")
    return value
