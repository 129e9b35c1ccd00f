"""``refine`` is refused above REFINE_TRIANGLE_LIMIT triangles (issue 26: at 1.3 M faces each
frame would factor a matrix of several GB), with one clear message, before any planning; the
methods that do not take ``refine`` are not affected."""

from __future__ import annotations

import sys

import pytest

import intrimorph as im
from intrimorph.errors import MethodNotApplicableError

from conftest import CUBE_FACES, CUBE_POSITIONS

MORPH_MODULE = sys.modules["intrimorph.morph"]


def cube_pair() -> tuple[im.Mesh, im.Mesh]:
    a = im.Mesh.from_faces(CUBE_POSITIONS, CUBE_FACES)
    return a, a.with_positions(CUBE_POSITIONS * [1.0, 1.0, 2.0])


def test_the_limit_counts_polygons_as_their_fans() -> None:
    a, _ = cube_pair()
    assert MORPH_MODULE.triangle_count(a) == 12  # six quads


@pytest.mark.filterwarnings("ignore::intrimorph.errors.TriangulationWarning")
def test_refine_above_the_limit_is_refused_with_its_reason(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    a, b = cube_pair()
    monkeypatch.setattr(MORPH_MODULE, "REFINE_TRIANGLE_LIMIT", 11)
    with pytest.raises(MethodNotApplicableError, match=r"refine 2 on 12 triangles.*at most 11"):
        im.Morph(a, b, refine=2, triangulate="all")
    with pytest.raises(MethodNotApplicableError, match="refine 1 on 12 triangles"):
        im.Sequence([a, b, a], refine=1)
    # Without refine, and for a method that does not take it, nothing changes.
    im.Morph(a, b, triangulate="all")
    im.Morph(a, b, refine=2, method="linear")
    monkeypatch.setattr(MORPH_MODULE, "REFINE_TRIANGLE_LIMIT", 12)
    im.Morph(a, b, refine=1, triangulate="all")


def test_a_general_correspondence_counts_its_super_graphs_triangles(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import numpy as np

    from conftest import random_convex_mesh

    a, b = (
        im.Mesh.from_faces(*random_convex_mesh(np.random.default_rng(seed), count))
        for seed, count in ((1, 40), (2, 55))
    )
    correspondence = im.correspond(a, b, domain="overlay", automatic=False).correspondence
    triangles = sum(len(face) - 2 for face in correspondence.faces)
    monkeypatch.setattr(MORPH_MODULE, "REFINE_TRIANGLE_LIMIT", triangles - 1)
    with pytest.raises(MethodNotApplicableError, match=f"refine 1 on {triangles} triangles"):
        im.Morph.general(correspondence, refine=1)
    monkeypatch.setattr(MORPH_MODULE, "REFINE_TRIANGLE_LIMIT", triangles)
    assert im.Morph.general(correspondence, refine=1).a.vertex_count == len(
        correspondence.positions("a")
    )
