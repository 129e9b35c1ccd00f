"""What a morph from A to B runs on, decided once for the command line, batches and the
Blender add-on: the pair itself, the pair under a correspondence (a file, the exact search,
or one built for meshes of different connectivity), as what :func:`~intrimorph.morph.plan_morph`
takes."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Literal

from .correspondence import Correspondence, match, under
from .mesh import Mesh
from .spherical import correspond

#: What to morph: (A, B, None) for a one-to-one pair on one connectivity, or (A, B, the
#: general correspondence) to morph under (:meth:`~intrimorph.morph.Morph.general`).
MorphPair = tuple[Mesh, Mesh, Correspondence | None]

#: How the correspondence of two meshes of different connectivity is built when none is given.
BuildCorrespondence = Callable[[Mesh, Mesh], Correspondence]


def common_correspondence(a: Mesh, b: Mesh) -> Correspondence:
    """The correspondence of :func:`~intrimorph.spherical.correspond` with its defaults."""
    return correspond(a, b).correspondence


def prepare_pair(
    a: Mesh,
    b: Mesh,
    correspondence: Correspondence | Literal["search"] | str | os.PathLike[str] | None = None,
    *,
    build: BuildCorrespondence = common_correspondence,
) -> MorphPair:
    """What to morph from ``a`` to ``b``.

    ``correspondence``: ``"search"`` for the exact search (EGI metric, same vertex and face
    counts: B relabelled onto A), a :class:`Correspondence` or the path of a correspondence
    file, or None: vertex i of A is vertex i of B when they share connectivity, otherwise
    ``build(a, b)`` makes the correspondence. Under a correspondence, M_A and M_B are the
    one-to-one pair when nothing collapses (every method applies), otherwise ``a``, ``b``
    and the correspondence are."""
    if isinstance(correspondence, str) and correspondence == "search":
        return a, match(a, b).relabelled_b(), None
    if isinstance(correspondence, Correspondence):
        return under(correspondence, a, b)
    if correspondence is not None:
        return under(Correspondence.load(correspondence, a, b), a, b)
    if a.same_connectivity(b):
        return a, b, None
    return under(build(a, b), a, b)
