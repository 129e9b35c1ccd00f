"""Built-in example pairs, each with identical connectivity: the thesis's experiments.

* ``tetrahedra`` — a tetrahedron and a turned (180°), slightly stretched copy
  (thesis Figs. 2.4 and 6.3): the linear vertex path turns it inside out on the way.
* ``horns`` — two solids whose horns bend to opposite sides (Fig. 6.6).
* ``figure`` — an articulated figure (torso, head, two arms, two legs) in two poses:
  the body turned one way and one arm turned the other (Figs. 6.4–6.7).

All are closed genus-zero polygon meshes: the tetrahedra are triangles, the others
mostly planar quads (joint segments of the figure are triangles, so that every quad stays
planar in both poses).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .mesh import FloatArray, Mesh

if TYPE_CHECKING:
    from .correspondence import Correspondence


@dataclass(frozen=True)
class Example:
    """A named pair of meshes with identical connectivity."""

    name: str
    title: str
    description: str
    a: Mesh
    b: Mesh


def rotation(axis: Sequence[float], angle: float) -> FloatArray:
    """(3, 3) float64 rotation by ``angle`` radians about ``axis`` (right-handed)."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    matrix: FloatArray = np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross
    return matrix


def tetrahedra() -> Example:
    """Thesis Figs. 2.4/6.3. B is A turned by 180° about the vertical axis and stretched
    by 20 % along x: the two directions across the axis collapse at different times on the
    linear path (t = 1/2.2 and t = 1/2), and between them the in-between is mirrored —
    its signed volume is negative."""
    a = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]])
    a = a @ rotation([1, 2, 0], 0.3).T  # no vertex on the turning axis
    faces = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]
    b = (a * [1.2, 1.0, 1.0]) @ rotation([0, 0, 1], np.pi).T + [0.5, 0.0, 0.0]
    return Example(
        "tetrahedra",
        "Tetrahedra 180° apart",
        "A tetrahedron and a copy turned by 180° and stretched by 20 % (thesis Fig. 2.4).",
        Mesh.from_faces(a, faces, name="tetrahedra A"),
        Mesh.from_faces(b, faces, name="tetrahedra B"),
    )


def cubes() -> Example:
    """Thesis Fig. 5.7: a cube, each side cut into two triangles, and a copy stretched
    along one diagonal, squashed along another and turned. Cut sides put vertices on four
    to six faces: the connected EDI's in-between planes then no longer meet at common
    points (the vertex defects), while both ends are exact."""
    corners = [[x, y, z] for z in (-1.0, 1.0) for y in (-1.0, 1.0) for x in (-1.0, 1.0)]
    a = np.array(corners)
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [1, 3, 7, 5], [3, 2, 6, 7], [2, 0, 4, 6]]
    faces = [f for q in quads for f in ([q[0], q[1], q[2]], [q[0], q[2], q[3]])]
    u, w = np.array([1.0, 1.0, 0.0]) / np.sqrt(2), np.array([0.0, 1.0, -1.0]) / np.sqrt(2)
    stretch = np.eye(3) + 0.7 * np.outer(u, u) - 0.4 * np.outer(w, w)
    b = a @ stretch.T @ rotation([1, 0, 2], 1.9).T + [3.0, 0.0, 0.0]
    return Example(
        "cubes",
        "Cube to a turned, stretched cube",
        "A cube with triangulated sides and a turned, unevenly stretched copy (thesis Fig. 5.7).",
        Mesh.from_faces(a, faces, name="cubes A"),
        Mesh.from_faces(b, faces, name="cubes B"),
    )


def octahedra() -> Example:
    """A regular octahedron and a copy stretched unevenly along its axes and turned: every
    vertex lies on four faces, so the connected EDI shows vertex defects in between."""
    a = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [0, 0, 1.0], [0, 0, -1.0]])
    faces = [
        [0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
        [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5],
    ]  # fmt: skip
    b = (a * [1.6, 1.0, 0.6] + [0.0, 0.3, 0.0] * np.abs(a[:, [0]])) @ rotation([0, 1, 1], 2.0).T
    return Example(
        "octahedra",
        "Octahedron to a stretched, turned octahedron",
        "A regular octahedron and an unevenly stretched, turned copy (vertices on 4 faces).",
        Mesh.from_faces(a, faces, name="octahedra A"),
        Mesh.from_faces(b, faces, name="octahedra B"),
    )


class _Builder:
    """Vertices and faces of a closed surface under construction."""

    def __init__(self) -> None:
        self.points: list[FloatArray] = []
        self.faces: list[list[int]] = []

    def add_point(self, p: Sequence[float] | FloatArray) -> int:
        self.points.append(np.asarray(p, dtype=np.float64))
        return len(self.points) - 1

    def add_ring(self, ring: FloatArray) -> list[int]:
        return [self.add_point(p) for p in ring]

    def bridge(self, lower: Sequence[int], upper: Sequence[int], triangles: bool = False) -> None:
        """Side faces between two rings, both counter-clockwise about the direction from
        ``lower`` to ``upper``: quads, or two triangles each."""
        n = len(lower)
        for i in range(n):
            j = (i + 1) % n
            if triangles:
                self.faces.append([lower[i], lower[j], upper[j]])
                self.faces.append([lower[i], upper[j], upper[i]])
            else:
                self.faces.append([lower[i], lower[j], upper[j], upper[i]])

    def positions(self) -> FloatArray:
        return np.array(self.points)


def _square(center: FloatArray, u: FloatArray, w: FloatArray, hu: float, hw: float) -> FloatArray:
    """Four corners counter-clockwise about u × w."""
    return np.array(
        [center + su * hu * u + sw * hw * w for su, sw in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )


def horns() -> Example:
    """Thesis Fig. 6.6: a block with a horn that bends to +x in A and to −x in B."""

    def solid(bend: float) -> tuple[FloatArray, list[list[int]]]:
        builder = _Builder()
        x, y, z = np.eye(3)
        rings: list[list[int]] = []
        for height in (0.0, 1.0, 2.0):  # the block
            rings.append(builder.add_ring(_square(height * z, x, y, 1.5, 1.0)))
        # The horn: its spine leaves the block's top and turns by 90° towards ±x.
        segments, length = 6, 0.7
        point = 2.0 * z
        for k in range(1, segments + 1):
            angle = bend * (k - 0.5) / segments * (np.pi / 2)
            direction = np.sin(angle) * x + np.cos(angle) * z
            point = point + length * direction
            tilt = bend * k / segments * (np.pi / 2)
            u = np.cos(tilt) * x - np.sin(tilt) * z  # the ring's frame turns with the spine
            # Tapered in the bending direction only: with a constant width along y
            # every side face of the horn stays planar.
            half = 0.6 * (1 - 0.8 * k / segments) + 0.1
            if k == 1:  # the horn's root, in the block's top face
                rings.append(builder.add_ring(_square(2.0 * z, x, y, 0.7, 0.4)))
            rings.append(builder.add_ring(_square(point, u, y, half, 0.4)))
        builder.faces.append(rings[0][::-1])
        for lower, upper in zip(rings[:2], rings[1:3], strict=True):
            builder.bridge(lower, upper)
        # The block's top: an outer ring around the horn's root, as four quads.
        outer, inner = rings[2], rings[3]
        for i in range(4):
            j = (i + 1) % 4
            builder.faces.append([outer[i], outer[j], inner[j], inner[i]])
        for lower, upper in zip(rings[3:-1], rings[4:], strict=True):
            builder.bridge(lower, upper)
        builder.faces.append(rings[-1])
        return builder.positions(), builder.faces

    pa, faces = solid(+1.0)
    pb, faces_b = solid(-1.0)
    assert faces == faces_b
    return Example(
        "horns",
        "Horns bent to opposite sides",
        "A block whose horn bends one way morphing into one whose horn bends the other way "
        "(thesis Fig. 6.6).",
        Mesh.from_faces(pa, faces, name="horns A"),
        Mesh.from_faces(pb, faces, name="horns B"),
    )


def _grid_box(
    xs: Sequence[float], ys: Sequence[float], zs: Sequence[float], builder: _Builder
) -> dict[tuple[int, int, int], int]:
    """The surface of a box cut by the planes at ``xs``, ``ys``, ``zs`` into quads."""
    index: dict[tuple[int, int, int], int] = {}

    def vertex(i: int, j: int, k: int) -> int:
        if (i, j, k) not in index:
            index[(i, j, k)] = builder.add_point([xs[i], ys[j], zs[k]])
        return index[(i, j, k)]

    nx, ny, nz = len(xs) - 1, len(ys) - 1, len(zs) - 1
    centre = np.array([np.mean(xs), np.mean(ys), np.mean(zs)])
    for axis in range(3):
        for end in (0, (nx, ny, nz)[axis]):
            other = [a for a in range(3) if a != axis]
            counts = [(nx, ny, nz)[a] for a in other]
            for p in range(counts[0]):
                for q in range(counts[1]):
                    corners = []
                    for dp, dq in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        ijk = [0, 0, 0]
                        ijk[axis] = end
                        ijk[other[0]] = p + dp
                        ijk[other[1]] = q + dq
                        corners.append(vertex(*ijk))
                    pts = np.array([builder.points[c] for c in corners])
                    normal = np.cross(pts[1] - pts[0], pts[2] - pts[0])
                    if normal @ (pts.mean(axis=0) - centre) < 0:
                        corners = corners[::-1]
                    builder.faces.append(corners)
    return index


def _extrude(
    builder: _Builder, face: list[int], steps: Sequence[tuple[float, float, bool]]
) -> list[list[int]]:
    """Replaces ``face`` by a limb: for each step (length, scale, triangles) a new ring
    moved along the face normal and scaled about its centre; returns the rings."""
    builder.faces.remove(face)
    ring = face
    pts = np.array([builder.points[v] for v in face])
    normal = np.cross(pts[1] - pts[0], pts[2] - pts[0])
    normal /= np.linalg.norm(normal)
    centre = pts.mean(axis=0)
    rings = [face]
    offset, scale = 0.0, 1.0
    for length, factor, triangles in steps:
        offset += length
        scale *= factor
        new = builder.add_ring(centre + offset * normal + scale * (pts - centre))
        builder.bridge(ring, new, triangles)
        rings.append(new)
        ring = new
    builder.faces.append(ring)
    return rings


def figure(swing: float = 60.0) -> Example:
    """Thesis Figs. 6.4–6.7: an articulated figure. In B the whole body is turned by 90°
    about the vertical axis and the right arm is swung by −``swing``° (default 60) at the
    shoulder, the other way."""
    builder = _Builder()
    xs, ys, zs = [-1.5, -0.5, 0.5, 1.5], [-0.6, 0.6], [0.0, 1.4, 3.0, 4.0]
    index = _grid_box(xs, ys, zs, builder)

    def face_with(corners: set[tuple[int, int, int]]) -> list[int]:
        wanted = {index[c] for c in corners}
        return next(f for f in builder.faces if set(f) == wanted)

    arm = [(0.7, 0.75, False), (1.0, 1.0, True), (1.2, 0.9, False), (1.0, 0.85, False)]
    right_arm = _extrude(builder, face_with({(3, 0, 2), (3, 1, 2), (3, 1, 3), (3, 0, 3)}), arm)
    _extrude(builder, face_with({(0, 0, 2), (0, 1, 2), (0, 1, 3), (0, 0, 3)}), arm)
    head = [(0.3, 0.6, False), (0.2, 1.6, False), (1.0, 1.1, False), (0.2, 0.7, False)]
    _extrude(builder, face_with({(1, 0, 3), (2, 0, 3), (2, 1, 3), (1, 1, 3)}), head)
    leg = [(1.4, 0.9, False), (1.4, 0.9, False), (0.4, 1.1, False)]
    _extrude(builder, face_with({(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)}), leg)
    _extrude(builder, face_with({(2, 0, 0), (3, 0, 0), (3, 1, 0), (2, 1, 0)}), leg)
    rest = builder.positions()
    faces = builder.faces

    posed = rest.copy()
    shoulder = rest[right_arm[1]].mean(axis=0)
    moving = np.concatenate([right_arm[k] for k in range(2, len(right_arm))])
    posed[moving] = (rest[moving] - shoulder) @ rotation([0, 0, 1], -np.radians(swing)).T + shoulder
    posed = posed @ rotation([0, 0, 1], np.pi / 2).T + [0.0, 0.0, 0.5]
    return Example(
        "figure",
        "Articulated figure: body one way, arm the other",
        f"A figure whose body turns by 90° while its right arm swings by {swing:g}° the other "
        "way (thesis Figs. 6.4–6.7).",
        Mesh.from_faces(rest, faces, name="figure A"),
        Mesh.from_faces(posed, faces, name="figure B"),
    )


def bent_capsule(bend: float = 150.0, segments: int = 24, rings: int = 48) -> Example:
    """A triangulated capsule (radius 0.5, cylinder 6 long between hemispherical caps),
    straight in A and in B bent by ``bend``° over its middle third: the middle's axis
    becomes a circular arc of its own length, each cross-section staying perpendicular to
    it (the inner side shortened, the outer stretched, the volume kept). A strongly
    articulated pair with a smooth joint."""
    radius, length = 0.5, 6.0
    cap_rings = segments // 4
    builder = _Builder()
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    circle = np.stack([np.cos(angles), np.sin(angles), np.zeros(segments)], axis=1)
    south = builder.add_point([0.0, 0.0, -radius])
    ring_ids: list[list[int]] = []
    heights = [
        *(-radius * np.cos(np.pi / 2 * k / cap_rings) for k in range(1, cap_rings)),
        *np.linspace(0.0, length, rings + 1),
        *(length + radius * np.sin(np.pi / 2 * k / cap_rings) for k in range(1, cap_rings)),
    ]
    for z in heights:
        below, above = min(z, 0.0), max(z - length, 0.0)
        cap = below if below < 0 else above
        scale = np.sqrt(max(radius**2 - cap**2, 0.0))
        ring = circle * scale + [0.0, 0.0, z]
        ring_ids.append(builder.add_ring(ring))
    north = builder.add_point([0.0, 0.0, length + radius])
    for i in range(segments):
        j = (i + 1) % segments
        builder.faces.append([south, ring_ids[0][j], ring_ids[0][i]])
        builder.faces.append([north, ring_ids[-1][i], ring_ids[-1][j]])
    for lower, upper in zip(ring_ids[:-1], ring_ids[1:], strict=True):
        builder.bridge(lower, upper, triangles=True)
    straight = builder.positions()
    start, end = length / 3.0, 2.0 * length / 3.0
    curvature = np.radians(bend) / (end - start)
    bent = straight.copy()
    for k, (x, y, z) in enumerate(straight):
        arc = np.clip(z, start, end) - start
        angle = curvature * arc
        axis = np.array([(1.0 - np.cos(angle)) / curvature, 0.0, start + np.sin(angle) / curvature])
        tangent = np.array([np.sin(angle), 0.0, np.cos(angle)])
        normal = np.array([np.cos(angle), 0.0, -np.sin(angle)])
        beyond = z - np.clip(z, start, end)  # along the straight part past the joint
        bent[k] = axis + x * normal + [0.0, y, 0.0] + beyond * tangent
    return Example(
        "bent-capsule",
        f"Capsule bent by {bend:g}°",
        f"A straight capsule into one bent by {bend:g}° over its middle third.",
        Mesh.from_faces(straight, builder.faces, name="capsule A"),
        Mesh.from_faces(bent, builder.faces, name="capsule B"),
    )


#: Every built-in example, by name.
EXAMPLES: dict[str, Callable[[], Example]] = {
    "tetrahedra": tetrahedra,
    "cubes": cubes,
    "octahedra": octahedra,
    "horns": horns,
    "figure": figure,
}


@dataclass(frozen=True)
class GeneralExample:
    """A named pair of meshes of different connectivity with their correspondence."""

    name: str
    title: str
    description: str
    a: Mesh
    b: Mesh
    #: For B made from A by collapses: the vertex of B each vertex of A goes to.
    to_b: tuple[int, ...]

    def correspondence(self) -> Correspondence:
        from .correspondence import Correspondence

        return Correspondence.by_collapse(self.a, self.b, list(self.to_b))


def _cube_to_apex(turn: float, size: float, name: str, title: str, text: str) -> GeneralExample:
    corners = [[x, y, z] for z in (-1.0, 1.0) for y in (-1.0, 1.0) for x in (-1.0, 1.0)]
    a = np.array(corners)
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [1, 3, 7, 5], [3, 2, 6, 7], [2, 0, 4, 6]]
    faces = [f for q in quads for f in ([q[0], q[1], q[2]], [q[0], q[2], q[3]])]
    to_b = (0, 1, 2, 3, 4, 4, 4, 4)
    apex = np.vstack([a[:4] * [1.2, 1.2, 1.0], [0.0, 0.0, 1.6]]) * size
    b = apex @ rotation([1.0, 0.3, 0.0], turn).T + [4.0 * size, 0.0, 0.0]
    pyramid = [[to_b[v] for v in f] for f in faces if len({to_b[v] for v in f}) == 3]
    return GeneralExample(
        name,
        title,
        text,
        Mesh.from_faces(a, faces, name=f"{name} A"),
        Mesh.from_faces(b, pyramid, name=f"{name} B"),
        to_b,
    )


def cube_to_apex() -> GeneralExample:
    """Thesis Fig. 6.8: a cube whose top face collapses to the apex of a square pyramid
    (a general correspondence: the top's four vertices go to one)."""
    return _cube_to_apex(
        0.0,
        1.0,
        "cube-to-apex",
        "Cube to square pyramid (top collapses to the apex)",
        "The cube's top face collapses to the pyramid's apex (thesis Fig. 6.8).",
    )


def cube_to_turned_apex() -> GeneralExample:
    """Thesis Fig. 6.10: the same collapse to a pyramid twice the size turned upside down:
    the linear path turns inside out near t = 1/3 (negative volume), ``intrinsic`` turns."""
    return _cube_to_apex(
        np.pi,
        2.0,
        "cube-to-turned-apex",
        "Cube to a turned pyramid (linear inverts)",
        "The top collapses to the apex of a larger, upside-down pyramid (thesis Fig. 6.10).",
    )


def l_prism_reflex_collapse() -> GeneralExample:
    """Thesis Fig. 6.9, at a concave edge: an L-shaped prism (sides cut into triangles)
    whose reflex vertical edge collapses to a point in B, which is also turned by 90°: the
    faces on that edge are approximated next to a reflex (concave) dihedral angle."""
    w = 0.6
    corners = [[0.0, 0.0], [2.0, 0.0], [2.0, w], [w, w], [w, 2.0], [0.0, 2.0]]
    points = np.array([[x, y, z] for z in (0.0, 1.0) for x, y in corners])
    faces = [[5, 4, 3, 2, 1, 0], [6, 7, 8, 9, 10, 11]]
    for i in range(6):
        j = (i + 1) % 6
        faces += [[i, j, j + 6], [i, j + 6, i + 6]]
    # Fan the caps from the reflex corner (3 below, 9 above) so both stay valid.
    faces[0:2] = [[3, 2, 1], [3, 1, 0], [3, 0, 5], [3, 5, 4], [9, 10, 11], [9, 11, 6], [9, 6, 7],
                  [9, 7, 8]]  # fmt: skip
    a = Mesh.from_faces(points, faces, name="l-prism A")
    keep = [v for v in range(len(points)) if v != 9]
    index = {v: k for k, v in enumerate(keep)}
    to_b = tuple(index[3] if v == 9 else index[v] for v in range(len(points)))
    b_points = points[keep].copy()
    b_points[index[3]] = [w, w, 0.5]
    b_points = b_points @ rotation([0.0, 1.0, 0.0], np.pi / 2).T + [4.0, 0.0, 0.0]
    b_faces = [[to_b[v] for v in f] for f in faces if len({to_b[v] for v in f}) == 3]
    return GeneralExample(
        "l-prism-reflex-collapse",
        "L-prism whose reflex edge collapses (turned)",
        "The reflex vertical edge of an L-prism collapses to a point (thesis Fig. 6.9).",
        a,
        Mesh.from_faces(b_points, b_faces, name="l-prism B"),
        to_b,
    )


#: The built-in examples of general correspondences, by name.
GENERAL_EXAMPLES: dict[str, Callable[[], GeneralExample]] = {
    "cube-to-apex": cube_to_apex,
    "l-prism-reflex-collapse": l_prism_reflex_collapse,
    "cube-to-turned-apex": cube_to_turned_apex,
}


def figure_to_ball() -> Example:
    """The articulated figure into a ball of its volume (an icosphere, other
    connectivity): the correspondence is built automatically (``intrimorph.correspond``)."""
    import trimesh

    figure_a = figure().a
    sphere = trimesh.creation.icosphere(subdivisions=3)
    radius = (3.0 * figure_a.volume / (4.0 * np.pi)) ** (1.0 / 3.0)
    ball = np.asarray(sphere.vertices) * radius + figure_a.centroid
    return Example(
        "figure-to-ball",
        "Articulated figure into a ball (different connectivity)",
        "The figure's 100-odd polygons into a 642-vertex icosphere of the same volume: their "
        "correspondence is made automatically (spherical embeddings, alignment, exact "
        "overlay), then every method morphs the common mesh.",
        figure_a,
        Mesh.from_faces(ball, np.asarray(sphere.faces), name="ball"),
    )


#: Built-in pairs of different connectivity whose correspondence is made automatically.
AUTOMATIC_EXAMPLES: dict[str, Callable[[], Example]] = {
    "figure-to-ball": figure_to_ball,
}


def load_example(name: str) -> Example:
    """The built-in example called ``name`` (one of :data:`EXAMPLES`)."""
    try:
        return EXAMPLES[name]()
    except KeyError:
        raise ValueError(f"unknown example '{name}': choose one of {', '.join(EXAMPLES)}") from None
