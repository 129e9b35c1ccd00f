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


def high_water_bytes() -> int:
    """This process's peak resident memory. VmHWM belongs to the process image;
    ru_maxrss would carry the parent's peak across exec on Linux."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def child_environment(threads: int = 1) -> dict[str, str]:
    """The environment of a measured child process (``python -c CODE``): ``threads``
    engine threads (one by default), and this folder importable, for ``from common
    import high_water_bytes``."""
    here = str(Path(__file__).resolve().parent)
    path = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, "RAYON_NUM_THREADS": str(threads), "PYTHONPATH": path}
