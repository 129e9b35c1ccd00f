"""Readers and writers: round trips keep polygons and exact coordinates; common variants
of public files read; every reader's bad input gives a MeshFormatError naming the file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import intrimorph as im
from intrimorph.errors import MeshFormatError, NonManifoldVertexError, OpenSurfaceError

from conftest import CUBE_FACES, CUBE_POSITIONS, data_file, random_star_mesh, write_obj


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


def seam_split_cube(tmp_path: Path) -> Path:
    """The cube with its top face on its own copies of the top vertices."""
    points = np.vstack([CUBE_POSITIONS, CUBE_POSITIONS[4:]])
    faces = [list(f) for f in CUBE_FACES]
    faces[1] = [8, 9, 10, 11]
    return write_obj(tmp_path / "seams.obj", points, faces)


def test_open_seam_split_file_suggests_weld_and_weld_fixes_it(tmp_path: Path) -> None:
    path = seam_split_cube(tmp_path)
    with pytest.raises(OpenSurfaceError, match="--weld"):
        im.load(path)
    mesh = im.load(path, weld=True)
    assert mesh.vertex_count == 8 and mesh.volume == pytest.approx(1.0)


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
    with pytest.raises(OpenSurfaceError, match="--weld"):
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
