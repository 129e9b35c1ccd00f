"""The exceptions and warnings of intrimorph.

Every error names the file (when there is one), the element and the rule it
breaks. All errors derive from :class:`IntrimorphError`, so a caller can catch
that one class; the subclasses say what went wrong.
"""

from __future__ import annotations


class IntrimorphError(Exception):
    """Base class of every error intrimorph raises on purpose."""


class MeshFormatError(IntrimorphError):
    """A file that cannot be read as a mesh: missing, empty, truncated, or malformed."""


class InvalidMeshError(IntrimorphError):
    """A mesh that is not a valid closed, connected, oriented genus-zero polyhedron.

    ``rule`` is a stable machine-readable name of the broken rule (e.g.
    ``"non_manifold_edge"``); the message names the element.
    """

    rule: str = "invalid_mesh"

    def __init__(self, message: str, rule: str | None = None) -> None:
        super().__init__(message)
        if rule is not None:
            self.rule = rule

    def with_source(self, source: str) -> InvalidMeshError:
        """The same error with the file or object it came from in front of the message."""
        error = type(self)(f"{source}: {self}", self.rule)
        return error


class EmptyMeshError(InvalidMeshError):
    rule = "empty"


class NonFiniteCoordinateError(InvalidMeshError):
    rule = "non_finite_coordinate"


class CoordinateRangeError(InvalidMeshError):
    """A coordinate outside the range the engine supports (see ``Mesh``: its products, such as
    volumes, must stay finite)."""

    rule = "coordinate_range"


class FaceIndexError(InvalidMeshError):
    rule = "face_index_out_of_range"


class FaceTooSmallError(InvalidMeshError):
    rule = "face_too_few_vertices"


class RepeatedVertexError(InvalidMeshError):
    rule = "repeated_vertex_in_face"


class NonManifoldEdgeError(InvalidMeshError):
    rule = "non_manifold_edge"


class NonManifoldVertexError(InvalidMeshError):
    rule = "non_manifold_vertex"


class InconsistentOrientationError(InvalidMeshError):
    rule = "inconsistent_orientation"


class OpenSurfaceError(InvalidMeshError):
    rule = "open_boundary"


class UnreferencedVertexError(InvalidMeshError):
    rule = "unreferenced_vertex"


class VertexValenceError(InvalidMeshError):
    rule = "vertex_too_few_faces"


class DisconnectedMeshError(InvalidMeshError):
    rule = "disconnected"


class GenusError(InvalidMeshError):
    rule = "wrong_genus"


class DegenerateFaceError(InvalidMeshError):
    rule = "degenerate_face"


class ConnectivityMismatchError(IntrimorphError):
    """Two meshes that must share connectivity (a one-to-one correspondence) do not."""


class CorrespondenceError(IntrimorphError):
    """A correspondence between two meshes that is missing or invalid.

    ``rule`` names what is broken: ``onto``, ``edge_image``, ``edge_coverage``,
    ``face_image`` (the four conditions of thesis §4.2.1), ``super_graph``, ``map_length``,
    ``surface_point``, or for files ``format`` and ``mesh_hash``.
    """

    rule: str = "correspondence"

    def __init__(self, message: str, rule: str | None = None) -> None:
        super().__init__(message)
        if rule is not None:
            self.rule = rule


class MethodNotApplicableError(IntrimorphError):
    """The chosen method cannot morph this pair (e.g. ``fag-egi`` with a non-convex face,
    or ``fag-edi`` with a vertex inside a flat region, which its face planes do not fix).
    The message names the element and a method that does apply."""


class EmbeddingError(IntrimorphError):
    """A mesh's spherical embedding could not be made (or kept) bijective: floating point
    ran out on an extremely crowded start (long protrusions). The message names the mesh
    and the step."""


class ViewerNotBuiltError(IntrimorphError):
    """This installation has no HTML viewer bundle (a source install without Node.js);
    the message says how to build it."""


class VideoError(IntrimorphError):
    """A video cannot be made here: no Chromium, a missing optional dependency, an
    unknown container or a failing encoder."""


class InternalError(IntrimorphError):
    """The engine failed where it should not have (a bug): the message says where; please
    report it with the inputs. Raised instead of letting a native panic escape."""


class BlenderNotAvailableError(IntrimorphError):
    """Blender's Python module ``bpy`` cannot be imported here: it is an optional extra for
    Python 3.11 (``pip install 'intrimorph[blender]'``), or the code runs inside Blender."""


class BlenderObjectError(IntrimorphError):
    """A Blender object that cannot be morphed as asked: not a mesh, or without the shape
    key named. The message names the object."""


class OutputError(IntrimorphError):
    """An output that would destroy or overwrite something the user did not give up."""


class OutputIsInputError(OutputError):
    """An output path that is, contains or lies inside an input."""


class OutputExistsError(OutputError):
    """An existing folder intrimorph did not write, or a file where a folder goes (or a
    folder where a file goes)."""


class DiskSpaceError(OutputError):
    """Outputs that would not fit in the free space of their file system."""


class IntrimorphWarning(UserWarning):
    """Base class of intrimorph's warnings: something was changed or noticed, not rejected."""


class OrientationWarning(IntrimorphWarning):
    """The mesh had negative volume; every face was reversed."""


class NonPlanarWarning(IntrimorphWarning):
    """Some polygon faces are off their best-fit plane."""


class TriangulationWarning(IntrimorphWarning):
    """Faces were split into triangles before morphing."""


class ConvergenceWarning(IntrimorphWarning):
    """An iterative method (``fag-egi``'s area fit) stopped short of its tolerance at some
    frames; the metrics record how far (``area_residual_max``)."""


class DriftWarning(IntrimorphWarning):
    """A breadth-first propagation (``two-phase``, ``two-phase-frames``) drifted far from the
    interpolated parameters it propagates: its in-betweens are not the shapes they describe."""


class MethodSkippedWarning(IntrimorphWarning):
    """A method of a comparison or demo does not apply to a pair and was left out."""


_BY_RULE: dict[str, type[InvalidMeshError]] = {
    cls.rule: cls
    for cls in (
        EmptyMeshError,
        NonFiniteCoordinateError,
        CoordinateRangeError,
        FaceIndexError,
        FaceTooSmallError,
        RepeatedVertexError,
        NonManifoldEdgeError,
        NonManifoldVertexError,
        InconsistentOrientationError,
        OpenSurfaceError,
        UnreferencedVertexError,
        VertexValenceError,
        DisconnectedMeshError,
        GenusError,
        DegenerateFaceError,
    )
}


def _correspondence_from_core(rule: str, message: str) -> CorrespondenceError:
    """Builds the exception for a correspondence the native engine refused (from Rust)."""
    return CorrespondenceError(message, rule)


def _embedding_from_core(rule: str, message: str) -> EmbeddingError:
    """Builds the exception for an embedding the native engine could not make."""
    return EmbeddingError(message)


def _from_core(rule: str, message: str) -> IntrimorphError:
    """Builds the exception for an error of the native engine (called from Rust)."""
    if rule == "connectivity_mismatch":
        return ConnectivityMismatchError(message)
    if rule == "method_not_applicable":
        return MethodNotApplicableError(message)
    if rule == "internal":
        return InternalError(message)
    cls = _BY_RULE.get(rule, InvalidMeshError)
    return cls(message, rule)
