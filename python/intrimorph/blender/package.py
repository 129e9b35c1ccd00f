"""Builds the Blender extension: ``python -m intrimorph.blender.package -o DIR [--wheel W]``.

The zip (``intrimorph-VERSION.zip``, installed with Blender's Install from Disk) holds
``blender_manifest.toml``, an ``__init__.py`` that registers the add-on of
:mod:`intrimorph.blender`, and under ``wheels/`` the intrimorph wheel — given, or built
from the source checkout this module runs from. ``import intrimorph`` and the add-on need
nothing else that Blender does not ship (numpy is Blender's own), so no other wheel is
bundled. Where Blender's Python module ``bpy`` is installed, the zip is then checked by
Blender's own extension tool (``validate``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Sequence
from pathlib import Path

from .._version import __version__
from ..errors import IntrimorphError
from ..outputs import atomic_file

#: The extension's id: its module name under Blender's ``bl_ext`` and in its zip's name.
EXTENSION_ID = "intrimorph"
#: The first Blender whose Python API the add-on uses throughout (layered actions' F-curve
#: creation); the tests run Blender 5.0.
BLENDER_VERSION_MIN = "4.4.0"

#: Blender's platform names for a wheel's operating system and machine.
_SYSTEMS = {"linux": "linux", "manylinux": "linux", "musllinux": "linux", "win": "windows"}
_MACHINES = {"x86_64": "x64", "amd64": "x64", "aarch64": "arm64", "arm64": "arm64"}

ENTRY_MODULE = '''"""Intrinsic Morph: the add-on lives in the bundled intrimorph wheel."""

from intrimorph.blender import register, unregister

__all__ = ["register", "unregister"]
'''


class PackagingError(IntrimorphError):
    """The extension cannot be built: no usable wheel, or a wheel build or Blender's check
    failed (the message says which and why)."""


def blender_platforms(wheel: Path) -> list[str]:
    """Blender's platform names (``linux-x64``, ``macos-arm64``, …) a wheel runs on, from
    its file name's platform tags; empty for a pure-Python wheel (``any``)."""
    from packaging.utils import InvalidWheelFilename, parse_wheel_filename

    try:
        _, _, _, tags = parse_wheel_filename(wheel.name)
    except InvalidWheelFilename as error:
        raise PackagingError(f"{wheel}: not a wheel file name ({error})") from None
    platforms: list[str] = []
    for tag in tags:
        if tag.platform == "any":
            return []
        system, _, rest = tag.platform.partition("_")
        if system.startswith("macosx"):
            names = ["x64", "arm64"] if rest.endswith("universal2") else [rest.rpartition("_")[2]]
            found = [f"macos-{_MACHINES.get(name, name)}" for name in names]
        else:
            machine = next((m for m in _MACHINES if rest.endswith(m)), rest)
            family = next((s for s in _SYSTEMS if system.rstrip("0123456789") == s), system)
            found = [f"{_SYSTEMS.get(family, family)}-{_MACHINES.get(machine, machine)}"]
        platforms += [name for name in found if name not in platforms]
    return platforms


def _toml_string(text: str) -> str:
    # A JSON string of printable ASCII is a TOML basic string.
    return json.dumps(text, ensure_ascii=True)


def manifest_text(wheels: Sequence[Path], platforms: Sequence[str]) -> str:
    """``blender_manifest.toml`` (schema 1.0.0) for the bundled ``wheels``."""
    lines = [
        'schema_version = "1.0.0"',
        f"id = {_toml_string(EXTENSION_ID)}",
        f"version = {_toml_string(__version__)}",
        'name = "Intrinsic Morph"',
        'tagline = "Morph meshes by their intrinsic shape, not vertex by vertex"',
        'maintainer = "intrimorph developers"',
        'type = "add-on"',
        f"blender_version_min = {_toml_string(BLENDER_VERSION_MIN)}",
        'license = ["SPDX:MIT"]',
        'tags = ["Animation", "Mesh"]',
        f"platforms = [{', '.join(_toml_string(name) for name in platforms)}]",
        f"wheels = [{', '.join(_toml_string(f'./wheels/{w.name}') for w in wheels)}]",
    ]
    return "\n".join(lines) + "\n"


def source_root() -> Path | None:
    """The checkout this package runs from (an editable install), or None."""
    root = Path(__file__).resolve().parents[3]
    return root if (root / "pyproject.toml").is_file() and (root / "crates").is_dir() else None


def build_wheel(directory: Path) -> Path:
    """Builds the intrimorph wheel from the source checkout into ``directory``."""
    root = source_root()
    if root is None:
        raise PackagingError(
            "no intrimorph wheel given (--wheel) and this installation is not a source "
            "checkout to build one from"
        )
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation"]
    completed = subprocess.run(
        [*command, "-q", "-w", str(directory), str(root)], capture_output=True, text=True
    )
    wheels = sorted(directory.glob("intrimorph-*.whl"))
    if completed.returncode != 0 or not wheels:
        tail = (completed.stderr or completed.stdout).strip().splitlines()[-5:]
        raise PackagingError(f"building the intrimorph wheel in {root} failed: {' / '.join(tail)}")
    return wheels[-1]


def blender_extension_tool() -> Path | None:
    """Blender's extension command (``blender --command extension``) as a script of the
    ``bpy`` module, when it is installed: it runs on any Python."""
    import importlib.util

    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        return None
    found = sorted(Path(spec.origin).parent.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    return found[-1] if found else None


def validate_with_blender(archive: Path, tool: Path) -> str:
    """Checks the extension zip with Blender's own tool; its report, or PackagingError."""
    completed = subprocess.run(
        [sys.executable, str(tool), "validate", str(archive)], capture_output=True, text=True
    )
    report = (completed.stdout + completed.stderr).strip()
    if completed.returncode != 0 or "error" in report.lower():
        raise PackagingError(f"{archive}: Blender's extension check failed: {report}")
    return report


def build_extension(output: Path, wheel: Path | None = None) -> Path:
    """Writes ``output/intrimorph-VERSION.zip`` with ``wheel`` (built when None) and returns
    its path. Written atomically."""
    with tempfile.TemporaryDirectory(prefix="intrimorph-extension-") as scratch:
        if wheel is None:
            wheel = build_wheel(Path(scratch))
        if not wheel.is_file():
            raise PackagingError(f"{wheel}: no such wheel")
        if not wheel.name.startswith(f"{EXTENSION_ID}-"):
            raise PackagingError(f"{wheel}: not an intrimorph wheel")
        platforms = blender_platforms(wheel)
        archive = output / f"{EXTENSION_ID}-{__version__}.zip"
        with atomic_file(archive) as temporary:
            with zipfile.ZipFile(temporary, "w", compression=zipfile.ZIP_DEFLATED) as bundle:
                bundle.writestr("blender_manifest.toml", manifest_text([wheel], platforms))
                bundle.writestr("__init__.py", ENTRY_MODULE)
                bundle.write(wheel, f"wheels/{wheel.name}")
    return archive


def main(arguments: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m intrimorph.blender.package",
        description="Build the Intrinsic Morph Blender extension (Install from Disk).",
    )
    parser.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    parser.add_argument(
        "--wheel", metavar="FILE", help="the intrimorph wheel to bundle (default: build it)"
    )
    parser.add_argument(
        "--no-validate",
        action="store_true",
        help="skip Blender's own check of the zip (done when the bpy module is installed)",
    )
    args = parser.parse_args(arguments)
    try:
        archive = build_extension(Path(args.output), Path(args.wheel) if args.wheel else None)
        tool = None if args.no_validate else blender_extension_tool()
        if tool is not None:
            validate_with_blender(archive, tool)
    except (IntrimorphError, OSError) as error:
        detail = error.strerror if isinstance(error, OSError) and error.strerror else error
        where = f"{error.filename}: " if isinstance(error, OSError) and error.filename else ""
        print(f"intrimorph: error: {where}{detail}", file=sys.stderr)
        return 2
    checked = "checked by Blender's extension tool" if tool else "unchecked: no bpy here"
    print(f"wrote {archive} ({checked}); install it with Blender's Install from Disk")
    return 0


if __name__ == "__main__":
    sys.exit(main())
