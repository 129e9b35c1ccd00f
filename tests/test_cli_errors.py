"""Every bad input makes the CLI exit 2 with one clear line, no traceback, and leaves no
partial output."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import CUBE_FACES, CUBE_POSITIONS, TETRAHEDRON_FACES, TETRAHEDRON_POSITIONS, write_obj


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "intrimorph.cli", *args], capture_output=True, text=True, timeout=120
    )


def torus(n: int = 6, m: int = 4) -> tuple[np.ndarray, list[list[int]]]:
    points = []
    for i in range(n):
        u = 2 * np.pi * i / n
        for j in range(m):
            w = 2 * np.pi * j / m
            points.append([(3 + np.cos(w)) * np.cos(u), (3 + np.cos(w)) * np.sin(u), np.sin(w)])
    faces = [
        [i * m + j, ((i + 1) % n) * m + j, ((i + 1) % n) * m + (j + 1) % m, i * m + (j + 1) % m]
        for i in range(n)
        for j in range(m)
    ]
    return np.array(points), faces


def bad_meshes(tmp: Path) -> dict[str, tuple[Path, str]]:
    """name → (file, a fragment the message must contain)."""
    cases: dict[str, tuple[Path, str]] = {}
    empty = tmp / "empty.obj"
    empty.write_text("")
    cases["empty file"] = (empty, "empty")
    off = tmp / "truncated.off"
    off.write_text("OFF\n8 6 12\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n")
    cases["truncated file"] = (off, "truncated")
    nan = CUBE_POSITIONS.copy()
    nan[3, 1] = np.nan
    cases["NaN coordinate"] = (write_obj(tmp / "nan.obj", nan, CUBE_FACES), "vertex v3")
    inf = CUBE_POSITIONS.copy()
    inf[2, 0] = np.inf
    cases["inf coordinate"] = (write_obj(tmp / "inf.obj", inf, CUBE_FACES), "non-finite")
    out_of_range = [list(f) for f in CUBE_FACES]
    out_of_range[4][2] = 11
    cases["index out of range"] = (
        write_obj(tmp / "range.obj", CUBE_POSITIONS, out_of_range),
        # The OBJ reader names the line and the file's 1-based index; the validation of
        # arrays the face and the 0-based vertex.
        "past the last vertex|face f4 refers to vertex index 11",
    )
    small = [*CUBE_FACES, [0, 1]]
    cases["face with 2 vertices"] = (
        write_obj(tmp / "small.obj", CUBE_POSITIONS, small),
        "has 2 vertices",
    )
    repeated = [list(f) for f in CUBE_FACES]
    repeated[1] = [4, 5, 6, 5]
    cases["repeated vertex"] = (
        write_obj(tmp / "repeat.obj", CUBE_POSITIONS, repeated),
        "visits vertex v5 twice",
    )
    fin_points = np.vstack([TETRAHEDRON_POSITIONS, [[3.0, 0.0, 0.0]]])
    fin = [*TETRAHEDRON_FACES, [0, 1, 4]]
    cases["edge with 3 faces"] = (
        write_obj(tmp / "fin.obj", fin_points, fin),
        "edge v0\u2013v1 has 3 faces: not a manifold",
    )
    cases["open surface"] = (
        write_obj(tmp / "open.obj", CUBE_POSITIONS, CUBE_FACES[:5]),
        "surface is open",
    )
    two = np.vstack([TETRAHEDRON_POSITIONS, TETRAHEDRON_POSITIONS + [5.0, 0.0, 0.0]])
    two_faces = TETRAHEDRON_FACES + [[i + 4 for i in f] for f in TETRAHEDRON_FACES]
    cases["two components"] = (write_obj(tmp / "two.obj", two, two_faces), "2 separate components")
    cases["torus"] = (write_obj(tmp / "torus.obj", *torus()), "genus 1")
    flipped = [list(f) for f in CUBE_FACES]
    flipped[3] = flipped[3][::-1]
    cases["inconsistent orientation"] = (
        write_obj(tmp / "orient.obj", CUBE_POSITIONS, flipped),
        "not consistently oriented",
    )
    squashed = np.array(
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [0.5, 0, 1]], dtype=float
    )
    prism = [[0, 2, 1], [3, 4, 5], [0, 1, 4, 3], [1, 2, 5, 4], [2, 0, 3, 5]]
    cases["zero-area face"] = (write_obj(tmp / "zero.obj", squashed, prism), "zero area")
    return cases


CASES = [
    "empty file",
    "truncated file",
    "NaN coordinate",
    "inf coordinate",
    "index out of range",
    "face with 2 vertices",
    "repeated vertex",
    "edge with 3 faces",
    "open surface",
    "two components",
    "torus",
    "inconsistent orientation",
    "zero-area face",
]


@pytest.mark.parametrize("case", CASES)
def test_validate_and_morph_reject_bad_input(case: str, tmp_path: Path) -> None:
    path, fragment = bad_meshes(tmp_path)[case]
    result = run("validate", str(path))
    assert result.returncode == 2, result
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    assert any(part in lines[0] for part in fragment.split("|")), lines[0]
    assert lines[0].count(str(path)) == 1, lines[0]

    good = write_obj(tmp_path / "good.obj", CUBE_POSITIONS, CUBE_FACES)
    out = tmp_path / "out"
    result = run("morph", str(good), str(path), "-o", str(out))
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists(), "no partial output"
    assert not list(tmp_path.glob(".out-*")), "no staging folder left behind"


def test_validate_reports_every_file_and_exit_zero_when_all_are_valid(tmp_path: Path) -> None:
    good = write_obj(tmp_path / "good.obj", CUBE_POSITIONS, CUBE_FACES)
    result = run("validate", str(good), str(good))
    assert result.returncode == 0 and result.stdout.count(": valid (") == 2
    bad = bad_meshes(tmp_path)
    result = run("validate", str(good), str(bad["torus"][0]), str(bad["open surface"][0]))
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 2


def test_morph_of_meshes_with_different_connectivity_builds_their_correspondence(
    tmp_path: Path,
) -> None:
    cube = write_obj(tmp_path / "cube.obj", CUBE_POSITIONS, CUBE_FACES)
    tet = write_obj(tmp_path / "tet.obj", TETRAHEDRON_POSITIONS, TETRAHEDRON_FACES)
    result = run("morph", str(cube), str(tet), "-o", str(tmp_path / "out"), "--frames", "3")
    assert result.returncode == 0, result.stderr
    assert "different connectivity" in result.stderr
    assert (tmp_path / "out" / "frame_0002.obj").exists()
    # Bad features: exit 2, one line naming the rule, nothing written.
    for features, message in (
        (["--feature", "0:0", "--feature", "1:0"], "both use vertex 0 of B"),
        (["--feature", "9:0"], "A has no vertex v9"),
        (["--feature", "0-1"], "expected I:J"),
    ):
        out = tmp_path / "bad"
        result = run("morph", str(cube), str(tet), "-o", str(out), *features)
        assert result.returncode == 2, (features, result.stderr)
        assert message in result.stderr and "Traceback" not in result.stderr
        assert not out.exists()
    features_file = tmp_path / "features.json"
    features_file.write_text("{not json")
    result = run("correspond", str(cube), str(tet), "-o", str(tmp_path / "c.json"),
                 "--features", str(features_file))  # fmt: skip
    assert result.returncode == 2 and "features.json" in result.stderr
    assert not (tmp_path / "c.json").exists()


def test_missing_file_and_unknown_format(tmp_path: Path) -> None:
    result = run("info", str(tmp_path / "nothing.obj"))
    assert result.returncode == 2 and "no such file" in result.stderr
    other = tmp_path / "mesh.xyz"
    other.write_text("1 2 3\n")
    result = run("info", str(other))
    assert result.returncode == 2 and "unknown file type" in result.stderr


def test_failed_morph_keeps_an_existing_output_folder(tmp_path: Path) -> None:
    good = write_obj(tmp_path / "good.obj", CUBE_POSITIONS, CUBE_FACES)
    out = tmp_path / "out"
    assert run("morph", str(good), str(good), "-o", str(out), "--frames", "3").returncode == 0
    before = sorted(p.name for p in out.iterdir())
    bad = bad_meshes(tmp_path)["torus"][0]
    assert run("morph", str(good), str(bad), "-o", str(out)).returncode == 2
    assert sorted(p.name for p in out.iterdir()) == before


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        ("[[0, 99]]", "no vertex v99"),
        ("[[0, 1180591620717411303424]]", "no vertex v1180591620717411303424"),
        ("[[-1, 0]]", "item 0"),
        ("[[0, NaN]]", "not JSON"),
        ("[[0, Infinity]]", "not JSON"),
        ("[[0, 1e400]]", "the number '1e400' is too large"),
        ("[[0, 1.5]]", "item 0"),
        ("[[true, 0]]", "item 0"),
        ('{"0": 1}', "expected a JSON list"),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        ("[[0, 1]", "not JSON"),
    ],
)
def test_bad_feature_files_are_refused_by_their_option(
    tmp_path: Path, content: str, fragment: str
) -> None:
    """Feature pairs are checked before the engine sees them: a 32-bit conversion there
    would overflow on 2^70, and JSON's NaN or deep nesting escaped as tracebacks."""
    from conftest import OCTAHEDRON_FACES, OCTAHEDRON_POSITIONS

    a = write_obj(tmp_path / "cube.obj", CUBE_POSITIONS, CUBE_FACES)
    b = write_obj(tmp_path / "octahedron.obj", OCTAHEDRON_POSITIONS, OCTAHEDRON_FACES)
    features = tmp_path / "features.json"
    features.write_text(content)
    out = tmp_path / "corr.json"
    result = run("correspond", str(a), str(b), "--features", str(features), "-o", str(out))
    assert result.returncode == 2, result.stderr
    assert fragment in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not out.exists()


@pytest.mark.parametrize("text", ["0", "0:1:2", "a:b", "-1:0", "0:99"])
def test_bad_feature_options_are_refused(tmp_path: Path, text: str) -> None:
    from conftest import OCTAHEDRON_FACES, OCTAHEDRON_POSITIONS

    a = write_obj(tmp_path / "cube.obj", CUBE_POSITIONS, CUBE_FACES)
    b = write_obj(tmp_path / "octahedron.obj", OCTAHEDRON_POSITIONS, OCTAHEDRON_FACES)
    out = tmp_path / "corr.json"
    result = run("correspond", str(a), str(b), f"--feature={text}", "-o", str(out))
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "feature" in result.stderr
    assert not out.exists()
