"""Readers and writers: round trips keep polygons and exact coordinates; common variants
of public files read; every reader's bad input gives a MeshFormatError naming the file."""

from __future__ import annotations

import base64
import json
import os
import re
import struct
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import intrimorph as im
from intrimorph.errors import MeshFormatError, NonManifoldVertexError, OpenSurfaceError

from conftest import CUBE_FACES, CUBE_POSITIONS, data_file, random_star_mesh, write_obj


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    """``intrimorph ARGS`` in a new process."""
    command = [sys.executable, "-m", "intrimorph.cli", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=120)


def polygon_mesh() -> im.Mesh:
    """A cube with one face split into a triangle and a pentagon-like polygon mix:
    an L-prism has hexagon caps and quad sides, with irrational coordinates."""
    corners = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]
    points = np.array([[x / 3, y / 7, z * np.pi] for z in (0.0, 1.0) for x, y in corners])
    faces = [list(range(5, -1, -1)), list(range(6, 12))]
    faces += [[i, (i + 1) % 6, (i + 1) % 6 + 6, i + 6] for i in range(6)]
    return im.Mesh.from_faces(points, faces)


@pytest.mark.parametrize("suffix", [".obj", ".off", ".ply"])
def test_round_trip_keeps_polygons_and_exact_coordinates(
    suffix: str, tmp_path: Path, rng: np.random.Generator
) -> None:
    for mesh in (polygon_mesh(), im.Mesh.from_faces(*random_star_mesh(rng))):
        path = tmp_path / f"mesh{suffix}"
        im.save(mesh, path)
        back = im.load(path)
        assert back.faces == mesh.faces
        assert np.array_equal(back.positions, mesh.positions), "round-trip precision"


def test_ascii_ply_reads(tmp_path: Path) -> None:
    path = tmp_path / "cube.ply"
    header = [
        "ply",
        "format ascii 1.0",
        "element vertex 8",
        "property float x",
        "property float y",
        "property float z",
        "element face 6",
        "property list uchar int vertex_indices",
        "end_header",
    ]
    body = [" ".join(map(str, p)) for p in CUBE_POSITIONS.tolist()]
    body += [f"4 {' '.join(map(str, f))}" for f in CUBE_FACES]
    path.write_text("\n".join(header + body) + "\n")
    mesh = im.load(path)
    assert mesh.faces == CUBE_FACES and mesh.volume == pytest.approx(1.0)


def test_truncated_binary_ply_is_a_format_error(tmp_path: Path) -> None:
    path = tmp_path / "cube.ply"
    im.save(im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES), path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 30])
    with pytest.raises(MeshFormatError, match=str(path)):
        im.load(path)


def test_stl_corners_are_joined(tmp_path: Path) -> None:
    import trimesh

    box = trimesh.creation.box()
    path = tmp_path / "box.stl"
    box.export(path)
    mesh = im.load(path)
    assert (mesh.vertex_count, mesh.face_count) == (8, 12)
    assert mesh.volume == pytest.approx(1.0)


def test_off_variants(tmp_path: Path) -> None:
    vertices = "\n".join(" ".join(map(str, p)) for p in CUBE_POSITIONS.tolist())
    faces = "\n".join(f"4 {' '.join(map(str, f))}" for f in CUBE_FACES)
    variants = {
        "plain": f"OFF\n8 6 12\n{vertices}\n{faces}\n",
        "comments": f"# a cube\nOFF # keyword\n# counts next\n8 6 12\n{vertices}\n"
        f"# faces\n{faces}\n",
        "no keyword": f"8 6 12\n{vertices}\n{faces}\n",
        "counts on keyword line": f"OFF 8 6 12\n{vertices}\n{faces}\n",
        "face colours and trailing data": "OFF\n8 6 12\n"
        + vertices
        + "\n"
        + "\n".join(f"4 {' '.join(map(str, f))} 255 0 0" for f in CUBE_FACES)
        + "\n1 2 3\nextra section\n",
        "COFF vertex colours": "COFF\n8 6 12\n"
        + "\n".join(" ".join(map(str, p)) + " 1 1 1 1" for p in CUBE_POSITIONS.tolist())
        + f"\n{faces}\n",
    }
    for name, text in variants.items():
        path = tmp_path / f"{name.replace(' ', '_')}.off"
        path.write_text(text)
        mesh = im.load(path)
        assert mesh.faces == CUBE_FACES, name


@pytest.mark.parametrize(
    "text,fragment",
    [
        ("OFF\n", "no counts"),
        ("OFF\nx y z\n", "expected 'vertex_count face_count edge_count'"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1\n3 0 1 2\n", "fewer than 3 coordinates"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", "announces 4 vertices but lists 3"),
        ("OFF\n3 1 0\n0 0 0\n1 0 a\n0 1 0\n3 0 1 2\n", "not numeric"),
        ("# only a comment\n", "no data"),
    ],
)
def test_bad_off_files(text: str, fragment: str, tmp_path: Path) -> None:
    path = tmp_path / "bad.off"
    path.write_text(text)
    with pytest.raises(MeshFormatError, match=fragment):
        im.load(path)


def test_bad_obj_is_a_format_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0\nf 1 2 3\n")
    with pytest.raises(MeshFormatError, match="bad.obj"):
        im.load(path)
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(MeshFormatError, match="no faces"):
        im.load(path)


def seam_split_cube_faces() -> tuple[np.ndarray, list[list[int]]]:
    """The cube with its top face on its own copies of the top vertices."""
    points = np.vstack([CUBE_POSITIONS, CUBE_POSITIONS[4:]])
    faces = [list(f) for f in CUBE_FACES]
    faces[1] = [8, 9, 10, 11]
    return points, faces


def seam_split_cube(tmp_path: Path) -> Path:
    return write_obj(tmp_path / "seams.obj", *seam_split_cube_faces())


def test_open_seam_split_file_suggests_weld_and_weld_fixes_it(tmp_path: Path) -> None:
    path = seam_split_cube(tmp_path)
    with pytest.raises(OpenSurfaceError, match=r"weld coincident vertices \(weld=True\)$"):
        im.load(path)
    mesh = im.load(path, weld=True)
    assert mesh.vertex_count == 8 and mesh.volume == pytest.approx(1.0)


@pytest.mark.parametrize("kind", ["obj", "gltf"])
def test_the_hint_to_weld_names_the_option_of_the_caller(kind: str, tmp_path: Path) -> None:
    """Python callers are told ``weld=True``, command-line users ``--weld``; nothing else
    of the message changes."""
    path = seam_split_cube(tmp_path) if kind == "obj" else cube_gltf(tmp_path, seams=True)
    with pytest.raises(OpenSurfaceError) as caught:
        im.load(path)
    message = str(caught.value)
    assert message.endswith("(weld=True)") and "--weld" not in message, message
    assert caught.value.rule == "open_boundary"
    result = cli("info", str(path))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip().endswith("(--weld)") and "weld=True" not in result.stderr
    assert message.replace("(weld=True)", "(--weld)") in result.stderr
    welded = cli("info", str(path), "--weld")
    assert welded.returncode == 0, welded.stderr


def test_weld_that_pinches_a_vertex_says_so(tmp_path: Path) -> None:
    """Two tetrahedra touching at one point: welding joins them at a pinched vertex."""
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    faces = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    other = -tet
    points = np.vstack([tet, other])
    all_faces = faces + [[i + 4 for i in f] for f in faces]
    path = write_obj(tmp_path / "touching.obj", points, all_faces)
    with pytest.raises(im.InvalidMeshError, match="2 separate components"):
        im.load(path)
    with pytest.raises(NonManifoldVertexError, match="welding merged"):
        im.load(path, weld=True)


def test_weld_tolerance(tmp_path: Path) -> None:
    points = np.vstack([CUBE_POSITIONS, CUBE_POSITIONS[4:] + 1e-7])
    faces = [list(f) for f in CUBE_FACES]
    faces[1] = [8, 9, 10, 11]
    path = write_obj(tmp_path / "near.obj", points, faces)
    with pytest.raises(OpenSurfaceError):
        im.load(path, weld=True)
    assert im.load(path, weld=True, weld_tolerance=1e-5).vertex_count == 8


def test_gltf_morph_targets_read_as_poses() -> None:
    path = data_file("gltf-morph", "AnimatedMorphCube", "AnimatedMorphCube.gltf")
    with pytest.raises(OpenSurfaceError, match=re.escape("(weld=True)")):
        im.load(path)
    poses = im.load_poses(path, weld=True)
    assert len(poses) == 3
    assert all(p.vertex_count == 8 and p.face_count == 12 for p in poses)
    assert all(poses[0].same_connectivity(p) for p in poses)
    assert not np.allclose(poses[0].positions, poses[1].positions)
    assert poses[0].volume > 0


def test_glb_written_by_intrimorph_reads_back(tmp_path: Path) -> None:
    mesh = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    frames = np.stack([CUBE_POSITIONS, CUBE_POSITIONS * 2])
    im.write_glb(tmp_path / "m.glb", mesh, frames)
    poses = im.load_poses(tmp_path / "m.glb")
    assert len(poses) == 3  # base + one target per frame
    np.testing.assert_allclose(poses[2].positions, CUBE_POSITIONS * 2, rtol=1e-6)


def test_unwritable_format(tmp_path: Path) -> None:
    with pytest.raises(MeshFormatError, match="cannot write"):
        im.save(im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES), tmp_path / "x.stl")


@pytest.mark.parametrize(
    "name", ["spot_triangulated.obj", "spot_quadrangulated.obj", "spot_control_mesh.obj"]
)
def test_public_spot_meshes_read(name: str) -> None:
    mesh = im.load(data_file("spot", name))
    assert mesh.genus == 0 and mesh.volume > 0


# ---- hostile and unusual input: every reader refuses with one line naming the rule -----


def refused(path: Path, fragment: str) -> MeshFormatError:
    """The MeshFormatError that loading ``path`` raises: one line, naming the file and
    containing ``fragment``."""
    with pytest.raises(MeshFormatError) as caught:
        im.load(path)
    message = str(caught.value)
    assert message.startswith(str(path)), message
    assert fragment in message, message
    assert "\n" not in message and len(message) < 400, message
    return caught.value


def triangles_of(quads: list[list[int]]) -> list[list[int]]:
    return [t for a, b, c, d in quads for t in ([a, b, c], [a, c, d])]


def cube_triangles() -> list[list[int]]:
    return triangles_of(CUBE_FACES)


# PLY


def ply_cube(
    path: Path,
    *,
    text: bool,
    byte_order: str = "<",
    list_name: str = "vertex_indices",
    count_type: str = "u1",
    index_type: str = "i4",
    faces: list[list[int]] | None = None,
    extras: bool = False,
) -> Path:
    """The cube (or ``faces`` on its corners) written by plyfile, optionally with extra
    vertex properties, an extra element and comments."""
    import plyfile

    faces = CUBE_FACES if faces is None else faces
    vertex_type = [("x", "f4"), ("y", "f4"), ("z", "f4")]
    if extras:
        vertex_type += [("nx", "f4"), ("red", "u1")]
    vertices = np.zeros(len(CUBE_POSITIONS), dtype=vertex_type)
    for axis, column in zip("xyz", CUBE_POSITIONS.T, strict=True):
        vertices[axis] = column
    rings = np.empty(len(faces), dtype=[(list_name, object)] + ([("flag", "u1")] if extras else []))
    rings[list_name] = np.fromiter((np.array(f) for f in faces), dtype=object, count=len(faces))
    elements = [
        plyfile.PlyElement.describe(vertices, "vertex", comments=["vertex comment"]),
        plyfile.PlyElement.describe(
            rings, "face", len_types={list_name: count_type}, val_types={list_name: index_type}
        ),
    ]
    if extras:
        material = np.zeros(2, dtype=[("shine", "f8")])
        elements.append(plyfile.PlyElement.describe(material, "material"))
    document = plyfile.PlyData(
        elements, text=text, byte_order=byte_order, comments=["made by a test", "second"]
    )
    document.write(str(path))
    return path


@pytest.mark.parametrize("encoding", ["ascii", "<", ">"])
@pytest.mark.parametrize(
    ("list_name", "count_type", "index_type"),
    [
        ("vertex_indices", "u1", "i4"),
        ("vertex_index", "u1", "i4"),
        ("vertex_indices", "u1", "u4"),
        ("vertex_indices", "i4", "i4"),
        ("vertex_index", "u2", "u2"),
    ],
)
@pytest.mark.parametrize("shape", ["quads", "triangles", "mixed"])
def test_ply_encodings_list_types_and_extras_read(
    encoding: str, list_name: str, count_type: str, index_type: str, shape: str, tmp_path: Path
) -> None:
    faces = {
        "quads": CUBE_FACES,
        "triangles": cube_triangles(),
        "mixed": CUBE_FACES[:3] + cube_triangles()[6:],
    }[shape]
    path = ply_cube(
        tmp_path / "cube.ply",
        text=encoding == "ascii",
        byte_order="<" if encoding == "ascii" else encoding,
        list_name=list_name,
        count_type=count_type,
        index_type=index_type,
        faces=faces,
        extras=shape == "mixed",
    )
    mesh = im.load(path)
    assert mesh.faces == faces
    np.testing.assert_array_equal(mesh.positions, CUBE_POSITIONS)


def test_ply_common_ascii_header_of_goast_files_reads(tmp_path: Path) -> None:
    """``property list uchar int vertex_index`` with ASCII data (GOAST/QuocMesh):
    meshio could not read it."""
    header = [
        "ply",
        "format ascii 1.0",
        "comment generated by QuocMesh",
        "element vertex 8",
        "property double x",
        "property double y",
        "property double z",
        "element face 6",
        "property list uchar int vertex_index",
        "end_header",
    ]
    body = [" ".join(map(str, p)) for p in CUBE_POSITIONS.tolist()]
    body += [f"4 {' '.join(map(str, f))}" for f in CUBE_FACES]
    path = tmp_path / "goast.ply"
    path.write_text("\n".join(header + body) + "\n")
    assert im.load(path).faces == CUBE_FACES


@pytest.mark.parametrize("encoding", ["ascii", "<", ">"])
def test_ply_truncated_at_every_header_line_and_in_the_body_is_a_format_error(
    encoding: str, tmp_path: Path
) -> None:
    whole = ply_cube(
        tmp_path / "whole.ply",
        text=encoding == "ascii",
        byte_order="<" if encoding == "ascii" else encoding,
    ).read_bytes()
    header_end = whole.index(b"end_header\n") + len(b"end_header\n")
    cuts = [k + 1 for k, byte in enumerate(whole[:header_end]) if byte == ord("\n")]
    cuts += [k for k in range(1, header_end) if whole[k - 1] != ord("\n")][::7]
    cuts += list(range(header_end, len(whole) - 1, 5))
    path = tmp_path / "cut.ply"
    for cut in sorted(set(cuts)):
        path.write_bytes(whole[:cut])
        try:
            im.load(path)
        except MeshFormatError as error:
            assert str(error).startswith(str(path)) and "\n" not in str(error), (cut, error)
        except im.InvalidMeshError as error:
            # An ASCII body cut at a line end may leave a complete shorter file only if
            # the counts allow; any other outcome is a failure.
            raise AssertionError(f"cut at {cut}: {error}") from None
        else:
            raise AssertionError(f"cut at {cut} of {len(whole)} bytes read as a mesh")


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\n"
         "end_header\n3 0 1 2\n", "no 'vertex' element"),
        ("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
         "end_header\n0 0\n", "no property 'z'"),
        ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
         "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n", "no 'face' element"),
        ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
         "property float z\nelement face 1\nproperty list uchar float vertex_indices\n"
         "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "does not hold integers"),
        ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
         "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
         "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n", "cannot read the PLY file"),
        ("ply\nformat ascii 1.0\nelement vertex 99999999999999\nproperty float x\n"
         "property float y\nproperty float z\nend_header\n0 0 0\n", "cannot read the PLY file"),
        ("ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
         "property float y\nproperty float z\nend_header\n", "cannot read the PLY file"),
        ("ply\nformat sideways 1.0\nend_header\n", "cannot read the PLY file"),
        ("not a ply\n", "cannot read the PLY file"),
    ],
)  # fmt: skip
def test_bad_ply_files(text: str, fragment: str, tmp_path: Path) -> None:
    path = tmp_path / "bad.ply"
    path.write_text(text)
    refused(path, fragment)


def test_ply_written_by_intrimorph_is_common_and_reproducible(tmp_path: Path) -> None:
    mesh = polygon_mesh()
    first, second = tmp_path / "a.ply", tmp_path / "b.ply"
    im.save(mesh, first)
    im.save(mesh, second)
    assert first.read_bytes() == second.read_bytes(), "no time stamp in the header"
    header = first.read_bytes().split(b"end_header")[0].decode()
    assert "format binary_little_endian 1.0" in header
    assert "property list uchar int vertex_indices" in header


# OBJ


def test_obj_relative_indices_read_as_the_absolute_ones(tmp_path: Path) -> None:
    absolute = write_obj(tmp_path / "absolute.obj", CUBE_POSITIONS, CUBE_FACES)
    count = len(CUBE_POSITIONS)
    lines = [f"v {x} {y} {z}" for x, y, z in CUBE_POSITIONS.tolist()]
    lines += ["vt 0 0", "vn 0 0 1"]
    lines += ["f " + " ".join(f"{i - count}/-1/-1" for i in face) for face in CUBE_FACES]
    relative = tmp_path / "relative.obj"
    relative.write_text("\n".join(lines) + "\n")
    assert im.load(relative).faces == im.load(absolute).faces
    # Interleaved: each face right after its vertices would need forward references,
    # so here the last face counts back over the whole list and the others are absolute.
    mixed = tmp_path / "mixed.obj"
    text = absolute.read_text().splitlines()
    text[-1] = "f " + " ".join(str(i - count) for i in CUBE_FACES[-1])
    mixed.write_text("\n".join(text) + "\n")
    assert im.load(mixed).faces == CUBE_FACES


@pytest.mark.parametrize(
    ("face", "fragment"),
    [
        ("f 9999999999999999999 1 2", "bad.obj:9: face index '9999999999999999999' is past"),
        ("f 1 2 9", "bad.obj:9: face index '9' is past the last vertex (the file has 8"),
        ("f 0 1 2", "bad.obj:9: face index 0: OBJ indices count from 1"),
        ("f -9 1 2", "bad.obj:9: face index '-9' reaches before the first vertex"),
        ("f -99999999999999999999 1 2", "reaches before the first vertex"),
        ("f 1 x 2", "bad.obj:9: face entry 'x' does not start with a whole number"),
        ("f 1/2/3 /2 3", "face entry '/2' does not start"),
        ("v 1 2", "bad.obj:9: a vertex needs x, y and z"),
        ("v np.float64(1) 0 0", "bad.obj:9: vertex coordinate 'np.float64(1)' is not a number"),
        ("v 1 0 0,5", "bad.obj:9: vertex coordinate '0,5' is not a number"),
    ],
)  # fmt: skip
def test_bad_obj_indices_name_the_line_and_the_rule(
    face: str, fragment: str, tmp_path: Path
) -> None:
    lines = [f"v {x} {y} {z}" for x, y, z in CUBE_POSITIONS.tolist()] + [face]
    path = tmp_path / "bad.obj"
    path.write_text("\n".join(lines) + "\n")
    refused(path, fragment)


# OFF


@pytest.mark.parametrize(
    ("faces", "fragment"),
    [
        ("3 0 1 9223372036854775808", "face 0 lists vertex '9223372036854775808', but the"),
        ("3 0 1 -1", "face 0 lists vertex '-1'"),
        ("3 0 1 3", "face 0 lists vertex '3'"),
        ("2 0 1", "face 0 announces 2 vertices; a face has 3 or more"),
        ("-1 0 1 2", "face 0 announces -1 vertices"),
        ("99999999999999999999 0 1 2", "face 0 announces 99999999999999999999 vertices but"),
    ],
)  # fmt: skip
def test_bad_off_indices_and_sizes(faces: str, fragment: str, tmp_path: Path) -> None:
    path = tmp_path / "bad.off"
    path.write_text(f"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n{faces}\n")
    refused(path, fragment)


@pytest.mark.parametrize(
    ("counts", "fragment"),
    [
        ("-3 1 0", "negative counts"),
        ("9223372036854775808 1 0", "the file is truncated"),
        ("3 99999999999999999999999 0", "the file is truncated"),
        ("3", "expected 'vertex_count face_count edge_count'"),
    ],
)
def test_bad_off_counts(counts: str, fragment: str, tmp_path: Path) -> None:
    path = tmp_path / "bad.off"
    path.write_text(f"OFF\n{counts}\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    refused(path, fragment)


# Not a file


def test_a_directory_or_a_pipe_given_as_a_mesh_says_what_it_is(tmp_path: Path) -> None:
    folder = tmp_path / "meshes.obj"
    folder.mkdir()
    refused(folder, "is a directory")
    refused(tmp_path, "is a directory")
    refused(tmp_path / "nowhere.obj", "no such file")
    pipe = tmp_path / "pipe.obj"
    os.mkfifo(pipe)
    refused(pipe, "not a regular file")  # opening it would wait for a writer forever
    with pytest.raises(MeshFormatError, match="is a directory"):
        im.load_poses(tmp_path / "meshes.obj")
    gltf_folder = tmp_path / "scene.gltf"
    gltf_folder.mkdir()
    with pytest.raises(MeshFormatError, match="is a directory"):
        im.load_poses(gltf_folder)


def test_cli_says_a_directory_is_a_directory_on_one_line(tmp_path: Path) -> None:
    result = cli("validate", str(tmp_path))
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "is a directory" in result.stderr


# glTF


def cube_gltf(
    folder: Path,
    change: Callable[[dict[str, Any]], None] | None = None,
    *,
    buffer: str = "data",
    name: str = "cube.gltf",
    seams: bool = False,
) -> Path:
    """The triangulated cube as glTF: positions (float32 VEC3) then indices (uint16), in
    one buffer that is a data URI (``buffer="data"``), a file ``cube.bin`` beside it
    (``"file"``), or a GLB's binary chunk (``"glb"``); ``change`` edits the document.
    ``seams``: the top face on its own copies of the top vertices, as glTF files split at
    seams have it."""
    points, faces = seam_split_cube_faces() if seams else (CUBE_POSITIONS, CUBE_FACES)
    positions = points.astype("<f4").tobytes()
    indices = np.array(triangles_of(faces), dtype="<u2").tobytes()
    blob = positions + indices
    document: dict[str, Any] = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(points), "type": "VEC3"},
            {"bufferView": 1, "componentType": 5123, "count": 36, "type": "SCALAR"},
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(positions)},
            {"buffer": 0, "byteOffset": len(positions), "byteLength": len(indices)},
        ],
        "buffers": [{"byteLength": len(blob)}],
    }
    if buffer == "data":
        document["buffers"][0]["uri"] = (
            "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        )
    elif buffer == "file":
        document["buffers"][0]["uri"] = "cube.bin"
        (folder / "cube.bin").write_bytes(blob)
    if change is not None:
        change(document)
    path = folder / name
    if buffer != "glb":
        path.write_text(json.dumps(document))
        return path
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    chunks = struct.pack("<I4s", len(text), b"JSON") + text
    chunks += struct.pack("<I4s", len(blob), b"BIN\0") + blob
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks)
    return path


@pytest.mark.parametrize("buffer", ["data", "file", "glb"])
def test_gltf_cube_reads_from_each_kind_of_buffer(buffer: str, tmp_path: Path) -> None:
    path = cube_gltf(tmp_path, buffer=buffer, name="cube.glb" if buffer == "glb" else "cube.gltf")
    mesh = im.load(path)
    assert mesh.face_count == 12 and mesh.volume == pytest.approx(1.0)


def test_gltf_buffer_name_is_percent_decoded(tmp_path: Path) -> None:
    def rename(document: dict[str, Any]) -> None:
        (tmp_path / "cube.bin").rename(tmp_path / "my cube.bin")
        document["buffers"][0]["uri"] = "my%20cube.bin"

    assert im.load(cube_gltf(tmp_path, rename, buffer="file")).face_count == 12


def uri_of(element: str, uri: str) -> Callable[[dict[str, Any]], None]:
    def change(document: dict[str, Any]) -> None:
        if element == "images":
            document["images"] = [{"uri": uri}]
        else:
            document["buffers"][0]["uri"] = uri

    return change


@pytest.mark.parametrize(
    ("element", "uri", "fragment"),
    [
        ("buffers", "/etc/passwd", "buffers[0].uri '/etc/passwd' is not a relative file name"),
        ("buffers", "../outside.bin", "buffers[0].uri '../outside.bin' contains '..'"),
        ("buffers", "sub/../../outside.bin", "contains '..'"),
        ("buffers", "%2e%2e/outside.bin", "contains '..'"),
        ("buffers", "..\\outside.bin", "contains '..'"),
        ("buffers", "file:///etc/passwd", "is a URL or a drive path"),
        ("buffers", "https://example.org/cube.bin", "is a URL or a drive path"),
        ("buffers", "C:/Windows/win.ini", "is a URL or a drive path"),
        ("buffers", "%2Fetc%2Fpasswd", "is not a relative file name"),
        ("images", "../texture.png", "images[0].uri '../texture.png' contains '..'"),
        ("images", "/etc/hostname", "images[0].uri '/etc/hostname' is not a relative"),
        ("buffers", "data:application/octet-stream;base64,@@@@", "base64 is malformed"),
        ("buffers", "data:application/octet-stream;base64,AAA", "base64 is malformed"),
        ("buffers", "data:application/octet-stream;base64", "data URI without ','"),
    ],
)
def test_gltf_uris_that_leave_the_folder_or_are_malformed_are_refused(
    element: str, uri: str, fragment: str, tmp_path: Path
) -> None:
    folder = tmp_path / "model"
    folder.mkdir()
    cube_gltf(tmp_path / "model", buffer="file")
    (tmp_path / "outside.bin").write_bytes((folder / "cube.bin").read_bytes())
    path = cube_gltf(folder, uri_of(element, uri), buffer="file")
    refused(path, fragment)


def test_gltf_buffer_through_a_symbolic_link_out_of_the_folder_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "model"
    folder.mkdir()
    path = cube_gltf(folder, buffer="file")
    (folder / "cube.bin").rename(tmp_path / "elsewhere.bin")
    (folder / "cube.bin").symlink_to(tmp_path / "elsewhere.bin")
    refused(path, "buffers[0].uri 'cube.bin' resolves outside the glTF file's folder")
    # A link that stays inside the folder is fine.
    (folder / "cube.bin").unlink()
    (tmp_path / "elsewhere.bin").rename(folder / "real.bin")
    (folder / "cube.bin").symlink_to("real.bin")
    assert im.load(path).face_count == 12


def edit(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    """A change that sets the document entry at ``path`` ("accessors.0.count") to
    ``value``."""

    def change(document: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        target: Any = document
        for key in parents:
            target = target[int(key)] if isinstance(target, list) else target[key]
        if isinstance(target, list):
            target[int(last)] = value
        else:
            target[last] = value

    return change


@pytest.mark.parametrize(
    ("where", "value", "fragment"),
    [
        ("meshes.0.primitives.0.attributes.POSITION", 7,
         "meshes[0].primitives[0].attributes.POSITION refers to accessors[7], but the file has 2"),
        ("meshes.0.primitives.0.indices", -1, "refers to accessors[-1]"),
        ("accessors.0.bufferView", 5, "accessors[0].bufferView refers to bufferViews[5]"),
        ("bufferViews.0.buffer", 3, "bufferViews[0].buffer refers to buffers[3]"),
        ("scenes.0.nodes", [4], "scenes[0].nodes refers to nodes[4], but the file has 1"),
        ("scene", 2, "scene refers to scenes[2]"),
        ("nodes.0.mesh", 9, "nodes[0].mesh refers to meshes[9]"),
        ("accessors.0.componentType", 5124, "accessors[0].componentType 5124 is not one of"),
        ("accessors.0.type", "VEC7", "accessors[0].type 'VEC7' is not one of"),
        ("accessors.0.type", "VEC2", "accessors[0] is VEC2, but meshes[0].primitives[0]"),
        ("accessors.1.componentType", 5126, "must hold unsigned integers"),
        ("accessors.0.count", 10**12, "accessors[0] (1000000000000 × VEC3 from byte 0) reaches"),
        ("accessors.0.count", -4, "accessors[0].count is -4, not a whole number"),
        ("accessors.0.count", None, "accessors[0].count is None, not a whole number"),
        ("accessors.0.byteOffset", -12, "accessors[0].byteOffset is -12"),
        ("bufferViews.0.byteOffset", -4, "bufferViews[0].byteOffset is -4"),
        ("bufferViews.1.byteLength", 10**6, "bufferViews[1] (bytes 96 to 1000096) reaches past"),
        ("bufferViews.0.byteStride", 4, "bufferViews[0].byteStride 4 is smaller than an element"),
        ("buffers.0.byteLength", 10**6, "buffers[0] holds 168 bytes but its byteLength is 1000000"),
        ("nodes.0.matrix", [1, 0, 0], "nodes[0].matrix must be a list of 16 numbers"),
        ("nodes.0.matrix", [1] * 15 + ["x"], "cannot read the glTF file"),
        ("nodes.0.matrix", [1] * 15 + [1e400], "nodes[0].matrix holds a number that is not finite"),
        ("nodes.0.translation", [1, 2], "nodes[0].translation must be a list of 3 numbers"),
        ("nodes.0.rotation", [0, 0, 1], "nodes[0].rotation must be a list of 4 numbers"),
        ("nodes.0.scale", [1, 1, 1, 1], "nodes[0].scale must be a list of 3 numbers"),
        ("meshes.0.primitives.0.mode", 9, "meshes[0].primitives[0].mode 9 is not 0 to 6"),
        ("meshes.0.primitives.0.attributes", {}, "meshes[0].primitives[0] has no POSITION"),
        ("meshes.0.primitives.0.targets", [{"POSITION": 1}],
         "accessors[1] is SCALAR, but meshes[0].primitives[0].targets[0]"),
    ],
)  # fmt: skip
def test_gltf_bad_indices_types_and_ranges_name_the_element(
    where: str, value: Any, fragment: str, tmp_path: Path
) -> None:
    refused(cube_gltf(tmp_path, edit(where, value)), fragment)


def test_gltf_index_past_the_primitive_vertices_is_refused(tmp_path: Path) -> None:
    def shift(document: dict[str, Any]) -> None:
        document["accessors"][0]["count"] = 7

    refused(
        cube_gltf(tmp_path, shift), "accessors[1] (meshes[0].primitives[0].indices) holds vertex 7"
    )


def test_gltf_node_cycles_and_second_parents_are_refused(tmp_path: Path) -> None:
    def cycle(document: dict[str, Any]) -> None:
        document["nodes"] = [{"children": [1]}, {"children": [0], "mesh": 0}]

    refused(cube_gltf(tmp_path, cycle), "nodes[0] (from nodes[1].children) is reached twice")

    def two_parents(document: dict[str, Any]) -> None:
        document["nodes"] = [{"children": [2]}, {"children": [2]}, {"mesh": 0}]
        document["scenes"][0]["nodes"] = [0, 1]

    refused(cube_gltf(tmp_path, two_parents), "nodes[2] (from nodes[1].children) is reached twice")

    def self_parent(document: dict[str, Any]) -> None:
        document["nodes"][0]["children"] = [0]

    refused(cube_gltf(tmp_path, self_parent), "nodes[0] (from nodes[0].children) is reached twice")


def test_gltf_5000_deep_node_tree_reads_with_every_transform(tmp_path: Path) -> None:
    depth = 5000

    def deep(document: dict[str, Any]) -> None:
        chain: list[dict[str, Any]] = [
            {"children": [k + 1], "translation": [0.001, 0, 0]} for k in range(depth - 1)
        ]
        chain.append({"mesh": 0})
        document["nodes"] = chain

    mesh = im.load(cube_gltf(tmp_path, deep))
    expected = CUBE_POSITIONS + [0.001 * (depth - 1), 0, 0]
    np.testing.assert_allclose(mesh.positions, expected, atol=1e-9)


def test_gltf_without_scenes_reads_each_tree_once(tmp_path: Path) -> None:
    def no_scene(document: dict[str, Any]) -> None:
        del document["scene"], document["scenes"]
        document["nodes"] = [{"children": [1]}, {"mesh": 0}]

    assert im.load(cube_gltf(tmp_path, no_scene)).face_count == 12


@pytest.mark.parametrize("text", ["{", "[]", '{"asset": 5, "accessors": "x"}', "[" * 100000])
def test_gltf_that_is_no_gltf_is_a_format_error(text: str, tmp_path: Path) -> None:
    path = tmp_path / "bad.gltf"
    path.write_text(text)
    refused(path, "bad.gltf")
