"""What every benchmark script shares: where the public test data is, the ``--json``
option with its default under ``benchmarks/results/``, and writing the results."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("INTRIMORPH_TEST_DATA", REPO.parent / "shared" / "data"))
RESULTS = Path(__file__).resolve().parent / "results"


def json_option(parser: argparse.ArgumentParser, name: str) -> None:
    """``--json PATH``, by default ``benchmarks/results/<name>.json``."""
    parser.add_argument("--json", type=Path, default=RESULTS / f"{name}.json")


def write_results(path: Path, document: Any) -> None:
    """Writes ``document`` as indented JSON to ``path`` and says so."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(document, indent=2) + "\n")
    print(f"wrote {path}")
