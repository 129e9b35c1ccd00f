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
from .spherical import CommonMesh, correspond

#: What to morph: (A, B, None) for a one-to-one pair on one connectivity, or (A, B, the
#: general correspondence) to morph under (:meth:`~intrimorph.morph.Morph.general`).
MorphPair = tuple[Mesh, Mesh, Correspondence | None]

#: How the common mesh of two meshes of different connectivity is built when no
#: correspondence is given.
BuildCommon = Callable[[Mesh, Mesh], CommonMesh]


def prepare_pair(
    a: Mesh,
    b: Mesh,
    correspondence: Correspondence | Literal["search"] | str | os.PathLike[str] | None = None,
    *,
    domain: str | None = None,
    build: BuildCommon | None = None,
) -> MorphPair:
    """What to morph from ``a`` to ``b``.

    ``correspondence``: ``"search"`` for the exact search (EGI metric, same vertex and face
    counts: B relabelled onto A), a :class:`Correspondence` or the path of a correspondence
    file, or None: vertex i of A is vertex i of B when they share connectivity, otherwise
    ``build(a, b)`` makes their common mesh (by default :func:`~intrimorph.spherical.correspond`
    with ``domain``) and what it gives is morphed (:meth:`~intrimorph.spherical.CommonMesh.pair`):
    the resampled domain by default, or with ``domain="overlay"`` the overlay as below. Under a
    correspondence, M_A and M_B are the one-to-one pair when nothing collapses (every method
    applies), otherwise ``a``, ``b`` and the correspondence are."""
    if isinstance(correspondence, str) and correspondence == "search":
        return a, match(a, b).relabelled_b(), None
    if isinstance(correspondence, Correspondence):
        return under(correspondence, a, b)
    if correspondence is not None:
        return under(Correspondence.load(correspondence, a, b), a, b)
    if a.same_connectivity(b):
        return a, b, None
    common = build(a, b) if build is not None else correspond(a, b, domain=domain)
    return common.pair()
