"""The project's PEP 517 build backend: maturin, after bundling the HTML viewer.

The viewer (``viewer/``: three.js and the page's code) is bundled by esbuild into
``python/intrimorph/_viewer/viewer.js``, which the wheel embeds. The bundle holds
third-party code, so it is built, never committed. Here that happens before maturin
builds, whenever the bundle is missing or older than the viewer's sources: with npm on
the PATH, ``npm ci`` (the locked ``package-lock.json``) and ``npm run build``; without
it, the build goes on without the viewer and says so, and ``intrimorph view`` later says
how to build it. A failing npm fails the build.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import maturin
from maturin import (  # noqa: F401  (the hooks maturin answers unchanged)
    get_requires_for_build_editable,
    get_requires_for_build_sdist,
    get_requires_for_build_wheel,
    prepare_metadata_for_build_editable,
    prepare_metadata_for_build_wheel,
)

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ROOT / "viewer"
BUNDLE = ROOT / "python" / "intrimorph" / "_viewer" / "viewer.js"


def _newest_source() -> float:
    files = [SOURCES / "package.json", SOURCES / "package-lock.json"]
    files += list((SOURCES / "src").rglob("*"))
    return max(f.stat().st_mtime for f in files if f.is_file())


def bundle_viewer() -> None:
    if not SOURCES.is_dir():
        return  # an sdist made after bundling carries the bundle itself
    if BUNDLE.is_file() and BUNDLE.stat().st_mtime >= _newest_source():
        return
    npm = shutil.which("npm")
    if npm is None:
        print(
            "intrimorph: npm not found, building without the HTML viewer "
            "(install Node.js and rebuild to get `intrimorph view`)",
            file=sys.stderr,
        )
        return
    quiet = ["--no-audit", "--no-fund", "--loglevel=error"]
    if not (SOURCES / "node_modules" / "three").is_dir():
        subprocess.run([npm, "ci", *quiet], cwd=SOURCES, check=True)
    subprocess.run([npm, "run", "build", "--silent"], cwd=SOURCES, check=True)


def build_wheel(
    wheel_directory: str,
    config_settings: dict[str, Any] | None = None,
    metadata_directory: str | None = None,
) -> str:
    bundle_viewer()
    return maturin.build_wheel(wheel_directory, config_settings, metadata_directory)


def build_editable(
    wheel_directory: str,
    config_settings: dict[str, Any] | None = None,
    metadata_directory: str | None = None,
) -> str:
    bundle_viewer()
    return maturin.build_editable(wheel_directory, config_settings, metadata_directory)


def build_sdist(sdist_directory: str, config_settings: dict[str, Any] | None = None) -> str:
    bundle_viewer()
    return maturin.build_sdist(sdist_directory, config_settings)
