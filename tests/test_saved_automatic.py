"""A saved common mesh loads back (issue 22): the file's validation checks every face's
orientation, which the in-memory common mesh now passes too. The mechanism (B's vertices
mapped onto A's arcs where A's sphere is crowded) is reproduced synthetically, always on,
by the core's test ``preimages_on_crowded_arcs_give_a_common_mesh_that_validates_as_a_file``;
here the shared meshes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import intrimorph as im
from intrimorph.correspondence import Correspondence

from conftest import CUBE_FACES, CUBE_POSITIONS, data_file, truth_case


def assert_round_trip(common: im.spherical.CommonMesh, path: Path) -> None:
    """Saved and loaded, the correspondence is the one built, point for point."""
    built = common.correspondence
    built.save(path)
    loaded = Correspondence.load(path, built.a, built.b)
    assert loaded.faces == built.faces
    for side in ("a", "b"):
        np.testing.assert_array_equal(loaded.positions(side), built.positions(side))


@pytest.mark.parametrize("name", ["smpl", "cheburashka"])
def test_the_automatic_correspondence_of_the_truth_cases_loads_back(
    name: str, tmp_path: Path
) -> None:
    # SMPL's was refused on loading: face f17587 turned over where A's fingers crowd the
    # sphere (A's edges 3e-7 long there), its weights from inaccurate determinants.
    a, b, _ = truth_case(name)
    common = im.correspond(a, b, domain="overlay")
    assert common.report["map_used"]
    assert_round_trip(common, tmp_path / f"{name}.json")


def test_a_non_planar_polygon_mesh_correspondence_loads_back(tmp_path: Path) -> None:
    # Spot's control mesh: quads so far off their plane that a triangle of a quad's split
    # faces away from the quad's mean normal (face f60), and M's faces in it with it.
    a = im.load(data_file("spot", "spot_control_mesh.obj"))
    b = im.load(data_file("spot", "spot_triangulated.obj"))
    common = im.correspond(a, b, automatic=False, domain="overlay")
    assert_round_trip(common, tmp_path / "spot.json")


def test_a_mirrored_polygon_map_is_still_refused() -> None:
    # The split triangle is a second opinion only for a face inside one of them: the cube
    # mapped onto its mirror image turns every quad over, and is refused as before.
    cube = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    mirror = [1, 0, 3, 2, 5, 4, 7, 6]  # x -> 1 - x
    identity = [("vertex", v) for v in range(8)]
    mirrored = [("vertex", v) for v in mirror]
    with pytest.raises(im.CorrespondenceError, match="opposite orientation"):
        Correspondence(cube, cube, CUBE_FACES, identity, mirrored)
