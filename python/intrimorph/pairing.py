"""What a morph from A to B runs on, decided once for the command line, batches and the
Blender add-on: the pair itself, the pair under a correspondence (a file, the exact search,
or one built for meshes of different connectivity), as what :func:`~intrimorph.morph.plan_morph`
takes."""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from typing import Any, Literal

from .correspondence import Correspondence, match, under
from .domain import RESAMPLED, domain_for, resample
from .errors import CorrespondenceError, IntrimorphWarning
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
    reports: list[dict[str, Any]] | None = None,
) -> MorphPair:
    """What to morph from ``a`` to ``b``.

    ``correspondence``: ``"search"`` for the exact search (EGI metric, same vertex and face
    counts: B relabelled onto A), a :class:`Correspondence` or the path of a correspondence
    file, or None: vertex i of A is vertex i of B when they share connectivity, otherwise
    ``build(a, b)`` makes their common mesh (by default :func:`~intrimorph.spherical.correspond`
    with ``domain``) and what it gives is morphed (:meth:`~intrimorph.spherical.CommonMesh.pair`):
    the resampled domain by default, or with ``domain="overlay"`` the overlay as below. A
    given exact overlay of meshes of different connectivity (``intrimorph correspond``'s
    file) is morphed the same way: on the resampled domain made from it
    (:func:`~intrimorph.domain.resample`), unless ``domain="overlay"``. Under a
    correspondence, M_A and M_B are the one-to-one pair when nothing collapses (every method
    applies), otherwise ``a``, ``b`` and the correspondence are. ``reports``: where given,
    the report of the common mesh built or of the domain resampled is appended to it."""
    if isinstance(correspondence, str) and correspondence == "search":
        return a, match(a, b).relabelled_b(), None
    if correspondence is not None and not isinstance(correspondence, Correspondence):
        correspondence = Correspondence.load(correspondence, a, b)
    if correspondence is not None:
        return _under_given(correspondence, a, b, domain, reports)
    if a.same_connectivity(b):
        return a, b, None
    common = build(a, b) if build is not None else correspond(a, b, domain=domain)
    if reports is not None:
        reports.append(common.report)
    return common.pair()


def _under_given(
    correspondence: Correspondence,
    a: Mesh,
    b: Mesh,
    domain: str | None,
    reports: list[dict[str, Any]] | None,
) -> MorphPair:
    """What to morph under a correspondence given: an exact overlay larger than either
    mesh (meshes of different connectivity) on its resampled domain, as a correspondence
    built here would be (its in-betweens are far from the one-to-one morph's on the
    overlay's slivers: cheburashka's truth case at t = 0.5 4.9 % mean of the diagonal on
    the overlay against 0.57 % on the domain); any other on M_A and M_B."""
    chosen = domain_for(domain, None)
    overlay = len(correspondence.to_a) > max(a.vertex_count, b.vertex_count)
    collapsed = correspondence.collapsed_side() is not None
    if domain == RESAMPLED and collapsed:
        raise CorrespondenceError(
            "the correspondence collapses faces at an end (a snapped, compact or "
            "level-of-detail correspondence): the resampled domain needs an exact overlay; "
            "leave out domain='resampled' (--domain resampled) to morph it as it is",
            "domain",
        )
    # A correspondence that collapses is morphed as it is, as asked when it was made.
    if chosen != RESAMPLED or not overlay or collapsed:
        return under(correspondence, a, b)
    try:
        resampled = resample(a, b, correspondence)
    except CorrespondenceError as error:
        if domain == RESAMPLED:
            raise
        warnings.warn(
            f"{error}: morphed on the correspondence's own common mesh instead",
            IntrimorphWarning,
            stacklevel=3,
        )
        return under(correspondence, a, b)
    if reports is not None:
        reports.append(resampled.report)
    return resampled.at_a, resampled.at_b, None
