"""Hostile input is normal input: truncations and byte flips of valid OBJ, OFF, PLY (ASCII
and binary), STL (ASCII and binary), GLB and glTF files either read as a valid mesh or
raise an IntrimorphError subclass — never another exception, a hang or a library's exit —
and the CLI answers them with exit 0 or 2 and one line, writing nothing.

Seeded (hypothesis with ``derandomize=True``) and bounded, so the file runs in well under a
minute on two cores."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_io import cube_gltf, ply_cube, polygon_mesh

import intrimorph as im
from intrimorph.errors import IntrimorphError

from conftest import CUBE_FACES, CUBE_POSITIONS

FUZZ = settings(
    derandomize=True,
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def seed_files(folder: Path) -> dict[str, Path]:
    """One valid file of every kind read, made here."""
    import trimesh

    files: dict[str, Path] = {}
    for suffix in (".obj", ".off"):
        files[suffix] = folder / f"prism{suffix}"
        im.save(polygon_mesh(), files[suffix])
    files["binary.ply"] = folder / "binary.ply"
    im.save(polygon_mesh(), files["binary.ply"])
    files["ascii.ply"] = ply_cube(folder / "ascii.ply", text=True)
    files["big-endian.ply"] = ply_cube(folder / "big-endian.ply", text=False, byte_order=">")
    box = trimesh.Trimesh(
        CUBE_POSITIONS, [t for a, b, c, d in CUBE_FACES for t in ([a, b, c], [a, c, d])]
    )
    files["binary.stl"] = folder / "binary.stl"
    box.export(files["binary.stl"], file_type="stl")
    files["ascii.stl"] = folder / "ascii.stl"
    box.export(files["ascii.stl"], file_type="stl_ascii")
    files[".glb"] = cube_gltf(folder, buffer="glb", name="cube.glb")
    files[".gltf"] = cube_gltf(folder, buffer="data", name="cube.gltf")
    return files


@pytest.fixture(scope="module")
def seeds() -> Iterator[dict[str, bytes]]:
    with tempfile.TemporaryDirectory() as folder:
        files = seed_files(Path(folder))
        for path in files.values():
            im.load(path)  # every seed is valid
        yield {kind: path.read_bytes() for kind, path in files.items()}


KINDS = [
    ".obj",
    ".off",
    "binary.ply",
    "ascii.ply",
    "big-endian.ply",
    "binary.stl",
    "ascii.stl",
    ".glb",
    ".gltf",
]


def suffix_of(kind: str) -> str:
    return "." + kind.rsplit(".", 1)[1]


def loads_or_refuses(data: bytes, suffix: str) -> None:
    """The property: a valid Mesh, or an IntrimorphError whose message is one line naming
    the file. Anything else (another exception, SystemExit) fails the test."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"fuzzed{suffix}"
        path.write_bytes(data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                mesh = im.load(path)
            except IntrimorphError as error:
                message = str(error)
                assert "\n" not in message and len(message) < 600, message
                assert str(path) in message, message
                return
        assert mesh.vertex_count >= 4 and np.isfinite(mesh.positions).all()


@pytest.mark.parametrize("kind", KINDS)
def test_truncation_at_many_offsets(kind: str, seeds: dict[str, bytes]) -> None:
    data = seeds[kind]
    step = max(1, len(data) // 80)
    for cut in [*range(0, len(data), step), len(data) - 1]:
        loads_or_refuses(data[:cut], suffix_of(kind))


@pytest.mark.parametrize("kind", KINDS)
@FUZZ
@given(data=st.data())
def test_random_byte_flips_and_truncations(
    kind: str, seeds: dict[str, bytes], data: st.DataObject
) -> None:
    original = bytearray(seeds[kind])
    flips = data.draw(
        st.lists(
            st.tuples(st.integers(0, len(original) - 1), st.integers(0, 255)),
            min_size=1,
            max_size=6,
        ),
        label="flips",
    )
    for position, value in flips:
        original[position] = value
    cut = data.draw(st.integers(len(original) // 2, len(original)), label="cut")
    loads_or_refuses(bytes(original[:cut]), suffix_of(kind))


def token_text(tokens: list[str], size: int) -> st.SearchStrategy[str]:
    return st.lists(st.sampled_from(tokens), max_size=size).map("".join)


@FUZZ
@given(text=token_text([*"vf0123456789-/ .\n#e+x", "vt", "vn", "nan", "1e999"], 200))
def test_random_obj_text(text: str) -> None:
    lines = [f"v {x} {y} {z}" for x, y, z in CUBE_POSITIONS.tolist()]
    loads_or_refuses(("\n".join(lines) + "\n" + text).encode(), ".obj")


@FUZZ
@given(text=token_text([*"0123456789- .\n#", "OFF", "1e999", "\n3 ", "\n8 6 12\n"], 120))
def test_random_off_text(text: str) -> None:
    loads_or_refuses(text.encode(), ".off")


def cli_validate(path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", "validate", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=path.parent,
    )


def test_cli_answers_damaged_files_with_one_line_and_writes_nothing(
    seeds: dict[str, bytes], tmp_path: Path
) -> None:
    """A sample through the command line: exit 0 or 2, no traceback, one line for a
    refusal, no file created or changed (the folder holds only the input)."""
    rng = np.random.default_rng(21)
    samples: list[tuple[str, bytes]] = []
    ascii_ply = seeds["ascii.ply"]
    samples.append(("ascii.ply", ascii_ply[: ascii_ply.index(b"element face")]))  # header cut
    for kind in ("binary.ply", ".glb", ".obj", ".gltf", "binary.stl"):
        damaged = bytearray(seeds[kind])
        for position in rng.integers(0, len(damaged), size=3):
            damaged[position] = int(rng.integers(0, 256))
        samples.append((kind, bytes(damaged[: int(len(damaged) * 0.9)])))
    for index, (kind, data) in enumerate(samples):
        folder = tmp_path / f"sample{index}"
        folder.mkdir()
        path = folder / f"damaged{suffix_of(kind)}"
        path.write_bytes(data)
        result = cli_validate(path)
        assert result.returncode in (0, 2), (kind, result.stderr)
        assert "Traceback" not in result.stderr, (kind, result.stderr)
        if result.returncode == 2:
            lines = [line for line in result.stderr.splitlines() if line.strip()]
            assert len(lines) == 1 and str(path) in lines[0], (kind, result.stderr)
        assert [p.name for p in folder.iterdir()] == [path.name], "nothing written"
        assert path.read_bytes() == data
